"""The adaptive torque law of 6DVS (5.51-5.53, 5.63-5.64): the regressor and the closed loop.

* :math:`Y(q, \\dot q, \\dot q_r, \\ddot q_r)\\Theta` equals pinocchio's rnea (and
  :math:`M\\ddot q_r + C\\dot q_r + g` with pinocchio's Coriolis matrix) to 1e-9, and its C
  makes :math:`\\dot M - 2C` skew-symmetric.
* With every link's mass 30 % too large at start, 6DVS tracking of the §5.6.3 trajectory
  (TX90, MuJoCo, 30 Hz stereo) converges with adaptation; without it (and without the
  integral of the sliding surface) it sags by about 10 cm.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.errors import ConfigurationError, ShapeError
from wbcf.vision import (
    AdaptiveTorqueLaw,
    FeatureTracker,
    SlidingGains,
    VisualServoController,
    dynamic_parameters,
    regressor,
    scale_link_parameters,
)
from wbcf.vision.scenario import (
    MARKER_PLACEMENT,
    VIRTUAL,
    VisionScene,
    inverse_kinematics,
    pose_from_euler,
    rig_facing,
    simulate,
    tracking_trajectory,
)
from wbcf.vision.schemes import make_scheme

from .helpers import random_state


@pytest.fixture(scope="module")
def robot() -> wbcf.Robot:
    return wbcf.Robot("tx90")


def _mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    M = pin.crba(model, data, q).copy()
    return np.triu(M) + np.triu(M, 1).T


def test_regressor_times_parameters_is_rnea(robot: wbcf.Robot, rng: np.random.Generator) -> None:
    model = robot.model
    data = model.createData()
    theta = dynamic_parameters(model)
    assert theta.shape == (10 * (model.njoints - 1),)
    worst = 0.0
    for _ in range(20):
        q, v = random_state(robot, rng)
        a, w = rng.normal(size=6), rng.normal(size=6)
        # q̇_r = q̇: the inverse dynamics
        Y = regressor(model, data, q, v, v, a)
        tau = pin.rnea(model, data, q, v, a)
        worst = max(worst, float(np.abs(Y @ theta - tau).max()))
        # q̇_r ≠ q̇: M q̈_r + C(q, q̇) q̇_r + g with pinocchio's Coriolis matrix
        C = pin.computeCoriolisMatrix(model, data, q, v).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        expected = _mass_matrix(model, data, q) @ a + C @ w + g
        worst = max(
            worst, float(np.abs(regressor(model, data, q, v, w, a) @ theta - expected).max())
        )
    assert worst < 1e-9, worst


def test_its_coriolis_matrix_makes_Mdot_minus_2C_skew(
    robot: wbcf.Robot, rng: np.random.Generator
) -> None:
    model = robot.model
    data = model.createData()
    theta = dynamic_parameters(model)
    q, v = random_state(robot, rng)
    zero = np.zeros(6)
    g = regressor(model, data, q, zero, zero, zero) @ theta
    C = np.column_stack([regressor(model, data, q, v, e, zero) @ theta - g for e in np.eye(6)])
    h = 1e-6
    Mdot = (
        _mass_matrix(model, data, pin.integrate(model, q, h * v))
        - _mass_matrix(model, data, pin.integrate(model, q, -h * v))
    ) / (2 * h)
    S = Mdot - 2.0 * C
    assert np.abs(S + S.T).max() < 1e-7
    assert np.abs(C @ v - (pin.rnea(model, data, q, v, zero) - g)).max() < 1e-10


def test_scaled_parameters_keep_the_centre_of_mass(robot: wbcf.Robot) -> None:
    theta = dynamic_parameters(robot.model)
    heavy = scale_link_parameters(theta, 1.3)
    links, heavy_links = theta.reshape(-1, 10), heavy.reshape(-1, 10)
    np.testing.assert_allclose(heavy_links[:, 0], 1.3 * links[:, 0])
    np.testing.assert_allclose(
        heavy_links[:, 1:4] / heavy_links[:, :1], links[:, 1:4] / links[:, :1]
    )
    with pytest.raises(ShapeError):
        scale_link_parameters(theta[:-1], 1.3)


def test_the_law_validates_its_gains(robot: wbcf.Robot) -> None:
    with pytest.raises(ConfigurationError, match="Kd"):
        AdaptiveTorqueLaw(robot, Kd=-1.0)
    with pytest.raises(ConfigurationError, match="gamma"):
        AdaptiveTorqueLaw(robot, gamma=-1.0)
    law = AdaptiveTorqueLaw(robot, gamma=1.0)
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    zero = np.zeros(6)
    tau = law.torque(q, zero, zero, zero, 0.002)  # at rest, reference at rest: gravity
    np.testing.assert_allclose(
        tau, pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q), atol=1e-9
    )
    np.testing.assert_array_equal(law.theta_hat, law.theta0)  # S = 0: nothing to adapt


def _track_with_heavy_model(
    gamma: float, k1: float, duration: float
) -> tuple[np.ndarray, list[float]]:
    W = tracking_trajectory()
    desired = lambda t: pose_from_euler(W(t)) * MARKER_PLACEMENT  # noqa: E731
    middle = pose_from_euler(np.array([0.6, 0.0, 0.5, 3.0, math.pi / 4, 2.0])) * MARKER_PLACEMENT
    T_wl = rig_facing(middle, distance=1.4, lift=0.3)
    scene = VisionScene.create(T_wl)
    robot = scene.robot
    q0 = inverse_kinematics(robot, scene.marker, desired(0.0))
    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(scheme, scene.marker, R_base_to_left=T_wl.rotation.T)
    theta = dynamic_parameters(robot.model)
    law = AdaptiveTorqueLaw(robot, scale_link_parameters(theta, 1.3), gamma=gamma)
    controller = VisualServoController(robot, tracker, SlidingGains(kp=2.0, k1=k1), law)

    def features(t: float) -> np.ndarray:
        return scheme.from_pose(scene.pose_in_left(desired(t)))

    def on_tick(k: int, t: float, plant: wbcf.MujocoPlant) -> None:
        h = 1e-3
        a, b, c = features(t - h), features(t), features(t + h)
        velocity = scheme.difference(c, a) / (2 * h)
        acceleration = (scheme.difference(c, b) - scheme.difference(b, a)) / h**2
        controller.set_target(b, velocity, acceleration)

    gravity_error = []
    data = robot.model.createData()

    def after(k: int, t: float, command: wbcf.Command) -> None:
        if k % 500 == 0:
            zero = np.zeros(6)
            Y = regressor(robot.model, data, robot.q, zero, zero, zero)
            gravity_error.append(float(np.linalg.norm(Y @ (law.theta_hat - theta))))

    log = simulate(
        scene, controller, scene.sensor(), duration, q0=q0, on_tick=on_tick, after_tick=after
    )
    error = np.array(
        [np.linalg.norm(log.position[k] - desired(log.t[k]).translation) for k in range(len(log.t))]
    )
    return np.column_stack((log.t, error)), gravity_error


def test_adaptive_law_tracks_with_30_percent_mass_error() -> None:
    """Measured: 19.5 mm at most in the first 2 s, 3.6 mm in [2, 4) s, 0.13 mm in [4, 6) s,
    0.004 mm after 6 s; the estimate's gravity torque goes from 41.6 N·m off to 0.001 N·m
    (at the visited configurations). Without adaptation and k1 = 0: 91-98 mm all along
    (with k1 = 0.5 alone: 1.2 mm after 8 s)."""
    adaptive, gravity = _track_with_heavy_model(gamma=5.0, k1=0.0, duration=8.0)
    t, error = adaptive[:, 0], adaptive[:, 1]
    assert error[t > 4.0].max() < 1e-3, error[t > 4.0].max()
    assert error[t > 6.0].max() < 2e-4, error[t > 6.0].max()
    assert gravity[0] > 30.0 and gravity[-1] < 0.1, gravity
    fixed, _ = _track_with_heavy_model(gamma=0.0, k1=0.0, duration=2.0)
    assert fixed[fixed[:, 0] > 1.0, 1].min() > 0.05  # the heavy model alone sags > 5 cm
