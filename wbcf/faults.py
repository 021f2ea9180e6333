"""Faults of the closed loop: what a sensor, the controller or the plant can do wrong, how the
loop rides through it, and how a test injects it.

:class:`FaultMonitor` is the one piece both closed loops (:func:`wbcf.loop.run` and
:meth:`wbcf.graph.runner.GraphRunner.run`) call each tick:

* :meth:`FaultMonitor.sense` checks the readings. A joint state or a wrist wrench that is
  missing (``None``) or has a NaN or infinite entry is replaced by the last good one (the
  state extrapolated at its last velocity) for at most ``hold_time``; a reading that stays bad
  longer is a failed sensor, and the loop goes into a **safe stop**. A wrist sensor low-pass
  filter (``wrench_filter``) only ever sees good samples.
* :meth:`FaultMonitor.command` asks the controller for its command and checks it: an error
  raised by the controller or a non-finite torque is replaced by the safe stop's torque. In a
  safe stop the controller is not asked: the command is a damped hold against gravity,
  :math:`\\tau = h(q, \\dot q) - K_d M \\dot q`, within the torque limits (without joint
  readings, at the state the model predicts under that command: dead reckoning). The stop
  ends when the arm is at rest (as far as the readings, or the estimate, tell) or after
  ``stop_time``; the run ends with it.
* :meth:`FaultMonitor.observe` checks the plant's state after each step against the joint
  position and velocity limits; a limit the controller did not hold is a fault, told in the
  log (and, for a position limit, in the status of the next commands), with the torques that
  were saturated then.

Every fault is a :class:`FaultEvent` (what, when it started and ended, how bad), logged once
when it starts (``logging``), kept in :attr:`FaultMonitor.events` and written to a run's
summary.

:class:`FaultInjector` makes faults for tests and campaigns: bursts of NaN or infinite wrench
samples, a wrist sensor or the joint encoders that stop (no sample) or read NaN, and pushes
(an external force on a body of the plant, MuJoCo's ``xfrc_applied``).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import mujoco
import numpy as np
import numpy.typing as npt

from wbcf.checks import all_finite
from wbcf.constraints.torque_limits import TorqueLimits
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.filters import LowPass
from wbcf.solvers.command import Command, SolveStatus, damped_hold

if TYPE_CHECKING:
    from wbcf.controller import Controller
    from wbcf.robot import Robot
    from wbcf.sim import MujocoPlant, PlantState

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

#: How long a bad reading is bridged by the last good one before a safe stop [s].
HOLD_TIME = 0.05
#: Longest safe stop [s]; it ends earlier once the robot is at rest.
STOP_TIME = 1.0
#: Damping of the safe stop's hold [1/s]: τ = h − K_d M q̇.
STOP_DAMPING = 20.0
#: At rest: every joint slower than this [rad/s] ...
REST_SPEED = 0.01
#: ... for this long [s].
REST_TIME = 0.1
#: A joint this far past a position limit [rad], or this fraction over a velocity limit, is a
#: violation (the plant's integrator and the controller's one-step model differ slightly).
POSITION_TOLERANCE = 1e-3
VELOCITY_TOLERANCE = 0.02


def _magnitudes_within(values: Array, bounds: Array) -> bool:
    """``(np.abs(values) <= bounds).all()``, for two vectors of one length in Python floats
    (numpy's three calls cost ~3 µs on a 6-vector, these ~1 µs)."""
    if values.ndim == 1 and values.shape == bounds.shape:
        return all(map(operator.le, map(abs, values.tolist()), bounds.tolist()))
    return bool((np.abs(values) <= bounds).all())


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run: what was simulated until then is in :attr:`partial` (a
    :class:`wbcf.loop.Log`, or a :class:`wbcf.graph.runner.RunResult` with outcome
    "interrupted"). Uncaught, it ends the program as Ctrl-C does."""

    def __init__(self, partial: Any) -> None:
        super().__init__("interrupted")
        self.partial = partial


@dataclass
class FaultEvent:
    """One fault of a run.

    Attributes:
        kind: "state", "wrench" (a sensor's reading bad or missing), "command" (the controller
            raised, or returned a non-finite torque), "position limit", "velocity limit" (the
            plant past a limit), "safe stop", "simulation" (the physics diverged).
        start: when it began [s]; end: when it cleared [s] (NaN while it lasts).
        detail: what happened, in words.
        ticks: control ticks it lasted.
        worst: how bad at worst (limits: the excess [rad or rad/s]; sensors: the longest
            stretch without a good sample [s]).
        joints: the joints concerned (limits).
        saturated: joints whose torque was at its bound while a limit was violated.
    """

    kind: str
    start: float
    detail: str
    end: float = math.nan
    ticks: int = 0
    worst: float = 0.0
    joints: list[str] = field(default_factory=list)
    saturated: list[str] = field(default_factory=list)

    @property
    def open(self) -> bool:
        return math.isnan(self.end)

    def describe(self) -> str:
        end = "on" if self.open else f"{self.end:.3f} s"
        return f"{self.kind} fault {self.start:.3f} s → {end}: {self.detail}"

    def as_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        for key in ("start", "end", "worst"):  # to the µs (µrad): no float noise in a summary
            out[key] = round(out[key], 6)
        if self.open:
            out["end"] = None
        return out


@dataclass(frozen=True)
class Reading:
    """What the controller reads in one tick, after the guards: joint state and wrench."""

    q: Array
    v: Array
    wrench: Array | None


class _Guard:
    """One signal: a sample missing or not finite is replaced by the last good one for at
    most ``hold`` seconds (``predict`` may move it on), then the signal has failed."""

    def __init__(self, name: str, hold: float, monitor: FaultMonitor) -> None:
        self.name, self.hold, self.monitor = name, hold, monitor
        self.good: tuple[float, Any] | None = None
        self.event: FaultEvent | None = None

    def __call__(self, t: float, sample: Any, predict: Callable[[float, Any], Any]) -> Any:
        bad = sample is None or not all(map(all_finite, sample))
        if not bad:
            self.good = (t, sample)
            if self.event is not None:
                self.monitor.close(self.event, t)
                self.event = None
            return sample
        missing = "no sample" if sample is None else "non-finite sample"
        if self.event is None:
            self.event = self.monitor.open(self.name, t, f"{self.name} sensor: {missing}")
        self.event.ticks += 1
        since = self.good[0] if self.good is not None else -math.inf
        self.event.worst = max(self.event.worst, t - self.event.start)
        if self.good is None or t - since > self.hold + 1e-9:
            self.monitor.stop(t, f"{self.name} sensor: {missing} for over {self.hold * 1e3:g} ms")
        if self.good is None:
            return None
        return predict(t - self.good[0], self.good[1])


class FaultMonitor:
    """Guards one closed-loop run (see the module docstring).

    Args:
        robot: the controller's robot model (the safe stop computes its hold with it).
        dt: control period [s].
        hold_time: how long the last good reading bridges bad ones [s].
        stop_time: longest safe stop [s] (it ends earlier when the robot is at rest).
        wrench_filter: a low-pass of the wrist sensor, fed with good samples only.
        damping: K_d of the safe stop's hold [1/s].

    Attributes:
        events: every fault so far, in the order they began.
        stopping: the time the safe stop began, or None.
        stop_reason: why the safe stop began.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        *,
        hold_time: float = HOLD_TIME,
        stop_time: float = STOP_TIME,
        wrench_filter: LowPass | None = None,
        damping: float = STOP_DAMPING,
    ) -> None:
        for name, value in (("hold_time", hold_time), ("stop_time", stop_time)):
            if not (math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"{name} must be finite and ≥ 0 [s], got {value!r}")
        if not (math.isfinite(damping) and damping > 0):
            raise ConfigurationError(f"damping must be finite and > 0 [1/s], got {damping!r}")
        self.robot, self.dt = robot, float(dt)
        self.stop_time, self.damping = float(stop_time), float(damping)
        self.wrench_filter = wrench_filter
        self.events: list[FaultEvent] = []
        self.stopping: float | None = None
        self.stop_reason = ""
        self._state = _Guard("state", hold_time, self)
        self._wrench = _Guard("wrench", hold_time, self)
        self._limit_events: dict[str, FaultEvent] = {}
        self._saturated: tuple[Array, npt.NDArray[np.bool_]] | None = None  # (τ applied, clipped)
        self._robot_bound: tuple[Array, Array] | None = None  # (limits, |τ| bound) cached
        self._bound = self._torque_bound(None)
        self._rest_since: float | None = None
        self._done = False
        self._reading: Reading | None = None
        self._estimate: tuple[Array, Array] | None = None
        limits = robot.limits
        self._q_min, self._q_max, self._v_max = limits.q_min, limits.q_max, limits.v_max
        self._v_tolerance = VELOCITY_TOLERANCE * self._v_max

    # ------------------------------------------------------------------ events
    def open(self, kind: str, t: float, detail: str, **extra: Any) -> FaultEvent:
        """Record a fault that begins at t [s] (logged once)."""
        event = FaultEvent(kind, t, detail, **extra)
        self.events.append(event)
        logger.warning("t=%.3f s: %s", t, detail)
        return event

    def close(self, event: FaultEvent, t: float) -> None:
        """The fault is over at t [s]."""
        if event.open:
            event.end = t
            logger.info("t=%.3f s: over: %s", t, event.detail)

    def stop(self, t: float, reason: str) -> None:
        """Begin the safe stop at t [s] (nothing if it began already)."""
        if self.stopping is not None:
            return
        self.stopping, self.stop_reason = t, reason
        self.open("safe stop", t, f"safe stop: {reason}")

    def finish(self, t: float) -> None:
        """End of the run at t [s]: close what is still open (but the safe stop and a sensor
        that never came back, which stay open)."""
        for event in self._limit_events.values():
            self.close(event, t)
        self._limit_events.clear()

    @property
    def done(self) -> bool:
        """The safe stop is over: the robot came to rest (as the readings say, or, without
        joint readings, the model's estimate), or ``stop_time`` has passed."""
        return self._done

    @property
    def faults(self) -> list[dict[str, Any]]:
        """Every fault, as JSON-ready dictionaries."""
        return [e.as_dict() for e in self.events]

    # ------------------------------------------------------------------ per tick
    def sense(
        self,
        t: float,
        q: Array | None,
        v: Array | None,
        wrench: Array | None,
        has_wrench: bool = True,
    ) -> Reading:
        """The readings the controller gets at t [s], guarded (see the module docstring).

        Args:
            t: time [s]. q, v: joint state read (None: no sample). wrench: wrist wrench read
            (None: no sample). has_wrench: whether the plant has a wrist sensor at all.
        """
        state = self._state(t, None if q is None or v is None else (q, v), self._predict)
        if state is None:  # no good state ever: nothing can be commanded but zero torque
            n = self.robot.nv
            state = (np.full(n, math.nan), np.zeros(n))
        w = None
        if has_wrench:
            w = self._wrench(t, None if wrench is None else (wrench,), lambda age, good: good)
            w = None if w is None else w[0]
            if w is not None and self.wrench_filter is not None:
                w = self.wrench_filter(w)
            if w is None:
                w = np.zeros(6)  # never a good sample yet: safe stop is under way
        self._reading = Reading(np.asarray(state[0]), np.asarray(state[1]), w)
        return self._reading

    def _predict(self, age: float, good: tuple[Array, Array]) -> tuple[Array, Array]:
        """The state ``age`` seconds after the last good one: moved on at its velocity; in a
        safe stop, the model's own prediction under the stop's torques (dead reckoning: the
        damped hold then brings the estimate, and the arm, to rest)."""
        if self._estimate is not None:
            return self._estimate
        q, v = good
        return q + age * v, v

    def command(self, controller: Controller, t: float, reading: Reading) -> Command:
        """The controller's command for ``reading``, or the safe stop's; always finite and
        within the torque limits of the robot and of the stack's TorqueLimits (clipped to
        them: a QP meets its bounds only to its tolerance)."""
        self._bound = self._torque_bound(controller)
        if self.stopping is None:
            try:
                command = controller.step(reading.q, reading.v, reading.wrench)
            except WbcfError as error:
                self.open("command", t, f"controller raised {type(error).__name__}: {error}")
                self.stop(t, f"the controller raised {type(error).__name__}")
            else:
                if all_finite(command.tau):
                    return self._annotated(self._within_bounds(command))
                bad = np.flatnonzero(~np.isfinite(command.tau)).tolist()
                self.open("command", t, f"non-finite torque on joints {bad}")
                self.stop(t, "non-finite torque command")
        return self._safe_stop(controller, t, reading)

    def observe(
        self, t: float, q: Array, v: Array, tau_applied: Array, clipped: npt.NDArray[np.bool_]
    ) -> None:
        """Check the plant's state at t [s] (after a step) against the joint limits, and
        whether a safe stop has come to its end. ``tau_applied`` and ``clipped`` are the
        plant's: a limit passed while torques were at their bounds says which."""
        self._saturated = (tau_applied, clipped)  # which joints: only if a limit is passed
        if self._limit_events or not self._within_limits(q, v):
            over_q = np.maximum(q - self._q_max, self._q_min - q)
            over_v = np.abs(v) - self._v_max
            self._limit(t, "position limit", over_q, POSITION_TOLERANCE, "rad")
            self._limit(t, "velocity limit", over_v, self._v_tolerance, "rad/s")
        if self.stopping is not None and not self._done:
            if self._estimate is not None:
                # no joint readings: only the model's estimate says the arm is at rest, and
                # nothing can hold it any longer without them (a real arm's brakes take over)
                v = self._estimate[1]
            if np.all(np.abs(v) < REST_SPEED):
                self._rest_since = t if self._rest_since is None else self._rest_since
            else:
                self._rest_since = None
            rested = self._rest_since is not None and t - self._rest_since >= REST_TIME
            if rested or t - self.stopping >= self.stop_time - 1e-9:
                self._done = True

    # ------------------------------------------------------------------ internals
    def _within_limits(self, q: Array, v: Array) -> bool:
        """True if :meth:`observe`'s arrays would find no joint past a limit (the common
        case, when no limit fault is open either: nothing to do), decided joint by joint in
        Python floats: the same subtractions and comparisons, with ``a > tol or b > tol`` for
        ``maximum(a, b) > tol`` (which it implies: a NaN in a or b makes maximum NaN, never
        past). False if some joint may be past: the arrays decide then."""
        for q_i, v_i, low, high, v_max, v_tol in zip(
            q.tolist(),
            v.tolist(),
            self._q_min.tolist(),
            self._q_max.tolist(),
            self._v_max.tolist(),
            self._v_tolerance.tolist(),
            strict=True,
        ):
            if q_i - high > POSITION_TOLERANCE or low - q_i > POSITION_TOLERANCE:
                return False
            if abs(v_i) - v_max > v_tol:
                return False
        return True

    def _limit(self, t: float, kind: str, over: Array, tol: Array | float, unit: str) -> None:
        bad = over > tol
        if not bad.any() and (
            not self._limit_events or not any(e.kind == kind for e in self._limit_events.values())
        ):
            return  # the common case: nothing past this kind of limit, nothing to close
        names = self.robot.joint_names
        for i, name in enumerate(names):
            key = f"{kind} {name}"
            event = self._limit_events.get(key)
            if bad[i]:
                if event is None:
                    saturated = [names[j] for j in np.flatnonzero(self._saturated_now())]
                    why = (
                        f"torques at their bounds on {saturated}"
                        if saturated
                        else "torques within bounds"
                    )
                    event = self.open(
                        kind,
                        t,
                        f"joint {name} past its {kind} by {over[i]:.4f} {unit} ({why})",
                        joints=[name],
                        saturated=saturated,
                    )
                    self._limit_events[key] = event
                event.ticks += 1
                event.worst = max(event.worst, float(over[i]))
            elif event is not None:
                event.detail = event.detail.split(" by ")[0] + f" by up to {event.worst:.4f} {unit}"
                self.close(event, t)
                del self._limit_events[key]

    def _saturated_now(self) -> npt.NDArray[np.bool_]:
        """Joints whose torque the plant clipped, or applied at its bound, in the last step."""
        if self._saturated is None:
            return np.zeros(self.robot.nv, dtype=bool)
        tau_applied, clipped = self._saturated
        return clipped | (np.abs(tau_applied) >= self._bound * (1 - 1e-6))

    def _within_bounds(self, command: Command) -> Command:
        """The command with τ clipped to the torque limits (a QP meets its bounds to its
        tolerance only; the plant must never get more than the limits)."""
        if _magnitudes_within(command.tau, self._bound):  # finite (checked): clipping is a no-op
            return command
        tau = np.clip(command.tau, -self._bound, self._bound)
        return dataclasses.replace(command, tau=tau)

    def _annotated(self, command: Command) -> Command:
        """The command with the status saying which position limits the plant is past now
        (a speed past its limit is in the log's faults only)."""
        if not self._limit_events:  # the common case: no joint past a limit
            return command
        violated = ", ".join(
            e.detail for e in self._limit_events.values() if e.kind == "position limit"
        )
        if not violated:
            return command
        status = dataclasses.replace(
            command.status, ok=False, message=f"{command.status.message}; {violated}"
        )
        return dataclasses.replace(command, status=status)

    def _torque_bound(self, controller: Controller | None) -> Array:
        """|τ| allowed: the robot's limits and those of the controller's TorqueLimits."""
        tau_max = self.robot.limits.tau_max
        if self._robot_bound is None or self._robot_bound[0] is not tau_max:
            self._robot_bound = (tau_max, np.where(np.isfinite(tau_max), tau_max, 1e12))
        bound = self._robot_bound[1]
        if controller is not None:
            for c in controller.stack.constraints:
                if isinstance(c, TorqueLimits):
                    if c.tau_max is None:
                        c.bind(self.robot)
                    assert c.tau_max is not None
                    bound = np.minimum(bound, c.tau_max)
        return bound

    def _safe_stop(self, controller: Controller, t: float, reading: Reading) -> Command:
        """A damped hold against gravity at the guarded state, within the torque limits."""
        robot, n = self.robot, self.robot.nv
        q, v = reading.q, reading.v
        if not np.isfinite(q).all():  # no state ever read: nothing to hold against
            tau, qdd = np.zeros(n), np.zeros(n)
        else:
            robot.update(q, v)
            tau, qdd = damped_hold(robot, self.damping, (-self._bound, self._bound))
            if self._state.event is not None:  # no state read: go on from the model's
                dt = self.dt
                self._estimate = (q + v * dt + 0.5 * qdd * dt * dt, v + qdd * dt)
        status = SolveStatus(ok=False, fallback=1, message=f"safe stop: {self.stop_reason}")
        return Command(tau, qdd, status)


