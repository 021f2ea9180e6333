"""The task contract: every operational task hands the solvers a :class:`TaskTerms`.

A task regulates a task-space quantity x(q) with Jacobian J (ẋ = J q̇). Each tick it reports

* ``J``: the Jacobian (k × nv),
* ``drift``: :math:`\\dot J \\dot q` (k),
* ``acc_ref``: the reference acceleration ẍ* of a PD law with velocity saturation (8.16-8.17),
* ``error``: x_d ⊖ x, the displacement that takes the current value to the target (k),

so that the solvers ask for :math:`J \\ddot q + \\dot J \\dot q = \\ddot x^*`.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.robot import Robot

Array = npt.NDArray[np.float64]
#: The control period [s] a task that uses one assumes until a controller binds it.
DEFAULT_DT = 0.002
#: A task on no frame passes none to Task.__init__.
_NO_FRAME = object()


@dataclass(frozen=True)
class TaskTerms:
    """What a task hands to the solvers for one tick.

    Attributes:
        name: the task's name (unique in a stack).
        J: task Jacobian, shape (k, nv).
        drift: :math:`\\dot J \\dot q`, shape (k,).
        acc_ref: reference acceleration ẍ*, shape (k,).
        error: x_d ⊖ x, shape (k,).
        velocity: ẋ = J q̇, shape (k,).
        weight: weight of each row inside its level, shape (k,).
        force_selection: Ω_f of the hybrid force/motion law (8.9), shape (k, k), or None for a
            pure motion task; Ω_m = I − Ω_f.
        force_ref: f*, the force reference of the force-controlled directions, shape (k,).
        unilateral: for constraint rows only: +1 / −1 per row if the row only holds the motion
            back in that direction (a joint limit, an obstacle); None for a bilateral task.
    """

    name: str
    J: Array
    drift: Array
    acc_ref: Array
    error: Array
    velocity: Array
    weight: Array
    force_selection: Array | None = None
    force_ref: Array | None = None
    unilateral: Array | None = None

    @property
    def dim(self) -> int:
        return int(self.J.shape[0])

    @property
    def residual_ref(self) -> Array:
        """The right-hand side the solvers regulate J q̈ to: ẍ* − J̇ q̇."""
        return self.acc_ref - self.drift


@dataclass
class Gains:
    """PD gains with velocity saturation (8.16-8.17).

    .. math::

        v_{des} = \\frac{k_p}{k_d}(x_d - x), \\quad
        \\nu = \\min\\left(1, \\frac{v_{max}}{\\lVert v_{des} \\rVert}\\right), \\quad
        \\ddot x^* = \\ddot x_d - k_d(\\dot x - \\dot x_d - \\nu\\, v_{des})

    Attributes:
        kp: stiffness [1/s²].
        kd: damping [1/s]; defaults to critical damping 2√kp.
        v_max: saturation of the commanded approach speed (in the task's units per second),
            or None for no saturation.
    """

    kp: float = 100.0
    kd: float | None = None
    v_max: float | None = None

    def __post_init__(self) -> None:
        self.kp = checks.number("kp", self.kp, checks.NON_NEGATIVE.with_unit("1/s²"))
        if self.kd is None:
            self.kd = 2.0 * math.sqrt(self.kp)
        self.kd = checks.number("kd", self.kd, checks.POSITIVE.with_unit("1/s"))
        self.v_max = checks.optional_number("v_max", self.v_max, checks.POSITIVE)

    @classmethod
    def checked(
        cls,
        owner: str,
        kp: Any,
        kd: Any,
        v_max: Any,
        *,
        names: tuple[str, str, str] = ("kp", "kd", "max_speed"),
        stiffness: checks.Range = checks.STIFFNESS,
        speed: checks.Range = checks.LINEAR_SPEED,
    ) -> Gains:
        """Gains from a task's parameters, each checked against its declared range (the
        bounds the task-graph files use) and named as the task calls it in messages."""
        kp_name, kd_name, v_name = (f"{owner} {n}" for n in names)
        kp_ = checks.number(kp_name, kp, stiffness)
        kd_ = checks.optional_number(kd_name, kd, checks.DAMPING)
        if kd_ is None and kp_ == 0.0:
            raise ConfigurationError(
                f"{kd_name}: give a damping {checks.DAMPING} when {kp_name} is 0 (the default "
                "2√kp would be 0)"
            )
        return cls(kp_, kd_, checks.optional_number(v_name, v_max, speed))

    @classmethod
    def angular(cls, owner: str, kp: Any, kd: Any, max_angular_speed: Any) -> Gains:
        """:meth:`checked` gains of a task's rotation rows (``max_angular_speed`` [rad/s])."""
        return cls.checked(
            owner,
            kp,
            kd,
            max_angular_speed,
            names=("kp", "kd", "max_angular_speed"),
            speed=checks.ANGULAR_SPEED,
        )


def pd_reference(
    error: Array,
    velocity: Array,
    gains: Gains,
    target_velocity: Array | None = None,
    target_acceleration: Array | None = None,
) -> Array:
    """Reference acceleration of the PD law with velocity saturation (8.16-8.17)."""
    kd = float(gains.kd)  # type: ignore[arg-type]
    v_des = (gains.kp / kd) * error
    if gains.v_max is not None:
        norm = float(np.sqrt(v_des @ v_des))
        if norm > gains.v_max:
            v_des = v_des * (gains.v_max / norm)
    relative = velocity if target_velocity is None else velocity - target_velocity
    acc = -kd * (relative - v_des)
    if target_acceleration is not None:
        acc = acc + target_acceleration
    return acc


