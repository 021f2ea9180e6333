"""Closing the loop: a controller driving a plant, one straight tick, hooks for the rest.

Every closed loop of wbcf (:func:`run`, a task graph's :class:`~wbcf.graph.GraphRunner`, the
peg-in-hole reference, the vision scenarios) is a :class:`ClosedLoop`; what an application
adds to it is a :class:`Hook`. One tick (:meth:`ClosedLoop.tick`) reads::

    reading = sense(plant)              # joint state, wrist wrench: guarded, low-pass filtered
    hook.before(tick)                   # phase logic, path references, targets, which stack
    command = controller.step(reading)  # through the fault monitor (safe stop, torque bounds)
    plant.step(command.tau)             # one control period
    log.append(...)                     # every signal
    hook.after(tick)                    # recorders, metrics: the plant's state at the tick's end
    outcome = stop conditions           # diverged, safe stop over, hook.stop(tick)
    hook.frame(tick)                    # video frames (wbcf.video), progress

Ctrl-C ends a run with outcome "interrupted" and :class:`~wbcf.faults.RunInterrupted`, whose
``partial`` is the log so far (every hook's :meth:`Hook.finish` has run).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.controller import Controller
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.faults import FaultInjector, FaultMonitor, Reading, RunInterrupted, sense
from wbcf.outputs import atomic
from wbcf.sim import MujocoPlant, PlantState
from wbcf.solvers.command import Command

Array = npt.NDArray[np.float64]

#: Called before each command with (tick index, time [s], controller); may change targets.
TickHook = Callable[[int, float, Controller], None]


@dataclass
class Log:
    """Every signal of a run, one row per control tick.

    Attributes:
        t: time [s]; q, v: joint state [rad, rad/s]; tau: commanded torques [N·m];
        tau_applied: torques the plant applied [N·m]; wrench: wrist wrench [N; N·m] (what the
        environment applies to the tool, its weight compensated, in the sensor frame, as the
        controller read it); errors: ‖task error‖ by task name, one entry per tick (NaN at
        the ticks the task was not in the stack, e.g. in another phase of a task graph); ok:
        whether the solver's status was ok; messages: the solver's message whenever it
        changed, with the tick; outcome: how the run ended ("completed", "safe stop",
        "diverged", "interrupted"); faults: every fault of the run
        (:class:`~wbcf.faults.FaultEvent` as dictionaries).
    """

    joint_names: list[str]
    t: list[float] = field(default_factory=list)
    q: list[Array] = field(default_factory=list)
    v: list[Array] = field(default_factory=list)
    tau: list[Array] = field(default_factory=list)
    tau_applied: list[Array] = field(default_factory=list)
    wrench: list[Array] = field(default_factory=list)
    errors: dict[str, list[float]] = field(default_factory=dict)
    ok: list[bool] = field(default_factory=list)
    messages: list[tuple[int, str]] = field(default_factory=list)
    outcome: str = "completed"
    faults: list[dict[str, Any]] = field(default_factory=list)

    def append(
        self, t: float, q: Array, v: Array, command: Command, applied: Array, wrench: Array | None
    ) -> None:
        self.t.append(t)
        self.q.append(q)
        self.v.append(v)
        self.tau.append(command.tau)
        self.tau_applied.append(applied)
        if wrench is not None:
            self.wrench.append(wrench)
        tick = len(self.t) - 1
        errors = self.errors
        for name, value in command.errors.items():
            values = errors.get(name)
            if values is None:
                values = errors[name] = [math.nan] * tick
            elif len(values) < tick:
                values.extend([math.nan] * (tick - len(values)))
            values.append(value)
        if len(errors) > len(command.errors):  # a task not in this command: NaN this tick
            for values in errors.values():
                if len(values) == tick:
                    values.append(math.nan)
        self.ok.append(command.status.ok)
        if not self.messages or self.messages[-1][1] != command.status.message:
            self.messages.append((len(self.t) - 1, command.status.message))

    def arrays(self) -> dict[str, Array]:
        """The log as numpy arrays (``errors/<task>`` for each task)."""
        out: dict[str, Array] = {
            "t": np.asarray(self.t),
            "q": np.asarray(self.q),
            "v": np.asarray(self.v),
            "tau": np.asarray(self.tau),
            "tau_applied": np.asarray(self.tau_applied),
            "ok": np.asarray(self.ok),
        }
        if self.wrench:
            out["wrench"] = np.asarray(self.wrench)
        for name, values in self.errors.items():
            out[f"errors/{name}"] = np.asarray(values)
        return out

    def save(self, path: str | Path) -> Path:
        """Write the log as a ``.npz`` file (``numpy.load`` reads it)."""
        arrays: dict[str, np.ndarray] = {
            "joint_names": np.asarray(self.joint_names),
            **self.arrays(),
        }
        return save_arrays(path, arrays)


@dataclass
class Tick:
    """One control period of a closed loop, as the hooks see it.

    Attributes:
        index: the tick's number (0 first).
        before: the plant's state when the command was computed.
        reading: what the controller read then (after the fault guards and the wrist
            sensor's filter).
        command: what it sent (None until the command is computed: the ``before`` hooks).
        after: the plant's state one period later, or None if the simulation diverged during
            the period (or before the step).
        outcome: how this tick ended the run, or None if the run goes on.
    """

    index: int
    before: PlantState
    reading: Reading
    command: Command | None = None
    after: PlantState | None = None
    outcome: str | None = None

    @property
    def t(self) -> float:
        """Time at the tick's start [s]."""
        return self.before.t


class Hook:
    """What an application adds to the closed loop: phase logic, path references, filters,
    recorders, stop conditions, video frames, a progress bar.

    A hook overrides any of these methods (the loop calls only those a hook overrides, in the
    order the hooks were given); see the module docstring for where each sits in a tick. Any
    object with some of these methods is a hook too (a module that must not import the loop
    at its own import, e.g. an application's, need not subclass this one).
    """

    def start(self, loop: ClosedLoop) -> str | None:
        """Before the first tick (the plant is where the run starts); an outcome ends the
        run there, before any tick."""
        return None

    def before(self, tick: Tick) -> None:
        """After the plant is read, before the command: phase logic, path references,
        targets; may set ``loop.controller`` (a phase with another stack)."""

    def after(self, tick: Tick) -> None:
        """After the plant's step and the log: recorders and metrics. The plant's derived
        quantities (contacts, site poses, sensors, contact forces) are at the tick's end: the
        step ends with the position and velocity stages of its last state (``mj_step1``) and
        the loop adds the acceleration stage (:meth:`MujocoPlant.forward`), once per tick for
        every hook; ``tick.after`` is None if the simulation diverged."""

    def stop(self, tick: Tick) -> str | None:
        """A stop condition, checked after the loop's own (diverged, safe stop over): an
        outcome ends the run after this tick."""
        return None

    def frame(self, tick: Tick) -> None:
        """Last in every tick, the last one included: video frames, progress."""

    def finish(self, loop: ClosedLoop) -> None:
        """After the last tick, however the run ended (Ctrl-C and errors included);
        ``loop.log.outcome`` says how."""


_UNCHECKED = object()  # no controller checked yet


def _implements(hook: Any, name: str) -> bool:
    """Whether a hook has its own ``name`` method (a :class:`Hook` subclass that overrides
    it, or any object with such a method)."""
    method = getattr(type(hook), name, None)
    return method is not None and method is not getattr(Hook, name)


class ClosedLoop:
    """A controller driving a plant through the fault monitor, with hooks; every signal
    logged (:class:`Log`).

    Faults are ridden through (:class:`~wbcf.faults.FaultMonitor`): a reading bad for longer
    than the monitor's hold time starts a safe stop, and the run ends when the safe stop does
    (outcome "safe stop"); a diverged simulation ends it too ("diverged"). Every fault is in
    ``log.faults``.

    Args:
        controller: computes the commands (a :class:`~wbcf.Controller`, or anything with its
            ``dt``, ``step`` and ``stack``); its ``dt`` must equal the plant's control period.
            None: a hook sets :attr:`controller` before the first command.
        plant: the simulated robot.
        hooks: what the application adds (see :class:`Hook`), called in this order.
        faults: faults to inject (tests, campaigns).
        monitor: the fault monitor (default: one on the controller's robot with its default
            hold and stop times, no wrist filter).
        wrench: read the wrist force/torque sensor (None: if the plant has one; False for a
            controller that never uses it: the reading costs a gravity compensation a tick).

    Attributes:
        controller: the controller of the next command (hooks may replace it).
        log: the run's log.
    """

    def __init__(
        self,
        controller: Any,
        plant: MujocoPlant,
        hooks: Sequence[Any] = (),
        *,
        faults: FaultInjector | None = None,
        monitor: FaultMonitor | None = None,
        wrench: bool | None = None,
    ) -> None:
        if monitor is None:
            if controller is None:
                raise ConfigurationError("a closed loop without a controller needs a monitor")
            monitor = FaultMonitor(controller.robot, plant.control_dt)
        self.controller = controller
        self.plant, self.monitor, self.faults = plant, monitor, faults
        self.hooks = list(hooks)
        self.log = Log(joint_names=list(plant.joint_names))
        self.wrench = plant.has_wrench_sensor if wrench is None else wrench
        if self.wrench and not plant.has_wrench_sensor:
            raise ConfigurationError("wrench=True: the plant has no wrist force/torque sensor")
        self._checked: Any = _UNCHECKED
        self._start, self._before, self._after, self._stop, self._frame, self._finish = (
            [h for h in self.hooks if _implements(h, name)]
            for name in ("start", "before", "after", "stop", "frame", "finish")
        )

    def _controller(self) -> Any:
        """The controller of this tick, its period checked against the plant's (once)."""
        controller = self.controller
        if controller is not self._checked:
            if controller is None:
                raise ConfigurationError("no controller: a hook must set loop.controller")
            if abs(controller.dt - self.plant.control_dt) > 1e-12:
                raise ConfigurationError(
                    f"controller dt={controller.dt} s differs from the plant's control period "
                    f"{self.plant.control_dt} s"
                )
            self._checked = controller
        return controller

    def _sense(self, state: PlantState) -> Reading:
        """What the controller reads at ``state``, through the monitor's guards (with the
        injector's faults): :func:`wbcf.faults.sense`, or without the wrist sensor the joint
        state alone."""
        if self.wrench:
            return sense(self.plant, self.monitor, self.faults, state)
        q: Array | None = state.q
        v: Array | None = state.v
        if self.faults is not None:
            q, v = self.faults.state(state.t, state.q, state.v)
            self.faults.push(self.plant, state.t)
        return self.monitor.sense(state.t, q, v, None, has_wrench=False)

    def tick(self, index: int) -> Tick:
        """One control period (see the module docstring): read the plant (through the
        monitor's guards, with the injector's faults), the hooks before, the command (the
        controller's, or the safe stop's), the plant's step, the limits checked, the log, the
        hooks after, the stop conditions, the frame hooks."""
        plant, monitor = self.plant, self.monitor
        before = plant.state()
        reading = self._sense(before)
        tick = Tick(index, before, reading)
        for hook in self._before:
            hook.before(tick)
        command = monitor.command(self._controller(), before.t, reading)
        tick.command = command
        try:
            tick.after = after = plant.step(command.tau)
        except WbcfError as error:
            monitor.open("simulation", before.t, str(error))
        else:
            monitor.observe(after.t, after.q, after.v, plant.tau_applied, plant.tau_clipped)
        self.log.append(
            before.t,
            before.q,
            before.v,
            command,
            plant.tau_applied,
            reading.wrench if self.wrench else None,
        )
        if self._after:
            if tick.after is not None:
                plant.forward()  # contact forces, F/T sensors at the tick's end (acc stage)
            for hook in self._after:
                hook.after(tick)
        if tick.after is None:
            tick.outcome = "diverged"
        elif monitor.done:
            tick.outcome = "safe stop"
        else:
            for hook in self._stop:
                tick.outcome = hook.stop(tick)
                if tick.outcome is not None:
                    break
        for hook in self._frame:
            hook.frame(tick)
        return tick

    def run(self, ticks: int) -> Log:
        """Run for at most ``ticks`` control periods (outcome "completed" if none ended it).

        Raises:
            RunInterrupted: Ctrl-C; its ``partial`` is the log so far (outcome
                "interrupted").
        """
        log = self.log
        try:
            outcome = None
            for hook in self._start:
                outcome = hook.start(self)
                if outcome is not None:
                    break
            index = 0
            while outcome is None and index < ticks:
                outcome = self.tick(index).outcome
                index += 1
            log.outcome = outcome or "completed"
        except KeyboardInterrupt as interrupt:
            log.outcome = "interrupted"
            raise RunInterrupted(log) from interrupt
        finally:
            self.monitor.finish(self.plant.time)
            log.faults = self.monitor.faults
            for hook in self._finish:
                hook.finish(self)
        return log


class OnTick(Hook):
    """A function ``(tick, t, controller)`` called before each command (:data:`TickHook`)."""

    def __init__(self, function: TickHook) -> None:
        self.function = function
        self.loop: ClosedLoop | None = None

    def start(self, loop: ClosedLoop) -> str | None:
        self.loop = loop
        return None

    def before(self, tick: Tick) -> None:
        assert self.loop is not None
        self.function(tick.index, tick.t, self.loop.controller)


def progress_bar(total: int, desc: str) -> Any:
    """A tqdm progress bar on stderr, or None when stderr is not a terminal (a log file or a
    pipe would receive every redraw)."""
    if not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="tick", file=sys.stderr, desc=desc)


