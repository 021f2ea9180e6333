"""Checks of the arguments of the Python API, shared by its constructors and setters.

Each check takes the parameter's name as a message should say it (``"task 'pose:flange' kp"``),
the value, and what the value must be. It returns the value in the form the code uses (a
float, a float vector, a unit vector, a tuple of names), or raises a
:class:`~wbcf.errors.WbcfError` subclass whose message says what was expected (the range and
its unit, the shape, the options) and what was given:

* :class:`~wbcf.errors.ParameterTypeError`: not a number, not a text, not the expected object;
* :class:`~wbcf.errors.ShapeError`: a vector or matrix of the wrong shape;
* :class:`~wbcf.errors.NonFiniteError`: NaN or infinity;
* :class:`~wbcf.errors.ConfigurationError`: out of its range, not a unit vector, not one of
  the options.

The ranges of the parameters that task-graph files declare too (``wbcf.graph.types``) are
named here (:data:`STIFFNESS`, :data:`LINEAR_SPEED`, ...) with the same bounds, so that both
front ends accept and refuse the same values.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from wbcf.errors import ConfigurationError, NonFiniteError, ParameterTypeError, ShapeError

Array = npt.NDArray[np.float64]
T = TypeVar("T")

#: A unit vector whose norm is within this of 1 is normalized; any other is refused.
UNIT_TOLERANCE = 1e-3
#: How far from orthonormal (‖RᵀR − I‖, entrywise) a given rotation matrix may be.
ROTATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Range:
    """An interval of allowed values (inclusive bounds unless open), with its unit."""

    low: float | None = None
    high: float | None = None
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    def contains(self, x: float) -> bool:
        if self.low is not None and (x < self.low or (self.low_open and x == self.low)):
            return False
        return self.high is None or not (x > self.high or (self.high_open and x == self.high))

    def __str__(self) -> str:
        low, high = self.low, self.high
        if low is not None and high is not None:
            left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
            text = f"in {left}{low:g}, {high:g}{right}"
        elif low is not None:
            text = f"{'>' if self.low_open else '≥'} {low:g}"
        elif high is not None:
            text = f"{'<' if self.high_open else '≤'} {high:g}"
        else:
            text = "finite"
        return f"{text} [{self.unit}]" if self.unit else text

    def with_unit(self, unit: str) -> Range:
        return Range(self.low, self.high, unit, self.low_open, self.high_open)


ANY = Range()
POSITIVE = Range(0.0, low_open=True)
NON_NEGATIVE = Range(0.0)
#: (0, 1]: a fraction of something that must not vanish.
FRACTION = Range(0.0, 1.0, low_open=True)

# Bounds shared with the task-graph files (wbcf.graph.types declares the same ones).
#: Task stiffness k_p.
STIFFNESS = Range(0.0, 1e5, "1/s²")
#: Task damping k_d; > 0 since v_des = (k_p / k_d) e.
DAMPING = Range(0.0, 1e4, "1/s", low_open=True)
#: Rates such as an integral gain or a damping that may vanish.
RATE = Range(0.0, 1e4, "1/s")
#: Saturation of a linear approach speed, and path or seam speeds.
LINEAR_SPEED = Range(1e-6, 10.0, "m/s")
#: Saturation of an angular approach rate.
ANGULAR_SPEED = Range(1e-6, 50.0, "rad/s")
#: Weight of a task's rows inside its level.
WEIGHT = Range(1e-9)
#: Contact forces and force thresholds of task-graph files [N]: a manipulator's wrist pushes
#: far less (the loader checks each push against what the torque limits apply at q0).
MAX_PUSH = 1000.0
PUSH = Range(-MAX_PUSH, MAX_PUSH, "N")


def shown(value: Any, limit: int = 60) -> str:
    """A short repr of a given value for a message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _kind(value: Any) -> str:
    return type(value).__name__


# ---------------------------------------------------------------------------------- scalars
def number(name: str, value: Any, bounds: Range = ANY) -> float:
    """A finite float within ``bounds``.

    Accepts Python and numpy numbers and arrays of one element (what a task graph's stored
    values give); refuses booleans, texts and None.
    """
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise ShapeError(
                f"{name} must be one number {bounds}, got an array of shape {value.shape}"
            )
        value = value.reshape(-1)[0]
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ParameterTypeError(
            f"{name} must be a number {bounds}, got {shown(value)} ({_kind(value)})"
        )
    x = float(value)
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be a finite number {bounds}, got {x}")
    if not bounds.contains(x):
        raise ConfigurationError(f"{name} must be {bounds}, got {x:g}")
    return x


def optional_number(name: str, value: Any, bounds: Range = ANY) -> float | None:
    """None, or a number within ``bounds`` (see :func:`number`)."""
    if value is None:
        return None
    try:
        return number(name, value, bounds)
    except ParameterTypeError:
        raise ParameterTypeError(
            f"{name} must be None or a number {bounds}, got {shown(value)} ({_kind(value)})"
        ) from None


