"""What a solver returns: the command and an honest account of how it was obtained."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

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
    terms: tuple[LevelTerms, ...] = ()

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
    J = np.vstack([t.J for t in tasks])
    r = np.concatenate([t.acc_ref - t.drift for t in tasks])
    return J, r, np.concatenate([t.weight for t in tasks])


def force_feedforward(levels: Sequence[LevelTerms], n: int) -> Array | None:
    """Σ Jᵀ Ω_f f* over every task with a force part (None when there is none) [N·m]."""
    total = None
    for lt in levels:
        for t in lt.tasks:
            if t.force_selection is not None and t.force_ref is not None:
                tau = t.J.T @ (t.force_selection @ t.force_ref)
                total = tau if total is None else total + tau
    return total


def level_residual(tasks: Sequence[TaskTerms], qdd: Array) -> float:
    """‖J q̈ + J̇ q̇ − ẍ*‖ over the tasks of a level (unweighted)."""
    total = 0.0
    for t in tasks:
        d = t.J @ qdd + t.drift - t.acc_ref
        total += float(d @ d)
    return float(np.sqrt(total))


def task_errors(levels: Sequence[LevelTerms]) -> dict[str, float]:
    """‖x_d ⊖ x‖ of every task, by name."""
    return {t.name: math.sqrt(float(t.error @ t.error)) for lt in levels for t in lt.tasks}


def torque_bounds(levels: Sequence[LevelTerms], n: int) -> tuple[Array, Array] | None:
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
    "Command",
    "LevelStatus",
    "SolveStatus",
    "force_feedforward",
    "level_residual",
    "stack_rows",
    "task_errors",
    "torque_bounds",
]
