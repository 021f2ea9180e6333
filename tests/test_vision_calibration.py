"""The online camera-to-base rotation estimate (4.40-4.43) and the moved-rig detector (§7.3.2.3).

Pairs come through the whole measurement chain: the TX90 moves about Q0, the simulated sensor
projects the flange marker's corners with 1 px noise, the corners are triangulated and their
mean (the marker centre) is paired with the centre from forward kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pytest

from wbcf.errors import ConfigurationError
from wbcf.vision import MarkerSensor, RigRotationEstimator, fit_rigid

from .test_vision import Q0, make_scene


def _angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return math.degrees(float(np.linalg.norm(pin.log3(R_a @ R_b.T))))


def _pairs(
    sensor: MarkerSensor, rng: np.random.Generator, amplitude: float = 0.5
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(triangulated centre in the left frame, FK centre in the base frame), marker seen."""
    scene = make_scene()
    robot, marker = scene.robot, scene.marker
    while True:
        robot.update(Q0 + rng.uniform(-amplitude, amplitude, 6), np.zeros(robot.nv))
        view = sensor.capture(0.0, robot)["tool"]
        centre = view.center_left()
        if centre is not None:
            yield centre, marker.transform_to_world(robot).translation


def _noisy_sensor(seed: int) -> MarkerSensor:
    scene = make_scene()
    return MarkerSensor(
        scene.rig, [scene.marker], scene.transform_left_to_world, noise_px=1.0, seed=seed
    )


def test_fit_recovers_an_exact_transform_and_4_42_as_printed_gives_its_transpose(
    rng: np.random.Generator,
) -> None:
    R, t = pin.exp3(rng.normal(size=3)), rng.normal(size=3)
    A = rng.normal(size=(25, 3))
    B = A @ R.T + t
    fit = fit_rigid(A, B)
    np.testing.assert_allclose(fit.R, R, atol=1e-12)
    np.testing.assert_allclose(fit.t, t, atol=1e-12)
    assert fit.rms < 1e-12 and fit.n == 25
    M = (A - A.mean(axis=0)).T @ (B - B.mean(axis=0))  # (4.41)
    U, _, Vt = np.linalg.svd(M)
    printed = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt  # (4.42)
    np.testing.assert_allclose(printed, R.T, atol=1e-12)
    # a reflection in the data is not returned as a rotation
    mirrored = fit_rigid(A, B * np.array([1.0, 1.0, -1.0]))
    assert np.linalg.det(mirrored.R) == pytest.approx(1.0)


def test_incremental_estimate_equals_the_batch_fit(rng: np.random.Generator) -> None:
    sensor = _noisy_sensor(seed=1)
    estimator = RigRotationEstimator(min_pairs=20, min_spacing=0.0)
    pairs = []
    for a, b in _pairs(sensor, rng):
        estimator.add(a, b)
        pairs.append((a, b))
        if len(pairs) == 40:
            break
    assert estimator.ready and estimator.n_pairs == 40
    batch = fit_rigid(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    estimate = estimator.estimate
    assert estimate is not None
    np.testing.assert_allclose(estimate.R, batch.R, atol=1e-12)
    np.testing.assert_allclose(estimate.t, batch.t, atol=1e-10)
    assert estimate.rms == pytest.approx(batch.rms, rel=1e-9)
    T = estimator.transform_base_to_left
    assert T is not None
    np.testing.assert_allclose(T.rotation, estimator.R_base_to_left, atol=1e-15)


def test_estimate_recovers_the_rig_rotation_to_under_a_degree() -> None:
    """60 pairs, 1 px noise, 20 seeded runs: worst error < 1°, mean < 0.5°."""
    truth = make_scene().transform_left_to_world.rotation  # R_b^Cl: base = world
    errors = []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        estimator = RigRotationEstimator(min_pairs=60)
        for a, b in _pairs(_noisy_sensor(seed), rng):
            estimator.add(a, b)
            if estimator.ready:
                break
        assert estimator.estimate is not None and estimator.estimate.n == 60
        errors.append(_angle_deg(estimator.estimate.R, truth))
    assert max(errors) < 1.0, errors
    assert float(np.mean(errors)) < 0.5, errors


def test_no_estimate_from_points_on_a_line() -> None:
    estimator = RigRotationEstimator(min_pairs=5)
    for s in np.linspace(0.0, 1.0, 30):
        estimator.add([s, 2 * s, 1.0 + s], [1.0 - s, s, 3 * s])
    assert not estimator.ready and estimator.estimate is None
    assert estimator.spread()[1] < 1e-9


def test_moved_rig_is_detected_and_the_estimate_restarts() -> None:
    """Noise alone never triggers (400 pairs); a 10° pan of the rig does, within `patience`
    pairs, and the new estimate recovers the new rotation."""
    scene = make_scene()
    rng = np.random.default_rng(5)
    sensor = _noisy_sensor(seed=5)
    estimator = RigRotationEstimator(min_pairs=60, patience=5)
    pairs = _pairs(sensor, rng)
    for _ in range(400):
        assert not estimator.add(*next(pairs))
    assert estimator.ready and estimator.restarts == 0
    before = estimator.estimate
    assert before is not None
    assert _angle_deg(before.R, scene.transform_left_to_world.rotation) < 1.0

    # pan the tripod by 10° about the vertical through the left camera
    T_old = scene.transform_left_to_world
    pan = pin.SE3(pin.exp3(np.array([0.0, 0.0, math.radians(10.0)])), np.zeros(3))
    T_new = pin.SE3(pan.rotation @ T_old.rotation, T_old.translation)
    sensor.move_rig(T_new)
    detected_at = None
    for k in range(1, 200):
        if estimator.add(*next(pairs)):
            assert detected_at is None, "detected twice"
            detected_at = k
            assert estimator.stale and not estimator.ready
            assert estimator.estimate is before  # kept until the new one is ready
        if detected_at is not None and estimator.ready:
            break
    assert detected_at == estimator.patience
    assert estimator.restarts == 1 and estimator.ready
    after = estimator.estimate
    assert after is not None
    assert _angle_deg(after.R, T_new.rotation) < 1.0
    assert _angle_deg(before.R, T_new.rotation) > 9.0
    for _ in range(200):  # and no further restart under noise
        assert not estimator.add(*next(pairs))


def test_estimator_rejects_bad_options() -> None:
    with pytest.raises(ConfigurationError, match="min_pairs"):
        RigRotationEstimator(min_pairs=2)
    with pytest.raises(ConfigurationError, match="patience"):
        RigRotationEstimator(patience=0)
    estimator = RigRotationEstimator()
    assert not estimator.add([np.nan, 0.0, 1.0], [0.0, 0.0, 0.0])  # not seen: ignored
    assert estimator.n_pairs == 0 and math.isinf(estimator.residual([0, 0, 1], [0, 0, 0]))
