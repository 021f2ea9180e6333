"""The MuJoCo plant: a :class:`~wbcf.Description` in simulation, driven by joint torques.

Actuation is a mode of the plant, not of the controller: the controller always commands joint
torques. A robot driven by torque motors applies them; a robot driven by position (or
velocity) servos, as industrial arms are, runs the torque-to-position model (§7.1.4): the
commanded torque gives the acceleration of the controller's dynamic model, integrated into the
desired joint positions and velocities sent to the servos (see :class:`MujocoPlant`).

The control period and the physics step are kept apart (dm_control's habit): every call to
:meth:`MujocoPlant.step` holds one torque command for ``control_dt`` and advances the physics by
``control_dt / physics_dt`` steps, and the constructor checks that one divides the other.

Offscreen rendering (:class:`VideoRecorder`) needs an OpenGL backend chosen through the
``MUJOCO_GL`` environment variable *before the first GL context is created*; MuJoCo reads the
variable when it is first imported. :func:`ensure_offscreen_gl` picks one (EGL, else OSMesa),
and is called by the recorder. Setting ``MUJOCO_GL=egl`` in the environment before Python starts
is the most robust choice on a headless machine.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace, TracebackType
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import numpy.typing as npt

from wbcf.checks import all_finite
from wbcf.description import Description
from wbcf.errors import (
    ConfigurationError,
    FrameNotFound,
    JointNotFound,
    NonFiniteError,
    NotFoundError,
    ShapeError,
    WbcfError,
)
from wbcf.gl import ensure_offscreen_gl, has_display
from wbcf.robot import Robot

if TYPE_CHECKING:
    from wbcf.video import Look

logger = logging.getLogger(__name__)

#: Relative tolerance on ``control_dt / physics_dt`` being an integer.
DT_RELATIVE_TOLERANCE = 1e-9
#: Torque clipping is logged at most once per this much simulated time [s].
CLIP_WARNING_PERIOD = 1.0
#: Name of the pseudo-frame "world" accepted by :meth:`MujocoPlant.wrench`.
WORLD_FRAME = "world"
#: Actuation modes of :class:`MujocoPlant`: "auto" takes the one the file's actuators define.
ACTUATION_MODES = ("auto", "torque", "position")

StepHook = Callable[["MujocoPlant"], None]

# How much of MuJoCo's forward dynamics is computed for the current state (MujocoPlant._stage).
_STAGE_STALE, _STAGE_VEL, _STAGE_ACC = 0, 1, 2
# MuJoCo's enumerations as ints, for the per-tick calls (an int compared with a binding's enum
# value, or an enum passed as an argument, costs ~0.4-1.7 µs)
_RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)
_SKIP_TO_ACC = int(mujoco.mjtStage.mjSTAGE_VEL)  # mj_forwardSkip: the stages after velocity


# ---------------------------------------------------------------------------------- plant
@dataclass(frozen=True)
class PlantState:
    """Joint state of the robot at one instant (read-only copies).

    Attributes:
        t: simulated time [s].
        q: joint positions, in ``description.joint_names`` order [rad or m].
        v: joint velocities, same order [rad/s or m/s].
    """

    t: float
    q: npt.NDArray[np.float64]
    v: npt.NDArray[np.float64]


def _check_dt(control_dt: float, physics_dt: float) -> int:
    """Number of physics steps per control period; raises if they do not divide."""
    for name, value in (("control_dt", control_dt), ("physics_dt", physics_dt)):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigurationError(f"{name} must be finite and > 0 s, got {value!r}")
    ratio = control_dt / physics_dt
    n = max(1, round(ratio))
    if ratio < 1.0 - DT_RELATIVE_TOLERANCE or abs(ratio - n) > DT_RELATIVE_TOLERANCE * ratio:
        raise ConfigurationError(
            f"control_dt={control_dt!r} s must be an integer multiple (>= 1) of "
            f"physics_dt={physics_dt!r} s (ratio {ratio:.6g}); the nearest valid control_dt is "
            f"{n * physics_dt!r} s ({n} x physics_dt)"
        )
    return n


def _cross(a: list[float], b: list[float]) -> list[float]:
    """a × b of two 3-vectors given as lists (numpy's ``cross`` costs ~10 µs a call)."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _as_slice(indices: npt.NDArray[np.int_]) -> slice | npt.NDArray[np.int_]:
    """``indices`` as a slice if they are consecutive and increasing, else themselves."""
    first = int(indices[0]) if len(indices) else 0
    if indices.tolist() == list(range(first, first + len(indices))):
        return slice(first, first + len(indices))
    return indices


def _site_pose(
    model: mujoco.MjModel, data: mujoco.MjData, frame: str
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Position [m] and rotation (frame axes in world) of a site, or of the world frame."""
    if frame == WORLD_FRAME:
        return np.zeros(3), np.eye(3)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, frame)
    if site < 0:
        names = [WORLD_FRAME] + [model.site(i).name for i in range(model.nsite)]
        raise FrameNotFound(frame, names, where="the plant's sites")
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


_JOINT_TRANSMISSIONS = {int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)}


def _actuator_kind(model: mujoco.MjModel, a: int) -> str | None:
    """The kind of an actuator: "motor", "position" or "velocity" (servo), or None."""
    if (
        model.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE
        or model.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
        or model.actuator_gear[a, 0] == 0.0
    ):
        return None
    gain = float(model.actuator_gainprm[a, 0])
    bias = model.actuator_biasprm[a]
    if model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE:
        return "motor" if gain != 0.0 else None
    if model.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_AFFINE or not gain > 0.0:
        return None
    if bias[1] == -gain and bias[2] <= 0.0:
        return "position"
    if bias[1] == 0.0 and bias[2] == -gain:
        return "velocity"
    return None


def _servos_to_motors(model: mujoco.MjModel, ids: npt.NDArray[np.int_]) -> None:
    """Turn servos into unit-gain torque motors limited to their force ranges (in place)."""
    model.actuator_gainprm[ids] = 0.0
    model.actuator_gainprm[ids, 0] = 1.0
    model.actuator_biastype[ids] = mujoco.mjtBias.mjBIAS_NONE
    model.actuator_biasprm[ids] = 0.0
    model.actuator_ctrllimited[ids] = model.actuator_forcelimited[ids]
    model.actuator_ctrlrange[ids] = model.actuator_forcerange[ids]


class MujocoPlant:
    """A robot description simulated in MuJoCo, driven by joint torques.

    Robot joints are found by name (``description.joint_names``) in the compiled plant, so the
    scene may add other bodies and joints. Each robot joint must be driven by exactly one
    actuator, and all of one kind:

    - torque motors (``<motor joint=...>``): the torque is
      :math:`\\tau = \\text{gear} \\cdot \\text{gain} \\cdot u` and MuJoCo clips ``u`` to
      ``ctrlrange`` and the joint torque to ``forcerange`` and ``actuatorfrcrange``;
    - position servos (``<position kp kv>``, or ``<general>`` with an affine bias
      ``0 -kp -kv``) or velocity servos (``<velocity kv>``), as MuJoCo Menagerie writes arms.
      In ``actuation="position"`` (the default for them) every control period runs the
      torque-to-position model (§7.1.4): the commanded torque is applied to the controller's
      model of the robot at the measured state, :math:`\\ddot q_d = M^{-1}(\\tau - h)`, and
      integrated (constant over the period) into the desired velocities and positions
      :math:`\\dot q_d, q_d`, which are sent to the servos at every physics step, each kept
      within the joint range. A position servo receives
      :math:`u = q_d + (k_v / k_p) \\dot q_d`, so that its force is
      :math:`k_p (q_d - q) + k_v (\\dot q_d - \\dot q)`; a velocity servo receives
      :math:`\\dot q_d`. This is how industrial arms are driven from outside (Stäubli LLI,
      KUKA RSI, UR servoj): the servos close the joint loops, the controller only shapes the
      motion. In ``actuation="torque"`` the servos are replaced by torque motors limited to
      their ``forcerange`` (the robot's torque limits).

    Args:
        description: robot (+ tool) and scene to simulate.
        control_dt: control period: each torque command is held this long [s].
        physics_dt: physics step, written to ``model.opt.timestep`` [s]; must divide
            ``control_dt`` (relative tolerance 1e-9).
        render: open MuJoCo's passive viewer now and sync it after every step (needs a
            display, see :meth:`viewer`). Headless (False) by default.
        force_sensor: name of the wrist force sensor (may be absent if :meth:`wrench` is not
            used).
        torque_sensor: name of the wrist torque sensor, on the same site.
        actuation: "auto" (torque for motors, position for servos), "torque" (servos are
            replaced by torque motors) or "position" (servos required).

    Attributes:
        model: the compiled MuJoCo model (scene + robot + tool).
        data: its MuJoCo data. After :meth:`step`, the position and velocity stages (poses
            of bodies and sites, centres of mass, the contacts and their distances, position
            and velocity sensors) are at the current state; the acceleration stage (contact
            and actuator forces ``efc_force``, ``actuator_force``, force/torque sensors,
            ``qacc``) still belongs to the last physics step until :meth:`forward`, which the
            closed loop calls before its ``after`` hooks.
        n_substeps: physics steps per control period.
        qpos_addresses: ``qpos`` index of each robot joint.
        dof_addresses: ``qvel`` index of each robot joint.
        actuator_ids: actuator driving each robot joint.
        actuation: the mode in use, "torque" or "position".
        tau_applied: joint torques actually applied during the last step [N·m or N] (in
            position mode, the servos' torques at its last physics step).
        tau_clipped: per joint, whether the last command was clipped by the actuator limits
            (in position mode: the servo's force saturated at its ``forcerange``).
        q_des, v_des: in position mode, the desired joint positions [rad or m] and
            velocities [rad/s or m/s] of the torque-to-position model, as last sent.
        tool_joint_names: the tool's own joints (``description.tool_joints``: a gripper's
            fingers), which are not robot joints: the controller's torques never reach them,
            their actuators are driven by :meth:`set_gripper` and :meth:`grip`.
        gripper_force_command: the grip force of the last :meth:`grip` [N], or None when the
            fingers are position-controlled (:meth:`set_gripper`).

    Raises:
        ConfigurationError: inconsistent periods, or a robot joint without (or with several, or
            with neither a motor nor a servo) actuator, motors and servos mixed, or an
            actuation mode the actuators do not allow.
        JointNotFound: a robot joint missing from the plant model.
    """

    def __init__(
        self,
        description: Description,
        control_dt: float = 0.002,
        physics_dt: float = 0.001,
        render: bool = False,
        force_sensor: str = "wrist_force",
        torque_sensor: str = "wrist_torque",
        actuation: str = "auto",
    ) -> None:
        if actuation not in ACTUATION_MODES:
            raise ConfigurationError(
                f"actuation {actuation!r} is not one of {list(ACTUATION_MODES)}"
            )
        self.n_substeps = _check_dt(float(control_dt), float(physics_dt))
        self.control_dt = float(control_dt)
        self.physics_dt = float(physics_dt)
        self.description = description
        self.joint_names: list[str] = list(description.joint_names)
        self.model: mujoco.MjModel = description.compile_plant()
        self.model.opt.timestep = self.physics_dt
        self._opt = self.model.opt  # the model's options themselves (reads see their changes)
        self.data = mujoco.MjData(self.model)
        # views of the data's own arrays, read every tick (an attribute of MjData makes a new
        # view each time it is read, ~1 µs)
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._mocap_pos, self._mocap_quat = d.mocap_pos, d.mocap_quat
        self._views = SimpleNamespace(
            site_xmat=d.site_xmat,
            site_xpos=d.site_xpos,
            subtree_com=d.subtree_com,
            sensordata=d.sensordata,
            body_subtreemass=self.model.body_subtreemass,
            gravity=self.model.opt.gravity,
        )
        # MuJoCo's counts of bad positions, velocities and accelerations (each resets the
        # state): any of them in a step is a divergence (mj_step1 checks the first two)
        first, last = int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC)
        assert last - first == 2
        self._bad_state = d.warning.number[first : last + 1]
        self._map_joints()
        self.actuation = self._map_actuators(actuation)
        self._map_tool_joints()
        self._map_sensors(force_sensor, torque_sensor)
        n = len(self.joint_names)
        self.tau_applied: npt.NDArray[np.float64] = np.zeros(n)
        self.tau_clipped: npt.NDArray[np.bool_] = np.zeros(n, dtype=bool)
        self.q_des: npt.NDArray[np.float64] = np.zeros(n)
        self.v_des: npt.NDArray[np.float64] = np.zeros(n)
        self.gripper_force_command: float | None = None
        self._dynamics: Robot | None = Robot(description) if self.actuation == "position" else None
        self._hooks: list[StepHook] = []
        self._viewer: Any = None
        self._stage = _STAGE_STALE
        self._computed_at: tuple[Any, ...] = ()
        self._last_clip_warning = -math.inf
        self.reset(self.model.qpos0[self.qpos_addresses])
        if render:
            self.viewer()

    # ------------------------------------------------------------------ construction
    def _map_joints(self) -> None:
        m = self.model
        allowed = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
        ids = []
        for name in self.joint_names:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise JointNotFound(name, [m.joint(i).name for i in range(m.njnt)], "the plant")
            if int(m.jnt_type[j]) not in allowed:
                raise ConfigurationError(f"robot joint {name!r} is not a hinge or slide joint")
            ids.append(j)
        self.joint_ids = np.array(ids, dtype=int)
        self.qpos_addresses = m.jnt_qposadr[self.joint_ids].astype(int)
        self.dof_addresses = m.jnt_dofadr[self.joint_ids].astype(int)
        #: the same as slices where the joints' entries are consecutive (the usual case: a
        #: slice's copy costs less than a fancy index's, the same entries)
        self._q_rows, self._v_rows = (_as_slice(self.qpos_addresses), _as_slice(self.dof_addresses))

    def _map_actuators(self, actuation: str) -> str:
        """Find each joint's actuator, check their kinds, and return the mode in use."""
        m = self.model
        by_joint: dict[int, list[int]] = {int(j): [] for j in self.joint_ids}
        for a in range(m.nu):
            if int(m.actuator_trntype[a]) in _JOINT_TRANSMISSIONS:
                j = int(m.actuator_trnid[a, 0])
                if j in by_joint:
                    by_joint[j].append(a)
        actuators, kinds = [], []
        for name, j in zip(self.joint_names, self.joint_ids, strict=True):
            found = by_joint[int(j)]
            if len(found) != 1:
                names = [m.actuator(a).name for a in found]
                raise ConfigurationError(
                    f"robot joint {name!r} must be driven by exactly one motor, found "
                    f"{len(found)}: {names}"
                )
            a = found[0]
            kind = _actuator_kind(m, a)
            if kind is None:
                raise ConfigurationError(
                    f"actuator {m.actuator(a).name!r} of joint {name!r} is neither a direct "
                    "torque motor (<motor>: fixed gain, no bias, no dynamics, non-zero gear) "
                    "nor a position or velocity servo (<position kp kv>, <velocity kv>, or "
                    "<general> with an affine bias 0 -kp -kv)"
                )
            actuators.append(a)
            kinds.append(kind)
        self.actuator_ids = np.array(actuators, dtype=int)
        self._ctrl_rows = _as_slice(self.actuator_ids)  # a slice's write costs less
        ids = self.actuator_ids
        servo = np.array([k != "motor" for k in kinds], dtype=bool)
        if servo.any() and not servo.all():
            motors = [n for n, s in zip(self.joint_names, servo, strict=True) if not s]
            raise ConfigurationError(
                f"robot joints {motors} have torque motors and the others servos; a robot is "
                "driven by one kind of actuator"
            )
        if actuation == "position" and not servo.all():
            raise ConfigurationError(
                "actuation='position' needs position or velocity servos; this robot has torque "
                "motors (use actuation='torque' or 'auto')"
            )
        mode = "position" if servo.all() and actuation != "torque" else "torque"
        if mode == "torque" and servo.any():
            _servos_to_motors(m, ids)
        self._gear = m.actuator_gear[ids, 0].copy()
        self._gain = m.actuator_gainprm[ids, 0].copy()
        clamp = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
        self._ctrl_limited = m.actuator_ctrllimited[ids].astype(bool) & clamp
        self._ctrl_range = m.actuator_ctrlrange[ids].copy()
        self._force_limited = m.actuator_forcelimited[ids].astype(bool)
        self._force_range = m.actuator_forcerange[ids].copy()
        self._joint_limited = m.jnt_actfrclimited[self.joint_ids].astype(bool)
        self._joint_range = m.jnt_actfrcrange[self.joint_ids].copy()
        self._ctrl_scale = self._gear * self._gain

        def bounds(limited: npt.NDArray[np.bool_], ranges: npt.NDArray[np.float64]) -> Any:
            # ±inf where a stage does not limit: min(max(x, lo), hi) is then x itself
            lo = np.where(limited, ranges[:, 0], -np.inf)
            return lo, np.where(limited, ranges[:, 1], np.inf)

        self._clip_chain = (
            bounds(self._ctrl_limited, self._ctrl_range),
            bounds(self._force_limited, self._force_range),
            bounds(self._joint_limited, self._joint_range),
        )
        # the same chain joint by joint in Python floats, for _unclipped_in_floats
        self._clip_rows = list(
            zip(
                self._ctrl_scale.tolist(),
                self._gain.tolist(),
                self._gear.tolist(),
                *(bound.tolist() for stage in self._clip_chain for bound in stage),
                strict=True,
            )
        )
        if mode == "position":
            # u = gear (c_q q_d + c_v q̇_d) - b0 / kp: see the class docstring
            bias = m.actuator_biasprm[ids]
            position = np.array([k == "position" for k in kinds])
            self._c_q = position.astype(float)
            self._c_v = np.where(position, -bias[:, 2] / self._gain, 1.0)
            self._ctrl_offset = -bias[:, 0] / self._gain
            limits = self.description.limits
            self._q_des_min, self._q_des_max = limits.q_min, limits.q_max
        return mode

    def _map_tool_joints(self) -> None:
        """The tool's own joints (a gripper's fingers) and the position servo of each."""
        m = self.model
        self.tool_joint_names: list[str] = list(self.description.tool_joints)
        ids, actuators = [], []
        for name in self.tool_joint_names:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0:
                raise JointNotFound(name, [m.joint(i).name for i in range(m.njnt)], "the plant")
            found = [
                a
                for a in range(m.nu)
                if int(m.actuator_trntype[a]) in _JOINT_TRANSMISSIONS
                and int(m.actuator_trnid[a, 0]) == j
            ]
            ids.append(j)
            actuators.append(found[0] if len(found) == 1 else -1)
        self._tool_joint_ids = np.array(ids, dtype=int)
        self._tool_actuator_ids = np.array(actuators, dtype=int)
        self._tool_force_range = np.zeros((len(ids), 2))
        if self._is_gripper():
            self._tool_force_range = m.actuator_forcerange[self._tool_actuator_ids].copy()

    def _is_gripper(self) -> bool:
        """Two slide joints, each driven by one force-limited position servo."""
        m, a = self.model, self._tool_actuator_ids
        return (
            len(a) == 2
            and bool(np.all(a >= 0))
            and all(int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_SLIDE for j in self._tool_joint_ids)
            and all(_actuator_kind(m, int(i)) == "position" for i in a)
            and bool(np.all(m.actuator_forcelimited[a]))
            and bool(np.all(m.jnt_limited[self._tool_joint_ids]))
        )

    def _map_sensors(self, force_sensor: str, torque_sensor: str) -> None:
        m = self.model
        self._sensor_names = (force_sensor, torque_sensor)
        self._force_adr = self._torque_adr = self._sensor_site = self._sensor_body = -1
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, s) for s in self._sensor_names]
        if min(ids) < 0:
            return  # no wrist sensor: wrench() raises when called
        f, t = ids
        if (
            m.sensor_type[f] != mujoco.mjtSensor.mjSENS_FORCE
            or m.sensor_type[t] != mujoco.mjtSensor.mjSENS_TORQUE
            or m.sensor_objid[f] != m.sensor_objid[t]
        ):
            raise ConfigurationError(
                f"sensors {force_sensor!r} and {torque_sensor!r} must be a force and a torque "
                "sensor on the same site"
            )
        self._force_adr, self._torque_adr = int(m.sensor_adr[f]), int(m.sensor_adr[t])
        self._wrench_index: Any = np.r_[
            self._force_adr : self._force_adr + 3, self._torque_adr : self._torque_adr + 3
        ]
        if self._torque_adr == self._force_adr + 3:  # one slice: no fancy indexing a tick
            self._wrench_index = slice(self._force_adr, self._force_adr + 6)
        site = self._sensor_site = int(m.sensor_objid[f])
        body = self._sensor_body = int(m.site_bodyid[site])
        # views of the sensor site's rotation and position and of its subtree's centre of mass
        # in the data's arrays, read by tool_weight each tick
        v = self._views
        self._sensor_rows = (v.site_xmat[site], v.site_xpos[site], v.subtree_com[body])

    # ------------------------------------------------------------------ helpers
    @property
    def n_joints(self) -> int:
        """Number of robot joints."""
        return len(self.joint_names)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def sensor_site(self) -> str:
        """Name of the site the wrist force/torque sensor is mounted on."""
        self._require_sensor()
        return str(self.model.site(self._sensor_site).name)

    def _vector(self, value: npt.ArrayLike, name: str) -> npt.NDArray[np.float64]:
        array = np.asarray(value, dtype=np.float64)
        if array.shape != (self.n_joints,):
            raise ShapeError(
                f"{name} must have shape ({self.n_joints},) (one per joint "
                f"{self.joint_names}), got {array.shape}"
            )
        if not all_finite(array):
            raise NonFiniteError(f"{name} must be finite, got {array}")
        return array

    @property
    def has_wrench_sensor(self) -> bool:
        """Whether the plant has the wrist force/torque sensors."""
        return self._sensor_site >= 0

    def _require_sensor(self) -> None:
        if self._sensor_site < 0:
            m = self.model
            names = [m.sensor(i).name for i in range(m.nsensor)]
            raise ConfigurationError(
                f"the plant has no force/torque sensors {list(self._sensor_names)}; its "
                f"sensors are: {names}"
            )

    def _applied_torque(
        self, tau: npt.NDArray[np.float64], ctrl: npt.NDArray[np.float64] | None = None
    ) -> npt.NDArray[np.float64]:
        """The joint torque MuJoCo applies for the command ``tau`` (its clipping chain), from
        its actuators' inputs ``ctrl`` (``tau / ctrl_scale``) if given."""
        (ctrl_lo, ctrl_hi), (force_lo, force_hi), (joint_lo, joint_hi) = self._clip_chain
        if ctrl is None:
            ctrl = tau / self._ctrl_scale
        ctrl = np.minimum(np.maximum(ctrl, ctrl_lo), ctrl_hi)
        force = np.minimum(np.maximum(self._gain * ctrl, force_lo), force_hi)
        return np.minimum(np.maximum(self._gear * force, joint_lo), joint_hi)

    def _unclipped_in_floats(self, tau: list[float]) -> tuple[list[float], list[float]] | None:
        """The actuators' inputs ``tau / ctrl_scale`` and the applied torques of
        :meth:`_applied_torque`, joint by joint in Python floats, in the common case where no
        stage of the clipping chain bites: every value strictly within its bounds, where
        numpy's ``minimum(maximum(x, lo), hi)`` is ``x`` itself (the same operations in the
        same order, so the same bits). None if a value reaches a bound (or is not a number):
        :meth:`_applied_torque` decides then."""
        ctrl, applied = [], []
        for x, (scale, gain, gear, c_lo, c_hi, f_lo, f_hi, j_lo, j_hi) in zip(
            tau, self._clip_rows, strict=True
        ):
            u = x / scale
            force = gain * u
            torque = gear * force
            if not (c_lo < u < c_hi and f_lo < force < f_hi and j_lo < torque < j_hi):
                return None
            ctrl.append(u)
            applied.append(torque)
        return ctrl, applied

    # ------------------------------------------------------------------ simulation
    def reset(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> PlantState:
        """Reset the whole plant (time 0, scene at its default pose) and set the robot joints.

        Args:
            q: joint positions, in ``joint_names`` order [rad or m].
            v: joint velocities [rad/s or m/s]; zero if omitted.

        Returns:
            The state after the reset.

        Raises:
            ShapeError: ``q`` or ``v`` of the wrong shape.
            NonFiniteError: a NaN or infinite value.
        """
        q = self._vector(q, "q")
        v = np.zeros(self.n_joints) if v is None else self._vector(v, "v")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_addresses] = q
        self.data.qvel[self.dof_addresses] = v
        self.tau_applied = np.zeros(self.n_joints)
        self.tau_clipped = np.zeros(self.n_joints, dtype=bool)
        self.q_des, self.v_des = q.copy(), v.copy()
        if self.actuation == "position":
            self.data.ctrl[self.actuator_ids] = self._servo_ctrl(self.q_des, self.v_des)
        if self.has_gripper:  # back at the opening of the file (the joints' ref), full force
            j = self._tool_joint_ids
            self.set_gripper(float(np.sum(self.model.qpos0[self.model.jnt_qposadr[j]])))
        self._last_clip_warning = -math.inf
        self._stage = _STAGE_STALE
        self.forward()
        return self.state()

    def state(self) -> PlantState:
        """The current joint state (copies)."""
        q, v = self._qpos[self._q_rows].copy(), self._qvel[self._v_rows].copy()
        q.setflags(write=False)
        v.setflags(write=False)
        return PlantState(self.data.time, q, v)

    def forward(self) -> None:
        """Recompute MuJoCo's derived quantities (kinematics, contacts, sensors, contact forces,
        ...) for the current state, as ``mj_forward`` does.

        Called by :meth:`wrench`, the closed loop and the recorders; it does not change the
        trajectory. After :meth:`step` the position and velocity stages are already computed
        for the state it returns (the step ends with ``mj_step1``), so this computes only the
        acceleration stage (``mj_forwardSkip`` from the velocity stage: actuator forces,
        constraint forces, acceleration-stage sensors such as force and torque), ~5-10 µs.
        """
        if self._stage == _STAGE_ACC:
            return
        if self._stage == _STAGE_VEL and self._unchanged():
            mujoco.mj_forwardSkip(self.model, self.data, _SKIP_TO_ACC, 0)
        else:
            mujoco.mj_forward(self.model, self.data)
            self._remember()
        self._stage = _STAGE_ACC

    def kinematics(self) -> None:
        """Bring the position and velocity stages (body and site poses, centres of mass,
        contacts and their distances, position and velocity sensors) to the current state,
        without the acceleration stage: what :meth:`tool_weight` needs."""
        if self._stage == _STAGE_ACC or (self._stage == _STAGE_VEL and self._unchanged()):
            return
        self.forward()

    def invalidate(self) -> None:
        """Say that the model was changed in what the position stage reads (a body's or a
        geom's pose or size, ``model.body_pos`` ...): the next :meth:`step` or
        :meth:`forward` recomputes every stage. A change of ``data.qpos``, ``qvel`` or the
        mocap bodies is noticed without it."""
        self._stage = _STAGE_STALE

    def _remember(self) -> None:
        """Keep what the position and velocity stages were computed from (see :meth:`step`)."""
        self._computed_at = self._inputs()

    def _inputs(self) -> tuple[Any, ...]:
        """What the position and velocity stages are computed from and a user may set
        between two steps: time, ``qpos``, ``qvel``, ``mocap_pos``/``quat`` (as bytes: a
        comparison is a ``memcmp``, and a value is unchanged only if its bits are)."""
        return (
            self.data.time,
            self._qpos.tobytes(),
            self._qvel.tobytes(),
            self._mocap_pos.tobytes(),
            self._mocap_quat.tobytes(),
        )

    def _unchanged(self) -> bool:
        """Whether the state is still the one :meth:`_remember` kept: no one moved a joint or a
        mocap body (``data.qpos``, ``qvel``, ``mocap_pos``/``quat``) since."""
        return self._computed_at == self._inputs()

    def _physics(self, nstep: int) -> None:
        """``nstep`` physics steps with the controls already in ``data.ctrl``, ending with the
        position and velocity stages of the new state computed (``mj_step1``).

        ``mj_step`` is ``mj_step1`` (position and velocity stages, at the current state) then
        ``mj_step2`` (actuation, acceleration, constraint forces, integration); the controls
        enter only ``mj_step2``. So the first physics step of a control period reuses the
        ``mj_step1`` the previous one ended with (when the state has not been changed since,
        :meth:`_unchanged`; otherwise it is a whole ``mj_step``), and the period ends with the
        ``mj_step1`` of its last state: what the hooks read at the tick's end and what the next
        period starts from (a change of the model's geometry in between: :meth:`invalidate`).
        Same trajectory to the last bit as ``mj_step`` (Euler and implicit integrators;
        tests/test_sim.py; with RK4, which ``mj_step2`` cannot do, every step is whole), and
        the loop's ``mj_forward`` a tick is only the acceleration
        stage.
        """
        m, d = self.model, self.data
        split = self._opt.integrator != _RK4  # mj_step2 has no RK4
        if split and self._stage != _STAGE_STALE and self._unchanged():
            mujoco.mj_step2(m, d)
            nstep -= 1
        if nstep:
            mujoco.mj_step(m, d, nstep)
        mujoco.mj_step1(m, d)
        self._remember()
        self._stage = _STAGE_VEL

    def step(self, tau: npt.ArrayLike) -> PlantState:
        """Apply joint torques for one control period (zero-order hold) and return the state.

        The command is held over ``n_substeps`` physics steps. Torques beyond the actuator
        limits are clipped by MuJoCo; :attr:`tau_applied` and :attr:`tau_clipped` tell what was
        applied, and clipping is logged (at most once per simulated second).

        Args:
            tau: joint torques, in ``joint_names`` order [N·m, or N for slide joints].

        Returns:
            The state at the end of the control period.

        Raises:
            ShapeError: ``tau`` not of shape ``(n_joints,)``.
            NonFiniteError: ``tau`` has a NaN or an infinite value.
            WbcfError: the simulation diverged (MuJoCo reported bad positions, velocities or
                accelerations).
        """
        tau = self._vector(tau, "tau")
        if self.actuation == "position":
            return self._step_servos(tau)
        asked = tau.tolist()
        unclipped = self._unclipped_in_floats(asked)
        if unclipped is None:
            ctrl = tau / self._ctrl_scale
            applied = self._applied_torque(tau, ctrl)
            differs = applied.tolist() != asked
        else:  # the common case: no limit reached
            ctrl, applied = np.array(unclipped[0]), np.array(unclipped[1])
            differs = unclipped[1] != asked
        self.tau_applied = applied
        if differs:
            self.tau_clipped = np.abs(applied - tau) > 1e-12 * np.maximum(1.0, np.abs(tau))
            clipped = bool(np.count_nonzero(self.tau_clipped))
        else:  # applied as asked, nothing clipped
            self.tau_clipped = np.zeros(len(asked), dtype=bool)
            clipped = False
        if clipped and self.time - self._last_clip_warning >= CLIP_WARNING_PERIOD:
            self._last_clip_warning = self.time
            logger.warning(
                "t=%.3f s: torque clipped on joints %s (asked %s, applied %s)",
                self.time,
                [n for n, c in zip(self.joint_names, self.tau_clipped, strict=True) if c],
                tau[self.tau_clipped],
                applied[self.tau_clipped],
            )
        warnings_before = self._bad_state.tolist()
        self._ctrl[self._ctrl_rows] = ctrl
        self._physics(self.n_substeps)
        return self._after_step(warnings_before)

    def _after_step(self, warnings_before: list[int]) -> PlantState:
        if self._bad_state.tolist() != warnings_before:  # a count went up: MuJoCo reset the state
            raise WbcfError(
                f"simulation diverged before t={self.time:.4f} s (MuJoCo: bad position, "
                "velocity or acceleration, state reset); reduce physics_dt or the commanded torques"
            )
        for hook in list(self._hooks):
            hook(self)
        if self._viewer is not None and self._viewer.is_running():
            self._viewer.sync()
        return self.state()

    def _servo_ctrl(
        self, q_des: npt.NDArray[np.float64], v_des: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64]:
        """The servos' inputs for desired joint positions and velocities."""
        return self._gear * (self._c_q * q_des + self._c_v * v_des) + self._ctrl_offset

    def _step_servos(self, tau: npt.NDArray[np.float64]) -> PlantState:
        """Torque-to-position model (§7.1.4) over one control period: see the class docstring."""
        assert self._dynamics is not None
        d, h = self.data, self.physics_dt
        robot = self._dynamics
        robot.update(d.qpos[self.qpos_addresses], d.qvel[self.dof_addresses])
        qdd = robot.M_inv @ (tau - robot.h)
        warnings_before = self._bad_state.tolist()
        q_des, v_des = self.q_des, self.v_des
        for _ in range(self.n_substeps):
            q_des = q_des + h * v_des + 0.5 * h * h * qdd
            v_des = v_des + h * qdd
            outside = (q_des < self._q_des_min) | (q_des > self._q_des_max)
            if outside.any():  # hold at the range's end: the servo never aims beyond it
                q_des = np.clip(q_des, self._q_des_min, self._q_des_max)
                v_des = np.where(outside, 0.0, v_des)
            d.ctrl[self.actuator_ids] = self._servo_ctrl(q_des, v_des)
            self._physics(1)
        self.q_des, self.v_des = q_des, v_des
        self.tau_applied = d.qfrc_actuator[self.dof_addresses].copy()
        force = d.actuator_force[self.actuator_ids]
        lo, hi = self._force_range[:, 0], self._force_range[:, 1]
        self.tau_clipped = self._force_limited & ((force <= lo) | (force >= hi))
        return self._after_step(warnings_before)

    def add_step_hook(self, hook: StepHook) -> None:
        """Call ``hook(plant)`` after every :meth:`step` (e.g. a :class:`VideoRecorder`)."""
        self._hooks.append(hook)

    def remove_step_hook(self, hook: StepHook) -> None:
        """Stop calling ``hook`` after each step (no error if it was not registered)."""
        if hook in self._hooks:
            self._hooks.remove(hook)

    # ------------------------------------------------------------------ gripper
    @property
    def has_gripper(self) -> bool:
        """Whether the tool is a parallel gripper the plant drives: two fingers on slide
        joints (:attr:`tool_joint_names`), each with a force-limited position servo whose
        joint coordinate is the finger's distance from the gripper's centre plane [m]."""
        return self._is_gripper()

    def _require_gripper(self) -> None:
        if not self.has_gripper:
            raise ConfigurationError(
                f"the plant's tool has no gripper: it needs two slide joints, each driven by a "
                f"force-limited position servo; its own joints are {self.tool_joint_names} "
                "(models/tools/gripper.xml is one)"
            )

    @property
    def gripper_max_force(self) -> float:
        """The largest grip force of one finger [N]: the servos' force limit in the file."""
        self._require_gripper()
        return float(np.min(np.abs(self._tool_force_range)))

    def gripper_range(self) -> tuple[float, float]:
        """The smallest and largest opening the finger joints allow [m]."""
        self._require_gripper()
        ranges = self.model.jnt_range[self._tool_joint_ids]
        return float(np.sum(ranges[:, 0])), float(np.sum(ranges[:, 1]))

    def set_gripper(self, width: float) -> None:
        """Move the fingers to an opening ``width`` [m], each to ``width / 2`` from the centre
        plane, with the servos' full force (:attr:`gripper_max_force`). Held until the next
        :meth:`set_gripper` or :meth:`grip`; :meth:`reset` sets the file's opening.

        Raises:
            ConfigurationError: no gripper, or a width outside :meth:`gripper_range`.
        """
        self._require_gripper()
        low, high = self.gripper_range()
        if not (math.isfinite(width) and low - 1e-12 <= width <= high + 1e-12):
            raise ConfigurationError(
                f"gripper width {width!r} m is outside the fingers' range [{low:g}, {high:g}] m"
            )
        a = self._tool_actuator_ids
        self.model.actuator_forcerange[a] = self._tool_force_range
        self.data.ctrl[a] = width / 2.0
        self.gripper_force_command = None

    def grip(self, force: float) -> None:
        """Close the fingers until they meet something, each pressing with ``force`` [N].

        Each finger's servo aims at the lowest target it accepts (its ``ctrlrange``, past the
        fingers' stop) with its force limited to ``force``: a finger on an object presses on it
        with exactly that force, as an electric gripper's force setting does. Held until the
        next :meth:`set_gripper` or :meth:`grip`.

        Raises:
            ConfigurationError: no gripper, or a force outside (0, :attr:`gripper_max_force`].
        """
        self._require_gripper()
        limit = self.gripper_max_force
        if not (math.isfinite(force) and 0.0 < force <= limit):
            raise ConfigurationError(f"grip force {force!r} N must be in (0, {limit:g}] N")
        a = self._tool_actuator_ids
        self.model.actuator_forcerange[a] = [-force, force]
        self.data.ctrl[a] = self.model.actuator_ctrlrange[a, 0]
        self.gripper_force_command = float(force)

    def gripper_width(self) -> float:
        """The fingers' measured opening [m]."""
        self._require_gripper()
        return float(np.sum(self.data.qpos[self.model.jnt_qposadr[self._tool_joint_ids]]))

    def finger_speeds(self) -> npt.NDArray[np.float64]:
        """Each finger's joint velocity, opening positive [m/s]."""
        self._require_gripper()
        return self.data.qvel[self.model.jnt_dofadr[self._tool_joint_ids]].copy()

    def finger_forces(self) -> npt.NDArray[np.float64]:
        """Each finger's drive force, closing positive [N] (at the last physics step)."""
        self._require_gripper()
        return -self.data.actuator_force[self._tool_actuator_ids].copy()

    # ------------------------------------------------------------------ sensing
    def tool_weight(self) -> npt.NDArray[np.float64]:
        """Static weight of everything below the sensor, as the sensor would read it.

        The bodies of the subtree rooted at the sensor's body (``tool0`` and the tool) have mass
        :math:`m` and centre of mass :math:`c` (MuJoCo's subtree mass and COM); their weight
        pulls on the flange with :math:`f = m g` at :math:`c`.

        Returns:
            ``[force; torque]`` in the sensor site frame, torque about the site origin [N, N·m].
        """
        self._require_sensor()
        self.kinematics()
        return np.array(self._tool_weight())

    def _tool_weight(self) -> list[float]:
        """:meth:`tool_weight` at the position stage already computed, as a list: 3-vectors in
        Python floats (numpy's per-call cost is most of the time on 3 entries); the same
        operations in the same order as numpy's ``Rᵀ @ x`` (summed over the rows in turn)."""
        xmat, site_position, com = self._sensor_rows
        R = xmat.tolist()  # row-major: R[3 j + i] is R_ji
        p, c = site_position.tolist(), com.tolist()
        v = self._views
        mass = float(v.body_subtreemass[self._sensor_body])
        weight = [mass * g for g in v.gravity.tolist()]
        f0, f1, f2 = weight
        t0, t1, t2 = _cross([c[0] - p[0], c[1] - p[1], c[2] - p[2]], weight)
        return [  # Rᵀ f, Rᵀ τ written out (a comprehension over both costs ~1 µs more)
            R[0] * f0 + R[3] * f1 + R[6] * f2,
            R[1] * f0 + R[4] * f1 + R[7] * f2,
            R[2] * f0 + R[5] * f1 + R[8] * f2,
            R[0] * t0 + R[3] * t1 + R[6] * t2,
            R[1] * t0 + R[4] * t1 + R[7] * t2,
            R[2] * t0 + R[5] * t1 + R[8] * t2,
        ]

    def wrench(
        self, frame: str | None = None, gravity_compensated: bool = False
    ) -> npt.NDArray[np.float64]:
        """Reading of the wrist force/torque sensor, ``[force; torque]`` [N, N·m].

        Sign convention (checked in tests/test_sim.py): the reading is the wrench that the
        bodies below the sensor (``tool0``, the tool, and through it whatever pushes on the
        tool) apply to the robot's flange (``link6``), like a real F/T sensor reporting the load
        on its tool side. It is the *negative* of MuJoCo's ``force``/``torque`` sensordata,
        which is the wrench the parent body (``link6``) applies to the sensor's body. A tool of
        mass :math:`m` hanging at rest reads :math:`m g`, pointing down; an environment pushing
        on the tool with a force :math:`F` adds :math:`+F` at rest. With
        :math:`M \\ddot q + h = \\tau - J^T F_{ext}` (DESIGN.md, :math:`F_{ext}` applied by the
        robot to the environment), the gravity-compensated static reading is
        :math:`-F_{ext}`. In motion the reading also holds the tool's inertial forces.

        Args:
            frame: frame the wrench is expressed in. ``None``: the sensor site (``ft_sensor``
                on the TX90): its axes, torque about its origin. A site name: force
                and torque rotated into that site's axes and the torque taken about its origin,
                :math:`\\tau_B = R_B^T (R_S \\tau_S + (p_S - p_B) \\times R_S f_S)`, with
                :math:`R_X`, :math:`p_X` the rotation (site axes to world) and position of
                site X in the world. ``"world"``: world axes, torque about the world origin.
            gravity_compensated: subtract the static weight of the tool
                (:meth:`tool_weight`), so a freely hanging tool at rest reads ≈ 0.

        Returns:
            The 6-vector ``[force; torque]`` in ``frame``.

        Raises:
            ConfigurationError: the plant has no wrist force/torque sensor.
            FrameNotFound: ``frame`` is not a site of the plant (the message lists them).
        """
        self._require_sensor()
        self.forward()
        d = self.data
        # MuJoCo's force/torque sensors give the wrench the parent (link6) applies to the
        # sensor's body (tool0 and its subtree): negate it to get the one applied to the flange.
        sensed = self._views.sensordata[self._wrench_index]
        if gravity_compensated:  # forward() computed the position stage tool_weight reads
            reading = np.array(
                [-s - w for s, w in zip(sensed.tolist(), self._tool_weight(), strict=True)]
            )
        else:
            reading = -sensed
        if frame is None or frame == self.sensor_site:
            return reading
        p_S = d.site_xpos[self._sensor_site]
        R_S = d.site_xmat[self._sensor_site].reshape(3, 3)
        p_B, R_B = _site_pose(self.model, d, frame)
        force_world = R_S @ reading[:3]
        torque_world = R_S @ reading[3:] + _cross((p_S - p_B).tolist(), force_world.tolist())
        return np.concatenate([R_B.T @ force_world, R_B.T @ torque_world])

    # ------------------------------------------------------------------ display
    def viewer(self) -> Any:
        """Open MuJoCo's passive viewer on this plant (synced after every :meth:`step`).

        Returns:
            The viewer handle (``mujoco.viewer.Handle``); the same one if already open.

        Raises:
            ConfigurationError: no display ($DISPLAY and $WAYLAND_DISPLAY are unset).
        """
        if not has_display():
            raise ConfigurationError(
                "no display: $DISPLAY and $WAYLAND_DISPLAY are unset, so MuJoCo's viewer "
                "cannot open; run headless (render=False) and record a VideoRecorder instead"
            )
        if self._viewer is None or not self._viewer.is_running():
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        return self._viewer

    def close(self) -> None:
        """Close the viewer, if open."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __repr__(self) -> str:
        return (
            f"MujocoPlant({self.description.name!r}, control_dt={self.control_dt}, "
            f"physics_dt={self.physics_dt}, t={self.time:.4f})"
        )


# ---------------------------------------------------------------------------------- video
class VideoRecorder:
    """Record an mp4 of a plant, offscreen, at a fixed frame rate.

    The recorder registers itself as a step hook of the plant: after each
    :meth:`MujocoPlant.step` it writes as many frames as video periods have elapsed (the same
    image repeated when the control period is longer than a frame), so the video plays in
    simulated real time whatever the control rate. The first frame shows the state when the
    recorder is created, so after a duration :math:`T` the file holds
    :math:`\\lfloor T \\cdot \\text{fps} \\rfloor + 1` frames. Rendering uses
    ``mujoco.Renderer`` with the backend of :func:`ensure_offscreen_gl`; writing uses imageio's
    ffmpeg (H.264). It draws in the process that simulates (the simulation waits for each
    picture); :class:`wbcf.video.VideoFrames`, a hook of the closed loop, draws the same
    pictures in a worker process instead.

    Args:
        plant: the plant to film.
        path: output file (``.mp4``); its folder is created if needed.
        fps: frame rate [1/s].
        width: image width [px], even.
        height: image height [px], even.
        camera: a camera name or id of the plant model, or None for MuJoCo's default free
            camera.
        look: how the pictures are drawn (:class:`wbcf.video.Look`; default
            :data:`wbcf.video.SOFTWARE`, as :class:`wbcf.video.VideoFrames`).

    Raises:
        ConfigurationError: bad fps or size, or no offscreen GL backend.
        NotFoundError: ``camera`` is not a camera of the model (the message lists them).

    Example:
        >>> with VideoRecorder(plant, "out.mp4", camera="overview"):  # doctest: +SKIP
        ...     for _ in range(500):
        ...         plant.step(tau)
    """

    def __init__(
        self,
        plant: MujocoPlant,
        path: str | os.PathLike[str],
        fps: float = 30,
        width: int = 640,
        height: int = 480,
        camera: str | int | None = None,
        look: Look | None = None,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ConfigurationError(f"fps must be finite and > 0, got {fps!r}")
        for name, value in (("width", width), ("height", height)):
            if int(value) != value or value <= 0 or value % 2:
                raise ConfigurationError(f"{name} must be a positive even integer, got {value!r}")
        self.plant = plant
        self.path = Path(path)
        self.fps = float(fps)
        self.width, self.height = int(width), int(height)
        self.camera = self._camera_id(camera)
        self.frames_written = 0
        ensure_offscreen_gl()
        from wbcf.video import SOFTWARE, writer

        self.look = SOFTWARE if look is None else look
        self._renderer = self.look.renderer(plant.model, self.width, self.height)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = writer(self.path, self.fps, self.look.encoder)
        self._t0 = plant.time
        self._t_last = plant.time
        self._closed = False
        self._write_due()
        plant.add_step_hook(self._on_step)

    def _camera_id(self, camera: str | int | None) -> int:
        m = self.plant.model
        names = [m.camera(i).name for i in range(m.ncam)]
        if camera is None:
            return -1
        if isinstance(camera, str):
            cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam < 0:
                raise NotFoundError(camera, names, where="the plant's cameras")
            return int(cam)
        if not -1 <= int(camera) < m.ncam:
            raise NotFoundError(str(camera), names, where="the plant's cameras")
        return int(camera)

    def _write_due(self) -> None:
        due = math.floor((self.plant.time - self._t0) * self.fps + 1e-6) + 1
        if due <= self.frames_written:
            return
        self.plant.forward()
        self._renderer.update_scene(self.plant.data, camera=self.camera)
        image = self._renderer.render()
        while self.frames_written < due:
            self._writer.append_data(image)
            self.frames_written += 1

    def _on_step(self, plant: MujocoPlant) -> None:
        if plant.time < self._t_last:  # the plant was reset: continue the video from here
            self._t0 = plant.time - self.frames_written / self.fps
        self._t_last = plant.time
        self._write_due()

    def close(self) -> None:
        """Stop recording and finish the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self.plant.remove_step_hook(self._on_step)
        self._writer.close()
        self._renderer.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


__all__ = [
    "MujocoPlant",
    "PlantState",
    "VideoRecorder",
    "ensure_offscreen_gl",
    "has_display",
]
