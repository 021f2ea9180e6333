"""QP backends for the stacked QP, chosen by name.

``"proxqp"`` (default) keeps one persistent, warm-started ``proxsuite.proxqp.dense.QP`` per
level and updates it at every call (the stacked QP calls a backend only for a level whose
cost's minimizer does not meet its inequalities); any other name goes through
``qpsolvers.solve_qp`` (daqp, quadprog, osqp, ... when installed). Every backend solves

.. math::

    \\min_x \\tfrac12 x^T H x + g^T x \\quad \\text{s.t.} \\quad A x = b, \\;
    l \\le C x \\le u, \\; l_{box} \\le x \\le u_{box}

and never raises: it returns the solution or None with a message. The equality rows must be
linearly independent (the stacked QP passes an orthonormal basis).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import proxsuite
import qpsolvers
import scipy.sparse

from wbcf.errors import SolverNotFound

Array = npt.NDArray[np.float64]

_BIG = 1e20  # proxsuite's stand-in for an infinite bound

# Reductions through the ufuncs themselves: the same sums and maxima as ndarray.sum and
# ndarray.max, without the methods' Python wrappers (a µs or more each on the small arrays
# of a tick, some thirty of them a tick).


def total(a: Array) -> float:
    """a.sum(), as a float."""
    return float(np.add.reduce(a, axis=None))


def largest(a: Array, initial: float | None = None) -> float:
    """a.max() (``initial`` as ndarray.max's), as a float."""
    if initial is None:
        return float(np.maximum.reduce(a, axis=None))
    return float(np.maximum.reduce(a, axis=None, initial=initial))


_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass
class QPProblem:
    """One QP, kept with its result so that a failure can be investigated.

    ``lb`` and ``ub`` are None when x has no box bounds (as if ±inf).
    """

    H: Array
    g: Array
    A: Array
    b: Array
    C: Array
    l: Array
    u: Array
    lb: Array | None
    ub: Array | None

    def violation(self, x: Array) -> float:
        """Largest violation of the constraints by x."""
        worst = 0.0
        if self.lb is not None and self.ub is not None:
            worst = max(largest(np.maximum(self.lb - x, x - self.ub)), 0.0)
        if self.A.shape[0]:
            worst = max(worst, largest(np.abs(self.A.dot(x) - self.b)))
        if self.C.shape[0]:
            Cx = self.C.dot(x)
            worst = max(worst, largest(np.maximum(self.l - Cx, Cx - self.u)))
        return worst

    def relative_violation(self, x: Array) -> float:
        """Largest violation of a constraint by x, each relative to 1 + |its row's value|."""
        worst = 0.0
        if self.lb is not None and self.ub is not None:
            over = np.maximum(self.lb - x, x - self.ub) / (1.0 + np.abs(x))
            worst = largest(over, initial=0.0)
        if self.A.shape[0]:
            Ax = self.A.dot(x)
            worst = max(worst, largest(np.abs(Ax - self.b) / (1.0 + np.abs(self.b))))
        if self.C.shape[0]:
            Cx = self.C.dot(x)
            over = np.maximum(self.l - Cx, Cx - self.u) / (1.0 + np.abs(Cx))
            worst = max(worst, largest(over))
        return max(worst, 0.0)

    def box(self) -> tuple[Array, Array]:
        """(lb, ub) clipped to ±1e20 (proxsuite's and qpsolvers' infinite bound), also when
        there are none."""
        if self.lb is None or self.ub is None:
            n = self.H.shape[0]
            return np.full(n, -_BIG), np.full(n, _BIG)
        return np.maximum(self.lb, -_BIG), np.minimum(self.ub, _BIG)


def available_backends() -> list[str]:
    """Installed QP backends, by qpsolvers name."""
    return sorted(qpsolvers.available_solvers)


class ProxQPBackend:
    """Persistent, warm-started dense proxsuite QP.

    The QP is updated and solved from the previous result every tick; it is set up anew when
    the dimensions change, or once when a warm-started solve fails (a jump in the state can
    leave the previous iterate and penalties far from the new problem).
    """

    name = "proxqp"

    def __init__(
        self,
        eps_abs: float = 1e-7,
        eps_rel: float = 1e-10,
        max_iter: int = 500,
        approximate_dual: float = 1e-5,
    ) -> None:
        self.eps_abs = eps_abs
        self.eps_rel = eps_rel
        self.approximate_dual = approximate_dual
        self.max_iter = max_iter
        self._qp: proxsuite.proxqp.dense.QP | None = None
        self._dims: tuple[int, int, int, bool] = (-1, -1, -1, False)

    def solve(self, p: QPProblem) -> tuple[Array | None, str]:
        n, n_eq, n_in = p.H.shape[0], p.A.shape[0], p.C.shape[0]
        # proxsuite wants None, not a 0-row array, for an empty block
        A, b = (p.A, p.b) if n_eq else (None, None)
        C, l, u = (
            (p.C, np.maximum(p.l, -_BIG), np.minimum(p.u, _BIG)) if n_in else (None, None, None)
        )
        dims = (n, n_eq, n_in, p.lb is None)
        solved = _SOLVED
        if self._qp is not None and self._dims == dims:
            # without box bounds, the QP keeps the ±1e20 it was set up with
            lb, ub = (None, None) if p.lb is None else p.box()
            self._qp.update(p.H, p.g, A, b, C, l, u, lb, ub, update_preconditioner=False)
            self._qp.solve()
            if self._qp.results.info.status == solved:
                return self._qp.results.x.copy(), "ok"
        # first call, new dimensions, or a warm start that failed: solve from scratch
        self._qp = self._setup(n, n_eq, n_in, (p.H, p.g, A, b, C, l, u, *p.box()))
        self._dims = dims
        info = self._qp.results.info
        if info.status == solved:
            return self._qp.results.x.copy(), "ok"
        # Ill-conditioned levels can stall just above a tight dual tolerance: accept a result
        # that is primal-feasible and near-optimal, and say so.
        if (
            info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED
            and info.pri_res <= 10 * self.eps_abs
            and info.dua_res <= self.approximate_dual * (1.0 + float(np.linalg.norm(p.g)))
        ):
            return self._qp.results.x.copy(), f"ok (approximate: dual residual {info.dua_res:.1e})"
        return None, f"proxqp: {info.status.name}"

    def _setup(self, n: int, n_eq: int, n_in: int, args: tuple) -> proxsuite.proxqp.dense.QP:
        qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in, True)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = self.eps_rel
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        qp.init(*args)
        qp.solve()
        # warm start only once there is a previous result (proxsuite crashes otherwise)
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return qp