def positive(name: str, value: Any, unit: str = "") -> float:
    """A finite number > 0."""
    return number(name, value, POSITIVE.with_unit(unit))


def non_negative(name: str, value: Any, unit: str = "") -> float:
    """A finite number ≥ 0."""
    return number(name, value, NON_NEGATIVE.with_unit(unit))


def integer(name: str, value: Any, bounds: Range = ANY) -> int:
    """An int within ``bounds`` (booleans refused)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise ParameterTypeError(
            f"{name} must be an integer {bounds}, got {shown(value)} ({_kind(value)})"
        )
    if not bounds.contains(float(value)):
        raise ConfigurationError(f"{name} must be an integer {bounds}, got {value}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """True or False."""
    if not isinstance(value, bool | np.bool_):
        raise ParameterTypeError(f"{name} must be True or False, got {shown(value)}")
    return bool(value)


# ---------------------------------------------------------------------------------- names
def text(name: str, value: Any) -> str:
    """A non-empty text (a frame, joint or task name)."""
    if not isinstance(value, str) or not value:
        raise ParameterTypeError(
            f"{name} must be a non-empty text, got {shown(value)} ({_kind(value)})"
        )
    return value


def optional_text(name: str, value: Any) -> str | None:
    """None, or a non-empty text."""
    return None if value is None else text(name, value)


def _listing(options: Iterable[Any]) -> str:
    return ", ".join(repr(o) for o in options)


def one_of(name: str, value: T, options: Sequence[T] | Mapping[T, str]) -> T:
    """One of the options; a mapping gives each option a meaning for the message."""
    try:
        ok = value in options
    except (TypeError, ValueError):  # unhashable for a mapping, or an array's ambiguous ==
        ok = False
    if not ok:
        if isinstance(options, Mapping):
            listing = ", ".join(f"{o!r} ({meaning})" for o, meaning in options.items())
        else:
            listing = _listing(options)
        raise ConfigurationError(f"{name} must be one of {listing}, got {shown(value)}")
    return value


def names(
    name: str, value: Any, options: Sequence[str] | None = None, *, allow_empty: bool = False
) -> tuple[str, ...]:
    """Distinct texts (a sequence, not one text), each among ``options`` if given."""
    expected = "distinct names" + (f" among {_listing(options)}" if options is not None else "")
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise ParameterTypeError(
            f"{name} must be a sequence of {expected}, got {shown(value)} ({_kind(value)})"
        )
    items = tuple(value)
    bad = [i for i in items if not isinstance(i, str) or (options is not None and i not in options)]
    if bad or len(set(items)) != len(items) or (not items and not allow_empty):
        least = "" if allow_empty else ", at least one"
        raise ConfigurationError(f"{name} must be {expected}{least}, got {list(items)!r}")
    return items


def instance(name: str, value: Any, cls: type[T] | tuple[type, ...], expected: str) -> T:
    """An instance of ``cls`` (``expected`` says what that is)."""
    if not isinstance(value, cls):
        raise ParameterTypeError(f"{name} must be {expected}, got {shown(value)} ({_kind(value)})")
    return value  # type: ignore[return-value]


# ---------------------------------------------------------------------------------- arrays
def _float_array(name: str, value: Any, expected: str) -> Array:
    if isinstance(value, str | bytes | bool | np.bool_) or value is None:
        raise ShapeError(f"{name}: expected {expected}, got {shown(value)}")
    try:
        array = np.asarray(value)
        if array.dtype == np.bool_:
            raise TypeError("booleans are not numbers")
        return np.asarray(array, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: expected {expected}, got {shown(value)}") from exc


def _non_finite(name: str, array: Array, allow_inf: bool = False) -> None:
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if bad.any():
        what = "NaN" if allow_inf else "non-finite values"
        raise NonFiniteError(f"{name}: {what} at indices {np.flatnonzero(bad).tolist()}")


def shape_of(value: Any) -> tuple[int, ...] | None:
    """The shape of an array-like value, None for a ragged nesting."""
    try:
        return tuple(np.shape(value))
    except ValueError:
        return None


#: Up to this many entries, :func:`all_finite` sums a float vector in Python floats
#: (``tolist`` + ``sum``, ~0.4 µs for 6 entries); longer ones take one dot product (~0.8 µs).
SMALL_VECTOR = 32


def _sum_is_finite(vector: Array) -> bool:
    """For a float vector: whether one sum, of its entries in Python floats if it is short,
    of their squares (a dot product) if not, is finite. True: every entry is finite (a NaN or
    an infinity makes any sum non-finite); False: some entry is not, or the sum overflowed."""
    if vector.size <= SMALL_VECTOR:
        return math.isfinite(sum(vector.tolist()))
    return math.isfinite(vector.dot(vector))


def all_finite(value: Any) -> bool:
    """Whether every entry of an array is finite (``np.isfinite(value).all()``), for a float
    vector with one sum (:func:`_sum_is_finite`; the full check decides an overflow)."""
    if type(value) is np.ndarray and value.ndim == 1 and value.dtype == np.float64:
        if _sum_is_finite(value):
            return True
    return bool(np.isfinite(value).all())


def finite_vector(name: str, value: Any, size: int | None = None) -> Array:
    """A vector of finite floats, of ``size`` entries if given."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 1
        and (size is None or value.shape[0] == size)
        and _sum_is_finite(value)  # every entry is finite (or an overflow: decided below)
    ):
        return value  # the common case in the control loop, checked cheaply
    expected = "a vector" if size is None else f"{size} numbers"
    array = _float_array(name, value, expected)
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        shape = "(n,)" if size is None else f"({size},)"
        raise ShapeError(f"{name}: expected shape {shape}, got shape {array.shape}")
    _non_finite(name, array)
    return array


