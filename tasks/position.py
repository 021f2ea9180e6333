"""Position of a frame origin in the world frame."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.tasks.frame import LINEAR_AXES, FrameTask


class PositionTask(FrameTask):
    """Position of a frame's origin in the world frame [m]: the linear axes of a FrameTask."""

    kind = "position"
    default_axes = LINEAR_AXES

    def __init__(self, frame: str, target: npt.ArrayLike | pin.SE3 | None = None, **kwargs: object) -> None:
        axes = kwargs.pop("axes", None)
        if axes is not None and any(a not in LINEAR_AXES for a in axes):  # type: ignore[union-attr]
            raise ConfigurationError(f"PositionTask axes must be among {list(LINEAR_AXES)}, got {axes}")
        position_target = None
        if target is not None and not isinstance(target, pin.SE3) and np.asarray(target).shape == (3,):
            position_target, target = target, None
        super().__init__(frame, target, axes=axes, **kwargs)  # type: ignore[arg-type]
        if position_target is not None:
            self.set_target_position(position_target)


__all__ = ["PositionTask"]
