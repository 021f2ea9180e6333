"""The one closed loop (wbcf.loop.ClosedLoop): the order of a tick and of its hooks, stop
conditions, a controller switched by a hook, the plant as the recorders read it, Ctrl-C.
Real parts: the TX90 in MuJoCo, the null-space solver."""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import ConfigurationError
from wbcf.faults import RunInterrupted
from wbcf.graph import GraphRunner, load_graph
from wbcf.loop import ClosedLoop, Hook, Log, Tick, run
from wbcf.tasks import PoseTask, PostureTask

from .helpers import video_frames

DT = 0.002
Q0 = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
GRAPHS = Path(__file__).parent / "graphs"


def tx90(
    offset: tuple[float, float, float] = (0.0, 0.1, 0.05), scene: str | None = None
) -> tuple[Any, Any, PoseTask]:
    """A pose controller moving the flange by ``offset`` [m], and its plant at Q0."""
    description = wbcf.Description("tx90", scene=scene)
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(Q0)
    robot.update(Q0, np.zeros(6))
    home = robot.transform("flange")
    target = pin.SE3(home.rotation, home.translation + np.array(offset))
    pose = PoseTask("flange", target, kp=100.0, max_linear_speed=0.4, name="pose")
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], pose, PostureTask(Q0, kp=10.0))
    return wbcf.Controller(robot, stack, "nullspace", dt=DT), plant, pose


class Recorder(Hook):
    """Writes down every call (hook name, method, tick) and what the tick held then."""

    def __init__(self, name: str, calls: list[tuple[str, str, int]]) -> None:
        self.name, self.calls = name, calls
        self.loop: ClosedLoop | None = None
        self.seen: list[dict[str, Any]] = []

    def start(self, loop: ClosedLoop) -> str | None:
        self.loop = loop
        self.calls.append((self.name, "start", -1))
        return None

    def before(self, tick: Tick) -> None:
        assert self.loop is not None
        self.calls.append((self.name, "before", tick.index))
        self.seen.append(
            {
                "rows_before": len(self.loop.log.t),
                "command_before": tick.command,
                "plant_t_before": self.loop.plant.time,
            }
        )

    def after(self, tick: Tick) -> None:
        assert self.loop is not None and tick.after is not None
        self.calls.append((self.name, "after", tick.index))
        self.seen[-1].update(rows_after=len(self.loop.log.t), plant_t_after=self.loop.plant.time)

    def stop(self, tick: Tick) -> str | None:
        self.calls.append((self.name, "stop", tick.index))
        return None

    def frame(self, tick: Tick) -> None:
        self.calls.append((self.name, "frame", tick.index))

    def finish(self, loop: ClosedLoop) -> None:
        self.calls.append((self.name, "finish", len(loop.log.t)))


def test_a_tick_calls_the_hooks_in_order_around_the_command_the_step_and_the_log() -> None:
    controller, plant, _ = tx90()
    calls: list[tuple[str, str, int]] = []
    a, b = Recorder("a", calls), Recorder("b", calls)
    log = ClosedLoop(controller, plant, [a, b]).run(3)
    per_tick = [
        (hook, method, k)
        for k in range(3)
        for method in ("before", "after", "stop", "frame")
        for hook in ("a", "b")
    ]
    starts = [("a", "start", -1), ("b", "start", -1)]
    assert calls == [*starts, *per_tick, ("a", "finish", 3), ("b", "finish", 3)]
    assert log.outcome == "completed" and len(log.t) == 3
    for k, seen in enumerate(a.seen):
        # before: the plant read at the tick's start, no command yet, the log without the tick
        assert seen["command_before"] is None
        assert seen["rows_before"] == k
        assert seen["plant_t_before"] == pytest.approx(k * DT, abs=1e-12)
        # after: the plant one period on, the tick logged
        assert seen["rows_after"] == k + 1
        assert seen["plant_t_after"] == pytest.approx((k + 1) * DT, abs=1e-12)
    np.testing.assert_allclose(log.t, [0.0, DT, 2 * DT], atol=1e-12)


