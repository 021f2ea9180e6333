"""The task-graph parameters most tasks share, declared once (units, ranges, defaults): for the
files, ``wbcf list`` and the constructors' checks (the ranges of wbcf.checks: STIFFNESS, ...)."""

from __future__ import annotations

from wbcf import checks
from wbcf.graph.schema import Param

#: The controlled frame.
FRAME = Param("frame", "text", doc="the controlled frame")
#: Stiffness k_p [1/s²].
KP = Param("kp", dimension="stiffness", default=100.0, bounds=checks.STIFFNESS)
#: Damping k_d [1/s], > 0 (default critical, 2√kp).
KD = Param("kd", dimension="rate", default=None, bounds=checks.DAMPING, doc="default 2√kp")
#: Saturation of the approach speed [m/s] (8.17).
MAX_SPEED = Param("max_speed", dimension="speed", default=None, bounds=checks.LINEAR_SPEED)
MAX_LINEAR_SPEED = Param(
    "max_linear_speed", dimension="speed", default=None, bounds=checks.LINEAR_SPEED
)
#: Saturation of the approach rate [rad/s].
MAX_ANGULAR_SPEED = Param(
    "max_angular_speed", dimension="angular_speed", default=None, bounds=checks.ANGULAR_SPEED
)
#: Saturation of the joint speeds of a joint task [rad/s].
V_MAX = Param(
    "v_max", dimension="angular_speed", default=None, bounds=checks.POSITIVE.with_unit("rad/s")
)
#: The speed limits a task's options may name (wbcf.tasks.task.Task), by name.
SPEEDS = {p.name: p for p in (MAX_SPEED, MAX_LINEAR_SPEED, MAX_ANGULAR_SPEED, V_MAX)}
#: Weight of the task's rows inside its level.
WEIGHT = Param("weight", default=1.0, bounds=checks.WEIGHT)
#: The declared options of a task that takes LinearOptions (wbcf.tasks.task): kp, kd,
#: max_speed and weight (its name is every entry's).
LINEAR_OPTIONS = (KP, KD, MAX_SPEED, WEIGHT)
#: A point a task drives a point of the robot to, in the world frame [m] (default: where it is
#: when the task is first computed).
POINT_TARGET = Param("target", "vector", "length", default=None, size=3, doc="default: where it is")
#: A path moving the task's target from where its frame is when its phase starts.
PATH = Param(
    "path",
    "mapping",
    default=None,
    argument=False,
    doc="a path mapping (type: spiral|rectangle|line)",
)

__all__ = [
    "FRAME",
    "KD",
    "KP",
    "LINEAR_OPTIONS",
    "MAX_ANGULAR_SPEED",
    "MAX_LINEAR_SPEED",
    "MAX_SPEED",
    "PATH",
    "POINT_TARGET",
    "SPEEDS",
    "V_MAX",
    "WEIGHT",
]
