"""Operational tasks: each computes its error, Jacobian, drift and reference (``TaskTerms``).

:class:`VisualServoTask` is imported on first use (PEP 562): it brings the vision package,
which the other tasks and the task-graph registry (``wbcf list``, ``wbcf validate``) do not use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbcf._lazy import lazy_attributes
from wbcf.tasks.com import ComTask
from wbcf.tasks.contact_force import ContactForceTask
from wbcf.tasks.cylinder_rim import CylinderRimTask
from wbcf.tasks.distance import DistanceTask
from wbcf.tasks.frame import AXES, FrameTask
from wbcf.tasks.joint import JointTask
from wbcf.tasks.line import LineVelocityTask, PointOnLineTask
from wbcf.tasks.orientation import OrientationTask
from wbcf.tasks.plane import PlaneAlignmentTask, PlaneTask
from wbcf.tasks.point import CoincidentPointTask
from wbcf.tasks.pose import PoseTask
from wbcf.tasks.position import PositionTask
from wbcf.tasks.posture import PostureTask
from wbcf.tasks.task import Gains, Task, TaskTerms, pd_reference

if TYPE_CHECKING:
    from wbcf.tasks.visual_servo import VisualServoTask

__getattr__, __dir__ = lazy_attributes(globals(), {"VisualServoTask": "wbcf.tasks.visual_servo"})


__all__ = [
    "AXES",
    "CoincidentPointTask",
    "ComTask",
    "ContactForceTask",
    "CylinderRimTask",
    "DistanceTask",
    "FrameTask",
    "Gains",
    "JointTask",
    "LineVelocityTask",
    "OrientationTask",
    "PlaneAlignmentTask",
    "PlaneTask",
    "PointOnLineTask",
    "PoseTask",
    "PositionTask",
    "PostureTask",
    "Task",
    "TaskTerms",
    "VisualServoTask",
    "pd_reference",
]
