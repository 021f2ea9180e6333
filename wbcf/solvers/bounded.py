"""The torques within their bounds that keep a set of lock rows, as far as the torques allow."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbcf.linalg import cholesky_lower, whitened_rows
from wbcf.robot import Robot
from wbcf.solvers.command import Array
from wbcf.tasks.task import TaskTerms

#: Price of a unit of a row's excess (whitened acceleration) against the squared distance to
#: the reference: an exact penalty while it is above every row's multiplier, which is at most
#: the distance ‖L⁻¹(τ − τ_ref)‖ itself (rows of unit norm): ~10³-10⁴ for a 6-7-joint arm's
#: torques, so a row the torques can keep is kept.
EXCESS_PRICE = 1e6

_BIG = 1e20  # proxsuite's infinite bound


def nearest_within_torques(
    robot: Robot,
    locks: Sequence[TaskTerms],
    unilateral: Sequence[bool],
    tau_ref: Array,
    bounds: tuple[Array, Array],
) -> tuple[Array, Array]:
    """τ within ``bounds`` that keeps the lock rows as far as the torques allow, and among
    those the nearest to ``tau_ref`` in the inertia metric.

    With q̈ = M⁻¹(τ − h) and each row scaled to its inertia-weighted metric
    (c = √(w / D), D = diag(J M⁻¹ Jᵀ), as the null-space solver weighs a level), a row of a
    lock is kept as an equality, J q̈ + J̇q̇ = ẍ*, or, where ``unilateral`` says so, as the
    inequality it stands for, u (J q̈ + J̇q̇ − ẍ*) ≤ 0 (u: the row's ``unilateral`` sign; a speed
    row may then brake harder than its bound, a distance row move away faster). Slacks s± ≥ 0
    on every row make it feasible whatever the bounds. In whitened torques z = L⁻¹ τ
    (M = L Lᵀ), where ‖z − z_ref‖ is the inertia metric and the scaled rows are c J L⁻ᵀ z::

        min ½ ‖z − L⁻¹ τ_ref‖² + μ Σ (s⁺ + s⁻)
        s.t.  c J L⁻ᵀ z − c (ẍ* − J̇q̇ + J M⁻¹ h) + s⁺ − s⁻ ∈ {0} (or ≤ 0 / ≥ 0),
              τ_lo ≤ L z ≤ τ_hi,   s± ≥ 0

    (μ = ``EXCESS_PRICE``, an exact penalty). A small dense QP (proxsuite), well scaled: the
    rows have norm √w, the Hessian is the identity.

    Returns:
        (τ [N·m], each row's excess, 0 where it is kept, in its own units [m/s², rad/s²]).
    """
    import proxsuite

    n = robot.nv
    J = np.concatenate([t.J for t in locks])
    r = np.concatenate([t.acc_ref - t.drift for t in locks])
    w = np.concatenate([t.weight for t in locks])
    sign = np.concatenate(
        [
            t.unilateral if one and t.unilateral is not None else np.zeros(t.dim)
            for t, one in zip(locks, unilateral, strict=True)
        ]
    )
    m = J.shape[0]
    Lit = robot.whitening  # L⁻ᵀ
    L = cholesky_lower(robot.M)
    Jt, c, _ = whitened_rows(J, w, Lit, float((Lit * Lit).sum(axis=1).max()))
    target = c * (r + J.dot(robot.M_inv.dot(robot.h)))
    eye = np.eye(m)
    # variables (z, s⁺, s⁻); rows: the locks' (soft), then the torque bounds
    H = np.zeros((n + 2 * m, n + 2 * m))
    H[:n, :n] = np.eye(n)
    H[n:, n:] = 1e-9 * np.eye(2 * m)  # strictly convex in the slacks too
    g = np.concatenate((-Lit.T.dot(tau_ref), np.full(2 * m, EXCESS_PRICE)))
    C = np.zeros((m + n, n + 2 * m))
    C[:m, :n], C[:m, n : n + m], C[:m, n + m :] = Jt, eye, -eye
    C[m:, :n] = L
    lower = np.concatenate((np.where(sign > 0, -_BIG, target), bounds[0]))
    upper = np.concatenate((np.where(sign < 0, _BIG, target), bounds[1]))
    box_l = np.concatenate((np.full(n, -_BIG), np.zeros(2 * m)))
    box_u = np.full(n + 2 * m, _BIG)
    qp = proxsuite.proxqp.dense.QP(n + 2 * m, 0, m + n, True)
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 10_000
    qp.settings.verbose = False
    qp.init(H, g, None, None, C, lower, upper, box_l, box_u)
    qp.solve()
    # the torque rows are met to the solver's tolerance: clip what is left onto the bounds
    tau = np.minimum(np.maximum(L.dot(np.array(qp.results.x[:n])), bounds[0]), bounds[1])
    rows = J.dot(robot.M_inv.dot(tau - robot.h)) - r
    excess = np.where(
        sign > 0, np.maximum(rows, 0.0), np.where(sign < 0, np.minimum(rows, 0.0), rows)
    )
    return tau, excess


__all__ = ["EXCESS_PRICE", "nearest_within_torques"]
