"""Stacked (lexicographic) QP over the joint accelerations, solved level by level."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from scipy.linalg import blas, lapack

from wbcf import checks, linalg
from wbcf.constraints.constraint import Inequalities
from wbcf.linalg import NEGLIGIBLE_ROW, singular_damping, thin_svd
from wbcf.robot import Robot
from wbcf.solvers.command import (
    Array,
    Command,
    LevelStatus,
    SolveStatus,
    check_terms,
    damped_hold,
    force_feedforward,
    nonfinite_entries,
    stack_rows,
    task_errors,
    torque_bounds,
    unmet_constraints,
)
from wbcf.solvers.qp import (
    ProxQPBackend,
    QPProblem,
    QpsolversBackend,
    largest,
    make_backend,
    total,
)
from wbcf.stack import LevelTerms, Stack


@functools.cache
def _filled(shape: int | tuple[int, int], value: float) -> Array:
    """A read-only array of one value, shared (it is never written)."""
    a = np.full(shape, value)
    a.flags.writeable = False
    return a


@functools.cache
def _identity(n: int) -> Array:
    """The read-only n × n identity, shared."""
    a = np.eye(n)
    a.flags.writeable = False
    return a


def _finite_total(*arrays: Array) -> bool:
    """``math.isfinite(Σ total(a))``, the finiteness check of the problem data (NaN, ±inf,
    or sums that overflow), decided by one dot product per array in the common case: a
    finite sum of squares bounds every entry by 1.3e154, so no sum can overflow; only
    when it is not finite do the sums themselves decide."""
    squares = 0.0
    for a in arrays:
        flat = a.ravel()  # a view (the arrays here are contiguous)
        squares += flat.dot(flat)
    if math.isfinite(squares):
        return True
    return math.isfinite(sum(total(a) for a in arrays))


def _finite_rows(J: Array, r: Array, big: float) -> bool:
    """:func:`_finite_total` of (J, r), given big = max |J| (NaN if J holds a NaN): entries
    of J below 1e150 (no sum of them can overflow) and a finite r·r decide it at once."""
    return (big < 1e150 and math.isfinite(r.dot(r))) or _finite_total(J, r)


@functools.cache
def _solved(index: int, message: str) -> LevelStatus:
    """The status of a level solved with one of the fixed notes (immutable: one object per
    index and note serves every tick)."""
    return LevelStatus(index, True, message)


#: the notes of a solved level that :func:`_solved` keeps (the others carry figures)
_FIXED_NOTES = frozenset({"ok", "ok (no freedom left)", "ok (no direction of its own)"})


def _level_solved(index: int, message: str) -> LevelStatus:
    return _solved(index, message) if message in _FIXED_NOTES else LevelStatus(index, True, message)


class _Inequalities:
    """Accumulated inequalities on q̈: l ≤ C q̈ ≤ u and lb ≤ q̈ ≤ ub.

    The bounds are kept stacked, the rows of C first and then the box: lo = [l; lb] ≤
    [C; I] q̈ ≤ [u; ub] = hi, so that widening both around a solution is one pass
    (:meth:`parts` gives l, u, lb, ub as views). Every update makes new arrays (none is
    written in place: a QP built on them keeps its data).
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.C: Array = _filled((0, n), 0.0)
        self.lo: Array = _filled(n, -np.inf)
        self.hi: Array = _filled(n, np.inf)
        self._nan = False
        # [C; the identity's rows of the finite box bounds], and which entries of lo and hi
        # they bound (None: all): set by reduced, cleared when constraints are added
        self._rows: tuple[Array, Array | None] | None = None
        # (x, [C x; x]) for the last x asked (values), cleared when constraints are added
        self._at: tuple[Array, Array] | None = None

    def parts(self) -> tuple[Array, Array, Array, Array]:
        """Views (l, u, lb, ub) of the bounds: of the rows of C, then of the box."""
        m = self.C.shape[0]
        return self.lo[:m], self.hi[:m], self.lo[m:], self.hi[m:]

    def add(self, robot: Robot, h: Array, constraints: tuple[Inequalities, ...]) -> None:
        """Intersect with the inequalities of constraints, all written on q̈ (τ = M q̈ + h)."""
        if not constraints:
            return
        compiled = linalg.compiled("_stacked")
        found = (
            None
            if compiled is None
            else compiled.add_inequalities(self.C, self.lo, self.hi, robot, h, constraints)
        )
        if found is not None:  # the same rows and bounds, and _check's answer, in one call
            self.C, self.lo, self.hi, self._nan = found
            self._rows = self._at = None
            return
        l0, u0, lb, ub = self.parts()
        C, l, u = [self.C], [l0], [u0]  # the rows so far, then each constraint's
        for c in constraints:
            if c.acc_lower is not None:
                lb = np.maximum(lb, c.acc_lower)
            if c.acc_upper is not None:
                ub = np.minimum(ub, c.acc_upper)
            if c.C is not None:
                assert c.lower is not None and c.upper is not None
                C.append(c.C)
                l.append(c.lower)
                u.append(c.upper)
            if c.tau_lower is not None or c.tau_upper is not None:
                lo = -np.inf if c.tau_lower is None else c.tau_lower
                hi = np.inf if c.tau_upper is None else c.tau_upper
                C.append(robot.M)
                l.append(lo - h)
                u.append(hi - h)
        if not self.C.shape[0]:  # no rows before: the first constraint's own (unless more)
            del C[0], l[0], u[0]
        if C:
            # (float64: a constraint's rows may come in another dtype, which the kernel's
            # widening and minimizer, like the backends, read as float64)
            self.C = np.asarray(C[0] if len(C) == 1 else np.vstack(C), dtype=np.float64)
        self.lo = np.concatenate((*l, lb))
        self.hi = np.concatenate((*u, ub))
        self._rows = self._at = None
        self._check()

    def values(self, x: Array) -> Array:
        """[C x; x], the values at x of the rows that lo and hi bound (for the same x object
        twice, e.g. a level's solution checked and then widened around, computed once)."""
        if self._at is None or self._at[0] is not x:
            self._at = x, np.concatenate((self.C.dot(x), x)) if self.C.shape[0] else x
        return self._at[1]

    def holds(self, x: Array) -> bool:
        """Whether x meets every inequality, lo ≤ [C x; x] ≤ hi (a NaN value does not)."""
        v = self.values(x)
        return largest(np.maximum(self.lo - v, v - self.hi)) <= 0.0

    def widen_to(self, x: Array, margin: float) -> None:
        """Widen the bounds just enough that x satisfies them with a margin of
        ``margin`` · (1 + |row value|) (x is the solution above): a level below then has x,
        strictly inside, as a feasible point, whatever the backend's tolerances."""
        compiled = linalg.compiled("_stacked")
        if compiled is not None:
            self.lo, self.hi = compiled.widen(self.C, x, self.lo, self.hi, margin)
            return
        v = self.values(x)
        dv = margin * (1.0 + np.abs(v))
        self.lo = np.minimum(self.lo, v - dv)
        self.hi = np.maximum(self.hi, v + dv)

    def bad(self) -> bool:
        """Whether a bound or row added holds NaN (±inf are absent bounds)."""
        return self._nan

    def _check(self) -> None:
        if _finite_total(self.lo, self.hi, self.C):  # the common case: all finite
            self._nan = False
            return
        sums = (total(a) for a in self.parts())
        self._nan = any(math.isnan(x) for x in sums) or not math.isfinite(total(self.C))

    def reduced(self, x: Array, Z: Array) -> tuple[Array, Array, Array]:
        """The inequalities on u for q̈ = x + Z u: (C Z, l − C x, u − C x), the finite box
        bounds included as rows (below C's)."""
        if self._rows is None:
            lb, ub = self.parts()[2:]
            box = np.isfinite(lb) | np.isfinite(ub)
            count = int(np.count_nonzero(box))
            if count == self.n:  # the common case: every joint bounded, every row kept
                self._rows = np.concatenate((self.C, _identity(self.n))), None
            else:
                rows = np.concatenate((self.C, _identity(self.n)[box])) if count else self.C
                self._rows = rows, np.concatenate((np.ones(self.C.shape[0], bool), box))
        C, keep = self._rows
        lo, hi = (self.lo, self.hi) if keep is None else (self.lo[keep], self.hi[keep])
        Cx = C.dot(x)
        return C.dot(Z), lo - Cx, hi - Cx

    def as_dict(self) -> dict[str, Array]:
        l, u, lb, ub = self.parts()
        return {"C": self.C, "l": l, "u": u, "lb": lb, "ub": ub}


