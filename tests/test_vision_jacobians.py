"""Jacobians of the visual features against finite differences, and the textbook formulas.

* 6DVS: J_o, J_img (5.46) against central differences in W_b = [X_b; θ_b], and J_s (5.48)
  against central differences on the manifold (pin.integrate) of the TX90's configuration.
* Stereo IBVS (16×6): equal to the textbook point formula (2.12, 2.17) for both cameras, and to
  central differences of the projections under a small twist of the rig.
* IBVS, PBVS and 2½D feature Jacobians, chained with the robot Jacobian, against differences
  in q; the 2½D Jacobian with the twist at the camera origin is (6.16) with (6.19-6.20).
* The J_v non-singularity check over the TX90's working region.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from wbcf.errors import ConfigurationError
from wbcf.vision import (
    MarkerSensor,
    PinholeCamera,
    RepresentationSingularity,
    StereoRig,
    VirtualCamera,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_zyx,
    hybrid_features,
    hybrid_jacobian,
    ibvs_features,
    ibvs_jacobian,
    jacobian_in_left,
    pbvs_features,
    pbvs_jacobian,
    rotation_zyx,
    stereo_interaction_matrix,
    wrap_angle,
)
from wbcf.vision.geometry import skew

from .test_vision import Q0, Scene, make_scene

EPS = 1e-6
VIRTUAL = VirtualCamera(f_beta=800.0, lam=2.0, cx=320.0, cy=240.0)
#: The TX90's front working region (covers the §5.6 tasks and the scene's motions) [m].
TX90_LOWER = np.array([-0.3, -1.0, 0.2])
TX90_UPPER = np.array([1.0, 0.5, 1.2])


def _difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """b − a for W = [position; Euler angles], angles wrapped."""
    d = b - a
    d[3:] = wrap_angle(d[3:])
    return d


def _well_posed(theta: np.ndarray) -> bool:
    return abs(math.cos(theta[1])) > 0.15


def test_euler_rate_matrix_is_pinocchios_rpy_jacobian(rng: np.random.Generator) -> None:
    for _ in range(50):
        theta = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
        T = euler_rate_matrix(theta)
        np.testing.assert_allclose(
            T, pin.rpy.computeRpyJacobian(theta, pin.LOCAL_WORLD_ALIGNED), atol=1e-14
        )
        np.testing.assert_allclose(euler_rate_matrix_inverse(theta) @ T, np.eye(3), atol=1e-12)
        R = rotation_zyx(theta)
        np.testing.assert_allclose(euler_zyx(R), theta, atol=1e-12)
        np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(*theta), atol=1e-14)
    with pytest.raises(RepresentationSingularity):
        euler_rate_matrix_inverse([0.2, np.pi / 2, 0.1])


def test_J_o_is_the_derivative_of_the_virtual_projection(rng: np.random.Generator) -> None:
    camera = VirtualCamera(f_beta=650.0, lam=1.7, o11=0.1, o21=0.1, o22=-0.05, cx=300, cy=200)
    for _ in range(20):
        X_v = rng.uniform([-0.8, -3.0, -0.6], [0.8, -1.0, 0.6])
        fd = np.column_stack(
            [
                (camera.project(X_v + EPS * e) - camera.project(X_v - EPS * e)) / (2 * EPS)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(camera.J_alpha(X_v), fd, rtol=1e-7, atol=1e-6)


def test_J_img_matches_finite_differences(rng: np.random.Generator) -> None:
    """Ẇ_s = J_img Ẇ_b with W_b = [X_b; θ_b] and the true rig placement."""
    scene = make_scene()
    T_base_to_left = scene.transform_left_to_world.inverse()
    checked = 0
    while checked < 30:
        X_b = rng.uniform(TX90_LOWER, TX90_UPPER)
        theta_b = rng.uniform([-np.pi, -1.3, -np.pi], [np.pi, 1.3, np.pi])

        def W_s(W_b: np.ndarray) -> np.ndarray:
            return VIRTUAL.features_from_base(W_b[:3], rotation_zyx(W_b[3:]), T_base_to_left)

        W = W_s(np.concatenate((X_b, theta_b)))
        if not _well_posed(W[3:]):
            continue
        X_v = VIRTUAL.to_virtual(T_base_to_left.act(X_b))
        J_img = VIRTUAL.image_jacobian(X_v, W[3:], theta_b, T_base_to_left.rotation)
        W_b = np.concatenate((X_b, theta_b))
        fd = np.column_stack(
            [_difference(W_s(W_b - EPS * e), W_s(W_b + EPS * e)) / (2 * EPS) for e in np.eye(6)]
        )
        scale = np.abs(J_img).max(axis=1, keepdims=True)
        np.testing.assert_allclose(J_img / scale, fd / scale, atol=1e-7)
        assert np.all(J_img[:3, 3:] == 0.0) and np.all(J_img[3:, :3] == 0.0)
        checked += 1


@pytest.mark.parametrize("near_q0", [True, False])
def test_J_s_matches_finite_differences_on_the_manifold(
    near_q0: bool, rng: np.random.Generator
) -> None:
    """Ẇ_s = J_s q̇ with J_s = J_img J_a(q) (5.48-5.49), the marker's world-aligned Jacobian."""
    scene = make_scene()
    robot, marker = scene.robot, scene.marker
    T_base_to_left = scene.transform_left_to_world.inverse()
    lo, hi = robot.limits.q_min * 0.9, robot.limits.q_max * 0.9

    def W_s(q: np.ndarray) -> np.ndarray:
        robot.update(q, np.zeros(robot.nv))
        T = marker.transform_to_world(robot)
        return VIRTUAL.features_from_base(T.translation, T.rotation, T_base_to_left)

    checked = 0
    while checked < 15:
        q = Q0 + rng.uniform(-0.5, 0.5, 6) if near_q0 else rng.uniform(lo, hi)
        W = W_s(q)  # leaves the robot at q
        T = marker.transform_to_world(robot)
        theta_b = euler_zyx(T.rotation)
        if not (_well_posed(W[3:]) and _well_posed(theta_b)):
            continue
        X_v = VIRTUAL.to_virtual(T_base_to_left.act(T.translation))
        if not (X_v[0] + VIRTUAL.lam > 0.2 and VIRTUAL.lam - X_v[1] > 0.2):
            continue
        J_s = VIRTUAL.visual_jacobian(
            X_v, W[3:], theta_b, T_base_to_left.rotation, marker.jacobian(robot)
        )
        for _ in range(3):
            delta = rng.normal(size=robot.nv)
            fd = _difference(
                W_s(pin.integrate(robot.model, q, -EPS * delta)),
                W_s(pin.integrate(robot.model, q, EPS * delta)),
            ) / (2 * EPS)
            scale = max(1.0, float(np.abs(fd).max()))
            np.testing.assert_allclose(J_s @ delta / scale, fd / scale, atol=1e-7)
        checked += 1
    robot.update(Q0, np.zeros(robot.nv))


