"""The controller's robot model: one pinocchio pass per control tick, shared by every task."""

from __future__ import annotations

import difflib
import math
import os
from typing import TYPE_CHECKING, cast

import numpy as np
import numpy.typing as npt

from wbcf._lazy import LazyModule
from wbcf.checks import finite_vector
from wbcf.description import Description, JointLimits
from wbcf.errors import FrameNotFound, JointNotFound, WbcfError
from wbcf.linalg import whitening

if TYPE_CHECKING:
    import mujoco
    import pinocchio as pin
else:  # imported on first use: wbcf list imports this module (the tasks' annotations), uses none
    mujoco = LazyModule("mujoco", globals())  # and a robot needs it only for the plant's geoms
    pin = LazyModule("pinocchio", globals(), "pin")

Array = npt.NDArray[np.float64]


def _symmetric_from_upper(upper: Array, mask: npt.NDArray[np.bool_]) -> Array:
    """Full symmetric matrix from pinocchio's upper-triangular M or M⁻¹ (mask: upper part)."""
    return np.where(mask, upper, upper.T)


def _finite_vectors(values: tuple[tuple[object, int], ...]) -> bool:
    """Whether each value is a float64 vector of its size with finite entries, as
    :func:`as_vector` accepts one unchanged, decided for all at once: one sum of the entries
    is finite iff every entry is (an overflow says False: as_vector then decides). False sends
    the values through as_vector, its conversions and clear errors."""
    total = 0.0
    for value, size in values:
        if type(value) is not np.ndarray or value.dtype != np.float64 or value.shape != (size,):
            return False
        total += sum(value.tolist())  # for a few entries, less than a dot product
    return math.isfinite(total)


def as_vector(value: npt.ArrayLike, size: int, what: str) -> Array:
    """A finite float vector of the given size, or a ShapeError / NonFiniteError naming it
    (:func:`wbcf.checks.finite_vector`)."""
    return finite_vector(what, value, size)


