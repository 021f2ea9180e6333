"""Actuator torque limits."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.constraints.constraint import Array, Constraint, Inequalities, Locks, Potentials
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot

#: The fraction of the limits used (the range task-graph files declare).
SCALE = checks.Range(1e-3, 1.0)
_TAU_MAX = checks.POSITIVE.with_unit("N·m")


class TorqueLimits(Constraint):
    """Keep every joint torque within ±tau_max.

    Stacked QP (:meth:`inequalities`): the rows τ_min − h ≤ M q̈ ≤ τ_max − h. Null-space solver
    (:meth:`locks`) and potential-field composition (:meth:`potentials`): the bounds their
    command is saturated to after it is composed (neither can impose inequalities), and the
    status says so.

    Args:
        tau_max: symmetric torque limits [N·m] (default: the robot's), > 0, a number or one
            per joint; inf for none.
        scale: fraction of the limits to use, in [0.001, 1].
    """

    default_name = "torque_limits"

    def __init__(
        self, *, tau_max: npt.ArrayLike | None = None, scale: float = 1.0, name: str | None = None
    ) -> None:
        super().__init__(name=name)
        self.scale = checks.number(f"{self.name}: scale", scale, SCALE)
        self._given = (
            None
            if tau_max is None
            else checks.vector(
                f"{self.name}: tau_max", tau_max, bounds=_TAU_MAX, allow_inf=True, scalar=True
            )
        )
        self.tau_max: np.ndarray | None = None

    def bind(self, robot: Robot) -> None:
        if self._given is None:
            limit = robot.limits.tau_max
        else:
            limit = checks.broadcast(f"{self.name}: tau_max", self._given, robot.nv)
        self.tau_max = self.scale * np.where(np.isfinite(limit), limit, 1e12)

    def _bounds(self, robot: Robot) -> Array:
        if self.tau_max is None:
            self.bind(robot)
        assert self.tau_max is not None
        return self.tau_max

    def inequalities(self, robot: Robot, dt: float) -> Inequalities:
        tau_max = self._bounds(robot)
        return Inequalities(name=self.name, tau_lower=-tau_max, tau_upper=tau_max)

    def locks(self, robot: Robot, dt: float) -> Locks:
        """No lock: the null-space solver saturates its command to the bounds."""
        tau_max = self._bounds(robot)
        return Locks(name=self.name, tau_lower=-tau_max, tau_upper=tau_max)

    def potentials(self, robot: Robot, dt: float) -> Potentials:
        """No force: the potential-field composition saturates its command to the bounds."""
        tau_max = self._bounds(robot)
        return Potentials(name=self.name, tau_lower=-tau_max, tau_upper=tau_max)


declare(
    "constraint",
    "torque_limits",
    TorqueLimits,
    "actuator torque limits",
    Param("scale", default=1.0, bounds=SCALE),
)

__all__ = ["TorqueLimits"]