#: Ranges of the HQP's options: ε of the levels' cost, and the accepted constraint violation.
REGULARIZATION = checks.Range(0.0, 1.0)
TOLERANCE = checks.Range(0.0, 1.0, low_open=True)


class _FreeSpace:
    """An orthonormal basis Z (as columns, n × m) of the joint accelerations that the levels
    solved so far leave free; m = n at the start."""

    def __init__(self, n: int) -> None:
        self.Z: Array = _identity(n)

    @property
    def full(self) -> bool:
        """Whether no direction is left free."""
        return self.Z.shape[1] == 0

    def takes_all(self, A: Array, gram: Array | None, s2: float) -> bool:
        """Whether σ_min(A Z)² > s2, decided by a Cholesky of (A Z)ᵀ A Z − s2 I (``gram``:
        (A Z)ᵀ A Z if known); if so, every free direction becomes A's (Z empties). With s2
        far above the split's rank tolerance (squared), this is what :meth:`split` would
        decide, for one Cholesky instead of an SVD."""
        compiled = linalg.compiled("_stacked")
        if compiled is not None:
            if not compiled.takes_all(A, self.Z, gram, s2):
                return False
            self.Z = _filled((self.Z.shape[0], 0), 0.0)
            return True
        if gram is None:
            AZ = A.dot(self.Z)
            gram = AZ.T.dot(AZ)
        m = gram.shape[0]
        _, info = lapack.dpotrf(gram - s2 * _identity(m), lower=1, clean=0)
        if info:
            return False
        self.Z = _filled((self.Z.shape[0], 0), 0.0)
        return True

    def split(self, A: Array, tol: float) -> tuple[Array, Array | None, Array]:
        """SVD of A Z: the singular values above ``tol`` (A's own directions, which become
        taken), Fᵀ F for F the directions A leaves flat (which stay free: Z narrows to them),
        as rows in the coordinates of the current Z (None when there is none); with A Z
        itself."""
        compiled = linalg.compiled("_stacked")
        if compiled is not None:
            found = compiled.split(A, self.Z, tol)
            if found is not None:
                S, gram, AZ, self.Z = found
                return S, gram, AZ
        # (A I is not skipped at the start: it turns a -0.0 of A into 0.0, and the SVD's
        # signs follow the signs of zeros)
        AZ = A.dot(self.Z)
        m = AZ.shape[1]
        if AZ.shape[0] >= m:
            # as many rows as free directions or more: most often it takes them all, which
            # the singular values alone say (no vectors: ~1/3 of the SVD's cost)
            S, info = lapack.dgesdd(AZ, compute_uv=0)[1::2]
            if info == 0 and sum(1 for s in S.tolist() if s > tol) == m:
                self.Z = _filled((self.Z.shape[0], 0), 0.0)
                return S, None, AZ
        _, S, Vt, info = lapack.dgesdd(AZ, full_matrices=1)
        if info != 0:
            S, Vt = np.linalg.svd(AZ, full_matrices=True)[1:]
        r = sum(1 for s in S.tolist() if s > tol)  # S is a few floats, in decreasing order
        flat = Vt[r:]
        if r:
            self.Z = self.Z.dot(flat.T)
        return S[:r], flat.T.dot(flat) if flat.shape[0] else None, AZ


