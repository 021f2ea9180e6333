"""Visual servoing as an operational task of the stack: 6DVS, IBVS, PBVS or 2½D (ch. 5-6).

The task regulates the visual features s of a marker on the robot, measured by an
uncalibrated eye-to-hand stereo rig, so that constraints above it in the stack (joint limits,
collision avoidance) keep their priority over it.

* features, Jacobian and drift come from a :class:`~wbcf.vision.FeatureTracker`: the latest
  frame (30 Hz, late) carried forward with the kinematics, :math:`J = L(T)\\,
  \\mathrm{blockdiag}(\\hat R_{C_l}^b, \\hat R_{C_l}^b)\\,J_{marker}(q)` with the estimated rig
  rotation, :math:`\\dot J\\dot q` by a central difference of J along :math:`\\dot q` on the
  configuration manifold (not over the tick);
* the reference is the nominal visual reference with the second-order sliding surface
  (5.55-5.58, :class:`~wbcf.vision.SlidingReference`) closed by a damping of the extended error
  :math:`S_e = \\dot s - \\dot s_r` in feature space,

  .. math::

      \\ddot x^* = \\ddot s_r - k_v (\\dot s - \\dot s_r),

  the acceleration-level counterpart of the torque law :math:`-K_d \\hat S_q` (5.63); with
  :math:`k_1 = k_2 = 0` and :math:`S_d` decayed it is a PD law with stiffness
  :math:`k_v k_p` and damping :math:`k_v + k_p`;
* while the marker (or the target marker) is not seen, the task holds: :math:`\\ddot x^* =
  -k_{hold}\\,\\dot s` (damping to zero velocity, the pose the robot has); when it is seen
  again the sliding reference restarts from rest.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf import checks
from wbcf.robot import Robot
from wbcf.tasks.task import Array, Kinematics, Options, Task, TaskTerms
from wbcf.vision.control import (
    NominalReference,
    SlidingGains,
    SlidingReference,
    VisualTarget,
    checked_target,
    tracked_target,
)
from wbcf.vision.sensor import StereoFrame
from wbcf.vision.tracking import FeatureTracker, TrackedFeatures

if TYPE_CHECKING:
    from typing_extensions import Unpack


class VisualServoTask(Task):
    """Drive the marker's visual features to desired ones (a visual-servoing scheme as a task).

    Feed it every tick, before the controller's step, with :meth:`set_measurement` (the
    sensor's latest frame and the time). The desired features are set with
    :meth:`set_target` / :meth:`set_target_pose`, or come from a target marker seen in the
    same frames (``FeatureTracker(target=...)``).

    Args:
        tracker: the visual features of the robot's marker (scheme, rig model, rotation
            estimate).
        gains: the nominal reference's gains and the feature damping ``kv`` (default
            :class:`~wbcf.vision.SlidingGains`: kp = 1 /s, k1 = 0.5 /s, kv = 10 /s).
        dt: control period [s], used for the first tick (later ticks use the time between
            measurements); None (the default) takes the controller's when its stack is bound
            (a dt given must be the controller's).
        options: weight (inside its level, scalar or one per feature), name (unique in a
            stack, default ``"visual_servo:<scheme>"``); the law's gains are ``gains``.

    Attributes:
        holding: whether the last tick held the pose (marker or target not seen).
        state: the last :class:`~wbcf.vision.TrackedFeatures` (None before the first frame).
        nominal: the last nominal reference (None while holding).
        camera: the name of the rig that measures it, in a task graph (None outside one).
    """

    options = Options
    uses_dt = True

    def __init__(
        self,
        tracker: FeatureTracker,
        *,
        gains: SlidingGains | None = None,
        dt: float | None = None,
        **options: Unpack[Options],
    ) -> None:
        self.tracker = checks.instance(
            "VisualServoTask tracker", tracker, FeatureTracker, "a wbcf.vision.FeatureTracker"
        )
        self.gains = (
            SlidingGains()
            if gains is None
            else checks.instance(
                "VisualServoTask gains", gains, SlidingGains, "a wbcf.vision.SlidingGains"
            )
        )
        self.dim = tracker.scheme.dim
        self._kv = self.gains.arrays(self.dim)["kv"]
        self.sliding = SlidingReference(self.gains, self.dim)
        super().__init__(rows=self.dim, **options)
        self.dt = self._period(dt)
        self.target: VisualTarget | None = None
        self.holding = True
        self.state: TrackedFeatures | None = None
        self.nominal: NominalReference | None = None
        self._t_last: float | None = None
        self._step = self.dt
        self._desired_pose: pin.SE3 | None = None
        self._aim: VisualTarget | None = None  # this tick's desired features (kinematics)
        self.camera: str | None = None

    def _take_period(self, dt: float) -> None:
        super()._take_period(dt)
        if self._t_last is None:  # the first tick's step, until measurements time it
            self._step = self.dt

    def default_name(self) -> str:
        return f"visual_servo:{self.tracker.scheme.name}"

    # ------------------------------------------------------------------ inputs
    def set_measurement(self, frame: StereoFrame | None, t: float) -> None:
        """The sensor's latest frame (None before the first) and the current time [s]."""
        t = checks.number(f"task {self.name!r} time t", t, checks.ANY.with_unit("s"))
        checks.instance(
            f"task {self.name!r} frame", frame, (StereoFrame, type(None)), "a StereoFrame or None"
        )
        if self._t_last is not None and t > self._t_last:
            self._step = t - self._t_last
        self._t_last = t
        self.tracker.set_measurement(frame, t)

    def set_target(
        self,
        features: npt.ArrayLike,
        velocity: npt.ArrayLike | None = None,
        acceleration: npt.ArrayLike | None = None,
        restart: bool | None = None,
    ) -> None:
        """Desired features, with their velocity and acceleration for tracking.

        Args:
            features, velocity, acceleration: :math:`s_d, \\dot s_d, \\ddot s_d` (scheme units).
            restart: restart the sliding reference (default: for a new set-point, i.e. when
                no velocity is given and the features changed).
        """
        self.target, restart = checked_target(
            self.dim, features, velocity, acceleration, self.target, restart, f"task {self.name!r}"
        )
        self._desired_pose = None
        if restart:
            self.sliding.reset()

    def set_target_pose(self, transform_marker_to_left: pin.SE3) -> None:
        """Desired features of a marker pose in the left camera frame (a set-point)."""
        self.set_target(self.tracker.scheme.from_pose(transform_marker_to_left))
        self._desired_pose = transform_marker_to_left.copy()

    def desired_pose_left(self) -> pin.SE3 | None:
        """The marker's desired pose in the left camera frame: the set-point of
        :meth:`set_target_pose`, or the target marker's last measured pose times the offset;
        None if neither (features set directly)."""
        if self.tracker.target is not None:
            return self.tracker.target_pose_left
        return self._desired_pose

    def pose_error(self) -> npt.NDArray[np.float64] | None:
        """The marker's pose error as the rig measures it: position minus desired position
        [m], then :math:`\\log(R R_d^T)` [rad], both in the left camera frame; None before a
        frame or without a desired pose."""
        desired = self.desired_pose_left()
        if self.state is None or desired is None:
            return None
        pose = self.state.pose_left
        return np.concatenate(
            (
                np.asarray(pose.translation - desired.translation),
                pin.log3(np.asarray(pose.rotation) @ np.asarray(desired.rotation).T),
            )
        )

    def carry_over(self, previous: Task) -> None:
        """Take over the tracker's frames and the sliding reference of the task of the phase
        before (same name, marker, scheme and camera): no wait for a new frame."""
        assert isinstance(previous, VisualServoTask)
        same = (
            previous.tracker.marker.name == self.tracker.marker.name
            and previous.tracker.scheme.name == self.tracker.scheme.name
            and previous.tracker.target == self.tracker.target
            and previous.camera == self.camera
        )
        if same:
            self.tracker.take_over(previous.tracker)
            self.state, self.holding, self._t_last = (
                previous.state,
                previous.holding,
                previous._t_last,
            )
            self._step = previous._step

    # ------------------------------------------------------------------ terms
    def compute(self, robot: Robot) -> TaskTerms:
        """Track the marker's features to this tick (:meth:`kinematics` and
        :meth:`reference` read them); before a frame with the marker, hold the joints."""
        self.state = self.tracker.update(robot)
        if self.state is None:  # no frame with the marker yet: damp the joints to rest
            self._enter_hold()
            v = robot.v
            return TaskTerms(
                name=self.name,
                J=np.eye(robot.nv),
                drift=np.zeros(robot.nv),
                acc_ref=-self.gains.hold_kd * v,
                error=np.zeros(robot.nv),
                velocity=v.copy(),
                weight=np.ones(robot.nv),
            )
        return super().compute(robot)

    def kinematics(self, robot: Robot) -> Kinematics:
        """The features' Jacobian, drift and error s_d ⊖ s of the state :meth:`compute`
        tracked (zero error without desired features)."""
        state = self.state
        if state is None:
            raise RuntimeError(f"task {self.name!r}: kinematics is read through compute(robot)")
        self._aim = tracked_target(self.tracker, state, self.target)
        error = (
            np.zeros(self.dim)
            if self._aim is None
            else self.tracker.scheme.difference(self._aim.features, state.s)
        )
        return Kinematics(state.J, state.drift, error, velocity=state.velocity)

    def reference(self, k: Kinematics, velocity: Array) -> Array:
        """ẍ* = s̈_r − k_v (ṡ − ṡ_r) of the sliding reference while the marker and its
        target are seen; −k_hold ṡ (hold) otherwise."""
        target, state = self._aim, self.state
        if target is None or state is None or not state.seen:
            self._enter_hold()
            return -self.gains.hold_kd * velocity
        self.holding = False
        rate = velocity if target.velocity is None else velocity - target.velocity
        J = k.J
        projector = J @ np.linalg.pinv(J) if J.shape[0] > J.shape[1] else None
        ref = self.sliding.step(
            -k.error, rate, self._step, target.velocity, target.acceleration, projector
        )
        self.nominal = ref
        return ref.acceleration - self._kv * (velocity - ref.velocity)

    def _enter_hold(self) -> None:
        if not self.holding:
            self.sliding.reset()
        self.holding = True
        self.nominal = None

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {self.tracker.scheme.name}, {self.dim} rows)"


__all__ = ["VisualServoTask"]
