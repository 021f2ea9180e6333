"""Teach and replay (§7.3.1): a demonstration shown with a marker by hand, recorded by the
stereo rig, replayed by 6DVS with the tool's own marker (``apps/teach_and_replay.yaml``).

The ``teach_replay`` task is a ``visual_servo`` task of the graph's camera and tool marker
whose target follows a recording: at its first tick in a run it draws the run's
demonstration (:func:`wbcf.vision.recording.table_and_sphere`, the run's seed), films it
through a stereo sensor made like the camera (its pixel noise and rate, the teaching props
hiding the marker, a detector missing frames) while the robot is parked out of the way,
and turns the recording into desired features (:class:`~wbcf.vision.recording.
ReplayTrajectory`: each sample measured as the task measures its own marker, a zero-phase
local regression). A file recorded before (``recording: demo.npz``,
:meth:`~wbcf.vision.recording.Recording.save`) may be replayed instead. With ``play: false``
the target is the recording's first sample (the approach); with ``play: true`` the target
runs along the recording from the phase's start, with its velocity and acceleration, and
the condition ``replay_done`` says when it has reached the end.

The metric ``teach_and_replay`` scores the replay against the plant's ground truth: the tool
marker's true pose (the plant's joint positions, the model's kinematics) against the
demonstration's true marker pose at the same replay time, and the joint torques'
smoothness (RMS of their second difference over the control period).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.graph.model import Condition, Context, Metrics
from wbcf.robot import Robot
from wbcf.tasks import VisualServoTask
from wbcf.tasks.task import TaskTerms
from wbcf.vision.geometry import rotation_zyx
from wbcf.vision.recording import Recording, ReplayTrajectory, record, table_and_sphere
from wbcf.vision.virtual import ROTATION_LEFT_TO_VIRTUAL

Array = npt.NDArray[np.float64]

#: The demonstration's parameters a teach_replay task takes (table_and_sphere's keywords).
DEMONSTRATION = (
    "start",
    "table_height",
    "line_length",
    "sphere_center",
    "sphere_radius",
    "arc",
    "speed",
    "turn",
    "rest",
    "spread",
)


class ReplayTask(VisualServoTask):
    """A visual_servo task whose target is a recording's (see the module docstring).

    Attributes:
        trajectory: the desired features over the replay time.
        recording: what was taught.
        play: follow the recording (else hold its first sample).
        t_play: when the replay started [s] (None before).
    """

    trajectory: ReplayTrajectory | None = None
    recording: Recording | None = None
    play: bool = True
    t_play: float | None = None
    #: what the recording and trajectory are made of (the same in the phases that share them)
    key: tuple[Any, ...] = ()
    _prepare: Any = None

    def prepared(self) -> ReplayTrajectory:
        """The trajectory, filmed and fitted at the first tick (building a phase stays
        cheap: ``wbcf validate`` and the fuzzer build every phase)."""
        if self.trajectory is None:
            self.recording, self.trajectory = self._prepare()
        assert self.trajectory is not None
        return self.trajectory

    @property
    def replay_time(self) -> float:
        """Time since the replay started [s] (0 before)."""
        return 0.0 if self.t_play is None else self.tracker.time - self.t_play

    @property
    def done(self) -> bool:
        return (
            self.t_play is not None
            and self.trajectory is not None
            and self.replay_time >= self.trajectory.duration
        )

    def compute(self, robot: Robot) -> TaskTerms:
        self.prepared()
        assert self.trajectory is not None
        if self.play:
            if self.t_play is None:
                self.t_play = self.tracker.time
            s, velocity, acceleration = self.trajectory.at(self.replay_time)
            self.set_target(s, velocity, acceleration, restart=False)
        else:
            self.set_target(self.trajectory.s[0])
        return super().compute(robot)

    def desired_pose_left(self) -> pin.SE3 | None:
        """The target's marker pose in the left camera frame (the regression's centre, and
        the rotation of its visual orientation)."""
        if self.trajectory is None:
            return None
        k = self.trajectory.index(self.replay_time if self.play else 0.0)
        R = ROTATION_LEFT_TO_VIRTUAL.T @ rotation_zyx(self.trajectory.s[k, 3:])
        return pin.SE3(R, self.trajectory.position[k].copy())

    def carry_over(self, previous: Any) -> None:
        """Continue the task of the phase before (the approach, or a replay): its frames, and
        its nominal reference when the gains are the same (the replay's target starts where
        the approach's is: no restart of the sliding reference, no transient)."""
        super().carry_over(previous)
        if not isinstance(previous, ReplayTask) or previous.key != self.key:
            return
        self.recording, self.trajectory = previous.recording, previous.trajectory
        if previous.gains == self.gains:
            self.sliding, self.target = previous.sliding, previous.target
        if previous.play and self.play:
            self.t_play = previous.t_play


def _recording(vision: Any, camera: str, marker: str, params: dict[str, Any]) -> Recording:
    """The run's recording of these parameters (made once, then shared by the phases)."""
    from wbcf.vision import Marker, MarkerSensor

    cache = vision.__dict__.setdefault("teach_recordings", {})
    key = (camera, marker, repr(sorted(params.items())))
    if key in cache:
        return cache[key]
    if params["recording"] is not None:
        recording = Recording.load(Path(params["recording"]))
    else:
        spec = vision.spec.cameras[camera].params
        size = vision.markers[marker].size
        demonstration = table_and_sphere(vision.seed, **{k: params[k] for k in DEMONSTRATION})
        hand = Marker("hand", size)
        noise = spec["noise"] if params["recording_noise"] is None else params["recording_noise"]
        sensor = MarkerSensor(
            vision.rigs[camera],
            [hand],
            vision.sensors[camera].transform_left_to_world,
            noise_px=noise,
            rate=spec["rate"],
            latency_frames=spec["latency"],
            seed=1000 + 7919 * vision.seed + spec["seed"],
        )
        recording = record(
            demonstration,
            sensor,
            hand,
            miss_rate=params["miss_rate"],
            miss_frames=params["miss_frames"],
            seed=vision.seed,
        )
    cache[key] = recording
    return recording


def _checked_numbers(given: dict[str, Any]) -> dict[str, Any]:
    """The numbers of a teach_replay task checked against its declaration (the ranges a
    file's are checked against); other values as given."""
    from wbcf import checks
    from wbcf.apps.teach_types import ENTRIES

    entry = next(e for e in ENTRIES if e.name == "teach_replay")
    checked = dict(given)
    for param in entry.params:
        value = given.get(param.name)
        if value is None:
            continue
        if param.kind == "quantity":
            checked[param.name] = param.check("teach_replay", value)
        elif param.kind == "int":
            bounds = checks.Range(param.low, param.high)
            checked[param.name] = checks.integer(f"teach_replay {param.name}", value, bounds)
    return checked


def teach_replay(
    marker: str,
    camera: str,
    play: bool = True,
    recording: str | None = None,
    recording_noise: float | None = None,
    miss_rate: float = 0.02,
    miss_frames: int = 3,
    window: float = 0.1,
    max_gap: float = 0.5,
    kp: float = 1.0,
    k1: float = 0.5,
    kv: float = 10.0,
    hold_kd: float = 10.0,
    rotation: str = "known",
    smoothing: float = 0.0,
    weight: float = 1.0,
    name: str | None = None,
    vision: Any = None,
    ctx: Context | None = None,
    **demonstration: Any,
) -> ReplayTask:
    """The ``teach_replay`` task of a graph (see the module docstring and
    :func:`wbcf.graph.vision.visual_servo_task` for the visual task's arguments).

    Args:
        play: follow the recording from the phase's start; False: hold its first sample.
        recording: a recording file to replay (default: film the run's demonstration).
        recording_noise: the pixel noise of the filming [px] (default: the camera's).
        miss_rate, miss_frames: the detector's misses (see :func:`~wbcf.vision.recording.
            record`).
        window: the regression's width [s]; max_gap: missed frames up to this long are
            bridged [s].
        demonstration: :func:`~wbcf.vision.recording.table_and_sphere`'s keywords.
    """
    numbers = _checked_numbers(
        {
            "recording_noise": recording_noise,
            "miss_rate": miss_rate,
            "miss_frames": miss_frames,
            "window": window,
            "max_gap": max_gap,
            "kp": kp,
            "k1": k1,
            "kv": kv,
            "hold_kd": hold_kd,
            "smoothing": smoothing,
            "weight": weight,
            **demonstration,
        }
    )  # refuse what a file refuses, before the graph's cameras are looked for
    kp, k1, kv, hold_kd = (numbers[k] for k in ("kp", "k1", "kv", "hold_kd"))
    window, max_gap, smoothing, weight = (
        numbers[k] for k in ("window", "max_gap", "smoothing", "weight")
    )
    if vision is None:
        raise ConfigurationError("a teach_replay task needs the graph's cameras and markers")
    params = {
        "recording": recording,
        **{k: numbers[k] for k in ("recording_noise", "miss_rate", "miss_frames")},
        **{k: numbers.get(k, v) for k, v in demonstration.items()},
    }
    task = vision.make_task(
        marker=marker,
        camera=camera,
        scheme="6dvs",
        goal=None,
        target=None,
        offset=None,
        gains=(kp, k1, kv, hold_kd),
        rotation=rotation,
        rotation_error=0.0,
        smoothing=smoothing,
        weight=weight,
        name=name,
        task_type=ReplayTask,
    )
    dt = ctx.dt if ctx is not None else 0.002

    def prepare() -> tuple[Recording, ReplayTrajectory]:
        from wbcf.vision import Marker

        taught = _recording(vision, camera, marker, params)
        if not math.isclose(taught.marker_size, vision.markers[marker].size, rel_tol=1e-9):
            raise ConfigurationError(
                f"the recording's marker is {taught.marker_size * 1e3:g} mm, the tool's "
                f"{vision.markers[marker].size * 1e3:g} mm: a replay needs markers of one size"
            )
        trajectories = vision.__dict__.setdefault("teach_trajectories", {})
        key = (id(taught), window, max_gap)
        if key not in trajectories:
            tracker = task.tracker
            trajectories[key] = ReplayTrajectory(
                taught,
                tracker.measure,
                Marker("hand", taught.marker_size),
                vision.rigs[camera],
                tracker.scheme.angle_rows,
                dt=dt,
                window=window,
                max_gap=max_gap,
            )
        return taught, trajectories[key]

    task._prepare, task.play = prepare, bool(play)
    task.key = (camera, marker, repr(sorted(params.items())), window, max_gap)
    return task


class ReplayDone(Condition):
    """The teach_replay task ``task`` has replayed its whole recording, for ``dwell`` [s]."""

    def __init__(self, task: str, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.task = task
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        task = ctx.tasks.get(self.task)
        if not isinstance(task, ReplayTask):
            raise ConfigurationError(f"no teach_replay task {self.task!r} in phase {ctx.phase!r}")
        return task.done

    def describe(self) -> str:
        return f"{self.task} replayed its recording for {self.dwell:g} s"


class TeachMetrics(Metrics):
    """The replay against the plant's truth (see the module docstring).

    Args:
        task: the teach_replay task's name; marker: the tool's marker (markers:).
        phase: the replay phase.
        max_median_position, max_median_rotation, max_position, max_rotation: the criteria
            of ``passed`` [m, rad].
    """

    def __init__(
        self,
        task: str,
        marker: str,
        phase: str,
        max_median_position: float,
        max_median_rotation: float,
        max_position: float,
        max_rotation: float,
    ) -> None:
        self.task, self.marker, self.phase = task, marker, phase
        self.limits = (max_median_position, max_median_rotation, max_position, max_rotation)
        self.tau: list[float] = []
        self.position: list[Array] = []
        self.rotation: list[Array] = []
        self.recording: Recording | None = None
        self._data: Any = None

    def record(self, ctx: Context, plant: Any) -> None:
        task = ctx.tasks.get(self.task)
        if ctx.phase != self.phase or not isinstance(task, ReplayTask) or task.t_play is None:
            return
        vision = ctx.vision
        self.recording = task.recording
        if self.recording is None:
            return
        model = ctx.robot.model
        if self._data is None:
            self._data = model.createData()
        spec = vision.spec.markers[self.marker]
        q = np.asarray(plant.data.qpos[: model.nq], dtype=float)
        pin.framesForwardKinematics(model, self._data, q)
        pose = self._data.oMf[ctx.frame_id(spec.frame)] * spec.placement  # id found once
        self.tau.append(task.replay_time)
        self.position.append(np.asarray(pose.translation).copy())
        self.rotation.append(np.asarray(pose.rotation).copy())

    def score(self, result: Any) -> dict[str, Any]:
        if self.recording is None or len(self.tau) < 3:
            return {"passed": False, "reason": f"no replay in phase {self.phase!r}"}
        errors = replay_errors(
            self.recording,
            np.asarray(self.tau),
            np.asarray(self.position),
            np.asarray(self.rotation),
        )
        position, rotation = errors
        t = np.asarray(result.log.t)
        visit = next(v for v in result.visits if v.name == self.phase)
        during = (t >= visit.start) & (t <= visit.end)
        smooth = torque_roughness(np.asarray(result.log.tau)[during], float(t[1] - t[0]))
        out = {
            "replayed_s": float(self.tau[-1]),
            "dropout_fraction": self.recording.dropout_fraction,
            "median_position_mm": 1e3 * float(np.median(position)),
            "max_position_mm": 1e3 * float(np.max(position)),
            "median_rotation_deg": math.degrees(float(np.median(rotation))),
            "max_rotation_deg": math.degrees(float(np.max(rotation))),
            "torque_roughness_Nm_s2": smooth,
        }
        a, b, c, d = self.limits
        out["passed"] = bool(
            result.outcome == "success"
            and np.median(position) <= a
            and np.median(rotation) <= b
            and np.max(position) <= c
            and np.max(rotation) <= d
        )
        return out


def replay_errors(
    recording: Recording, tau: Array, position: Array, rotation: Array
) -> tuple[Array, Array]:
    """Position [m] and rotation [rad] errors of marker poses at replay times ``tau`` [s]
    against the demonstration's true poses at the same times (within the recording)."""
    inside = (tau >= 0.0) & (tau <= recording.truth_t[-1])
    k = np.clip(np.searchsorted(recording.truth_t, tau[inside]), 0, len(recording.truth_t) - 1)
    p_err = np.linalg.norm(position[inside] - recording.truth_position[k], axis=1)
    R_rel = np.einsum("nij,nkj->nik", rotation[inside], recording.truth_rotation[k])
    cos = np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return p_err, np.arccos(cos)


def torque_roughness(torque: Array, dt: float) -> float:
    """RMS over time and joints of the torques' second difference divided by dt² [N·m/s²]:
    how much the torque chatters (a smooth command has a small one)."""
    if len(torque) < 3:
        return math.nan
    second = np.diff(torque, n=2, axis=0) / dt**2
    return float(np.sqrt(np.mean(second**2)))


__all__ = [
    "ReplayDone",
    "ReplayTask",
    "TeachMetrics",
    "replay_errors",
    "teach_replay",
    "torque_roughness",
]


def _declare() -> None:
    from wbcf.apps.teach_types import ENTRIES

    ReplayDone.declared = next(e for e in ENTRIES if e.name == "replay_done")


_declare()
