"""Orientation of a frame in the world frame."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.tasks.frame import ANGULAR_AXES, FrameTask, declare_frame_task

if TYPE_CHECKING:
    import pinocchio as pin
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")


class OrientationTask(FrameTask):
    """Orientation of a frame in the world frame: the angular axes of a FrameTask.

    The target may be a 3×3 rotation matrix (frame to world), a pin.SE3 or a 4×4.
    """

    kind = "orientation"
    default_axes = ANGULAR_AXES

    def _as_target(self, target: pin.SE3 | npt.ArrayLike) -> pin.SE3:
        if not isinstance(target, pin.SE3) and checks.shape_of(target) == (3, 3):
            matrix = np.eye(4)
            matrix[:3, :3] = np.asarray(target, dtype=np.float64)
            target = matrix
        return super()._as_target(target)

    def set_target_rotation(self, rotation: npt.ArrayLike) -> None:
        """Target rotation (frame to world) of the frame."""
        self.set_target(rotation)


declare_frame_task("orientation", OrientationTask, "orientation of a frame")

__all__ = ["OrientationTask"]
