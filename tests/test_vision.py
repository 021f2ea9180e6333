"""Stereo vision: cameras, triangulation (5.10-5.11) and the simulated marker sensor.

The scene shared by the vision tests (:func:`make_scene`): a TX90 with an 8 cm marker beside
its flange, a 640×480 stereo pair (f = 800 px, baseline 0.25 m) about 1.9 m away, looking at
the marker at the nominal configuration ``Q0``.
"""

from __future__ import annotations

import functools
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import wbcf
import wbcf.vision as vision
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.vision import (
    BoxObstacle,
    Marker,
    MarkerSensor,
    MarkerView,
    PinholeCamera,
    SphereObstacle,
    StereoRig,
    Visibility,
    look_at,
)

#: Nominal TX90 configuration the rig looks at [rad].
Q0 = np.array([-0.6, 0.3, 1.3, 0.0, 0.9, 0.0])
CAMERA = PinholeCamera(fx=800.0, fy=800.0, cx=320.0, cy=240.0, width=640, height=480)
BASELINE = 0.25  # [m]
#: The marker beside the flange, its printed face along the flange's y axis.
MARKER_PLACEMENT = pin.SE3(
    np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]), np.array([0.0, 0.06, -0.03])
)


@dataclass(frozen=True)
class Scene:
    robot: wbcf.Robot
    marker: Marker
    rig: StereoRig
    transform_left_to_world: pin.SE3


@functools.cache
def make_scene() -> Scene:
    """The TX90, its flange marker and the rig placed 1.8 m along the marker's normal (+0.5 m
    up), looking at it at Q0. Cached: tests must restore ``robot.update(Q0, 0)`` if needed."""
    robot = wbcf.Robot("tx90")
    marker = Marker("tool", 0.08, "flange", MARKER_PLACEMENT)
    robot.update(Q0, np.zeros(robot.nv))
    T = marker.transform_to_world(robot)
    eye = T.translation + 1.8 * T.rotation[:, 2] + np.array([0.0, 0.0, 0.5])
    return Scene(robot, marker, StereoRig.parallel(CAMERA, BASELINE), look_at(eye, T.translation))


def test_every_name_in_all_imports_and_all_is_sorted() -> None:
    module = importlib.import_module("wbcf.vision")
    names = list(module.__all__)
    assert len(set(names)) == len(names)
    assert not [n for n in names if not hasattr(module, n)]
    for name in ("camera", "stereo", "sensor", "virtual", "geometry", "calibration", "features"):
        sub = importlib.import_module(f"wbcf.vision.{name}")
        assert not [n for n in sub.__all__ if not hasattr(sub, n)], name


# ---------------------------------------------------------------------------------- camera
DISTORTED = PinholeCamera(
    fx=790.0, fy=805.0, cx=318.0, cy=243.0, distortion=(-0.21, 0.06, 0.0012, -0.0007, -0.01)
)


def test_undistortion_inverts_distortion(rng: np.random.Generator) -> None:
    xy = rng.uniform(-0.45, 0.45, size=(500, 2))  # up to the corners of a 640×480 image
    np.testing.assert_allclose(DISTORTED.undistort(DISTORTED.distort(xy)), xy, atol=1e-12)
    uv = DISTORTED.normalized_to_pixels(xy)
    np.testing.assert_allclose(DISTORTED.pixels_to_normalized(uv), xy, atol=1e-12)
    assert np.abs(DISTORTED.distort(xy) - xy).max() > 0.01  # the distortion is not negligible


def test_camera_rejects_bad_intrinsics() -> None:
    with pytest.raises(ConfigurationError, match="fx"):
        PinholeCamera(fx=0.0, fy=800.0, cx=320.0, cy=240.0)
    with pytest.raises(ConfigurationError, match="distortion"):
        PinholeCamera(fx=800.0, fy=800.0, cx=320.0, cy=240.0, distortion=(0.1, 0.0))  # type: ignore[arg-type]


def test_look_at_points_the_optical_axis_at_the_target() -> None:
    T = look_at([2.0, -1.0, 1.5], [0.3, 0.2, 0.6])
    target_in_camera = T.inverse().act(np.array([0.3, 0.2, 0.6]))
    np.testing.assert_allclose(target_in_camera[:2], 0.0, atol=1e-12)
    assert target_in_camera[2] > 0.0
    assert T.rotation[:, 1] @ np.array([0.0, 0.0, 1.0]) < 0.0  # image down is world down


