"""Solvers over the task API: null-space projection (WBCF) and the stacked QP."""

from wbcf.solvers.command import Command, LevelStatus, SolveStatus
from wbcf.solvers.hqp import HQPSolver
from wbcf.solvers.nullspace import NullspaceSolver
from wbcf.solvers.potential import PotentialFieldSolver
from wbcf.solvers.qp import available_backends

__all__ = [
    "Command",
    "HQPSolver",
    "LevelStatus",
    "NullspaceSolver",
    "PotentialFieldSolver",
    "SolveStatus",
    "available_backends",
]
