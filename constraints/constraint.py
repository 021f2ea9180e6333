"""The constraint contract: a constraint hands the solvers a :class:`ConstraintTerms`.

A constraint speaks to both solvers:

* to the null-space solver (WBCF, §8.2) through ``locks``: the rows that are active this tick,
  as a top-priority task (e.g. a joint in its activation zone held by an attractor, 8.11-8.15),
  marked unilateral so that the solver releases a row the rest of the stack would pull away
  from the limit anyway;
* to the stacked QP through inequalities on the joint accelerations q̈: bounds
  ``acc_lower ≤ q̈ ≤ acc_upper``, general rows ``lower ≤ C q̈ ≤ upper``, and torque bounds
  ``tau_lower ≤ τ ≤ tau_upper`` (the solver writes them on q̈ through τ = M q̈ + h).

The null-space solver cannot impose inequalities; it saturates τ to the torque bounds and
says so in its status.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from wbcf.robot import Robot
from wbcf.tasks.task import TaskTerms

Array = npt.NDArray[np.float64]

#: What a solver reads of a constraint: the null-space solver its locks, the stacked QP its
#: inequalities, the potential-field composition its artificial forces (torque bounds are
#: given in every form).
Form = Literal["locks", "inequalities", "potentials"]


@dataclass(frozen=True)
class ConstraintTerms:
    """What a constraint hands to the solvers for one tick (every field optional).

    Attributes:
        name: the constraint's name.
        locks: null-space mode: the active rows as a task (None when nothing is active).
        acc_lower, acc_upper: bounds on q̈ [rad/s²], shape (nv,), ±inf where free.
        C, lower, upper: general inequalities lower ≤ C q̈ ≤ upper, C of shape (m, nv).
        tau_lower, tau_upper: bounds on τ [N·m], shape (nv,).
        potential_J, potential_force: potential-field mode (§7.1): the artificial forces F
            [N or N·m] and their Jacobian J (m × nv), adding Jᵀ F to the torque.
    """

    name: str
    locks: TaskTerms | None = None
    acc_lower: Array | None = None
    acc_upper: Array | None = None
    C: Array | None = None
    lower: Array | None = None
    upper: Array | None = None
    tau_lower: Array | None = None
    tau_upper: Array | None = None
    potential_J: Array | None = None
    potential_force: Array | None = None


class Constraint(abc.ABC):
    """Base of every safety constraint: a name and :meth:`compute`."""

    def __init__(self, *, name: str | None = None) -> None:
        self.name = name or type(self).__name__

    @abc.abstractmethod
    def compute(self, robot: Robot, dt: float, form: Form = "inequalities") -> ConstraintTerms:
        """The constraint's terms at the robot's current state.

        Args:
            robot: the robot, updated for this tick.
            dt: the control period [s].
            form: what the solver reads ("locks" or "inequalities"); the other may be left out.
        """

    def bind(self, robot: Robot) -> None:  # noqa: B027 - optional hook
        """Resolve names and limits against a robot (once, when a stack meets a robot)."""

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    def __repr__(self) -> str:
        return self.describe()


__all__ = ["Constraint", "ConstraintTerms", "Form"]
