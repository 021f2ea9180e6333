"""The control loop's entry point: state in, command out."""

from __future__ import annotations

from typing import Any

import numpy.typing as npt

from wbcf.errors import ConfigurationError, SolverNotFound
from wbcf.robot import Robot
from wbcf.solvers.command import Command
from wbcf.solvers.hqp import HQPSolver
from wbcf.solvers.nullspace import NullspaceSolver
from wbcf.solvers.potential import PotentialFieldSolver
from wbcf.stack import Stack

Solver = NullspaceSolver | HQPSolver | PotentialFieldSolver

SOLVERS: dict[str, type[NullspaceSolver] | type[HQPSolver] | type[PotentialFieldSolver]] = {
    "nullspace": NullspaceSolver,
    "hqp": HQPSolver,
    "potential": PotentialFieldSolver,
}


def make_solver(name: str, **options: Any) -> Solver:
    """A solver by name ("nullspace", "hqp" or "potential"); raises SolverNotFound listing them."""
    if name not in SOLVERS:
        raise SolverNotFound(name, SOLVERS, where="wbcf solvers")
    return SOLVERS[name](**options)


class Controller:
    """One robot, one stack, one solver, one control period.

    Args:
        robot: the controller's robot model.
        stack: the priority hierarchy.
        solver: a solver object, or its name ("nullspace" or "hqp").
        dt: control period [s].
    """

    def __init__(
        self, robot: Robot, stack: Stack, solver: Solver | str = "nullspace", dt: float = 0.002
    ) -> None:
        if not dt > 0:
            raise ConfigurationError(f"control period dt must be > 0 [s], got {dt}")
        self.robot = robot
        self.stack = stack
        self.solver = make_solver(solver) if isinstance(solver, str) else solver
        self.dt = float(dt)
        stack.bind(robot)

    def step(
        self, q: npt.ArrayLike, v: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> Command:
        """The command for joint positions q [rad], velocities v [rad/s] and, for force
        tasks, the wrist wrench (see :meth:`wbcf.Robot.update`)."""
        self.robot.update(q, v, wrench)
        return self.solver.solve(self.stack, self.robot, self.dt)

    def __repr__(self) -> str:
        return (
            f"Controller({self.robot!r}, solver={self.solver.name!r}, dt={self.dt})\n{self.stack!r}"
        )


__all__ = ["SOLVERS", "Controller", "make_solver"]
