"""The stacked QP's compiled common path (wbcf/_stacked.pyx) against its numpy specification.

``HQPSolver`` calls the kernel where it is built: ``weighted_rows`` (a level's rows weighted
and its cost), ``inverse_and_trace`` (M⁻¹ for the damping's check), ``minimizer`` (a level's
cost minimizer when it meets every inequality), ``split`` and ``takes_all`` (what a level
takes of the free directions) and ``widen`` (the bounds widened around a solution). The numpy
forms they replace run where ``linalg.compiled`` finds no module. Both must give the same
commands and statuses over random stacks and states, and each function the same result as its
numpy form over random and degenerate inputs (rank-deficient, structurally zero, duplicated
rows, bounds met on their edge, infinite and NaN bounds, costs that are not positive definite).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

import wbcf
from tests.random_stacks import joint_stack, random_stack
from wbcf import linalg
from wbcf.constraints.constraint import Inequalities
from wbcf.solvers import hqp
from wbcf.solvers.qp import QPProblem

#: results of the two forms agree to this, relative to max(1, |their largest entry|): the same
#: LAPACK routines on the same numbers, the products summed in another order
AGREE = 1e-9


@pytest.fixture
def kernel() -> Any:
    compiled = linalg.compiled("_stacked")
    assert compiled is not None, "the stacked QP's kernel is not built (pip install builds it)"
    return compiled


@pytest.fixture
def numpy_form(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Within it, the solver runs its numpy forms (as in a source tree that was not built)."""
    found = linalg.compiled

    def compiled(name: str) -> Any:
        return None if name == "_stacked" else found(name)

    monkeypatch.setattr(linalg, "compiled", compiled)
    yield


def test_the_kernel_is_built(kernel: Any) -> None:
    """The installed package has the kernel: without it the solver runs the numpy forms and
    the comparisons below would compare them with themselves."""
    assert set(kernel.__all__) == {
        "BROKEN",
        "FOUND",
        "NONFINITE",
        "OVERFLOW",
        "add_inequalities",
        "inverse_and_trace",
        "minimizer",
        "split",
        "takes_all",
        "weighted_rows",
        "widen",
    }


def _close(a: np.ndarray, b: np.ndarray, agree: float = AGREE) -> bool:
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=0.0, atol=agree * scale))