# ---------------------------------------------------------------------------------- IBVS
def _textbook_pixel_rows(camera: PinholeCamera, X: np.ndarray) -> np.ndarray:
    """The brief's / (2.12) point formula, scaled to pixels, written out independently."""
    rows = []
    for Xc, Yc, Z in X:
        x, y = Xc / Z, Yc / Z
        L = np.array(
            [
                [-1 / Z, 0, x / Z, x * y, -(1 + x**2), y],
                [0, -1 / Z, y / Z, 1 + y**2, -x * y, -x],
            ]
        )
        rows += [camera.fx * L[0], camera.fy * L[1]]
    return np.array(rows)


def _verged_rig() -> StereoRig:
    right = PinholeCamera(fx=812.0, fy=798.0, cx=325.0, cy=236.0)
    R = pin.rpy.rpyToMatrix(0.01, -math.radians(4.0), 0.005)
    return StereoRig(
        PinholeCamera(790.0, 805.0, 318.0, 243.0), right, pin.SE3(R, np.array([-0.3, 0.004, 0.01]))
    )


def _marker_corners_left(rng: np.random.Generator) -> np.ndarray:
    """4 corners of an 8 cm marker at a random pose 1.2-2.5 m in front of the rig."""
    R = pin.exp3(rng.normal(scale=0.4, size=3)) @ np.diag([1.0, -1.0, -1.0])
    p = rng.uniform([-0.3, -0.2, 1.2], [0.3, 0.2, 2.5])
    h = 0.04
    corners = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    return corners @ R.T + p


def test_stereo_interaction_matrix_is_the_textbook_formula_in_both_cameras(
    rng: np.random.Generator,
) -> None:
    rig = _verged_rig()
    for _ in range(10):
        X = _marker_corners_left(rng)
        L = stereo_interaction_matrix(rig, X)
        assert L.shape == (16, 6)
        np.testing.assert_allclose(L[:8], _textbook_pixel_rows(rig.left, X), rtol=1e-12)
        # right camera: its own coordinates, and the twist carried over from the left camera
        T = rig.transform_left_to_right
        R, t = T.rotation, T.translation
        twist = np.block([[R, skew(t) @ R], [np.zeros((3, 3)), R]])
        X_right = X @ R.T + t
        np.testing.assert_allclose(
            L[8:], _textbook_pixel_rows(rig.right, X_right) @ twist, rtol=1e-10, atol=1e-9
        )
        # (2.17) as printed (eye-to-hand sign, u, v from the principal point, f = fx = fy)
        camera = PinholeCamera(800.0, 800.0, 0.0, 0.0)
        for Xc, Yc, Z in X:
            u, v = 800.0 * Xc / Z, 800.0 * Yc / Z
            f = 800.0
            printed = np.array(
                [
                    [f / Z, 0, -u / Z, -u * v / f, (f**2 + u**2) / f, -v],
                    [0, f / Z, -v / Z, -(f**2 + v**2) / f, u * v / f, u],
                ]
            )
            np.testing.assert_allclose(
                -_textbook_pixel_rows(camera, np.array([[Xc, Yc, Z]])), printed, rtol=1e-12
            )


