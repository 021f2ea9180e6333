"""Point welding (§8.6.2): a tool point coincident with a target point, orientation free."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, LINEAR_OPTIONS, POINT_TARGET
from wbcf.tasks.task import Array, Kinematics, LinearOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack


def _skew(r: Array) -> Array:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class CoincidentPointTask(Task):
    """Bring a tool point onto a target point (point-point coincident constraint, Fig. 8.7 (a)).

    The tool point is ``offset`` o in the frame's coordinates; in the world frame it is
    x = p_f + r with r = R_f o. Three rows, the world-aligned linear velocity of that point,

    .. math::

        J = J_v - [r]_\\times J_\\omega, \\quad
        \\dot J \\dot q = a_v + \\dot\\omega_0 \\times r + \\omega \\times (\\omega \\times r),
        \\quad e = x_d - x

    (J_v, J_ω, a_v, ω̇₀: the frame's world-aligned Jacobian and drift), driven to zero with
    the PD law with velocity saturation. The orientation is left free: a lower level (an
    operator's OrientationTask, a posture) turns the tool about the point. The target may
    be changed every tick (:meth:`set_target`).

    Args:
        frame: the frame carrying the tool point (e.g. "tool/tip").
        target: target point in the world frame [m], shape (3,); None holds the tool point's
            first computed position.
        offset: the tool point in the frame's coordinates [m], shape (3,) (default: origin).
        options: :class:`~wbcf.tasks.task.LinearOptions`: kp [1/s²], kd [1/s] (default 2√kp),
            max_speed [m/s] (speed limits, 8.17), weight, name (default ``"point:<frame>"``).
    """

    options = LinearOptions

    def __init__(
        self,
        frame: str,
        target: npt.ArrayLike | None = None,
        *,
        offset: npt.ArrayLike | None = None,
        **options: Unpack[LinearOptions],
    ) -> None:
        super().__init__(frame, rows=3, **options)
        owner = f"task {self.name!r}"
        self.offset: Array | None = None
        if offset is not None:
            self.offset = checks.finite_vector(f"{owner} offset", offset, 3).copy()
            if not self.offset.any():
                self.offset = None
        self.target: Array | None = None
        if target is not None:
            self.set_target(target)

    def default_name(self) -> str:
        return f"point:{self.frame}"

    def set_target(self, target: npt.ArrayLike) -> None:
        """Target point in the world frame [m]."""
        self.target = checks.finite_vector(f"task {self.name!r} target", target, 3).copy()

    def point(self, robot: Robot) -> Array:
        """The tool point in the world frame [m]."""
        if self._fid is None:
            self.bind(robot)
        assert self._fid is not None
        T = robot.transform(self._fid)
        if self.offset is None:
            return np.array(T.translation)
        return T.translation + T.rotation @ self.offset

    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self.frame_index(robot)
        _, position, rotation = robot.placement_views(fid)
        J6 = robot.jacobian(fid)
        a6 = robot.drift(fid)
        if self.offset is None:
            x, J, drift = position, J6[:3], a6[:3]
        else:
            r = rotation @ self.offset
            x = position + r
            J = J6[:3] - _skew(r) @ J6[3:]
            omega = J6[3:] @ robot.v
            drift = a6[:3] + np.cross(a6[3:], r) + np.cross(omega, np.cross(omega, r))
        if self.target is None:
            self.target = np.array(x)
        return Kinematics(J, drift, self.target - x)


declare(
    "task",
    "coincident_point",
    CoincidentPointTask,
    "bring a tool point onto a target point, orientation left free (point welding)",
    FRAME,
    POINT_TARGET,
    Param("offset", "vector", "length", default=None, size=3, doc="in the frame's axes"),
    *LINEAR_OPTIONS,
    naming="point:{frame}",
)

__all__ = ["CoincidentPointTask"]
