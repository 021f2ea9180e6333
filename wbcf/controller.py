"""The control loop's entry point: state in, command out."""

from __future__ import annotations

import inspect
from typing import Any

import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError, ParameterTypeError
from wbcf.robot import Robot
from wbcf.solvers import SOLVERS, Solver, solver_class
from wbcf.solvers.command import Command
from wbcf.stack import Stack


def make_solver(name: str, **options: Any) -> Solver:
    """A solver by its registered name (:data:`wbcf.solvers.SOLVERS`: "nullspace", "hqp",
    "potential"); raises SolverNotFound listing them, or a ConfigurationError listing the
    options the solver takes."""
    checks.text("solver name", name)
    cls = solver_class(name)
    accepted = [p for p in inspect.signature(cls).parameters if p != "self"]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ConfigurationError(
            f"solver {name!r} takes no option {unknown}; its options are: "
            + (", ".join(repr(p) for p in accepted) or "none")
        )
    return cls(**options)


class Controller:
    """One robot, one stack, one solver, one control period.

    Args:
        robot: the controller's robot model.
        stack: the priority hierarchy; its frame and joint names are resolved against the
            robot here (an unknown name raises, listing the robot's).
        solver: a solver object (:class:`wbcf.solvers.Solver`), or its registered name
            ("nullspace", "hqp" or "potential").
        dt: control period [s], finite and > 0.
    """

    def __init__(
        self, robot: Robot, stack: Stack, solver: Solver | str = "nullspace", dt: float = 0.002
    ) -> None:
        self.dt = checks.positive("control period dt", dt, "s")
        self.robot = checks.instance("Controller robot", robot, Robot, "a wbcf.Robot")
        self.stack = checks.instance(
            "Controller stack", stack, Stack, "a wbcf.Stack (Stack(level_1, level_2, ...))"
        )
        if isinstance(solver, str):
            self.solver = make_solver(solver)
        elif callable(getattr(solver, "solve", None)):
            self.solver = solver
        else:
            raise ParameterTypeError(
                f"Controller solver must be a solver object (with a solve method) or one of the "
                f"names {list(SOLVERS)}, got {checks.shown(solver)}"
            )
        stack.bind(robot, self.dt)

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


__all__ = ["SOLVERS", "Controller", "Solver", "make_solver"]
