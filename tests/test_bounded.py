"""The torques within their bounds nearest to keeping a set of lock rows
(wbcf.bounded.nearest_within_torques), against independent solutions: the closed
form of the equality-constrained problem, an LP (HiGHS) for the least excess, and the
definition of the inequality rows."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import wbcf
from wbcf.bounded import nearest_within_torques
from wbcf.linalg import whitened_rows
from wbcf.tasks.task import TaskTerms

ROBOTS = ["tx90", "iiwa14"]


def _robot(name: str, rng: np.random.Generator) -> wbcf.Robot:
    robot = wbcf.Robot(wbcf.Description(name))
    lim = robot.limits
    q = rng.uniform(np.maximum(lim.q_min, -3.0), np.minimum(lim.q_max, 3.0))
    robot.update(q, rng.uniform(-1.0, 1.0, robot.nv) * lim.v_max)
    return robot


def _rows(
    robot: wbcf.Robot, rng: np.random.Generator, k: int, unilateral: bool = False
) -> TaskTerms:
    J = rng.normal(size=(k, robot.nv))
    return TaskTerms(
        name="lock",
        J=J,
        drift=rng.normal(size=k),
        acc_ref=rng.normal(size=k) * 10.0,
        error=np.zeros(k),
        velocity=J @ robot.v,
        weight=rng.uniform(0.5, 2.0, k),
        unilateral=rng.choice([-1.0, 1.0], k) if unilateral else None,
    )


def _qdd(robot: wbcf.Robot, tau: np.ndarray) -> np.ndarray:
    return robot.M_inv @ (tau - robot.h)


def _nearest(
    robot: wbcf.Robot,
    locks: list[TaskTerms],
    inequality: list[bool],
    tau_ref: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``locks`` as the null-space solver gives them: J q̈ = ẍ* − J̇q̇, or
    u (J q̈ − ẍ* + J̇q̇) ≤ 0 for those of an inequality."""
    J = np.concatenate([t.J for t in locks])
    r = np.concatenate([t.acc_ref - t.drift for t in locks])
    sign = np.concatenate(
        [
            t.unilateral if one and t.unilateral is not None else np.zeros(t.dim)
            for t, one in zip(locks, inequality, strict=True)
        ]
    )
    lower, upper = np.where(sign > 0, -np.inf, r), np.where(sign < 0, np.inf, r)
    w = np.concatenate([t.weight for t in locks])
    return nearest_within_torques(robot, J, lower, upper, w, tau_ref, bounds)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", range(10))
