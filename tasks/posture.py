"""Posture: every joint toward a reference configuration (the residual motion, Table 8.1)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy.typing as npt

from wbcf.robot import Robot, as_vector
from wbcf.tasks.joint import JointTask
from wbcf.tasks.task import TaskTerms


class PostureTask(JointTask):
    """Drive all joints to a reference configuration; usually the lowest level.

    Args:
        target: reference configuration q_ref [rad], shape (nq,); None holds the first
            computed configuration.
        kp, kd, v_max, weight, name: as for :class:`~wbcf.tasks.joint.JointTask`.
    """

    def __init__(
        self,
        target: npt.ArrayLike | None = None,
        *,
        kp: float = 10.0,
        kd: float | None = None,
        v_max: float | None = None,
        weight: float | Sequence[float] = 1.0,
        name: str | None = None,
    ) -> None:
        self._initial = target
        super().__init__(["*"], kp=kp, kd=kd, v_max=v_max, weight=1.0, name=name or "posture")
        self._weight_spec = weight

    def bind(self, robot: Robot) -> None:
        self.joints = list(robot.joint_names)
        from wbcf.tasks.task import weights

        self._weights = weights(self._weight_spec, len(self.joints), f"task {self.name!r}")
        super().bind(robot)
        if self._initial is not None and self.target is None:
            self.target = as_vector(self._initial, robot.nq, f"task {self.name!r} target")

    def compute(self, robot: Robot) -> TaskTerms:
        if self._indices is None:
            self.bind(robot)
        return super().compute(robot)


__all__ = ["PostureTask"]
