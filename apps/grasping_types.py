"""The task-graph entry types of rim grasping (apps/grasping_graph.py): the cup cell built per
seed, two rim tasks that read the perceived cup, the grasp's metrics. The registry finds them
through the ``wbcf.graph_entries`` entry points (pyproject.toml); the builders are imported when
first used (they bring the simulation). The gripper's phase key and the ``grasped`` condition
are the graph layer's (wbcf/graph/gripper.py).
"""

from __future__ import annotations

import math
from typing import Any

from wbcf.graph.schema import EntryType, Param
from wbcf.tasks.params import KD as _KD
from wbcf.tasks.params import KP as _KP
from wbcf.tasks.params import MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED
from wbcf.tasks.params import MAX_SPEED as _MAX_SPEED
from wbcf.tasks.params import WEIGHT as _WEIGHT

#: The cup's ranges per seed: rim radius r (the wall's mid-line) [m], height [m], mass [kg],
#: the centre of its base on the table (x, y) [m], yaw [rad] (apps/grasping.py draws from them).
CUP_RANGES: dict[str, tuple[float, float]] = {
    "radius": (0.035, 0.05),
    "height": (0.08, 0.12),
    "mass": (0.1, 0.4),
    "x": (0.64, 0.72),
    "y": (-0.08, 0.0),
    "yaw": (-math.pi, math.pi),
}


def _lazy(name: str) -> str:
    return f"wbcf.apps.grasping_graph:{name}"


def _phase(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The rim tasks read the perceived cup and the run's grasp from the phase's context."""
    return {"ctx": ctx}


def _range(name: str, dimension: str, low: float, high: float, doc: str) -> Param:
    return Param(
        name, "vector", dimension, default=list(CUP_RANGES[name]), size=2, low=low, high=high,
        doc=f"{doc}: uniform in [low, high] by the run's seed",
    )  # fmt: skip


_FRAME = Param("frame", "text", default="tool/tcp", doc="the gripper's tool-centre point")
_SITE = Param("site", "text", default="cup_top", doc="the scene's site of the cup's rim circle")

ENTRIES = (
    EntryType(
        "cup_table",
        "scene",
        (
            _range("radius", "length", 0.027, 0.1, "the rim (wall mid-line) radius"),
            _range("height", "length", 0.03, 0.3, "the cup's height"),
            _range("mass", "none", 0.01, 5.0, "its mass [kg]"),
            _range("x", "length", 0.36, 0.96, "its base centre's x on the table"),
            _range("y", "length", -0.37, 0.33, "its base centre's y on the table"),
            _range("yaw", "angle", -math.pi, math.pi, "its turn about the vertical"),
        ),
        _lazy("cup_table_scene"),
        "a table with a cup (a ring of 40 boxes on a base) drawn and placed by the seed",
    ),
    EntryType(
        "rim_pose",
        "task",
        (
            _FRAME,
            _SITE,
            Param(
                "offset",
                dimension="length",
                default=0.0,
                low=-1.0,
                high=1.0,
                doc="along the cup's axis (up) from the grasp pose",
            ),
            _KP,
            _KD,
            MAX_LINEAR_SPEED,
            MAX_ANGULAR_SPEED,
            _WEIGHT,
        ),
        _lazy("rim_pose"),
        "the run's rim grasp pose (closest to the tool's start), moved along the cup's axis",
        context=_phase,
    ),
    EntryType(
        "rim_grasp",
        "task",
        (_FRAME, _SITE, _KP, _KD, _MAX_SPEED, MAX_ANGULAR_SPEED, _WEIGHT),
        _lazy("rim_grasp"),
        "the rim constraints of §8.6.1 on the perceived cup at the run's grasp angle",
        context=_phase,
    ),
    EntryType(
        "rim_grasp",
        "metrics",
        (
            _FRAME,
            Param("body", "text", default="cup", doc="the cup's body in the plant"),
            _SITE,
            Param(
                "descend_phase", "text", default="descend", doc="ends with the jaws open on the rim"
            ),
            Param("close_phase", "text", default="close", doc="ends with the jaws closed"),
            Param("hold_phase", "text", default="hold"),
            Param("lift", dimension="length", low=0.0, doc="e.g. ${lift}"),
            Param("hold", dimension="time", low=0.0, doc="e.g. ${hold}"),
            Param("max_grasp_error", dimension="length", default=1e-3, low=0.0),
            Param("max_grasp_angle", dimension="angle", default=math.radians(1.0), low=0.0),
            Param("lift_tolerance", dimension="length", default=5e-3, low=0.0),
            Param("max_slip", dimension="length", default=2e-3, low=0.0, doc="over the hold"),
        ),
        _lazy("RimGraspMetrics"),
        "grasp pose vs the §8.6.1 set, cup rise and slip in the jaws (plant truth)",
    ),
)

__all__ = ["CUP_RANGES", "ENTRIES"]