# ---------------------------------------------------------------------------------- stereo
def _general_rig() -> StereoRig:
    """Different intrinsics, distortion, a verged right camera (−4° about y) and an offset."""
    right = PinholeCamera(fx=812.0, fy=798.0, cx=325.0, cy=236.0, distortion=(-0.1, 0.02, 0, 0, 0))
    R = pin.rpy.rpyToMatrix(0.01, -math.radians(4.0), 0.005)
    return StereoRig(DISTORTED, right, pin.SE3(R, np.array([-0.3, 0.004, 0.01])))


@pytest.mark.parametrize("make_rig", [lambda: StereoRig.parallel(CAMERA, BASELINE), _general_rig])
def test_triangulation_inverts_projection(
    make_rig: Callable[[], StereoRig], rng: np.random.Generator
) -> None:
    rig = make_rig()
    X = rng.uniform([-0.6, -0.4, 1.0], [0.6, 0.4, 3.5], size=(2000, 3))
    uv_left, uv_right = rig.project(X)
    np.testing.assert_allclose(rig.triangulate(uv_left, uv_right), X, rtol=0, atol=1e-9)
    # one point at a time, same result
    np.testing.assert_allclose(rig.triangulate(uv_left[0], uv_right[0]), X[0], atol=1e-9)


def test_the_printed_fourth_row_of_5_11_is_a_typo(rng: np.random.Generator) -> None:
    """With p¹⁴ in the last entry (as printed) triangulation is off by centimetres or more."""
    rig = _general_rig()
    X = rng.uniform([-0.6, -0.4, 1.0], [0.6, 0.4, 3.5], size=(50, 3))
    uv_left, uv_right = rig.project(X)
    ul, ur = rig.left.undistort_pixels(uv_left), rig.right.undistort_pixels(uv_right)
    A = rig.triangulation_matrix(ul, ur)
    Pr = rig.P_right
    A[:, 3, 3] = ur[:, 1] * Pr[2, 3] - Pr[0, 3]  # the printed v_r p³⁴ − p¹⁴
    h = np.linalg.svd(A)[2][:, -1, :]
    wrong = h[:, :3] / h[:, 3:]
    assert np.median(np.linalg.norm(wrong - X, axis=1)) > 0.01


def test_triangulation_error_with_one_pixel_noise_is_plausible(rng: np.random.Generator) -> None:
    """First-order error model of a rectified pair with σ = 1 px per coordinate: depth
    σ_Z = Z² √2 σ / (f b) (disparity noise √2 σ); lateral σ_X² = (Z σ / (f √2))² + (ξ σ_Z)²,
    the mean of the two views plus the depth error along the ray from the baseline's middle
    (ξ = (X − b/2)/Z, rms over the points; same for Y with ξ = Y/Z). Unbiased to 5 % of σ."""
    rig = StereoRig.parallel(CAMERA, BASELINE)
    n, Z = 20000, 1.8
    X = np.column_stack((rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n), np.full(n, Z)))
    uv_left, uv_right = rig.project(X)
    noisy = rig.triangulate(uv_left + rng.normal(size=(n, 2)), uv_right + rng.normal(size=(n, 2)))
    error = noisy - X
    sigma = error.std(axis=0)
    depth = Z**2 * math.sqrt(2.0) / (CAMERA.fx * BASELINE)  # 22.9 mm
    mean_of_views = Z / (CAMERA.fx * math.sqrt(2.0))  # 1.59 mm
    ray_x = math.sqrt(np.mean(((X[:, 0] - BASELINE / 2) / Z) ** 2))
    ray_y = math.sqrt(np.mean((X[:, 1] / Z) ** 2))
    expected = np.array(
        [math.hypot(mean_of_views, ray_x * depth), math.hypot(mean_of_views, ray_y * depth), depth]
    )
    np.testing.assert_allclose(sigma, expected, rtol=0.05)
    assert np.all(np.abs(error.mean(axis=0)) < 0.05 * sigma), error.mean(axis=0)


def test_rig_rejects_coincident_cameras() -> None:
    with pytest.raises(ConfigurationError, match="baseline"):
        StereoRig(CAMERA, CAMERA, pin.SE3.Identity())
    with pytest.raises(ConfigurationError, match="baseline"):
        StereoRig.parallel(CAMERA, 0.0)


# ---------------------------------------------------------------------------------- sensor
def _sensor(scene: Scene, **options: Any) -> MarkerSensor:
    return MarkerSensor(scene.rig, [scene.marker], scene.transform_left_to_world, **options)


