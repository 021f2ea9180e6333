"""Safety constraints: each hands every solver the container of its form (inequalities for the
stacked QP, locks for the null-space solver, potentials for the potential-field composition).

:class:`CollisionModel` (the robot's geoms and the scene's obstacles, python-fcl distances) and
:class:`Obstacle`, what :class:`ObstacleAvoidance` and :class:`SelfCollisionAvoidance` take,
come from :mod:`wbcf.collision`, imported on first use (PEP 562).
"""

from typing import TYPE_CHECKING

from wbcf._lazy import lazy_attributes
from wbcf.constraints.constraint import (
    Constraint,
    ConstraintTerms,
    Inequalities,
    Lock,
    Locks,
    Potentials,
)
from wbcf.constraints.joint_limits import JointLimits
from wbcf.constraints.obstacle_avoidance import ObstacleAvoidance
from wbcf.constraints.self_collision import SelfCollisionAvoidance
from wbcf.constraints.singularity import SingularityAvoidance
from wbcf.constraints.torque_limits import TorqueLimits

if TYPE_CHECKING:
    from wbcf.collision import CollisionModel, Obstacle

__getattr__, __dir__ = lazy_attributes(
    globals(), {"CollisionModel": "wbcf.collision", "Obstacle": "wbcf.collision"}
)

__all__ = [
    "CollisionModel",
    "Constraint",
    "ConstraintTerms",
    "Inequalities",
    "JointLimits",
    "Lock",
    "Locks",
    "Obstacle",
    "ObstacleAvoidance",
    "Potentials",
    "SelfCollisionAvoidance",
    "SingularityAvoidance",
    "TorqueLimits",
]
