"""wbcf: prioritized whole-body control of robot manipulators.

Compose tasks and constraints into a :class:`Stack`, pick a solver (null-space projection or a
stacked QP), and close the loop with a :class:`Controller` in MuJoCo (:class:`MujocoPlant`) or
on a real robot.
"""

from wbcf.controller import Controller, make_solver
from wbcf.description import Description, JointLimits
from wbcf.errors import (
    ConfigurationError,
    FrameNotFound,
    JointNotFound,
    ModelNotFound,
    NonFiniteError,
    ShapeError,
    SolverError,
    SolverNotFound,
    WbcfError,
)
from wbcf.robot import Robot
from wbcf.sim import MujocoPlant, PlantState, VideoRecorder
from wbcf.solvers import Command, HQPSolver, NullspaceSolver, PotentialFieldSolver, SolveStatus
from wbcf.stack import Stack

__version__ = "0.1.0"

__all__ = [
    "Command",
    "ConfigurationError",
    "Controller",
    "Description",
    "FrameNotFound",
    "HQPSolver",
    "JointLimits",
    "JointNotFound",
    "ModelNotFound",
    "MujocoPlant",
    "NonFiniteError",
    "NullspaceSolver",
    "PlantState",
    "PotentialFieldSolver",
    "Robot",
    "ShapeError",
    "SolveStatus",
    "SolverError",
    "SolverNotFound",
    "Stack",
    "VideoRecorder",
    "WbcfError",
    "make_solver",
]
