"""Video off the control path: the loop captures states, a worker process draws them.

:class:`VideoFrames` is a frame hook of the closed loop (:class:`wbcf.loop.Hook`): at each
video period it keeps what a picture of the plant needs — the positions of every joint
(``qpos``) and of the mocap bodies — and how many frames of the video that state stands for
(the same picture repeated when the control period is longer than a frame; the video plays in
simulated real time, :math:`\\lfloor T \\cdot \\text{fps} \\rfloor + 1` frames after a
duration :math:`T`, as :class:`wbcf.sim.VideoRecorder` writes them). A worker process
(``spawn``: nothing of the parent's GL or threads is inherited) holds its own copy of the
model, computes the kinematics of each state, draws it offscreen (``mujoco.Renderer``) and
encodes it (imageio's ffmpeg, H.264) as it comes, while the simulation runs: on a machine with
two cores the simulation no longer waits for the pictures. The file is written under a
temporary name and moved to its place when complete (:func:`wbcf.outputs.atomic`); Ctrl-C in
the run still finishes the frames captured so far (the worker ignores SIGINT).

:attr:`VideoFrames.timing` tells where the time went: ``capture_s`` on the control path,
``render_s`` drawing and encoding in the worker, ``wait_s`` the run waited for the worker
after its last tick.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco

from wbcf.errors import ConfigurationError, NotFoundError, WbcfError
from wbcf.outputs import atomic

if TYPE_CHECKING:
    from wbcf.loop import ClosedLoop, Tick


class VideoError(WbcfError):
    """The render worker failed (the message has its error)."""


def camera_id(model: mujoco.MjModel, camera: str | int | None) -> int:
    """A camera of the model by name or id (-1: MuJoCo's free camera, for None).

    Raises:
        NotFoundError: not a camera of the model (the message lists them).
    """
    names = [model.camera(i).name for i in range(model.ncam)]
    if camera is None:
        return -1
    if isinstance(camera, str):
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            raise NotFoundError(camera, names, where="the plant's cameras")
        return int(cam)
    if not -1 <= int(camera) < model.ncam:
        raise NotFoundError(str(camera), names, where="the plant's cameras")
    return int(camera)


def _render(
    model: mujoco.MjModel,
    path: str,
    fps: float,
    size: tuple[int, int],
    camera: int,
    states: Any,
    done: Any,
) -> None:
    """The worker: draw and encode each state of ``states`` (qpos, mocap_pos, mocap_quat,
    repeat) until None, then send ``{"frames", "render_s"}`` (or ``{"error"}``) on ``done``."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's: it finishes the video
    frames, busy = 0, 0.0
    try:
        import imageio.v2 as imageio

        width, height = size
        visual = model.vis.global_
        visual.offwidth = max(int(visual.offwidth), width)
        visual.offheight = max(int(visual.offheight), height)
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, height, width)
        writer = imageio.get_writer(path, format="FFMPEG", fps=fps, macro_block_size=2)
        try:
            while (state := states.get()) is not None:
                start = time.perf_counter()
                qpos, mocap_pos, mocap_quat, repeat = state
                data.qpos[:] = qpos
                data.mocap_pos[:] = mocap_pos
                data.mocap_quat[:] = mocap_quat
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                image = renderer.render()
                for _ in range(repeat):
                    writer.append_data(image)
                frames += repeat
                busy += time.perf_counter() - start
        finally:
            writer.close()
            renderer.close()
    except Exception as error:  # the parent raises it as a VideoError
        done.send({"error": f"{type(error).__name__}: {error}", "frames": frames})
        return
    done.send({"frames": frames, "render_s": busy})


class VideoFrames:
    """An mp4 of a closed-loop run, drawn in a worker process (see the module docstring): a
    hook of :class:`wbcf.loop.ClosedLoop` (its ``start``, ``frame`` and ``finish``).

    Args:
        path: the file (``.mp4``); its folder is created if needed.
        camera: a camera name or id of the plant's model, or None for MuJoCo's free camera.
        fps: frame rate [1/s].
        width, height: image size [px], even.

    Attributes:
        frames: frames captured so far (repeats included).
        timing: ``capture_s``, ``render_s``, ``wait_s`` [s] (see the module docstring), after
            the run.

    Raises:
        ConfigurationError: bad fps or size, or (at the run's start) no offscreen GL backend.
        NotFoundError: ``camera`` is not a camera of the model (at the run's start).
        VideoError: the worker failed (at the run's end).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        camera: str | int | None = None,
        fps: float = 30,
        width: int = 640,
        height: int = 480,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ConfigurationError(f"fps must be finite and > 0, got {fps!r}")
        for name, value in (("width", width), ("height", height)):
            if int(value) != value or value <= 0 or value % 2:
                raise ConfigurationError(f"{name} must be a positive even integer, got {value!r}")
        self.path, self.camera, self.fps = Path(path), camera, float(fps)
        self.size = (int(width), int(height))
        self.frames = 0
        self.timing = {"capture_s": 0.0, "render_s": 0.0, "wait_s": 0.0}
        self._worker: Any = None
        self._states: Any = None
        self._done: Any = None
        self._file: Any = None
        self._plant: Any = None
        self._t0 = 0.0

    def start(self, loop: ClosedLoop) -> str | None:
        """Start the worker and capture the first frame: the state the run starts from."""
        from wbcf.sim import ensure_offscreen_gl

        plant = loop.plant
        camera = camera_id(plant.model, self.camera)
        ensure_offscreen_gl()  # in the parent: the worker inherits MUJOCO_GL; errors come now
        self._file = atomic(self.path)
        tmp = self._file.__enter__()
        context = multiprocessing.get_context("spawn")
        self._states = context.Queue()
        self._done, done = context.Pipe(duplex=False)
        self._worker = context.Process(
            target=_render,
            args=(plant.model, str(tmp), self.fps, self.size, camera, self._states, done),
            name="wbcf-video",
            daemon=True,
        )
        self._worker.start()
        done.close()
        self._plant, self._t0 = plant, plant.time
        self._capture()
        return None

    def _capture(self) -> None:
        """Send the plant's state for every frame due since the last one."""
        plant = self._plant
        due = math.floor((plant.time - self._t0) * self.fps + 1e-6) + 1
        if due <= self.frames:
            return
        d, repeat = plant.data, due - self.frames
        self._states.put((d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy(), repeat))
        self.frames = due

    def frame(self, tick: Tick) -> None:
        start = time.perf_counter()
        self._capture()
        self.timing["capture_s"] += time.perf_counter() - start

    def finish(self, loop: ClosedLoop) -> None:
        """Wait for the worker to draw what was captured, and move the file to its place."""
        if self._worker is None:
            return
        start = time.perf_counter()
        worker, self._worker = self._worker, None
        self._states.put(None)
        report: dict[str, Any] = {"error": "the render worker ended without a report"}
        try:
            report = self._done.recv()  # EOF if the worker died: its end of the pipe closed
        except EOFError:
            pass
        worker.join()
        self._states.close()
        self._done.close()
        self.timing["wait_s"] = time.perf_counter() - start
        self.timing["render_s"] = float(report.get("render_s", 0.0))
        if "error" in report:
            error = VideoError(f"video {self.path}: {report['error']}")
            self._file.__exit__(VideoError, error, None)  # the temporary file is removed
            raise error
        self._file.__exit__(None, None, None)


__all__ = ["VideoError", "VideoFrames", "camera_id"]
