"""The constraint contract: each solver reads one form of a constraint, a small container.

A constraint implements the method of each form it has; a solver reads only the container of
its own form (``Stack.evaluate(robot, dt, Locks)`` calls every constraint's ``locks``):

* :meth:`locks` → :class:`Locks`, for the null-space solver (WBCF, §8.2): the rows that are
  active this tick, as top-priority tasks (e.g. a joint in its activation zone held by an
  attractor, 8.11-8.15), marked unilateral so that the solver releases a row the rest of the
  stack would pull away from the limit anyway (``release="motion"``), or whose reference the
  rest of the stack meets anyway (``release="reference"``: a damper's row, or a speed row);
* :meth:`inequalities` → :class:`Inequalities`, for the stacked QP: inequalities on the joint
  accelerations q̈, bounds ``acc_lower ≤ q̈ ≤ acc_upper``, general rows ``lower ≤ C q̈ ≤ upper``,
  and torque bounds ``tau_lower ≤ τ ≤ tau_upper`` (the solver writes them on q̈ through
  τ = M q̈ + h);
* :meth:`potentials` → :class:`Potentials`, for the potential-field composition (§7.1): the
  artificial forces F and their Jacobian J, adding Jᵀ F to the torque.

Torque bounds are in every container: the null-space and potential-field solvers cannot
impose them as inequalities, they saturate τ to them and say so in their status. Every
container has ``unmet``: what the constraint cannot hold this tick with the torques available,
which makes a solver's status not ok and goes into its message.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.robot import Robot
from wbcf.tasks.task import Gains, TaskTerms

Array = npt.NDArray[np.float64]

#: How the null-space solver releases a lock's unilateral rows (see :class:`Lock`).
Release = Literal["motion", "reference"]


def _nan(x: Array | None) -> bool:
    """A bound holding NaN (±inf is an absent bound)."""
    return x is not None and bool(np.isnan(x).any())


def _nonfinite(x: Array | None) -> bool:
    return x is not None and not math.isfinite(float(x.sum()))


@dataclass(frozen=True)
class Form:
    """What every form of a constraint holds for one tick, whichever solver it is for.

    Attributes:
        name: the constraint's name.
        tau_lower, tau_upper: bounds on τ [N·m] (keyword only): the stacked QP's inequalities
            on τ, the other solvers saturate their command to them.
        unmet: what the constraint cannot hold this tick with the torques available (keyword
            only; its bounds were widened to the hardest stop they allow), or "" when it
            holds; the solver's status is then not ok and says so.
    """

    #: The method of a constraint that returns this form.
    method: ClassVar[str]

    name: str
    tau_lower: Array | None = field(default=None, kw_only=True)
    tau_upper: Array | None = field(default=None, kw_only=True)
    unmet: str = field(default="", kw_only=True)

    def nonfinite(self) -> bool:
        """A NaN torque bound, or a non-finite value of the form's own fields."""
        return _nan(self.tau_lower) or _nan(self.tau_upper) or self._nonfinite_terms()

    def _nonfinite_terms(self) -> bool:
        return False


@dataclass(frozen=True)
class Inequalities(Form):
    """The stacked QP's form of a constraint for one tick (every field optional).

    Attributes (besides :class:`Form`'s, τ bounds of shape (nv,)):
        acc_lower, acc_upper: bounds on q̈ [rad/s²], shape (nv,), ±inf where free.
        C, lower, upper: general inequalities lower ≤ C q̈ ≤ upper, C of shape (m, nv).
    """

    method: ClassVar[str] = "inequalities"

    acc_lower: Array | None = None
    acc_upper: Array | None = None
    C: Array | None = None
    lower: Array | None = None
    upper: Array | None = None

    def _nonfinite_terms(self) -> bool:
        """A NaN bound on q̈ or C q̈, or a non-finite entry of C."""
        return (
            _nan(self.acc_lower)
            or _nan(self.acc_upper)
            or _nan(self.lower)
            or _nan(self.upper)
            or _nonfinite(self.C)
        )


@dataclass(frozen=True)
class Lock:
    """Rows the null-space solver locks above the tasks of the constraint's level.

    Attributes:
        terms: the rows, as a task (``terms.unilateral``: the sign s of each row's limit).
        release: when the solver drops a unilateral row (ÿ_free = J q̈ + J̇q̇ of the command
            without any lock). "motion": when s ÿ_free ≤ 0 and s ẏ ≤ 0 (the rest of the stack
            pulls away from the limit and the row does not move toward it). "reference": when
            s (ÿ_free − ÿ*) ≤ 0, the command without locks meets the row's reference anyway,
            so the row acts as the inequality s ÿ ≤ s ÿ* (a damper's, as in the stacked QP).
    """

    terms: TaskTerms
    release: Release = "motion"


@dataclass(frozen=True)
class Locks(Form):
    """The null-space solver's form of a constraint for one tick.

    Attributes (besides :class:`Form`'s):
        locks: the active rows, in groups that share a release rule (empty when nothing is
            active).
    """

    method: ClassVar[str] = "locks"

    locks: tuple[Lock, ...] = ()

    def _nonfinite_terms(self) -> bool:
        """A non-finite Jacobian or reference of a lock."""
        return any(_nonfinite(k.terms.J) or _nonfinite(k.terms.acc_ref) for k in self.locks)


@dataclass(frozen=True)
class Potentials(Form):
    """The potential-field form of a constraint for one tick (§7.1, 7.3-7.9).

    Attributes (besides :class:`Form`'s):
        J, force: the artificial forces F [N or N·m] and their Jacobian J (m × nv): the
            solver adds Jᵀ F to the torque (both None: no force this tick).
    """

    method: ClassVar[str] = "potentials"

    J: Array | None = None
    force: Array | None = None

    def _nonfinite_terms(self) -> bool:
        """A non-finite force or Jacobian."""
        return _nonfinite(self.J) or _nonfinite(self.force)


