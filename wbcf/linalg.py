"""Small dense linear algebra for the control tick, through LAPACK directly.

numpy.linalg wraps every call in checks and error-state handling that cost several µs for a
6×6 matrix; SciPy's thin LAPACK bindings do the same work in a fraction of that. Each function
checks LAPACK's ``info`` and raises :class:`numpy.linalg.LinAlgError` as numpy would.
"""

from __future__ import annotations

import functools
import importlib
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


class _Lapack:
    """Stands for ``scipy.linalg.lapack`` until its first use, then replaces itself with it.

    Importing scipy.linalg costs ~0.3 s, which a command that loads a robot without
    controlling it (``wbcf validate``) need not pay; after the first call the functions below
    find the module itself, so a tick pays nothing for the deferral.
    """

    def __getattr__(self, name: str) -> Any:
        global lapack
        from scipy.linalg import lapack as module

        lapack = module
        return getattr(module, name)


lapack: Any = _Lapack()


@functools.cache
def compiled(name: str) -> Any:
    """The compiled module ``wbcf.<name>`` (a Cython kernel, which ``pip install`` builds:
    ``_hierarchy``, the null-space projection; ``_stacked``, the stacked QP's common path;
    ``_limits``, the joint limits' bounds),
    imported on its first use like SciPy's LAPACK above (each loads it); None in a source
    tree that was not built, where the numpy forms run instead, ~3× slower."""
    try:
        return importlib.import_module(f"wbcf.{name}")
    except ImportError:
        return None


def kernel() -> Any:
    """The null-space kernel (wbcf/_hierarchy.pyx), or None: :func:`compiled`."""
    return compiled("_hierarchy")


def cholesky_lower(A: Array) -> Array:
    """L lower triangular with A = L Lᵀ (A symmetric positive definite)."""
    L, info = lapack.dpotrf(A, lower=1, clean=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"matrix not positive definite (LAPACK dpotrf info={info})")
    return L


