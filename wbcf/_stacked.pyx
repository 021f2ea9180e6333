# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The stacked QP's common path compiled (Cython over LAPACK's Cholesky).

Most levels of :class:`wbcf.solvers.hqp.HQPSolver` need no QP backend: the minimizer of their
cost meets every inequality. :func:`minimizer` decides that and gives it in one call, where the
numpy form (``HQPSolver._solve`` with ``_unconstrained``) makes some twenty: the reduced cost
on q̈ = q̈* + Z u, its Cholesky solve (LAPACK's dpotrf and dpotrs, the routines the numpy form
calls, through SciPy's Cython bindings), the values of the inequality rows and their check.
:func:`widen` is ``_Inequalities.widen_to``'s arithmetic. tests/test_stacked_kernel.py checks
both against the numpy form over random and degenerate problems.
"""

from libc.math cimport INFINITY, NAN, fabs, isfinite, isnan, sqrt
from libc.stdlib cimport free, malloc
from scipy.linalg.cython_lapack cimport dgesdd, dpotrf, dpotrs

import numpy as np

__all__ = [
    "BROKEN",
    "FOUND",
    "NONFINITE",
    "OVERFLOW",
    "add_inequalities", "inverse_and_trace", "minimizer", "split", "takes_all", "weighted_rows", "widen"]

# placeholders for the memoryviews of absent arguments (never read)
_NO_MATRIX = np.zeros((1, 1))
_NO_VECTOR = np.zeros(1)


cdef inline bint _outside(double value, double low, double high) noexcept nogil:
    """Whether a row's value fails low ≤ value ≤ high (a NaN fails)."""
    return not (low - value <= 0.0 and value - high <= 0.0)


cdef int _minimizer(const double[:, :] H, const double[:] g, const double[:, :] Zv,
                    const double[:] q0, const double[:, :] F, bint first, bint has_flat,
                    const double[:, :] C, const double[:] lo, const double[:] hi,
                    Py_ssize_t m, double *work) noexcept nogil:
    """:func:`minimizer`'s work: q̈ in work's last n entries; 0 if it meets every
    inequality, 1 if it does not, 2 if the reduced cost has no finite minimizer."""
    cdef Py_ssize_t n = H.shape[0], rows = C.shape[0], i, j, k
    cdef double p, value, low, high
    cdef int mi = <int> m, info, one = 1
    cdef char uplo = b'U'
    cdef double *Hu = work
    cdef double *u = Hu + m * m  # m: the right-hand side, then the solution
    cdef double *HZ = u + m      # n × m: H Z
    cdef double *t = HZ + n * m  # n: H q̈* + g
    cdef double *d = t + n       # n: Z u
    cdef double *x = d + n       # n: q̈
    if first:  # Hu = H, column-major (symmetric: either order), rhs g
        for i in range(n):
            for j in range(n):
                Hu[i + j * m] = H[i, j]
            u[i] = g[i]
    else:
        for i in range(n):  # HZ = H Z, t = H q̈* + g
            p = 0.0
            for k in range(n):
                p = p + H[i, k] * q0[k]
            t[i] = p + g[i]
            for j in range(m):
                p = 0.0
                for k in range(n):
                    p = p + H[i, k] * Zv[k, j]
                HZ[i * m + j] = p
        for i in range(m):  # Hu = Zᵀ H Z, rhs Zᵀ t
            p = 0.0
            for k in range(n):
                p = p + Zv[k, i] * t[k]
            u[i] = p
            for j in range(m):
                p = 0.0
                for k in range(n):
                    p = p + Zv[k, i] * HZ[k * m + j]
                Hu[i + j * m] = p
    if has_flat:
        for i in range(m):
            for j in range(m):
                Hu[i + j * m] = Hu[i + j * m] + F[i, j]
    dpotrf(&uplo, &mi, Hu, &mi, &info)
    if info != 0:
        return 2
    dpotrs(&uplo, &mi, &one, Hu, &mi, u, &mi, &info)
    if info != 0:
        return 2
    for i in range(m):
        u[i] = -u[i]
        if not isfinite(u[i]):
            return 2
    for i in range(n):  # d = Z u (u itself at the first level), q̈ = q̈* + d
        if first:
            p = u[i]
            x[i] = p
        else:
            p = 0.0
            for j in range(m):
                p = p + Zv[i, j] * u[j]
            x[i] = q0[i] + p
        d[i] = p
    for i in range(rows + n):  # C's rows, then the box: the first level's values C q̈ and q̈,
        low, high = lo[i], hi[i]  # or on Z (C Z) u and Z u against the bounds less C q̈*, q̈*
        if not first and i >= rows and not isfinite(low) and not isfinite(high):
            continue  # (a box row without a finite bound is not among the reduced QP's)
        if i < rows:
            p = 0.0
            for k in range(n):
                p = p + C[i, k] * d[k]
            value = p
            if not first:
                p = 0.0
                for k in range(n):
                    p = p + C[i, k] * q0[k]
        else:
            value = d[i - rows]
            p = 0.0 if first else q0[i - rows]
        if not first:
            low, high = low - p, high - p
        if _outside(value, low, high):
            return 1
    return 0


#: What :func:`minimizer` found: the minimizer, feasible; none (the reduced cost is not
#: positive definite, or its minimizer breaks an inequality or is not finite); H or g not
#: finite; finite entries of H and g whose squares overflow (the numpy form's sums decide).
FOUND, BROKEN, NONFINITE, OVERFLOW = 0, 1, 2, 3


def minimizer(const double[:, :] H, const double[:] g, object Z, object qdd, object flat,
              const double[:, :] C, const double[:] lo, const double[:] hi):
    """(FOUND, q̈) with q̈ minimizing ½ q̈ᵀ H q̈ + gᵀ q̈ over q̈ = q̈* + Z u when that minimizer
    meets every inequality lo ≤ [C q̈; q̈] ≤ hi; else (BROKEN, None) when the cost is not
    positive definite on Z or its minimizer is not finite or breaks an inequality (a backend
    decides the level then), (NONFINITE, None) when H or g holds NaN or ±inf, and
    (OVERFLOW, None) when their entries are finite but their squares overflow.

    Z (n × m, orthonormal columns) and qdd (q̈*): what the levels above leave free and their
    solution, both None at the first level (q̈ = u). flat (m × m, or None): curvature added to
    the reduced cost. The inequality rows are those of ``_Inequalities``: C's, then the box
    (on Z, as in ``_Inequalities.reduced``, only the box rows with a finite bound). The
    minimizer is u = −(Zᵀ H Z + flat)⁻¹ Zᵀ (H q̈* + g) (Cholesky); on Z the rows are checked
    reduced, as the numpy form's QP has them: (C Z) u against lo − C q̈*. A NaN value breaks
    its row.
    """
    cdef Py_ssize_t n = H.shape[0], rows = C.shape[0], m, i, j
    cdef bint first = Z is None or qdd is None
    cdef const double[:, :] Zv = _NO_MATRIX
    cdef const double[:] q0 = _NO_VECTOR
    cdef const double[:, :] F = _NO_MATRIX
    cdef int code
    cdef double squares = 0.0
    cdef double[::1] O
    if H.shape[1] != n or g.shape[0] != n or C.shape[1] != n or lo.shape[0] != rows + n \
            or hi.shape[0] != rows + n:
        raise ValueError("minimizer: inconsistent shapes")
    m = n
    if not first:
        Zv = Z
        q0 = qdd
        m = Zv.shape[1]
        if Zv.shape[0] != n or q0.shape[0] != n:
            raise ValueError("minimizer: inconsistent shapes")
    if flat is not None:
        F = flat
        if F.shape[0] != m or F.shape[1] != m:
            raise ValueError("minimizer: inconsistent shapes")
    for i in range(n):
        for j in range(n):
            squares = squares + H[i, j] * H[i, j]
        squares = squares + g[i] * g[i]
    if not isfinite(squares):
        for i in range(n):
            for j in range(n):
                if not isfinite(H[i, j]):
                    return NONFINITE, None
            if not isfinite(g[i]):
                return NONFINITE, None
        return OVERFLOW, None
    if m == 0:
        return BROKEN, None
    cdef double *work = <double *> malloc((m * m + m + n * m + 3 * n) * sizeof(double))
    if work == NULL:
        raise MemoryError()
    try:
        with nogil:
            code = _minimizer(H, g, Zv, q0, F, first, flat is not None, C, lo, hi, m, work)
        if code != 0:
            return BROKEN, None
        out = np.empty(n)
        O = out
        for i in range(n):
            O[i] = work[m * m + m + n * m + 2 * n + i]
        return FOUND, out
    finally:
        free(work)


cdef inline double _min(double a, double b) noexcept nogil:
    """np.minimum's: NaN if either is."""
    if isnan(a) or isnan(b):
        return NAN
    return a if a <= b else b


cdef inline double _max(double a, double b) noexcept nogil:
    """np.maximum's: NaN if either is."""
    if isnan(a) or isnan(b):
        return NAN
    return a if a >= b else b


def widen(const double[:, :] C, const double[:] x, const double[:] lo, const double[:] hi,
          double margin):
    """(lo', hi'): lo and hi widened to hold v = [C x; x] with a margin of
    margin · (1 + |v|), lo' = min(lo, v − dv), hi' = max(hi, v + dv) (new arrays; NaN
    propagates as NumPy's minimum and maximum propagate it)."""
    cdef Py_ssize_t n = x.shape[0], rows = C.shape[0], i, k
    cdef double p, dv
    if C.shape[1] != n or lo.shape[0] != rows + n or hi.shape[0] != rows + n:
        raise ValueError("widen: inconsistent shapes")
    new_lo = np.empty(rows + n)
    new_hi = np.empty(rows + n)
    cdef double[::1] L = new_lo, U = new_hi
    with nogil:
        for i in range(rows + n):
            if i < rows:
                p = 0.0
                for k in range(n):
                    p = p + C[i, k] * x[k]
            else:
                p = x[i - rows]
            dv = margin * (1.0 + fabs(p))
            L[i] = _min(lo[i], p - dv)
            U[i] = _max(hi[i], p + dv)
    return new_lo, new_hi


def takes_all(const double[:, :] A, const double[:, :] Z, object gram, double s2):
    """Whether σ_min(A Z)² > s2: a Cholesky (LAPACK's dpotrf) of (A Z)ᵀ A Z − s2 I succeeds
    (``gram``: (A Z)ᵀ A Z when known, else computed); ``_FreeSpace.takes_all``'s test."""
    cdef Py_ssize_t rows = A.shape[0], n = A.shape[1], m = Z.shape[1], i, j, k
    cdef const double[:, :] G = _NO_MATRIX
    cdef bint known = gram is not None
    cdef double p
    cdef int mi = <int> m, info = 0
    cdef char uplo = b'L'
    if Z.shape[0] != n:
        raise ValueError("takes_all: inconsistent shapes")
    if known:
        G = gram
        if G.shape[0] != m or G.shape[1] != m:
            raise ValueError("takes_all: inconsistent shapes")
    if m == 0:
        return True
    cdef double *W = <double *> malloc((m * m + rows * m) * sizeof(double))
    if W == NULL:
        raise MemoryError()
    cdef double *AZ = W + m * m
    try:
        with nogil:
            if not known:
                for i in range(rows):
                    for j in range(m):
                        p = 0.0
                        for k in range(n):
                            p = p + A[i, k] * Z[k, j]
                        AZ[i * m + j] = p
            for i in range(m):
                for j in range(m):
                    if known:
                        p = G[i, j]
                    else:
                        p = 0.0
                        for k in range(rows):
                            p = p + AZ[k * m + i] * AZ[k * m + j]
                    if i == j:
                        p = p - s2
                    W[i + j * m] = p
            dpotrf(&uplo, &mi, W, &mi, &info)
        return info == 0
    finally:
        free(W)


def split(const double[:, :] A, const double[:, :] Z, double tol):
    """``_FreeSpace.split``'s SVD of A Z (LAPACK's dgesdd): (S, gram, AZ, Z') with S the
    singular values above ``tol`` (the level's own directions), gram = Fᵀ F for F the
    directions A Z leaves flat as rows in the coordinates of Z (m − len(S) of them; None when
    there is none), AZ = A Z and Z' = Z Fᵀ the free directions left (n × 0 when A takes them
    all); None when dgesdd did not converge (the numpy form decides then)."""
    cdef Py_ssize_t rows = A.shape[0], n = A.shape[1], m = Z.shape[1], i, j, k, r
    cdef double[::1] Sv
    cdef double[:, ::1] G, Zw
    cdef int mi = <int> m, ri = <int> rows, mn, lwork, info = 0, ldvt
    cdef double p
    cdef char jobz
    if Z.shape[0] != n:
        raise ValueError("split: inconsistent shapes")
    AZ_out = np.empty((rows, m))
    cdef double[:, ::1] AZ = AZ_out
    mn = <int> (rows if rows < m else m)
    ldvt = ri if ri > 0 else 1
    for i in range(rows):
        for j in range(m):
            p = 0.0
            for k in range(n):
                p = p + A[i, k] * Z[k, j]
            AZ[i, j] = p
    if m == 0 or rows == 0:
        return (np.empty(0), None if rows else np.eye(m), AZ_out,
                np.zeros((n, 0)) if rows else np.array(Z))
    # AZ row-major (rows × m) is (A Z)ᵀ column-major (m × rows) = U S Vᵀ: A Z = V S Uᵀ, so
    # the right singular vectors of A Z are U's columns (m × m)
    cdef double *X = <double *> malloc((m * rows + mn + m * m + rows * rows) * sizeof(double))
    cdef int *iwork = <int *> malloc(8 * mn * sizeof(int))
    cdef double *work = NULL
    if X == NULL or iwork == NULL:
        free(X)
        free(iwork)
        raise MemoryError()
    cdef double *S = X + m * rows
    cdef double *U = S + mn
    cdef double *VT = U + m * m
    # LAPACK's bound for jobz 'A' (4 mn² + 6 mn + max), and for 'N' (3 mn + max(mx, 7 mn))
    lwork = 4 * mn * mn + 7 * mn + (<int> (rows if rows > m else m)) + 7 * mn + 8
    work = <double *> malloc(lwork * sizeof(double))
    if work == NULL:
        free(X)
        free(iwork)
        raise MemoryError()
    try:
        r = -1
        if rows >= m:
            # as many rows as free directions or more: most often A takes them all, which the
            # singular values alone say (no vectors: ~1/3 of the SVD's cost)
            for i in range(rows):
                for j in range(m):
                    X[j + i * m] = AZ[i, j]
            jobz = b'N'
            dgesdd(&jobz, &mi, &ri, X, &mi, S, U, &mi, VT, &ldvt, work, &lwork, iwork, &info)
            if info == 0:
                r = 0
                while r < mn and S[r] > tol:
                    r = r + 1
                if r == m:
                    S_out = np.empty(r)
                    Sv = S_out
                    for i in range(r):
                        Sv[i] = S[i]
                    return S_out, None, AZ_out, np.zeros((n, 0))
        for i in range(rows):
            for j in range(m):
                X[j + i * m] = AZ[i, j]
        jobz = b'A'
        dgesdd(&jobz, &mi, &ri, X, &mi, S, U, &mi, VT, &ldvt, work, &lwork, iwork, &info)
        if info != 0:
            return None
        r = 0
        while r < mn and S[r] > tol:
            r = r + 1
        S_out = np.empty(r)
        gram_out = np.empty((m, m))
        Z_out = np.empty((n, m - r)) if r else np.array(Z)
        Sv, G = S_out, gram_out
        with nogil:
            for i in range(r):
                Sv[i] = S[i]
            for i in range(m):  # Fᵀ F, F = Vt[r:]: the rows of Vt[r:] are U's columns r..
                for j in range(m):
                    p = 0.0
                    for k in range(r, m):
                        p = p + U[i + k * m] * U[j + k * m]
                    G[i, j] = p
        if r:
            Zw = Z_out
            with nogil:
                for i in range(n):
                    for j in range(m - r):
                        p = 0.0
                        for k in range(m):
                            p = p + Z[i, k] * U[k + (r + j) * m]
                        Zw[i, j] = p
        return S_out, gram_out if r < m else None, AZ_out, Z_out
    finally:
        free(X)
        free(iwork)
        free(work)


def inverse_and_trace(const double[:, :] M):
    """(M⁻¹ flattened, trace M): ``hqp._inverse_and_trace``'s (LAPACK's dpotrf and dpotrs on
    the identity, as its dposv); M⁻¹ all NaN when M is not positive definite."""
    cdef Py_ssize_t n = M.shape[0], i, j
    cdef int ni = <int> n, info = 0
    cdef char uplo = b'L'
    cdef double trace = 0.0
    if M.shape[1] != n:
        raise ValueError("inverse_and_trace: M is not square")
    out = np.empty(n * n)
    cdef double[::1] X = out
    cdef double *L = <double *> malloc((n * n + 1) * sizeof(double))
    if L == NULL:
        raise MemoryError()
    try:
        with nogil:
            for i in range(n):
                trace = trace + M[i, i]
                for j in range(n):
                    L[i + j * n] = M[i, j]
                    X[i + j * n] = 1.0 if i == j else 0.0
            dpotrf(&uplo, &ni, L, &ni, &info)
            if info == 0:
                dpotrs(&uplo, &ni, &ni, L, &ni, &X[0], &ni, &info)
            if info != 0:
                for i in range(n * n):
                    X[i] = NAN
        return out, trace
    finally:
        free(L)


def weighted_rows(const double[:, :] J, const double[:] r, const double[:] w,
                  const double[:, :] epsM, const double[:] epsh, object inverse):
    """A level's rows weighted and its cost, ``HQPSolver.solve``'s numpy form in one call:
    (A, e, big, scale, lightest, terms) with A = √W J, e = √W r (J and r themselves when every
    weight is 1), big = max |A| (NaN if A holds one), scale = √max w and lightest = min w (1
    and 1 when every weight is 1), and terms = (Aᵀ A, H = Aᵀ A + ε M, g = ε h − Aᵀ e,
    ⟨M⁻¹, Aᵀ A⟩ (NaN without ``inverse``, M⁻¹ flattened)), or None when A or e is not finite.
    None in all when the entries are finite but their squares overflow (the numpy form's
    sums decide then)."""
    cdef Py_ssize_t rows = J.shape[0], n = J.shape[1], i, j, k
    cdef bint weighted = False, known = inverse is not None
    cdef const double[:] Minv = _NO_VECTOR
    cdef double s, p, big = 0.0, scale = 0.0, lightest = 0.0, squares = 0.0, product = 0.0
    cdef bint nan = False
    if r.shape[0] != rows or w.shape[0] != rows or epsM.shape[0] != n or epsM.shape[1] != n \
            or epsh.shape[0] != n:
        raise ValueError("weighted_rows: inconsistent shapes")
    if known:
        Minv = inverse
        if Minv.shape[0] != n * n:
            raise ValueError("weighted_rows: inconsistent shapes")
    for i in range(rows):
        if w[i] != 1.0:
            weighted = True
            break
    A_out = np.empty((rows, n))
    e_out = np.empty(rows)
    cdef double[:, ::1] A = A_out
    cdef double[::1] e = e_out
    with nogil:
        for i in range(rows):
            s = 1.0
            if weighted:  # (NaN propagates, as in s.max() and w.min())
                s = sqrt(w[i])
                scale = s if i == 0 else _max(scale, s)
                lightest = w[i] if i == 0 else _min(lightest, w[i])
            for j in range(n):
                p = J[i, j] * s if weighted else J[i, j]
                A[i, j] = p
                if isnan(p):
                    nan = True
                elif fabs(p) > big:
                    big = fabs(p)
                squares = squares + p * p
            p = r[i] * s if weighted else r[i]
            e[i] = p
            squares = squares + p * p
    if not weighted:
        scale = lightest = 1.0
    if nan:
        big = NAN
    if not isfinite(squares):
        for i in range(rows):
            for j in range(n):
                if not isfinite(A[i, j]):
                    return A_out, e_out, big, scale, lightest, None
            if not isfinite(e[i]):
                return A_out, e_out, big, scale, lightest, None
        return None  # finite entries whose squares overflow: the numpy form decides
    AtA_out = np.empty((n, n))
    H_out = np.empty((n, n))
    g_out = np.empty(n)
    cdef double[:, ::1] AtA = AtA_out, H = H_out
    cdef double[::1] g = g_out
    with nogil:
        for i in range(n):
            for j in range(i, n):
                p = 0.0
                for k in range(rows):
                    p = p + A[k, i] * A[k, j]
                AtA[i, j] = p
                AtA[j, i] = p
        for i in range(n):
            p = 0.0
            for k in range(rows):
                p = p + A[k, i] * e[k]
            g[i] = epsh[i] - p
            for j in range(n):
                H[i, j] = AtA[i, j] + epsM[i, j]
                if known:
                    product = product + Minv[i * n + j] * AtA[i, j]
    return A_out, e_out, big, scale, lightest, (
        AtA_out, H_out, g_out, product if known else NAN)


cdef inline bint _sum_is_nan(const double[:] a, Py_ssize_t start, Py_ssize_t stop) noexcept nogil:
    cdef double s = 0.0
    cdef Py_ssize_t i
    for i in range(start, stop):
        s = s + a[i]
    return isnan(s)


cdef bint _intersect(double[::1] bound, Py_ssize_t start, object given, Py_ssize_t n,
                     bint upper) except -1:
    """bound[start:start + n] intersected with ``given`` (NumPy's minimum for an upper bound,
    maximum for a lower one; nothing for None); False when ``given`` is not n floats."""
    cdef const double[:] a
    cdef Py_ssize_t j
    if given is None:
        return True
    a = given
    if a.shape[0] != n:
        return False
    for j in range(n):
        bound[start + j] = _min(bound[start + j], a[j]) if upper else _max(bound[start + j], a[j])
    return True


def add_inequalities(object C_before, const double[:] lo0, const double[:] hi0,
                     object robot, const double[:] h, object constraints):
    """``_Inequalities.add``: (C, lo, hi, bad), the rows and stacked bounds with those of
    ``constraints`` (all written on q̈, τ = M q̈ + h: a torque bound is the rows of M with
    the bounds less h) added, and whether a bound holds NaN or a row is not finite (``bad``:
    a part's sum is NaN, or C's is not finite, as ``_Inequalities._check`` decides it).

    C_before (m0 × n), lo0 and hi0 (m0 + n: C's rows', then the box's) are the inequalities so
    far (C_before itself is returned when no rows are added);
    the new rows follow them in the constraints' order, the box bounds are intersected (NaN
    propagating as NumPy's maximum and minimum propagate it). None when a bound or row is not
    a float64 array of its shape (the numpy form broadcasts and converts it then)."""
    cdef const double[:, :] C0 = C_before
    cdef Py_ssize_t n = h.shape[0], m0 = C0.shape[0], rows = 0, i, j, at, k
    cdef double total_C = 0.0
    cdef bint bad
    cdef const double[:, :] block
    cdef const double[:] a
    cdef const double[:] b
    if C0.shape[1] != n or lo0.shape[0] != m0 + n or hi0.shape[0] != m0 + n:
        raise ValueError("add_inequalities: inconsistent shapes")
    for c in constraints:
        if c.C is not None:
            rows += c.C.shape[0]
        if c.tau_lower is not None or c.tau_upper is not None:
            rows += n
    if rows:
        C_out = np.empty((m0 + rows, n))
    else:
        C_out = C_before
    lo_out = np.empty(m0 + rows + n)
    hi_out = np.empty(m0 + rows + n)
    cdef double[::1] L = lo_out, U = hi_out
    cdef double[:, ::1] Cw
    if rows:
        Cw = C_out
        for i in range(m0):
            for j in range(n):
                Cw[i, j] = C0[i, j]
    for i in range(m0):
        L[i], U[i] = lo0[i], hi0[i]
    for j in range(n):  # the box
        L[m0 + rows + j], U[m0 + rows + j] = lo0[m0 + j], hi0[m0 + j]
    at = m0
    try:
        for c in constraints:
            if not (_intersect(L, m0 + rows, c.acc_lower, n, False)
                    and _intersect(U, m0 + rows, c.acc_upper, n, True)):
                return None
            x = c.C
            if x is not None:
                block = x
                a = c.lower
                b = c.upper
                k = block.shape[0]
                if block.shape[1] != n or a.shape[0] != k or b.shape[0] != k:
                    return None
                for i in range(k):
                    for j in range(n):
                        Cw[at + i, j] = block[i, j]
                    L[at + i], U[at + i] = a[i], b[i]
                at += k
            x, y = c.tau_lower, c.tau_upper
            if x is not None or y is not None:
                block = robot.M
                if x is not None:
                    a = x
                    if a.shape[0] != n:
                        return None
                if y is not None:
                    b = y
                    if b.shape[0] != n:
                        return None
                for i in range(n):
                    for j in range(n):
                        Cw[at + i, j] = block[i, j]
                    L[at + i] = (-INFINITY if x is None else a[i]) - h[i]
                    U[at + i] = (INFINITY if y is None else b[i]) - h[i]
                at += n
    except (TypeError, ValueError):  # not float64 vectors of the right length
        return None
    cdef const double[:, :] Cv = C_out
    with nogil:
        for i in range(Cv.shape[0]):
            for j in range(n):
                total_C = total_C + Cv[i, j]
        bad = (_sum_is_nan(L, 0, m0 + rows) or _sum_is_nan(U, 0, m0 + rows)
               or _sum_is_nan(L, m0 + rows, m0 + rows + n)
               or _sum_is_nan(U, m0 + rows, m0 + rows + n) or not isfinite(total_C))
    return C_out, lo_out, hi_out, bad
