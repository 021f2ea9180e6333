"""Distance of a frame's origin to a point: keep a tool at a standoff from a feature."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, LINEAR_OPTIONS
from wbcf.tasks.task import Kinematics, LinearOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack

#: The distance held to the point [m].
DISTANCE = Param("distance", dimension="length", bounds=checks.Range(0.0, 10.0, "m"))
#: Below this distance [m] the direction to the point is the last one seen.
_NEAR = 1e-9


class DistanceTask(Task):
    """Hold a frame's origin x at a distance d* from a point p of the world frame [m].

    One row, the distance ρ = ‖r‖ with r = x − p and its unit u = r / ρ: the frame moves
    freely on the sphere of radius d* about p (a camera or nozzle at a standoff from a
    feature, whatever its bearing). With J_v and a_v the world-aligned linear Jacobian and
    drift of the frame,

    .. math::

        J = u^T J_v, \\quad
        \\dot J \\dot q = u^T a_v + \\frac{\\lVert \\dot r \\rVert^2 - (u^T \\dot r)^2}{\\rho},
        \\quad e = d^* - \\rho

    (ė = −J q̇), driven to zero with the PD law with velocity saturation. At the point itself
    (ρ below 1e-9 m) u is the last direction seen (world z before any).

    Args:
        frame: the controlled frame (e.g. "tool/tip").
        point: the point in the world frame [m], shape (3,).
        distance: the distance d* to hold [m], in [0, 10].
        options: :class:`~wbcf.tasks.task.LinearOptions`: kp [1/s²], kd [1/s] (default 2√kp),
            max_speed [m/s] (speed limits, 8.17), weight, name (default ``"distance:<frame>"``).
    """

    options = LinearOptions

    def __init__(
        self,
        frame: str,
        point: npt.ArrayLike,
        distance: float,
        **options: Unpack[LinearOptions],
    ) -> None:
        super().__init__(frame, rows=1, **options)
        owner = f"task {self.name!r}"
        self.point = checks.finite_vector(f"{owner} point", point, 3).copy()
        self.distance = DISTANCE.check(owner, distance)
        self._u = np.array([0.0, 0.0, 1.0])

    def default_name(self) -> str:
        return f"distance:{self.frame}"

    def set_point(self, point: npt.ArrayLike) -> None:
        """The point in the world frame [m]."""
        self.point = checks.finite_vector(f"task {self.name!r} point", point, 3).copy()

    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self.frame_index(robot)
        r = robot.transform(fid).translation - self.point
        Jv, av = robot.jacobian(fid)[:3], robot.drift(fid)[:3]
        rho = float(np.sqrt(r @ r))
        if rho > _NEAR:
            self._u = r / rho
        u = self._u
        r_dot = Jv @ robot.v
        J = (u @ Jv)[None, :]
        radial = float(u @ r_dot)
        bending = (float(r_dot @ r_dot) - radial * radial) / rho if rho > _NEAR else 0.0
        error = np.array([self.distance - rho])
        drift = np.array([float(u @ av) + bending])
        return Kinematics(J, drift, error, np.array([radial]))

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, distance={self.distance:g})"


declare(
    "task",
    "distance",
    DistanceTask,
    "hold a frame's origin at a distance from a point (on a sphere about it)",
    FRAME,
    Param("point", "vector", "length", size=3, doc="the point, world frame"),
    DISTANCE,
    *LINEAR_OPTIONS,
)

__all__ = ["DistanceTask"]
