"""Stacked (lexicographic) QP over the joint accelerations, solved level by level."""

from __future__ import annotations

import numpy as np

from wbcf.robot import Robot
from wbcf.solvers.command import (
    Array,
    Command,
    LevelStatus,
    SolveStatus,
    level_residual,
    stack_rows,
    task_errors,
)
from wbcf.solvers.qp import ProxQPBackend, QPProblem, QpsolversBackend, make_backend
from wbcf.stack import LevelTerms, Stack


class HQPSolver:
    """Hierarchical QP: each level is optimal without disturbing the levels above (§8.2, DESIGN).

    Decision variable q̈ (τ = M q̈ + h is affine in it). Level k solves

    .. math::

        \\min_{\\ddot q} \\lVert \\sqrt{W_k}(J_k \\ddot q + \\dot J_k \\dot q - \\ddot x^*_k) \\rVert^2
            + \\epsilon \\lVert \\ddot q + M^{-1} h \\rVert_M^2
        \\quad \\text{s.t.} \\quad J_j \\ddot q = J_j \\ddot q^*_{k-1} \\; (j < k),
        \\quad \\text{every inequality of the levels} \\le k

    where q̈*_{k−1} is the solution of the level above, so each level keeps what the higher ones
    achieved (their optimum, residual included). After the last level, a final QP picks, among
    the accelerations that keep every level, the one of least torque in the inverse-inertia
    metric, :math:`\\lVert \\tau \\rVert_{M^{-1}}^2 = \\lVert \\ddot q + M^{-1}h \\rVert_M^2`.

    Metric. The task-space residual of each level is least squares (rows weighted by √w),
    like the null-space solver's; what the levels leave free is resolved by the least
    **torque in the M⁻¹ metric** over the whole command, where the null-space solver takes the
    least inertia-weighted change level by level. The two coincide when every level is fully
    achieved and no inequality is active (the Gauss-principle solution).

    Inequalities (all written on q̈): acceleration bounds and rows from constraints, and torque
    bounds as τ_min − h ≤ M q̈ ≤ τ_max − h.

    It never raises inside the loop: a level that cannot be solved leaves the command of the
    levels above it (said in ``status.fallback`` and the level's status). If even the first
    level fails, the command holds the robot against gravity within the torque bounds.

    Args:
        backend: QP backend by qpsolvers name ("proxqp" default: persistent and warm-started).
        regularization: ε of the levels' cost (conditioning only; keep it small).
        tolerance: largest constraint violation accepted from a backend.
    """

    name = "hqp"

    def __init__(
        self, backend: str = "proxqp", regularization: float = 1e-10, tolerance: float = 1e-6
    ) -> None:
        make_backend(backend)  # raises SolverNotFound with the installed names
        self.backend = backend
        self.regularization = regularization
        self.tolerance = tolerance
        self._backends: dict[int, ProxQPBackend | QpsolversBackend] = {}
        self.last_problem: QPProblem | None = None

    def _backend(self, key: int) -> ProxQPBackend | QpsolversBackend:
        backend = self._backends.get(key)
        if backend is None:
            backend = self._backends[key] = make_backend(self.backend)
        return backend

    @staticmethod
    def _inequalities(robot: Robot, levels: list[LevelTerms], upto: int) -> tuple[Array, Array, Array, Array, Array]:
        n = robot.nv
        lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
        tau_lo, tau_hi = np.full(n, -np.inf), np.full(n, np.inf)
        rows, lows, highs = [], [], []
        for lt in levels[:upto]:
            for c in lt.constraints:
                if c.acc_lower is not None:
                    lb = np.maximum(lb, c.acc_lower)
                if c.acc_upper is not None:
                    ub = np.minimum(ub, c.acc_upper)
                if c.tau_lower is not None:
                    tau_lo = np.maximum(tau_lo, c.tau_lower)
                if c.tau_upper is not None:
                    tau_hi = np.minimum(tau_hi, c.tau_upper)
                if c.C is not None:
                    assert c.lower is not None and c.upper is not None
                    rows.append(c.C)
                    lows.append(c.lower)
                    highs.append(c.upper)
        if np.isfinite(tau_lo).any() or np.isfinite(tau_hi).any():
            rows.append(robot.M)
            lows.append(tau_lo - robot.h)
            highs.append(tau_hi - robot.h)
        if rows:
            C, l, u = np.vstack(rows), np.concatenate(lows), np.concatenate(highs)
        else:
            C, l, u = np.zeros((0, n)), np.zeros(0), np.zeros(0)
        return C, l, u, lb, ub

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``).

        Args:
            stack: the hierarchy.
            robot: the robot, updated for this tick.
            dt: control period [s] (read by constraints).
        """
        levels = stack.evaluate(robot, dt)
        n = robot.nv
        M, h = robot.M, robot.h
        eps = self.regularization
        kept: list[Array] = []
        qdd: Array | None = None
        statuses: list[LevelStatus] = []
        fallback: int | None = None
        message = "ok"
        last_inequalities = self._inequalities(robot, levels, len(levels))
        for k, lt in enumerate(levels):
            if not lt.tasks:
                continue
            C, l, u, lb, ub = self._inequalities(robot, levels, k + 1)
            J, r, w = stack_rows(lt.tasks)
            s = np.sqrt(w)
            J, r = J * s[:, None], r * s
            A = np.vstack(kept) if kept else np.zeros((0, n))
            b = A @ qdd if qdd is not None and kept else np.zeros(A.shape[0])
            problem = QPProblem(H=J.T @ J + eps * M, g=eps * h - J.T @ r, A=A, b=b, C=C, l=l, u=u, lb=lb, ub=ub)
            x, note = self._solve(k, problem)
            if x is None:
                fallback = k + 1
                message = f"level {k + 1} not solved ({note}); command of the levels above"
                statuses.append(LevelStatus(index=k + 1, solved=False, residual=float("nan"), message=note))
                break
            qdd = x
            kept.append(J)
            statuses.append(LevelStatus(index=k + 1, solved=True, residual=0.0))
        # Final level: least torque in the M⁻¹ metric among the commands keeping every level.
        C, l, u, lb, ub = last_inequalities if fallback is None else self._inequalities(robot, levels, fallback - 1 if fallback > 1 else 0)
        A = np.vstack(kept) if kept else np.zeros((0, n))
        b = A @ qdd if qdd is not None and kept else np.zeros(A.shape[0])
        x, note = self._solve(-1, QPProblem(H=M, g=h, A=A, b=b, C=C, l=l, u=u, lb=lb, ub=ub))
        if x is not None:
            qdd = x
        elif qdd is None:
            qdd = self._hold(robot, levels)
            fallback = fallback or 1
            message = f"no level solved ({note}); holding against gravity"
        tau = M @ qdd + h
        statuses = [
            LevelStatus(s.index, s.solved, level_residual(levels[s.index - 1].tasks, qdd) if s.solved else s.residual, s.message)
            for s in statuses
        ]
        status = SolveStatus(
            ok=fallback is None, levels=tuple(statuses), fallback=fallback, message=message
        )
        return Command(tau=tau, qdd=qdd, status=status, errors=task_errors(levels))

    def _solve(self, key: int, problem: QPProblem) -> tuple[Array | None, str]:
        self.last_problem = problem
        x, note = self._backend(key).solve(problem)
        if x is None:
            return None, note
        if not np.all(np.isfinite(x)):
            return None, f"{self.backend}: non-finite solution"
        violation = problem.violation(x)
        if violation > self.tolerance * (1.0 + float(np.max(np.abs(problem.b), initial=0.0))):
            return None, f"{self.backend}: constraints violated by {violation:.2e}"
        return x, "ok"

    @staticmethod
    def _hold(robot: Robot, levels: list[LevelTerms]) -> Array:
        """q̈ of gravity compensation with joint damping, within the torque bounds."""
        from wbcf.solvers.command import torque_bounds

        tau = robot.h - 10.0 * (robot.M @ robot.v)
        bounds = torque_bounds(levels, robot.nv)
        if bounds is not None:
            tau = np.clip(tau, *bounds)
        return robot.M_inv @ (tau - robot.h)


__all__ = ["HQPSolver"]
