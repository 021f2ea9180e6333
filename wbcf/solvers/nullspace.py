"""Dynamically consistent null-space projection: the whole-body control framework (§8.2)."""

from __future__ import annotations

from collections.abc import Sequence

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
    torque_bounds,
)
from wbcf.stack import Stack
from wbcf.tasks.task import TaskTerms


def psd_inverses(A: Array, rcond: float, damping: float) -> tuple[Array, Array]:
    """Damped and truncated inverses of a symmetric positive semi-definite matrix.

    Eigenvalues below ``rcond`` are dropped (rank-revealing); the kept ones are inverted
    exactly (truncated inverse, the Moore-Penrose inverse of the kept part) and as
    λ / (λ² + μ²) with μ = ``damping`` (damped inverse). The caller scales A so that these
    absolute thresholds mean something (see :class:`NullspaceSolver`).
    """
    w, V = np.linalg.eigh(A)
    keep = w > rcond
    if not keep.any():
        zero = np.zeros_like(A)
        return zero, zero
    safe = np.where(keep, w, 1.0)
    truncated = np.where(keep, 1.0 / safe, 0.0)
    damped = np.where(keep, w / (w * w + damping * damping), 0.0)
    return (V * damped) @ V.T, (V * truncated) @ V.T


class NullspaceSolver:
    """Prioritized torque control by dynamically consistent null-space projection (8.4-8.9).

    For levels i = 1..n with :math:`N_{p(1)} = I`:

    .. math::

        J_{p(i)} = J_i N_{p(i)}, \\quad
        \\Lambda_{p(i)} = (J_{p(i)} M^{-1} J_{p(i)}^T)^{-1}, \\quad
        \\bar J_{p(i)} = M^{-1} J_{p(i)}^T \\Lambda_{p(i)}

        F_{p(i)} = \\Omega_f f^*_i + \\Lambda_{p(i)} \\{\\Omega_m \\ddot x^*_i - \\dot J_i \\dot q
                   + J_i M^{-1}(h - \\textstyle\\sum_{j<i} J_{p(j)}^T F_{p(j)})\\}

        N_{p(i+1)} = N_{p(i)} - \\bar J_{p(i)} J_{p(i)}, \\qquad
        \\tau = \\textstyle\\sum_i J_{p(i)}^T F_{p(i)}

    Metric (**inertia-weighted**). Each level changes the joint acceleration by the Δ that
    minimizes its task-space residual :math:`\\lVert J_{p(i)} \\Delta - e_i \\rVert^2_{W D^{-1}}`
    (e_i: the level's acceleration error left by the levels above; W: the rows' weights;
    D = diag(J_i M⁻¹ J_iᵀ): each row also weighted by its effective mass, which makes the
    metric independent of the rows' units), and among those the smallest change in the
    inertia norm :math:`\\lVert \\Delta \\rVert_M^2 = \\Delta^T M \\Delta`. Without any task the robot
    accelerates freely (τ = 0, Gauss's principle), so a stack whose levels leave directions
    free should end with a posture level. Where :math:`J_{p(i)}` loses rank (a higher level
    took directions away, or a singularity), the eigenvalues of the row-scaled
    :math:`J_{p(i)} M^{-1} J_{p(i)}^T` below ``rcond`` · max w are dropped and the rest damped
    by μ = ``damping`` · max w (:func:`psd_inverses`); the
    projector :math:`N_{p(i+1)}` uses the undamped (truncated) inverse, so lower levels never
    act in the directions of higher ones.

    Constraints: their active rows (``ConstraintTerms.locks``) form a level just above the
    tasks of their own level. Unilateral rows are released when the stack without locks would
    move the joint or point away from the limit. Torque bounds cannot be imposed by a
    projection: τ is saturated to them afterwards and ``status.saturated`` says so.

    Args:
        rcond: relative threshold of the rank-revealing inverse.
        damping: relative damping μ / λ_max of the damped inverse.
    """

    name = "nullspace"

    def __init__(self, rcond: float = 1e-10, damping: float = 1e-6) -> None:
        self.rcond = rcond
        self.damping = damping

    def hierarchy(self, robot: Robot, groups: Sequence[Sequence[TaskTerms]]) -> tuple[Array, Array]:
        """τ and q̈ of the projection hierarchy over ordered groups of task terms."""
        M_inv, h = robot.M_inv, robot.h
        n = robot.nv
        tau = np.zeros(n)
        qdd = -(M_inv @ h)  # free acceleration: τ = 0
        N: Array | None = None
        for group in groups:
            J, r, w = stack_rows(group)
            force = None
            if any(t.force_selection is not None for t in group):
                r, force = self._hybrid(group)
            # Row scaling c = √(w / D), D = diag(J M⁻¹ Jᵀ) before projection: the metric of
            # the level's residual, and thresholds that do not depend on the rows' units.
            D = np.sum((J @ M_inv) * J, axis=1)
            c = np.sqrt(w / np.where(D > 0, D, 1.0))
            J = J * c[:, None]
            Jp = J if N is None else J @ N
            MJt = M_inv @ Jp.T
            top = float(np.max(w))
            damped, truncated = psd_inverses(Jp @ MJt, self.rcond * top, self.damping * top)
            F = damped @ (r * c - J @ qdd)
            if force is not None:
                F = F + force / c
            dtau = Jp.T @ F
            tau += dtau
            qdd = qdd + M_inv @ dtau
            projector = MJt @ truncated @ Jp
            N = np.eye(n) - projector if N is None else N - projector
        return tau, qdd

    @staticmethod
    def _hybrid(group: Sequence[TaskTerms]) -> tuple[Array, Array]:
        """Motion right-hand side Ω_m ẍ* − J̇q̇ and force term Ω_f f* of a level (8.9)."""
        motion, force = [], []
        for t in group:
            if t.force_selection is None:
                motion.append(t.acc_ref - t.drift)
                force.append(np.zeros(t.dim))
            else:
                omega_f = t.force_selection
                omega_m = np.eye(t.dim) - omega_f
                motion.append(omega_m @ t.acc_ref - t.drift)
                f_ref = np.zeros(t.dim) if t.force_ref is None else t.force_ref
                force.append(omega_f @ f_ref)
        return np.concatenate(motion), np.concatenate(force)

    @staticmethod
    def _released(lock: TaskTerms, qdd_free: Array) -> TaskTerms | None:
        """Keep the unilateral rows that the lock-free command would push toward their limit."""
        if lock.unilateral is None:
            return lock
        toward = lock.unilateral * (lock.J @ qdd_free + lock.drift)
        moving = lock.unilateral * lock.velocity
        keep = (toward > 0) | (moving > 0)
        if keep.all():
            return lock
        if not keep.any():
            return None
        return TaskTerms(
            name=lock.name,
            J=lock.J[keep],
            drift=lock.drift[keep],
            acc_ref=lock.acc_ref[keep],
            error=lock.error[keep],
            velocity=lock.velocity[keep],
            weight=lock.weight[keep],
            unilateral=lock.unilateral[keep],
        )

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``).

        Args:
            stack: the hierarchy.
            robot: the robot, updated for this tick.
            dt: control period [s] (read by constraints).
        """
        levels = stack.evaluate(robot, dt)
        task_groups = [lt.tasks for lt in levels if lt.tasks]
        locks = [c.locks for lt in levels for c in lt.constraints if c.locks is not None]
        if locks:
            _, qdd_free = self.hierarchy(robot, task_groups)
        groups: list[Sequence[TaskTerms]] = []
        active: list[str] = []
        for lt in levels:
            level_locks = []
            for c in lt.constraints:
                if c.locks is not None:
                    kept = self._released(c.locks, qdd_free)
                    if kept is not None:
                        level_locks.append(kept)
                        active.append(f"{kept.name}[{kept.dim}]")
            if level_locks:
                groups.append(level_locks)
            if lt.tasks:
                groups.append(lt.tasks)
        tau, qdd = self.hierarchy(robot, groups)
        saturated = False
        bounds = torque_bounds(levels, robot.nv)
        if bounds is not None:
            clipped = np.clip(tau, bounds[0], bounds[1])
            if not np.array_equal(clipped, tau):
                saturated = True
                tau = clipped
                qdd = robot.M_inv @ (tau - robot.h)
        statuses = tuple(
            LevelStatus(index=i, solved=True, residual=level_residual(lt.tasks, qdd))
            for i, lt in enumerate(levels, 1)
            if lt.tasks
        )
        status = SolveStatus(
            ok=not saturated,
            levels=statuses,
            saturated=saturated,
            locks=tuple(active),
            message="torque saturated" if saturated else "ok",
        )
        return Command(tau=tau, qdd=qdd, status=status, errors=task_errors(levels))


__all__ = ["NullspaceSolver", "psd_inverses"]
