"""Safety constraints: each hands every solver the container of its form (inequalities for the
stacked QP, locks for the null-space solver, potentials for the potential-field composition)."""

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

__all__ = [
    "Constraint",
    "ConstraintTerms",
    "Inequalities",
    "JointLimits",
    "Lock",
    "Locks",
    "ObstacleAvoidance",
    "Potentials",
    "SelfCollisionAvoidance",
    "SingularityAvoidance",
    "TorqueLimits",
]
