"""Plane tasks (§8.4): move a tool frame to a plane, or on it, and align its axis with the normal.

A plane is given in the world frame by a point p [m] and a unit normal n. Its in-plane axes
(b₁, b₂) complete n to a right-handed orthonormal basis (b₁ × b₂ = n); the rows of the
tasks below are the world-aligned frame Jacobian projected on those fixed axes, so their
Jacobians and drifts are exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Entry, Finding, Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, KD, KP, LINEAR_OPTIONS, MAX_ANGULAR_SPEED, WEIGHT
from wbcf.tasks.task import AngularOptions, Array, Kinematics, LinearOptions, Task

if TYPE_CHECKING:
    from typing_extensions import Unpack

PlaneMode = Literal["to", "on"]
ToolAxis = Literal["into", "out"]

_MODES: dict[PlaneMode, str] = {
    "to": "move to the plane, then hold",
    "on": "move on the plane to a target",
}
_TOOL_AXES: dict[ToolAxis, str] = {"into": "z → −n", "out": "z → +n"}


def complement_basis(u: Array) -> Array:
    """Rows b₁, b₂ completing the unit vector u to a right-handed basis: b₁ × b₂ = u.

    b₁ is built from the world axis least aligned with u, so the basis is fixed for a given u.
    """
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(u)))] = 1.0
    b1 = np.cross(axis, u)
    b1 /= np.linalg.norm(b1)
    return np.array([b1, np.cross(u, b1)])


class PlaneTask(Task):
    """Move a frame to a plane (8.24-8.26), or on a plane to a target (8.28-8.29).

    The plane is given in the world frame by ``point`` p [m] and unit ``normal`` n; the signed
    distance of the frame origin x is :math:`d = n^T (x - p)` [m].

    ``mode="to"`` (move to a plane, Fig. 8.4 (1)). Step 1: one row, the motion along the
    normal only, :math:`\\Omega_m = R S_n R^T` with :math:`S_n = \\mathrm{diag}(0, 0, 1)`:
    J = nᵀ J_v, error −d, driven to 0 with the PD law with velocity saturation (8.16-8.17);
    the in-plane motion is left to the lower levels. When the frame has reached the plane
    (|d| ≤ ``reach_tolerance`` and its speed ≤ ``reach_speed``) the task latches step 2: it
    holds the point where the frame reached the plane (rows n, b₁, b₂), so that a
    :class:`PlaneAlignmentTask` below it turns the tool about that point (8.27), as in
    Fig. 8.4 (1)(d) — the position does not change during the alignment.

    ``mode="on"`` (move on a plane, Fig. 8.4 (2)): three rows, the distance d held at 0 and
    the in-plane motion (8.29, :math:`S = \\mathrm{diag}(1, 1, 0)`) toward the projection
    :math:`p_d = X_d - n n^T (X_d - p)` of the target X_d; the saturation bounds the in-plane
    speed, so the frame moves along a straight line on the plane and stops at p_d. A
    :class:`PlaneAlignmentTask` in the level below keeps the tool perpendicular (8.30).

    Rows (world-aligned, linear part J_v of the frame Jacobian; a_v its drift):

    .. math::

        J = \\begin{bmatrix} n^T \\\\ b_1^T \\\\ b_2^T \\end{bmatrix} J_v, \\quad
        \\dot J \\dot q = \\begin{bmatrix} n^T \\\\ b_1^T \\\\ b_2^T \\end{bmatrix} a_v, \\quad
        e = \\begin{bmatrix} -d \\\\ b_1^T (x_d - x) \\\\ b_2^T (x_d - x) \\end{bmatrix}

    The plane and the target may be changed every tick (:meth:`set_plane`,
    :meth:`set_target`); their velocity is not fed forward.

    Args:
        frame: the controlled frame (e.g. the tool tip "tool/tip").
        point: a point of the plane in the world frame [m], shape (3,).
        normal: unit normal of the plane in the world frame, shape (3,).
        mode: "to" (move to the plane, then hold) or "on" (move on the plane to a target).
        target: mode "on" only: target X_d in the world frame [m] (need not lie on the
            plane); None holds the projection of the frame's first computed position.
        kp: stiffness [1/s²]; kd: damping [1/s] (default 2√kp).
        max_speed: saturation of the approach speed [m/s] (8.17), applied to the distance
            and to the in-plane motion separately; None for none.
        reach_tolerance: mode "to": distance below which the plane counts as reached [m].
        reach_speed: mode "to": frame speed below which the plane counts as reached [m/s].
        hold_when_reached: mode "to": hold the reached point in step 2 (else keep only the
            distance row).
        weight: weight of every row inside its level.
        name: unique name in a stack (default ``"plane:<frame>"``).
    """

    options = LinearOptions

    def __init__(
        self,
        frame: str,
        point: npt.ArrayLike,
        normal: npt.ArrayLike,
        *,
        mode: PlaneMode = "to",
        target: npt.ArrayLike | None = None,
        reach_tolerance: float = 1e-4,
        reach_speed: float = 5e-3,
        hold_when_reached: bool = True,
        **options: Unpack[LinearOptions],
    ) -> None:
        super().__init__(frame, rows=3, **options)
        owner = f"task {self.name!r}"
        self.mode: PlaneMode = checks.one_of(f"{owner} mode", mode, _MODES)
        if mode == "to" and target is not None:
            raise ConfigurationError(
                f"{owner}: a target is for mode 'on'; mode 'to' drives the distance"
            )
        self.reach_tolerance = checks.positive(f"{owner} reach_tolerance", reach_tolerance, "m")
        self.reach_speed = checks.positive(f"{owner} reach_speed", reach_speed, "m/s")
        self.hold_when_reached = checks.flag(f"{owner} hold_when_reached", hold_when_reached)
        # the distance row and the in-plane rows, each group saturated on its own
        self.laws = ((slice(0, 1), self.gains), (slice(1, None), self.gains))
        self.hold: Array | None = None  # mode "to", step 2: the point where the plane was reached
        self.point = np.zeros(3)
        self.normal = np.array([0.0, 0.0, 1.0])
        self.basis = complement_basis(self.normal)
        self.set_plane(point, normal)
        self.target: Array | None = None
        if target is not None:
            self.set_target(target)

    def default_name(self) -> str:
        return f"plane:{self.frame}"

    # ------------------------------------------------------------------ geometry
    def set_plane(self, point: npt.ArrayLike, normal: npt.ArrayLike) -> None:
        """The plane in the world frame: a point [m] and a unit normal.

        In step 2 of mode "to" the held point is projected onto the new plane.
        """
        self.point = checks.finite_vector(f"task {self.name!r} point", point, 3).copy()
        self.normal = checks.unit_vector(f"task {self.name!r} normal", normal)
        self.basis = complement_basis(self.normal)
        if self.hold is not None:
            self.hold = self.project(self.hold)

    def set_target(self, target: npt.ArrayLike) -> None:
        """Mode "on": target X_d in the world frame [m]; the task goes to its projection."""
        if self.mode != "on":
            raise ConfigurationError(f"task {self.name!r}: set_target is for mode 'on'")
        self.target = checks.finite_vector(f"task {self.name!r} target", target, 3).copy()

    def project(self, x: npt.ArrayLike) -> Array:
        """The projection of a world point [m] onto the plane [m]."""
        x = np.asarray(x, dtype=np.float64)
        return x - self.normal * float(self.normal @ (x - self.point))

    def distance(self, x: npt.ArrayLike) -> float:
        """Signed distance of a world point [m] to the plane along the normal [m]."""
        return float(self.normal @ (np.asarray(x, dtype=np.float64) - self.point))

    @property
    def reached(self) -> bool:
        """Mode "to": whether the plane was reached (step 2); mode "on": always True."""
        return self.mode == "on" or self.hold is not None

    def restart(self) -> None:
        """Mode "to": back to step 1 (approach the plane)."""
        self.hold = None

    # ------------------------------------------------------------------ terms
    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self.frame_index(robot)
        x = robot.transform(fid).translation
        Jv = robot.jacobian(fid)[:3]
        a = robot.drift(fid)[:3]
        d = self.distance(x)
        if self.mode == "to" and self.hold is None:
            speed = float(np.linalg.norm(Jv @ robot.v))
            if abs(d) <= self.reach_tolerance and speed <= self.reach_speed:
                self.hold = self.project(x)  # step 2 from this tick on
        if self.mode == "to" and (self.hold is None or not self.hold_when_reached):
            axes = self.normal[None, :]
            error = np.array([-d])
        else:
            goal = self.hold if self.mode == "to" else self._goal(x)
            assert goal is not None
            axes = np.vstack((self.normal, self.basis))
            error = np.concatenate(([-d], self.basis @ (goal - x)))
        return Kinematics(axes @ Jv, axes @ a, error)

    def _goal(self, x: Array) -> Array:
        if self.target is None:
            self.target = self.project(x)
        return self.project(self.target)

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, mode={self.mode!r}, kp={self.gains.kp:g})"


class PlaneAlignmentTask(Task):
    """Align a tool axis with the normal of a :class:`PlaneTask`'s plane (8.27).

    The frame's z axis z is driven onto a = −n (``tool_axis="into"``: the tool points into
    the plane, as a probe or a gripper approaching it) or a = +n (``"out"``: z ∥ n as printed
    in §8.4.1). The error is the rotation vector of the smallest rotation taking z onto a,
    :math:`\\alpha u` with α the angle between them and :math:`u = z \\times a / \\lVert z
    \\times a \\rVert` ⊥ n, expressed on the plane's axes (b₁, b₂); the rotation about the
    normal is left free. Rows: the world angular velocity on those fixed axes,

    .. math::

        J = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} J_\\omega, \\quad
        \\dot J \\dot q = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} \\dot\\omega_0, \\quad
        e = \\begin{bmatrix} b_1^T \\\\ b_2^T \\end{bmatrix} \\alpha u

    (ė = −J q̇ at e = 0, as for FrameTask). In mode "to" the alignment waits for step 2: until
    the plane is reached the rows only damp the angular velocity (ẍ* = −k_d ω), holding the
    orientation while the frame moves to the plane. Put it in the level below its PlaneTask
    (8.30: the orientation in the null space of the position).

    Args:
        plane: the PlaneTask whose frame and plane are used.
        tool_axis: "into" (z → −n) or "out" (z → +n).
        options: :class:`~wbcf.tasks.task.AngularOptions`: kp [1/s²], kd [1/s] (default 2√kp),
            max_angular_speed [rad/s] (speed limits, 8.17), weight, name (default
            ``"plane_alignment:<frame>"``).
    """

    options = AngularOptions

    def __init__(
        self,
        plane: PlaneTask,
        *,
        tool_axis: ToolAxis = "into",
        **options: Unpack[AngularOptions],
    ) -> None:
        self.plane = checks.instance(
            "PlaneAlignmentTask plane", plane, PlaneTask, "the PlaneTask it aligns to"
        )
        super().__init__(plane.frame, rows=2, **options)
        owner = f"task {self.name!r}"
        self.tool_axis: ToolAxis = checks.one_of(f"{owner} tool_axis", tool_axis, _TOOL_AXES)

    def default_name(self) -> str:
        return f"plane_alignment:{self.plane.frame}"

    @property
    def axis_target(self) -> Array:
        """The direction a the frame's z axis is driven to, in the world frame."""
        return -self.plane.normal if self.tool_axis == "into" else self.plane.normal

    def angle(self, robot: Robot) -> float:
        """Angle between the frame's z axis and its target direction [rad]."""
        z = robot.rotation(self.frame)[:, 2]
        a = self.axis_target
        return math.atan2(float(np.linalg.norm(np.cross(z, a))), float(z @ a))

    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self.frame_index(robot)
        B = self.plane.basis
        z = robot.transform(fid).rotation[:, 2]
        a = self.axis_target
        axis = np.cross(z, a)
        sin, cos = float(np.linalg.norm(axis)), float(z @ a)
        if sin > 1e-12:
            rotation = (math.atan2(sin, cos) / sin) * axis
        else:  # aligned, or opposite: then any axis ⊥ n turns z onto a
            rotation = np.zeros(3) if cos > 0 else math.pi * B[0]
        return Kinematics(B @ robot.jacobian(fid)[3:], B @ robot.drift(fid)[3:], B @ rotation)

    def reference(self, k: Kinematics, velocity: Array) -> Array:
        """The PD law once the plane is reached; until then a damping, ẍ* = −k_d ω."""
        if self.plane.reached:
            return super().reference(k, velocity)
        return -float(self.gains.kd) * velocity  # type: ignore[arg-type]

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, tool_axis={self.tool_axis!r})"


