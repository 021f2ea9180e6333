"""Solvers over the task API: null-space projection (WBCF), the stacked QP, potential fields.

:data:`SOLVERS` is the one registry of solver names (the controller's ``solver="..."``, a task
graph's ``solver:`` field, ``wbcf list``); :func:`solver_class` resolves a name. Importing this
package imports no solver (a task-graph file is validated without the QP backends): each
solver's module is imported when its class is first asked for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Protocol

from wbcf._lazy import lazy_attributes
from wbcf.errors import SolverNotFound

if TYPE_CHECKING:
    from wbcf.robot import Robot
    from wbcf.solvers.command import Command, LevelStatus, SolveStatus
    from wbcf.solvers.hqp import HQPSolver
    from wbcf.solvers.nullspace import NullspaceSolver
    from wbcf.solvers.potential import PotentialFieldSolver
    from wbcf.solvers.qp import available_backends
    from wbcf.stack import Stack


class Solver(Protocol):
    """What the controller asks of a solver: a name and the command of one tick.

    A solver reads the tasks' terms and its own form of the constraints (``stack.evaluate``
    with :class:`~wbcf.constraints.Inequalities`, :class:`~wbcf.constraints.Locks` or
    :class:`~wbcf.constraints.Potentials`) and never raises inside the loop: what it could not
    do is in the command's status.
    """

    name: str

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``), control
        period dt [s]."""
        ...


#: The registry: solver name → (module, class) of the solver it makes.
SOLVERS: dict[str, tuple[str, str]] = {
    "nullspace": ("wbcf.solvers.nullspace", "NullspaceSolver"),
    "hqp": ("wbcf.solvers.hqp", "HQPSolver"),
    "potential": ("wbcf.solvers.potential", "PotentialFieldSolver"),
}


def solver_class(name: str) -> type[Solver]:
    """The class of a registered solver; raises SolverNotFound listing the registered names."""
    if not isinstance(name, str) or name not in SOLVERS:
        raise SolverNotFound(str(name), SOLVERS, where="wbcf solvers")
    module, cls = SOLVERS[name]
    found: type[Solver] = getattr(importlib.import_module(module), cls)
    return found


__getattr__, __dir__ = lazy_attributes(
    globals(),
    {
        "Command": "wbcf.solvers.command",
        "LevelStatus": "wbcf.solvers.command",
        "SolveStatus": "wbcf.solvers.command",
        "HQPSolver": "wbcf.solvers.hqp",
        "NullspaceSolver": "wbcf.solvers.nullspace",
        "PotentialFieldSolver": "wbcf.solvers.potential",
        "available_backends": "wbcf.solvers.qp",
    },
)

__all__ = [
    "SOLVERS",
    "Command",
    "HQPSolver",
    "LevelStatus",
    "NullspaceSolver",
    "PotentialFieldSolver",
    "SolveStatus",
    "Solver",
    "available_backends",
    "solver_class",
]
