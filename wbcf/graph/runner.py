"""Running a task graph in MuJoCo: phases, transitions, stored values, a log of everything."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wbcf.controller import Controller, Solver, make_solver
from wbcf.description import Description
from wbcf.faults import FaultInjector, FaultMonitor, Reading, RunInterrupted, sense
from wbcf.filters import LowPass
from wbcf.graph.gripper import read as read_gripper
from wbcf.graph.model import OUTCOMES, Context, Metrics, Phase, TaskGraph
from wbcf.loop import ClosedLoop, Hook, Log, Progress, Tick, jsonable, save_arrays
from wbcf.outputs import write_text
from wbcf.robot import Robot
from wbcf.sim import MujocoPlant
from wbcf.stack import Stack
from wbcf.tasks import Task


@dataclass
class PhaseVisit:
    """One visit of a phase: its name and when it started and ended [s]."""

    name: str
    start: float
    end: float = float("nan")
    exit: str = ""


@dataclass
class RunResult:
    """The outcome of a run and everything it recorded.

    Attributes:
        outcome: "success", "failure" or "interrupted" (Ctrl-C).
        reason: why the run ended (the transition, a timeout, retries exhausted, a safe stop
            after a fault, Ctrl-C).
        visits: the phases in the order they ran.
        store: the values stored by transitions.
        log: every signal at every tick (see :class:`wbcf.loop.Log`).
        phase_index: for each tick, the index in ``visits`` of the phase it belonged to.
        faults: every fault of the run (:class:`~wbcf.faults.FaultEvent` as dictionaries).
        timing: wall time [s]: ``simulate_s`` the closed loop (a video's capture included),
            and with a video its ``render_s`` (in the worker, while the loop ran) and
            ``wait_s`` (the run waiting for the worker at the end); the summary has the first
            and the real-time factor (:meth:`speed`).
        vision: a graph with cameras: the visual signals of every tick
            (:meth:`wbcf.graph.vision.VisionRuntime.arrays`), saved as ``vision/<key>``.
    """

    outcome: str
    reason: str
    visits: list[PhaseVisit]
    store: dict[str, Any]
    log: Log
    phase_index: list[int] = field(default_factory=list)
    robot: Robot | None = None
    plant: MujocoPlant | None = None
    seed: int = 0
    metrics: dict[str, Any] = field(default_factory=dict)
    faults: list[dict[str, Any]] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=dict)
    vision: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.log.t[-1] if self.log.t else 0.0

    def time_in(self, phase: str) -> float:
        """Total time spent in a phase [s]."""
        return float(sum(v.end - v.start for v in self.visits if v.name == phase))

    def summary(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome,
            "reason": self.reason,
            "seed": self.seed,
            "duration_s": self.duration,
            "phases": [
                {"name": v.name, "start_s": v.start, "end_s": v.end, "exit": v.exit}
                for v in self.visits
            ],
            "store": jsonable(self.store),
            "metrics": jsonable(self.metrics),
            "faults": jsonable(self.faults),
            **self.speed(),
        }

    def speed(self) -> dict[str, float]:
        """The closed loop's wall time ``wall_time_s`` [s] and ``real_time_factor`` (simulated
        over wall time; a video's capture included, its drawing not), or {} before a run
        (they depend on the machine: see :data:`wbcf.graph.campaign.MACHINE_FIELDS`)."""
        wall = self.timing.get("simulate_s")
        if not wall:
            return {}
        return {"wall_time_s": wall, "real_time_factor": self.duration / wall}

    def save(self, out: str | Path) -> list[Path]:
        """Write log.npz (with the phase of every tick) and summary.json into a folder, each
        atomically (the summary last: a folder with a summary.json has the whole result)."""
        out = Path(out)
        arrays: dict[str, Any] = {
            **self.log.arrays(),
            "phase_index": np.asarray(self.phase_index),
            "joint_names": np.asarray(self.log.joint_names),
            "phase_names": np.asarray([v.name for v in self.visits]),
            **{f"vision/{k}": v for k, v in self.vision.items()},
        }
        save_arrays(out / "log.npz", arrays)
        write_text(out / "summary.json", json.dumps(self.summary(), indent=2))
        return [out / "log.npz", out / "summary.json"]


class GraphPhases(Hook):
    """A task graph as a hook of the closed loop: it starts each phase (its stack, its
    controller), drives the phase's paths before each command, records the metrics after each
    step, and takes the transitions (the graph's stop conditions).

    A safe stop (see :class:`~wbcf.faults.FaultMonitor`) is the phase "safe_stop"; no
    transition is taken during it.

    Args:
        runner: the runner (graph, robot, solvers).
        metrics: what scores the run, or None.

    Attributes:
        outcome, reason: how the run ended and why (see :class:`RunResult`).
        visits: the phases in the order they ran; phase_index: for each tick, its visit.
        ctx: what the phases see.
    """

    def __init__(self, runner: GraphRunner, metrics: Metrics | None) -> None:
        graph = runner.graph
        self.runner, self.graph, self.metrics = runner, graph, metrics
        self.ctx = Context(robot=runner.robot, dt=graph.control_dt, store=dict(graph.values))
        self.visits: list[PhaseVisit] = []
        self.phase_index: list[int] = []
        self.counts: dict[str, int] = {}
        self.phase: Phase | None = None
        self.outcome = "failure"
        self.reason = f"no outcome within max_duration = {graph.max_duration:g} s"
        self.loop: ClosedLoop | None = None
        self._stopping = False
        self._gripper = runner.plant.has_gripper  # its reading in the context every tick

    def start(self, loop: ClosedLoop) -> str | None:
        self.loop = loop
        state = loop.plant.state()
        return self._enter(self.graph.start, state.t, sense(loop.plant, loop.monitor, None, state))

    def _enter(self, name: str, t: float, reading: Reading) -> str | None:
        """Start phase ``name`` at t [s] from ``reading``: its stack and its controller (the
        tasks of the phase before, of the same name and type, carry over); "failure" if it
        started more than its max_visits."""
        assert self.loop is not None
        ctx, robot = self.ctx, self.runner.robot
        self.counts[name] = self.counts.get(name, 0) + 1
        phase = self.graph.phases[name]
        if phase.max_visits is not None and self.counts[name] > phase.max_visits:
            self.phase = None
            self.outcome = "failure"
            self.reason = f"phase {name!r} started more than max_visits = {phase.max_visits} times"
            return self.outcome
        robot.update(reading.q, reading.v, reading.wrench)
        ctx.leave()
        ctx.phase, ctx.phase_t, ctx.entry_poses = name, 0.0, {}
        levels = phase.stack(ctx)
        tasks = {}
        for item in (
            i for level in levels for i in (level if isinstance(level, list) else [level])
        ):
            if isinstance(item, Task):
                previous = ctx.tasks.get(item.name)
                if previous is not None and type(previous) is type(item):
                    item.carry_over(previous)
                tasks[item.name] = item
        ctx.tasks = tasks
        for tr in phase.transitions:
            if hasattr(tr.condition, "start"):
                tr.condition.start(ctx)
            tr.condition.reset()
        self.visits.append(PhaseVisit(name, t))
        self.phase = phase
        if phase.gripper is not None:
            phase.gripper.apply(self.loop.plant, ctx)
        self.loop.controller = Controller(
            robot, Stack(*levels), self.runner._solver(phase), dt=self.graph.control_dt
        )
        return None

    def before(self, tick: Tick) -> None:
        ctx, t = self.ctx, tick.t
        ctx.t, ctx.phase_t = t, t - self.visits[-1].start
        for active in ctx.paths:
            active.drive(ctx.phase_t)

    def after(self, tick: Tick) -> None:
        assert self.loop is not None and tick.command is not None
        ctx, monitor = self.ctx, self.loop.monitor
        ctx.errors = tick.command.errors
        if monitor.stopping is not None and not self._stopping:  # the safe stop begins
            self._stopping = True
            self.visits[-1].end, self.visits[-1].exit = tick.t, monitor.stop_reason
            self.visits.append(PhaseVisit("safe_stop", tick.t))
            ctx.phase = "safe_stop"
        self.phase_index.append(len(self.visits) - 1)
        if self._gripper and tick.after is not None:
            ctx.gripper = read_gripper(self.loop.plant)
        if self.metrics is not None and tick.after is not None:
            self.metrics.record(ctx, self.loop.plant)

    def stop(self, tick: Tick) -> str | None:
        if self._stopping or self.phase is None:
            return None
        assert self.loop is not None
        ctx = self.ctx
        for tr in self.phase.transitions:
            if tr.condition.check(ctx):
                t = self.loop.plant.time
                for key, expression in tr.store.items():
                    ctx.store[key] = ctx.value(expression)
                why = tr.condition.describe()
                self.visits[-1].end, self.visits[-1].exit = t, why
                if tr.to in OUTCOMES:
                    self.outcome, self.reason = tr.to, f"{self.phase.name}: {why}"
                    self.phase = None
                    return self.outcome
                return self._enter(tr.to, t, tick.reading)
        return None

    def finish(self, loop: ClosedLoop) -> None:
        """The outcome of a run the loop ended (diverged, safe stop over, Ctrl-C), the last
        visit's end, and the graph's outcome in the log."""
        t, visits = loop.plant.time, self.visits
        ended = loop.log.outcome
        if ended == "diverged":
            self.outcome, self.reason = "failure", "the simulation diverged"
            visits[-1].end, visits[-1].exit = t, self.reason
        elif ended == "safe stop":
            self.outcome, self.reason = "failure", f"safe stop: {loop.monitor.stop_reason}"
            visits[-1].end, visits[-1].exit = t, "at rest"
        elif ended == "interrupted":
            self.outcome, self.reason = "interrupted", f"interrupted (Ctrl-C) at t = {t:.3f} s"
        if visits and not np.isfinite(visits[-1].end):
            visits[-1].end = t
        loop.log.outcome = self.outcome

    def result(self) -> RunResult:
        """What the run recorded (after :meth:`finish`)."""
        assert self.loop is not None
        runner, loop = self.runner, self.loop
        return RunResult(
            self.outcome,
            self.reason,
            self.visits,
            dict(self.ctx.store),
            loop.log,
            self.phase_index,
            runner.robot,
            runner.plant,
            runner.seed,
            faults=loop.log.faults,
        )


class GraphRunner:
    """Runs a :class:`TaskGraph` in MuJoCo: a closed loop (:class:`~wbcf.loop.ClosedLoop`)
    whose hook is the graph (:class:`GraphPhases`).

    Args:
        graph: the task graph.
        solver: a solver name overriding the graph's (and the phases').
        scene: an MJCF string overriding the graph's scene.
        seed: the run's seed, for a scene built per seed (``graph.scene_builder``).
    """

    def __init__(
        self,
        graph: TaskGraph,
        solver: str | None = None,
        scene: str | None = None,
        seed: int = 0,
    ) -> None:
        self.graph = graph
        self.solver_override = solver
        self.seed = seed
        self.description = Description(
            graph.robot, tool=graph.tool, scene=scene or graph.scene_for(seed)
        )
        self.robot = Robot(self.description)
        self.plant = MujocoPlant(
            self.description, control_dt=graph.control_dt, physics_dt=graph.physics_dt
        )
        self._solvers: dict[str, Solver] = {}

    def _solver(self, phase: Phase) -> Solver:
        name = self.solver_override or phase.solver or self.graph.solver
        if name not in self._solvers:
            self._solvers[name] = make_solver(name)
        return self._solvers[name]

    def run(
        self,
        progress: bool = False,
        video: str | Path | None = None,
        render: bool = False,
        faults: FaultInjector | None = None,
        monitor: FaultMonitor | None = None,
        hooks: Sequence[Hook] = (),
        insets: bool | Sequence[str] = True,
    ) -> RunResult:
        """Run from the start phase until an outcome, or fail at the graph's max_duration.

        Faults are ridden through by ``monitor`` (see :class:`~wbcf.faults.FaultMonitor`); a
        reading bad for longer than its hold time starts the phase "safe_stop" (a damped hold
        against gravity), and the run ends with it ("failure", the reason says which fault).
        A diverged simulation ends the run as a failure. Every fault is in
        ``result.faults`` and the summary.

        Args:
            progress: a progress bar on stderr, if stderr is a terminal.
            video: record an mp4 here.
            render: MuJoCo's viewer (needs a display).
            faults: faults to inject (tests, campaigns).
            monitor: the fault monitor (default: one with the default hold and stop times).
            hooks: more hooks of the loop (see :class:`~wbcf.loop.Hook`), after the graph's.
            insets: the video's insets of the cameras the controller reads (see
                :func:`wbcf.video.inset_cameras`: True every camera the graph has, False
                none, or these cameras).

        Raises:
            RunInterrupted: Ctrl-C; its ``partial`` is the RunResult so far, outcome
                "interrupted".
        """
        graph, robot, plant = self.graph, self.robot, self.plant
        plant.reset(graph.q0)
        if render:
            plant.viewer()
        if monitor is None:
            sensor = (
                LowPass(graph.sensor_cutoff, graph.control_dt)
                if graph.sensor_cutoff is not None
                else None
            )
            monitor = FaultMonitor(robot, graph.control_dt, wrench_filter=sensor)
        phases = GraphPhases(self, graph.metrics() if graph.metrics is not None else None)
        ticks = round(graph.max_duration / graph.control_dt)
        chain: list[Any] = [phases, *hooks]
        vision = None if graph.vision is None else graph.vision.runtime(self, phases.ctx)
        if vision is not None:  # the sensor: after the phase logic, before the command
            chain.insert(1, vision)
        scene_hook = getattr(graph.scene_builder, "hook", None)
        if scene_hook is not None:  # a scene that moves (before the sensor sees it)
            chain.insert(1, scene_hook(self, phases.ctx))
        frames = None
        if video is not None:
            from wbcf.video import VideoFrames, inset_cameras

            camera = graph.camera
            if camera is None and any(
                plant.model.camera(i).name == "overview" for i in range(plant.model.ncam)
            ):
                camera = "overview"
            shown = inset_cameras(graph.vision, insets)
            frames = VideoFrames(video, camera=camera, insets=shown)
            chain.append(frames)
        if progress:
            chain.append(Progress(ticks, graph.name, label=lambda: phases.visits[-1].name))
        loop = ClosedLoop(None, plant, chain, faults=faults, monitor=monitor)
        start = time.perf_counter()
        try:
            loop.run(ticks)
        except RunInterrupted as interrupt:
            raise RunInterrupted(self._timed(phases.result(), start, frames)) from interrupt
        out = self._timed(phases.result(), start, frames)
        if vision is not None:
            out.vision = vision.arrays()
        if phases.metrics is not None:
            out.metrics = phases.metrics.score(out)
        return out

    @staticmethod
    def _timed(result: RunResult, start: float, frames: Any) -> RunResult:
        """The result with the run's wall times (see :attr:`RunResult.timing`)."""
        wall = time.perf_counter() - start
        if frames is None:
            result.timing = {"simulate_s": wall}
        else:
            timing = frames.timing
            result.timing = {
                "simulate_s": wall - timing["wait_s"],
                "render_s": timing["render_s"],
                "wait_s": timing["wait_s"],
                "workers": timing["workers"],
            }
        return result


__all__ = ["GraphPhases", "GraphRunner", "PhaseVisit", "RunResult"]
