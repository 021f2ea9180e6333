"""wbcf: prioritized whole-body control of robot manipulators.

Compose tasks and constraints into a :class:`Stack`, pick a solver (null-space projection or a
stacked QP), and close the loop with a :class:`Controller` in MuJoCo (:class:`MujocoPlant`,
:func:`run`, or :class:`ClosedLoop` with its :class:`Hook` s) or on a real robot. A
:class:`CollisionModel` gives the collision constraints their geometry.

The errors are imported with the package; every other public name is imported on first use
(PEP 562), so that ``import wbcf`` and ``wbcf --help`` do not pay for pinocchio, MuJoCo,
trimesh and the solvers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbcf._lazy import lazy_attributes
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

if TYPE_CHECKING:
    from wbcf.collision import CollisionModel
    from wbcf.controller import Controller, make_solver
    from wbcf.description import Description, JointLimits
    from wbcf.loop import ClosedLoop, Hook, Log, Tick, run
    from wbcf.robot import Robot
    from wbcf.sim import MujocoPlant, PlantState, VideoRecorder
    from wbcf.solvers import (
        Command,
        HQPSolver,
        NullspaceSolver,
        PotentialFieldSolver,
        SolveStatus,
    )
    from wbcf.stack import Stack

__version__ = "0.1.0"

#: The module each lazily imported public name comes from.
_LAZY = {
    "ClosedLoop": "wbcf.loop",
    "CollisionModel": "wbcf.collision",
    "Controller": "wbcf.controller",
    "Hook": "wbcf.loop",
    "Log": "wbcf.loop",
    "Tick": "wbcf.loop",
    "make_solver": "wbcf.controller",
    "Description": "wbcf.description",
    "JointLimits": "wbcf.description",
    "Robot": "wbcf.robot",
    "MujocoPlant": "wbcf.sim",
    "PlantState": "wbcf.sim",
    "VideoRecorder": "wbcf.sim",
    "Command": "wbcf.solvers",
    "HQPSolver": "wbcf.solvers",
    "NullspaceSolver": "wbcf.solvers",
    "PotentialFieldSolver": "wbcf.solvers",
    "SolveStatus": "wbcf.solvers",
    "Stack": "wbcf.stack",
    "run": "wbcf.loop",
}


__getattr__, __dir__ = lazy_attributes(globals(), _LAZY)


__all__ = [
    "ClosedLoop",
    "CollisionModel",
    "Command",
    "ConfigurationError",
    "Controller",
    "Description",
    "FrameNotFound",
    "HQPSolver",
    "Hook",
    "JointLimits",
    "JointNotFound",
    "Log",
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
    "Tick",
    "VideoRecorder",
    "WbcfError",
    "make_solver",
    "run",
]
