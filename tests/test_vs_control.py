"""6DVS control (§5.5-5.6): the nominal reference, the tracker, regulation and tracking.

Scene (:mod:`wbcf.vision.scenario`): the TX90 in MuJoCo, an 8 cm marker on a bracket beside the
flange (face along the flange's y axis), a 640×480 stereo pair (f = 800 px, baseline 0.25 m)
at 30 Hz delivering one frame late, noise-free here. The rig faces the goal: its left camera
1.4 m along the marker's normal and 0.3 m higher, looking at the marker centre — for §5.6.2
(W_bd = [0, −0.7, 0.5, 3.0, π/4, 2.2], the flange's pose) that is the left camera at
(1.097, 0.309, 0.971) m. The controller knows neither the rig's pose nor its rotation except
through :math:`\\hat R_{C_l}^b` (exact here; see test_vs_robustness for errors).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.errors import ConfigurationError
from wbcf.vision import (
    AdaptiveTorqueLaw,
    FeatureTracker,
    SlidingGains,
    SlidingReference,
    VisualServoController,
    make_scheme,
)
from wbcf.vision.scenario import (
    MARKER_PLACEMENT,
    VIRTUAL,
    VisionScene,
    inverse_kinematics,
    path_straightness,
    pose_from_euler,
    rig_facing,
    rotation_angle,
    simulate,
    tracking_trajectory,
)

from .helpers import regulation_scene, six_dvs_controller

SCHEMES = ("6dvs", "ibvs", "pbvs", "2.5d")


# ---------------------------------------------------------------------------------- reference
def test_sliding_reference_starts_on_the_surface_and_decays_along_a_line() -> None:
    """A double integrator Ẅ = Ẅ_r − k_v(Ẇ − Ẇ_r) from rest: S_δ(t0) = 0, and the error stays
    on the line through ΔW(t0) (its direction never changes) while it decays."""
    gains = SlidingGains(kp=1.5, k1=0.5, k2=0.2, kappa=3.0, mu=2.0)
    ref = SlidingReference(gains, 3)
    dW0 = np.array([0.3, -0.2, 0.5])
    W, Wdot, dt = dW0.copy(), np.zeros(3), 1e-3
    first = None
    worst_angle = 0.0
    for _ in range(8000):
        r = ref.step(W, Wdot, dt)
        first = first if first is not None else r
        Wddot = r.acceleration - 20.0 * (Wdot - r.velocity)
        Wdot = Wdot + dt * Wddot
        W = W + dt * Wdot
        cosine = float(W @ dW0) / (np.linalg.norm(W) * np.linalg.norm(dW0) + 1e-300)
        if np.linalg.norm(W) > 1e-6:
            worst_angle = max(worst_angle, math.acos(min(1.0, cosine)))
    assert first is not None
    np.testing.assert_allclose(first.S_delta, 0.0, atol=1e-15)
    np.testing.assert_allclose(first.velocity, 0.0, atol=1e-15)  # starts from rest
    assert np.linalg.norm(W) < 1e-3 * np.linalg.norm(dW0)
    assert worst_angle < 1e-3, worst_angle


def test_sliding_reference_acceleration_is_the_derivative_of_its_velocity() -> None:
    gains = SlidingGains(kp=1.0, k1=0.7, k2=0.3, kappa=2.0, mu=5.0)
    ref = SlidingReference(gains, 2)
    dt = 1e-4
    t = np.arange(0.0, 2.0, dt)
    error = np.column_stack((np.sin(3 * t), 0.2 * t**2))
    rate = np.column_stack((3 * np.cos(3 * t), 0.4 * t))
    velocity, acceleration = [], []
    for e, r in zip(error, rate, strict=True):
        out = ref.step(e, r, dt)
        velocity.append(out.velocity)
        acceleration.append(out.acceleration)
    v, a = np.array(velocity), np.array(acceleration)
    numeric = np.gradient(v, dt, axis=0)
    np.testing.assert_allclose(numeric[5:-5], a[5:-5], atol=5e-3 * np.abs(a).max())


def test_gains_are_validated() -> None:
    with pytest.raises(ConfigurationError, match="kp"):
        SlidingReference(SlidingGains(kp=0.0), 6)
    with pytest.raises(ConfigurationError, match="hold_kd"):
        SlidingGains(hold_kd=-1.0).arrays(6)


# ---------------------------------------------------------------------------------- tracker
@pytest.fixture(scope="module")
def regulation() -> tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray]:
    return regulation_scene()


@pytest.mark.parametrize("name", SCHEMES)
def test_tracker_jacobian_drift_and_velocity_match_finite_differences(
    name: str,
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
    rng: np.random.Generator,
) -> None:
    """J, J̇q̇ and ṡ of the tracker (one frame, carried with the kinematics) against central
    differences of the true features s(q) = f(T_left_world · T_world_marker(q)) along
    q(t) = q ⊕ t q̇."""
    scene, _, q0, _ = regulation
    robot, marker = scene.robot, scene.marker
    scheme = make_scheme(name, scene.rig, marker, virtual=VIRTUAL)
    tracker = FeatureTracker(
        scheme, marker, R_base_to_left=scene.transform_left_to_world.rotation.T
    )
    sensor = scene.sensor()
    scene.plant.reset(q0)
    robot.update(q0, np.zeros(6))
    tracker.set_measurement(sensor.capture(0.0, scene.plant), 0.0)
    assert tracker.update(robot) is not None

    def true_features(q: np.ndarray) -> np.ndarray:
        return scheme.from_pose(scene.pose_in_left(scene.marker_pose(q)))

    h = 1e-5
    for k in range(3):
        q = pin.integrate(robot.model, q0, rng.uniform(-0.05, 0.05, 6))
        v = rng.normal(scale=0.5, size=6)
        robot.update(q, v)
        tracker.set_measurement(None, 0.002 * (k + 1))
        state = tracker.update(robot)
        assert state is not None
        plus, minus = pin.integrate(robot.model, q, h * v), pin.integrate(robot.model, q, -h * v)
        s0, sp, sm = true_features(q), true_features(plus), true_features(minus)
        scale = max(1.0, float(np.abs(state.J).max()))
        np.testing.assert_allclose(state.s, s0, atol=1e-9 * max(1.0, np.abs(s0).max()))
        for i, e in enumerate(np.eye(6)):
            d = true_features(pin.integrate(robot.model, q, h * e)) - true_features(
                pin.integrate(robot.model, q, -h * e)
            )
            d = scheme.difference(d + s0, s0) / (2 * h)
            np.testing.assert_allclose(state.J[:, i] / scale, d / scale, atol=1e-6)
        velocity = scheme.difference(sp, sm) / (2 * h)
        np.testing.assert_allclose(state.velocity, velocity, atol=1e-6 * scale)
        drift = (scheme.difference(sp, s0) - scheme.difference(s0, sm)) / h**2
        np.testing.assert_allclose(state.drift, drift, atol=2e-3 * max(1.0, np.abs(drift).max()))
        np.testing.assert_allclose(state.J @ v, state.velocity, atol=1e-6 * scale)


# ---------------------------------------------------------------------------------- closed loop
def test_6dvs_regulation_to_W_bd_is_exact_and_straight(
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
) -> None:
    """§5.6.2 with the adaptive torque law (exact parameters), from 356 mm and 0.32 rad away.

    Measured: 54 mm at 2 s, 3.4 mm at 4 s, 0.18 mm at 6 s, 0.009 mm and 1e-5 rad at 8 s
    (kp = 1.5 /s); the marker centre's path is 0.07 mm (0.02 % of its 0.356 m) off its chord;
    43 % of the largest torque limit used."""
    scene, goal, q0, q_goal = regulation
    controller = six_dvs_controller(scene, goal)
    log = simulate(scene, controller, scene.sensor(), 8.0, q0=q0)
    start = float(np.linalg.norm(log.position[0] - goal.translation))
    assert start > 0.3
    position = float(np.linalg.norm(log.position[-1] - goal.translation))
    angle = rotation_angle(log.rotation[-1], goal.rotation)
    deviation, length = path_straightness(log.position)
    assert position < 1e-3, f"{position * 1e3:.3f} mm"
    assert angle < 0.01, f"{angle:.4f} rad"
    assert deviation / length < 0.02, f"{100 * deviation / length:.2f} %"
    assert np.all(np.abs(log.tau) <= scene.robot.limits.tau_max)
    np.testing.assert_allclose(log.q[-1], q_goal, atol=5e-3)


def test_6dvs_tracks_the_5_6_3_trajectory_within_2_mm() -> None:
    """§5.6.3 (ω = 0.05 rad/s) for 20 s from its initial pose, rig facing the pose at ωt = 0
    with yaw 2.0: measured 0.57 mm at most (in the first 2 s: it starts at rest on a moving
    target), < 0.01 mm after 5 s."""
    W = tracking_trajectory()
    desired = lambda t: pose_from_euler(W(t)) * MARKER_PLACEMENT  # noqa: E731
    middle = pose_from_euler(np.array([0.6, 0.0, 0.5, 3.0, math.pi / 4, 2.0])) * MARKER_PLACEMENT
    T_wl = rig_facing(middle, distance=1.4, lift=0.3)
    scene = VisionScene.create(T_wl)
    q0 = inverse_kinematics(scene.robot, scene.marker, desired(0.0))
    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(scheme, scene.marker, R_base_to_left=T_wl.rotation.T)
    controller = VisualServoController(
        scene.robot, tracker, SlidingGains(kp=2.0, k1=1.0), AdaptiveTorqueLaw(scene.robot)
    )

    def on_tick(k: int, t: float, plant: wbcf.MujocoPlant) -> None:
        h = 1e-3
        a, b, c = (scheme.from_pose(scene.pose_in_left(desired(x))) for x in (t - h, t, t + h))
        controller.set_target(
            b,
            scheme.difference(c, a) / (2 * h),
            (scheme.difference(c, b) - scheme.difference(b, a)) / h**2,
        )

    log = simulate(scene, controller, scene.sensor(), 20.0, q0=q0, on_tick=on_tick)
    error = np.array(
        [np.linalg.norm(log.position[k] - desired(t).translation) for k, t in enumerate(log.t)]
    )
    angle = np.array(
        [rotation_angle(log.rotation[k], desired(t).rotation) for k, t in enumerate(log.t)]
    )
    assert error.max() < 2e-3, f"{error.max() * 1e3:.3f} mm"
    assert error[log.t > 5.0].max() < 1e-4
    assert angle[log.t > 5.0].max() < 1e-3
    assert not log.holding[log.t > 0.1].any()
