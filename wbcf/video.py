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
``render_s`` drawing and encoding in the workers, ``wait_s`` the run waited for them after its
last tick, ``workers`` how many drew (a second one takes half of what is left when the run
ends). The pictures are drawn with a :class:`Look` made for a software rasterizer
(:data:`SOFTWARE`: no shadows, reflections, skybox or multisampling, 14× less CPU a frame than
MuJoCo's own look on llvmpipe).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco

from wbcf.errors import ConfigurationError, NotFoundError, WbcfError
from wbcf.outputs import atomic

if TYPE_CHECKING:
    from wbcf.loop import ClosedLoop, Tick


class VideoError(WbcfError):
    """The render worker failed (the message has its error)."""


#: Settings of the H.264 encoder (libx264 through imageio's ffmpeg): the ``veryfast`` preset
#: encodes a frame in about a third of the default's time here, the files a little larger.
ENCODER = ("-preset", "veryfast")
#: Lossless H.264 (``-qp 0``): the same image gives the same decoded frame wherever it is in
#: a stream (large files; for tests).
LOSSLESS = ("-preset", "ultrafast", "-qp", "0")


@dataclass(frozen=True)
class Look:
    """How a video's pictures are drawn (what the rasterizer does per frame) and encoded.

    Without a GPU (EGL on Mesa's llvmpipe, or OSMesa) every pixel costs CPU time; the defaults
    (:data:`SOFTWARE`) are the cheapest measured that still show the robot, the tool and the
    workpiece clearly (bench/bench_render.py ``--looks``, the peg-in-hole scene at 640 × 480,
    CPU time per frame on this 2-core machine: MuJoCo's own look 274 ms, no multisampling
    180 ms, no shadows either 30 ms, no reflections either 20 ms): no shadows, no reflection of
    the floor, no skybox, no multisampling. With ``shadows=True`` the map is 1024² (51 ms a
    frame; MuJoCo's is 4096²).

    Attributes:
        shadows: the lights cast shadows (MuJoCo's ``mjRND_SHADOW``).
        shadow_size: the shadow map's side [px] (``visual/quality/shadowsize``).
        reflections: reflective materials mirror the scene (``mjRND_REFLECTION``: one more
            pass of the whole scene per reflecting geom).
        skybox: the skybox texture, if the model has one (``mjRND_SKYBOX``).
        samples: multisampling of the offscreen buffer (``visual/quality/offsamples``; 0: none).
        encoder: ffmpeg's output options for libx264 (:data:`ENCODER`: imageio's quality, CRF
            25; with ``-qp`` or ``-crf`` among them, that quality instead; :data:`LOSSLESS`).
    """

    shadows: bool = False
    shadow_size: int = 1024
    reflections: bool = False
    skybox: bool = False
    samples: int = 0
    encoder: tuple[str, ...] = ENCODER

    def prepare(self, model: mujoco.MjModel, width: int, height: int) -> None:
        """Set what the GL context reads from the model when it is made (its offscreen
        buffer's size and samples, the shadow map's size): ``model`` must be the renderer's
        own copy (the plant's model stays as it is)."""
        visual = model.vis
        visual.global_.offwidth = max(int(visual.global_.offwidth), width)
        visual.global_.offheight = max(int(visual.global_.offheight), height)
        visual.quality.shadowsize = int(self.shadow_size)
        visual.quality.offsamples = int(self.samples)

    def apply(self, scene: mujoco.MjvScene) -> None:
        """Set the rendering flags of a renderer's scene (kept from frame to frame)."""
        flags = scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.reflections)
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = int(self.skybox)

    def renderer(self, model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
        """A ``mujoco.Renderer`` of ``width`` × ``height`` drawing with this look, on a copy of
        ``model`` (its visual settings are changed, nothing else)."""
        import copy

        own = copy.copy(model)
        self.prepare(own, width, height)
        renderer = mujoco.Renderer(own, height, width)
        self.apply(renderer.scene)
        # a first picture, thrown away: a fresh context draws its first one a little apart
        # (the floor's horizon) and slower; the workers draw it while they wait
        data = mujoco.MjData(own)
        mujoco.mj_kinematics(own, data)
        mujoco.mj_camlight(own, data)
        renderer.update_scene(data)
        renderer.render()
        return renderer


#: The look of videos: cheap for a software rasterizer (see :class:`Look`).
SOFTWARE = Look()
#: MuJoCo's own look (4096² shadow map, reflections, skybox, 4× multisampling).
FULL = Look(shadows=True, shadow_size=4096, reflections=True, skybox=True, samples=4)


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


#: The wall time [s] a second worker takes to start drawing (spawn, imports, GL context), as
#: measured here: counted against a split when the second worker is not ready yet (it starts
#: with the run and is ready after that long).
SPAWN_S = 1.5
#: The fewest states worth a second worker.
MIN_SPLIT = 20


class _Orphaned(Exception):
    """The run's process is gone: the worker ends without finishing its file."""


def _next(states: Any) -> Any:
    """The next state of the queue; :class:`_Orphaned` if the run's process died."""
    import queue

    while True:
        try:
            return states.get(timeout=1.0)
        except queue.Empty:
            parent = multiprocessing.parent_process()
            if parent is not None and not parent.is_alive():
                raise _Orphaned from None


def writer(path: str | os.PathLike[str], fps: float, encoder: tuple[str, ...] = ENCODER) -> Any:
    """imageio's H.264 writer of a video file with ffmpeg's output options ``encoder`` (see
    :attr:`Look.encoder`)."""
    import imageio.v2 as imageio

    own_quality = "-qp" in encoder or "-crf" in encoder
    return imageio.get_writer(
        str(path),
        format="FFMPEG",
        fps=fps,
        macro_block_size=2,
        quality=None if own_quality else 5,
        output_params=list(encoder),
    )


def _render(
    model: mujoco.MjModel,
    path: str,
    fps: float,
    size: tuple[int, int],
    camera: int,
    look: Look,
    states: Any,
    done: Any,
    shared: Any,
) -> None:
    """A worker: draw and encode each state of ``states`` (index, qpos, mocap_pos, mocap_quat,
    repeat) until None, skipping those at or after index ``shared[1]`` (another worker's);
    ``shared[0]`` counts the states drawn, ``shared[2]`` the time drawing them, ``shared[3]``
    is 1 once the worker is ready to draw (its GL context and encoder made). Then send
    ``{"frames", "render_s"}`` (or ``{"error"}``) on ``done``."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's: it finishes the video
    # llvmpipe rasterizes on as many threads as there are cores: one here, so that a worker
    # takes one core and leaves the other to the simulation (after the run, two workers, two
    # cores); read when the GL context is made, below (a value set by the user is kept)
    os.environ.setdefault("LP_NUM_THREADS", "1")
    frames, busy = 0, 0.0
    try:
        width, height = size
        data = mujoco.MjData(model)
        renderer = look.renderer(model, width, height)
        out = writer(path, fps, look.encoder)
        with shared.get_lock():
            shared[3] = 1.0
        try:
            while (state := _next(states)) is not None:
                index, qpos, mocap_pos, mocap_quat, repeat = state
                with shared.get_lock():
                    if index >= shared[1]:
                        continue
                start = time.perf_counter()
                data.qpos[:] = qpos
                data.mocap_pos[:] = mocap_pos
                data.mocap_quat[:] = mocap_quat
                # what a picture needs (mj_forward also collides and solves: not drawn)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_comPos(model, data)
                mujoco.mj_camlight(model, data)
                mujoco.mj_tendon(model, data)
                renderer.update_scene(data, camera=camera)
                image = renderer.render()
                for _ in range(repeat):
                    out.append_data(image)
                frames += repeat
                busy += time.perf_counter() - start
                with shared.get_lock():
                    shared[0], shared[2] = index + 1, busy
        finally:
            out.close()
            renderer.close()
    except _Orphaned:
        Path(path).unlink(missing_ok=True)
        return
    except Exception as error:  # the parent raises it as a VideoError
        done.send({"error": f"{type(error).__name__}: {error}", "frames": frames})
        return
    done.send({"frames": frames, "render_s": busy})


def concatenate(parts: list[Path], path: Path) -> None:
    """Join H.264 mp4 files of the same encoder settings into ``path``, without re-encoding
    (ffmpeg's concat demuxer, streams copied)."""
    import subprocess

    import imageio_ffmpeg

    listing = path.with_suffix(".txt")
    listing.write_text("".join(f"file '{p.resolve()}'\n" for p in parts))
    try:
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-v", "error", "-f", "concat"]
        command += ["-safe", "0", "-i", str(listing), "-c", "copy", str(path)]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise VideoError(f"video {path}: joining its parts failed: {done.stderr.strip()}")
    finally:
        listing.unlink(missing_ok=True)


class _Worker:
    """A render worker process, its state queue and its report pipe."""

    def __init__(self, args: tuple[Any, ...], path: Path, shared: Any) -> None:
        context = multiprocessing.get_context("spawn")
        self.path, self.shared = path, shared  # kept: the child reads it after the start
        self.states = context.Queue()
        self.done, done = context.Pipe(duplex=False)
        self.process = context.Process(
            target=_render,
            args=(*args[:1], str(path), *args[1:], self.states, done, shared),
            name="wbcf-video",
            daemon=True,
        )
        self.process.start()
        done.close()

    def report(self) -> dict[str, Any]:
        """Its report, once its states are drawn (None sent), and the process joined."""
        report: dict[str, Any] = {"error": "the render worker ended without a report"}
        try:
            report = self.done.recv()  # EOF if the worker died: its end of the pipe closed
        except EOFError:
            pass
        self.process.join()
        self.states.close()
        self.done.close()
        return report


class VideoFrames:
    """An mp4 of a closed-loop run, drawn in a worker process (see the module docstring): a
    hook of :class:`wbcf.loop.ClosedLoop` (its ``start``, ``frame`` and ``finish``).

    When the run ends before the worker has drawn what was captured (a software rasterizer
    draws slower than the loop simulates), a second worker draws the second half of the rest
    into a second file while the first finishes the first half, and the two files are joined
    (without re-encoding): the core the loop ran on is no longer idle. The second worker starts
    with the run (its spawn, imports and GL context off the end's critical path) and waits; it
    is given states only when that saves time (:data:`MIN_SPLIT` states or more, after
    :data:`SPAWN_S` if it is not ready yet).

    Args:
        path: the file (``.mp4``); its folder is created if needed.
        camera: a camera name or id of the plant's model, or None for MuJoCo's free camera.
        fps: frame rate [1/s].
        width, height: image size [px], even.
        look: how the pictures are drawn (:class:`Look`; default :data:`SOFTWARE`).
        workers: at most this many workers (1: never a second one).

    Attributes:
        frames: frames captured so far (repeats included).
        timing: ``capture_s``, ``render_s`` (both workers' drawing and encoding), ``wait_s``
            [s] (see the module docstring), and ``workers`` (1 or 2), after the run.

    Raises:
        ConfigurationError: bad fps, size or workers, or (at the run's start) no offscreen GL
            backend.
        NotFoundError: ``camera`` is not a camera of the model (at the run's start).
        VideoError: a worker failed (at the run's end).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        camera: str | int | None = None,
        fps: float = 30,
        width: int = 640,
        height: int = 480,
        look: Look | None = None,
        workers: int = 2,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ConfigurationError(f"fps must be finite and > 0, got {fps!r}")
        for name, value in (("width", width), ("height", height)):
            if int(value) != value or value <= 0 or value % 2:
                raise ConfigurationError(f"{name} must be a positive even integer, got {value!r}")
        if workers not in (1, 2):
            raise ConfigurationError(f"workers must be 1 or 2, got {workers!r}")
        self.path, self.camera, self.fps = Path(path), camera, float(fps)
        self.size = (int(width), int(height))
        self.look = SOFTWARE if look is None else look
        self.workers = workers
        self.frames = 0
        self.timing = {"capture_s": 0.0, "render_s": 0.0, "wait_s": 0.0, "workers": 1.0}
        self._worker: _Worker | None = None
        self._spare: _Worker | None = None  # the second worker, started with the first
        self._args: tuple[Any, ...] = ()
        self._shared: Any = None
        self._captured: list[tuple[Any, ...]] = []
        self._file: Any = None
        self._plant: Any = None
        self._t0 = 0.0

    def start(self, loop: ClosedLoop) -> str | None:
        """Start the worker and capture the first frame: the state the run starts from."""
        from wbcf.gl import ensure_offscreen_gl

        plant = loop.plant
        camera = camera_id(plant.model, self.camera)
        ensure_offscreen_gl()  # in the parent: the worker inherits MUJOCO_GL; errors come now
        self._file = atomic(self.path)
        tmp = self._file.__enter__()
        context = multiprocessing.get_context("spawn")
        self._shared = context.Array("d", [0.0, math.inf, 0.0, 0.0])  # see _render
        self._args = (plant.model, self.fps, self.size, camera, self.look)
        self._captured = []
        self._worker = _Worker(self._args, tmp, self._shared)
        if self.workers == 2 and (os.cpu_count() or 1) >= 2:  # ready when the run ends
            own = context.Array("d", [0.0, math.inf, 0.0, 0.0])
            self._spare = _Worker(self._args, tmp.with_name(tmp.stem + ".2.mp4"), own)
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
        state = (len(self._captured), d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy())
        self._captured.append((*state, repeat))
        assert self._worker is not None
        self._worker.states.put((*state, repeat))
        self.frames = due

    def frame(self, tick: Tick) -> None:
        start = time.perf_counter()
        self._capture()
        self.timing["capture_s"] += time.perf_counter() - start

    def _split(self, first: _Worker, spare: _Worker) -> bool:
        """Give the spare worker the second part of what is left to draw, if it saves time
        (True); either way the spare's queue is ended."""
        shared, total = self._shared, len(self._captured)
        with spare.shared.get_lock():
            ready = spare.shared[3] > 0
        second = 0
        with shared.get_lock():
            drawn, busy = int(shared[0]), float(shared[2])
            if drawn > 0:  # a rate to go by
                per_state = busy / drawn
                # the first worker draws the first part of the rest, the spare (once ready)
                # the second
                late = 0.0 if ready else SPAWN_S / per_state
                second = int((total - drawn - late) / 2)
                if second >= MIN_SPLIT:
                    shared[1] = float(total - second)
        split = drawn > 0 and second >= MIN_SPLIT
        if split:
            for state in self._captured[total - second :]:
                spare.states.put(state)
        spare.states.put(None)
        return split

    def finish(self, loop: ClosedLoop) -> None:
        """Wait for the workers to draw what was captured, and move the file to its place."""
        if self._worker is None:
            return
        start = time.perf_counter()
        first, self._worker = self._worker, None
        spare, self._spare = self._spare, None
        first.states.put(None)
        split = spare is not None and self._split(first, spare)
        reports = [first.report()] + ([spare.report()] if spare is not None else [])
        self.timing["render_s"] = float(sum(r.get("render_s", 0.0) for r in reports))
        self.timing["workers"] = 2.0 if split else 1.0
        errors = [r["error"] for r in reports if "error" in r]
        second = spare if split else None
        try:
            if not errors and second is not None:
                joined = first.path.with_name(first.path.stem + ".joined.mp4")
                try:
                    concatenate([first.path, second.path], joined)
                    os.replace(joined, first.path)
                except VideoError as error:
                    errors.append(str(error))
                finally:
                    joined.unlink(missing_ok=True)
        finally:
            if spare is not None:
                spare.path.unlink(missing_ok=True)
        self.timing["wait_s"] = time.perf_counter() - start
        if errors:
            failure = VideoError(f"video {self.path}: {'; '.join(errors)}")
            self._file.__exit__(VideoError, failure, None)  # the temporary file is removed
            raise failure
        self._file.__exit__(None, None, None)


__all__ = [
    "ENCODER",
    "FULL",
    "LOSSLESS",
    "SOFTWARE",
    "Look",
    "VideoError",
    "VideoFrames",
    "camera_id",
    "concatenate",
    "writer",
]
