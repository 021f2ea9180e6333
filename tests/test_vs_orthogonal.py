"""The orthogonal-camera models of §4.2: the composite model (4.7-4.23) and the 4-camera rig."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbcf.errors import ConfigurationError
from wbcf.vision import (
    OrthogonalPair,
    OrthogonalRig,
    PinholeCamera,
    SphereObstacle,
    look_at,
)

CAMERA1 = PinholeCamera(800.0, 780.0, 320.0, 240.0)
CAMERA2 = PinholeCamera(790.0, 805.0, 318.0, 242.0)


@pytest.mark.parametrize("thetas", [(0.0, 0.0), (0.05, -0.03)])
def test_composite_model_inverts_and_its_jacobian_is_4_17(
    thetas: tuple[float, float], rng: np.random.Generator
) -> None:
    pair = OrthogonalPair(CAMERA1, CAMERA2, 2.0, 2.2, 0.1, -0.05, 0.07, 0.02, *thetas)
    for X in rng.uniform([-0.4, -0.4, -0.3], [0.4, 0.4, 0.3], size=(50, 3)):
        uv1, uv2 = pair.project(X)
        np.testing.assert_allclose(pair.position(uv1, uv2), X, atol=1e-12)  # (4.20-4.23)
        # the pixels are those of pinhole cameras placed as the model says
        for which, camera, uv in ((1, CAMERA1, uv1), (2, CAMERA2, uv2)):
            Xc = pair.transform_virtual_to_camera(which).act(X)
            np.testing.assert_allclose(camera.project(Xc), uv, atol=1e-9)
        h = 1e-6
        numeric = np.column_stack(
            [(pair.features(X + h * e) - pair.features(X - h * e)) / (2 * h) for e in np.eye(3)]
        )
        np.testing.assert_allclose(pair.jacobian(X), numeric, rtol=1e-6, atol=1e-6)
        if thetas == (0.0, 0.0):
            np.testing.assert_allclose(pair.jacobian(X), pair.R_alpha @ pair.J_o(X))
            assert np.linalg.det(pair.J_o(X)) > 0.0  # invertible over the workspace


def test_calibrated_orthogonal_cameras_give_world_positions() -> None:
    """Two cameras calibrated in a world frame (4.24-4.30): X_w = R_w^v X_v + origin."""
    centre = np.array([0.6, -0.2, 0.7])
    T1 = look_at(centre + np.array([0.0, -2.0, 0.0]), centre)  # looks along −y_v = −x_c2
    T2 = look_at(centre + np.array([-2.2, 0.0, 0.0]), centre)
    pair, T_world_v = OrthogonalPair.from_cameras(CAMERA1, T1, CAMERA2, T2, origin=centre)
    assert pair.lam1 == pytest.approx(2.0) and pair.lam2 == pytest.approx(2.2)
    point = centre + np.array([0.1, -0.15, 0.2])
    uv1 = CAMERA1.project(T1.inverse().act(point))
    uv2 = CAMERA2.project(T2.inverse().act(point))
    np.testing.assert_allclose(T_world_v.act(pair.position(uv1, uv2)), point, atol=1e-12)
    with pytest.raises(ConfigurationError, match="not orthogonal"):
        OrthogonalPair.from_cameras(CAMERA1, T2, CAMERA2, T1)  # wrong order
    with pytest.raises(ConfigurationError, match="not orthogonal"):
        tilted = look_at(centre + np.array([-2.2, 0.0, 0.4]), centre)
        OrthogonalPair.from_cameras(CAMERA1, T1, CAMERA2, tilted)


def test_four_cameras_switch_pairs_around_an_occluder() -> None:
    """Four cameras around the workspace: the pair in use is kept while it sees the target,
    replaced by another orthogonal pair when one of its cameras is occluded, and the
    position stays the same (noise-free: to 1e-12 m) whatever the pair; with two opposite
    cameras occluded no orthogonal pair is left: not seen."""
    centre = np.array([0.5, 0.0, 0.6])
    rig = OrthogonalRig.ring(CAMERA1, centre, radius=2.0)
    assert sorted(rig.pairs) == [(0, 3), (1, 0), (2, 1), (3, 2)]  # adjacent, one on the + side
    target = centre + np.array([0.12, -0.08, 0.1])
    first = rig.measure(target)
    assert first.pair is not None and all(first.seen)
    np.testing.assert_allclose(first.position, target, atol=1e-12)
    used: set[tuple[int, int]] = set()
    for blocked in (first.pair[0], first.pair[1], 2):
        eye = np.asarray(rig.poses[blocked].translation)
        ball = SphereObstacle(center=0.5 * (eye + target), radius=0.1)
        m = rig.measure(target, [ball])
        assert m.pair is not None and blocked not in m.pair and not m.seen[blocked]
        np.testing.assert_allclose(m.position, target, atol=1e-12)
        used.add(m.pair)
    assert len(used) >= 2
    # the pair is kept while it sees (no switching back without a reason)
    kept = rig.current
    assert rig.measure(target).pair == kept
    balls = [
        SphereObstacle(center=0.5 * (np.asarray(rig.poses[k].translation) + target), radius=0.1)
        for k in (0, 2)
    ]
    lost = rig.measure(target, balls)
    assert lost.pair is None and np.isnan(lost.position).all()


def test_a_moving_target_stays_continuous_while_the_pairs_change(rng: np.random.Generator) -> None:
    """A target on a circle, an occluder sweeping around it; 1 px noise: every update uses
    an orthogonal pair, the pair changes several times, and the error stays at the noise
    level (RMS < 5 mm: 1 px is 2.5 mm at 2 m)."""
    centre = np.array([0.5, 0.0, 0.6])
    rig = OrthogonalRig.ring(CAMERA1, centre, radius=2.0, noise_px=1.0, seed=4)
    pairs, errors, switches, last = set(), [], 0, None
    for k in range(200):
        a = 2 * math.pi * k / 200
        target = centre + 0.15 * np.array([math.cos(a), math.sin(a), 0.3 * math.sin(2 * a)])
        b = -3.0 * a
        sweep = centre + 1.0 * np.array([math.cos(b), math.sin(b), 0.0])
        ball = SphereObstacle(center=sweep, radius=0.25)
        m = rig.measure(target, [ball])
        assert m.pair is not None
        pairs.add(m.pair)
        switches += last is not None and m.pair != last
        last = m.pair
        errors.append(float(np.linalg.norm(m.position - target)))
    assert len(pairs) >= 2 and switches >= 3, (pairs, switches)
    assert float(np.sqrt(np.mean(np.square(errors)))) < 5e-3 and max(errors) < 0.015, max(errors)
