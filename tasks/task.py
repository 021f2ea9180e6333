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
import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, TypedDict

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.robot import Robot
from wbcf.tasks.params import KD as _KD
from wbcf.tasks.params import KP as _KP
from wbcf.tasks.params import SPEEDS as _SPEEDS

Array = npt.NDArray[np.float64]
#: The control period [s] a task that uses one assumes until a controller binds it.
DEFAULT_DT = 0.002
#: A task on no frame passes none to Task.__init__.
_NO_FRAME = object()


@dataclass(frozen=True, init=False)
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

    def __init__(
        self,
        name: str,
        J: Array,
        drift: Array,
        acc_ref: Array,
        error: Array,
        velocity: Array,
        weight: Array,
        force_selection: Array | None = None,
        force_ref: Array | None = None,
        unilateral: Array | None = None,
    ) -> None:
        # the fields above, in their order (tests/test_tasks2_speed.py checks it): a frozen
        # dataclass's own __init__ sets them one object.__setattr__ at a time (~1.6 µs more
        # for ten, several terms a tick); one update of the instance's dict is the same
        self.__dict__.update(
            name=name,
            J=J,
            drift=drift,
            acc_ref=acc_ref,
            error=error,
            velocity=velocity,
            weight=weight,
            force_selection=force_selection,
            force_ref=force_ref,
            unilateral=unilateral,
        )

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


def _times(J: Array, v: Array) -> Array:
    """J @ v. For a row-major J, ``ndarray.dot``: the same BLAS call (gemv, row-major, not
    transposed), ~0.6 µs less; the rows of a column-major J (a strided view) are another
    call for ``dot`` than for ``@``, whose bits differ (tests/test_tasks2_speed.py)."""
    return J.dot(v) if J.flags.c_contiguous else J @ v  # type: ignore[no-any-return]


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
        norm = math.sqrt(v_des.dot(v_des))  # = float(np.sqrt(v_des @ v_des)), to the bit
        if norm > gains.v_max:
            v_des = v_des * (gains.v_max / norm)
    relative = velocity if target_velocity is None else velocity - target_velocity
    acc = -kd * (relative - v_des)
    if target_acceleration is not None:
        acc = acc + target_acceleration
    return acc


def _pd_reference_per_row(
    error: Array,
    velocity: Array,
    laws: tuple[tuple[slice, Gains], ...],
    ratio: Array,
    damping: Array,
    target_velocity: Array | None,
    target_acceleration: Array | None,
) -> Array:
    """:func:`pd_reference` of each group of rows of ``laws`` (consecutive slices covering
    the rows), on the whole vectors at once: ``ratio`` = k_p/k_d and ``damping`` = −k_d of
    each row. Every operation is elementwise, or on a group's own rows (the saturation), so
    each row gets the numbers of its group's call, to the bit."""
    v_des = ratio * error
    for rows, gains in laws:
        if gains.v_max is not None:
            part = v_des[rows].copy()  # a new array, as the norm of pd_reference's own
            norm = math.sqrt(part.dot(part))
            if norm > gains.v_max:
                v_des[rows] = part * (gains.v_max / norm)
    relative = velocity if target_velocity is None else velocity - target_velocity
    acc = damping * (relative - v_des)
    if target_acceleration is not None:
        acc = acc + target_acceleration
    return acc


def weights(weight: float | Sequence[float] | Array, dim: int, what: str) -> Array:
    """A positive weight per row from a scalar or a vector of ``dim`` entries."""
    w = checks.vector(f"{what} weights", weight, bounds=checks.WEIGHT, scalar=True)
    return checks.broadcast(f"{what} weights", w, dim, per="row")


class Options(TypedDict, total=False):
    """The keyword arguments the base :class:`Task` takes for every task: ``weight`` (of its
    rows inside its level, a scalar or one per row) and ``name`` (unique in a stack; default
    from the task's type and frame)."""

    weight: float | Sequence[float]
    name: str | None


class PDOptions(Options, total=False):
    """A task with the PD law (8.16-8.17) also takes ``kp`` (stiffness [1/s²]; None: kd²/4)
    and ``kd`` (damping [1/s]; None: critical, 2√kp)."""

    kp: float | None
    kd: float | None