def test_with_room_in_the_bounds_the_rows_are_kept_and_the_rest_is_nearest(
    name: str, seed: int
) -> None:
    """Wide bounds: the closed form of min ‖τ − τ_ref‖²_{M⁻¹} s.t. J q̈(τ) = ẍ* − J̇q̇,
    τ = τ_ref + Jᵀ λ, (J M⁻¹ Jᵀ) λ = r + J M⁻¹ h − J M⁻¹ τ_ref."""
    rng = np.random.default_rng(seed)
    robot = _robot(name, rng)
    lock = _rows(robot, rng, int(rng.integers(1, robot.nv - 1)))
    tau_ref = rng.normal(size=robot.nv) * 20.0
    wide = (np.full(robot.nv, -1e5), np.full(robot.nv, 1e5))
    tau, excess = _nearest(robot, [lock], [False], tau_ref, wide)
    J, Minv = lock.J, robot.M_inv
    r = lock.acc_ref - lock.drift
    lam = np.linalg.solve(J @ Minv @ J.T, r + J @ Minv @ robot.h - J @ Minv @ tau_ref)
    expected = tau_ref + J.T @ lam
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-5 * (1 + np.abs(expected).max()))
    assert np.abs(excess).max() <= 1e-6 * (1 + np.abs(r).max())
    np.testing.assert_allclose(excess, J @ _qdd(robot, tau) - r)


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", range(10))
def test_with_tight_bounds_the_excess_is_the_least_the_torques_allow(name: str, seed: int) -> None:
    """Bounds too tight for the rows: the weighted L1 excess Σ c_i |J_i q̈ − r_i| (the
    rows in their metric, c = √(w / D)) equals an LP's minimum over the box (HiGHS)."""
    rng = np.random.default_rng(100 + seed)
    robot = _robot(name, rng)
    lock = _rows(robot, rng, robot.nv + int(rng.integers(0, 3)))  # rows fixing every joint
    lock.acc_ref[:] *= 50.0  # far beyond what the torques give
    tau_max = rng.uniform(1.0, 5.0, robot.nv)
    bounds = (-tau_max, tau_max)
    tau, excess = _nearest(robot, [lock], [False], np.zeros(robot.nv), bounds)
    assert np.all(tau >= -tau_max) and np.all(tau <= tau_max)
    Lit = robot.whitening
    _, c, _ = whitened_rows(lock.J, lock.weight, Lit, float((Lit * Lit).sum(axis=1).max()))
    ours = float(np.abs(c * excess).sum())
    # the LP over (τ, e⁺, e⁻): min Σ c (e⁺ + e⁻) s.t. J M⁻¹ τ − e⁺ + e⁻ = r + J M⁻¹ h
    n, m = robot.nv, lock.dim
    A = lock.J @ robot.M_inv
    b = lock.acc_ref - lock.drift + A @ robot.h
    lp = linprog(
        np.concatenate((np.zeros(n), c, c)),
        A_eq=np.hstack((A, -np.eye(m), np.eye(m))),
        b_eq=b,
        bounds=[(-t, t) for t in tau_max] + [(0, None)] * (2 * m),
        method="highs",
    )
    assert lp.status == 0
    assert ours == pytest.approx(lp.fun, rel=1e-6, abs=1e-9)
    assert ours > 1.0  # the bounds did bind: no τ within them keeps the rows


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", range(10))
def test_unilateral_rows_are_inequalities(name: str, seed: int) -> None:
    """Rows of a "reference" lock hold u (J q̈ − r) ≤ 0, not J q̈ = r: a τ_ref within the
    bounds that meets them already is returned as it is; one that does not is brought to
    them, and every row then holds its inequality."""
    rng = np.random.default_rng(200 + seed)
    robot = _robot(name, rng)
    lock = _rows(robot, rng, int(rng.integers(1, robot.nv)), unilateral=True)
    assert lock.unilateral is not None
    r = lock.acc_ref - lock.drift
    wide = (np.full(robot.nv, -1e5), np.full(robot.nv, 1e5))
    # τ_ref strictly inside every row's half-space: move q̈ 5 units past each bound
    qdd = np.linalg.lstsq(lock.J, r - 5.0 * lock.unilateral, rcond=None)[0]
    tau_ref = robot.M @ qdd + robot.h
    tau, excess = _nearest(robot, [lock], [True], tau_ref, wide)
    np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-6 * (1 + np.abs(tau_ref).max()))
    assert not excess.any()
    # and a τ_ref 5 units past each bound
    qdd = np.linalg.lstsq(lock.J, r + 5.0 * lock.unilateral, rcond=None)[0]
    tau, excess = _nearest(robot, [lock], [True], robot.M @ qdd + robot.h, wide)
    rows = lock.unilateral * (lock.J @ _qdd(robot, tau) - r)
    assert rows.max() <= 1e-6 * (1 + np.abs(r).max())
    assert np.abs(excess).max() <= 1e-6 * (1 + np.abs(r).max())
    # the same rows as equalities are met exactly instead
    tau_eq, _ = _nearest(robot, [lock], [False], robot.M @ qdd + robot.h, wide)
    np.testing.assert_allclose(
        lock.J @ _qdd(robot, tau_eq), r, rtol=0, atol=1e-6 * (1 + np.abs(r).max())
    )


