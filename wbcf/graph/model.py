"""The task graph as Python objects: phases, their stacks, and transitions on conditions.

Anything a task-graph file does, this API does too::

    graph = TaskGraph(robot="tx90", tool="probe", scene="table", q0=q0, start="press")
    graph.add(Phase(
        "press",
        stack=lambda ctx: [[JointLimits(), TorqueLimits()],
                           ContactForceTask("tool/tip", ctx.pose("tool/tip"), force=(-10.0,))],
        transitions=[Transition(ForceAbove(9.0, dwell=0.2), "success"),
                     Transition(Timeout(5.0), "failure")],
    ))
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.errors import ConfigurationError
from wbcf.graph.paths import Path, sample_floats
from wbcf.graph.schema import EntryType, Param, declare
from wbcf.robot import Robot

if TYPE_CHECKING:
    import pinocchio as pin
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")

Array = npt.NDArray[np.float64]

#: The two outcomes that end a run.
OUTCOMES = ("success", "failure")

_AXES = {"x": 0, "y": 1, "z": 2}


def signed_axis(axis: str) -> Array:
    """A unit vector from 'x', 'y', 'z', '-x', '-y' or '-z'."""
    sign = -1.0 if axis.startswith("-") else 1.0
    name = axis.lstrip("+-")
    if name not in _AXES:
        raise ConfigurationError(f"axis {axis!r}: expected one of x, y, z, -x, -y, -z")
    unit = np.zeros(3)
    unit[_AXES[name]] = sign
    return unit


@dataclass
class ActivePath:
    r"""A path driving a task's target: ``task`` follows ``start`` moved along ``path``.

    ``t0`` is the path's time when its phase (re)started: a path that ``resume``\ s continues
    on a later visit of its phase from where the earlier visit left it.
    """

    task: Any
    path: Path
    start: pin.SE3
    key: tuple[str, str]
    resume: bool = False
    t0: float = 0.0

    def drive(self, phase_t: float) -> None:
        """Set the task's target, velocity and acceleration for the time into the phase."""
        offset, velocity, acceleration = sample_floats(self.path, self.t0 + phase_t)
        along = getattr(self.task, "set_target_along", None)
        if along is not None:  # a frame task: the same, checked at once (FrameTask's)
            along(self.start, offset, velocity, acceleration)
            return
        target = self.start.copy()
        target.translation = self.start.translation + np.array(offset)
        self.task.set_target(target)
        # the 6-vectors (angular part zero) made from the floats at once
        self.task.set_target_motion(
            np.array([*velocity, 0.0, 0.0, 0.0]), np.array([*acceleration, 0.0, 0.0, 0.0])
        )

    def done(self, phase_t: float) -> bool:
        return bool(self.path.done(self.t0 + phase_t))