@pytest.mark.parametrize("name", ["tx90", "iiwa14"])
def test_random_stacks_give_the_numpy_forms_command(
    name: str, kernel: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Random stacks and states, with joint locks and torque bounds (the random stacks'
    constraints): the whole solve as the numpy forms give it, level statuses included."""
    robot = wbcf.Robot(name)
    rng = np.random.default_rng(11)
    found = linalg.compiled
    agree = differ = 0
    for trial in range(80):
        stack = random_stack(robot, rng) if trial % 4 else joint_stack(robot, rng)
        robot.update(stack.q, stack.v)
        fast = hqp.HQPSolver().solve(wbcf.Stack(*stack.levels), robot, 0.002)
        monkeypatch.setattr(linalg, "compiled", lambda n: None if n == "_stacked" else found(n))
        slow = hqp.HQPSolver().solve(wbcf.Stack(*stack.levels), robot, 0.002)
        monkeypatch.setattr(linalg, "compiled", found)
        assert fast.status.ok == slow.status.ok, (trial, fast.status, slow.status)
        assert fast.status.fallback == slow.status.fallback
        assert [s.solved for s in fast.status.levels] == [s.solved for s in slow.status.levels]
        # a backend's iterate stops at its tolerance (proxqp's 1e-7 absolute): the same
        # problem, rounded otherwise, gives the same command to that tolerance; the levels
        # solved in closed form (most) agree to rounding
        assert _close(fast.qdd, slow.qdd, 1e-5), (trial, fast.qdd - slow.qdd)
        assert _close(fast.tau, slow.tau, 1e-5), (trial, fast.tau - slow.tau)
        agree += _close(fast.qdd, slow.qdd) and _close(fast.tau, slow.tau)
        differ += not np.array_equal(fast.qdd, slow.qdd)
    assert agree > 40, agree
    assert differ > 0  # the kernel ran (its sums round differently from numpy's)


def _inequalities(
    rng: np.random.Generator, n: int, rows: int, x: np.ndarray, infinite: float = 0.2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C (rows × n) and bounds lo, hi on [C x; x], some infinite, some met on their edge by x,
    a few (4 % of each side) not met."""
    C = rng.standard_normal((rows, n))
    if rows > 2:
        C[1] = 0.0  # a structurally zero row
        C[2] = C[0]  # a duplicated one
    v = np.concatenate((C.dot(x), x))
    lo = v - rng.uniform(0.0, 1.0, rows + n) * np.where(rng.random(rows + n) < 0.04, -0.2, 1.0)
    hi = v + rng.uniform(0.0, 1.0, rows + n) * np.where(rng.random(rows + n) < 0.04, -0.2, 1.0)
    edge = rng.random(rows + n) < 0.1
    lo[edge] = v[edge]  # met exactly (to rounding)
    lo[rng.random(rows + n) < infinite] = -math.inf
    hi[rng.random(rows + n) < infinite] = math.inf
    return C, lo, hi


def _numpy_minimizer(
    H: np.ndarray,
    g: np.ndarray,
    Z: np.ndarray | None,
    qdd: np.ndarray | None,
    flat: np.ndarray | None,
    ineq: hqp._Inequalities,
) -> np.ndarray | None:
    """``HQPSolver._solve``'s numpy form, up to its backend: the minimizer when feasible."""
    if Z is None or qdd is None:
        Hu = H if flat is None else H + flat
        empty = np.zeros((0, H.shape[0]))
        problem = QPProblem(H=Hu, g=g, A=empty, b=np.zeros(0), **ineq.as_dict())
        return hqp._unconstrained(problem, ineq.holds)
    Hu = Z.T.dot(H).dot(Z) + (0.0 if flat is None else flat)
    C, l, u = ineq.reduced(qdd, Z)
    m = Z.shape[1]
    problem = QPProblem(
        H=Hu,
        g=Z.T.dot(H.dot(qdd) + g),
        A=np.zeros((0, m)),
        b=np.zeros(0),
        C=C,
        l=l,
        u=u,
        lb=None,
        ub=None,
    )
    x = hqp._unconstrained(problem)
    return None if x is None else qdd + Z.dot(x)


def _orthonormal(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    return np.linalg.qr(rng.standard_normal((n, n)))[0][:, :m].copy()


def test_minimizer_is_the_numpy_forms(kernel: Any) -> None:
    """Random costs (positive definite, semidefinite, indefinite, with a flat term), random
    free spaces and bounds: feasible or not as the numpy form decides, and the same q̈."""
    rng = np.random.default_rng(5)
    found = infeasible = singular = edges = 0
    for trial in range(3000):
        n = int(rng.integers(1, 9))
        rows = int(rng.integers(0, 6))
        first = trial % 3 == 0
        m = n if first else int(rng.integers(1, n + 1))
        A = rng.standard_normal((int(rng.integers(1, n + 3)), n))
        H = A.T.dot(A) + 1e-10 * np.eye(n)
        kind = trial % 7
        if kind == 1:
            H = A[:1].T.dot(A[:1])  # rank one: singular unless n = 1 (or flat fills it)
        elif kind == 2:
            H = H - 2.0 * np.eye(n)  # (most likely) indefinite
        g = rng.standard_normal(n) * 10.0 ** rng.integers(-2, 3)
        Z = None if first else _orthonormal(rng, n, m)
        qdd = None if first else rng.standard_normal(n)
        flat = None
        if kind in (1, 3):
            B = rng.standard_normal((m, m))
            flat = 1e-3 * B.T.dot(B)
        # the bounds around the minimizer (half the trials: many met, some on their edge) or
        # around a random point (mostly broken)
        reduced = (H if Z is None else Z.T.dot(H).dot(Z)) + (0.0 if flat is None else flat)
        x0 = rng.standard_normal(n)
        if trial % 2 and np.linalg.eigvalsh(reduced).min() > 0.0:
            if Z is None or qdd is None:
                x0 = -np.linalg.solve(reduced, g)
            else:
                x0 = qdd - Z.dot(np.linalg.solve(reduced, Z.T.dot(H.dot(qdd) + g)))
        C, lo, hi = _inequalities(rng, n, rows, x0)
        ineq = hqp._Inequalities(n)
        ineq.C, ineq.lo, ineq.hi = C, lo, hi
        expected = _numpy_minimizer(H, g, Z, qdd, flat, ineq)
        code, got = kernel.minimizer(H, g, Z, qdd, flat, C, lo, hi)
        assert (code == kernel.FOUND) == (got is not None)
        if (got is None) != (expected is None):
            # rounding decides a minimizer on a bound's edge (either form may find it outside:
            # then a backend solves the level, and finds the same point to its tolerance);
            # anywhere else they agree
            x = expected if got is None else got
            assert x is not None
            v = ineq.values(x)
            slack = float(np.minimum(v - lo, hi - v).min())
            assert abs(slack) < 1e-9 * (1.0 + float(np.abs(v).max())), (trial, slack)
            edges += 1
        elif expected is None:
            infeasible += 1
        else:
            assert got is not None
            assert _close(got, expected), (trial, got - expected)
            found += 1
        singular += bool(np.linalg.eigvalsh(reduced).min() <= 0.0)
    # (a tenth of the lower bounds are put on their edge: disagreements there, ~60 of 3000)
    assert found > 500 and infeasible > 500 and singular > 200 and edges < found // 5


def test_minimizer_on_non_finite_bounds_and_results(kernel: Any) -> None:
    """A NaN bound breaks its row (the solver rules NaN bounds out before: ``bad``); infinite
    bounds are absent; NaN or inf in H or g is NONFINITE, finite entries whose squares
    overflow are OVERFLOW (the numpy form's sums decide them), a minimizer that overflows
    is not finite: BROKEN."""
    n = 4
    H, g = np.eye(n), -np.ones(n)  # minimizer: ones
    C = np.ones((1, n))  # C x = 4
    lo, hi = np.full(1 + n, -math.inf), np.full(1 + n, math.inf)

    def found(*args: Any) -> Any:
        return kernel.minimizer(*args)[0]

    code, x = kernel.minimizer(H, g, None, None, None, C, lo, hi)
    assert code == kernel.FOUND and np.array_equal(x, np.ones(n))
    nan_lo = lo.copy()
    nan_lo[0] = math.nan
    assert found(H, g, None, None, None, C, nan_lo, hi) == kernel.BROKEN
    tight = hi.copy()
    tight[0] = 3.999  # C x = 4 > 3.999
    assert found(H, g, None, None, None, C, lo, tight) == kernel.BROKEN
    tight[0] = 4.0  # on its edge: met
    assert found(H, g, None, None, None, C, lo, tight) == kernel.FOUND
    empty = np.full(1 + n, math.inf)  # lo = +inf: nothing meets it
    assert found(H, g, None, None, None, C, empty, hi) == kernel.BROKEN
    assert found(1e-300 * H, np.full(n, -1e10), None, None, None, C, lo, hi) == kernel.BROKEN
    assert found(H, np.full(n, -1e300), None, None, None, C, lo, hi) == kernel.OVERFLOW
    for bad in (math.nan, math.inf):
        nan_g, nan_H = g.copy(), H.copy()
        nan_g[1] = nan_H[2, 3] = bad
        assert found(H, nan_g, None, None, None, C, lo, hi) == kernel.NONFINITE
        assert found(nan_H, g, None, None, None, C, lo, hi) == kernel.NONFINITE
    Z = _orthonormal(np.random.default_rng(0), n, 2)
    # on Z, as in the reduced QP, a box row without a finite bound is not checked
    nan_box = lo.copy()
    nan_box[1] = math.nan
    assert found(H, g, None, None, None, C, nan_box, hi) == kernel.BROKEN
    assert found(H, g, Z, np.zeros(n), None, C, nan_box, hi) == kernel.FOUND
    with pytest.raises(ValueError, match="inconsistent shapes"):
        kernel.minimizer(H, g, None, None, None, C, lo[:-1], hi)


def test_split_and_takes_all_are_the_numpy_forms(kernel: Any, numpy_form: None) -> None:
    """Random and degenerate rows (zero, duplicated, dependent, more rows than free
    directions, a single direction left): the same singular values and rank, the same free
    space (as a space: the SVD's signs are its own), and the same decision of takes_all."""
    rng = np.random.default_rng(7)
    ranks = set()
    for trial in range(2000):
        n = int(rng.integers(1, 9))
        m = int(rng.integers(1, n + 1))
        rows = int(rng.integers(1, n + 4))
        A = rng.standard_normal((rows, n)) * 10.0 ** rng.integers(-3, 4)
        kind = trial % 5
        if kind == 1 and rows > 1:
            A[-1] = 0.0
        elif kind == 2 and rows > 1:
            A[-1] = A[0]
        elif kind == 3 and rows > 2:
            A[-1] = A[0] + 1e-13 * rng.standard_normal(n)
        elif kind == 4:
            A = rng.standard_normal((1, n)).repeat(rows, axis=0)
        Z = np.eye(n) if trial % 2 else _orthonormal(rng, n, m)
        tol = 1e-9 * float(np.abs(A).max())
        free = hqp._FreeSpace(n)
        free.Z = Z
        S, gram, AZ = free.split(A, tol)
        Sk, gramk, AZk, Zk = kernel.split(A, Z, tol)
        assert S.shape == Sk.shape, trial
        assert _close(Sk, S) and _close(AZk, AZ)
        assert Zk.shape == free.Z.shape
        # the same free space: projectors equal, orthonormal columns, A Z' ≈ 0 off the rank
        assert _close(Zk.dot(Zk.T), free.Z.dot(free.Z.T), 1e-7)
        assert _close(Zk.T.dot(Zk), np.eye(Zk.shape[1]), 1e-12)
        assert (gram is None) == (gramk is None) == (S.shape[0] == Z.shape[1]), trial
        if gram is not None:  # Fᵀ F: the projector onto the flat directions, in Z's coordinates
            assert _close(gramk, gram, 1e-7)
            assert _close(gramk.dot(gramk), gramk, 1e-12)
        ranks.add(S.shape[0])
        s2 = float(rng.uniform(0.0, 2.0)) * float(S[-1] ** 2 if S.shape[0] else 1.0)
        gram = (A.dot(Z)).T.dot(A.dot(Z)) if trial % 3 == 0 else None
        numpy_free = hqp._FreeSpace(n)
        numpy_free.Z = Z
        assert kernel.takes_all(A, Z, gram, s2) == numpy_free.takes_all(A, gram, s2), trial
    assert len(ranks) >= 5


def test_widen_is_the_numpy_forms(kernel: Any, numpy_form: None) -> None:
    rng = np.random.default_rng(9)
    for _ in range(1000):
        n, rows = int(rng.integers(1, 9)), int(rng.integers(0, 6))
        x = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 4)
        C, lo, hi = _inequalities(rng, n, rows, rng.standard_normal(n))
        if rng.random() < 0.1:
            lo[int(rng.integers(rows + n))] = math.nan  # propagates as np.minimum's
        ineq = hqp._Inequalities(n)
        ineq.C, ineq.lo, ineq.hi = C, lo, hi
        ineq.widen_to(x, 1e-9)  # the numpy form (numpy_form fixture)
        new_lo, new_hi = kernel.widen(C, x, lo, hi, 1e-9)
        assert np.array_equal(np.isnan(new_lo), np.isnan(ineq.lo))
        finite = np.isfinite(ineq.lo)
        assert np.array_equal(np.isfinite(new_lo), finite)
        assert _close(new_lo[finite], ineq.lo[finite], 1e-15)
        assert _close(new_hi[np.isfinite(ineq.hi)], ineq.hi[np.isfinite(ineq.hi)], 1e-15)
        v = np.concatenate((C.dot(x), x))
        inside = ~np.isnan(new_lo)
        assert (new_lo[inside] < v[inside]).all() and (new_hi > v).all()


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # (the numpy form's)
def test_weighted_rows_and_inverse_are_the_numpy_forms(kernel: Any, numpy_form: None) -> None:
    """Random rows and weights (all 1, some 0, tiny and huge), zero rows, NaN and inf in J, r
    and w, entries whose squares overflow; M positive definite or not."""
    rng = np.random.default_rng(13)
    none = 0
    for trial in range(2000):
        n, rows = int(rng.integers(1, 9)), int(rng.integers(1, 8))
        J = rng.standard_normal((rows, n)) * 10.0 ** rng.integers(-3, 4)
        r = rng.standard_normal(rows)
        w = np.ones(rows) if trial % 3 == 0 else rng.uniform(0.0, 10.0, rows)
        kind = trial % 11
        if kind == 1:
            J[0] = 0.0
            w[-1] = 0.0
        elif kind == 2:
            J[int(rng.integers(rows)), int(rng.integers(n))] = math.nan
        elif kind == 3:
            r[0] = math.inf
        elif kind == 4:
            w[0] = math.nan
        elif kind == 5:
            J[0, 0] = 1e200  # finite, its square overflows: the numpy form's sums decide
        elif kind == 6:
            J[0, 0] = -math.inf
        B = rng.standard_normal((n, n))
        M = B.dot(B.T) + 0.1 * np.eye(n) if trial % 5 else B - B.T  # not positive definite
        inverse = hqp._inverse_and_trace(M)  # the numpy form (numpy_form fixture)
        got_inverse = kernel.inverse_and_trace(M)
        assert got_inverse[1] == inverse[1]  # the same sum, in the same order
        assert np.array_equal(np.isnan(got_inverse[0]), np.isnan(inverse[0]))
        if not np.isnan(inverse[0]).any():
            assert _close(got_inverse[0], inverse[0], 1e-9 * np.linalg.cond(M))
        epsM, epsh = 1e-10 * M, 1e-10 * rng.standard_normal(n)
        expected = hqp._weighted_rows(J, r, w, epsM, epsh, inverse[0])
        got = kernel.weighted_rows(J, r, w, epsM, epsh, inverse[0])
        if got is None:  # only for finite entries whose squares overflow
            assert kind == 5 and expected[5] is not None, trial
            none += 1
            continue
        for a, b in zip(got[:2], expected[:2], strict=True):
            assert np.array_equal(a, b, equal_nan=True)  # the same IEEE products
        for a, b in zip(got[2:5], expected[2:5], strict=True):
            assert a == b or (math.isnan(a) and math.isnan(b)), trial
        assert (got[5] is None) == (expected[5] is None), trial
        if got[5] is not None and expected[5] is not None:
            for a, b in zip(got[5][:3], expected[5][:3], strict=True):
                assert _close(a, b, 1e-12), trial
            weighted, expected_weighted = got[5][3], expected[5][3]
            if math.isnan(expected_weighted):
                assert math.isnan(weighted)
            else:
                assert abs(weighted - expected_weighted) <= 1e-9 * (1.0 + abs(expected_weighted))
    assert none > 50
    no_inverse = kernel.weighted_rows(J, r, np.ones(rows), epsM, epsh, None)
    assert no_inverse is None or no_inverse[5] is None or math.isnan(no_inverse[5][3])


def test_add_inequalities_is_the_numpy_forms(kernel: Any, numpy_form: None) -> None:
    """Constraints of every kind (acceleration bounds, rows, torque bounds on one side or
    both), added in turns, with NaN and infinite bounds and non-finite rows: the same rows,
    bounds and ``bad``."""
    robot = wbcf.Robot("tx90")
    rng = np.random.default_rng(17)
    n = robot.nv
    robot.update(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n))
    bad = 0
    for trial in range(600):
        h = rng.standard_normal(n) * 10.0
        numpy_ineq, kernel_ineq = hqp._Inequalities(n), hqp._Inequalities(n)
        for _turn in range(int(rng.integers(1, 4))):
            constraints = []
            for _ in range(int(rng.integers(1, 4))):
                kind = int(rng.integers(4))
                lower = rng.uniform(-5, 0, n)
                upper = rng.uniform(0, 5, n)
                if rng.random() < 0.1:
                    lower[int(rng.integers(n))] = math.nan
                if rng.random() < 0.2:
                    upper[int(rng.integers(n))] = math.inf
                if kind == 0:
                    constraints.append(Inequalities("acc", acc_lower=lower, acc_upper=upper))
                elif kind == 1:
                    k = int(rng.integers(1, 4))
                    C = rng.standard_normal((k, n))
                    if rng.random() < 0.05:
                        C[0, 0] = math.inf
                    constraints.append(Inequalities("rows", C=C, lower=lower[:k], upper=upper[:k]))
                elif kind == 2:
                    constraints.append(Inequalities("tau", tau_lower=lower, tau_upper=upper))
                else:
                    constraints.append(Inequalities("tau_up", tau_upper=upper))
            numpy_ineq.add(robot, h, tuple(constraints))  # the numpy form (fixture)
            C, lo, hi, nan = kernel.add_inequalities(
                kernel_ineq.C, kernel_ineq.lo, kernel_ineq.hi, robot, h, tuple(constraints)
            )
            kernel_ineq.C, kernel_ineq.lo, kernel_ineq.hi = C, lo, hi
            assert np.array_equal(C, numpy_ineq.C, equal_nan=True), trial
            assert np.array_equal(lo, numpy_ineq.lo, equal_nan=True), trial
            assert np.array_equal(hi, numpy_ineq.hi, equal_nan=True), trial
            assert nan == numpy_ineq.bad(), trial
            bad += nan
    assert 50 < bad < 500


def test_add_inequalities_leaves_other_bounds_to_the_numpy_form(kernel: Any) -> None:
    """A bound that is not a float64 vector of its length (a scalar, integers, a list) is
    the numpy form's to broadcast: the kernel says None and ``add`` gives the numpy result."""
    robot = wbcf.Robot("tx90")
    n = robot.nv
    robot.update(np.zeros(n), np.zeros(n))
    for bound in (100.0, np.full(n, 100, dtype=int), [100.0] * n, np.full(n - 1, 100.0)):
        c = Inequalities("tau", tau_upper=bound)  # type: ignore[arg-type]
        ineq = hqp._Inequalities(n)
        assert kernel.add_inequalities(ineq.C, ineq.lo, ineq.hi, robot, robot.h, (c,)) is None
        if np.shape(bound) in ((), (n,)):
            ineq.add(robot, robot.h, (c,))
            assert np.array_equal(ineq.hi[:n], 100.0 - robot.h)
