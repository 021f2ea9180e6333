"""Centre of mass: the robot's CoM to a point of the world frame (balance, a load over a base)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf import checks
from wbcf.graph.schema import declare
from wbcf.tasks.params import LINEAR_OPTIONS, POINT_TARGET
from wbcf.tasks.task import Array, Kinematics, LinearOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from wbcf.robot import Robot


class ComTask(Task):
    """Drive the robot's centre of mass c(q) to a target point of the world frame [m].

    Three rows, the CoM's world position, with pinocchio's CoM Jacobian and the CoM's
    acceleration at q̈ = 0 as the drift:

    .. math::

        J = J_{com}(q), \\quad \\dot J \\dot q = \\ddot c(q, \\dot q, \\ddot q = 0), \\quad
        e = c_d - c

    driven to zero with the PD law with velocity saturation. The CoM's terms are computed in
    a pinocchio data of the task's own (the robot's, which every other task reads, is left as
    ``Robot.update`` made it).

    Args:
        target: the CoM's target in the world frame [m], shape (3,); None holds the CoM's
            first computed position.
        options: kp (stiffness [1/s²]), kd (damping [1/s], default 2√kp), max_speed
            (saturation of the CoM's approach speed [m/s]), weight (scalar or one per row),
            name (default ``"com"``).
    """

    options = LinearOptions

    def __init__(
        self, target: npt.ArrayLike | None = None, **options: Unpack[LinearOptions]
    ) -> None:
        super().__init__(rows=3, **options)
        self.target: Array | None = None
        if target is not None:
            self.set_target(target)
        self._data: pin.Data | None = None
        self._zero: Array | None = None

    def default_name(self) -> str:
        return "com"

    def set_target(self, target: npt.ArrayLike) -> None:
        """The CoM's target in the world frame [m]."""
        self.target = checks.finite_vector(f"task {self.name!r} target", target, 3).copy()

    def bind(self, robot: Robot, dt: float | None = None) -> None:
        super().bind(robot, dt)
        self._data = robot.model.createData()
        self._zero = np.zeros(robot.nv)

    def kinematics(self, robot: Robot) -> Kinematics:
        if self._data is None:
            self.bind(robot)
        model, data = robot.model, self._data
        J = pin.jacobianCenterOfMass(model, data, robot.q)
        pin.centerOfMass(model, data, robot.q, robot.v, self._zero)
        com = data.com[0]
        if self.target is None:
            self.target = np.array(com)
        return Kinematics(np.array(J), np.array(data.acom[0]), self.target - com)


declare(
    "task",
    "com",
    ComTask,
    "the robot's centre of mass to a point",
    POINT_TARGET,
    *LINEAR_OPTIONS,
    naming="com",
)

__all__ = ["ComTask"]