@dataclass
class Context:
    """What a phase sees: the robot (updated this tick), the time, the stored values.

    Attributes:
        robot: the controller's robot model, updated for the current tick.
        dt: control period [s].
        t: time since the run started [s]; phase_t: since the current phase started [s].
        phase: the current phase's name.
        store: values stored by transitions (and the graph's constant values), by name.
        entry_poses: placements of frames when the phase started (filled on demand).
        errors: ‖error‖ of each task of the last command, by name.
        paths: the phase's moving targets.
        left_paths: paths of phases left earlier, by (phase, task), for those that resume.
        tasks: the current phase's tasks by name (a new phase's task of the same name and type
            takes over their state, see :meth:`wbcf.tasks.Task.carry_over`).
        building: while a phase's stack is built, the entries built so far, by name (a
            plane_alignment finds its plane task there).
        vision: the run's cameras and markers (a :class:`wbcf.graph.vision.VisionRuntime`),
            or None for a graph without them.
        gripper: what the tool's gripper reports at the end of the last tick (a
            :class:`wbcf.graph.gripper.GripperReading`), None without a gripper.
    """

    robot: Robot
    dt: float = 0.002
    t: float = 0.0
    phase_t: float = 0.0
    phase: str = ""
    store: dict[str, Any] = field(default_factory=dict)
    entry_poses: dict[str, pin.SE3] = field(default_factory=dict)
    errors: dict[str, float] = field(default_factory=dict)
    paths: list[ActivePath] = field(default_factory=list)
    left_paths: dict[tuple[str, str], ActivePath] = field(default_factory=dict)
    tasks: dict[str, Any] = field(default_factory=dict)
    building: dict[str, Any] = field(default_factory=dict)
    vision: Any = None
    gripper: Any = None
    _worlds: dict[tuple[bool, bool], Any] = field(default_factory=dict, repr=False)
    _frame_ids: tuple[Any, dict[str, int]] = field(default_factory=lambda: (None, {}), repr=False)
    _force: tuple[Any, int, Any, Array] | None = field(default=None, repr=False)

    def frame_id(self, frame: str) -> int:
        """The robot's id of a frame (``robot.frame_id``, its error for an unknown name), looked
        up once per robot: the recorders and conditions read a few frames every tick, and
        pinocchio's lookup by name is a linear search of the model's frames."""
        robot, ids = self._frame_ids
        if robot is not self.robot:
            robot, ids = self._frame_ids = (self.robot, {})
        fid = ids.get(frame) if isinstance(frame, str) else None
        if fid is None:
            fid = ids[frame] = robot.frame_id(frame)
        return fid

    def world(self, *, obstacles: bool = True, self_collision: bool = False) -> Any:
        """The collision world of the robot, coal distances (with its scene's geoms as obstacles,
        and / or its self-collision pairs), built once per run and shared by the phases."""
        key = (obstacles, self_collision)
        if key not in self._worlds:
            from wbcf.collision import CollisionModel

            self._worlds[key] = CollisionModel.from_description(
                self.robot.description, scene_obstacles=obstacles, self_collision=self_collision
            )
        return self._worlds[key]

    def follow(self, task: Any, path: Path, resume: bool = False) -> None:
        """Drive a task's target along a path from its current target (or, for a path that
        resumes, from where this phase's earlier visit left it)."""
        key = (self.phase, task.name)
        left = self.left_paths.get(key) if resume else None
        if left is not None:
            active = ActivePath(task, left.path, left.start, key, True, left.t0)
        else:
            active = ActivePath(task, path, task.target.copy(), key, resume)
        self.paths.append(active)

    def leave(self) -> None:
        """The phase ends: keep its paths that resume, at the time they reached."""
        for active in self.paths:
            if active.resume:
                active.t0 += self.phase_t
                self.left_paths[active.key] = active
        self.paths = []

    def pose(self, frame: str) -> pin.SE3:
        """The frame's placement in the world when the phase started."""
        if frame not in self.entry_poses:
            self.entry_poses[frame] = self.robot.transform(frame).copy()
        return self.entry_poses[frame]

    def applied_force(self) -> Array:
        """Force the robot applies to the environment through its tool, world frame [N]
        (zero without a sensor reading); read-only.

        Worked out once per update of the robot (:attr:`Robot.tick`, and the same wrench):
        the metrics and the force conditions of a tick read the same value."""
        robot, w = self.robot, self.robot.wrench
        cached = self._force
        if cached is not None and cached[0] is robot and cached[1] == robot.tick and cached[2] is w:
            return cached[3]
        if w is None:
            force = np.zeros(3)
        else:  # -R w: the product on pinocchio's rotation itself (a copy of it: the same bits)
            rotation = robot.placement_views(self.frame_id(robot.sensor_frame))[2]
            force = -rotation.dot(w[:3])
        force.flags.writeable = False
        self._force = (robot, robot.tick, w, force)
        return force

    def value(self, expression: str) -> Any:
        """A frame's position or one of its coordinates now: ``"tool/tip.z"``, ``".xy"``,
        ``".position"``."""
        frame, _, part = expression.rpartition(".")
        p = self.robot.position(frame)
        if part == "position":
            return p.copy()
        if part == "xy":
            return p[:2].copy()
        if part in _AXES:
            return float(p[_AXES[part]])
        raise ConfigurationError(f"store {expression!r}: expected <frame>.x|y|z|xy|position")