# ---------------------------------------------------------------------------------- injection
FaultKind = Literal["wrench_nan", "wrench_inf", "wrench_stop", "state_nan", "state_stop", "push"]
FAULT_KINDS: tuple[str, ...] = (
    "wrench_nan",
    "wrench_inf",
    "wrench_stop",
    "state_nan",
    "state_stop",
    "push",
)


@dataclass(frozen=True)
class Fault:
    """A fault to inject from ``start`` for ``duration`` seconds of simulated time.

    Attributes:
        kind: "wrench_nan" / "wrench_inf": the wrist sensor reads NaN / ±inf (on random
            channels); "wrench_stop": it gives no sample; "state_nan": the joint encoders read
            NaN; "state_stop": they give no sample; "push": an external force on a body.
        start: [s]; duration: [s] (inf: to the end of the run).
        force: the push, world frame [N]; body: the pushed body (default: the wrist sensor's,
            else the last robot body).
    """

    kind: FaultKind
    start: float
    duration: float = math.inf
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    body: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ConfigurationError(f"fault kind {self.kind!r}: expected one of {FAULT_KINDS}")
        if not (math.isfinite(self.start) and self.start >= 0 and self.duration > 0):
            raise ConfigurationError(
                f"fault {self.kind}: start must be finite ≥ 0 and duration > 0 [s], got "
                f"{self.start!r}, {self.duration!r}"
            )

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


