"""Tasks on the placement of a frame: pose, position, orientation, or any subset of axes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.errors import ConfigurationError, ShapeError
from wbcf.graph.schema import EntryType, Param, declare
from wbcf.robot import Robot
from wbcf.tasks.params import FRAME, KD, KP, MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, PATH, WEIGHT
from wbcf.tasks.task import Array, FrameOptions, Kinematics, Task

if TYPE_CHECKING:
    import pinocchio as pin
    from typing_extensions import Unpack
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")

AXES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
#: The position error of a task that keeps no position row (read, never written).
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False
LINEAR_AXES = AXES[:3]
ANGULAR_AXES = AXES[3:]


def as_transform(target: pin.SE3 | npt.ArrayLike, what: str = "target") -> pin.SE3:
    """A pin.SE3 from an SE3 or a 4×4 homogeneous matrix (finite, with a rotation block)."""
    if isinstance(target, pin.SE3):
        checks.matrix(what, target.homogeneous, (4, 4))  # finite entries
        return target.copy()
    if not isinstance(target, np.ndarray | Sequence) or isinstance(target, str):
        raise ShapeError(f"{what}: expected a pin.SE3 or a 4×4 matrix, got {checks.shown(target)}")
    matrix = checks.matrix(what + " (a pin.SE3 or a 4×4 matrix)", target, (4, 4))
    return pin.SE3(checks.rotation(f"{what}: the 3×3 block", matrix[:3, :3]), matrix[:3, 3])


def _in_axes(RT: Array, x: Array) -> Array:
    """The rows of a 6-row (or 6-vector) world-aligned ``x``, linear then angular, in the
    axes of a frame: each block by ``RT`` (Rᵀ, R: the axes to world), as a new array.

    ``ndarray.dot`` gives ``RT @ block`` to the bit (the same BLAS call) without the matmul
    ufunc's dispatch (~1 µs a product), written into the halves of one new array (its
    ``out``: the same call again) instead of two joined (~0.8 µs less).
    """
    return _blocks_in_axes(RT, x[:3], x[3:], np.empty(x.shape))


def _blocks_in_axes(RT: Array, linear: Array, angular: Array, out: Array) -> Array:
    """``out`` = [Rᵀ linear; Rᵀ angular], the two blocks of :func:`_in_axes` given apart."""
    RT.dot(linear, out[:3])
    RT.dot(angular, out[3:])
    return out


class FrameTask(Task):
    """Drive a frame to a target placement in the world frame, on any subset of its 6 axes.

    The task quantity is the frame's placement; its error, in the world frame, is

    .. math::

        e = \\begin{bmatrix} p_d - p \\\\ \\log_3(R_d R^T) \\end{bmatrix}

    and its Jacobian the world-aligned frame Jacobian (ė = −J q̇ at e = 0). With
    ``axes_frame`` other than ``"world"`` (or a fixed 3×3 rotation, axes to world), error,
    Jacobian and drift are expressed in the
    instantaneous axes of that frame (``"local"``: the controlled frame itself, ``"target"``:
    the target frame, or any frame name) before the rows in ``axes`` are kept: the task then
    regulates the world acceleration projected on those axes, Ω = R S Rᵀ (8.32).

    Args:
        frame: name of the controlled frame (a site, body or joint frame of the robot).
        target: target placement of the frame in the world frame (pin.SE3 or 4×4); None holds
            the placement the frame has the first time the task is computed.
        axes: controlled axes, a subset of ``("x", "y", "z", "rx", "ry", "rz")``.
        axes_frame: frame whose axes the selection refers to: "world", "local", "target", a
            frame name, or a fixed rotation matrix (3×3, axes to world).
        options: :class:`~wbcf.tasks.task.FrameOptions`: kp (stiffness [1/s²]), kd (damping
            [1/s], default 2√kp), max_linear_speed (saturation of the approach speed [m/s],
            8.17), max_angular_speed (of the approach rate [rad/s]), weight (scalar or per
            selected axis), name (default ``"<kind>:<frame>"``).
    """

    kind = "frame"
    default_axes: tuple[str, ...] = AXES

    options = FrameOptions

    def __init__(
        self,
        frame: str,
        target: pin.SE3 | npt.ArrayLike | None = None,
        *,
        axes: Sequence[str] | None = None,
        axes_frame: str | npt.ArrayLike = "world",
        **options: Unpack[FrameOptions],
    ) -> None:
        super().__init__(frame, **options)
        owner = f"task {self.name!r}"
        allowed = self.default_axes
        axes = checks.names(f"{owner} axes", allowed if axes is None else axes, allowed)
        self.axes = tuple(a for a in AXES if a in axes)
        self._rows = np.array([AXES.index(a) for a in self.axes])
        # the selected rows keep AXES' order: the linear ones first, then the angular ones
        n_linear = sum(1 for r in self._rows if r < 3)
        self._linear = slice(0, n_linear) if n_linear else None
        self._angular = slice(n_linear, len(self.axes)) if n_linear < len(self.axes) else None
        self._axes_fixed: Array | None = None
        if isinstance(axes_frame, str):
            if axes_frame in ("fixed", ""):
                raise ConfigurationError(
                    f"{owner} axes_frame must be 'world', 'local', 'target', a frame name or a "
                    f"3×3 rotation matrix, got {axes_frame!r}"
                )
        else:
            self._axes_fixed = checks.rotation(f"{owner} axes_frame", axes_frame).copy()
            axes_frame = "fixed"
        #: the axes are the world's: "world", or a fixed rotation that is the identity (a
        #: contact task's default task frame), whose products Rᵀ x give x again (but the sign
        #: of a zero entry, and a non-finite entry spread over its block): none is computed
        self._world_axes = axes_frame == "world" or (
            self._axes_fixed is not None and bool((self._axes_fixed == np.eye(3)).all())
        )
        self._selects_all = self.axes == AXES
        # consecutive rows (position, orientation): a slice, whose views cost less than copies
        first = int(self._rows[0])
        consecutive = self._rows.tolist() == list(range(first, first + len(self.axes)))
        self._row_span = slice(first, first + len(self.axes)) if consecutive else None
        #: the rows are one whole block, the three of the position or of the rotation
        self._block = self._row_span if self._row_span in (slice(0, 3), slice(3, 6)) else None
        self._all_world = self._selects_all and self._world_axes
        self.axes_frame = axes_frame
        self.set_rows(len(self.axes))
        self.set_laws()
        self.target: pin.SE3 | None = None if target is None else self._as_target(target)
        self.target_velocity: Array | None = None
        self.target_acceleration: Array | None = None
        self._axes_fid: int | None = None
        self._views_of_target: tuple[pin.SE3, Array, Array] | None = None

    def default_name(self) -> str:
        return f"{self.kind}:{self.frame}"

    def set_laws(self) -> None:
        """The PD law's groups of rows: the selected position rows with :attr:`linear_gains`,
        the rotation rows with :attr:`angular_gains` (call it after changing either)."""
        self.laws = tuple(
            (rows, gains)
            for rows, gains in (
                (self._linear, self.linear_gains),
                (self._angular, self.angular_gains),
            )
            if rows is not None
        )

    def _as_target(self, target: pin.SE3 | npt.ArrayLike) -> pin.SE3:
        """The target placement from what a user gives (subclasses accept more forms)."""
        return as_transform(target, f"task {self.name!r} target")

    # ------------------------------------------------------------------ targets
    def set_target(self, target: pin.SE3 | npt.ArrayLike) -> None:
        """Target placement of the frame in the world frame (pin.SE3 or 4×4)."""
        self.target = self._as_target(target)

    def set_target_position(self, position: npt.ArrayLike) -> None:
        """Target position of the frame origin in the world frame [m] (rotation kept)."""
        p = checks.finite_vector(f"task {self.name!r} target position", position, 3)
        rotation = np.eye(3) if self.target is None else self.target.rotation
        self.target = pin.SE3(rotation, p)

    def set_target_from_robot(self, robot: Robot) -> None:
        """Hold the frame where it is now."""
        self.target = robot.transform(self.frame).copy()

    def set_target_motion(
        self, velocity: npt.ArrayLike | None = None, acceleration: npt.ArrayLike | None = None
    ) -> None:
        """Feed-forward velocity [m/s; rad/s] and acceleration [m/s²; rad/s²] of the target,
        world-aligned, 6-vectors (linear first), for trajectory tracking; None clears."""
        self.target_velocity = (
            None
            if velocity is None
            else checks.finite_vector(f"task {self.name!r} target velocity", velocity, 6)
        )
        self.target_acceleration = (
            None
            if acceleration is None
            else checks.finite_vector(f"task {self.name!r} target acceleration", acceleration, 6)
        )

    def set_target_along(
        self,
        start: pin.SE3,
        offset: Sequence[float],
        velocity: Sequence[float],
        acceleration: Sequence[float],
    ) -> None:
        """The target ``start`` moved by ``offset`` [m] (world), with the feed-forward
        velocity [m/s] and acceleration [m/s²] of its origin (world; the angular parts zero),
        each three floats: what a path sets each tick (:class:`wbcf.graph.model.ActivePath`).

        The same as :meth:`set_target` of that placement and :meth:`set_target_motion` of
        the 6-vectors, with their checks done at once on the floats (``start``, a target
        already set, is not checked again); anything else than three finite floats each
        goes through those two, and their errors.
        """
        position = start.translation + np.array(offset)
        try:  # one sum is finite iff every entry is (an overflow, or no numbers: the checks)
            plain = len(offset) == len(velocity) == len(acceleration) == 3 and math.isfinite(
                sum(position.tolist()) + sum(velocity) + sum(acceleration)
            )
        except TypeError:
            plain = False
        if plain:
            target = start.copy()
            target.translation = position
            self.target = target
            self.target_velocity = np.array([*velocity, 0.0, 0.0, 0.0])
            self.target_acceleration = np.array([*acceleration, 0.0, 0.0, 0.0])
            return
        target = start.copy()
        target.translation = position
        self.set_target(target)
        self.set_target_motion(
            np.array([*velocity, 0.0, 0.0, 0.0]), np.array([*acceleration, 0.0, 0.0, 0.0])
        )

    # ------------------------------------------------------------------ terms
    def bind(self, robot: Robot, dt: float | None = None) -> None:
        super().bind(robot, dt)
        if self.axes_frame not in ("world", "local", "target", "fixed"):
            self._axes_fid = robot.frame_id(self.axes_frame)

    def _axes_rotation(self, robot: Robot, current: pin.SE3, target: pin.SE3) -> Array | None:
        """The rotation of the selection's axes (axes to world) this tick; None for the
        world's own axes."""
        if self._world_axes:
            return None
        if self._axes_fixed is not None:
            return self._axes_fixed
        if self.axes_frame == "local":
            return np.asarray(current.rotation)
        if self.axes_frame == "target":
            return self._target_views(target)[1]
        assert self._axes_fid is not None
        return robot.placement_views(self._axes_fid)[2]

    def _target_views(self, target: pin.SE3) -> tuple[Array, Array]:
        """The target's translation and rotation, views of it made once per target object
        (an SE3's ``.translation`` makes a new view each read; these see its changes in
        place, a new target makes new ones)."""
        views = self._views_of_target
        if views is None or views[0] is not target:
            views = self._views_of_target = (target, target.translation, target.rotation)
        return views[1], views[2]

    def kinematics(self, robot: Robot) -> Kinematics:
        fid = self._fid if self._fid is not None else self.frame_index(robot)
        current, position, rotation = robot.placement_views(fid)
        if self.target is None:
            self.target = current.copy()
        target = self.target
        target_position, target_rotation = self._target_views(target)
        J = robot.jacobian(fid)
        drift = robot.drift(fid)
        # no position row kept (an orientation task): their error is not computed
        # nor those of the rotation when no rotation row is kept (a position task)
        linear = _ZERO3 if self._linear is None else target_position - position
        angular = _ZERO3 if self._angular is None else pin.log3(target_rotation.dot(rotation.T))
        feed_v, feed_a = self.target_velocity, self.target_acceleration
        R = None if self._all_world else self._axes_rotation(robot, current, target)
        block = self._block
        if R is None and block is not None:  # the world's rotation or position rows
            return Kinematics(
                J[block],
                drift[block],
                linear if self._angular is None else angular,  # new arrays: the rows' error
                None,
                None if feed_v is None else feed_v[block],
                None if feed_a is None else feed_a[block],
            )
        if R is None:
            error = np.empty(6)
            error[:3] = linear
            error[3:] = angular
            if self._all_world:  # the common case: no rotation of the axes, no selection
                return Kinematics(J, drift, error, None, feed_v, feed_a)
        else:
            RT = R.T
            J = _in_axes(RT, J)
            drift = _in_axes(RT, drift)
            error = _blocks_in_axes(RT, linear, angular, np.empty(6))
            if feed_v is not None:
                feed_v = _in_axes(RT, feed_v)
            if feed_a is not None:
                feed_a = _in_axes(RT, feed_a)
            if self._selects_all:  # new arrays already: no copy of the rows
                return Kinematics(J, drift, error, None, feed_v, feed_a)
        rows = self._rows if self._row_span is None else self._row_span
        return Kinematics(
            J[rows],
            drift[rows],
            error[rows],
            None,
            None if feed_v is None else feed_v[rows],
            None if feed_a is None else feed_a[rows],
        )

    def describe(self) -> str:
        axes = "" if self.axes == self.default_axes else f", axes={''.join(self.axes)}"
        frame = "" if self.axes_frame == "world" else f" in {self.axes_frame}"
        return f"{type(self).__name__}({self.name!r}{axes}{frame}, kp={self.linear_gains.kp:g})"


#: A pose target of a task-graph file, placed when the phase starts.
TARGET = Param("target", "target", default=None, doc="'here' (default) or {position, rpy, offset}")


def declare_frame_task(name: str, cls: type[FrameTask], doc: str) -> EntryType:
    """The task-graph entry of a FrameTask class (its axes among the class's)."""
    axes = Param(
        "axes",
        "names",
        default=None,
        choices=cls.default_axes,
        doc=f"default: {', '.join(cls.default_axes)}",
    )
    params = (FRAME, TARGET, axes, KP, KD, MAX_LINEAR_SPEED, MAX_ANGULAR_SPEED, WEIGHT, PATH)
    return declare("task", name, cls, doc, *params)


__all__ = [
    "ANGULAR_AXES",
    "AXES",
    "LINEAR_AXES",
    "TARGET",
    "FrameTask",
    "as_transform",
    "declare_frame_task",
]