class Progress(Hook):
    """A progress bar on stderr, if it is a terminal (:func:`progress_bar`): a step per tick,
    ``label()`` beside it every 100 ticks, the outcome at the end; a run that ends early ends
    the bar there.

    Args:
        total: the run's ticks at most.
        desc: the bar's title.
        label: what the run is doing (e.g. the phase), or None.
    """

    def __init__(self, total: int, desc: str, label: Callable[[], str] | None = None) -> None:
        self.total, self.desc, self.label = total, desc, label
        self.bar: Any = None

    def start(self, loop: ClosedLoop) -> str | None:
        self.bar = progress_bar(self.total, self.desc)
        return None

    def frame(self, tick: Tick) -> None:
        if self.bar is None:
            return
        self.bar.update(1)
        if self.label is not None and tick.index % 100 == 0:
            self.bar.set_postfix_str(self.label())

    def finish(self, loop: ClosedLoop) -> None:
        if self.bar is None:
            return
        self.bar.total = self.bar.n
        self.bar.set_postfix_str(loop.log.outcome)
        self.bar.close()
        self.bar = None


def run(
    controller: Controller,
    plant: MujocoPlant,
    duration: float,
    on_tick: TickHook | None = None,
    progress: bool = False,
    faults: FaultInjector | None = None,
    monitor: FaultMonitor | None = None,
    hooks: Sequence[Hook] = (),
) -> Log:
    """Run the closed loop for ``duration`` seconds of simulated time (a :class:`ClosedLoop`).

    Each control period: read the plant's state, let ``on_tick`` move targets, compute the
    command, apply it for one period. The run ends early on a diverged simulation
    ("diverged"), at the end of a safe stop ("safe stop", see :class:`ClosedLoop`) or when a
    hook's stop condition says so (its outcome); else ``log.outcome`` is "completed".

    Args:
        controller: computes the commands; its ``dt`` must equal the plant's control period.
        plant: the simulated robot.
        duration: simulated time [s].
        on_tick: optional hook ``(tick, t, controller)`` called before each command.
        progress: show a progress bar on stderr (tqdm), if stderr is a terminal.
        faults: faults to inject (tests, campaigns).
        monitor: the fault monitor (default: one with its default hold and stop times).
        hooks: more hooks (see :class:`Hook`), after ``on_tick``.

    Raises:
        RunInterrupted: Ctrl-C; its ``partial`` is the log so far (outcome "interrupted").
    """
    ticks = round(duration / plant.control_dt)
    extra: list[Hook] = [] if on_tick is None else [OnTick(on_tick)]
    extra += hooks
    if progress:
        extra.append(Progress(ticks, "simulating"))
    loop = ClosedLoop(controller, plant, extra, faults=faults, monitor=monitor)
    loop._controller()  # a wrong period raises before anything runs
    return loop.run(ticks)


def save_arrays(path: str | Path, arrays: dict[str, Any]) -> Path:
    """Write arrays as a compressed ``.npz`` file, atomically (see :func:`wbcf.outputs.atomic`)."""
    with atomic(path) as tmp:
        np.savez_compressed(tmp, **arrays)
    return Path(path)


def jsonable(value: Any) -> Any:
    """A value ``json`` can write: numpy arrays and scalars as Python lists and numbers,
    dictionaries (keys as texts), lists and tuples converted throughout."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


__all__ = [
    "ClosedLoop",
    "Hook",
    "Log",
    "OnTick",
    "Progress",
    "Tick",
    "TickHook",
    "jsonable",
    "progress_bar",
    "run",
    "save_arrays",
]
