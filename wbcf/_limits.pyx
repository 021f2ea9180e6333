# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The joint-limit constraint's per-tick tests compiled (Cython, loops over the joints).

:class:`wbcf.constraints.joint_limits.JointLimits`' stacked-QP bounds on q̈
(``_acceleration_bounds_numpy``, ~30 NumPy calls on n-vectors) and the null-space solver's
"nothing near, nothing fast" test (``_any_near_or_fast_numpy``), written out joint by joint:
the same IEEE operations in the same order, so the same numbers to the bit (built with
``-ffp-contract=off``: no fused multiply-add). NumPy's ``maximum(a, b)`` and ``minimum(a, b)``
are :func:`_max` and :func:`_min` below, not C's fmax/fmin (which drop a NaN): a NaN operand
gives that NaN (the first one when both are), and equal operands (±0) give the second.
tests/test_limits_kernel.py checks both against the numpy forms over random, extreme and
non-finite states. The rare path (bounds the torques cannot meet) stays in Python: the
bounds say when it is needed.
"""

from libc.math cimport fabs, sqrt

import numpy as np

__all__ = ["A_FLOOR", "BRAKE_SHARE", "PACK_ROWS", "bounds", "near_or_fast"]

#: The rows of the constant pack the two functions read (``JointLimits._repack``), in order.
PACK_ROWS = (
    "q_max",
    "q_min",
    "q_max_in",
    "q_min_in",
    "v_max",
    "a_max",
    "tau_limit",
    "mid",
    "margin",
    "watch",
)

cdef enum:
    Q_MAX = 0
    Q_MIN = 1
    Q_MAX_IN = 2
    Q_MIN_IN = 3
    V_MAX = 4
    A_MAX = 5
    TAU = 6
    MID = 7
    MARGIN = 8
    WATCH = 9
    ROWS = 10

# JointLimits' BRAKE_SHARE and A_FLOOR, as constants here (tests/test_limits_kernel.py
# checks that they are the module's: BRAKE_SHARE and A_FLOOR below)
cdef double _BRAKE_SHARE = 0.5
cdef double _A_FLOOR = 0.05
BRAKE_SHARE = _BRAKE_SHARE
A_FLOOR = _A_FLOOR


cdef inline double _max(double a, double b) noexcept nogil:
    """numpy.maximum(a, b)."""
    return a if (a > b or a != a) else b


cdef inline double _min(double a, double b) noexcept nogil:
    """numpy.minimum(a, b)."""
    return a if (a < b or a != a) else b


cdef inline double _pymax(double a, double b) noexcept nogil:
    """Python's max(a, b)."""
    return b if b > a else a


cdef inline double _pymin(double a, double b) noexcept nogil:
    """Python's min(a, b)."""
    return b if b < a else a


cdef int _check(const double[:, ::1] pack, const double[:] q, const double[:] v,
                const double[:, :] M, const double[:] h) except -1:
    cdef Py_ssize_t n = pack.shape[1]
    if pack.shape[0] != ROWS:
        raise ValueError(f"the pack has {pack.shape[0]} rows, not {ROWS}")
    if q.shape[0] != n or v.shape[0] != n:
        raise ValueError(f"q and v must have {n} entries, not {q.shape[0]} and {v.shape[0]}")
    if (M is None) != (h is None):
        raise ValueError("M and h: both or neither")
    if M is not None and (M.shape[0] < n or M.shape[1] < n or h.shape[0] != n):
        raise ValueError(f"M must be at least {n} × {n} and h of {n} entries")
    return 0