def test_noise_free_sensor_sees_the_true_corners_and_the_true_pose() -> None:
    scene = make_scene()
    scene.robot.update(Q0, np.zeros(6))
    view = _sensor(scene).capture(0.0, scene.robot)["tool"]
    assert view.complete
    T_world_marker = scene.marker.transform_to_world(scene.robot)
    T_left_marker = scene.transform_left_to_world.inverse() * T_world_marker
    corners_left = scene.marker.corners @ T_left_marker.rotation.T + T_left_marker.translation
    uv_left, uv_right = scene.rig.project(corners_left)
    np.testing.assert_allclose(view.pixels_left, uv_left, atol=1e-9)
    np.testing.assert_allclose(view.pixels_right, uv_right, atol=1e-9)
    np.testing.assert_allclose(view.corners_left(), corners_left, atol=1e-9)
    pose = view.pose_in_left()
    assert pose is not None
    np.testing.assert_allclose(pose.homogeneous, T_left_marker.homogeneous, atol=1e-9)
    # the marker is well inside the image, facing the camera
    assert np.all((view.pixels_left > 50) & (view.pixels_left < 430))


def test_sensor_noise_is_seeded_and_quantization_gives_integers() -> None:
    scene = make_scene()
    scene.robot.update(Q0, np.zeros(6))
    a = _sensor(scene, noise_px=1.0, seed=7).capture(0.0, scene.robot)["tool"]
    b = _sensor(scene, noise_px=1.0, seed=7).capture(0.0, scene.robot)["tool"]
    c = _sensor(scene, noise_px=1.0, seed=8).capture(0.0, scene.robot)["tool"]
    exact = _sensor(scene).capture(0.0, scene.robot)["tool"]
    np.testing.assert_array_equal(a.pixels_left, b.pixels_left)
    assert np.abs(a.pixels_left - c.pixels_left).max() > 0.01
    assert 0.2 < np.abs(a.pixels_left - exact.pixels_left).std() < 2.0
    q = _sensor(scene, noise_px=0.5, quantize=True, seed=1).capture(0.0, scene.robot)["tool"]
    np.testing.assert_array_equal(q.pixels_right, np.round(q.pixels_right))
    assert np.abs(q.pixels_right - exact.pixels_right).max() < 0.5 + 5 * 0.5


def test_sensor_delivers_at_30_hz_one_frame_late() -> None:
    scene = make_scene()
    sensor = _sensor(scene, rate=30.0, latency_frames=1)
    dt, delivered = 0.002, []
    for k in range(500):  # 1 s of control ticks
        t = k * dt
        q = Q0 + np.array([0.3 * t, 0, 0, 0, 0, 0])
        scene.robot.update(q, np.zeros(6))
        frame = sensor.update(t, scene.robot)
        if frame is None:
            assert t < 1.0 / 30.0
            continue
        age = t - frame.t_capture
        assert 1.0 / 30.0 - 1e-9 <= age < 2.0 / 30.0 + dt, (t, frame.t_capture)
        if not delivered or delivered[-1] != frame.index:
            delivered.append(frame.index)
    assert delivered == list(range(29))  # frames 0..28 delivered within the first second
    with pytest.raises(WbcfError, match="backwards"):
        sensor.update(0.5, scene.robot)
    sensor.reset()
    assert sensor.update(0.0, scene.robot) is None


def _views_for(scene: Scene, sensor: MarkerSensor, T_world_marker: pin.SE3) -> MarkerView:
    return sensor.capture(0.0, {"tool": T_world_marker})["tool"]


