"""Orientation of a frame in the world frame."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.tasks.frame import ANGULAR_AXES, FrameTask


class OrientationTask(FrameTask):
    """Orientation of a frame in the world frame: the angular axes of a FrameTask."""

    kind = "orientation"
    default_axes = ANGULAR_AXES

    def __init__(self, frame: str, target: npt.ArrayLike | pin.SE3 | None = None, **kwargs: object) -> None:
        axes = kwargs.pop("axes", None)
        if axes is not None and any(a not in ANGULAR_AXES for a in axes):  # type: ignore[union-attr]
            raise ConfigurationError(f"OrientationTask axes must be among {list(ANGULAR_AXES)}, got {axes}")
        rotation_target = None
        if target is not None and not isinstance(target, pin.SE3) and np.asarray(target).shape == (3, 3):
            rotation_target, target = target, None
        super().__init__(frame, target, axes=axes, **kwargs)  # type: ignore[arg-type]
        if rotation_target is not None:
            matrix = np.eye(4)
            matrix[:3, :3] = rotation_target
            self.set_target(matrix)

    def set_target_rotation(self, rotation: npt.ArrayLike) -> None:
        """Target rotation (frame to world) of the frame."""
        matrix = np.eye(4)
        matrix[:3, :3] = np.asarray(rotation, dtype=np.float64)
        self.set_target(matrix)


__all__ = ["OrientationTask"]
