"""The task-graph entry types of teach and replay (apps/teach.py): the ``teach_replay``
task, the ``replay_done`` condition and the ``teach_and_replay`` metric. The registry finds
them through the ``wbcf.graph_entries`` entry points (pyproject.toml); the builders are
imported when first used.
"""

from __future__ import annotations

import math
from typing import Any

from wbcf.graph.schema import EntryType, Param
from wbcf.tasks.params import WEIGHT


def _lazy(name: str) -> str:
    return f"wbcf.apps.teach:{name}"


def _context(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The task films and replays through the graph's cameras (ctx.vision)."""
    return {"vision": getattr(ctx, "vision", None), "ctx": ctx}


_DWELL = Param("dwell", dimension="time", default=0.0, low=0.0, high=3600.0)


def _length(name: str, default: float, doc: str = "") -> Param:
    return Param(
        name, dimension="length", default=default, low=0.0, low_open=True, high=2.0, doc=doc
    )


ENTRIES = (
    EntryType(
        "teach_replay",
        "task",
        (
            Param("marker", "text", doc="the tool's marker (markers:), on a robot frame"),
            Param("camera", "text", doc="the stereo rig that films and replays (cameras:)"),
            Param("play", "bool", default=True, doc="follow the recording; false: its start"),
            Param("recording", "text", default=None, doc="a recording file (default: film one)"),
            Param(
                "recording_noise",
                default=None,
                low=0.0,
                high=100.0,
                doc="pixel noise of the filming [px] (default: the camera's)",
            ),
            Param("miss_rate", default=0.02, low=0.0, high=0.5, doc="detector misses per frame"),
            Param("miss_frames", "int", default=3, low=1, high=100, doc="longest miss burst"),
            Param("window", dimension="time", default=0.1, low=0.005, high=2.0),
            Param(
                "max_gap",
                dimension="time",
                default=0.5,
                low=0.0,
                high=10.0,
                doc="missed frames up to this long are bridged",
            ),
            Param("start", "vector", "length", default=[0.55, -0.25], size=2, doc="line 1, x y"),
            _length("table_height", 0.3),
            _length("line_length", 0.18),
            Param("sphere_center", "vector", "length", default=[0.72, 0.17], size=2, doc="x y"),
            _length("sphere_radius", 0.1),
            Param("arc", dimension="angle", default=math.radians(70), low=0.0, high=math.pi),
            Param("speed", dimension="speed", default=0.08, low=1e-3, high=1.0),
            Param("turn", dimension="angle", default=math.radians(25), low=0.0, high=math.pi),
            Param("rest", dimension="time", default=0.4, low=0.05, high=10.0),
            Param("spread", default=0.15, low=0.0, high=0.9, doc="relative spread per seed"),
            Param("kp", dimension="rate", default=1.0, low=0.0, low_open=True, high=1e3),
            Param("k1", dimension="rate", default=0.5, low=0.0, high=1e3),
            Param("kv", dimension="rate", default=10.0, low=0.0, low_open=True, high=1e4),
            Param("hold_kd", dimension="rate", default=10.0, low=0.0, low_open=True, high=1e3),
            Param("rotation", "text", default="known", choices=("known", "estimated")),
            Param("smoothing", dimension="time", default=0.0, low=0.0, high=10.0),
            WEIGHT,
        ),
        _lazy("teach_replay"),
        "6DVS of the tool's marker along a demonstration filmed by the rig (§7.3.1)",
        context=_context,
        naming="teach_replay:{marker}",
    ),
    EntryType(
        "replay_done",
        "condition",
        (Param("task", "text", doc="a teach_replay task of the phase"), _DWELL),
        _lazy("ReplayDone"),
        "a teach_replay task has replayed its whole recording",
    ),
    EntryType(
        "teach_and_replay",
        "metrics",
        (
            Param("task", "text", doc="the teach_replay task"),
            Param("marker", "text", doc="the tool's marker"),
            Param("phase", "text", default="replay"),
            Param("max_median_position", dimension="length", default=0.002, low=0.0),
            Param("max_median_rotation", dimension="angle", default=math.radians(1), low=0.0),
            Param("max_position", dimension="length", default=0.005, low=0.0),
            Param("max_rotation", dimension="angle", default=math.radians(3), low=0.0),
        ),
        _lazy("TeachMetrics"),
        "the tool marker's true pose against the demonstration's, and torque smoothness",
    ),
)

__all__ = ["ENTRIES"]