#: Options that make a backend accurate enough for strict priorities (others: its defaults).
BACKEND_OPTIONS: dict[str, dict[str, Any]] = {
    "osqp": {
        "eps_abs": 1e-8,
        "eps_rel": 1e-8,
        "max_iter": 100_000,
        "polishing": True,
        "verbose": False,
    },
}


class QpsolversBackend:
    """Any qpsolvers backend (one-shot: the solver is set up at every call)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.options = dict(BACKEND_OPTIONS.get(name, {}))
        self.sparse = name in qpsolvers.sparse_solvers and name not in qpsolvers.dense_solvers

    def solve(self, p: QPProblem) -> tuple[Array | None, str]:
        finite_u, finite_l = np.isfinite(p.u), np.isfinite(p.l)
        G = np.vstack((p.C[finite_u], -p.C[finite_l]))
        h = np.concatenate((p.u[finite_u], -p.l[finite_l]))
        A, b = p.A, p.b
        matrix = scipy.sparse.csc_matrix if self.sparse else np.asarray
        try:
            with warnings.catch_warnings():
                # osqp's notice about its future raise_error default, from inside qpsolvers
                warnings.filterwarnings(
                    "ignore", "The default value of raise_error", PendingDeprecationWarning
                )
                # its exit status, which the None it returns already reports
                warnings.filterwarnings("ignore", "OSQP exited with status", UserWarning)
                x = self._solve_qp(p, matrix, G, h, A, b)
        except Exception as exc:  # a backend's own failure is reported, never raised
            return None, f"{self.name}: {type(exc).__name__}: {exc}"
        if x is None:
            return None, f"{self.name}: no solution"
        return np.asarray(x, dtype=np.float64), "ok"

    def _solve_qp(
        self, p: QPProblem, matrix: Any, G: Array, h: Array, A: Array, b: Array
    ) -> Array | None:
        lb, ub = p.box()
        return qpsolvers.solve_qp(
            matrix(p.H),
            p.g,
            matrix(G) if G.shape[0] else None,
            h if h.shape[0] else None,
            matrix(A) if A.shape[0] else None,
            b if b.shape[0] else None,
            lb=lb,
            ub=ub,
            solver=self.name,
            **self.options,
        )


def make_backend(name: str) -> ProxQPBackend | QpsolversBackend:
    """A backend by name; raises SolverNotFound listing the installed ones."""
    installed = available_backends()
    if name not in installed:
        raise SolverNotFound(name, installed, where="installed QP backends")
    return ProxQPBackend() if name == "proxqp" else QpsolversBackend(name)


__all__ = ["ProxQPBackend", "QPProblem", "QpsolversBackend", "available_backends", "make_backend"]