class LinearOptions(PDOptions, total=False):
    """The PD law with the approach speed saturated: ``max_speed`` [m/s] or None."""

    max_speed: float | None


class AngularOptions(PDOptions, total=False):
    """The PD law with the rotation rate saturated: ``max_angular_speed`` [rad/s] or None."""

    max_angular_speed: float | None


class FrameOptions(PDOptions, total=False):
    """The PD law of a frame's placement: ``max_linear_speed`` [m/s] saturates its position
    rows, ``max_angular_speed`` [rad/s] its rotation rows (None: no saturation)."""

    max_linear_speed: float | None
    max_angular_speed: float | None


class RimOptions(LinearOptions, AngularOptions, total=False):
    """``max_speed`` [m/s] saturates the distance rows, ``max_angular_speed`` [rad/s] the
    angle rows."""


class JointOptions(PDOptions, total=False):
    """The PD law on joints: ``v_max`` [rad/s] saturates the vector of joint speeds."""

    v_max: float | None


#: The annotation each shared option has in the signatures (for ``help`` and ``inspect``).
_ANNOTATIONS = {
    "weight": "float | Sequence[float]",
    "name": "str | None",
    "kp": "float",
    "kd": "float | None",
}


class Kinematics(NamedTuple):
    """What a concrete task writes for one tick (:meth:`Task.kinematics`); the base adds the
    PD reference and hands the solvers its :class:`TaskTerms`.

    Attributes:
        J: task Jacobian, shape (k, nv).
        drift: :math:`\\dot J \\dot q`, shape (k,).
        error: x_d ⊖ x, shape (k,) (ė = −J q̇ for a fixed target).
        velocity: ẋ = J q̇, shape (k,); None: the base computes J q̇.
        target_velocity: ẋ_d, fed forward (k,), or None.
        target_acceleration: ẍ_d, fed forward (k,), or None.
    """

    J: Array
    drift: Array
    error: Array
    velocity: Array | None = None
    target_velocity: Array | None = None
    target_acceleration: Array | None = None