def test_a_structurally_zero_row_is_reported_unmet_and_changes_nothing() -> None:
    """A row of zeros (a lock row with no direction, zero up to rounding) cannot be met when
    its reference is not 0: its excess is −r, and the other rows are kept as without it."""
    rng = np.random.default_rng(7)
    robot = _robot("tx90", rng)
    lock = _rows(robot, rng, 2)
    zero = TaskTerms(
        name="zero",
        J=np.zeros((1, robot.nv)),
        drift=np.zeros(1),
        acc_ref=np.array([3.0]),
        error=np.zeros(1),
        velocity=np.zeros(1),
        weight=np.ones(1),
    )
    wide = (np.full(robot.nv, -1e5), np.full(robot.nv, 1e5))
    tau_ref = rng.normal(size=robot.nv)
    alone, _ = _nearest(robot, [lock], [False], tau_ref, wide)
    both, excess = _nearest(robot, [lock, zero], [False, False], tau_ref, wide)
    np.testing.assert_allclose(both, alone, rtol=0, atol=1e-6 * (1 + np.abs(alone).max()))
    assert excess[-1] == pytest.approx(-3.0)
    assert np.abs(excess[:2]).max() <= 1e-6 * 10


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", range(10))
def test_interval_rows_on_the_joints_against_an_lp(name: str, seed: int) -> None:
    """Two-sided rows, lower ≤ q̈ ≤ upper on every joint (the stacked QP's joint-limit
    bounds), with torques too weak for some: each q̈ within its interval where the result
    says so, and the weighted L1 excess the LP's minimum over the torque box (HiGHS); with
    wide torques every interval is met."""
    rng = np.random.default_rng(300 + seed)
    robot = _robot(name, rng)
    n = robot.nv
    centre = rng.normal(size=n) * 200.0
    half = rng.uniform(1.0, 50.0, n)
    lower, upper = centre - half, centre + half
    tau_max = np.abs(robot.h) + rng.uniform(5.0, 200.0, n)
    bounds = (-tau_max, tau_max)
    w = np.ones(n)
    tau, excess = nearest_within_torques(robot, np.eye(n), lower, upper, w, robot.h, bounds)
    assert np.all(tau >= -tau_max) and np.all(tau <= tau_max)
    qdd = _qdd(robot, tau)
    inside = excess == 0.0
    assert np.all(qdd[inside] >= lower[inside] - 1e-6 * (1 + np.abs(lower[inside])))
    assert np.all(qdd[inside] <= upper[inside] + 1e-6 * (1 + np.abs(upper[inside])))
    Lit = robot.whitening
    _, c, _ = whitened_rows(np.eye(n), w, Lit, float((Lit * Lit).sum(axis=1).max()))
    # the LP over (τ, e⁺, e⁻): lower ≤ M⁻¹(τ − h) − e⁺ + e⁻ ≤ upper, min Σ c (e⁺ + e⁻)
    A = np.hstack((robot.M_inv, -np.eye(n), np.eye(n)))
    free = robot.M_inv @ robot.h
    lp = linprog(
        np.concatenate((np.zeros(n), c, c)),
        A_ub=np.vstack((A, -A)),
        b_ub=np.concatenate((upper + free, -(lower + free))),
        bounds=[(-t, t) for t in tau_max] + [(0, None)] * (2 * n),
        method="highs",
    )
    assert lp.status == 0
    assert float(np.abs(c * excess).sum()) == pytest.approx(lp.fun, rel=1e-6, abs=1e-8)
    wide = (np.full(n, -1e6), np.full(n, 1e6))
    tau, excess = nearest_within_torques(robot, np.eye(n), lower, upper, w, robot.h, wide)
    assert np.abs(excess).max() <= 1e-9 * (1 + np.abs(centre).max())  # met, to rounding
    qdd = _qdd(robot, tau)
    assert np.all(qdd >= lower - 1e-6 * (1 + np.abs(lower)))
    assert np.all(qdd <= upper + 1e-6 * (1 + np.abs(upper)))


@pytest.mark.parametrize("where", ["lower", "upper", "J", "tau_ref"])
def test_a_nan_input_gives_nan_not_an_answer_for_other_numbers(where: str) -> None:
    """proxsuite returns x = 0 for NaN bounds; the function says NaN instead (before, a NaN
    bound of the stacked QP's joint-limit fallback came back as τ = 0 with no excess)."""
    robot = _robot("tx90", np.random.default_rng(3))
    n = robot.nv
    args = {
        "J": np.eye(n),
        "lower": np.full(n, -1.0),
        "upper": np.full(n, 1.0),
        "tau_ref": robot.h.copy(),
    }
    args[where].flat[2] = np.nan
    tau, excess = nearest_within_torques(
        robot,
        args["J"],
        args["lower"],
        args["upper"],
        np.ones(n),
        args["tau_ref"],
        (np.full(n, -50.0), np.full(n, 50.0)),
    )
    assert np.isnan(tau).all() and np.isnan(excess).all()


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("seed", range(4))
def test_when_proxsuite_stops_short_quadprog_gives_the_same_torques(
    name: str, seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """proxsuite with a budget of 2 iterations does not solve the QP (its status says so):
    quadprog's answer is used instead, and it is proxsuite's converged one, tight bounds and
    all (it was the unclipped last iterate, unchecked)."""
    import proxsuite

    rng = np.random.default_rng(300 + seed)
    robot = _robot(name, rng)
    lock = _rows(robot, rng, 3, unilateral=True)
    lock.acc_ref[:] *= 50.0
    tau_max = rng.uniform(5.0, 20.0, robot.nv)
    bounds = (-tau_max, tau_max)
    converged = _nearest(robot, [lock], [True], robot.h, bounds)
    solved = []
    real_solve = proxsuite.proxqp.dense.QP.solve

    def solve(qp: proxsuite.proxqp.dense.QP) -> None:
        real_solve(qp)
        solved.append(qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED)

    monkeypatch.setattr(proxsuite.proxqp.dense.QP, "solve", solve)
    monkeypatch.setattr("wbcf.bounded.MAX_ITER", 2)
    tau, excess = _nearest(robot, [lock], [True], robot.h, bounds)
    assert solved == [False]
    assert np.allclose(tau, converged[0], rtol=0.0, atol=1e-5 * float(tau_max.max()))
    assert np.allclose(excess, converged[1], rtol=0.0, atol=1e-4 * (1.0 + np.abs(excess).max()))