class FaultInjector:
    """Corrupts what the loop reads from a plant, and pushes the plant, as ``faults`` say.

    Args:
        faults: the faults.
        seed: seed of the channels a NaN/inf burst hits.
    """

    def __init__(self, faults: Sequence[Fault], seed: int = 0) -> None:
        self.faults = list(faults)
        self.rng = np.random.default_rng(seed)
        self._pushing: dict[int, np.ndarray] = {}

    def state(self, t: float, q: Array, v: Array) -> tuple[Array | None, Array | None]:
        for f in self.faults:
            if f.active(t) and f.kind == "state_stop":
                return None, None
            if f.active(t) and f.kind == "state_nan":
                q = q.copy()
                q[self.rng.integers(q.size)] = math.nan
        return q, v

    def wrench(self, t: float, wrench: Array | None) -> Array | None:
        if wrench is None:
            return None
        for f in self.faults:
            if not f.active(t):
                continue
            if f.kind == "wrench_stop":
                return None
            if f.kind in ("wrench_nan", "wrench_inf"):
                wrench = wrench.copy()
                channels = self.rng.random(6) < 0.5
                channels[self.rng.integers(6)] = True
                value = math.nan if f.kind == "wrench_nan" else math.inf
                wrench[channels] = value * np.where(self.rng.random(6) < 0.5, 1.0, -1.0)[channels]
        return wrench

    def push(self, plant: MujocoPlant, t: float) -> None:
        """Set the external forces of the pushes active at t [s] (before the plant's step)."""
        model, data = plant.model, plant.data
        for body in self._pushing:
            data.xfrc_applied[body, :3] = 0.0
        self._pushing.clear()
        for f in self.faults:
            if f.kind != "push" or not f.active(t):
                continue
            body = self._body(plant, f.body)
            data.xfrc_applied[body, :3] += np.asarray(f.force, dtype=np.float64)
            self._pushing[body] = data.xfrc_applied[body, :3]
        del model

    @staticmethod
    def _body(plant: MujocoPlant, name: str | None) -> int:
        model = plant.model
        if name is not None:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if body < 0:
                raise ConfigurationError(f"push: no body {name!r} in the plant")
            return int(body)
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ft_sensor")
        if site >= 0:
            return int(model.site_bodyid[site])
        last = int(plant.joint_ids[-1])
        return int(model.jnt_bodyid[last])


def sense(
    plant: MujocoPlant,
    monitor: FaultMonitor,
    injector: FaultInjector | None = None,
    state: PlantState | None = None,
) -> Reading:
    """Read the plant (its ``state``, read now if not given, and, if it has one, the
    gravity-compensated wrist wrench), corrupted by ``injector`` if given, through
    ``monitor``'s guards."""
    state = plant.state() if state is None else state
    q: Array | None = state.q
    v: Array | None = state.v
    has_wrench = plant.has_wrench_sensor
    wrench = plant.wrench(gravity_compensated=True) if has_wrench else None
    if injector is not None:
        q, v = injector.state(state.t, state.q, state.v)
        wrench = injector.wrench(state.t, wrench)
        injector.push(plant, state.t)
    return monitor.sense(state.t, q, v, wrench, has_wrench)


__all__ = [
    "FAULT_KINDS",
    "Fault",
    "FaultEvent",
    "FaultInjector",
    "FaultMonitor",
    "Reading",
    "RunInterrupted",
    "sense",
]
