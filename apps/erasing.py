"""Erasing a board at a constant force (dissertation §8.6): how a run of apps/erasing.yaml is
scored.

The graph (``apps/erasing.yaml``) presses the flat eraser on the board with its ``push``
(10 N) and wipes a 0.20 × 0.10 m rectangle holding it perpendicular. :class:`WipingMetrics`
(the ``wiping`` metrics of a file) measures, over the wipe phase:

* the normal force on the straight segments after settling — from the wrist sensor as the
  controller read it, and from MuJoCo's own contact forces — excluding the first ``settle``
  seconds of the wipe and the tool within ``corner_margin`` of a corner's rounding;
* the path error: the largest distance of the tool point from the path, in the board's plane;
* the tilt of the tool axis from the board normal.

Why these settings (apps/erasing.yaml's comments): the board pairs the eraser through an explicit
``<pair>`` with elliptic friction cones and a soft frictional reference (``solreffriction``
1 s), without which the flat eraser hops as it slides (normal force 0-40 N); the orientation is
held four times stiffer than the position (``kp_angular``), or the eraser rocks on its face;
the corners are rounded and the speed ramped, or the target's velocity turns instantly at a
corner and the eraser lifts off.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.apps.peg_in_hole import contact_force_z
from wbcf.graph.model import ActivePath, Context, Metrics
from wbcf.graph.paths import RectanglePath, plane_axes

Array = npt.NDArray[np.float64]

#: Default bounds on the force error, as fractions of the push: the error comes from friction
#: (μ times the push) dragging and tilting the eraser, so it grows with the push.
FORCE_RMS_FRACTION = 0.03
FORCE_PEAK_FRACTION = 0.15


class WipingMetrics(Metrics):
    """Scores an erasing task graph: normal force on the straight segments, path error and
    tool tilt over the wipe phase; ``passed`` when all four are within their bounds.

    Args:
        frame: the tool point (its z axis: the tool axis, into the board).
        phase: the wiping phase; its path (the first of its moving targets) is the reference.
        force: the push along the board normal [N] (the file's ``|${push}|``).
        settle: the start of the wipe left out of the force statistics [s].
        corner_margin: the tool this far [m] beyond a corner's rounding is left out too.
        max_force_rms, max_force_peak: bounds on the force error [N]; None:
            :data:`FORCE_RMS_FRACTION`, :data:`FORCE_PEAK_FRACTION` of the force.
        max_path_error: bound on the path error [m]; max_tilt: on the tilt [rad].
    """

    def __init__(
        self,
        force: float,
        frame: str = "tool/tip",
        phase: str = "wipe",
        settle: float = 1.0,
        corner_margin: float = 0.010,
        max_force_rms: float | None = None,
        max_force_peak: float | None = None,
        max_path_error: float = 0.001,
        max_tilt: float = math.radians(1.0),
    ) -> None:
        self.frame, self.phase, self.force = frame, phase, force
        self.settle, self.corner_margin = settle, corner_margin
        if max_force_rms is None:
            max_force_rms = FORCE_RMS_FRACTION * force
        if max_force_peak is None:
            max_force_peak = FORCE_PEAK_FRACTION * force
        self.bounds = (max_force_rms, max_force_peak, max_path_error, max_tilt)
        self.path: ActivePath | None = None
        self.phase_t: list[float] = []
        self.tip: list[Array] = []
        self.axis: list[Array] = []
        self.push: list[float] = []
        self.contact: list[float] = []

    def record(self, ctx: Context, plant: Any) -> None:
        if ctx.phase != self.phase:
            return
        if self.path is None:
            self.path = next((p for p in ctx.paths if isinstance(p.path, RectanglePath)), None)
        robot = ctx.robot
        self.phase_t.append(ctx.phase_t)
        _, position, rotation = robot.placement_views(ctx.frame_id(self.frame))
        self.tip.append(position.copy())
        self.axis.append(rotation[:, 2].copy())
        self.push.append(-float(ctx.applied_force()[2]))
        self.contact.append(contact_force_z(plant.data))

    def score(self, result: Any) -> dict[str, Any]:
        if self.path is None or not self.tip:
            return {"passed": False, "reason": f"no {self.phase!r} phase along a rectangle"}
        path = self.path.path
        assert isinstance(path, RectanglePath)
        start = self.path.start.translation
        normal = np.asarray(path.normal, dtype=float) / np.linalg.norm(path.normal)
        u, v = plane_axes(normal)
        plane = np.stack((u, v), axis=1)  # world → in-plane coordinates
        offsets = np.asarray(self.tip) - start
        tip = offsets @ plane
        path_error = path.distance(offsets)
        a, b = (float(x) for x in path.size)
        corners = np.array([[0.0, 0.0], [a, 0.0], [a, b], [0.0, b]])
        to_corner = np.linalg.norm(tip[:, None, :] - corners[None], axis=2).min(axis=1)
        straight = (np.asarray(self.phase_t) >= self.settle) & (
            to_corner > path.corner_radius + self.corner_margin
        )
        tilt = np.arccos(np.clip(np.asarray(self.axis) @ -normal, -1.0, 1.0))
        error = np.asarray(self.push) - self.force
        truth = np.asarray(self.contact) - self.force
        out: dict[str, Any] = {
            "wipe_time_s": float(self.phase_t[-1]),
            "straight_fraction": float(straight.mean()),
            "path_error_mm": 1e3 * float(path_error.max()),
            "tilt_deg": math.degrees(float(tilt.max())),
            "force_peak_error_whole_N": float(np.abs(error).max()),
        }
        if straight.any():
            out["force_mean_N"] = float(np.asarray(self.push)[straight].mean())
            out["force_rms_error_N"] = float(np.sqrt(np.mean(error[straight] ** 2)))
            out["force_peak_error_N"] = float(np.abs(error[straight]).max())
            out["contact_rms_error_N"] = float(np.sqrt(np.mean(truth[straight] ** 2)))
            out["contact_peak_error_N"] = float(np.abs(truth[straight]).max())
        max_rms, max_peak, max_path, max_tilt = self.bounds
        out["passed"] = bool(
            result.outcome == "success"
            and straight.any()
            and out["force_rms_error_N"] < max_rms
            and out["force_peak_error_N"] < max_peak
            and out["path_error_mm"] < 1e3 * max_path
            and out["tilt_deg"] < math.degrees(max_tilt)
        )
        return out


__all__ = ["FORCE_PEAK_FRACTION", "FORCE_RMS_FRACTION", "WipingMetrics"]