def test_stereo_interaction_matrix_matches_a_small_twist_of_the_rig(
    rng: np.random.Generator,
) -> None:
    """Move the rig by exp(ε ξ) (left camera's body twist), re-project the static points."""
    rig = _verged_rig()
    T_world_left = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    for _ in range(10):
        X_left = _marker_corners_left(rng)
        X_world = X_left @ T_world_left.rotation.T + T_world_left.translation

        def pixels(T_wl: pin.SE3, X_world: np.ndarray = X_world) -> np.ndarray:
            left, right = rig.project((X_world - T_wl.translation) @ T_wl.rotation)
            return np.concatenate((left.ravel(), right.ravel()))

        L = stereo_interaction_matrix(rig, X_left)
        for _ in range(3):
            xi = rng.normal(size=6)
            plus = pixels(T_world_left * pin.exp6(pin.Motion(EPS * xi)))
            minus = pixels(T_world_left * pin.exp6(pin.Motion(-EPS * xi)))
            np.testing.assert_allclose(L @ xi, (plus - minus) / (2 * EPS), rtol=1e-6, atol=1e-5)


def _left_frame_jacobians(scene: Scene, q: np.ndarray) -> tuple[pin.SE3, np.ndarray]:
    robot, marker = scene.robot, scene.marker
    robot.update(q, np.zeros(robot.nv))
    R_base_to_left = scene.transform_left_to_world.rotation.T
    T_left_marker = scene.transform_left_to_world.inverse() * marker.transform_to_world(robot)
    return T_left_marker, jacobian_in_left(marker.jacobian(robot), R_base_to_left)