def vector(
    name: str,
    value: Any,
    size: int | None = None,
    *,
    bounds: Range = ANY,
    allow_inf: bool = False,
    scalar: bool = False,
) -> Array:
    """A vector (of ``size`` entries if given; a single number too if ``scalar``, returned
    with shape ()) whose entries lie within ``bounds`` (infinite ones only if ``allow_inf``)."""
    shapes = f"({size},)" if size is not None else "(n,)"
    expected = ("a number or " if scalar else "") + f"a vector of shape {shapes}"
    array = _float_array(name, value, expected)
    if not (
        (scalar and array.ndim == 0)
        or (array.ndim == 1 and (size is None or array.shape[0] == size))
    ):
        raise ShapeError(f"{name}: expected {expected}, got shape {array.shape}")
    _non_finite(name, array, allow_inf)
    flat = array.reshape(-1)
    outside = [
        i for i, x in enumerate(flat) if not (bounds.contains(x) or (allow_inf and math.isinf(x)))
    ]
    if outside and array.ndim == 0:
        raise ConfigurationError(f"{name} must be {bounds}, got {flat[0]:g}")
    if outside:
        raise ConfigurationError(
            f"{name}: every entry must be {bounds}, got {flat[outside].tolist()} "
            f"at indices {outside}"
        )
    return array


def broadcast(name: str, value: Array, size: int, per: str = "joint") -> Array:
    """A number or a vector (from :func:`vector` with ``scalar=True``) as ``size`` entries."""
    if value.ndim == 1 and value.shape[0] != size:
        raise ShapeError(
            f"{name}: expected a number or {size} values (one per {per}), got {value.shape[0]}"
        )
    return np.broadcast_to(value, (size,)).copy()


def unit_vector(name: str, value: Any, size: int = 3, tol: float = UNIT_TOLERANCE) -> Array:
    """A unit vector: normalized when its norm is within ``tol`` of 1, refused otherwise."""
    v = finite_vector(name, value, size)
    norm = float(np.sqrt(v @ v))
    if abs(norm - 1.0) > tol:
        raise ConfigurationError(
            f"{name} must be a unit vector (norm 1 ± {tol:g}), got {v.tolist()} of norm {norm:.6g}"
        )
    return v / norm


def matrix(name: str, value: Any, shape: tuple[int, ...]) -> Array:
    """A finite float array of the given shape."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == shape
        and math.isfinite(value.sum())  # finite iff every entry is (or an overflow: below)
    ):
        return value  # e.g. a path's pose target, every tick
    expected = "×".join(str(n) for n in shape) + " numbers"
    array = _float_array(name, value, expected)
    if array.shape != shape:
        raise ShapeError(f"{name}: expected shape {shape}, got shape {array.shape}")
    _non_finite(name, array.reshape(-1))
    return array


def rotation(name: str, value: Any, tol: float = ROTATION_TOLERANCE) -> Array:
    """A 3×3 rotation matrix (orthonormal within ``tol``, determinant +1)."""
    R = matrix(name, value, (3, 3))
    if not np.allclose(R.T @ R, np.eye(3), atol=tol) or np.linalg.det(R) < 0:
        raise ConfigurationError(
            f"{name}: not a rotation matrix (RᵀR = I within {tol:g} and det R = +1 required)"
        )
    return R


__all__ = [
    "ANGULAR_SPEED",
    "ANY",
    "DAMPING",
    "FRACTION",
    "LINEAR_SPEED",
    "MAX_PUSH",
    "NON_NEGATIVE",
    "POSITIVE",
    "PUSH",
    "RATE",
    "STIFFNESS",
    "UNIT_TOLERANCE",
    "WEIGHT",
    "Range",
    "all_finite",
    "broadcast",
    "finite_vector",
    "flag",
    "instance",
    "integer",
    "matrix",
    "names",
    "non_negative",
    "number",
    "one_of",
    "optional_number",
    "optional_text",
    "positive",
    "rotation",
    "shape_of",
    "shown",
    "text",
    "unit_vector",
    "vector",
]