class Condition(abc.ABC):
    """A condition of a transition; held for ``dwell`` seconds before it fires."""

    #: Its task-graph entry type, whose declared ranges the constructor checks (a file's).
    declared: ClassVar[EntryType | None] = None

    def __init__(self, dwell: float = 0.0) -> None:
        if dwell < 0:
            raise ConfigurationError(f"dwell must be ≥ 0 [s], got {dwell}")
        self.dwell = dwell
        self._since: float | None = None

    def reset(self) -> None:
        self._since = None

    def _check_numbers(self) -> None:
        """Refuse what a file refuses: the ranges of the condition's entry type."""
        if self.declared is not None:
            self.declared.check_numbers(self)

    @abc.abstractmethod
    def holds(self, ctx: Context) -> bool:
        """Whether the condition holds at this tick."""

    def check(self, ctx: Context) -> bool:
        """Whether it has held for its dwell time."""
        if not self.holds(ctx):
            self._since = None
            return False
        if self._since is None:
            self._since = ctx.phase_t
        return ctx.phase_t - self._since >= self.dwell - 1e-12

    def describe(self) -> str:
        return type(self).__name__


class Timeout(Condition):
    """The phase has lasted ``after`` seconds."""

    def __init__(self, after: float) -> None:
        super().__init__(0.0)
        self.after = after
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        return ctx.phase_t >= self.after

    def describe(self) -> str:
        return f"timeout {self.after:g} s"


class Elapsed(Condition):
    """The run has lasted ``after`` seconds (whichever phase it is in)."""

    def __init__(self, after: float) -> None:
        super().__init__(0.0)
        self.after = after
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        return ctx.t >= self.after

    def describe(self) -> str:
        return f"the run has lasted {self.after:g} s"