def test_ibvs_pbvs_and_hybrid_jacobians_match_finite_differences_in_q(
    rng: np.random.Generator,
) -> None:
    """s(q) from the (noise-free) sensor, W(q), h(q) from the marker pose in the left camera."""
    scene = make_scene()
    robot = scene.robot
    sensor = MarkerSensor(scene.rig, [scene.marker], scene.transform_left_to_world)

    def features(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T_left_marker, _ = _left_frame_jacobians(scene, q)
        view = sensor.capture(0.0, robot)["tool"]
        return ibvs_features(view), pbvs_features(T_left_marker), hybrid_features(T_left_marker)

    for _ in range(10):
        q = Q0 + rng.uniform(-0.3, 0.3, 6)
        T_left_marker, J_left = _left_frame_jacobians(scene, q)
        view = sensor.capture(0.0, robot)["tool"]
        assert view.complete
        theta = euler_zyx(T_left_marker.rotation)
        p = T_left_marker.translation
        J_ibvs = ibvs_jacobian(scene.rig, view.corners_left(), p) @ J_left
        J_pbvs = pbvs_jacobian(theta) @ J_left
        J_hybrid = hybrid_jacobian(p, theta) @ J_left
        delta = rng.normal(size=6)
        plus = features(pin.integrate(robot.model, q, EPS * delta))
        minus = features(pin.integrate(robot.model, q, -EPS * delta))
        for J, a, b in zip((J_ibvs, J_pbvs, J_hybrid), minus, plus, strict=True):
            fd = b - a
            if J.shape[0] == 6:
                fd[3:] = wrap_angle(fd[3:])
            fd /= 2 * EPS
            scale = max(1.0, float(np.abs(fd).max()))
            np.testing.assert_allclose(J @ delta / scale, fd / scale, atol=1e-7)
    robot.update(Q0, np.zeros(robot.nv))


def test_hybrid_jacobian_at_the_camera_origin_is_6_16_with_6_19_and_6_20(
    rng: np.random.Generator,
) -> None:
    for _ in range(10):
        P = rng.uniform([-0.4, -0.3, 1.0], [0.4, 0.3, 2.5])
        theta = rng.uniform(-1.0, 1.0, 3)
        X, Y, Z = P
        x, y = X / Z, Y / Z
        # v_P = v_O + ω × P: from the twist at the camera origin (2.15) to the twist at P
        to_P = np.block([[np.eye(3), -skew(P)], [np.zeros((3, 3)), np.eye(3)]])
        J_h = hybrid_jacobian(P, theta) @ to_P
        J_v = np.array([[1, 0, -x], [0, 1, -y], [0, 0, 1]]) / Z  # (6.19)
        J_vw = np.array([[-x * y, 1 + x**2, -y], [-(1 + y**2), x * y, x], [y, -x, 0]])  # (6.20)
        np.testing.assert_allclose(J_h[:3, :3], J_v, atol=1e-14)
        np.testing.assert_allclose(J_h[:3, 3:], J_vw, atol=1e-14)
        np.testing.assert_allclose(J_h[3:, :3], 0.0, atol=0)
        np.testing.assert_allclose(J_h[3:, 3:], euler_rate_matrix_inverse(theta), atol=1e-14)


# ---------------------------------------------------------------------------------- J_v check
def test_virtual_camera_check_passes_over_the_tx90_workspace(rng: np.random.Generator) -> None:
    scene = make_scene()
    T_base_to_left = scene.transform_left_to_world.inverse()
    margins = VIRTUAL.check_workspace(TX90_LOWER, TX90_UPPER, T_base_to_left, margin=0.1)
    assert margins.camera1 > 0.1 and margins.camera2 > 0.1 and margins.singular_plane > 0.1
    # and indeed: det J_v keeps one sign, bounded, all over the box
    X_b = rng.uniform(TX90_LOWER, TX90_UPPER, size=(2000, 3))
    X_v = VIRTUAL.to_virtual(X_b @ T_base_to_left.rotation.T + T_base_to_left.translation)
    dets = np.array(
        [np.linalg.det(VIRTUAL.position_jacobian(x, T_base_to_left.rotation)) for x in X_v]
    )
    assert np.all(dets > 0.0) and np.isfinite(dets).all()


def test_virtual_camera_check_raises_for_bad_parameters() -> None:
    scene = make_scene()
    T_base_to_left = scene.transform_left_to_world.inverse()
    too_close = VirtualCamera(f_beta=800.0, lam=0.5)
    with pytest.raises(ConfigurationError, match="virtual camera 2") as error:
        too_close.check_workspace(TX90_LOWER, TX90_UPPER, T_base_to_left)
    message = str(error.value)
    assert "λ >=" in message
    hint = float(message.rsplit("λ >= ", 1)[1].split(" ")[0])
    VirtualCamera(f_beta=800.0, lam=hint * 1.001).check_workspace(
        TX90_LOWER, TX90_UPPER, T_base_to_left
    )
    # o11 = −λ, o21 = λ: both virtual cameras at one point, J_o singular everywhere (remark 1)
    degenerate = VirtualCamera(f_beta=800.0, lam=2.0, o11=-2.0, o21=2.0)
    with pytest.raises(ConfigurationError, match="0 m apart"):
        degenerate.check_workspace(TX90_LOWER, TX90_UPPER, T_base_to_left)
    # in front of both virtual cameras, yet across the plane y_v = x_v + λ (o11 = o21 = 0);
    # it takes points behind the real left camera (y_v = −z_Cl > 0) to get there
    camera = VirtualCamera(f_beta=800.0, lam=1.0)
    lower, upper = np.array([-0.9, -0.5, -0.5]), np.array([-0.2, 0.5, 0.0])  # base = left
    margins = camera.margins(lower, upper, pin.SE3.Identity())
    assert margins.camera1 > 0.05 and margins.camera2 > 0.05 and margins.singular_plane < 0.0
    with pytest.raises(ConfigurationError, match="behind the plane where det J_v = 0") as error:
        camera.check_workspace(lower, upper, pin.SE3.Identity())
    assert "virtual camera 1" not in str(error.value)
    assert "virtual camera 2" not in str(error.value)


def test_the_remarks_condition_alone_does_not_keep_J_v_bounded() -> None:
    """o11 = o21 and λ > max(x_v, y_v) hold, yet x_v reaches −λ (virtual camera 2's plane)."""
    camera = VirtualCamera(f_beta=800.0, lam=1.2)
    T_base_to_left = pin.SE3.Identity()  # base = left camera: x_v = x, y_v = −z, z_v = y
    lower, upper = np.array([-1.5, -0.5, 1.0]), np.array([1.0, 0.5, 3.0])
    margins = camera.margins(lower, upper, T_base_to_left)
    x_v, y_v = margins.vertices_virtual[:, 0], margins.vertices_virtual[:, 1]
    assert camera.lam > max(x_v.max(), y_v.max())  # the remark's condition holds
    assert margins.camera2 < 0.0
    with pytest.raises(ConfigurationError, match="virtual camera 2"):
        camera.check_workspace(lower, upper, T_base_to_left)
    # the singular plane of J_o is y_v = x_v + λ for o11 = o21 = 0: det J_o = 0 there
    X_v = np.array([-0.5, 0.7, 0.3])
    assert abs(np.linalg.det(camera.J_o(X_v))) < 1e-12
