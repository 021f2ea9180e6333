# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The null-space projection hierarchy compiled (Cython over LAPACK's dgesdd).

The algebra of :meth:`wbcf.solvers.nullspace.NullspaceSolver.project`, written out in loops
over the stacked rows of its groups: the same whitening, row scaling, SVD (the same LAPACK
routine, through SciPy's Cython bindings), damped inverse, force term and priority checks,
without one Python call per product. tests/test_nullspace_kernel.py checks it against the
numpy form over random and degenerate stacks.
"""

from libc.math cimport isfinite, sqrt
from libc.stdlib cimport free, malloc
from libc.string cimport memcpy
from scipy.linalg.cython_lapack cimport dgesdd

import numpy as np

#: What ``_broken`` returns when no group above changes.
cdef enum:
    NONE_BROKEN = -2


cpdef enum Why:
    """Why :func:`hierarchy` dropped a group: none dropped; the group's terms are not finite;
    it would change what a group above achieves; its result is not finite; LAPACK's dgesdd did
    not converge (the result is then meaningless: use the numpy form)."""
    KEPT = 0
    NONFINITE_TERMS = 1
    BREAKS_PRIORITY = 2
    NONFINITE_RESULT = 3
    SVD_FAILED = 4


__all__ = ["Why", "hierarchy", "whitening"]


cdef struct Work:
    int n
    double *Jt      # rows × n: J L⁻ᵀ, scaled
    double *A       # rows × n: Jt P (P: what the basis leaves free)
    double *X       # rows × n: dgesdd's copy of A (overwritten)
    double *c       # rows
    double *e       # rows
    double *S       # n
    double *Ucol    # n × n: dgesdd's U of Aᵀ (the V of A), column-major
    double *VT      # n × rows: dgesdd's Vᵀ of Aᵀ (the Uᵀ of A), column-major
    double *gains   # n
    double *tmp     # rows
    double *tmp2    # n: a new direction's products with the basis
    double *dy      # n
    double *step    # n
    double *B       # n × n: the taken basis, rows
    int rank        # rows of B in use
    double *work
    int lwork
    int *iwork


cdef int _step(Work *W, const double[:, ::1] Lit, double reference, const double *J,
               const double *r, const double *w, const double *force, bint has_force,
               int m, const double *qdd, double rcond, double threshold, double damping,
               double negligible2) noexcept nogil:
    """Δq̈ of one group in W.step and its new directions in W.B; returns how many it took
    (0: none), or -1 when dgesdd did not converge."""
    cdef int n = W.n
    cdef int i, j, l, k, kk, info, ldvt, mn
    cdef double s, largest = 0.0, floor, wmax, scale, tol, eps, mu2, ratio, p
    cdef char jobz = b'S'
    if m == 0:
        return 0
    for i in range(m):  # Jt = J L⁻ᵀ, D = row norms², the largest
        s = 0.0
        for j in range(n):
            p = 0.0
            for l in range(n):
                p = p + J[i * n + l] * Lit[l, j]
            W.Jt[i * n + j] = p
            s = s + p * p
        W.tmp[i] = s
        if i == 0 or s > largest:
            largest = s
    floor = negligible2 * (largest if largest > reference else reference)
    wmax = w[0]
    for i in range(m):
        if W.tmp[i] <= floor:
            W.c[i] = 0.0
        else:
            W.c[i] = sqrt(w[i] / W.tmp[i])
        if w[i] > wmax:
            wmax = w[i]
        for j in range(n):
            W.Jt[i * n + j] = W.Jt[i * n + j] * W.c[i]
    scale = sqrt(wmax)
    for i in range(m):  # e = c (r − J q̈)
        p = 0.0
        for j in range(n):
            p = p + J[i * n + j] * qdd[j]
        W.e[i] = W.c[i] * (r[i] - p)
    for i in range(m):  # A = Jt − (Jt Bᵀ) B
        for j in range(n):
            W.A[i * n + j] = W.Jt[i * n + j]
        for k in range(W.rank):
            p = 0.0
            for j in range(n):
                p = p + W.Jt[i * n + j] * W.B[k * n + j]
            for j in range(n):
                W.A[i * n + j] = W.A[i * n + j] - p * W.B[k * n + j]
    # SVD: A row-major (m × n) is Aᵀ column-major (n × m): Aᵀ = U' S V'ᵀ, so the V of A is U'
    # (n × mn) and its Uᵀ is V'ᵀ (mn × m)
    memcpy(W.X, W.A, m * n * sizeof(double))
    mn = m if m < n else n
    ldvt = mn
    dgesdd(&jobz, &n, &m, W.X, &n, W.S, W.Ucol, &n, W.VT, &ldvt, W.work, &W.lwork, W.iwork,
           &info)
    if info != 0:
        return -1
    tol = rcond * scale
    kk = 0
    while kk < mn and kk < n - W.rank and W.S[kk] > tol:  # at most what is free (rounding)
        kk = kk + 1
    if kk == 0:
        return 0
    eps = threshold * scale
    if W.S[kk - 1] >= eps:
        for i in range(kk):
            W.gains[i] = W.S[i] / (W.S[i] * W.S[i])
    else:
        mu2 = damping * scale * damping * scale
        for i in range(kk):
            ratio = W.S[i] / eps
            p = 1.0 - ratio * ratio
            W.gains[i] = W.S[i] / (W.S[i] * W.S[i] + mu2 * (p if p > 0.0 else 0.0))
    for k in range(kk):
        # the new directions made orthogonal to the basis again (RowSpace._orthogonalized: a
        # near-singular level's singular vectors lean into it by ~ε ‖A‖ / σ), unit norm
        for l in range(W.rank):
            p = 0.0
            for j in range(n):
                p = p + W.Ucol[j + k * n] * W.B[l * n + j]
            W.tmp2[l] = p
        if W.rank:
            s = 0.0
            for j in range(n):
                p = W.Ucol[j + k * n]
                for l in range(W.rank):
                    p = p - W.tmp2[l] * W.B[l * n + j]
                W.Ucol[j + k * n] = p
                s = s + p * p
            s = sqrt(s)
            for j in range(n):
                W.Ucol[j + k * n] = W.Ucol[j + k * n] / s
    for j in range(n):
        W.dy[j] = 0.0
    for k in range(kk):  # dy = V diag(gains) Uᵀ e
        p = 0.0
        for i in range(m):
            p = p + W.VT[k + i * ldvt] * W.e[i]
        p = W.gains[k] * p
        for j in range(n):
            W.dy[j] = W.dy[j] + W.Ucol[j + k * n] * p
    if has_force:  # dy += Aᵀ (force / c) on the rows that carry a direction
        for i in range(m):
            if W.c[i] > 0.0:
                p = force[i] / W.c[i]
                for j in range(n):
                    W.dy[j] = W.dy[j] + W.A[i * n + j] * p
    for i in range(n):  # Δq̈ = L⁻ᵀ dy
        p = 0.0
        for j in range(n):
            p = p + Lit[i, j] * W.dy[j]
        W.step[i] = p
    return kk


cdef int _broken(const double *J, const long *starts, const long *achieved, const double *a,
                 int count, const double *qdd, int n, double tolerance,
                 double *change) noexcept nogil:
    """The first achieved group whose J q̈ changes (-1: q̈ is not finite; NONE_BROKEN: none),
    its change in ``change``."""
    cdef int g, i, j, index
    cdef long lo, hi
    cdef double total = 0.0, d, p, dd, aa
    for j in range(n):
        total = total + qdd[j]
    if not isfinite(total):
        return -1
    for g in range(count):
        index = achieved[g]
        lo = starts[index]
        hi = starts[index + 1]
        dd = 0.0
        aa = 0.0
        for i in range(lo, hi):
            p = 0.0
            for j in range(n):
                p = p + J[i * n + j] * qdd[j]
            d = p - a[i]
            dd = dd + d * d
            aa = aa + a[i] * a[i]
        change[0] = sqrt(dd)
        if not change[0] <= tolerance * (sqrt(aa) if sqrt(aa) > 1.0 else 1.0):
            return index
    return NONE_BROKEN


cdef bint _copy_task(object t, double *J, double *r, double *w, double *f, int n) except -1:
    """A task's rows into the stacked buffers (J, ẍ* − J̇q̇, weights, Ω_f f*); False when its
    J or ẍ* − J̇q̇ is not finite (or its force term, when it has one). Raises ValueError when a
    term's shape is not the task's (m rows of n), TypeError or ValueError when one is not
    float64: the caller names what is wrong, or runs the numpy form."""
    cdef const double[:, :] Jv = t.J
    cdef const double[:] acc = t.acc_ref
    cdef const double[:] drift = t.drift
    cdef const double[:] weight = t.weight
    cdef const double[:, :] selection
    cdef const double[:] reference
    cdef int m = Jv.shape[0], i, j
    cdef double x, total = 0.0
    if Jv.shape[1] != n or acc.shape[0] != m or drift.shape[0] != m or weight.shape[0] != m:
        raise ValueError(f"task {t.name!r}: terms of the wrong shape")  # (the caller says which)
    for i in range(m):
        for j in range(n):
            x = Jv[i, j]
            J[i * n + j] = x
            total = total + x
        x = acc[i] - drift[i]
        r[i] = x
        total = total + x
        w[i] = weight[i]
        f[i] = 0.0
    if t.force_selection is not None and t.force_ref is not None:
        selection = t.force_selection
        reference = t.force_ref
        if selection.shape[0] != m or selection.shape[1] != m or reference.shape[0] != m:
            raise ValueError(f"task {t.name!r}: force terms of the wrong shape")
        for i in range(m):
            x = 0.0
            for j in range(m):
                x = x + selection[i, j] * reference[j]
            f[i] = x
            total = total + x
    return isfinite(total)


def hierarchy(
    const double[:, ::1] Lit,
    const double[::1] h,
    const double[:, ::1] M,
    list groups,
    const double[::1] hold,
    double rcond,
    double threshold,
    double damping,
    double negligible2,
    double tolerance,
):
    """τ, q̈ of the projection hierarchy over ``groups`` (lists of TaskTerms, highest first).

    Returns (τ, q̈, the dropped group or -1, why (:class:`Why`), the group above whose
    achievement it would change, by how much). A group whose terms are not finite is dropped
    with the ones below it; so is one that would change what a group above achieves; what the
    kept groups leave free then takes the hold q̈ → ``hold``.
    """
    cdef int n = Lit.shape[0]
    cdef int rows = 0
    cdef int ngroups = len(groups)
    cdef int i, j, g, taken, info, query_m, ldvt, m, size, mn4
    cdef long lo, hi
    cdef double s, reference = 0.0, change = 0.0, p
    cdef double query
    cdef int dropped = -1, above = -1, count = 0, broken, why = KEPT, applied
    cdef char jobz = b'S'
    cdef Work W
    cdef object group, t
    cdef bint finite
    for group in groups:
        for t in group:
            rows += len(t.J)
    size = rows if rows > n else n
    tau_out = np.empty(n)
    qdd_out = np.empty(n)
    cdef double[::1] tau = tau_out
    cdef double[::1] qdd = qdd_out
    cdef double *J = <double *> malloc(size * n * sizeof(double))
    cdef double *r = <double *> malloc(size * sizeof(double))
    cdef double *w = <double *> malloc(size * sizeof(double))
    cdef double *f = <double *> malloc(size * sizeof(double))
    cdef long *starts = <long *> malloc((ngroups + 1) * sizeof(long))
    cdef unsigned char *has_force = <unsigned char *> malloc((ngroups + 1) * sizeof(unsigned char))
    cdef double *stepped = <double *> malloc(n * sizeof(double))
    cdef double *a = <double *> malloc(size * sizeof(double))
    cdef long *achieved = <long *> malloc((ngroups + 1) * sizeof(long))
    cdef double *eye = <double *> malloc(n * n * sizeof(double))
    cdef double *ones = <double *> malloc(n * sizeof(double))
    W.n = n
    W.rank = 0
    W.Jt = <double *> malloc(size * n * sizeof(double))
    W.A = <double *> malloc(size * n * sizeof(double))
    W.X = <double *> malloc(size * n * sizeof(double))
    W.c = <double *> malloc(size * sizeof(double))
    W.e = <double *> malloc(size * sizeof(double))
    W.tmp = <double *> malloc(size * sizeof(double))
    W.tmp2 = <double *> malloc(n * sizeof(double))
    W.S = <double *> malloc(n * sizeof(double))
    W.Ucol = <double *> malloc(n * n * sizeof(double))
    W.VT = <double *> malloc(n * size * sizeof(double))
    W.gains = <double *> malloc(n * sizeof(double))
    W.dy = <double *> malloc(n * sizeof(double))
    W.step = <double *> malloc(n * sizeof(double))
    W.B = <double *> malloc(n * n * sizeof(double))
    W.iwork = <int *> malloc(8 * n * sizeof(int))
    W.work = NULL
    try:
        # the groups' rows, stacked, up to the first whose terms are not finite
        applied = ngroups
        starts[0] = 0
        for g in range(ngroups):
            group = groups[g]
            lo = starts[g]
            has_force[g] = False
            finite = True
            for t in group:
                if t.force_selection is not None:
                    has_force[g] = True
                m = len(t.J)
                if not _copy_task(t, &J[lo * n], &r[lo], &w[lo], &f[lo], n):
                    finite = False
                lo = lo + m
            starts[g + 1] = lo
            if not finite:
                applied = g
                dropped = g
                why = NONFINITE_TERMS
                break
        # dgesdd's workspace for the largest group (a query: LAPACK's own figure)
        query_m = size
        ldvt = n
        W.lwork = -1
        dgesdd(&jobz, &n, &query_m, W.X, &n, W.S, W.Ucol, &n, W.VT, &ldvt, &query, &W.lwork,
               W.iwork, &info)
        # and at least LAPACK's documented minimum for jobz = 'S' at the largest sizes, which
        # no smaller group's path exceeds
        mn4 = 4 * n * n + 4 * n
        W.lwork = <int> query + 3 * n * n + (size if size > mn4 else mn4) + 64
        W.work = <double *> malloc(W.lwork * sizeof(double))
        with nogil:
            for i in range(n):  # free acceleration q̈ = −L⁻ᵀ L⁻¹ h; D of a unit joint row
                p = 0.0
                for j in range(n):
                    p = p + Lit[j, i] * h[j]
                stepped[i] = p
                s = 0.0
                for j in range(n):
                    s = s + Lit[i, j] * Lit[i, j]
                if i == 0 or s > reference:
                    reference = s
            for i in range(n):
                p = 0.0
                for j in range(n):
                    p = p + Lit[i, j] * stepped[j]
                qdd[i] = -p
            for g in range(applied):
                if W.rank == n:
                    continue
                lo = starts[g]
                hi = starts[g + 1]
                taken = _step(&W, Lit, reference, &J[lo * n], &r[lo], &w[lo], &f[lo],
                              has_force[g], hi - lo, &qdd[0], rcond, threshold, damping,
                              negligible2)
                if taken < 0:
                    why = SVD_FAILED
                    break
                if taken > 0:
                    for j in range(n):
                        stepped[j] = qdd[j] + W.step[j]
                    broken = _broken(J, starts, achieved, a, count, stepped, n, tolerance,
                                     &change)
                    if broken != NONE_BROKEN:
                        dropped = g
                        if broken == -1:
                            why = NONFINITE_RESULT
                        else:
                            why = BREAKS_PRIORITY
                            above = broken
                        break
                    for j in range(n):
                        qdd[j] = stepped[j]
                    for i in range(taken):  # the group's directions join the basis
                        for j in range(n):
                            W.B[(W.rank + i) * n + j] = W.Ucol[j + i * n]
                    W.rank = W.rank + taken
                for i in range(lo, hi):
                    p = 0.0
                    for j in range(n):
                        p = p + J[i * n + j] * qdd[j]
                    a[i] = p
                achieved[count] = g
                count = count + 1
            if why != SVD_FAILED and dropped >= 0 and W.rank < n:
                for i in range(n):  # what the kept groups leave free: the hold
                    ones[i] = 1.0
                    for j in range(n):
                        eye[i * n + j] = 1.0 if i == j else 0.0
                taken = _step(&W, Lit, reference, eye, &hold[0], ones, ones, False, n, &qdd[0],
                              rcond, threshold, damping, negligible2)
                if taken < 0:
                    why = SVD_FAILED
                elif taken > 0:
                    for j in range(n):
                        stepped[j] = qdd[j] + W.step[j]
                    p = 0.0
                    if _broken(J, starts, achieved, a, count, stepped, n, tolerance,
                               &p) == NONE_BROKEN:
                        for j in range(n):
                            qdd[j] = stepped[j]
            for i in range(n):  # τ = M q̈ + h
                p = 0.0
                for j in range(n):
                    p = p + M[i, j] * qdd[j]
                tau[i] = p + h[i]
    finally:
        free(J); free(r); free(w); free(f); free(starts); free(has_force)
        free(stepped); free(a); free(achieved); free(eye); free(ones)
        free(W.Jt); free(W.A); free(W.X); free(W.c); free(W.e); free(W.tmp); free(W.tmp2)
        free(W.S)
        free(W.Ucol); free(W.VT); free(W.gains); free(W.dy); free(W.step); free(W.B)
        free(W.iwork); free(W.work)
    return tau_out, qdd_out, dropped, why, above, change


def whitening(const double[:, ::1] M):
    """L⁻ᵀ with M = L Lᵀ (Cholesky of the lower triangle), M symmetric positive definite.

    Raises:
        numpy.linalg.LinAlgError: M is not positive definite (or holds NaN).
    """
    cdef int n = M.shape[0]
    cdef int i, j, k
    cdef double d, s
    L_out = np.zeros((n, n))
    X_out = np.zeros((n, n))
    cdef double[:, ::1] L = L_out
    cdef double[:, ::1] X = X_out
    cdef int failed = -1
    with nogil:
        for j in range(n):  # L: column by column
            d = M[j, j]
            for k in range(j):
                d = d - L[j, k] * L[j, k]
            if not d > 0.0:  # not positive definite, or NaN
                failed = j
                break
            L[j, j] = sqrt(d)
            for i in range(j + 1, n):
                s = M[i, j]
                for k in range(j):
                    s = s - L[i, k] * L[j, k]
                L[i, j] = s / L[j, j]
        if failed < 0:
            for j in range(n):  # X = L⁻¹ (lower), stored transposed: X[j, i] = (L⁻¹)[i, j]
                X[j, j] = 1.0 / L[j, j]
                for i in range(j + 1, n):
                    s = 0.0
                    for k in range(j, i):
                        s = s + L[i, k] * X[j, k]
                    X[j, i] = -s / L[i, i]
    if failed >= 0:
        raise np.linalg.LinAlgError(
            f"matrix not positive definite (leading minor {failed + 1} is not positive)"
        )
    return X_out