def _weighted_rows(
    J: Array, r: Array, w: Array, epsM: Array, epsh: Array, inverse: Array | None
) -> tuple[Array, Array, float, float, float, tuple[Array, Array, Array, float] | None]:
    """A level's rows weighted by √w and its cost: (A, e, big, scale, lightest, terms).

    A = √W J and e = √W r (J and r themselves when every weight is 1: ×1 would be a copy),
    big = max |A| (NaN if A holds one), scale = √max w (the damping's threshold and μ scale
    with it) and lightest = min w, and terms = (Aᵀ A, H = Aᵀ A + ε M, g = ε h − Aᵀ e,
    ⟨M⁻¹, Aᵀ A⟩ for ``inverse`` = M⁻¹ flattened, else NaN), None when A or e is not finite
    (NaN, ±inf, or sums that overflow: :func:`_finite_rows`). The compiled kernel's where it
    is built.
    """
    compiled = linalg.compiled("_stacked")
    if compiled is not None:
        try:
            found = compiled.weighted_rows(J, r, w, epsM, epsh, inverse)
        except (TypeError, ValueError):  # not float64 (or of the wrong shape: raised again)
            J, r, w = (np.asarray(a, dtype=np.float64) for a in (J, r, w))
            found = compiled.weighted_rows(J, r, w, epsM, epsh, inverse)
        if found is not None:  # (None: squares that overflow, which the sums below decide)
            return found  # type: ignore[no-any-return]
    scale = lightest = 1.0
    if any(x != 1.0 for x in w.tolist()):
        s = np.sqrt(w)
        J, r = J * s[:, None], r * s
        scale, lightest = float(s.max()), float(w.min())
    big = largest(np.abs(J), initial=0.0)  # NaN if J holds one
    if not _finite_rows(J, r, big):
        return J, r, big, scale, lightest, None
    AtA = J.T.dot(J)
    weighted = math.nan if inverse is None else float(inverse.dot(AtA.ravel()))
    return J, r, big, scale, lightest, (AtA, AtA + epsM, epsh - J.T.dot(r), weighted)


def _inverse_and_trace(M: Array) -> tuple[Array, float]:
    """M⁻¹ (flattened) and trace M ≥ λ_max(M), for the damping's check; M⁻¹ all NaN if M is
    not positive definite (no check passes then: the level is solved without damping). The
    compiled kernel's where it is built."""
    compiled = linalg.compiled("_stacked")
    if compiled is not None:
        return compiled.inverse_and_trace(M)  # type: ignore[no-any-return]
    inverse, info = lapack.dposv(M, _identity(M.shape[0]), lower=1)[1:]
    flat = inverse.ravel(order="K") if info == 0 else _filled(M.size, math.nan)
    return flat, sum(M.diagonal().tolist())  # (M.trace() is 2-3 × slower)


