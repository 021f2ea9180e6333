"""6-D pose of a frame (or any subset of its axes)."""

from __future__ import annotations

from wbcf.tasks.frame import FrameTask


class PoseTask(FrameTask):
    """6-D placement of a frame (or any subset of its axes): see :class:`FrameTask`."""

    kind = "pose"


__all__ = ["PoseTask"]