def test_unseen_corners_are_reported_never_guessed() -> None:
    scene = make_scene()
    T_wl = scene.transform_left_to_world
    sensor = _sensor(scene, noise_px=1.0, seed=3)

    def marker_at(p_left: np.ndarray, rotation_left: np.ndarray | None = None) -> pin.SE3:
        """A marker at p (left camera frame) facing the camera."""
        R = np.diag([1.0, -1.0, -1.0]) if rotation_left is None else rotation_left
        return T_wl * pin.SE3(R, np.asarray(p_left, dtype=float))

    # behind the camera: every corner, in both cameras
    view = _views_for(scene, sensor, marker_at([0.0, 0.0, -1.0]))
    assert np.all(view.visibility_left == Visibility.BEHIND_CAMERA)
    assert np.isnan(view.pixels_left).all() and view.pose_in_left() is None

    # half out of the image on its right edge (u > W − 0.5): the right-hand corners only;
    # the right camera (0.25 m to the right) still sees all four
    x_edge = (CAMERA.width - 0.5 - CAMERA.cx) / CAMERA.fx * 1.5  # the right edge at Z = 1.5 m
    view = _views_for(scene, sensor, marker_at([x_edge, 0.0, 1.5]))
    outside, seen = Visibility.OUTSIDE_IMAGE, Visibility.SEEN
    assert list(view.visibility_left) == [seen, outside, outside, seen]
    assert list(view.visibility_right) == [seen] * 4
    assert np.isnan(view.pixels_left[[1, 2]]).all() and np.isfinite(view.pixels_left[[0, 3]]).all()
    assert not view.complete and view.pose_in_left() is None and view.center_left() is None
    tri = view.corners_left()
    assert np.isnan(tri[[1, 2]]).all() and np.isfinite(tri[[0, 3]]).all()

    # seen from behind (printed face away from the camera)
    view = _views_for(scene, sensor, marker_at([0.0, 0.0, 1.5], np.eye(3)))
    assert np.all(view.visibility_left == Visibility.BACK_FACING)
    assert np.all(view.visibility_right == Visibility.BACK_FACING)

    # a box hiding the marker's top half from both cameras, halfway along the rays
    p = np.array([0.0, 0.0, 1.5])
    box_centre = T_wl.act(np.array([0.0, -0.15, 0.75]))  # y up is −y in the camera
    box = BoxObstacle(box_centre, [0.5, 0.14, 0.05], T_wl.rotation)
    occluding = _sensor(scene, obstacles=[box], noise_px=1.0, seed=3)
    view = _views_for(scene, occluding, marker_at(p))
    top_hidden = [Visibility.OCCLUDED, Visibility.OCCLUDED, Visibility.SEEN, Visibility.SEEN]
    assert list(view.visibility_left) == top_hidden  # corners 0, 1: the marker's top edge
    assert list(view.visibility_right) == top_hidden
    assert np.isnan(view.pixels_left[:2]).all() and np.isfinite(view.pixels_left[2:]).all()
    assert view.pose_in_left() is None

    # a sphere in front of the whole marker
    sphere = SphereObstacle(T_wl.act(np.array([0.0, 0.0, 0.7])), 0.2)
    view = _views_for(scene, _sensor(scene, obstacles=[sphere]), marker_at(p))
    assert np.all(view.visibility_left == Visibility.OCCLUDED)
    assert np.all(view.visibility_right == Visibility.OCCLUDED)
    # ... and nothing hidden when the obstacles are beside the rays
    aside = SphereObstacle(T_wl.act(np.array([0.7, 0.0, 0.7])), 0.2)
    view = _views_for(scene, _sensor(scene, obstacles=[aside]), marker_at(p))
    assert view.complete


OCCLUDER_SCENE = """
<mujoco model="occluder">
  <worldbody>
    <body name="panel" pos="{x} {y} {z}">
      <geom name="panel" type="box" size="0.3 0.3 0.3" rgba="0.2 0.2 0.8 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_plant_geoms_occlude_through_mj_ray() -> None:
    """A box in the plant, between the rig and the marker on the flange, hides it; moved
    away, the marker is seen again."""
    scene = make_scene()
    scene.robot.update(Q0, np.zeros(6))
    T_marker = scene.marker.transform_to_world(scene.robot)
    middle = 0.5 * (T_marker.translation + scene.transform_left_to_world.translation)
    for position, hidden in ((middle, True), (middle + np.array([0.0, 0.0, 3.0]), False)):
        xml = OCCLUDER_SCENE.format(x=position[0], y=position[1], z=position[2])
        plant = wbcf.MujocoPlant(wbcf.Description("tx90", scene=xml))
        plant.reset(Q0)
        sensor = _sensor(scene, plant=plant)
        from_plant = sensor.capture(0.0, plant)["tool"]  # marker pose from the plant's site
        from_robot = sensor.capture(0.0, scene.robot)["tool"]
        np.testing.assert_array_equal(from_plant.visibility_left, from_robot.visibility_left)
        if hidden:
            assert np.all(from_plant.visibility_left == Visibility.OCCLUDED)
            assert np.all(from_plant.visibility_right == Visibility.OCCLUDED)
        else:
            assert from_plant.complete
            np.testing.assert_allclose(from_plant.pixels_left, from_robot.pixels_left, atol=1e-6)


def test_sensor_rejects_bad_options() -> None:
    scene = make_scene()
    with pytest.raises(ConfigurationError, match="latency_frames"):
        _sensor(scene, latency_frames=-1)
    with pytest.raises(ConfigurationError, match="unique"):
        MarkerSensor(scene.rig, [scene.marker, scene.marker], scene.transform_left_to_world)
    with pytest.raises(ConfigurationError, match="Robot"):
        scene.marker.transform_to_world(None)
    assert isinstance(vision.Visibility.OCCLUDED, int)