class Task(abc.ABC):
    """Base of every operational task: what it shares with the others, and the tick's template.

    The base holds the task's frame (bound to the robot's frame id by :meth:`bind`), its name,
    the weight of its rows inside its level, its gains and the controller's period for a task
    whose law integrates or filters over time (:attr:`dt`, given by ``Stack.bind(robot, dt)``).

    A concrete task says which keyword options it takes by :attr:`options` (a TypedDict of
    this module: :class:`LinearOptions` = kp, kd, max_speed, weight, name, ...), annotates its
    ``__init__``'s ``**options: Unpack[LinearOptions]`` and passes them on to this one, which
    checks them (the ranges of :mod:`wbcf.tasks.params`, the same a task-graph file is
    checked against) and builds a :class:`Gains` per speed limit: :attr:`gains` for one,
    :attr:`linear_gains` and :attr:`angular_gains` for a linear and an angular one. The
    signature ``help`` and ``inspect.signature`` show lists every option with its default
    (:attr:`default_kp`). Then the task writes its error, Jacobian and drift in
    :meth:`kinematics`; :meth:`compute` adds the velocity J q̇, the PD reference with
    saturation (:meth:`reference`, per group of rows :attr:`laws`) and the weights. A task
    with another law overrides :meth:`reference`, one with more to hand over (a force
    reference) :meth:`compute`.

    Args:
        frame: the controlled frame (a non-empty text); not given for a task on no frame
            (joints, image features).
        rows: the number of rows, when known before :meth:`bind` (checks the weights; else
            the task calls :meth:`set_rows` when it knows them).
        options: the task's :attr:`options` (weight, name, and the gains of a PD task).
    """

    #: The keyword options the task takes (a TypedDict of this module).
    options: ClassVar[type] = Options
    #: The stiffness [1/s²] a task with the PD law has when given none.
    default_kp: ClassVar[float | None] = 100.0
    #: The controlled frame (a task on none has no such attribute).
    frame: str
    #: Whether the task's law reads the control period :attr:`dt`.
    uses_dt: bool = False
    #: Gains of the task's law (:class:`Gains` for the PD law of :meth:`reference`).
    gains: Any
    #: The PD law's groups of rows, each with its gains (its own saturation); set by the
    #: base for a task with one speed limit (all rows), by the task otherwise.
    laws: tuple[tuple[slice, Gains], ...] = ()
    #: The gains of a task with a linear and an angular speed limit (set by the base).
    linear_gains: Gains
    angular_gains: Gains
    #: Weight of each row (set at construction or, where the rows depend on the robot, bind).
    _weights: Array

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is not None:
            init.__signature__ = _signature(init, cls)

    def __init__(self, frame: Any = _NO_FRAME, *, rows: int | None = None, **options: Any) -> None:
        cls = type(self)
        known = _option_names(cls.options)
        unknown = [key for key in options if key not in known]
        if unknown:
            raise TypeError(
                f"{cls.__name__}() got an unexpected keyword argument {unknown[0]!r}; its "
                f"options are {sorted(known)}"
            )
        if frame is not _NO_FRAME:
            self.frame = checks.text(f"{cls.__name__} frame", frame)
        name = options.get("name")
        self.name = checks.optional_text(f"{cls.__name__} name", name) or self.default_name()
        self.weight = options.get("weight", 1.0)
        self._fid: int | None = None
        if rows is not None:
            self.set_rows(rows)
        else:  # the rows are known later: check the weights' values now
            checks.vector(
                f"task {self.name!r} weights", self.weight, bounds=checks.WEIGHT, scalar=True
            )
        if "kp" in known:
            self._build_gains(options, [key for key in known if key in _SPEEDS])

    def _build_gains(self, options: dict[str, Any], speeds: list[str]) -> None:
        owner = f"task {self.name!r}"
        kp = options.get("kp", type(self).default_kp)
        kd = options.get("kd")
        if kp is None:  # critical damping from kd: kp = kd² / 4
            kd = checks.number(f"{owner} kd", kd, _KD.range)
            kp = kd * kd / 4.0
        built = [
            Gains.checked(
                owner,
                kp,
                kd,
                options.get(speed),
                names=("kp", "kd", speed),
                stiffness=_KP.range,
                speed=_SPEEDS[speed].range,
            )
            for speed in speeds
        ] or [Gains.checked(owner, kp, kd, None)]
        if len(built) == 1:
            self.gains = built[0]
            self.laws = ((slice(None), self.gains),)
        else:
            for speed, gains in zip(speeds, built, strict=True):
                angular = _SPEEDS[speed].dimension == "angular_speed"
                setattr(self, "angular_gains" if angular else "linear_gains", gains)

    def set_rows(self, rows: int) -> None:
        """The number of the task's rows, once known: its per-row weights from :attr:`weight`."""
        self._weights = weights(self.weight, rows, f"task {self.name!r}")

    def default_name(self) -> str:
        return type(self).__name__

    def kinematics(self, robot: Robot) -> Kinematics:
        """The task's Jacobian, drift and error at the robot's current state (after
        ``robot.update``): what a concrete task writes."""
        raise NotImplementedError(
            f"{type(self).__name__} writes kinematics(robot) -> Kinematics(J, drift, error) "
            "(or its own compute)"
        )

    def compute(self, robot: Robot) -> TaskTerms:
        """The task's terms at the robot's current state (after ``robot.update``): its
        :meth:`kinematics`, the velocity J q̇ and the :meth:`reference`."""
        k, velocity, w = self._motion(robot)
        return TaskTerms(
            name=self.name,
            J=k.J,
            drift=k.drift,
            acc_ref=self.reference(k, velocity),
            error=k.error,
            velocity=velocity,
            weight=w,
        )

    def _motion(self, robot: Robot) -> tuple[Kinematics, Array, Array]:
        """The tick's :meth:`kinematics`, the velocity J q̇ and the rows' weights: what
        :meth:`compute` hands over besides the reference."""
        k = self.kinematics(robot)
        velocity = _times(k.J, robot.v) if k.velocity is None else k.velocity
        w = self._weights
        if w.shape[0] != k.error.shape[0]:  # a task whose rows change (a plane reached)
            w = w[: k.error.shape[0]]
        return k, velocity, w

    def reference(self, k: Kinematics, velocity: Array) -> Array:
        """ẍ* of the PD law with velocity saturation (8.16-8.17) for the task's kinematics
        ``k`` and velocity ẋ, per group of rows of :attr:`laws` (one call where every group
        has the same law and none saturates); a task with another law overrides it."""
        error, feed_v, feed_a = k.error, k.target_velocity, k.target_acceleration
        laws = self.laws
        first = laws[0][1]
        if len(laws) == 1 or all(
            g.v_max is None and g.kp == first.kp and g.kd == first.kd for _, g in laws
        ):
            return pd_reference(error, velocity, first, feed_v, feed_a)
        per_row = self._row_gains(error.shape[0])
        if per_row is not None:
            return _pd_reference_per_row(error, velocity, laws, *per_row, feed_v, feed_a)
        acc = np.empty(error.shape[0])
        for rows, gains in laws:
            acc[rows] = pd_reference(
                error[rows],
                velocity[rows],
                gains,
                None if feed_v is None else feed_v[rows],
                None if feed_a is None else feed_a[rows],
            )
        return acc

    def _row_gains(self, n: int) -> tuple[Array, Array] | None:
        """k_p/k_d and −k_d of each of the ``n`` rows, from :attr:`laws` whose groups are
        consecutive slices covering the rows once (else None). Kept while the laws' rows and
        gains are the same (compared each call: gains may be changed in place)."""
        key = (n, [(rows, gains.kp, gains.kd) for rows, gains in self.laws])
        cached: tuple[Any, tuple[Array, Array] | None] | None = getattr(self, "_row_gains_of", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        ratio: list[float] = []
        damping: list[float] = []
        for rows, gains in self.laws:
            if not isinstance(rows, slice):
                ratio = []
                break
            start, stop, step = rows.indices(n)
            if step != 1 or start != len(ratio) or stop < start:
                ratio = []
                break
            kd = float(gains.kd)  # type: ignore[arg-type]
            ratio += [gains.kp / kd] * (stop - start)
            damping += [-kd] * (stop - start)
        found = (np.array(ratio), np.array(damping)) if ratio and len(ratio) == n else None
        self._row_gains_of = (key, found)
        return found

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

    def frame_index(self, robot: Robot) -> int:
        """pinocchio id of the task's frame (``self._fid``, set by :meth:`bind`), bound on
        first use."""
        if getattr(self, "_fid", None) is None:
            self.bind(robot)
        fid: int | None = getattr(self, "_fid", None)
        if fid is None:
            raise TypeError(f"{type(self).__name__}.bind sets no frame (_fid)")
        return fid

    def describe(self) -> str:
        """One line for the stack's repr."""
        gains = getattr(self, "gains", None) or getattr(self, "linear_gains", None)
        kp = f", kp={gains.kp:g}" if isinstance(gains, Gains) else ""
        return f"{type(self).__name__}({self.name!r}{kp})"

    def __repr__(self) -> str:
        return self.describe()


def _option_names(options: type) -> tuple[str, ...]:
    """The keys of an options TypedDict, its bases' first."""
    names: list[str] = []
    for klass in reversed(options.__mro__):
        for key in getattr(klass, "__annotations__", {}):
            if key not in names and key in _ANNOTATIONS | _SPEEDS.keys():
                names.append(key)
    return tuple(names)


def _signature(init: Any, cls: type[Task]) -> inspect.Signature:
    """The signature of a task's ``__init__`` with its ``**options`` written out: each
    option of ``cls.options`` it does not take by name, keyword-only, with its default."""
    signature = inspect.signature(init)
    own = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    if len(own) == len(signature.parameters):
        return signature
    taken = {p.name for p in own}
    defaults = {"weight": 1.0, "name": None, "kp": cls.default_kp, "kd": None}
    added = [
        inspect.Parameter(
            key,
            inspect.Parameter.KEYWORD_ONLY,
            default=defaults.get(key),
            annotation=_ANNOTATIONS.get(key, "float | None"),
        )
        for key in _option_names(cls.options)
        if key not in taken
    ]
    # the options' order of today's signatures: the gains, then weight and name
    added.sort(key=lambda p: p.name in ("weight", "name"))
    return signature.replace(parameters=[*own, *added])


__all__ = [
    "DEFAULT_DT",
    "AngularOptions",
    "FrameOptions",
    "Gains",
    "JointOptions",
    "Kinematics",
    "LinearOptions",
    "Options",
    "PDOptions",
    "RimOptions",
    "Task",
    "TaskTerms",
    "pd_reference",
    "weights",
]