def weights(weight: float | Sequence[float] | Array, dim: int, what: str) -> Array:
    """A positive weight per row from a scalar or a vector of ``dim`` entries."""
    w = checks.vector(f"{what} weights", weight, bounds=checks.WEIGHT, scalar=True)
    return checks.broadcast(f"{what} weights", w, dim, per="row")


class Task(abc.ABC):
    """Base of every operational task: what it shares with the others, and :meth:`compute`.

    The base holds the task's frame (bound to the robot's frame id by :meth:`bind`), its name,
    the weight of its rows inside its level, its gains (:attr:`gains`, the PD law with
    velocity saturation: :meth:`reference`) and the controller's period for a task whose law
    integrates or filters over time (:attr:`dt`, given by ``Stack.bind(robot, dt)``). A
    concrete task writes its error, Jacobian and drift in :meth:`compute` and hands them to
    :meth:`terms`.

    Args:
        frame: the controlled frame (a non-empty text); not given for a task on no frame
            (joints, image features).
        name: unique name in a stack; a default is derived from the task's type and frame.
        weight: weight of the task's rows inside its level (scalar or one per row).
        rows: the number of rows, when known before :meth:`bind` (checks the weights).
    """

    #: The controlled frame (a task on none has no such attribute).
    frame: str
    #: Whether the task's law reads the control period :attr:`dt`.
    uses_dt: bool = False
    #: Gains of the task's law (:class:`Gains` for the PD law of :meth:`acc_ref`).
    gains: Any
    #: Weight of each row (set at construction or, where the rows depend on the robot, bind).
    _weights: Array

    def __init__(
        self,
        frame: Any = _NO_FRAME,
        *,
        name: str | None = None,
        weight: float | Sequence[float] = 1.0,
        rows: int | None = None,
    ) -> None:
        if frame is not _NO_FRAME:
            self.frame = checks.text(f"{type(self).__name__} frame", frame)
        self.name = checks.optional_text(f"{type(self).__name__} name", name) or self.default_name()
        self.weight = weight
        self._fid: int | None = None
        if rows is not None:
            self._weights = weights(weight, rows, f"task {self.name!r}")

    def default_name(self) -> str:
        return type(self).__name__

    @abc.abstractmethod
    def compute(self, robot: Robot) -> TaskTerms:
        """The task's terms at the robot's current state (after ``robot.update``)."""

    def carry_over(self, previous: Task) -> None:  # noqa: B027 - optional hook
        """Take over the internal state (an integrator, a filter) of the task this one
        replaces when a task graph changes phase: same name and type. Nothing by default."""

    def bind(self, robot: Robot, dt: float | None = None) -> None:
        """Resolve names against a robot and take the controller's period ``dt`` [s] (None:
        keep the task's); called once when a stack meets a robot, ``Stack.bind(robot, dt)``.

        Raises:
            FrameNotFound: the task's frame is not the robot's.
            ConfigurationError: the task was given a ``dt`` other than the controller's.
        """
        frame = getattr(self, "frame", None)
        if frame is not None:
            self._fid = robot.frame_id(frame)
        if dt is not None and self.uses_dt:
            self._take_period(dt)

    def _period(self, dt: Any) -> float:
        """The ``dt`` a task that uses one was given (None: the controller's, ``DEFAULT_DT``
        until it is bound), remembered to be checked against the controller's."""
        self._dt_given = checks.optional_number(
            f"task {self.name!r} dt", dt, checks.POSITIVE.with_unit("s")
        )
        return DEFAULT_DT if self._dt_given is None else self._dt_given

    def _take_period(self, dt: float) -> None:
        given = getattr(self, "_dt_given", None)
        if given is not None and not math.isclose(given, dt, rel_tol=1e-9):
            raise ConfigurationError(
                f"task {self.name!r} was given dt = {given:g} s, but its controller runs at "
                f"dt = {dt:g} s: leave dt out (the controller's is taken)"
            )
        self.dt = dt

    def acc_ref(
        self,
        error: Array,
        velocity: Array,
        target_velocity: Array | None = None,
        target_acceleration: Array | None = None,
    ) -> Array:
        """ẍ* of the PD law with velocity saturation (8.16-8.17) with the task's gains."""
        return pd_reference(error, velocity, self.gains, target_velocity, target_acceleration)

    def frame_index(self, robot: Robot) -> int:
        """pinocchio id of the task's frame (``self._fid``, set by :meth:`bind`), bound on
        first use."""
        if getattr(self, "_fid", None) is None:
            self.bind(robot)
        fid: int | None = getattr(self, "_fid", None)
        if fid is None:
            raise TypeError(f"{type(self).__name__}.bind sets no frame (_fid)")
        return fid

    def terms(
        self, J: Array, drift: Array, acc_ref: Array, error: Array, velocity: Array
    ) -> TaskTerms:
        """The task's TaskTerms, with its name and its per-row weights (``self._weights``)."""
        return TaskTerms(
            name=self.name,
            J=J,
            drift=drift,
            acc_ref=acc_ref,
            error=error,
            velocity=velocity,
            weight=self._weights,
        )

    def describe(self) -> str:
        """One line for the stack's repr."""
        return f"{type(self).__name__}({self.name!r})"

    def __repr__(self) -> str:
        return self.describe()


__all__ = [
    "DEFAULT_DT",
    "Gains",
    "Task",
    "TaskTerms",
    "pd_reference",
    "weights",
]