def test_a_stop_condition_ends_the_run_after_its_tick() -> None:
    """The hook ends the run once the flange is 2 cm along its 11 cm move: the last tick logged
    is the first whose end state is that far, and the frame hooks saw it."""
    controller, plant, _ = tx90()
    robot = wbcf.Robot(controller.robot.description)
    robot.update(Q0, np.zeros(6))
    start = robot.position("flange").copy()
    moved: list[float] = []
    frames: list[int] = []

    class Far(Hook):
        def stop(self, tick: Tick) -> str | None:
            assert tick.after is not None
            robot.update(tick.after.q, tick.after.v)
            moved.append(float(np.linalg.norm(robot.position("flange") - start)))
            return "moved 2 cm" if moved[-1] >= 0.02 else None

        def frame(self, tick: Tick) -> None:
            frames.append(tick.index)

    log = ClosedLoop(controller, plant, [Far()]).run(2000)
    assert log.outcome == "moved 2 cm"
    n = len(log.t)
    assert 10 < n < 2000
    assert len(moved) == n and moved[-1] >= 0.02 and moved[-2] < 0.02
    assert frames == list(range(n))
    assert plant.time == pytest.approx(n * DT, abs=1e-9)
    # the log's last row is the state the last command was computed at
    robot.update(log.q[-1], log.v[-1])
    assert np.linalg.norm(robot.position("flange") - start) < 0.02


def test_a_hook_switches_the_controller_and_the_log_shows_from_which_tick() -> None:
    controller, plant, _ = tx90()
    robot = controller.robot
    hold = wbcf.Controller(
        robot, wbcf.Stack([JointLimits(), TorqueLimits()], PostureTask(Q0, kp=50.0)), "nullspace"
    )

    class Switch(Hook):
        def start(self, loop: ClosedLoop) -> str | None:
            self.loop = loop
            return None

        def before(self, tick: Tick) -> None:
            if tick.index == 10:
                self.loop.controller = hold

    log = ClosedLoop(controller, plant, [Switch()]).run(20)
    pose = np.asarray(log.errors["pose"])
    assert np.isfinite(pose[:10]).all() and pose[0] > 0.1
    assert np.isnan(pose[10:]).all()  # the pose task is not in the second stack


def test_after_hooks_read_the_plant_at_the_ticks_end() -> None:
    """What a recorder reads from MuJoCo's data (site poses, contacts) is the state at the end
    of the tick, as a fresh mj_forward of it gives, not the last substep's start."""
    controller, plant, _ = tx90()
    site = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_SITE, "ft_sensor")
    assert site >= 0
    read: list[np.ndarray] = []
    fresh: list[np.ndarray] = []

    class Site(Hook):
        def after(self, tick: Tick) -> None:
            read.append(plant.data.site_xpos[site].copy())
            data = copy.copy(plant.data)
            mujoco.mj_forward(plant.model, data)
            fresh.append(data.site_xpos[site].copy())

    ClosedLoop(controller, plant, [Site()]).run(50)
    np.testing.assert_array_equal(np.asarray(read), np.asarray(fresh))
    assert np.linalg.norm(read[-1] - read[0]) > 1e-4  # the arm moved: stale would differ


def test_ctrl_c_ends_the_run_with_the_partial_log(tmp_path: Path) -> None:
    controller, plant, _ = tx90()
    finished: list[str] = []

    class CtrlC(Hook):
        def before(self, tick: Tick) -> None:
            if tick.index == 25:
                raise KeyboardInterrupt

        def finish(self, loop: ClosedLoop) -> None:
            finished.append(loop.log.outcome)

    with pytest.raises(RunInterrupted) as caught:
        ClosedLoop(controller, plant, [CtrlC()]).run(100)
    log = caught.value.partial
    assert isinstance(log, Log)
    assert log.outcome == "interrupted" and finished == ["interrupted"]
    assert len(log.t) == 25 and len(log.errors["pose"]) == 25
    saved = np.load(log.save(tmp_path / "log.npz"))
    assert saved["q"].shape == (25, 6)
    np.testing.assert_array_equal(saved["tau"], np.asarray(log.tau))