def _damping_terms(
    M: Array,
    J: Array,
    AZ: Array,
    Z: Array | None,
    S: Array,
    h: Array,
    threshold: float,
    damping: float,
) -> tuple[Array, int, float, Array] | None:
    """The near-singular damping of one level, in the coordinates u of q̈ = q̈* + Z u (Z:
    what the levels above leave free; None: nothing taken yet, u = q̈): the curvature
    Eᵀ E of its damping rows E u, with how many directions they damp, the smallest σ of
    the level and M⁻¹h (h: the solver's bias term, −M⁻¹h the free motion). None when every
    σ of the level is at or above ``threshold`` (nothing is added: the level is solved as
    without damping, bit for bit).

    The singular values are those of the null-space solver's level (its
    :func:`~wbcf.linalg.whitened_rows`): B = J̃ Y, J̃ = c J L⁻ᵀ the rows in the
    inertia-whitened coordinates y = Lᵀ q̈ (M = L Lᵀ), each scaled to norm √w (c = √(w / D),
    D = diag(J M⁻¹ Jᵀ)), and Y an orthonormal basis of what is free in y, Lᵀ Z. With
    Lᵀ Z = Y R (R = chol(Zᵀ M Z)), B = D^(-1/2) A Z R⁻¹ (A = √W J, the level's rows; J: them
    unweighted; AZ: the split's A Z). Of B = Σ σᵢ ũᵢ ṽᵢᵀ, the r largest (r = len(S), the rank
    the split gave the level) are its directions; those with σᵢ below ``threshold`` get the
    damping rows
    E = D^(1/2) Σ μᵢ ũᵢ ṽᵢᵀ R, μᵢ² = :func:`~wbcf.linalg.singular_damping` (σᵢ): the level's
    least squares ‖A Z u − e‖² gains ‖E u‖². In the null-space solver's metric (rows
    scaled by D^(-1/2), A Z u = D^(1/2) B R u) that term is Σ μᵢ² (ṽᵢᵀ Δy)², the one whose
    minimizer is its damped inverse σ / (σ² + μ²); D^(1/2) writes it in the level's own rows.

    Called when the solver's cheap check (in :meth:`HQPSolver.solve`) could not rule damping
    out: σ_r(B) ≥ σ_r(A Z) / √(max D · λ_max(M)) (since Zᵀ M Z ⪯ λ_max(M) I), λ_max(M) ≤
    trace M, there with max D ≤ Σ wᵢ Dᵢ / min w; here with max D itself first, and only when
    that bound is below the threshold too are B and its SVD computed.
    """
    L, info = lapack.dpotrf(M, lower=1, clean=1)
    if info:
        return None
    X = blas.dtrsm(1.0, L, J.T, lower=1)  # L⁻¹ Jᵀ: its columns' squared norms are D
    D = (X * X).sum(axis=0)
    top = float(D.max())
    smallest = float(S[-1])
    if smallest * smallest >= threshold * threshold * top * float(M.trace()):  # with max D
        return None
    if not math.isfinite(top):
        return None
    if Z is None:
        R = L.T  # Lᵀ Z = Lᵀ: Y = I
    else:
        R, info = lapack.dpotrf(Z.T.dot(M).dot(Z), lower=0, clean=1)
        if info:
            return None
    # rows zero up to rounding drop out (c = 0), as whitened_rows decides it, against the
    # largest D and that of a unit joint row, max diag M⁻¹ (the columns of L⁻¹)
    Linv, _ = lapack.dtrtri(L, lower=1)
    floor = NEGLIGIBLE_ROW * NEGLIGIBLE_ROW * max(top, float((Linv * Linv).sum(axis=0).max()))
    live = D > floor
    inv = np.zeros(D.shape[0])
    inv[live] = 1.0 / np.sqrt(D[live])
    Bt = blas.dtrsm(1.0, R, (inv[:, None] * AZ).T, lower=0, trans_a=1)  # (D^(-1/2) A Z R⁻¹)ᵀ
    U, s, Vt = thin_svd(Bt.T)
    r = S.shape[0]  # the level's directions: the r largest σ
    damped = s[:r] < threshold
    if not np.count_nonzero(damped):
        return None
    mu2 = singular_damping(s[:r][damped], threshold, damping)
    if not np.count_nonzero(mu2 > 0.0):  # damping 0
        return None
    E = (np.sqrt(D)[:, None] * U[:, :r][:, damped] * np.sqrt(mu2)).dot(Vt[:r][damped].dot(R))
    free_motion = lapack.dpotrs(L, h, lower=1)[0]  # M⁻¹ h
    return E.T.dot(E), int(mu2.shape[0]), float(s[r - 1]), free_motion


def _unconstrained(
    problem: QPProblem, holds: Callable[[Array], bool] | None = None
) -> Array | None:
    """The minimizer of the cost alone, -H⁻¹ g (Cholesky), when it meets every inequality
    (``holds``, when given, decides it for the problem's bounds: else its violation is 0): it
    is then the QP's solution (its multipliers are all zero); None otherwise."""
    c, info = lapack.dpotrf(problem.H)
    if info:
        return None
    x, info = lapack.dpotrs(c, problem.g)
    # x·x is finite iff every entry is, but for an overflow, which the full check decides
    if info or not (math.isfinite(x.dot(x)) or checks.all_finite(x)):
        return None
    x = -x
    feasible = problem.violation(x) == 0.0 if holds is None else holds(x)
    return x if feasible else None


