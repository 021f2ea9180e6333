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

    Eigenvalues below ``rcond · λ_max`` are treated as zero (rank-revealing); the kept ones are
    inverted exactly (truncated inverse) and with damping μ = damping · λ_max,
    λ / (λ² + μ²) (damped inverse).
    """
    w, V = np.linalg.eigh(A)
    top = w[-1]
    if not top > 0:
        zero = np.zeros_like(A)
        return zero, zero
    keep = w > rcond * top
    safe = np.where(keep, w, 1.0)
    truncated = np.where(keep, 1.0 / safe, 0.0)
    damped = np.where(keep, w / (w * w + (damping * top) ** 2), 0.0)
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

    Metric. Each level changes the joint acceleration by
    :math:`\\Delta\\ddot q_i = \\arg\\min \\lVert J_{p(i)} \\Delta - e_i \\rVert^2 + \\mu^2
    \\lVert \\Delta \\rVert_M^2`, with :math:`e_i` the level's acceleration error left by the
    levels above: the task-space residual is least squares (rows weighted by √w), and what the
    level leaves free is resolved by the smallest change in the **inertia-weighted** norm
    :math:`\\lVert \\Delta \\rVert_M^2 = \\Delta^T M \\Delta`. Without any task the robot
    accelerates freely (τ = 0, Gauss's principle), so a stack whose levels leave directions
    free should end with a posture level. Where :math:`J_{p(i)}` loses rank (a higher level
    took directions away, or a singularity), eigenvalues of :math:`J_{p(i)} M^{-1} J_{p(i)}^T`
    below ``rcond`` · λ_max are dropped and the rest damped by μ = ``damping`` · λ_max; the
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
            J, r, s = stack_rows(group)
            force = None
            if any(t.force_selection is not None for t in group):
                r, force = self._hybrid(group, s)
            Jp = J if N is None else J @ N
            MJt = M_inv @ Jp.T
            damped, truncated = psd_inverses(Jp @ MJt, self.rcond, self.damping)
            F = damped @ (r - J @ qdd)
            if force is not None:
                F = F + force
            dtau = Jp.T @ F
            tau += dtau
            qdd = qdd + M_inv @ dtau
            projector = MJt @ truncated @ Jp
            N = np.eye(n) - projector if N is None else N - projector
        return tau, qdd

    @staticmethod
    def _hybrid(group: Sequence[TaskTerms], s: Array) -> tuple[Array, Array]:
        """Motion right-hand side √W(Ω_m ẍ* − J̇q̇) and force term (√W)⁻¹ Ω_f f* (8.9)."""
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
        return np.concatenate(motion) * s, np.concatenate(force) / s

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
