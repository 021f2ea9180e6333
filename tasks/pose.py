"""6-D pose of a frame (or any subset of its axes)."""

from __future__ import annotations

from wbcf.tasks.frame import FrameTask, declare_frame_task


class PoseTask(FrameTask):
    """6-D placement of a frame (or any subset of its axes): see :class:`FrameTask`."""

    kind = "pose"


declare_frame_task("pose", PoseTask, "6-D pose of a frame (or a subset of axes)")

__all__ = ["PoseTask"]