def inverse_lower(L: Array) -> Array:
    """L⁻¹ of a lower-triangular, non-singular L."""
    inverse, info = lapack.dtrtri(L, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular triangular matrix (LAPACK dtrtri info={info})")
    return inverse


def whitening(M: Array) -> Array:
    """L⁻ᵀ with M = L Lᵀ (Cholesky), M symmetric positive definite: q̈ = L⁻ᵀ y makes
    ‖q̈‖_M = ‖y‖. The compiled kernel's loops where it is built (a 7×7 in ~1 µs, against ~15
    µs through the two LAPACK calls), LAPACK's dpotrf and dtrtri otherwise.

    Raises:
        numpy.linalg.LinAlgError: M is not positive definite.
    """
    compiled = kernel()
    if compiled is not None:
        return compiled.whitening(M)  # type: ignore[no-any-return]
    return inverse_lower(cholesky_lower(M)).T


def thin_svd(A: Array) -> tuple[Array, Array, Array]:
    """U, S, Vᵀ with A = U diag(S) Vᵀ, S descending (k = min(m, n) columns / rows)."""
    U, S, Vt, info = lapack.dgesdd(A, full_matrices=0)
    if info != 0:  # dgesdd did not converge: numpy's (slower, other algorithm) as a fallback
        return np.linalg.svd(A, full_matrices=False)  # type: ignore[return-value]
    return U, S, Vt


class RowSpace:
    """An orthonormal basis (as rows) of the directions that higher priority levels took.

    The null-space solver keeps one in inertia-whitened coordinates (the stacked QP keeps the
    complement, what is free). :meth:`take` projects a level's rows onto what is still free and
    adds the new directions, so that the basis stays orthonormal to machine precision.
    """

    def __init__(self, n: int) -> None:
        self.basis: Array = np.zeros((0, n))

    @property
    def rank(self) -> int:
        return int(self.basis.shape[0])

    @property
    def full(self) -> bool:
        """Whether no direction is left free."""
        return self.basis.shape[0] == self.basis.shape[1]

    def project(self, A: Array) -> Array:
        """A P: the rows of A restricted to the free directions (P = I − BᵀB)."""
        if not self.basis.shape[0]:
            return A
        return A - A.dot(self.basis.T).dot(self.basis)  # A @ Bᵀ @ B, the same BLAS calls

    def take(self, A: Array, tol: float) -> tuple[Array, Array, Array]:
        """SVD of A P keeping singular values above ``tol``; their directions become taken.

        Returns U, S, Vᵀ of the kept part (possibly empty).
        """
        U, S, Vt = thin_svd(self.project(A))
        keep = S > tol
        if np.count_nonzero(keep) < keep.shape[0]:  # not keep.all(), without a ufunc reduction
            U, S, Vt = U[:, keep], S[keep], Vt[keep]
        if S.shape[0]:
            if self.basis.shape[0]:
                Vt = self._orthogonalized(Vt)
                self.basis = np.concatenate((self.basis, Vt))
            else:
                self.basis = Vt
        return U, S, Vt

    def _orthogonalized(self, Vt: Array) -> Array:
        """The new directions made orthogonal to the basis again, each of unit norm.

        The SVD gives a singular vector of A P to about ε ‖A‖ / σ: one of a near-singular
        level (σ of 1e-7 of ‖A‖) leans into the basis by ~1e-9. Kept as it is, P = I − BᵀB
        stops being a projection by as much, and a level below finds a spurious singular value
        of that size inside the directions taken above, whose step changes what they achieve
        (by up to 1e-2 in random degenerate stacks). One Gram-Schmidt pass against the basis
        (orthonormal to rounding) brings the lean back to rounding; the new rows, orthonormal
        among themselves, move by its square."""
        Vt = Vt - Vt.dot(self.basis.T).dot(self.basis)
        return Vt / np.sqrt((Vt * Vt).sum(axis=1))[:, None]  # type: ignore[no-any-return]


#: A row whose M⁻¹-weighted norm √D is below this fraction of the largest (of its level's rows
#: and of a unit joint row) carries no direction: it is zero up to rounding.
NEGLIGIBLE_ROW = 1e-8


def whitened_rows(
    J: Array, w: Array, whitening: Array, reference: float = 0.0
) -> tuple[Array, Array, Array]:
    """A level's rows in inertia-whitened coordinates, scaled to their metric.

    With L⁻ᵀ = ``whitening`` (M = L Lᵀ, q̈ = L⁻ᵀ y), the rows J̃ = J L⁻ᵀ are scaled by
    c = √(w / D), D = diag(J M⁻¹ Jᵀ) = row norms² of J̃: each row then has norm √w, whatever
    its units, so singular values and thresholds mean the same for every task.

    A row with D ≤ (``NEGLIGIBLE_ROW``)² · max(max D, ``reference``) is zero up to rounding
    (a structurally zero row, such as the radial row of a point that moves on a sphere): it
    has no direction to scale up, so its c is 0 and the row drops out of the level (a
    rank-deficient row, like a zero singular value), instead of turning rounding noise into a
    unit row. ``reference`` is the D of a unit joint row, max diag(M⁻¹), so that a level
    whose every row is negligible is recognized too (SI units: 1 m of a linear row weighs
    like 1 rad).

    Returns (c J̃, c, D).
    """
    Jt = J.dot(whitening)  # J @ L⁻ᵀ, the same BLAS call
    D = (Jt * Jt).sum(axis=1)
    # the smallest and largest D in one sort (cheaper than min and max; a NaN sorts last,
    # where max gives it too, and makes the floor NaN: no row is then dead, as D <= NaN)
    ordered = np.sort(D)
    largest = float(ordered[-1]) if D.shape[0] else 0.0
    floor = NEGLIGIBLE_ROW * NEGLIGIBLE_ROW * max(largest, reference)
    if D.shape[0] and float(ordered[0]) <= floor:  # some row negligible
        c = np.zeros(D.shape[0])
        live = ~(D <= floor)
        c[live] = np.sqrt(w[live] / D[live])
    else:
        c = np.sqrt(w / D)
    Jt *= c[:, None]
    return Jt, c, D


def singular_damping(S: Array, threshold: float, mu_max: float) -> Array:
    """μ² per singular value: 0 above ``threshold``, rising smoothly to ``mu_max``² at σ = 0.

    .. math:: \\mu^2(\\sigma) = \\mu_{max}^2 \\max(0, 1 - (\\sigma / \\epsilon)^2)

    (adaptive damped least squares): well-conditioned directions are inverted exactly, the
    gain σ / (σ² + μ²) of near-singular ones stays bounded.
    """
    ratio = S / threshold
    return mu_max * mu_max * np.maximum(0.0, 1.0 - ratio * ratio)


def damped_inverse(S: Array, threshold: float, mu_max: float) -> Array:
    """σ / (σ² + μ²(σ)) per singular value, μ² from :func:`singular_damping`; S descending
    (as :func:`thin_svd` gives it), not empty.

    When the smallest σ is at or above ``threshold`` every μ² is 0 (σ / threshold ≥ 1), and
    σ / σ² is the same number, bit for bit, without computing them.
    """
    if S[-1] >= threshold:
        return S / (S * S)
    return S / (S * S + singular_damping(S, threshold, mu_max))


__all__ = [
    "NEGLIGIBLE_ROW",
    "RowSpace",
    "cholesky_lower",
    "damped_inverse",
    "inverse_lower",
    "kernel",
    "singular_damping",
    "thin_svd",
    "whitened_rows",
    "whitening",
]
