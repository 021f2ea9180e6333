"""Joint-space tasks: drive some joints (or all of them) to target positions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import WbcfError
from wbcf.robot import Robot
from wbcf.tasks.task import Array, Gains, Task, TaskTerms, pd_reference, weights

_JOINT_SPEED = checks.POSITIVE.with_unit("rad/s")


class JointTask(Task):
    """Drive the named joints to target positions.

    Task quantity x = q[joints], Jacobian J = S (rows of the identity), no drift; error
    q_d − q [rad or m].

    Args:
        targets: ``{joint name: target}``; a sequence of joint names (targets then held at the
            first computed state, or set later with :meth:`set_target`); or None for every
            joint of the robot, in its order.
        kp: stiffness [1/s²]; kd: damping [1/s] (default 2√kp).
        v_max: saturation of the approach speed, applied to the vector of joints [rad/s].
        weight: weight inside its level (scalar, or one per joint once the joints are known).
        name: unique name in a stack (default ``"joints:<names>"``).
    """

    def __init__(
        self,
        targets: Mapping[str, float] | Sequence[str] | None,
        *,
        kp: float = 100.0,
        kd: float | None = None,
        v_max: float | None = None,
        weight: float | Sequence[float] = 1.0,
        name: str | None = None,
    ) -> None:
        self.joints: list[str] | None = None
        self.target: Array | None = None
        if targets is not None:
            self.joints = list(checks.names("JointTask joints", targets))
        super().__init__(name=name, weight=weight)
        owner = f"task {self.name!r}"
        if isinstance(targets, Mapping):
            self.target = np.array(
                [checks.number(f"{owner} target of {j!r}", targets[j]) for j in targets]
            )
        self.gains = Gains.checked(
            owner, kp, kd, v_max, names=("kp", "kd", "v_max"), speed=_JOINT_SPEED
        )
        self.target_velocity: Array | None = None
        self._indices: npt.NDArray[np.intp] | None = None
        self._J: Array | None = None
        if self.joints is not None:
            self._weights = weights(weight, len(self.joints), owner)
        else:  # the joints are known at bind: check the weights' values now
            checks.vector(f"{owner} weights", weight, bounds=checks.WEIGHT, scalar=True)

    def default_name(self) -> str:
        return "joints:" + (",".join(self.joints) if self.joints is not None else "all")

    @property
    def size(self) -> int:
        """Number of controlled joints (known once bound when all joints are meant)."""
        if self.joints is None:
            raise WbcfError(f"task {self.name!r} controls every joint: bind it to a robot first")
        return len(self.joints)

    def bind(self, robot: Robot, dt: float | None = None) -> None:
        super().bind(robot, dt)
        if self.joints is None:
            self.joints = list(robot.joint_names)
        self._weights = weights(self.weight, len(self.joints), f"task {self.name!r}")
        self._indices = np.array([robot.joint_index(j) for j in self.joints], dtype=np.intp)
        self._J = np.eye(robot.nv)[self._indices]
        if self.target is not None:
            self.set_target(self.target)  # checks a target given before the joints were known

    def set_target(self, target: npt.ArrayLike) -> None:
        """Target positions of the task's joints [rad or m], in the task's joint order."""
        self.target = checks.finite_vector(f"task {self.name!r} target", target, self.size)

    def set_target_velocity(self, velocity: npt.ArrayLike | None) -> None:
        """Feed-forward joint velocities [rad/s], or None."""
        self.target_velocity = (
            None
            if velocity is None
            else checks.finite_vector(f"task {self.name!r} velocity", velocity, self.size)
        )

    def compute(self, robot: Robot) -> TaskTerms:
        if self._indices is None:
            self.bind(robot)
        idx, J, w = self._indices, self._J, self._weights
        assert idx is not None and J is not None
        q = robot.q[idx]
        if self.target is None:
            self.target = q.copy()
        error = self.target - q
        velocity = robot.v[idx]
        return TaskTerms(
            name=self.name,
            J=J,
            drift=np.zeros(idx.size),
            acc_ref=pd_reference(error, velocity, self.gains, self.target_velocity),
            error=error,
            velocity=velocity,
            weight=w,
        )

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, kp={self.gains.kp:g})"


__all__ = ["JointTask"]
