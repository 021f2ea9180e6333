"""Posture: every joint toward a reference configuration (the residual motion, Table 8.1)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy.typing as npt

from wbcf import checks
from wbcf.graph.schema import Param, declare
from wbcf.tasks.joint import JointTask
from wbcf.tasks.params import KP, WEIGHT
from wbcf.tasks.task import JointOptions

if TYPE_CHECKING:
    from typing_extensions import Unpack


class PostureTask(JointTask):
    """Drive all joints to a reference configuration; usually the lowest level.

    Args:
        target: reference configuration q_ref [rad], shape (nq,); None holds the first
            computed configuration.
        options: kp, kd, v_max, weight, name, as for :class:`~wbcf.tasks.joint.JointTask`
            (default kp = 10 [1/s²], name ``"posture"``).
    """

    default_kp = 10.0

    def __init__(
        self, target: npt.ArrayLike | None = None, **options: Unpack[JointOptions]
    ) -> None:
        super().__init__(None, **options)
        if target is not None:
            # its size is checked against the robot at bind
            self.target = checks.finite_vector(f"task {self.name!r} target", target)

    def default_name(self) -> str:
        return "posture"


def _configuration_at_start(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """A file's posture without a target holds the configuration its phase starts in."""
    return {"target": ctx.robot.q.copy()} if kwargs.get("target") is None else {}


declare(
    "task",
    "posture",
    PostureTask,
    "all joints toward a reference configuration",
    Param(
        "target", "vector", "angle", default=None, doc="joint positions (default: at phase start)"
    ),
    replace(KP, default=10.0),
    WEIGHT,
    context=_configuration_at_start,
    naming="posture",
)

__all__ = ["PostureTask"]
