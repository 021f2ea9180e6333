"""Operational tasks: each computes its error, Jacobian, drift and reference (``TaskTerms``)."""

from wbcf.tasks.contact_force import ContactForceTask
from wbcf.tasks.frame import AXES, FrameTask
from wbcf.tasks.joint import JointTask
from wbcf.tasks.orientation import OrientationTask
from wbcf.tasks.pose import PoseTask
from wbcf.tasks.position import PositionTask
from wbcf.tasks.posture import PostureTask
from wbcf.tasks.task import Gains, Task, TaskTerms, pd_reference

__all__ = [
    "AXES",
    "ContactForceTask",
    "FrameTask",
    "Gains",
    "JointTask",
    "OrientationTask",
    "PoseTask",
    "PositionTask",
    "PostureTask",
    "Task",
    "TaskTerms",
    "pd_reference",
]
