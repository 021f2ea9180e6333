"""Line tasks for seam welding (§8.6.2): a tool point on a line, and a constant speed along it.

A line is given in the world frame by a point p [m] and a unit direction u; (b₁, b₂) are
the fixed axes that complete u to a right-handed orthonormal basis. Both tasks project the
world-aligned linear Jacobian J_v of the frame on fixed axes, so their Jacobians and drifts
are exact. Seam welding stacks them (Fig. 8.7 (a)):

    Stack(limits, PointOnLineTask(tip, p, u), LineVelocityTask(tip, p, u, speed=0.04),
          OrientationTask(tip), PostureTask())

the line constraint on top, the motion along the line in its null space, the orientation
free to be jogged below them.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, KD, KP, LINEAR_OPTIONS, WEIGHT
from wbcf.tasks.plane import POINT, complement_basis
from wbcf.tasks.task import Array, Kinematics, LinearOptions, PDOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack

#: The travel speed along a line [m/s].
SPEED = Param("speed", dimension="speed", bounds=checks.LINEAR_SPEED)
#: The end of a seam along its line [m].
LENGTH = Param(
    "length",
    dimension="length",
    default=None,
    bounds=checks.POSITIVE.with_unit("m"),
    doc="stop there",
)
#: The gain of a speed loop [1/s].
SPEED_GAIN = replace(KD, default=20.0, doc="")
#: The stiffness of the approach to a seam's end [1/s²] (default critical, kd²/4).
END_STIFFNESS = replace(KP, default=None, doc="default kd²/4")


class _LineTask(Task):
    """A frame and a line in the world frame (point [m], unit direction)."""

    def __init__(
        self,
        frame: str,
        point: npt.ArrayLike,
        direction: npt.ArrayLike,
        *,
        rows: int,
        **options: Any,
    ) -> None:
        super().__init__(frame, rows=rows, **options)
        self.point = np.zeros(3)
        self.direction = np.array([1.0, 0.0, 0.0])
        self.basis = complement_basis(self.direction)
        self.set_line(point, direction)

    def set_line(self, point: npt.ArrayLike, direction: npt.ArrayLike) -> None:
        """The line in the world frame: a point [m] and a unit direction."""
        self.point = checks.finite_vector(f"task {self.name!r} point", point, 3).copy()
        self.direction = checks.unit_vector(f"task {self.name!r} direction", direction)
        self.basis = complement_basis(self.direction)

    def distance(self, x: npt.ArrayLike) -> float:
        """Distance of a world point [m] to the line [m]."""
        return float(np.linalg.norm(self.basis @ (np.asarray(x, dtype=np.float64) - self.point)))

    def abscissa(self, x: npt.ArrayLike) -> float:
        """Coordinate s = uᵀ(x − p) of a world point along the line [m]."""
        return float(self.direction @ (np.asarray(x, dtype=np.float64) - self.point))

    def _origin(self, robot: Robot) -> tuple[Array, Array, Array]:
        """Frame origin x [m], linear Jacobian J_v and linear drift a_v, world-aligned."""
        fid = self.frame_index(robot)
        position = robot.placement_views(fid)[1]
        return position, robot.jacobian(fid)[:3], robot.drift(fid)[:3]


class PointOnLineTask(_LineTask):
    """Keep a frame's origin on a line (point-line coincident constraint, Fig. 8.7 (a)).

    Two rows, the offset of the origin x from the line on the axes (b₁, b₂) ⊥ u:

    .. math::

        J = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} J_v, \\quad
        \\dot J \\dot q = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} a_v, \\quad
        e = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} (p - x)

    driven to zero with the PD law with velocity saturation; the motion along the line and
    the orientation are left free. The line may be changed every tick (:meth:`set_line`).

    Args:
        frame: the controlled frame (e.g. the welding tip "tool/tip").
        point: a point of the line in the world frame [m], shape (3,).
        direction: unit direction of the line in the world frame, shape (3,).
        options: :class:`~wbcf.tasks.task.LinearOptions`: kp [1/s²], kd [1/s] (default 2√kp),
            max_speed [m/s] (speed limits, 8.17), weight, name (default
            ``"point_on_line:<frame>"``).
    """

    options = LinearOptions

    def __init__(
        self,
        frame: str,
        point: npt.ArrayLike,
        direction: npt.ArrayLike,
        **options: Unpack[LinearOptions],
    ) -> None:
        super().__init__(frame, point, direction, rows=2, **options)

    def default_name(self) -> str:
        return f"point_on_line:{self.frame}"

    def kinematics(self, robot: Robot) -> Kinematics:
        x, Jv, a = self._origin(robot)
        B = self.basis
        # ndarray.dot: B @ · to the bit (the same BLAS call) without the matmul ufunc's
        # dispatch (~1 µs a product)
        return Kinematics(B.dot(Jv), B.dot(a), B.dot(self.point - x))


class LineVelocityTask(_LineTask):
    """Move a frame's origin along a line at a constant speed (seam welding, §8.6.2).

    One row, the velocity along the line, :math:`\\dot s = u^T J_v \\dot q` (J = uᵀ J_v,
    J̇ q̇ = uᵀ a_v). Meant to sit in the null space of a :class:`PointOnLineTask` on the same
    line, which keeps the frame on it.

    With ``length`` None the speed is regulated, :math:`\\ddot s^* = -k_d(\\dot s - v)`, for
    ever; the error is the speed error v − ṡ [m/s]. With ``length`` L the frame goes to
    s = L (s = uᵀ(x − p) [m], p the line's point = the start of the seam) with the PD law whose
    approach speed is saturated to v (8.16-8.17): it cruises at v and stops at the end of the
    seam; the error is L − s [m].

    Args:
        frame: the controlled frame (e.g. the welding tip "tool/tip").
        point: a point of the line in the world frame [m] (the start of the seam).
        direction: unit direction of the line in the world frame (the sense of travel).
        speed: travel speed v along ``direction`` [m/s], > 0.
        length: end of the seam, s = L along the line [m]; None for no end.
        kd: gain of the speed loop [1/s]; kp: stiffness of the approach to the end [1/s²]
            (default kd²/4, critical damping).
        weight: weight inside its level.
        name: unique name in a stack (default ``"line_velocity:<frame>"``).
    """

    options = PDOptions

    def __init__(
        self,
        frame: str,
        point: npt.ArrayLike,
        direction: npt.ArrayLike,
        speed: float,
        *,
        length: float | None = None,
        kd: float = 20.0,
        kp: float | None = None,
        weight: float = 1.0,
        name: str | None = None,
    ) -> None:
        super().__init__(frame, point, direction, rows=1, kd=kd, kp=kp, weight=weight, name=name)
        owner = f"task {self.name!r}"
        self.speed = 0.0
        self.set_speed(speed)
        self.length = LENGTH.check_optional(owner, length)

    def default_name(self) -> str:
        return f"line_velocity:{self.frame}"

    def set_speed(self, speed: float) -> None:
        """Travel speed along the line's direction [m/s], > 0."""
        self.speed = SPEED.check(f"task {self.name!r}", speed)
        self.gains.v_max = self.speed

    def kinematics(self, robot: Robot) -> Kinematics:
        x, Jv, a = self._origin(robot)
        u = self.direction
        J = u.dot(Jv)[None, :]  # u.dot: as u @ (PointOnLineTask.kinematics)
        velocity = J @ robot.v
        if self.length is None:
            error = self.speed - velocity
        else:
            error = np.array([self.length - float(u.dot(x - self.point))])
        return Kinematics(J, np.array([u.dot(a)]), error, velocity)

    def reference(self, k: Kinematics, velocity: Array) -> Array:
        """Without an end the speed loop, s̈* = k_d (v − ṡ); with one the PD law."""
        if self.length is None:
            return float(self.gains.kd) * k.error  # type: ignore[arg-type]
        return super().reference(k, velocity)

    def describe(self) -> str:
        end = "" if self.length is None else f", length={self.length:g}"
        return f"{type(self).__name__}({self.name!r}, speed={self.speed:g}{end})"


_DIRECTION = Param("direction", "direction", size=3, doc="unit vector, world frame")

declare(
    "task",
    "point_on_line",
    PointOnLineTask,
    "keep a frame's origin on a line (a seam)",
    FRAME,
    POINT,
    _DIRECTION,
    *LINEAR_OPTIONS,
)
declare(
    "task",
    "line_velocity",
    LineVelocityTask,
    "move along a line at a constant speed (below a point_on_line on the same line)",
    FRAME,
    replace(POINT, doc="the start of the seam"),
    replace(_DIRECTION, doc="the sense of travel"),
    SPEED,
    LENGTH,
    SPEED_GAIN,
    END_STIFFNESS,
    WEIGHT,
)

__all__ = ["LineVelocityTask", "PointOnLineTask"]
