"""From stereo frames at 30 Hz to visual features, Jacobian and drift at every control tick.

The rig delivers a frame every 1/30 s, one frame late; the controller ticks at 500 Hz. Between
frames the marker's pose in the left camera is carried forward with the robot's own
kinematics: the marker is rigidly fixed to the flange, so with :math:`T^{b}_{m}(q)` its pose in
the base frame from forward kinematics and :math:`\\hat T^{C_l}_m = (\\hat R, \\hat p)` the
pose measured in a frame captured when the robot was at :math:`q_c`,

.. math::

    R^{C_l}_m(q) = \\hat R^{C_l}_b\\, R^b_m(q), \\qquad
    p^{C_l}_m(q) = \\hat p + \\hat R^{C_l}_b\\,(p^b_m(q) - p^b_m(q_c)), \\qquad
    \\hat R^{C_l}_b = \\hat R\\, R^b_m(q_c)^T

(the relative motion since the capture, in the marker's own frame). This needs neither the
rig's pose nor the online rotation estimate: it compensates the latency and the frame period
exactly when the kinematics are right. The features are the model features of that pose plus
what the measurement has that the pose does not explain (for IBVS, the measured pixels minus
those of the fitted pose): :math:`s = f(T^{C_l}_m(q)) + (s_{meas} \\ominus f(\\hat T^{C_l}_m))`.
With ``smoothing`` the three (:math:`\\hat p`, :math:`\\hat R^{C_l}_b`, the residual) are
filtered from frame to frame (a complementary filter: prediction by the kinematics, correction
by the measurement).

The Jacobian is the scheme's :math:`L` times the robot's, through the *estimated* rotation
:math:`\\hat R_{C_l}^b` (5.61): :math:`J = L(T)\\,\\mathrm{blockdiag}(\\hat R, \\hat R)\\,
J_{marker}(q)`. :math:`\\hat R` comes from an online :class:`~wbcf.vision.RigRotationEstimator`
(fed with the marker centre, triangulated and from forward kinematics, at every complete
frame) once it has an estimate, from an initial guess before.

:math:`\\dot J` is the derivative of :math:`J(q(t))` along the current joint velocity, by a
central difference on the configuration manifold (``pin.integrate``) with the measurement held
fixed, :math:`\\dot J \\approx [J(q \\oplus h\\dot q) - J(q \\ominus h\\dot q)] / 2h` with
:math:`h\\lVert\\dot q\\rVert` = ``step`` rad: exact to :math:`O(h^2)`, and free of the
measurement noise (it is not a difference over the tick). The drift is :math:`\\dot J \\dot q`;
the feature velocity is the same central difference of the predicted features (the rate a
differentiator of the measured features would see, without its noise).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError
from wbcf.robot import Robot
from wbcf.vision.calibration import RigRotationEstimator
from wbcf.vision.geometry import skew
from wbcf.vision.pose import refine_stereo_pose
from wbcf.vision.schemes import FeatureScheme
from wbcf.vision.sensor import Marker, MarkerView, StereoFrame

Array = npt.NDArray[np.float64]
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, eq=False)
class TrackedFeatures:
    """The visual state at one control tick.

    Attributes:
        s: the features now (measured, carried forward with the kinematics), shape (dim,).
        J: :math:`\\partial s / \\partial q` with the estimated rig rotation, (dim, nv).
        J_dot: :math:`\\dot J` along the current joint velocity, (dim, nv).
        drift: :math:`\\dot J \\dot q`, (dim,).
        velocity: :math:`\\dot s`, rate of the predicted features, (dim,).
        marker_seen: the robot's marker is seen in a recent frame.
        target_seen: the target marker is seen in a recent frame (None without a target).
        age: time since the capture of the frame the features come from [s].
        pose_left: the marker's (predicted) pose in the left camera frame (marker to left).
        target_features: the desired features given by the target marker, or None.
        R_base_to_left: :math:`\\hat R_{C_l}^b` used in J.
        estimated: whether :math:`\\hat R` comes from the online estimate (not the guess).
    """

    s: Array
    J: Array
    J_dot: Array
    drift: Array
    velocity: Array
    marker_seen: bool
    target_seen: bool | None
    age: float
    pose_left: pin.SE3
    target_features: Array | None
    R_base_to_left: Array
    estimated: bool

    @property
    def seen(self) -> bool:
        """The marker, and the target if there is one, are seen."""
        return self.marker_seen and self.target_seen is not False


@dataclass(frozen=True, eq=False)
class _Measurement:
    t_capture: float
    position: Array  # marker centre in the left frame at the capture (filtered)
    rotation: Array  # R_left_base: measured marker rotation times R_base_marker(q_c)ᵀ (filtered)
    base_position: Array  # marker centre in the base at the capture (kinematics)
    residual: Array  # s_meas ⊖ f(measured pose): what the pose does not explain (IBVS pixels)

    def pose(self, base_pose: pin.SE3) -> pin.SE3:
        """The marker's pose in the left frame when its kinematic pose is ``base_pose``."""
        R = self.rotation
        return pin.SE3(
            R @ np.asarray(base_pose.rotation),
            self.position + R @ (np.asarray(base_pose.translation) - self.base_position),
        )


