"""What a solver returns: the command and an honest account of how it was obtained."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.errors import ConfigurationError
from wbcf.robot import Robot
from wbcf.stack import LevelTerms
from wbcf.tasks.task import TaskTerms

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LevelStatus:
    """How one priority level was solved.

    Attributes:
        index: level number, 1 = highest.
        solved: False when the level could not be solved (the command then comes from the
            levels above it).
        message: the solver's word on it ("ok", "infeasible", ...).
    """

    index: int
    solved: bool
    message: str = "ok"


@dataclass(frozen=True)
class SolveStatus:
    """The account of one solve.

    Attributes:
        ok: every level was solved and nothing was saturated.
        levels: one :class:`LevelStatus` per level with tasks.
        saturated: the torque was clipped to its limits (null-space solver).
        fallback: index of the first level that failed, or None.
        locks: names of the constraint rows active this tick (null-space solver).
        message: one line for a log.
    """

    ok: bool
    levels: tuple[LevelStatus, ...] = ()
    saturated: bool = False
    fallback: int | None = None
    locks: tuple[str, ...] = ()
    message: str = "ok"


@dataclass(frozen=True)
class Command:
    """The command of one control tick.

    Attributes:
        tau: joint torques [N·m].
        qdd: joint accelerations the command produces on the model [rad/s²].
        status: how it was obtained.
        errors: ‖x_d ⊖ x‖ of each task by name (units of the task).
    """

    tau: Array
    qdd: Array
    status: SolveStatus
    errors: dict[str, float] = field(default_factory=dict)
    terms: tuple[LevelTerms[Any], ...] = ()

    def residuals(self) -> dict[int, float]:
        """‖J q̈ + J̇ q̇ − ẍ*‖ of each level with tasks (1 = highest) under this command."""
        return {
            i: level_residual(lt.tasks, self.qdd) for i, lt in enumerate(self.terms, 1) if lt.tasks
        }


def stack_rows(tasks: Sequence[TaskTerms]) -> tuple[Array, Array, Array]:
    """The rows of one level's tasks, unweighted: (J, ẍ* − J̇q̇, weight per row)."""
    if len(tasks) == 1:
        t = tasks[0]
        return t.J, t.acc_ref - t.drift, t.weight
    J = np.concatenate([t.J for t in tasks])
    r = np.concatenate([t.acc_ref - t.drift for t in tasks])
    return J, r, np.concatenate([t.weight for t in tasks])


def force_feedforward(levels: Sequence[LevelTerms[Any]], n: int) -> Array | None:
    """Σ Jᵀ Ω_f f* over every task with a force part (None when there is none) [N·m]."""
    total = None
    for lt in levels:
        for t in lt.tasks:
            if t.force_selection is not None and t.force_ref is not None:
                # (.dot: the BLAS calls of @, bit for bit, without the ufunc machinery)
                tau = t.J.T.dot(t.force_selection.dot(t.force_ref))
                total = tau if total is None else total + tau
    return total


#: Joint damping of the safe fallback command [1/s]: τ = h − k M q̇, i.e. q̈ = −k q̇.
HOLD_DAMPING = 10.0

#: Largest change, relative to max(1, ‖J q̈‖), a lower level may make to what a higher one
#: achieves before the solvers call the priority broken and drop the lower level.
PRIORITY_TOLERANCE = 1e-6


def damped_hold(
    robot: Robot,
    damping: float = HOLD_DAMPING,
    bounds: tuple[Array, Array] | None = None,
) -> tuple[Array, Array]:
    """The safe hold: gravity and Coriolis compensated and every joint velocity damped,
    q̈ = −k q̇, τ = M q̈ + h = h − k M q̇ (k = ``damping`` [1/s]), with τ clipped to
    ``bounds`` (τ_lower, τ_upper) when given, q̈ then what the clipped τ gives.

    The one hold of the solvers' fallbacks (k = ``HOLD_DAMPING``) and of the fault monitor's
    safe stop (:class:`wbcf.faults.FaultMonitor`, its own k).

    Returns:
        (τ [N·m], q̈ [rad/s²]).
    """
    qdd = hold_acceleration(robot, damping)
    tau = robot.h + robot.M @ qdd
    if bounds is not None:
        clipped = np.minimum(np.maximum(tau, bounds[0]), bounds[1])
        if not np.array_equal(clipped, tau):
            tau = clipped
            qdd = robot.M_inv @ (tau - robot.h)
    return tau, qdd


def hold_acceleration(robot: Robot, damping: float = HOLD_DAMPING) -> Array:
    """The q̈ = −k q̇ of :func:`damped_hold` (k = ``damping`` [1/s]), without its τ."""
    return -damping * robot.v


@functools.cache
def unit_rows(n: int) -> tuple[Array, Array, Array]:
    """I (n×n), zeros(n) and ones(n), read-only, made once per size: the rows of a level on
    every joint (the hold), which the solvers read and never write."""
    arrays = (np.eye(n), np.zeros(n), np.ones(n))
    for a in arrays:
        a.flags.writeable = False
    return arrays


