"""Hybrid force/motion: regulate the contact force along some axes, the pose along the others."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.frame import AXES, LINEAR_AXES, TARGET, FrameTask
from wbcf.tasks.params import FRAME, KD, KP, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, PATH, WEIGHT
from wbcf.tasks.task import Array, FrameOptions, Gains, Task, TaskTerms

if TYPE_CHECKING:
    import pinocchio as pin
    from typing_extensions import Unpack
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")

_ANGULAR_STIFFNESS = checks.Range(0.0, 1e6, "1/s²")
KP_ANGULAR = Param(
    "kp_angular",
    dimension="stiffness",
    default=None,
    bounds=_ANGULAR_STIFFNESS,
    doc="stiffness of the orientation axes (default kp)",
)
KD_ANGULAR = Param(
    "kd_angular",
    dimension="rate",
    default=None,
    bounds=checks.DAMPING,
    doc="their damping (default critical)",
)
KP_FORCE = Param("kp_force", default=0.5, bounds=checks.Range(0.0, 100.0))
KI_FORCE = Param("ki_force", dimension="rate", default=20.0, bounds=checks.RATE)
FORCE_DAMPING = Param("force_damping", dimension="rate", default=60.0, bounds=checks.RATE)
INTEGRAL_LIMIT = Param(
    "integral_limit",
    dimension="force",
    default=20.0,
    bounds=checks.Range(0.0, 1e3, "N"),
    doc="anti-windup bound of the force integral",
)


def _clip(x: float, lower: float, upper: float) -> float:
    """``np.minimum(np.maximum(x, lower), upper)`` of one float, to the bit: a NaN stays NaN,
    a bound equal to x is the answer (numpy's choice, which tells -0.0 from 0.0)."""
    if not x > lower and x == x:
        x = lower
    if not x < upper and x == x:
        x = upper
    return x


class ContactForceTask(FrameTask):
    """Hybrid force/motion control of a contact frame in a task frame (8.9, 8.31-8.34).

    The rows are the frame's 6 axes expressed in the task frame (rotation ``task_rotation``,
    task axes to world). The axes in ``force_axes`` are force controlled, the others follow
    the pose target: with :math:`\\Omega_f` the selection of the force axes and
    :math:`\\Omega_m = I - \\Omega_f`, the solvers apply

    .. math::

        F = \\Omega_f f^* + \\Lambda \\{\\Omega_m \\ddot x^* - \\dot J \\dot q + \\dots\\}, \\qquad
        f^* = F_{des} + k_p e + k_i \\int e \\, dt, \\quad e = F_{des} - F

    (8.34 is the P case), F being the force the robot applies to the environment along the
    force axes, measured by the wrist sensor (``robot.wrench``, the environment's push on the
    tool: F = −R_taskᵀ R_sensor f_sensor). Along the force axes the motion reference is a pure
    damping, ẍ* = −``force_damping`` ẋ, so the tool approaches a surface at bounded speed
    and does not bounce off it.

    Args:
        frame: the contact frame (e.g. the tool tip "tool/tip").
        target: pose target of the frame in the world frame (for the motion axes); None holds
            the first computed pose.
        task_rotation: rotation matrix of the task frame (its axes to world), e.g. a surface
            frame whose z is the surface normal.
        force_axes: force-controlled axes among ("x", "y", "z") of the task frame.
        force: desired force the robot applies on the environment along ``force_axes``,
            in task-frame coordinates [N].
        axes: the controlled axes of the task frame (default all six); leaving out rx and ry
            lets a flat tool face align with the surface it presses on.
        kp_force: proportional gain on the force error [-]; ki_force: integral gain [1/s].
        force_damping: damping of the velocity along the force axes [1/s].
        integral_limit: bound on the integral term k_i ∫e [N] (anti-windup).
        contact_threshold: the integral runs only while the measured force along an axis
            exceeds this [N] (no wind-up while approaching a surface).
        dt: control period, for the integral [s]; None (the default) takes the controller's
            when its stack is bound (a dt given must be the controller's).
        options: kp, kd, max_linear_speed, max_angular_speed, weight, name, as for FrameTask.
        kp_angular: stiffness of the orientation axes [1/s²] (None: ``kp``); kd_angular: their
            damping [1/s] (None: ``kd`` if ``kp_angular`` is None, else 2√kp_angular). The
            apparent inertia of a light tool about its tip is small, so the same kp holds its
            orientation far more loosely than its position: a flat tool dragged with friction
            (erasing) rocks on its face unless the orientation is stiffer.

    Attributes:
        measured_force: the force F the robot applied along the force axes at the last
            :meth:`compute` [N] (task-frame coordinates; what :meth:`applied_force` reads from
            the wrist sensor), zeros before the first.
        force_reference: f* of that tick [N].
        integral: k_i ∫e dt so far [N] (kept across phases, :meth:`carry_over`).
        desired_force: F_des along the force axes [N] (:meth:`set_force`).
    """

    kind = "contact"

    uses_dt = True

    def __init__(
        self,
        frame: str,
        target: pin.SE3 | npt.ArrayLike | None = None,
        *,
        task_rotation: npt.ArrayLike | None = None,
        force_axes: Sequence[str] = ("z",),
        force: npt.ArrayLike = (10.0,),
        axes: Sequence[str] | None = None,
        kp_force: float = 0.5,
        ki_force: float = 20.0,
        force_damping: float = 60.0,
        integral_limit: float = 20.0,
        contact_threshold: float = 0.5,
        dt: float | None = None,
        kp_angular: float | None = None,
        kd_angular: float | None = None,
        **options: Unpack[FrameOptions],
    ) -> None:
        rotation = (
            np.eye(3)
            if task_rotation is None
            else checks.rotation("ContactForceTask task_rotation", task_rotation)
        )
        super().__init__(frame, target, axes=axes, axes_frame=rotation, **options)
        owner = f"task {self.name!r}"
        if kp_angular is not None or kd_angular is not None:
            kd = options.get("kd")
            self.angular_gains = Gains.checked(
                owner,
                self.linear_gains.kp if kp_angular is None else kp_angular,
                (kd if kp_angular is None else None) if kd_angular is None else kd_angular,
                options.get("max_angular_speed"),
                names=("kp_angular", "kd_angular", "max_angular_speed"),
                stiffness=_ANGULAR_STIFFNESS,
                speed=checks.ANGULAR_SPEED,
            )
            self.set_laws()
        self.force_axes = checks.names(f"{owner} force_axes", force_axes, LINEAR_AXES)
        self.kp_force = KP_FORCE.check(owner, kp_force)
        self.ki_force = KI_FORCE.check(owner, ki_force)
        self.force_damping = FORCE_DAMPING.check(owner, force_damping)
        self.integral_limit = INTEGRAL_LIMIT.check(owner, integral_limit)
        self.contact_threshold = checks.non_negative(
            f"{owner} contact_threshold", contact_threshold, "N"
        )
        self.dt = self._period(dt)
        missing = [a for a in self.force_axes if a not in self.axes]
        if missing:
            raise ConfigurationError(
                f"{owner}: force axes {missing} must be among its axes {list(self.axes)}"
            )
        self._force_linear = np.array([LINEAR_AXES.index(a) for a in self.force_axes])
        # the same entries as a slice where they are consecutive (one axis, or x-y, y-z ...):
        # a view, where the index array copies
        first, n = int(self._force_linear[0]), len(self._force_linear)
        consecutive = self._force_linear.tolist() == list(range(first, first + n))
        self._force_entries = slice(first, first + n) if consecutive else self._force_linear
        self._force_rows = np.array([self.axes.index(a) for a in self.force_axes])
        self._force_row_list: list[int] = self._force_rows.tolist()
        k = len(self.axes)
        self.force_selection = np.zeros((k, k))
        self.force_selection[self._force_rows, self._force_rows] = 1.0
        self.set_force(force)
        self.integral = np.zeros(len(self.force_axes))
        self.measured_force = np.zeros(len(self.force_axes))
        self.force_reference = self.desired_force.copy()

    def set_force(self, force: npt.ArrayLike) -> None:
        """Desired force along the force axes, task-frame coordinates [N] (a number for one
        force axis, else one per axis)."""
        what = f"task {self.name!r} force [N] along {list(self.force_axes)}"
        n = len(self.force_axes)
        value = checks.vector(what, force, scalar=n == 1)
        self.desired_force = checks.broadcast(what, np.atleast_1d(value), n, per="force axis")

    def carry_over(self, previous: Task) -> None:
        """Keep the force integral of the task this one replaces (a task graph's next phase),
        so that the push does not sag while it builds up again; only along the same axes."""
        if isinstance(previous, ContactForceTask) and tuple(previous.force_axes) == tuple(
            self.force_axes
        ):
            self.integral = np.clip(
                previous.integral, -self.integral_limit, self.integral_limit
            ).copy()

    def applied_force(self, robot: Robot) -> Array:
        """Force the robot applies on the environment along the force axes [N] (0 without a
        sensor reading)."""
        if robot.wrench is None:
            return np.zeros(len(self.force_axes))
        assert self._axes_fixed is not None
        # the sensor's placement of this tick, read in place (robot.rotation copies it);
        # ndarray.dot: @ to the bit (the same BLAS call) without the matmul ufunc's dispatch
        R_sensor = robot.placement_views(robot.sensor_frame)[2]
        on_tool_world = R_sensor.dot(robot.wrench[:3])
        if self._world_axes:  # the task frame is the world's (Rᵀ x = x: not computed)
            return -on_tool_world[self._force_entries]
        return -(self._axes_fixed.T.dot(on_tool_world))[self._force_entries]

    def _force_law(self, measured: Array) -> list[float]:
        """f* of this tick from the measured force, the force integral moved on (only in
        contact: no wind-up while approaching a surface; bounded by ``integral_limit``).

        In floats, axis by axis (at most three): each step is the elementwise operation of
        the arrays' form, in the same order, so the numbers are its own to the bit (kept by
        tests/test_tasks_speed.py), without a dozen numpy calls on 1-3 entries.
        """
        limit, threshold = self.integral_limit, self.contact_threshold
        ki, kp, dt = self.ki_force, self.kp_force, self.dt
        integral: list[float] = []
        f_star: list[float] = []
        for desired, force, held in zip(
            self.desired_force.tolist(), measured.tolist(), self.integral.tolist(), strict=True
        ):
            error = desired - force
            step = ki * error * dt if abs(force) > threshold else 0.0
            held = _clip(held + step, -limit, limit)
            integral.append(held)
            f_star.append(desired + kp * error + held)
        self.integral = np.array(integral)
        return f_star

    def compute(self, robot: Robot) -> TaskTerms:
        k, velocity, weight = self._motion(robot)
        acc_ref = self.reference(k, velocity)  # a new array: its force rows are replaced
        measured = self.applied_force(robot)
        f_star = self._force_law(measured)
        self.measured_force, self.force_reference = measured, np.array(f_star)
        force_ref = np.zeros(len(self.axes))
        damping = -self.force_damping
        for row, f in zip(self._force_row_list, f_star, strict=True):
            acc_ref[row] = damping * velocity[row]
            force_ref[row] = f
        return TaskTerms(
            name=self.name,
            J=k.J,
            drift=k.drift,
            acc_ref=acc_ref,
            error=k.error,
            velocity=velocity,
            weight=weight,
            force_selection=self.force_selection,
            force_ref=force_ref,
        )


declare(
    "task",
    "contact_force",
    ContactForceTask,
    "hybrid force/motion: force along force_axes, pose on the others",
    FRAME,
    TARGET,
    Param("force_axes", "names", default=("z",), choices=LINEAR_AXES),
    Param(
        "force",
        "vector",
        "force",
        bounds=checks.PUSH,
        doc="force the robot applies along force_axes [N] (world axes); the loader "
        "also checks it against what the torque limits apply at q0",
    ),
    KP_FORCE,
    KI_FORCE,
    FORCE_DAMPING,
    Param("axes", "names", default=None, choices=AXES, doc=f"default: {', '.join(AXES)}"),
    KP,
    KD,
    KP_ANGULAR,
    KD_ANGULAR,
    INTEGRAL_LIMIT,
    MAX_LINEAR_SPEED,
    MAX_ANGULAR_SPEED,
    WEIGHT,
    PATH,
    naming="contact:{frame}",
)

__all__ = ["ContactForceTask"]
