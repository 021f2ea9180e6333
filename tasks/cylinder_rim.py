"""Grasping a cylindrical object at its rim (§8.6.1, Fig. 8.6)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Entry, Finding, Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, KD, KP, MAX_ANGULAR_SPEED, MAX_SPEED, WEIGHT
from wbcf.tasks.plane import complement_basis
from wbcf.tasks.task import Array, Kinematics, RimOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack

_AXES = ("x", "y", "z")
#: The rim's radius.
RADIUS = Param("radius", dimension="length", bounds=checks.Range(1e-6, unit="m"))


class CylinderRimTask(Task):
    """Put a gripper frame on the rim of a cylinder, tangential to it (§8.6.1).

    The cylinder is given in the world frame by the centre c of its top face [m], the unit
    axis a (out of the top face: Axis_A) and its radius r [m] > 0. The gripper frame has its
    origin x (Point_B) between the jaws, its axis B₁ (``along_axis``, the fingers) to be
    parallel to the cylinder axis and its axis B₂ (``radial_axis``, the closing direction) in
    the plane Plane_B = span(B₁, B₂), of normal n_B = B₁ × B₂. With w = x − c, the height
    h = aᵀw, the radial distance ρ = ‖w − h a‖, the radial and tangential units
    ρ̂ = (w − h a) / ρ, t̂ = a × ρ̂, and (b₁, b₂) fixed axes ⊥ a (b₁ × b₂ = a), the task's
    rows are the four constraints of §8.6.1 and the residual freedom along the rim:

    ====  ========================================  ===================  ==========
    row   constraint                                quantity → 0         unit
    ====  ========================================  ===================  ==========
    0     line-plane coincident: Axis_A in Plane_B  n_Bᵀ w               m
    1     line-point distance: Point_B at r         ρ − r                m
    2     plane-point distance: Point_B on Plane_A  h                    m
    3-4   orientation: B₁ ∥ a (so B₂ ⊥ a)           b₁ᵀB₁, b₂ᵀB₁         — (sin α)
    5     position along the rim                    φ − φ*               rad
    ====  ========================================  ===================  ==========

    with φ = atan2(b₂ᵀw, b₁ᵀw). Their exact Jacobians and drifts (ω, J_ω, ω̇₀: the frame's
    angular velocity, its Jacobian and drift; ẋ, J_v, a_v: the same for the origin):

    .. math::

        J_0 = n_B^T J_v + (n_B \\times w)^T J_\\omega, \\quad
        \\delta_0 = n_B^T a_v + (n_B \\times w)^T \\dot\\omega_0
                   + 2\\,\\omega^T (n_B \\times \\dot x)
                   + \\omega^T ((\\omega \\times n_B) \\times w)

        J_1 = \\hat\\rho^T J_v, \\quad
        \\delta_1 = \\hat\\rho^T a_v + (\\hat t^T \\dot x)^2 / \\rho, \\qquad
        J_2 = a^T J_v, \\quad \\delta_2 = a^T a_v

        J_{3,4} = (B_1 \\times b_i)^T J_\\omega, \\quad
        \\delta_{3,4} = (B_1 \\times b_i)^T \\dot\\omega_0
                       + \\omega^T ((\\omega \\times B_1) \\times b_i)

        J_5 = \\hat t^T J_v / \\rho, \\quad
        \\delta_5 = \\hat t^T a_v / \\rho - 2 (\\hat\\rho^T \\dot x)(\\hat t^T \\dot x) / \\rho^2

    The rows 0-4 leave one degree of freedom, the path along the rim (Fig. 8.6 (b)). Row 5
    resolves it: with ``rim_angle`` None the target is the rim point closest to the current
    pose, φ* = φ, re-resolved every tick, so the row only damps the motion along the rim
    (ẍ* = −k_d φ̇) and the gripper reaches the rim at the point closest to where it
    started; a given ``rim_angle`` φ* [rad] drives it there. ``resolve_rim=False`` leaves
    the freedom to the lower levels (rows 0-4 only).

    Both senses of B₁ (fingers along ±a) and of B₂ (closing toward or away from the axis)
    satisfy the constraints: the gripper goes to the one nearest its current orientation. The
    orientation rows lose rank when B₁ ⊥ a, and the rim row at ρ = 0 (on the axis): start
    with the fingers within 90° of the axis and away from it.

    The cylinder may be changed every tick (:meth:`set_cylinder`); its velocity is not fed
    forward.

    Args:
        frame: the gripper frame (origin between the jaws).
        center: centre of the cylinder's top face in the world frame [m], shape (3,).
        axis: unit axis of the cylinder in the world frame, out of the top face, shape (3,).
        radius: radius of the rim [m], > 0.
        along_axis: the gripper axis B₁ ("x", "y" or "z") to be parallel to the cylinder axis.
        radial_axis: the gripper axis B₂ to be radial (another of "x", "y", "z").
        rim_angle: target angle φ* along the rim [rad] (from b₁ toward b₂, see
            :meth:`rim_angle_of`), or None for the rim point closest to the current pose.
        resolve_rim: include row 5 (else the freedom along the rim is left to lower levels).
        options: :class:`~wbcf.tasks.task.RimOptions`: kp [1/s²], kd [1/s] (default 2√kp), max_speed
            [m/s], max_angular_speed [rad/s] (speed limits, 8.17), weight, name (default
            ``"cylinder_rim:<frame>"``).
    """

    options = RimOptions

    def __init__(
        self,
        frame: str,
        center: npt.ArrayLike,
        axis: npt.ArrayLike,
        radius: float,
        *,
        along_axis: str = "z",
        radial_axis: str = "x",
        rim_angle: float | None = None,
        resolve_rim: bool = True,
        **options: Unpack[RimOptions],
    ) -> None:
        super().__init__(frame, **options)
        owner = f"task {self.name!r}"
        along_axis = checks.one_of(f"{owner} along_axis", along_axis, _AXES)
        radial_axis = checks.one_of(f"{owner} radial_axis", radial_axis, _AXES)
        if along_axis == radial_axis:
            raise ConfigurationError(
                f"{owner}: along_axis {along_axis!r} and radial_axis {radial_axis!r} must be "
                f"two different axes of {list(_AXES)}"
            )
        self.along_axis, self.radial_axis = along_axis, radial_axis
        self._b1 = _AXES.index(along_axis)
        self._b2 = _AXES.index(radial_axis)
        self._normal = 3 - self._b1 - self._b2  # n_B is ± the third axis
        self.resolve_rim = checks.flag(f"{owner} resolve_rim", resolve_rim)
        self._dim = 6 if self.resolve_rim else 5
        self.set_rows(self._dim)
        # the distances, the axis' two angles and the angle along the rim: three groups
        self.laws = (
            (slice(0, 3), self.linear_gains),
            (slice(3, 5), self.angular_gains),
            (slice(5, None), self.angular_gains),
        )
        self.center = np.zeros(3)
        self.axis = np.array([0.0, 0.0, 1.0])
        self.basis = complement_basis(self.axis)
        self.radius = 1.0
        self.set_cylinder(center, axis, radius)
        self.rim_angle: float | None = None
        if rim_angle is not None:
            self.set_rim_angle(rim_angle)

    def default_name(self) -> str:
        return f"cylinder_rim:{self.frame}"

    # ------------------------------------------------------------------ geometry
    def set_cylinder(self, center: npt.ArrayLike, axis: npt.ArrayLike, radius: float) -> None:
        """The cylinder in the world frame: top-face centre [m], unit axis, radius [m] > 0."""
        owner = f"task {self.name!r}"
        center_ = checks.finite_vector(f"{owner} center", center, 3)
        axis_ = checks.unit_vector(f"{owner} axis", axis)
        radius_ = RADIUS.check(owner, radius)
        self.center, self.axis, self.radius = center_.copy(), axis_, radius_
        self.basis = complement_basis(self.axis)

    def set_rim_angle(self, angle: float | None) -> None:
        """Target angle along the rim [rad], or None for the rim point closest to the pose."""
        self.rim_angle = checks.optional_number(
            f"task {self.name!r} rim_angle", angle, checks.ANY.with_unit("rad")
        )

    def rim_angle_of(self, x: npt.ArrayLike) -> float:
        """Angle φ of a world point [m] about the axis, from b₁ toward b₂ [rad]."""
        w = np.asarray(x, dtype=np.float64) - self.center
        return math.atan2(float(self.basis[1] @ w), float(self.basis[0] @ w))

    def closest_rim_point(self, x: npt.ArrayLike) -> Array:
        """The point of the rim closest to a world point [m] (not on the axis) [m]."""
        w = np.asarray(x, dtype=np.float64) - self.center
        radial = w - self.axis * float(self.axis @ w)
        return self.center + self.radius * radial / np.linalg.norm(radial)

    def constraint_errors(self, robot: Robot) -> dict[str, float]:
        """The four constraints at the robot's state: three distances [m], an angle [rad]."""
        T = robot.transform(self.frame)
        w = T.translation - self.center
        h = float(self.axis @ w)
        R = T.rotation
        sin = float(np.linalg.norm(self.basis @ R[:, self._b1]))
        return {
            "line_plane": abs(float(R[:, self._normal] @ w)),
            "radius": abs(float(np.linalg.norm(w - h * self.axis)) - self.radius),
            "height": abs(h),
            "parallel": math.asin(min(1.0, sin)),
        }

    # ------------------------------------------------------------------ terms
    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self.frame_index(robot)
        T = robot.transform(fid)
        J6 = robot.jacobian(fid)
        a6 = robot.drift(fid)
        Jv, Jw, av, alpha = J6[:3], J6[3:], a6[:3], a6[3:]
        v = robot.v
        xdot, omega = Jv @ v, Jw @ v
        a, B, R = self.axis, self.basis, T.rotation
        w = T.translation - self.center
        h = float(a @ w)
        radial = w - h * a
        rho = float(np.linalg.norm(radial))
        if rho > 1e-9:
            rho_hat = radial / rho
        else:  # on the axis: any radial direction (the rim rows are singular there)
            rho_hat = B[0]
        rho_safe = max(rho, 1e-3 * self.radius)
        t_hat = np.cross(a, rho_hat)
        n_B = R[:, self._normal]
        b1_axis = R[:, self._b1]
        nxw = np.cross(n_B, w)
        tv, rv = float(t_hat @ xdot), float(rho_hat @ xdot)
        J = np.empty((self._dim, robot.nv))
        drift = np.empty(self._dim)
        error = np.empty(self._dim)
        # 0: line-plane coincident
        J[0] = n_B @ Jv + nxw @ Jw
        drift[0] = (
            n_B @ av
            + nxw @ alpha
            + 2.0 * omega @ np.cross(n_B, xdot)
            + omega @ np.cross(np.cross(omega, n_B), w)
        )
        error[0] = -float(n_B @ w)
        # 1: line-point distance
        J[1] = rho_hat @ Jv
        drift[1] = rho_hat @ av + tv * tv / rho_safe
        error[1] = self.radius - rho
        # 2: plane-point distance
        J[2] = a @ Jv
        drift[2] = a @ av
        error[2] = -h
        # 3-4: B₁ parallel to the axis
        wxb = np.cross(omega, b1_axis)
        for k in range(2):
            c = np.cross(b1_axis, B[k])
            J[3 + k] = c @ Jw
            drift[3 + k] = c @ alpha + omega @ np.cross(wxb, B[k])
            error[3 + k] = -float(B[k] @ b1_axis)
        # 5: along the rim
        if self.resolve_rim:
            J[5] = (t_hat @ Jv) / rho_safe
            drift[5] = (t_hat @ av) / rho_safe - 2.0 * rv * tv / (rho_safe * rho_safe)
            if self.rim_angle is None:
                error[5] = 0.0  # the closest rim point: the current angle
            else:
                phi = math.atan2(float(B[1] @ w), float(B[0] @ w))
                error[5] = math.remainder(self.rim_angle - phi, math.tau)
        return Kinematics(J, drift, error)

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, radius={self.radius:g})"


def _two_axes(params: dict[str, Any], above: Sequence[Entry]) -> list[Finding]:
    """The gripper's two axes differ."""
    if params.get("along_axis") == params.get("radial_axis"):
        return [("radial_axis", "along_axis and radial_axis must differ")]
    return []


declare(
    "task",
    "cylinder_rim",
    CylinderRimTask,
    "grasp a cylinder at its rim (§8.6.1)",
    FRAME,
    Param("center", "vector", "length", size=3, doc="centre of the top face"),
    Param("axis", "direction", size=3, doc="out of the top face, unit vector, world frame"),
    RADIUS,
    Param("along_axis", "text", default="z", choices=_AXES),
    Param("radial_axis", "text", default="x", choices=_AXES),
    Param("rim_angle", dimension="angle", default=None, doc="default: the nearest"),
    KP,
    KD,
    MAX_SPEED,
    MAX_ANGULAR_SPEED,
    WEIGHT,
    check=_two_axes,
)

__all__ = ["CylinderRimTask"]