def test_ctrl_c_in_a_task_graph_keeps_the_phases_so_far(tmp_path: Path) -> None:
    graph = load_graph(GRAPHS / "press.yaml")

    class CtrlC(Hook):
        def before(self, tick: Tick) -> None:
            if tick.index == 40:
                raise KeyboardInterrupt

    with pytest.raises(RunInterrupted) as caught:
        GraphRunner(graph).run(hooks=[CtrlC()])
    result = caught.value.partial
    assert result.outcome == "interrupted" and "Ctrl-C" in result.reason
    assert len(result.log.t) == 40 and len(result.phase_index) == 40
    assert result.visits[0].name == graph.start
    assert result.visits[-1].end == pytest.approx(40 * graph.control_dt, abs=1e-9)
    files = result.save(tmp_path)
    assert np.load(files[0])["phase_index"].shape == (40,)


def test_run_with_on_tick_sees_every_tick_before_its_command() -> None:
    controller, plant, pose = tx90()
    target = pose.target
    assert target is not None
    seen: list[tuple[int, float]] = []

    def on_tick(k: int, t: float, c: wbcf.Controller) -> None:
        seen.append((k, t))
        if k == 5:  # a new target: this tick's command already goes for it
            up = target.translation + np.array([0.0, 0.0, 0.1])
            pose.set_target(pin.SE3(target.rotation, up))

    log = run(controller, plant, 10 * DT, on_tick=on_tick)
    assert [k for k, _ in seen] == list(range(10))
    np.testing.assert_allclose([t for _, t in seen], DT * np.arange(10), atol=1e-12)
    pose_error = np.asarray(log.errors["pose"])
    assert pose_error[5] > pose_error[4] + 0.05  # the error jumps at the tick of the change


def test_a_wrong_period_or_no_controller_is_refused() -> None:
    controller, plant, _ = tx90()
    other = wbcf.Controller(controller.robot, controller.stack, "nullspace", dt=0.001)
    with pytest.raises(ConfigurationError, match=r"dt=0\.001"):
        run(other, plant, 0.01)

    class Late(Hook):  # sets nothing
        pass

    monitor = wbcf.faults.FaultMonitor(controller.robot, DT)
    with pytest.raises(ConfigurationError, match=r"loop\.controller"):
        ClosedLoop(None, plant, [Late()], monitor=monitor).run(1)
    with pytest.raises(ConfigurationError, match="needs a monitor"):
        ClosedLoop(None, plant)


# ------------------------------------------------------------------------------------ video
def test_video_frames_drawn_in_a_worker_are_the_recorders(gl: str, tmp_path: Path) -> None:
    """The states captured by the frame hook, drawn in the worker process, give the video the
    in-process VideoRecorder draws of the same run: as many frames, the same pictures."""
    from wbcf.sim import VideoRecorder
    from wbcf.video import VideoFrames

    controller, plant, _ = tx90(offset=(0.0, 0.2, 0.1), scene="floor")
    worker = VideoFrames(tmp_path / "worker.mp4", camera="overview", width=160, height=120)
    ClosedLoop(controller, plant, [worker]).run(250)  # 0.5 s
    assert worker.frames == 1 + 15  # the start, then one per 1/30 s
    assert worker.timing["render_s"] > 0 and worker.timing["wait_s"] >= 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["worker.mp4"]  # no temporary left

    controller, plant, _ = tx90(offset=(0.0, 0.2, 0.1), scene="floor")
    with VideoRecorder(plant, tmp_path / "inline.mp4", camera="overview", width=160, height=120):
        ClosedLoop(controller, plant).run(250)
    drawn, inline = video_frames(tmp_path / "worker.mp4"), video_frames(tmp_path / "inline.mp4")
    assert drawn.shape == inline.shape == (16, 120, 160, 3)
    assert np.abs(drawn.astype(int) - inline.astype(int)).max() <= 2  # H.264 of equal images
    assert np.abs(drawn[-1].astype(int) - drawn[0].astype(int)).mean() > 0.1  # the arm moved


