"""Joint-space tasks: drive some joints to target positions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from wbcf.errors import ConfigurationError
from wbcf.robot import Robot, as_vector
from wbcf.tasks.task import Array, Gains, Task, TaskTerms, pd_reference, weights


class JointTask(Task):
    """Drive the named joints to target positions.

    Task quantity x = q[joints], Jacobian J = S (rows of the identity), no drift; error
    q_d − q [rad or m].

    Args:
        targets: ``{joint name: target}``, or a sequence of joint names (targets then held at
            the first computed state, or set later with :meth:`set_target`).
        kp: stiffness [1/s²]; kd: damping [1/s] (default 2√kp).
        v_max: saturation of the approach speed, applied to the vector of joints [rad/s].
        weight: weight inside its level (scalar or per joint).
        name: unique name in a stack (default ``"joints:<names>"``).
    """

    def __init__(
        self,
        targets: Mapping[str, float] | Sequence[str],
        *,
        kp: float = 100.0,
        kd: float | None = None,
        v_max: float | None = None,
        weight: float | Sequence[float] = 1.0,
        name: str | None = None,
    ) -> None:
        if isinstance(targets, Mapping):
            self.joints = list(targets)
            initial: Array | None = np.array([float(targets[j]) for j in self.joints])
        else:
            self.joints = list(targets)
            initial = None
        if not self.joints:
            raise ConfigurationError("JointTask needs at least one joint")
        self.gains = Gains(kp, kd, v_max)
        super().__init__(name=name, weight=weight)
        self._weights = weights(weight, len(self.joints), f"task {self.name!r}")
        self.target: Array | None = initial
        self.target_velocity: Array | None = None
        self._indices: np.ndarray | None = None
        self._J: Array | None = None

    def default_name(self) -> str:
        return "joints:" + ",".join(self.joints)

    def bind(self, robot: Robot) -> None:
        self._indices = np.array([robot.joint_index(j) for j in self.joints], dtype=int)
        self._J = np.eye(robot.nv)[self._indices]

    def set_target(self, target: npt.ArrayLike) -> None:
        """Target positions of the task's joints, in the order given at construction."""
        self.target = as_vector(target, len(self.joints), f"task {self.name!r} target")

    def set_target_velocity(self, velocity: npt.ArrayLike | None) -> None:
        """Feed-forward joint velocities [rad/s], or None."""
        self.target_velocity = (
            None
            if velocity is None
            else as_vector(velocity, len(self.joints), f"task {self.name!r} velocity")
        )

    def compute(self, robot: Robot) -> TaskTerms:
        if self._indices is None:
            self.bind(robot)
        idx = self._indices
        assert idx is not None and self._J is not None
        q = robot.q[idx]
        if self.target is None:
            self.target = q.copy()
        error = self.target - q
        velocity = robot.v[idx]
        return TaskTerms(
            name=self.name,
            J=self._J,
            drift=np.zeros(idx.size),
            acc_ref=pd_reference(error, velocity, self.gains, self.target_velocity),
            error=error,
            velocity=velocity,
            weight=self._weights,
        )

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, kp={self.gains.kp:g})"


__all__ = ["JointTask"]