class FeatureTracker:
    """Visual features, their Jacobian and drift at every tick, from frames at the camera rate.

    Call :meth:`set_measurement` every tick with the sensor's latest frame (the same frame may
    come many times; it is processed once), then :meth:`update` after ``robot.update``.

    Args:
        scheme: the feature set (and the controller's rig model).
        marker: the marker on the robot.
        R_base_to_left: initial guess of :math:`R_{C_l}^b` (maps base coordinates to left-camera
            coordinates), used until the estimator has an estimate (always, without one).
        estimator: the online rotation estimate (4.40-4.43), or None to keep the guess.
        target: name of a marker whose pose gives the desired features, or None.
        target_offset: the desired pose of the robot's marker in the target marker's frame
            (maps robot-marker coordinates to target coordinates); identity if omitted.
        max_age: a marker last seen in a frame captured longer ago than this counts as not
            seen [s].
        history: how long the kinematic poses are kept to match frames' capture times [s].
        step: the configuration step of the central differences [rad].
        refine: refine each measured marker pose by its reprojection error in both images
            (:func:`~wbcf.vision.pose.refine_stereo_pose`) rather than keep the fit to the
            triangulated corners.
        smoothing: time constant of a complementary filter [s]: at each frame the previous
            estimate of the marker pose, carried to the capture by the kinematics, moves toward
            the measurement by :math:`1 - e^{-\\Delta t/\\tau}` (position, rotation offset
            :math:`R^{C_l}_b`, feature residual). 0 uses each frame as it is. Against pixel
            noise: with 1 px an 8 cm marker 1.4 m away has its centre measured to about 7 mm
            and its orientation to about 11° RMS per frame. The filter restarts after the
            marker was not seen.
        feed_estimator: give the estimator the pairs this tracker measures (False when
            something else feeds it, e.g. a task graph's camera, which feeds it in every
            phase).

    Raises:
        ConfigurationError: neither a guess nor an estimator.
    """

    def __init__(
        self,
        scheme: FeatureScheme,
        marker: Marker,
        *,
        R_base_to_left: npt.ArrayLike | None = None,
        estimator: RigRotationEstimator | None = None,
        target: str | None = None,
        target_offset: pin.SE3 | None = None,
        max_age: float = 0.2,
        history: float = 1.0,
        step: float = 1e-5,
        refine: bool = True,
        smoothing: float = 0.0,
        feed_estimator: bool = True,
    ) -> None:
        if marker.frame is None:
            raise ConfigurationError(f"marker {marker.name!r} must be fixed to a robot frame")
        if R_base_to_left is None and estimator is None:
            raise ConfigurationError(
                "FeatureTracker needs a guess of R_base_to_left, an estimator, or both"
            )
        guess = None
        if R_base_to_left is not None:
            guess = np.asarray(R_base_to_left, dtype=np.float64)
            if guess.shape != (3, 3):
                raise ShapeError(f"R_base_to_left: expected (3, 3), got {guess.shape}")
        for name, value in (("max_age [s]", max_age), ("history [s]", history), ("step", step)):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(smoothing) and smoothing >= 0.0):
            raise ConfigurationError(f"smoothing must be finite and >= 0 [s], got {smoothing!r}")
        self.refine = bool(refine)
        self.feed_estimator = bool(feed_estimator)
        self.smoothing = float(smoothing)
        self.scheme = scheme
        self.marker = marker
        self.guess = guess
        self.estimator = estimator
        self.target = target
        self.target_offset = pin.SE3.Identity() if target_offset is None else target_offset
        self.max_age = float(max_age)
        self.history = float(history)
        self.step = float(step)
        self._model: pin.Model | None = None
        self._data: pin.Data | None = None
        self._fid = -1
        self.reset()

    def reset(self) -> None:
        """Forget the measurements and the pose history (not the estimator)."""
        self._t = 0.0
        self._frame: StereoFrame | None = None
        self._processed: StereoFrame | None = None
        self._poses: deque[tuple[float, pin.SE3]] = deque()
        self._measurement: _Measurement | None = None
        self._marker_seen_at = -math.inf
        self._marker_complete = False
        self._target_features: Array | None = None
        self.target_pose_left: pin.SE3 | None = None
        self._target_seen_at = -math.inf
        self._target_complete = False

    def take_over(self, previous: FeatureTracker) -> None:
        """Continue from another tracker's frames and pose history (same marker and scheme):
        a task of a new phase that replaces one of the phase before."""
        for key in (
            "_t",
            "_frame",
            "_processed",
            "_measurement",
            "_marker_seen_at",
            "_marker_complete",
            "_target_features",
            "target_pose_left",
            "_target_seen_at",
            "_target_complete",
        ):
            setattr(self, key, getattr(previous, key))
        self._poses = deque(previous._poses)

    # ------------------------------------------------------------------ inputs
    def set_measurement(self, frame: StereoFrame | None, t: float) -> None:
        """The sensor's latest frame (or None before the first) and the current time [s]."""
        self._frame = frame
        self._t = float(t)

    @property
    def time(self) -> float:
        """The time given with the last measurement [s]."""
        return self._t

    @property
    def last_capture_time(self) -> float | None:
        """Capture time of the frame the features come from [s], None before the first."""
        return None if self._measurement is None else self._measurement.t_capture

    @property
    def R_base_to_left(self) -> Array:
        """:math:`\\hat R_{C_l}^b` in use: the online estimate once there is one, else the guess."""
        if self.estimator is not None and self.estimator.R_base_to_left is not None:
            return self.estimator.R_base_to_left
        if self.guess is None:
            raise ConfigurationError(
                "no estimate of R_base_to_left yet and no guess: give R_base_to_left"
            )
        return self.guess

    @property
    def estimated(self) -> bool:
        return self.estimator is not None and self.estimator.estimate is not None

    # ------------------------------------------------------------------ kinematics
    def _bind(self, robot: Robot) -> None:
        if self._model is not robot.model:
            self._model = robot.model
            self._data = robot.model.createData()
            assert self.marker.frame is not None
            self._fid = robot.frame_id(self.marker.frame)

    def _kinematics(self, q: Array) -> tuple[pin.SE3, Array]:
        """Marker pose in the base and its world-aligned Jacobian at q (own pinocchio data)."""
        model, data = self._model, self._data
        assert model is not None and data is not None
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, self._fid)
        T_f = data.oMf[self._fid]
        J = pin.getFrameJacobian(model, data, self._fid, _WORLD_ALIGNED)
        return T_f * self.marker.placement, self._marker_jacobian(J, T_f)

    def _marker_jacobian(self, J_frame: Array, T_frame: pin.SE3) -> Array:
        r = np.asarray(T_frame.rotation) @ self.marker.placement.translation
        return np.vstack((J_frame[:3] - skew(r) @ J_frame[3:], J_frame[3:]))

    def _pose_at(self, t: float) -> pin.SE3:
        best = min(self._poses, key=lambda entry: abs(entry[0] - t))
        return best[1]

    # ------------------------------------------------------------------ frames
    def measure(self, view: MarkerView) -> tuple[pin.SE3, Array] | None:
        """The marker's pose in the left frame and its features, as this tracker measures them
        from one view (None if a corner is not seen): the fit to the triangulated corners,
        refined by the reprojection error if ``refine``. Desired features taught by showing
        must come from the same measurement (with a wrong rig model, two estimators of the
        pose disagree)."""
        if not view.complete:
            return None
        scheme = self.scheme
        pose = view.pose_in_left(scheme.rig)
        if pose is None:
            return None
        if self.refine:
            pose = refine_stereo_pose(
                scheme.rig, self.marker, view.pixels_left, view.pixels_right, pose
            ).pose
        features = scheme.from_view(view, pose)
        return None if features is None else (pose, features)

    def _target_pose(self, view: MarkerView) -> pin.SE3 | None:
        if not view.complete:
            return None
        pose = view.pose_in_left(self.scheme.rig)
        if pose is not None and self.refine:
            pose = refine_stereo_pose(
                self.scheme.rig, view.marker, view.pixels_left, view.pixels_right, pose
            ).pose
        return pose

    def _process(self, frame: StereoFrame) -> None:
        view = frame.views.get(self.marker.name)
        base_pose = self._pose_at(frame.t_capture)
        recent = self._marker_complete and frame.t_capture - self._marker_seen_at <= self.max_age
        self._marker_complete = False
        scheme = self.scheme
        measured = None if view is None else self.measure(view)
        if measured is not None:
            pose, features = measured
            position = np.array(pose.translation)
            rotation = np.asarray(pose.rotation) @ np.asarray(base_pose.rotation).T
            residual = scheme.difference(features, scheme.from_pose(pose))
            base_position = np.array(base_pose.translation)
            previous = self._measurement
            if self.smoothing > 0.0 and previous is not None and recent:
                # complementary filter: the previous estimate carried to this capture by
                # the kinematics, pulled toward the measurement
                dt = max(frame.t_capture - previous.t_capture, 0.0)
                a = 1.0 - math.exp(-dt / self.smoothing)
                predicted = previous.pose(base_pose)
                position = predicted.translation + a * (position - predicted.translation)
                step = pin.log3(previous.rotation.T @ rotation)
                rotation = previous.rotation @ pin.exp3(a * step)
                residual = previous.residual + a * (residual - previous.residual)
            self._measurement = _Measurement(
                frame.t_capture, position, rotation, base_position, residual
            )
            self._marker_complete = True
            self._marker_seen_at = frame.t_capture
            if self.estimator is not None and self.feed_estimator:
                self.estimator.add(pose.translation, base_pose.translation)
        if self.target is not None:
            self._target_complete = False
            tview = frame.views.get(self.target)
            tpose = None if tview is None else self._target_pose(tview)
            if tpose is not None:
                self.target_pose_left = tpose * self.target_offset
                self._target_features = scheme.from_pose(self.target_pose_left)
                self._target_complete = True
                self._target_seen_at = frame.t_capture

    # ------------------------------------------------------------------ per tick
    def update(self, robot: Robot) -> TrackedFeatures | None:
        """The visual state at the robot's current state (call after ``robot.update``).

        Returns:
            None until a frame with the marker complete has arrived; the state otherwise.
        """
        self._bind(robot)
        t = self._t
        base_now = self.marker.transform_to_world(robot)
        self._poses.append((t, base_now.copy()))
        while self._poses and self._poses[0][0] < t - self.history:
            self._poses.popleft()
        if self._frame is not None and self._frame is not self._processed:
            self._processed = self._frame
            self._process(self._frame)
        m = self._measurement
        if m is None:
            return None
        scheme = self.scheme
        R = self.R_base_to_left
        G = np.zeros((6, 6))
        G[:3, :3] = R
        G[3:, 3:] = R

        def features_at(base_pose: pin.SE3) -> tuple[pin.SE3, Array]:
            pose = m.pose(base_pose)
            return pose, scheme.from_pose(pose) + m.residual

        pose_now, s = features_at(base_now)
        J = scheme.jacobian(pose_now) @ G @ self.marker.jacobian(robot)
        v = robot.v
        speed = float(np.linalg.norm(v))
        if speed > 1e-12:
            h = self.step / speed
            model = robot.model
            ends = []
            for sign in (1.0, -1.0):
                base_pose, J_marker = self._kinematics(pin.integrate(model, robot.q, sign * h * v))
                pose, s_end = features_at(base_pose)
                ends.append((scheme.jacobian(pose) @ G @ J_marker, s_end))
            J_dot = (ends[0][0] - ends[1][0]) / (2.0 * h)
            velocity = scheme.difference(ends[0][1], ends[1][1]) / (2.0 * h)
        else:
            J_dot = np.zeros_like(J)
            velocity = np.zeros(scheme.dim)
        marker_seen = self._marker_complete and t - self._marker_seen_at <= self.max_age + 1e-12
        target_seen = None
        if self.target is not None:
            target_seen = self._target_complete and t - self._target_seen_at <= self.max_age + 1e-12
        return TrackedFeatures(
            s=s,
            J=J,
            J_dot=J_dot,
            drift=J_dot @ v,
            velocity=velocity,
            marker_seen=marker_seen,
            target_seen=target_seen,
            age=t - m.t_capture,
            pose_left=pose_now,
            target_features=self._target_features,
            R_base_to_left=R,
            estimated=self.estimated,
        )


__all__ = ["FeatureTracker", "TrackedFeatures"]