def _bad(x: Array | None) -> bool:
    return x is not None and not math.isfinite(float(x.sum()))


def nonfinite_entries(level: LevelTerms[Any]) -> list[str]:
    """Names of the level's tasks and constraints whose terms hold NaN (or ±inf where a
    number is needed); empty when every term is finite."""
    names = [
        t.name
        for t in level.tasks
        if _bad(t.J) or _bad(t.drift) or _bad(t.acc_ref) or _bad(t.weight) or _bad(t.force_ref)
    ]
    names += [c.name for c in level.constraints if c.nonfinite()]
    return names


def malformed_terms(tasks: Sequence[TaskTerms], n: int) -> str:
    """What is wrong with the shapes of these tasks' terms for a robot of n joints, as an
    error's message ("" when nothing): J is m × n, ẍ*, J̇q̇ and the weights have its m rows,
    a force part an m × m selection and m references. Checked only when a solver's algebra
    failed on them (a task's bug): the common path pays nothing for it."""
    for t in tasks:
        J = np.asarray(t.J)
        if J.ndim != 2 or J.shape[1] != n:
            return (
                f"task {t.name!r} gave J of shape {J.shape}; the robot has {n} joints: (rows, {n})"
            )
        m = J.shape[0]
        shapes: dict[str, tuple[int, ...]] = {"acc_ref": (m,), "drift": (m,), "weight": (m,)}
        if t.force_selection is not None or t.force_ref is not None:
            shapes.update(force_selection=(m, m), force_ref=(m,))
        for name, shape in shapes.items():
            found = np.shape(getattr(t, name))
            if found != shape:
                return f"task {t.name!r} gave {name} of shape {found}; its J has {m} rows: {shape}"
    return ""


def check_terms(tasks: Sequence[TaskTerms], n: int) -> None:
    """Raise a ConfigurationError with :func:`malformed_terms`' message, if it has one (a
    solver's algebra failed on these tasks' terms: it says which term of which task)."""
    problem = malformed_terms(tasks, n)
    if problem:
        raise ConfigurationError(problem)


def unmet_constraints(levels: Sequence[LevelTerms[Any]]) -> str:
    """What the constraints of the levels cannot hold this tick (their containers' ``unmet``),
    as one line, or ""."""
    return "; ".join(f"{c.name}: {c.unmet}" for lt in levels for c in lt.constraints if c.unmet)


@functools.cache
def _solved(index: int) -> LevelStatus:
    """The status of a solved level (immutable, so one object per index serves every tick)."""
    return LevelStatus(index, True)


def level_statuses(
    levels: Sequence[LevelTerms[Any]], fallback: int | None, reason: str
) -> tuple[LevelStatus, ...]:
    """One status per level with tasks: solved above ``fallback``, dropped from it on."""
    statuses = []
    for i, lt in enumerate(levels, 1):
        if not lt.tasks:
            continue
        if fallback is None or i < fallback:
            statuses.append(_solved(i))
        else:
            why = reason if i == fallback else f"below dropped level {fallback}"
            statuses.append(LevelStatus(i, False, why))
    return tuple(statuses)


def level_residual(tasks: Sequence[TaskTerms], qdd: Array) -> float:
    """‖J q̈ + J̇ q̇ − ẍ*‖ over the tasks of a level (unweighted)."""
    total = 0.0
    for t in tasks:
        d = t.J @ qdd + t.drift - t.acc_ref
        total += float(d @ d)
    return float(np.sqrt(total))


def task_errors(levels: Sequence[LevelTerms[Any]]) -> dict[str, float]:
    """‖x_d ⊖ x‖ of every task, by name."""
    # e.dot(e): the BLAS call of e @ e, bit for bit, ~1 µs less
    return {t.name: math.sqrt(float(t.error.dot(t.error))) for lt in levels for t in lt.tasks}


def torque_bounds(levels: Sequence[LevelTerms[Any]], n: int) -> tuple[Array, Array] | None:
    """Intersection of every constraint's torque bounds, or None when there are none.

    With a single constraint the arrays are that constraint's own: read them, don't write.
    """
    lower: Array | None = None
    upper: Array | None = None
    for lt in levels:
        for c in lt.constraints:
            if c.tau_lower is not None:
                lower = c.tau_lower if lower is None else np.maximum(lower, c.tau_lower)
            if c.tau_upper is not None:
                upper = c.tau_upper if upper is None else np.minimum(upper, c.tau_upper)
    if lower is None and upper is None:
        return None
    return (
        np.full(n, -np.inf) if lower is None else lower,
        np.full(n, np.inf) if upper is None else upper,
    )


__all__ = [
    "HOLD_DAMPING",
    "PRIORITY_TOLERANCE",
    "Command",
    "LevelStatus",
    "SolveStatus",
    "check_terms",
    "damped_hold",
    "force_feedforward",
    "hold_acceleration",
    "level_residual",
    "level_statuses",
    "malformed_terms",
    "nonfinite_entries",
    "stack_rows",
    "task_errors",
    "torque_bounds",
    "unit_rows",
]
