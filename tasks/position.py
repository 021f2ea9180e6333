"""Position of a frame origin in the world frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.tasks.frame import LINEAR_AXES, FrameTask, declare_frame_task

if TYPE_CHECKING:
    import pinocchio as pin
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")


class PositionTask(FrameTask):
    """Position of a frame's origin in the world frame [m]: the linear axes of a FrameTask.

    The target may be a 3-vector (position in the world frame [m]), a pin.SE3 or a 4×4.
    """

    kind = "position"
    default_axes = LINEAR_AXES

    def _as_target(self, target: pin.SE3 | npt.ArrayLike) -> pin.SE3:
        if not isinstance(target, pin.SE3) and checks.shape_of(target) == (3,):
            position = checks.finite_vector(f"task {self.name!r} target", target, 3)
            return pin.SE3(np.eye(3), position)
        return super()._as_target(target)


declare_frame_task("position", PositionTask, "position of a frame")

__all__ = ["PositionTask"]