#: What a constraint hands a solver for one tick: the container of the solver's form.
ConstraintTerms = Inequalities | Locks | Potentials
#: The forms, by the container each returns.
FORMS: tuple[type[Form], ...] = (
    Inequalities,
    Locks,
    Potentials,
)


def lock_zone(
    y: Array, approach: Array, margin: float | Array, a_brake: Array
) -> npt.NDArray[np.bool_]:
    """The rows :func:`lock_law` activates, from y ≥ 0 and ``approach`` = min(ẏ, 0): inside
    the zone y < ``margin``, or too fast to stop at ``a_brake`` before it."""
    return (y < margin) | (y - approach * approach / (2.0 * a_brake) < margin)


def lock_law(
    y: Array,
    yd: Array,
    margin: float | Array,
    a_brake: Array,
    gains: Gains,
    dt: float,
    hold: npt.NDArray[np.bool_] | None = None,
) -> tuple[npt.NDArray[np.bool_], Array, Array]:
    """The null-space lock of a 1-D limit y ≥ 0: which rows are active, their ÿ*, their error.

    A row is active inside the zone y < ``margin``, or outside it when the limit comes so fast
    that braking at ``a_brake`` would not stop it before the zone (y − ẏ²/(2 a_brake) <
    margin, ẏ < 0). Its reference is the larger of the attractor to the zone's boundary
    (inside the zone: ÿ* = k_p (margin − y) − k_d ẏ with the speed saturation, 8.11-8.15) and
    the constant deceleration that stops the motion halfway into the zone,
    ÿ* = ẏ² / (2 max(y − margin/2, y/2)), at most |ẏ| / Δt (a stop within one control
    period; past the limit, y ≤ 0, the attractor alone pushes back). That deceleration is
    0 where the row does not approach its limit, so ÿ* ≥ 0: the row never slows a motion
    away from the limit.

    ``hold``: rows held by a hysteresis (``JointLimits``: latched in the band just past the
    zone's boundary, after being inside). They are active, and their reference is the
    attractor to the boundary from outside, the brake kept while they approach their limit:
    ÿ* = max(k_p (margin − y) − k_d ẏ (saturated both ways), brake if ẏ < 0). It may be
    negative (it slows a motion out of the zone, or pulls the row back to the boundary): such
    a row is meant as the inequality ÿ ≥ ÿ* (released where the rest of the stack meets it),
    never as an equality driving the row toward its limit. (Held rows inside the zone get
    the same attractor, whose ÿ* > 0 there is the one without ``hold``, to the bit.)
    """
    approach = np.minimum(yd, 0.0)
    inside = y < margin
    active = lock_zone(y, approach, margin, a_brake)
    room = np.maximum(np.maximum(y - 0.5 * margin, 0.5 * y), 1e-9)
    brake = np.where(y > 0.0, np.minimum(approach * approach / (2.0 * room), -approach / dt), 0.0)
    error = np.maximum(margin - y, 0.0)
    kd = float(gains.kd)  # type: ignore[arg-type]
    v_des = (gains.kp / kd) * error
    if gains.v_max is not None:
        v_des = np.minimum(v_des, gains.v_max)
    attract = np.where(inside, -kd * (yd - v_des), -np.inf)
    ref = np.maximum(attract, brake)
    if hold is None or not hold.any():
        return active, ref, error
    # the attractor on both sides of the boundary (v_des < 0 in the band), the brake only
    # while approaching; inside the zone v_held is v_des (the same operations on the same
    # positive numbers), so a held row's ÿ* > 0 is ref's
    v_held = (gains.kp / kd) * (margin - y)
    if gains.v_max is not None:
        v_held = np.minimum(np.maximum(v_held, -gains.v_max), gains.v_max)
    held = np.maximum(-kd * (yd - v_held), np.where(approach < 0.0, brake, -np.inf))
    return active | hold, np.where(hold, held, ref), error


class Constraint:
    """Base of every safety constraint: a name, and one method per form it has.

    A constraint implements each of these it can give (and only those):

    * ``inequalities(robot, dt) -> Inequalities`` (the stacked QP's),
    * ``locks(robot, dt) -> Locks`` (the null-space solver's),
    * ``potentials(robot, dt) -> Potentials`` (the potential-field composition's),

    each at the robot's current state (updated for this tick), ``dt`` the control period [s].
    A solver given a constraint without its form raises a ConfigurationError naming the
    forms the constraint has (:meth:`forms`).
    """

    #: The name of a constraint given none (the class's name if empty).
    default_name = ""

    def __init__(self, *, name: str | None = None) -> None:
        given = checks.optional_text(f"{type(self).__name__} name", name)
        self.name = given or self.default_name or type(self).__name__

    @classmethod
    def forms(cls) -> tuple[str, ...]:
        """The names of the forms this constraint has ("inequalities", "locks", "potentials")."""
        return tuple(f.method for f in FORMS if callable(getattr(cls, f.method, None)))

    def bind(self, robot: Robot) -> None:
        """Resolve names and limits against a robot (once, when a stack meets a robot)."""

    def bind_stack(self, constraints: Sequence[Constraint]) -> None:
        """Learn from the other constraints of the stack (after every entry is bound), e.g.
        the torque limits that braking at a joint limit must stay within."""

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    def __repr__(self) -> str:
        return self.describe()


__all__ = [
    "FORMS",
    "Constraint",
    "ConstraintTerms",
    "Inequalities",
    "Lock",
    "Locks",
    "Potentials",
    "Release",
    "lock_law",
    "lock_zone",
]