#: A point of a plane or line, in the world frame [m].
POINT = Param("point", "vector", "length", size=3, doc="a point of it, world frame")
_UNIT = "unit vector, world frame"

declare(
    "task",
    "plane",
    PlaneTask,
    "move a frame to a plane then hold the point reached, or on a plane to a target",
    FRAME,
    POINT,
    Param("normal", "direction", size=3, doc=_UNIT),
    Param("mode", "text", default="to", choices=tuple(_MODES), doc="move to it / on it"),
    Param("target", "vector", "length", default=None, size=3, doc="mode 'on': where to go"),
    *LINEAR_OPTIONS,
)


def _planes_above(above: Sequence[Entry]) -> list[str]:
    return [
        name or entry.default_name(params, {})
        for entry, params, name in above
        if entry.target is PlaneTask
    ]


def _plane_above(params: dict[str, Any], above: Sequence[Entry]) -> list[Finding]:
    """A plane_alignment names a plane task above it in its phase."""
    planes = _planes_above(above)
    if params.get("plane") in planes:
        return []
    return [
        (
            "plane",
            f"{params.get('plane')!r} is not a plane task above it in this phase; "
            f"plane tasks: {planes}",
        )
    ]


def _the_plane_task(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The plane task of the phase that a plane_alignment names (built above it)."""
    task = ctx.building.get(kwargs["plane"])
    if not isinstance(task, PlaneTask):
        planes = [n for n, t in ctx.building.items() if isinstance(t, PlaneTask)]
        raise ConfigurationError(
            f"plane_alignment: {kwargs['plane']!r} is not a plane task above it in this phase; "
            f"plane tasks: {planes}"
        )
    return {"plane": task}


declare(
    "task",
    "plane_alignment",
    PlaneAlignmentTask,
    "the frame's z axis onto the plane's normal (into or out of it), turning about its point",
    Param("plane", "text", doc="the name of a plane task above it in the phase"),
    Param("tool_axis", "text", default="into", choices=tuple(_TOOL_AXES)),
    KP,
    KD,
    MAX_ANGULAR_SPEED,
    WEIGHT,
    context=_the_plane_task,
    check=_plane_above,
    naming=lambda params, frames: f"plane_alignment:{frames.get(str(params.get('plane')))}",
)

__all__ = ["POINT", "PlaneAlignmentTask", "PlaneTask", "complement_basis"]