class HQPSolver:
    """Hierarchical QP: each level is optimal without disturbing the levels above (§8.2, DESIGN).

    Decision variable q̈ (τ = M q̈ + h is affine in it). Level k solves

    .. math::

        \\min_{\\ddot q}
            \\lVert \\sqrt{W_k}(J_k \\ddot q + \\dot J_k \\dot q - \\ddot x^*_k) \\rVert^2
            + \\epsilon \\lVert \\ddot q + M^{-1} h \\rVert_M^2
        \\quad \\text{s.t.} \\quad J_j \\ddot q = J_j \\ddot q^*_{k-1} \\; (j < k),
        \\quad \\text{every inequality of the levels} \\le k

    where q̈*_{k−1} is the solution of the level above, so each level keeps what the higher ones
    achieved (their optimum, residual included). The equalities are eliminated: a level is
    solved over q̈ = q̈*_{k−1} + Z u, Z an orthonormal basis of what the levels above leave free
    (the complement of their rows' span), so the QP has no equality rows and u = 0 is a known
    feasible point. A level that the ones above left no freedom, or whose rows lie in their
    span, is not solved (its result is theirs). In the directions a level leaves free its cost
    is flat but for ε; there it gets a small curvature (``flat_regularization`` of its largest),
    which conditions the QP without biasing its task-space optimum when no inequality binds
    (the levels below decide those directions anyway). After the last level, a final QP picks,
    among the accelerations that keep every level, the one of least torque in the
    inverse-inertia metric,
    :math:`\\lVert \\tau \\rVert_{M^{-1}}^2 = \\lVert \\ddot q + M^{-1}h \\rVert_M^2`.

    Metric. The task-space residual of each level is least squares (rows weighted by √w),
    like the null-space solver's; what the levels leave free is resolved by the least
    **torque in the M⁻¹ metric** over the whole command, where the null-space solver takes the
    least inertia-weighted change level by level. The two coincide when every level is fully
    achieved and no inequality is active (the Gauss-principle solution).

    Hybrid force/motion (8.9): a task's force-controlled rows stay in its level as motion rows
    (their reference is the task's, e.g. a damping) and their force :math:`J^T \\Omega_f f^*` is
    added to the command, τ = M q̈ + h + Σ Jᵀ Ω_f f*: the contact is expected to balance it.
    Unlike the null-space solver's :math:`J_{p}^T \\Omega_f f^*`, it is not projected, so a force
    task belongs at (or near) the top of the operational levels.

    Inequalities (all written on q̈): acceleration bounds and rows from constraints, and torque
    bounds as τ_min − h ≤ M q̈ ≤ τ_max − h. Those of the levels above are widened to contain
    the solution above with a margin of ``margin`` · (1 + |row value|), so that a bound met on
    its edge above leaves u = 0 strictly feasible below: a level fails only when its own
    constraints cannot be met with those above. When the backend fails anyway (proxqp, daqp
    and osqp misjudge slivers where many torque rows bind at once), quadprog's dual active set
    gives a second opinion, then the same with the bounds above relaxed by ``tolerance``; the
    level's status names the backend that solved it. A level whose cost's minimizer,
    −H⁻¹g (a Cholesky solve), meets every inequality needs no backend: that minimizer is the
    QP's solution, exact where a backend's iterate stops at its tolerance.

    Near singularities (``singular_threshold``, ``damping``: the null-space solver's options,
    with its meaning and defaults). A level's singular values are taken in the null-space
    solver's metric: its rows in inertia-whitened coordinates y = Lᵀ q̈ (M = L Lᵀ), each scaled
    to norm √w (:func:`~wbcf.linalg.whitened_rows`), restricted to what the levels above leave
    free. Those of its directions whose σ is below ``singular_threshold`` · √max w get damping
    rows in its cost, ‖J q̈ − r‖² + Σ μ²(σ) (ṽᵀ Δy)² (ṽ: the direction in y, Δy: the change
    from the solution above, or from the free motion q̈ = −M⁻¹h at the first level), μ rising
    to ``damping`` · √max w at σ = 0 (:func:`~wbcf.linalg.singular_damping`): in the
    null-space solver's metric, the term of its damped inverse σ / (σ² + μ²), written in the
    level's own rows. A target out of reach then does not ask for unbounded accelerations
    along the near-singular direction. The damped directions are still the level's: the levels
    below keep what it achieves, as for any other level. A level whose every σ is at or above
    the threshold gains nothing and is solved as without damping, to the bit (a lower bound on
    σ_min decides it, from M⁻¹ once per tick and one product per level — for a level with as
    many rows as free directions or more, by one Cholesky that also replaces the split's SVD;
    the SVD of its whitened rows only where that bound falls short). ``damping`` = 0 or
    ``singular_threshold`` = 0 turn it off.

    It never raises inside the loop, and non-finite terms never reach a backend: a level that
    cannot be solved is dropped with every level below it (``status.fallback``, the levels'
    statuses), the levels above are kept, and what they leave free takes the nearest command
    (in the M⁻¹ metric) to holding the robot against gravity with damping, τ = h − k M q̇
    (``HOLD_DAMPING``), within their inequalities. If even that QP fails, the command is the
    hold clipped to the torque bounds. The one exception: a task whose terms do not have its
    shape (a bug of that task) raises a ConfigurationError that names the task and the term
    (:func:`~wbcf.solvers.command.check_terms`; the loop's monitor then stops safely).

    Args:
        backend: QP backend by qpsolvers name ("proxqp" default: persistent and warm-started).
        regularization: ε of the levels' cost (conditioning only); default 1e-10 for proxqp,
            1e-8 for the other backends, whose active-set methods need a clearly positive
            definite Hessian (the optimum of a level is then biased by about ε / σ²(J)).
        tolerance: largest constraint violation accepted from a backend.
        damping: largest damping μ of a level's near-singular directions, reached at σ = 0.
        singular_threshold: singular value below which a level's directions are damped.
    """

    name = "hqp"
    #: relative margin by which the bounds of the levels above are widened around their
    #: solution for the levels below (see :meth:`_Inequalities.widen_to`)
    margin = 1e-9
    #: curvature, relative to the level's largest, given to the directions a level leaves
    #: free (its cost is flat there but for ε): conditioning for the backends; the levels
    #: below decide those directions anyway
    flat_regularization = 1e-8

    def __init__(
        self,
        backend: str = "proxqp",
        regularization: float | None = None,
        tolerance: float = 1e-6,
        damping: float = 1e-3,
        singular_threshold: float = 1e-3,
    ) -> None:
        checks.text("HQPSolver backend (a qpsolvers name)", backend)
        make_backend(backend)  # raises SolverNotFound with the installed names
        self.backend = backend
        if regularization is None:
            regularization = 1e-10 if backend == "proxqp" else 1e-8
        self.regularization = checks.number(
            "HQPSolver regularization", regularization, REGULARIZATION
        )
        self.tolerance = checks.number("HQPSolver tolerance", tolerance, TOLERANCE)
        self.damping = checks.number("HQPSolver damping", damping, checks.NON_NEGATIVE)
        self.singular_threshold = checks.number(
            "HQPSolver singular_threshold", singular_threshold, checks.NON_NEGATIVE
        )
        self._backends: dict[int, ProxQPBackend | QpsolversBackend] = {}
        self.last_problem: QPProblem | None = None
        self._quadprog: QpsolversBackend | None = None

    def _backend(self, key: int) -> ProxQPBackend | QpsolversBackend:
        backend = self._backends.get(key)
        if backend is None:
            backend = self._backends[key] = make_backend(self.backend)
        return backend

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``).

        Args:
            stack: the hierarchy.
            robot: the robot, updated for this tick.
            dt: control period [s] (read by constraints).
        """
        levels = stack.evaluate(robot, dt, Inequalities)
        try:
            return self._command(levels, robot)
        except ValueError:  # terms of the wrong shape (a task's bug): which, and how
            check_terms([t for lt in levels for t in lt.tasks], robot.nv)
            raise

    def _command(self, levels: list[LevelTerms[Inequalities]], robot: Robot) -> Command:
        """:meth:`solve` for the levels' terms of this tick."""
        n = robot.nv
        M, h = robot.M, robot.h
        force = force_feedforward(levels, n)
        if force is not None:  # hybrid force/motion: τ = M q̈ + h + Σ Jᵀ Ω_f f*
            h = h + force
        eps = self.regularization
        epsM, epsh = eps * M, eps * h  # the levels' ε terms
        free = _FreeSpace(n)  # what the levels above leave free
        damp = self.damping > 0.0 and self.singular_threshold > 0.0
        inverse: tuple[Array, float] | None = None  # M⁻¹ and trace M, on first use
        qdd: Array | None = None
        statuses: list[LevelStatus] = []
        fallback: int | None = None
        message = "ok"
        ineq = _Inequalities(n)
        for k, lt in enumerate(levels):
            if free.full:  # the levels above left no freedom: this one keeps their command
                if not lt.tasks:  # (and no QP below reads the inequalities any more)
                    continue
                J, r, _ = stack_rows(lt.tasks)
                if _finite_total(J, r):
                    statuses.append(_solved(k + 1, "ok (no freedom left)"))
                    continue
                # a level with non-finite terms is reported dropped, freedom or not (below)
            if qdd is not None:
                # what the levels above achieved stays feasible below, even on a bound's edge
                ineq.widen_to(qdd, self.margin)
            if lt.constraints:
                ineq.add(robot, h, lt.constraints)
            if not lt.tasks:
                continue
            rows, r, w = stack_rows(lt.tasks)  # (rows unweighted: the damping's D)
            if damp and inverse is None:
                inverse = _inverse_and_trace(M)
            J, r, big, scale, lightest, terms = _weighted_rows(
                rows, r, w, epsM, epsh, None if inverse is None else inverse[0]
            )
            x: Array | None = None
            note = "non-finite problem data"
            Z = free.Z  # what the levels above leave free (restored if this level fails)
            if terms is not None:
                AtA, H, g, weighted = terms
                t = self.singular_threshold * scale
                # near-singular damping unless σ_min ≥ σ_r(A Z) / √(max D · λ_max(M)) ≥ the
                # threshold rules it out (max D ≤ Σ wᵢ Dᵢ / min w, Σ wᵢ Dᵢ = ⟨M⁻¹, Aᵀ A⟩,
                # λ_max(M) ≤ trace M), i.e. σ_r(A Z)² ≥ clear: M⁻¹ once per tick, one product
                # per level
                clear = math.inf
                if inverse is not None:
                    weighted = weighted * inverse[1] * t * t
                    clear = weighted / lightest if lightest > 0.0 else math.inf
                flat = damped = None
                if (
                    math.isfinite(clear)
                    and J.shape[0] >= Z.shape[1]
                    and free.takes_all(
                        J, AtA if qdd is None else None, max(clear, 1e-12 * big * big)
                    )
                ):
                    pass  # every free direction is the level's, none near-singular
                else:
                    S, flat_gram, JZ = free.split(J, 1e-9 * big)
                    if not S.shape[0]:  # the level acts only where the levels above decided
                        statuses.append(_solved(k + 1, "ok (no direction of its own)"))
                        continue
                    # the level's flat directions (free, but not its own): a small curvature
                    # there (none when it takes every direction left: the term would be zeros)
                    if flat_gram is not None:
                        flat = (self.flat_regularization * float(S[0] * S[0])) * flat_gram
                    smallest = float(S[-1])
                    if damp and clear > smallest * smallest:
                        damped = _damping_terms(
                            M,
                            rows,
                            JZ,
                            None if qdd is None else Z,
                            S,
                            h,
                            t,
                            self.damping * scale,
                        )
                if damped is not None:  # near-singular directions: ‖E u‖² joins the cost
                    Hd = damped[0]
                    flat = Hd if flat is None else flat + Hd
                    if qdd is None:  # u = q̈: damped about the free motion q̈ = −M⁻¹h (τ = 0)
                        g = g + Hd.dot(damped[3])
                x, note = self._solve(k, H, g, None if qdd is None else Z, qdd, ineq, flat)
                if damped is not None and x is not None:
                    note = (
                        f"{note}; {damped[1]} near-singular direction(s) damped "
                        f"(σ_min {damped[2]:.2e} < {t:.2e})"
                    )
            if x is None:
                free.Z = Z
                bad = nonfinite_entries(lt)
                if bad:
                    note = f"non-finite terms in {bad}"
                fallback = k + 1
                message = (
                    f"level {k + 1} not solved ({note}); the levels above kept, the rest "
                    "holds against gravity with damping"
                )
                statuses.append(LevelStatus(index=k + 1, solved=False, message=note))
                statuses.extend(
                    LevelStatus(i, False, f"below dropped level {k + 1}")
                    for i, below in enumerate(levels[k + 1 :], k + 2)
                    if below.tasks
                )
                break
            qdd = x
            statuses.append(_level_solved(k + 1, note))
        # Final level: among the commands keeping every level, the least torque in the M⁻¹
        # metric; after a dropped level, the nearest (same metric) to holding against gravity
        # with damping, τ = h − k M q̇, within the inequalities of the levels kept.
        g = h
        if fallback is not None:
            ineq = _Inequalities(n)
            for lt in levels[: fallback - 1]:
                ineq.add(robot, h, lt.constraints)
            g = -M.dot(damped_hold(robot)[1])
        x, note = None, "no freedom left"
        if not free.full or qdd is None:
            if qdd is not None:
                ineq.widen_to(qdd, self.margin)
            x, note = self._solve(-1, M, g, None if qdd is None else free.Z, qdd, ineq)
        if x is not None:
            qdd = x
        elif qdd is None:
            qdd = self._hold(robot, levels)
            fallback = fallback or 1
            message = f"no level solved ({note}); holding against gravity"
        tau = M.dot(qdd) + h
        unmet = unmet_constraints(levels)
        if unmet:
            message = unmet if message == "ok" else f"{message}; {unmet}"
        status = SolveStatus(
            ok=fallback is None and not unmet,
            levels=tuple(statuses),
            fallback=fallback,
            message=message,
        )
        return Command(tau, qdd, status, task_errors(levels), tuple(levels))

    def _solve(
        self,
        key: int,
        H: Array,
        g: Array,
        Z: Array | None,
        qdd: Array | None,
        ineq: _Inequalities,
        flat: Array | None = None,
    ) -> tuple[Array | None, str]:
        """min ½ q̈ᵀ H q̈ + gᵀ q̈ over q̈ = q̈* + Z u (Z: what the levels above left free,
        q̈*: their solution), subject to the inequalities; None with a note on failure.

        Written on u, the levels above are kept exactly and the problem has no equalities;
        with the bounds widened around q̈* (:meth:`_Inequalities.widen_to`), u = 0 is strictly
        feasible: a level fails only on its own new constraints; a backend's failure gets a
        second opinion (:meth:`_rescue`).
        """
        if ineq.bad():
            return None, "non-finite problem data"
        compiled = linalg.compiled("_stacked")
        found = None  # the kernel's verdict (None: no kernel)
        if compiled is not None:  # the cost's minimizer, if feasible, in one call
            found, x = compiled.minimizer(H, g, Z, qdd, flat, ineq.C, ineq.lo, ineq.hi)
            if found == compiled.FOUND:
                return x, "ok"
            if found == compiled.NONFINITE:
                return None, "non-finite problem data"
        if (found is None or found == compiled.OVERFLOW) and not _finite_total(H, g):
            return None, "non-finite problem data"
        holds = None  # the problem's own violation decides whether the minimizer is feasible
        if qdd is None or Z is None:
            Hu, gu = (H, g) if flat is None else (H + flat, g)
            empty = _filled((0, H.shape[0]), 0.0)
            problem = QPProblem(H=Hu, g=gu, A=empty, b=_filled(0, 0.0), **ineq.as_dict())
            holds = ineq.holds  # its bounds are ineq's: checked stacked, in one pass
        else:
            Hu = Z.T.dot(H).dot(Z)
            if flat is not None:
                Hu = Hu + flat
            gu = Z.T.dot(H.dot(qdd) + g)
            C, l, u = ineq.reduced(qdd, Z)
            m = Z.shape[1]
            problem = QPProblem(
                H=Hu,
                g=gu,
                A=_filled((0, m), 0.0),
                b=_filled(0, 0.0),
                C=C,
                l=l,
                u=u,
                lb=None,  # u is free but for the rows (the box bounds are among them)
                ub=None,
            )
        self.last_problem = problem
        # (the kernel found the minimizer infeasible already, unless its squares overflow)
        broken = found is not None and found == compiled.BROKEN
        x, note = (None, "ok") if broken else (_unconstrained(problem, holds), "ok")
        if x is None:
            x, note = self._checked(self._backend(key), problem)
        if x is None:
            # u = 0, the solution above, meets the constraints: the level can be met
            kept_feasible = qdd is not None and problem.relative_violation(0.0 * problem.g) == 0
            x, note = self._rescue(problem, note, kept_feasible)
        if x is None:
            return None, note
        return (x if qdd is None or Z is None else qdd + Z.dot(x)), note

    def _checked(
        self, backend: ProxQPBackend | QpsolversBackend, problem: QPProblem
    ) -> tuple[Array | None, str]:
        """The backend's solution if it is finite and meets the constraints (within the
        relative ``tolerance``), else None with why."""
        x, note = backend.solve(problem)
        if x is None:
            return None, note
        if not checks.all_finite(x):
            return None, f"{backend.name}: non-finite solution"
        if problem.violation(x) <= self.tolerance:  # the common case, at once
            return x, note
        violation = problem.relative_violation(x)
        if violation > self.tolerance:
            return None, f"{backend.name}: constraints violated by {violation:.2e} (relative)"
        return x, note

    def _rescue(
        self, problem: QPProblem, failure: str, kept_feasible: bool
    ) -> tuple[Array | None, str]:
        """A second opinion on a level the backend failed on: Goldfarb-Idnani's dual active
        set (quadprog), exact on small dense problems, from scratch; and when the solution
        above is known feasible (``kept_feasible``) but quadprog fails too, the problem is on
        a sliver (bounds of the levels above active at many rows): those bounds are relaxed
        by the accepted tolerance and quadprog tries again. The note names the backends."""
        if self._quadprog is None:
            self._quadprog = QpsolversBackend("quadprog")
        if self.backend != "quadprog":
            x, note = self._checked(self._quadprog, problem)
            if x is not None:
                return x, f"ok (quadprog, after {failure})"
            failure = f"{failure}; then {note}"
        if not kept_feasible:
            return None, failure
        slack = self.tolerance
        problem.l = np.minimum(problem.l, -slack)
        problem.u = np.maximum(problem.u, slack)
        x, note = self._checked(self._quadprog, problem)
        if x is None:
            return None, f"{failure}; then, relaxed by {slack:g}, {note}"
        return x, f"ok (quadprog, bounds above relaxed by {slack:g}, after {failure})"

    @staticmethod
    def _hold(robot: Robot, levels: list[LevelTerms[Inequalities]]) -> Array:
        """q̈ of gravity compensation with joint damping, within the torque bounds."""
        return damped_hold(robot, bounds=torque_bounds(levels, robot.nv))[1]


__all__ = ["HQPSolver"]