class ForceAbove(Condition):
    """The force the robot applies along ``axis`` (world, e.g. '-z': pushing down) exceeds
    ``value`` [N] for ``dwell`` [s]."""

    def __init__(self, value: float, axis: str = "-z", dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.value, self.axis, self._unit = value, axis, signed_axis(axis)
        self._check_numbers()
        #: the axis' index and sign: the force along a signed world axis is ± one of its
        #: entries, what the product by the unit vector gives (its zeros add ±0) while
        #: every entry is finite (0 · NaN or 0 · ∞ is NaN)
        self._index, self._sign = _AXES[axis.lstrip("+-")], float(self._unit.sum())

    def along(self, ctx: Context) -> float:
        """The force the robot applies along the condition's axis now [N]."""
        force = ctx.applied_force()
        entries = force.tolist()
        if math.isfinite(sum(entries)):
            return self._sign * entries[self._index]
        return float(force @ self._unit)

    def holds(self, ctx: Context) -> bool:
        return self.along(ctx) > self.value

    def describe(self) -> str:
        return f"force along {self.axis} > {self.value:g} N for {self.dwell:g} s"


class ForceBelow(ForceAbove):
    """The force the robot applies along ``axis`` stays below ``value`` [N] for ``dwell``."""

    def holds(self, ctx: Context) -> bool:
        return self.along(ctx) < self.value

    def describe(self) -> str:
        return f"force along {self.axis} < {self.value:g} N for {self.dwell:g} s"


class DropBelow(Condition):
    """A frame's height (world z) is ``depth`` [m] below a reference height [m] (e.g. a
    measured surface) for ``dwell`` [s]."""

    def __init__(self, frame: str, reference: float, depth: float, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.frame, self.reference, self.depth = frame, reference, depth
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        z = ctx.robot.placement_views(ctx.frame_id(self.frame))[1][2]  # no copy of the point
        return float(z) < self.reference - self.depth

    def describe(self) -> str:
        below = f"{self.depth * 1e3:g} mm below {self.reference:.4f} m"
        return f"{self.frame} {below} for {self.dwell:g} s"


class ErrorBelow(Condition):
    """A task's ‖error‖ is below ``value`` (the task's units) for ``dwell`` [s]."""

    def __init__(self, task: str, value: float, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.task, self.value = task, value
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        return ctx.errors.get(self.task, float("inf")) < self.value

    def describe(self) -> str:
        return f"error of {self.task} < {self.value:g} for {self.dwell:g} s"


class PathDone(Condition):
    """The phase's paths have all run to their end."""

    def holds(self, ctx: Context) -> bool:
        return bool(ctx.paths) and all(p.done(ctx.phase_t) for p in ctx.paths)

    def describe(self) -> str:
        return "path done"


class Not(Condition):
    """The opposite of another condition, held for ``dwell`` [s]."""

    def __init__(self, condition: Condition, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.condition = condition

    def start(self, ctx: Context) -> None:
        start = getattr(self.condition, "start", None)
        if start is not None:
            start(ctx)

    def holds(self, ctx: Context) -> bool:
        return not self.condition.holds(ctx)

    def describe(self) -> str:
        held = f" for {self.dwell:g} s" if self.dwell else ""
        return f"not ({self.condition.describe()}){held}"


# ------------------------------------------------------------------------- task-graph entries
_DWELL = Param("dwell", dimension="time", default=0.0, low=0.0, high=3600.0)
_AXIS = Param("axis", "text", default="-z", choices=("x", "y", "z", "-x", "-y", "-z"))
_FORCE_VALUE = Param("value", dimension="force", bounds=checks.PUSH)
Timeout.declared = declare(
    "condition",
    "timeout",
    Timeout,
    "the phase has lasted this long",
    Param("after", dimension="time", low=0.0),
)
Elapsed.declared = declare(
    "condition",
    "elapsed",
    Elapsed,
    "the run has lasted this long",
    Param("after", dimension="time", low=0.0),
)
ForceAbove.declared = declare(
    "condition",
    "force_above",
    ForceAbove,
    "applied force along axis above value",
    _FORCE_VALUE,
    _AXIS,
    _DWELL,
)
ForceBelow.declared = declare(
    "condition",
    "force_below",
    ForceBelow,
    "applied force along axis below value",
    _FORCE_VALUE,
    _AXIS,
    _DWELL,
)
DropBelow.declared = declare(
    "condition",
    "drop_below",
    DropBelow,
    "a frame drops below a reference height",
    Param("frame", "text"),
    Param("reference", dimension="length", doc="a height, e.g. ${surface_z}"),
    Param("depth", dimension="length", low=0.0),
    _DWELL,
)
ErrorBelow.declared = declare(
    "condition",
    "error_below",
    ErrorBelow,
    "a task's error below value",
    Param("task", "text", doc="a task's name in the phase"),
    Param("value", dimension="length_or_angle", low=0.0, doc="in m, rad, or both"),
    _DWELL,
)
PathDone.declared = declare("condition", "path_done", PathDone, "the phase's paths have ended")


@dataclass
class Transition:
    """Go to phase ``to`` (or an outcome, "success" / "failure") when ``condition`` fires,
    storing ``store`` (name → ``"<frame>.x|y|z|xy|position"``) first."""

    condition: Condition
    to: str
    store: Mapping[str, str] = field(default_factory=dict)


StackBuilder = Callable[[Context], Sequence[Any]]


class Metrics(abc.ABC):
    """Scores a run: :meth:`record` sees every tick (the plant's ground truth included),
    :meth:`score` the finished run. Every number it returns goes into the run's summary."""

    def record(self, ctx: Context, plant: Any) -> None:  # noqa: B027 - optional hook
        """Called after every physics step with the context of the tick and the plant."""

    @abc.abstractmethod
    def score(self, result: Any) -> dict[str, Any]:
        """Measurements of a finished run (a :class:`wbcf.graph.runner.RunResult`); a
        ``passed`` entry says whether the run met its application's criteria."""


@dataclass
class Phase:
    """One phase: its stack (levels, built when the phase starts) and its transitions.

    Attributes:
        name: the phase's name.
        stack: a function of the :class:`Context` returning the levels (each a task,
            constraint or list of them), called when the phase starts.
        transitions: checked in order every tick; the first that fires wins.
        max_visits: how often the phase may start (retries); one more is a failure.
        solver: a solver name for this phase, or None for the graph's.
        gripper: what the phase tells the tool's gripper when it starts (a
            :class:`wbcf.graph.gripper.GripperCommand`), or None.
    """

    name: str
    stack: StackBuilder
    transitions: list[Transition] = field(default_factory=list)
    max_visits: int | None = None
    solver: str | None = None
    gripper: Any = None


@dataclass
class TaskGraph:
    """A robot, tool and scene, a solver, and phases joined by transitions.

    Attributes:
        robot, tool, scene: as for :class:`wbcf.Description` (scene may be an MJCF string).
        q0: initial joint positions [rad].
        start: the first phase.
        solver: "nullspace", "hqp" or "potential".
        control_dt, physics_dt: control period and physics step [s].
        max_duration: the run fails past this simulated time [s].
        name: the graph's name.
        values: named constants, readable as ``${name}`` like stored values.
        sensor_cutoff: cut-off of the wrist sensor's first-order low-pass [Hz], or None.
        scene_builder: a function of a seed returning the scene's MJCF, for scenes that differ
            from run to run (e.g. a hole whose position is unknown to the graph).
        metrics: a function returning a fresh :class:`Metrics` that scores a run.
        camera: the camera a video is recorded from (None: "overview" if the scene has one).
        vision: the cameras and markers (a :class:`wbcf.graph.vision.VisionSpec`), or None.
    """

    robot: str
    q0: Array
    start: str
    tool: str | None = None
    scene: str | None = None
    solver: str = "hqp"
    control_dt: float = 0.002
    physics_dt: float = 0.001
    max_duration: float = 60.0
    name: str = "task graph"
    phases: dict[str, Phase] = field(default_factory=dict)
    values: dict[str, Any] = field(default_factory=dict)
    sensor_cutoff: float | None = None
    scene_builder: Callable[[int], str] | None = None
    metrics: Callable[[], Metrics] | None = None
    camera: str | None = None
    vision: Any = None

    def scene_for(self, seed: int) -> str | None:
        """The scene of the run with this seed."""
        return self.scene_builder(seed) if self.scene_builder is not None else self.scene

    def add(self, phase: Phase) -> Phase:
        if phase.name in self.phases or phase.name in OUTCOMES:
            raise ConfigurationError(f"phase name {phase.name!r} is taken")
        self.phases[phase.name] = phase
        return phase

    def check(self) -> list[str]:
        """What is wrong with the graph's structure (undefined or unreachable phases)."""
        problems = []
        if self.start not in self.phases:
            problems.append(
                f"start phase {self.start!r} is not defined; phases: {sorted(self.phases)}"
            )
        for phase in self.phases.values():
            for tr in phase.transitions:
                if tr.to not in self.phases and tr.to not in OUTCOMES:
                    problems.append(
                        f"phase {phase.name!r} goes to undefined phase {tr.to!r}; "
                        f"phases: {sorted(self.phases)} and outcomes {list(OUTCOMES)}"
                    )
        if self.start in self.phases:
            for name in sorted(set(self.phases) - self.reachable()):
                problems.append(f"phase {name!r} is unreachable from {self.start!r}")
        return problems

    def reachable(self) -> set[str]:
        seen, todo = set(), [self.start]
        while todo:
            name = todo.pop()
            if name in seen or name not in self.phases:
                continue
            seen.add(name)
            todo.extend(tr.to for tr in self.phases[name].transitions)
        return seen

    def edges(self) -> list[tuple[str, str, str]]:
        """(from, to, condition) of every transition."""
        return [
            (p.name, tr.to, tr.condition.describe())
            for p in self.phases.values()
            for tr in p.transitions
        ]


__all__ = [
    "OUTCOMES",
    "ActivePath",
    "Condition",
    "Context",
    "DropBelow",
    "Elapsed",
    "ErrorBelow",
    "ForceAbove",
    "ForceBelow",
    "Metrics",
    "Not",
    "PathDone",
    "Phase",
    "TaskGraph",
    "Timeout",
    "Transition",
    "signed_axis",
]
