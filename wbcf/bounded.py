"""The torques within their bounds that keep a set of acceleration rows as far as they can."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from wbcf.linalg import cholesky_lower, whitened_rows
from wbcf.robot import Robot

Array = npt.NDArray[np.float64]

#: Price of a unit of a row's excess (whitened acceleration) against the squared distance to
#: the reference: an exact penalty while it is above every row's multiplier, which is at most
#: the distance ‖L⁻¹(τ − τ_ref)‖ itself (rows of unit norm): ~10³-10⁴ for a 6-7-joint arm's
#: torques, so a row the torques can keep is kept.
EXCESS_PRICE = 1e6

_BIG = 1e20  # proxsuite's infinite bound

#: proxsuite's iteration budget for this QP (cold start)
MAX_ITER = 10_000


def nearest_within_torques(
    robot: Robot,
    J: Array,
    lower: Array,
    upper: Array,
    w: Array,
    tau_ref: Array,
    bounds: tuple[Array, Array],
) -> tuple[Array, Array]:
    """τ within ``bounds`` that keeps the rows ``lower`` ≤ J q̈ ≤ ``upper`` as far as the
    torques allow, and among those the nearest to ``tau_ref`` in the inertia metric.

    q̈ = M⁻¹(τ − h). A row with equal bounds is an equality, an infinite bound leaves that
    side free (a speed row as the inequality it stands for may brake harder than its bound).
    Each row's excess is measured in its inertia-weighted metric, c = √(w / D),
    D = diag(J M⁻¹ Jᵀ) (as the null-space solver weighs a level), and slacks s± ≥ 0 on every
    row make the problem feasible whatever the bounds. In whitened torques z = L⁻¹ τ
    (M = L Lᵀ), where ‖z − z_ref‖ is the inertia metric and the scaled rows are c J L⁻ᵀ z::

        min ½ ‖z − L⁻¹ τ_ref‖² + μ Σ (s⁺ + s⁻)
        s.t.  c (lower + J M⁻¹ h) ≤ c J L⁻ᵀ z + s⁺ − s⁻ ≤ c (upper + J M⁻¹ h),
              τ_lo ≤ L z ≤ τ_hi,   s± ≥ 0

    (μ = ``EXCESS_PRICE``: an exact penalty, a row the torques can keep is kept). A small
    dense QP (proxsuite), well scaled: the rows have norm √w, the Hessian is the identity.

    When proxsuite does not report the QP solved (within ``MAX_ITER`` iterations), quadprog's
    dual active set, exact on a small dense QP, solves it from scratch.

    Returns:
        (τ [N·m], each row's excess: J q̈ − upper above, J q̈ − lower below, 0 within); both
        NaN when a row, a bound or the reference is NaN (or a row or the reference infinite):
        no answer rather than one for other numbers (proxsuite returns 0 on NaN bounds); both
        NaN too when neither proxsuite nor quadprog solves the QP.
    """
    import proxsuite

    n, m = robot.nv, J.shape[0]
    if (
        np.isnan(lower).any()
        or np.isnan(upper).any()
        or not (np.isfinite(J).all() and np.isfinite(tau_ref).all())
    ):
        return np.full(n, np.nan), np.full(m, np.nan)
    Lit = robot.whitening  # L⁻ᵀ
    L = cholesky_lower(robot.M)
    Jt, c, _ = whitened_rows(J, w, Lit, float((Lit * Lit).sum(axis=1).max()))
    free = J.dot(robot.M_inv.dot(robot.h))  # J q̈ = J M⁻¹ τ − J M⁻¹ h
    # a negligible row (c = 0: no direction) bounds nothing; a NaN bound stays NaN
    live = c > 0
    with np.errstate(invalid="ignore"):  # 0 · ∞ of a negligible row, left out by ``live``
        row_l = np.where(live, c * (lower + free), -_BIG)
        row_u = np.where(live, c * (upper + free), _BIG)
    eye = np.eye(m)
    # variables (z, s⁺, s⁻); rows: the soft ones, then the torque bounds
    H = np.zeros((n + 2 * m, n + 2 * m))
    H[:n, :n] = np.eye(n)
    H[n:, n:] = 1e-9 * np.eye(2 * m)  # strictly convex in the slacks too
    g = np.concatenate((-Lit.T.dot(tau_ref), np.full(2 * m, EXCESS_PRICE)))
    C = np.zeros((m + n, n + 2 * m))
    C[:m, :n], C[:m, n : n + m], C[:m, n + m :] = Jt, eye, -eye
    C[m:, :n] = L
    qp = proxsuite.proxqp.dense.QP(n + 2 * m, 0, m + n, True)
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = MAX_ITER
    qp.settings.verbose = False
    lo = np.maximum(np.concatenate((row_l, bounds[0])), -_BIG)
    hi = np.minimum(np.concatenate((row_u, bounds[1])), _BIG)
    box_lo = np.concatenate((np.full(n, -_BIG), np.zeros(2 * m)))
    qp.init(H, g, None, None, C, lo, hi, box_lo, np.full(n + 2 * m, _BIG))
    qp.solve()
    if qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        z = np.array(qp.results.x[:n])
    else:
        from wbcf.solvers.qp import QPProblem, QpsolversBackend

        big = np.abs(np.concatenate((lo, hi))) >= _BIG
        unbounded = np.where(big[: m + n], -np.inf, lo), np.where(big[m + n :], np.inf, hi)
        x, _ = QpsolversBackend("quadprog").solve(
            QPProblem(
                H,
                g,
                np.zeros((0, n + 2 * m)),
                np.zeros(0),
                C,
                *unbounded,
                np.where(box_lo <= -_BIG, -np.inf, box_lo),
                np.full(n + 2 * m, np.inf),
            )
        )
        if x is None:
            return np.full(n, np.nan), np.full(m, np.nan)
        z = x[:n]
    # the torque rows are met to the solver's tolerance: clip what is left onto the bounds
    tau = np.minimum(np.maximum(L.dot(z), bounds[0]), bounds[1])
    rows = J.dot(robot.M_inv.dot(tau - robot.h))
    excess = np.where(rows > upper, rows - upper, np.where(rows < lower, rows - lower, 0.0))
    return tau, excess


__all__ = ["EXCESS_PRICE", "nearest_within_torques"]
