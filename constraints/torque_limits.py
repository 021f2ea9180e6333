"""Actuator torque limits."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from wbcf.constraints.constraint import Constraint, ConstraintTerms, Form
from wbcf.errors import ConfigurationError
from wbcf.robot import Robot, as_vector


class TorqueLimits(Constraint):
    """Keep every joint torque within ±tau_max.

    Stacked QP: the rows τ_min − h ≤ M q̈ ≤ τ_max − h. Null-space solver: τ is saturated to the
    limits after the hierarchy is solved (the projection cannot impose inequalities), and the
    status says so.

    Args:
        tau_max: symmetric torque limits [N·m] (default: the robot's).
        scale: fraction of the limits to use, in (0, 1].
    """

    def __init__(
        self, *, tau_max: npt.ArrayLike | None = None, scale: float = 1.0, name: str | None = None
    ) -> None:
        super().__init__(name=name or "torque_limits")
        if not 0 < scale <= 1:
            raise ConfigurationError(f"{self.name}: scale must be in (0, 1], got {scale}")
        self._given = tau_max
        self.scale = scale
        self.tau_max: np.ndarray | None = None

    def bind(self, robot: Robot) -> None:
        limit = robot.limits.tau_max if self._given is None else self._given
        limit = np.broadcast_to(np.asarray(limit, dtype=np.float64), (robot.nv,)).copy()
        if np.any(limit <= 0):
            raise ConfigurationError(f"{self.name}: tau_max must be > 0")
        self.tau_max = self.scale * as_vector(
            np.where(np.isfinite(limit), limit, 1e12), robot.nv, "tau_max"
        )

    def compute(self, robot: Robot, dt: float, form: Form = "inequalities") -> ConstraintTerms:
        if self.tau_max is None:
            self.bind(robot)
        assert self.tau_max is not None
        return ConstraintTerms(name=self.name, tau_lower=-self.tau_max, tau_upper=self.tau_max)


__all__ = ["TorqueLimits"]