def bounds(const double[:, ::1] pack, const double[:] q, const double[:] v, double dt,
           const double[:, :] M, const double[:] h):
    """``JointLimits._acceleration_bounds_numpy``'s lower and upper bounds on q̈, and whether
    a joint's bounds exclude q̈ = 0 (lower > 0 or upper < 0: then the torques may not meet
    them, the caller's rare path).

    Args:
        pack: the constant vectors, rows :data:`PACK_ROWS`, n columns.
        q, v: the state (n).
        dt: the control period [s] (ZeroDivisionError at 0, as Python's 1.0 / dt).
        M, h: the robot's mass matrix (its diagonal read) and bias forces at the state; both
            None before the robot's first state (the braking is then a_max).
    """
    _check(pack, q, v, M, h)
    if dt == 0.0:
        raise ZeroDivisionError("float division by zero")
    cdef Py_ssize_t n = pack.shape[1], i
    lower_ = np.empty(n)
    upper_ = np.empty(n)
    cdef double[::1] lower = lower_
    cdef double[::1] upper = upper_
    cdef bint state = M is not None
    cdef bint excludes = False
    cdef double inv_dt = 1.0 / dt
    cdef double k1 = 2.0 * inv_dt * inv_dt
    cdef double k2 = 0.5 * inv_dt * inv_dt
    cdef double dt2 = 2.0 * dt
    cdef double qi, vi, a_hi, a_lo, m, lo_v, hi_v, q_next, room_hi, room_lo, ahead
    cdef double hi_p, lo_p, hi_b, lo_b, up, lo
    for i in range(n):
        qi = q[i]
        vi = v[i]
        if state:  # braking(): _deceleration(τ_lim + h, m), _deceleration(τ_lim − h, m)
            m = _max(M[i, i], 1e-9)
            a_hi = _min(_max(_BRAKE_SHARE * (pack[TAU, i] + h[i]) / m, _A_FLOOR), pack[A_MAX, i])
            a_lo = _min(_max(_BRAKE_SHARE * (pack[TAU, i] - h[i]) / m, _A_FLOOR), pack[A_MAX, i])
        else:
            a_hi = pack[A_MAX, i]
            a_lo = a_hi
        lo_v = (-pack[V_MAX, i] - vi) * inv_dt
        hi_v = (pack[V_MAX, i] - vi) * inv_dt
        q_next = qi + vi * dt
        room_hi = pack[Q_MAX_IN, i] - q_next
        room_lo = q_next - pack[Q_MIN_IN, i]
        ahead = qi + dt2 * vi
        hi_p = _min(k1 * (pack[Q_MAX, i] - q_next), k2 * (pack[Q_MAX_IN, i] - ahead))
        lo_p = _max(k1 * (pack[Q_MIN, i] - q_next), k2 * (pack[Q_MIN_IN, i] - ahead))
        hi_b = (sqrt(2.0 * a_hi * _max(room_hi, 0.0)) - vi) * inv_dt
        lo_b = (-sqrt(2.0 * a_lo * _max(room_lo, 0.0)) - vi) * inv_dt
        up = _min(_max(_min(hi_p, hi_b), lo_v), hi_v)
        lo = _min(_max(_max(lo_p, lo_b), lo_v), hi_v)
        lo = _min(lo, up)
        lower[i] = lo
        upper[i] = up
        if lo > 0.0 or up < 0.0:
            excludes = True
    return lower_, upper_, excludes


def near_or_fast(const double[:, ::1] pack, const double[:] q, const double[:] v,
                 const double[:, :] M, const double[:] h):
    """``JointLimits._any_near_or_fast_numpy``: whether a joint is in (or braking toward) the
    zone of its nearer limit, or faster than its speed watch. Arguments as :func:`bounds`'."""
    _check(pack, q, v, M, h)
    cdef Py_ssize_t n = pack.shape[1], i
    cdef bint state = M is not None
    cdef bint upper
    cdef double qi, vi, y, yd, torque, a_brake
    for i in range(n):
        qi = q[i]
        vi = v[i]
        if fabs(vi) > pack[WATCH, i]:
            return True
        upper = qi - pack[MID, i] > 0
        if upper:
            y = pack[Q_MAX, i] - qi
            yd = -1.0 * vi
        else:
            y = qi - pack[Q_MIN, i]
            yd = 1.0 * vi
        if y < pack[MARGIN, i]:
            return True
        if yd < 0.0:  # approaching: braking at a_brake must stop it before the zone
            if not state:
                a_brake = pack[A_MAX, i]
            else:  # _braking_toward's numbers
                torque = pack[TAU, i] + (h[i] if upper else -h[i])
                a_brake = _pymin(
                    _pymax(_BRAKE_SHARE * torque / _pymax(M[i, i], 1e-9), _A_FLOOR),
                    pack[A_MAX, i],
                )
            if y - yd * yd / (2.0 * a_brake) < pack[MARGIN, i]:
                return True
    return False