def test_a_second_worker_draws_the_rest_when_the_run_ends_first(
    gl: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run that ends with most of its states still to draw: a second worker draws the second
    part into its own file, and the two are joined: the video the in-process recorder draws,
    frame for frame (both lossless: H.264 of the same image is then the same frame wherever it
    is in a stream), none lost, repeated or out of order at the joint."""
    import time

    import wbcf.video
    from wbcf.sim import VideoRecorder
    from wbcf.video import LOSSLESS, SOFTWARE, VideoFrames

    monkeypatch.setattr(wbcf.video, "SPAWN_S", 0.0)  # split however short the rest
    monkeypatch.setattr(wbcf.video, "MIN_SPLIT", 2)
    look = dataclasses.replace(SOFTWARE, encoder=LOSSLESS)

    class FirstDrawn(Hook):
        """Hold the loop at its first tick until the worker has drawn a state: its rate."""

        def after(self, tick: Tick) -> None:
            deadline = time.monotonic() + 60
            while tick.index == 0 and video._shared[0] < 1 and time.monotonic() < deadline:
                time.sleep(0.05)

    # 640 x 480: the worker draws slower than the loop simulates
    controller, plant, _ = tx90(offset=(0.0, 0.2, 0.1), scene="floor")
    video = VideoFrames(tmp_path / "split.mp4", camera="overview", fps=60, look=look)
    ClosedLoop(controller, plant, [video, FirstDrawn()]).run(500)  # 1 s: 61 frames, 61 states
    assert video.timing["workers"] == 2, video.timing
    joint = int(video._shared[1])  # the second worker's first state: a frame
    assert 1 < joint < 60
    assert sorted(p.name for p in tmp_path.iterdir()) == ["split.mp4"]  # the parts are gone

    controller, plant, _ = tx90(offset=(0.0, 0.2, 0.1), scene="floor")
    inline = tmp_path / "inline.mp4"
    with VideoRecorder(plant, inline, camera="overview", fps=60, look=look):
        ClosedLoop(controller, plant).run(500)
    joined, drawn = video_frames(tmp_path / "split.mp4"), video_frames(inline)
    assert joined.shape == drawn.shape == (61, 480, 640, 3)
    assert np.abs(joined.astype(int) - drawn.astype(int)).max() <= 1
    # the arm moved around the joint: a frame lost or repeated there would show
    assert np.abs(drawn[joint].astype(int) - drawn[joint - 1]).max() > 10


def test_ctrl_c_finishes_the_video_of_what_was_simulated(gl: str, tmp_path: Path) -> None:
    from wbcf.video import VideoFrames

    controller, plant, _ = tx90()

    class CtrlC(Hook):
        def before(self, tick: Tick) -> None:
            if tick.index == 100:  # 0.2 s
                raise KeyboardInterrupt

    video = VideoFrames(tmp_path / "run.mp4", width=64, height=48)
    with pytest.raises(RunInterrupted):
        ClosedLoop(controller, plant, [video, CtrlC()]).run(1000)
    assert video.frames == 1 + 6
    assert video_frames(tmp_path / "run.mp4").shape == (7, 48, 64, 3)


def test_a_video_of_an_unknown_camera_is_refused_before_the_run(tmp_path: Path) -> None:
    from wbcf.errors import NotFoundError
    from wbcf.video import VideoFrames

    controller, plant, _ = tx90(scene="floor")
    with pytest.raises(NotFoundError, match="'overview'"):
        ClosedLoop(controller, plant, [VideoFrames(tmp_path / "x.mp4", camera="overveiw")]).run(5)
    assert len(plant.state().q) == 6 and plant.time == 0.0  # nothing simulated
    with pytest.raises(ConfigurationError, match="even"):
        VideoFrames(tmp_path / "x.mp4", width=641)
