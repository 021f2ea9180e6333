"""Safety constraints: each hands the solvers locks and inequalities (``ConstraintTerms``)."""

from wbcf.constraints.constraint import Constraint, ConstraintTerms
from wbcf.constraints.joint_limits import JointLimits
from wbcf.constraints.obstacle_avoidance import ObstacleAvoidance
from wbcf.constraints.self_collision import SelfCollisionAvoidance
from wbcf.constraints.singularity import SingularityAvoidance
from wbcf.constraints.torque_limits import TorqueLimits

__all__ = [
    "Constraint",
    "ConstraintTerms",
    "JointLimits",
    "ObstacleAvoidance",
    "SelfCollisionAvoidance",
    "SingularityAvoidance",
    "TorqueLimits",
]