class Robot:
    """Kinematics and dynamics of a fixed-base manipulator, updated once per control tick.

    :meth:`update` runs one pinocchio pass and keeps everything the tasks read:

    .. math::

        M(q) \\ddot q + h(q, \\dot q) = \\tau, \\qquad
        h = C(q, \\dot q)\\dot q + g(q) - \\tau_{passive}, \\qquad
        \\tau_{passive} = -D \\dot q - K (q - q_{spring})

    the mass matrix ``M`` (rotor armature included on its diagonal) and its inverse ``M_inv``,
    the bias ``h`` (with the joints' passive forces: damping D and springs K of
    :class:`~wbcf.description.JointPassive`; MuJoCo's ``qfrc_bias - qfrc_passive``), every
    frame's placement in
    the world (= robot base) frame, the frame Jacobians and the drifts :math:`\\dot J \\dot q`.
    Frame Jacobians are *world-aligned*: rows 0-2 map :math:`\\dot q` to the linear velocity of
    the frame origin in the world frame [m/s], rows 3-5 to the frame's angular velocity in the
    world frame [rad/s] (pinocchio's ``LOCAL_WORLD_ALIGNED``, MuJoCo's ``mj_jacSite``).

    Args:
        description: a :class:`~wbcf.description.Description`, or a robot name / MJCF path
            (then ``tool`` may name a tool to attach).
        tool: optional tool, used only when ``description`` is not a Description.
    """

    def __init__(
        self,
        description: Description | str | os.PathLike[str] | mujoco.MjSpec = "tx90",
        tool: str | os.PathLike[str] | mujoco.MjSpec | None = None,
    ) -> None:
        if not isinstance(description, Description):
            description = Description(description, tool=tool)
        elif tool is not None:
            raise WbcfError("pass the tool to the Description, not to Robot, when giving one")
        self.description = description
        self.model: pin.Model = description.pin_model
        self.data: pin.Data = self.model.createData()
        #: the frames' placements, a view of ``data.oMf`` (refreshed in place by each update;
        #: reading ``data.oMf`` makes a new binding object each time)
        self._oMf = self.data.oMf
        self.nq = int(self.model.nq)
        self.nv = int(self.model.nv)
        self.limits: JointLimits = description.limits
        self.joint_names: list[str] = list(description.joint_names)
        self._frame_names = [f.name for f in self.model.frames if f.name != "universe"]
        #: name → pinocchio id, the first frame of each name (what getFrameId returns), built
        #: once: pinocchio's existFrame + getFrameId search the frames' names linearly
        self._frame_ids: dict[str, int] = {}
        for i, f in enumerate(self.model.frames):
            self._frame_ids.setdefault(f.name, i)
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)
        self.M: Array = np.eye(self.nv)
        self.h: Array = np.zeros(self.nv)
        self.passive: Array = np.zeros(self.nv)
        passive = description.passive
        self._damping = passive.damping
        self._stiffness = passive.stiffness
        self._spring_ref = passive.spring_ref
        self._has_passive = bool(np.any(passive.damping) or np.any(passive.stiffness))
        self._M_inv: Array | None = None
        self._whitening: Array | None = None
        #: each frame's placement read so far: pinocchio's SE3 of ``data.oMf`` (a reference,
        #: refreshed in place by each update) and views of its translation and rotation, made
        #: once (each read of ``data.oMf[i]``, ``.translation`` or ``.rotation`` makes a new
        #: binding object, ~0.5 µs each)
        self._placements: dict[int, tuple[pin.SE3, Array, Array]] = {}
        self._jacobians: dict[int, Array] = {}
        self._drifts: dict[int, Array] = {}
        self.sensor_frame = "ft_sensor"
        self.wrench: Array | None = None
        self.tick = 0
        self.update(self.q, self.v)

    # ------------------------------------------------------------------ names
    @property
    def frame_names(self) -> list[str]:
        """Names of the frames (sites, bodies, joints) the tasks can refer to."""
        return list(self._frame_names)

    def frame_id(self, name: str) -> int:
        """pinocchio id of a frame; raises FrameNotFound listing the valid names."""
        fid = self._frame_ids.get(name) if isinstance(name, str) else None
        if fid is None:
            close = difflib.get_close_matches(str(name), self._frame_names, n=3, cutoff=0.5)
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise FrameNotFound(
                str(name), self._frame_names, where=f"robot {self.description.name!r}{hint}"
            )
        return fid

    def joint_index(self, name: str) -> int:
        """Index of a joint in q and v; raises JointNotFound listing the valid names."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise JointNotFound(
                str(name), self.joint_names, where=f"robot {self.description.name!r}"
            ) from None

    # ------------------------------------------------------------------ per tick
    def update(
        self, q: npt.ArrayLike, v: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> None:
        """Compute, once for this tick, everything the tasks and solvers read.

        Args:
            q: joint positions [rad or m], shape (nq,).
            v: joint velocities [rad/s or m/s], shape (nv,).
            wrench: the wrist sensor's reading, if any: the wrench [N; N·m] the environment
                applies to the tool, with the tool's weight compensated, expressed in the
                sensor frame :attr:`sensor_frame` (what ``MujocoPlant.wrench(
                gravity_compensated=True)`` returns).
        """
        state = ((q, self.nq), (v, self.nv))
        if _finite_vectors(state if wrench is None else (*state, (wrench, 6))):  # as given
            q_, v_, self.wrench = cast(Array, q), cast(Array, v), cast("Array | None", wrench)
        else:
            q_ = as_vector(q, self.nq, "joint positions q")
            v_ = as_vector(v, self.nv, "joint velocities v")
            self.wrench = None if wrench is None else as_vector(wrench, 6, "wrench")
        q, v = q_, v_
        model, data = self.model, self.data
        # also leaves data.a at q̈ = 0 (what forwardKinematics(q, v, 0) would, to the bit)
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        self.q, self.v = q, v
        self.M = _symmetric_from_upper(data.M, self._upper)
        if self._has_passive:
            # q - q_spring: hinge and slide joints only (checked by Description), nq == nv
            self.passive = -self._damping * v - self._stiffness * (q - self._spring_ref)
            self.h = data.nle - self.passive
        else:
            self.h = data.nle.copy()
        self._M_inv = None
        self._whitening = None
        self._jacobians.clear()
        self._drifts.clear()
        self.tick += 1

    @property
    def M_inv(self) -> Array:
        """M⁻¹, computed on first use in the tick."""
        if self._M_inv is None:
            pin.computeMinverse(self.model, self.data, self.q)
            self._M_inv = _symmetric_from_upper(self.data.Minv, self._upper)
        return self._M_inv

    @property
    def whitening(self) -> Array:
        """L⁻ᵀ with M = L Lᵀ (Cholesky): q̈ = L⁻ᵀ y makes ‖q̈‖_M = ‖y‖. Computed once per tick."""
        if self._whitening is None:
            self._whitening = whitening(self.M)
        return self._whitening

    def transform(self, frame: str | int) -> pin.SE3:
        """Placement of a frame in the world frame (maps frame coordinates to world)."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        found = self._placements.get(fid)
        return (self.placement_views(fid) if found is None else found)[0]

    def placement_views(self, frame: str | int) -> tuple[pin.SE3, Array, Array]:
        """The frame's placement in the world (:meth:`transform`) with its translation [m]
        and rotation (frame to world), read-only views of it: what each update refreshes in
        place, so the same objects every tick (copy what must outlive the tick)."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        found = self._placements.get(fid)
        if found is None:
            placement = self._oMf[fid]
            translation, rotation = placement.translation, placement.rotation
            translation.flags.writeable = rotation.flags.writeable = False
            found = self._placements[fid] = (placement, translation, rotation)
        return found

    def position(self, frame: str | int) -> Array:
        """Position of a frame's origin in the world frame [m]."""
        return np.array(self.transform(frame).translation)

    def rotation(self, frame: str | int) -> Array:
        """Rotation matrix mapping frame coordinates to world coordinates."""
        return np.array(self.transform(frame).rotation)

    def jacobian(self, frame: str | int) -> Array:
        """World-aligned 6×nv Jacobian of a frame (linear rows first), cached for the tick."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        J = self._jacobians.get(fid)
        if J is None:
            J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
            self._jacobians[fid] = J
        return J

    def drift(self, frame: str | int) -> Array:
        """:math:`\\dot J \\dot q` of a frame, world-aligned (classical acceleration at q̈ = 0).

        Linear part [m/s²], angular part [rad/s²], cached for the tick.
        """
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        a = self._drifts.get(fid)
        if a is None:
            a = pin.getFrameClassicalAcceleration(
                self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED
            ).vector
            self._drifts[fid] = a
        return a

    def frame_velocity(self, frame: str | int) -> Array:
        """World-aligned velocity of a frame [m/s; rad/s] (= J v)."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        return pin.getFrameVelocity(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED).vector

    def __repr__(self) -> str:
        return f"Robot({self.description.name!r}, nq={self.nq}, joints={self.joint_names})"


__all__ = ["Robot", "as_vector"]
