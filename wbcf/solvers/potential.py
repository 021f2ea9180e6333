"""Potential-field composition (§7.1): the global task plus artificial constraint forces."""

from __future__ import annotations

import numpy as np

from wbcf.constraints.constraint import Potentials
from wbcf.robot import Robot
from wbcf.solvers.command import (
    Command,
    SolveStatus,
    level_statuses,
    task_errors,
    torque_bounds,
)
from wbcf.solvers.nullspace import NullspaceSolver
from wbcf.stack import Stack


class PotentialFieldSolver:
    """τ = τ_t + Σ_i J_iᵀ F_i (7.1-7.2), for comparison with the hierarchy.

    τ_t is the torque of the operational tasks alone — the stack's task levels, composed by
    :class:`NullspaceSolver` among themselves — and every constraint adds its artificial
    potential forces F_i through its Jacobian J_i (its :class:`~wbcf.constraints.Potentials`,
    ``J`` and ``force``; 7.3-7.9), for instance
    :math:`F = K (e^{\\alpha (D - d)} - 1) V - B \\dot x` for a distance d below D (7.8-7.9).
    Nothing gives the constraints priority: the task's torque and the constraints' forces are
    simply added, so a constraint can be overpowered by the task (or stall it) — the point of
    the comparison. Torque bounds saturate τ, as in the null-space solver.
    """

    name = "potential"

    def __init__(self) -> None:
        self._tasks = NullspaceSolver()

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``)."""
        levels = stack.evaluate(robot, dt, Potentials)
        owners = [i for i, lt in enumerate(levels, 1) if lt.tasks]
        tau, _, dropped, reason = self._tasks.project(robot, [levels[i - 1].tasks for i in owners])
        fallback = None if dropped is None else owners[dropped]
        for lt in levels:
            for c in lt.constraints:
                if c.J is not None and c.force is not None:
                    tau = tau + c.J.T @ c.force
        saturated = False
        bounds = torque_bounds(levels, robot.nv)
        if bounds is not None:
            clipped = np.minimum(np.maximum(tau, bounds[0]), bounds[1])
            saturated = bool((clipped != tau).any())
            tau = clipped
        qdd = robot.M_inv @ (tau - robot.h)
        message = "torque saturated" if saturated else "ok"
        if fallback is not None:
            message = f"level {fallback} dropped ({reason}); the rest holds against gravity"
        status = SolveStatus(
            ok=not saturated and fallback is None,
            levels=level_statuses(levels, fallback, reason),
            saturated=saturated,
            fallback=fallback,
            message=message,
        )
        return Command(tau, qdd, status, task_errors(levels), tuple(levels))


__all__ = ["PotentialFieldSolver"]
