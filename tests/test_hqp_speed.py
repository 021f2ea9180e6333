"""The stacked QP's cheaper per-tick paths decide and compute the same as the plain forms they
replace (bench/bench_hqp_speed.py measures them, and compares whole runs with another tree's
solver tick by tick)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbcf.constraints.constraint import Inequalities
from wbcf.solvers.hqp import _finite_rows, _finite_total, _Inequalities
from wbcf.solvers.qp import QPProblem, largest, total

# the data are made to overflow and hold NaN and ±inf: numpy says so, as it should
pytestmark = pytest.mark.filterwarnings("ignore:(overflow|invalid value):RuntimeWarning")

#: entries that make the sums' check fail or pass in each way: NaN, ±inf, sums that overflow
#: (1e300), squares that overflow but sums that do not (1e160), and the ordinary
SPECIALS = (np.nan, np.inf, -np.inf, 1e300, -1e300, 1e160, -1e160, 0.0, -0.0)


def _arrays(rng: np.random.Generator, shapes: tuple[tuple[int, ...], ...]) -> list[np.ndarray]:
    """Random arrays of the shapes, each with a few special entries half of the time."""
    out = []
    for shape in shapes:
        a = rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 4)
        if rng.random() < 0.5:
            flat = a.reshape(-1)
            for _ in range(int(rng.integers(1, 4))):
                flat[rng.integers(flat.size)] = SPECIALS[rng.integers(len(SPECIALS))]
        out.append(a)
    return out


def test_finite_total_is_the_sums_check(rng: np.random.Generator) -> None:
    outcomes = set()
    for shapes in (((3, 6), (3,)), ((6, 6), (6,)), ((12,), (12,), (12, 6)), ((1, 7), (1,))):
        for _ in range(3000):
            arrays = _arrays(rng, shapes)
            expected = math.isfinite(sum(total(a) for a in arrays))
            assert _finite_total(*arrays) == expected, arrays
            outcomes.add(expected)
    assert outcomes == {True, False}


def test_finite_rows_is_the_sums_check(rng: np.random.Generator) -> None:
    passed = failed = 0
    for m, n in ((3, 6), (6, 6), (1, 7), (2, 6)):
        for _ in range(3000):
            J, r = _arrays(rng, ((m, n), (m,)))
            expected = math.isfinite(total(J) + total(r))
            big = largest(np.abs(J), initial=0.0)
            assert _finite_rows(J, r, big) == expected, (J, r)
            passed += expected
            failed += not expected
    assert passed > 1000 and failed > 1000


def _inequalities(rng: np.random.Generator, n: int, m: int, x: np.ndarray) -> _Inequalities:
    """Bounds around [C x; x]: some met with room, some exactly on the edge, some missed by
    the least step, some absent (±inf)."""
    ineq = _Inequalities(n)
    ineq.C = rng.standard_normal((m, n))
    v = np.concatenate((ineq.C.dot(x), x))
    room = np.abs(rng.standard_normal(m + n))
    kind = rng.integers(0, 5, size=(2, m + n))
    if rng.random() < 0.5:  # half of the time every bound is met (kind 1 misses by a step)
        kind[kind == 1] = 0
    lo = np.where(kind[0] == 0, v, v - room)
    lo = np.where(kind[0] == 1, np.nextafter(v, np.inf), lo)
    lo = np.where(kind[0] == 2, -np.inf, lo)
    hi = np.where(kind[1] == 0, v, v + room)
    hi = np.where(kind[1] == 1, np.nextafter(v, -np.inf), hi)
    hi = np.where(kind[1] == 2, np.inf, hi)
    ineq.lo, ineq.hi = lo, hi
    return ineq


def test_holds_is_a_zero_violation(rng: np.random.Generator) -> None:
    held = missed = 0
    for n, m in ((6, 6), (7, 7), (6, 0), (6, 12)):
        for _ in range(2000):
            x = rng.standard_normal(n) * 10.0 ** rng.integers(-2, 3)
            ineq = _inequalities(rng, n, m, x)
            problem = QPProblem(
                H=np.eye(n),
                g=np.zeros(n),
                A=np.zeros((0, n)),
                b=np.zeros(0),
                **ineq.as_dict(),
            )
            expected = problem.violation(x) == 0.0
            assert ineq.holds(x) == expected
            held += expected
            missed += not expected
    assert held > 500 and missed > 500


def test_widening_reuses_the_values_only_for_the_same_x(rng: np.random.Generator) -> None:
    n, m = 6, 6
    x = rng.standard_normal(n)
    ineq = _inequalities(rng, n, m, x)
    ineq.holds(x)  # keeps [C x; x] for this x
    assert ineq.values(x) is ineq.values(x)
    lo, hi = ineq.lo.copy(), ineq.hi.copy()
    ineq.widen_to(x, 1e-9)
    v = np.concatenate((ineq.C.dot(x), x))
    dv = 1e-9 * (1.0 + np.abs(v))
    # (the compiled widening sums C x in its own order: equal to rounding)
    np.testing.assert_allclose(ineq.lo, np.minimum(lo, v - dv), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(ineq.hi, np.maximum(hi, v + dv), rtol=1e-15, atol=1e-15)
    assert ineq.holds(x)  # x is inside the widened bounds
    y = x + 1.0  # another array: computed for it
    assert np.array_equal(ineq.values(y), np.concatenate((ineq.C.dot(y), y)))
    # rows added: the values are computed anew, with them, for the same x
    ineq.values(x)
    C = rng.standard_normal((2, n))
    rows = Inequalities("rows", C=C, lower=-np.ones(2), upper=np.ones(2))
    ineq.add(None, np.zeros(n), (rows,))  # type: ignore[arg-type]  # no τ bounds: no robot
    assert ineq.C.shape == (m + 2, n)
    assert np.array_equal(ineq.values(x), np.concatenate((ineq.C.dot(x), x)))
