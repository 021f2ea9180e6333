"""Joint-space tasks: drive some joints (or all of them) to target positions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import WbcfError
from wbcf.robot import Robot
from wbcf.tasks.task import Array, JointOptions, Kinematics, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack


class JointTask(Task):
    """Drive the named joints to target positions.

    Task quantity x = q[joints], Jacobian J = S (rows of the identity), no drift; error
    q_d − q [rad or m].

    Args:
        targets: ``{joint name: target}``; a sequence of joint names (targets then held at the
            first computed state, or set later with :meth:`set_target`); or None for every
            joint of the robot, in its order.
        options: :class:`~wbcf.tasks.task.JointOptions`: kp (stiffness [1/s²]), kd (damping
            [1/s], default 2√kp), v_max (saturation of the approach speed, applied to the
            vector of joints [rad/s]), weight (scalar, or one per joint once the joints are
            known), name (default ``"joints:<names>"``).
    """

    options = JointOptions

    def __init__(
        self,
        targets: Mapping[str, float] | Sequence[str] | None,
        **options: Unpack[JointOptions],
    ) -> None:
        self.joints: list[str] | None = None
        self.target: Array | None = None
        if targets is not None:
            self.joints = list(checks.names("JointTask joints", targets))
        super().__init__(rows=None if self.joints is None else len(self.joints), **options)
        if isinstance(targets, Mapping):
            self.target = np.array(
                [checks.number(f"task {self.name!r} target of {j!r}", targets[j]) for j in targets]
            )
        self.target_velocity: Array | None = None
        self._indices: npt.NDArray[np.intp] | None = None
        self._J: Array | None = None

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
        self.set_rows(len(self.joints))
        self._indices = np.array([robot.joint_index(j) for j in self.joints], dtype=np.intp)
        self._all_joints = self._indices.tolist() == list(range(robot.nv))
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

    def kinematics(self, robot: Robot) -> Kinematics:
        if self._indices is None:
            self.bind(robot)
        idx, J = self._indices, self._J
        assert idx is not None and J is not None
        if self._all_joints:  # every joint in the robot's order (a posture): no fancy index
            q, v = robot.q, robot.v.copy()
        else:
            q, v = robot.q[idx], robot.v[idx]
        if self.target is None:
            self.target = q.copy()
        return Kinematics(J, np.zeros(idx.size), self.target - q, v, self.target_velocity)


__all__ = ["JointTask"]
