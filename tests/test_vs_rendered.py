"""The rendered path of 6DVS: MuJoCo images of both cameras, ArUco detection, same pipeline.

Scene as in test_vs_control: the TX90, the 8 cm tool marker beside its flange, the 640×480
stereo pair (f = 800 px, baseline 0.25 m) 1.4 m in front of the §5.6.2 goal. The
:class:`~wbcf.vision.render.RenderedMarkerSensor` renders both cameras offscreen (EGL, or
OSMesa) and detects the markers with cv2.aruco; its frames go to the controllers unchanged.
The analytic :class:`~wbcf.vision.MarkerSensor` without noise is the reference.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.vision import (
    Marker,
    MarkerSensor,
    PinholeCamera,
    RenderedMarkerSensor,
    StereoRig,
    Visibility,
    look_at,
)
from wbcf.vision.scenario import (
    MARKER_PLACEMENT,
    REGULATION_TARGET,
    VisionScene,
    inverse_kinematics,
    pose_from_euler,
    rotation_angle,
    simulate,
)

from .helpers import REGULATION_START_OFFSET, regulation_scene, six_dvs_controller

pytest.importorskip("cv2")  # the rendered sensor's detector; CI installs it (dev extra)


@pytest.fixture(scope="module")
def regulation() -> tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray]:
    return regulation_scene()


def _camera_frame_pose(
    T_world_left: pin.SE3, position: list[float], tilt: tuple[float, ...]
) -> pin.SE3:
    """A marker at ``position`` in the left camera frame, facing the camera, tilted about its
    x and y axes and spun about its normal by ``tilt`` = (about x, about y, spin) [rad]."""
    facing = np.diag([1.0, -1.0, -1.0])  # marker z towards the camera, marker y up
    R = facing @ pin.exp3(np.array([tilt[0], tilt[1], 0.0])) @ pin.exp3(np.array([0, 0, tilt[2]]))
    return T_world_left * pin.SE3(R, np.array(position))


def _quat(T: pin.SE3) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a pose's rotation."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T.rotation).ravel())
    return quat


# ---------------------------------------------------------------------------------- cameras
def test_rendered_cameras_match_the_pinhole_model() -> None:
    """Six small emissive spheres (scene mocap bodies) in front of a rig with fx ≠ fy and an
    off-centre principal point (330, 232.5): the centroid of each sphere's image against the
    rig's projection of its centre, in both cameras.

    Measured: ≤ 0.05 px (the ellipse of a perspective sphere is centred 0.01-0.03 px off the
    projected centre; 4× multisampling). A y or z axis kept unflipped puts the spheres out of
    the image or mirrored, a half-pixel principal-point convention error gives 0.5 px, a
    swapped baseline sign 133-200 px: the bound is 0.1 px."""
    camera = PinholeCamera(fx=800.0, fy=760.0, cx=330.0, cy=232.5, width=640, height=480)
    rig = StereoRig.parallel(camera, 0.25)
    T_world_left = look_at([2.0, 2.0, 1.5], [4.0, 3.0, 1.2])  # looking away from the robot
    points_left = np.array(
        [
            [0.0, 0.0, 1.2],
            [0.25, 0.15, 1.5],
            [-0.3, 0.2, 1.4],
            [0.2, -0.2, 1.0],
            [-0.25, -0.15, 1.8],
            [0.4, 0.05, 2.0],
        ]
    )
    points_world = points_left @ np.asarray(T_world_left.rotation).T + T_world_left.translation
    bodies = "".join(
        f"<body name='dot{i}' mocap='true' pos='{p[0]} {p[1]} {p[2]}'>"
        "<geom type='sphere' size='0.01' material='dot' contype='0' conaffinity='0'/></body>"
        for i, p in enumerate(points_world)
    )
    scene = (
        "<mujoco><asset><material name='dot' rgba='0 0 1 1' emission='1' specular='0'/>"
        f"</asset><worldbody>{bodies}</worldbody></mujoco>"
    )
    plant = wbcf.MujocoPlant(wbcf.Description("tx90", scene=scene))
    behind = Marker("behind", 0.08, None, pin.SE3(np.eye(3), np.array([-5.0, -5.0, 0.0])))
    with RenderedMarkerSensor(rig, [behind], T_world_left, plant) as sensor:
        images = sensor.render()
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    worst = 0.0
    for image, expected in zip(images, rig.project(points_left), strict=True):
        blue = image[:, :, 2].astype(float) - np.maximum(image[:, :, 0], image[:, :, 1])
        weight = np.clip(blue, 0.0, None)
        for p in expected:
            w = weight * ((np.abs(u - p[0]) < 15) & (np.abs(v - p[1]) < 15))
            assert w.sum() > 30 * 255, f"no sphere near {p}"  # ≥ 30 px of sphere
            centroid = np.array([(w * u).sum(), (w * v).sum()]) / w.sum()
            worst = max(worst, float(np.linalg.norm(centroid - p)))
    assert worst < 0.1, f"{worst:.3f} px"


# ---------------------------------------------------------------------------------- corners
#: Target placements in the left camera frame: position [m], (tilt x, tilt y, spin) [rad].
TARGETS = [
    ([-0.10, -0.30, 1.5], (0.0, 0.0, 0.0)),
    ([-0.05, -0.30, 1.6], (0.5, 0.0, 0.7)),
    ([0.00, -0.32, 1.75], (-0.6, 0.3, 2.0)),
    ([-0.12, -0.28, 1.45], (0.3, -0.5, -2.5)),
    ([0.02, -0.33, 1.7], (0.0, 0.6, 0.3)),
    ([-0.02, -0.27, 1.4], (-0.4, -0.4, -1.0)),
]
#: Tool marker poses: offsets from the §5.6.2 goal, W_b [m, rad].
TOOL_OFFSETS = [
    np.zeros(6),
    0.5 * REGULATION_START_OFFSET,
    REGULATION_START_OFFSET,
    np.array([-0.15, 0.1, -0.1, 0.2, -0.2, 0.3]),
    np.array([0.1, -0.2, 0.2, 0.1, 0.3, 0.0]),
    np.array([0.0, 0.15, -0.15, 0.0, 0.0, 0.6]),
]


def test_detected_corners_agree_with_the_analytic_projection(
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
) -> None:
    """Six frames, each with the tool marker (8 cm, ArUco id 7) at one pose and a world
    target (8 cm, id 3) at another (tilted by up to 0.67 rad, spun), both cameras: 96
    corners against the noise-free analytic projection.

    Measured: RMS 0.21 px, at most 0.38 px, mean (0.01, −0.01) px. Every corner comes out
    inside the square, by 0.03-0.29 px (0.15 px on average): cv2.cornerSubPix on the blurred
    L-corner of an antialiased, mipmapped print. Bounds: at most 0.6 px (the "about 1 px" of
    a detector halved, 1.6× the worst measured), RMS 0.3 px, mean 0.1 px per axis (a
    half-pixel convention error gives a mean of 0.5 px, a wrong corner order tens of px)."""
    scene, _, _, q_goal = regulation
    T_wl = scene.transform_left_to_world
    target = Marker("target", 0.08, None, _camera_frame_pose(T_wl, *TARGETS[0]))
    reference = scene.sensor(markers=(target,))
    errors = []
    with RenderedMarkerSensor(
        scene.rig, [scene.marker, target], T_wl, scene.plant, marker_ids={"tool": 7, "target": 3}
    ) as sensor:
        for offset, (position, tilt) in zip(TOOL_OFFSETS, TARGETS, strict=True):
            pose = pose_from_euler(REGULATION_TARGET + offset) * MARKER_PLACEMENT
            scene.plant.reset(inverse_kinematics(scene.robot, scene.marker, pose, seed=q_goal))
            source = {
                "tool": scene.marker.transform_to_world(scene.plant),
                "target": _camera_frame_pose(T_wl, position, tilt),
            }
            rendered, analytic = sensor.capture(0.0, source), reference.capture(0.0, source)
            for name in ("tool", "target"):
                assert analytic[name].complete, (name, offset)
                assert rendered[name].complete, f"{name} not detected at {offset} / {position}"
                errors.append(rendered[name].pixels_left - analytic[name].pixels_left)
                errors.append(rendered[name].pixels_right - analytic[name].pixels_right)
    e = np.concatenate(errors)
    distance = np.linalg.norm(e, axis=1)
    assert e.shape == (96, 2)
    assert distance.max() < 0.6, f"{distance.max():.3f} px"
    assert math.sqrt(float(np.mean(distance**2))) < 0.3
    assert np.all(np.abs(e.mean(axis=0)) < 0.1), e.mean(axis=0)


def test_markers_not_detected_are_reported_not_seen() -> None:
    """A box hides one marker and one corner of another, a third is turned away (its plain
    backing shows), a fourth is beside the image: none is guessed, all pixels NaN; the reason
    is the geometric one where the analytic model has it, OCCLUDED ("not detected")
    otherwise. A fifth marker, in plain view, is found."""
    T_world_left = look_at([2.0, 2.0, 1.5], [4.0, 3.0, 1.2])
    rig = StereoRig.parallel(
        PinholeCamera(fx=800.0, fy=800.0, cx=320.0, cy=240.0, width=640, height=480), 0.25
    )

    def at(position: list[float], tilt: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> pin.SE3:
        return _camera_frame_pose(T_world_left, position, tilt)

    box = at([0.0, 0.0, 1.0])  # a 24 cm square box 1 m in front of the rig
    scene = (
        "<mujoco><worldbody><geom type='box' size='0.12 0.12 0.01' rgba='0.2 0.4 0.8 1' "
        f"pos='{box.translation[0]} {box.translation[1]} {box.translation[2]}' "
        f"quat='{' '.join(str(x) for x in _quat(box))}'/></worldbody></mujoco>"
    )
    plant = wbcf.MujocoPlant(wbcf.Description("tx90", scene=scene))
    markers = [
        Marker("visible", 0.08, None, at([0.3, 0.1, 1.5])),
        Marker("hidden", 0.06, None, at([0.0, 0.0, 1.4])),
        Marker("corner_hidden", 0.08, None, at([-0.2, -0.17, 1.5])),
        Marker("turned_away", 0.08, None, at([-0.3, 0.25, 1.5], (math.pi, 0.0, 0.0))),
        Marker("beside", 0.08, None, at([1.2, 0.0, 1.5])),
    ]
    analytic = MarkerSensor(rig, markers, T_world_left, plant=plant)
    with RenderedMarkerSensor(rig, markers, T_world_left, plant) as sensor:
        frame = sensor.capture(0.0)
    truth = analytic.capture(0.0)
    assert frame["visible"].complete
    seen, occluded = Visibility.SEEN, Visibility.OCCLUDED
    for side in ("left", "right"):
        for name in ("hidden", "corner_hidden", "turned_away", "beside"):
            view = frame[name]
            assert np.isnan(getattr(view, f"pixels_{side}")).all(), (name, side)
            assert not getattr(view, f"seen_{side}").any(), (name, side)
        visibility = {m.name: list(getattr(frame[m.name], f"visibility_{side}")) for m in markers}
        assert visibility["hidden"] == [occluded] * 4
        assert visibility["turned_away"] == [Visibility.BACK_FACING] * 4
        assert visibility["beside"] == [Visibility.OUTSIDE_IMAGE] * 4
        # the analytic model still sees one to three corners; the detector, which needs all
        # four, reports none
        partial = getattr(truth["corner_hidden"], f"visibility_{side}")
        assert 1 <= int(np.sum(partial == seen)) <= 3, partial
        assert int(np.sum(partial == seen)) + int(np.sum(partial == occluded)) == 4, partial
        assert visibility["corner_hidden"] == [occluded] * 4


def test_frames_come_at_30_hz_one_frame_late(
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
) -> None:
    """update() at 500 Hz for 0.2 s: 6 captures (one per 1/30 s period), each delivered 1/30 s
    after it was taken, None before the first delivery."""
    scene, _, _, q_goal = regulation
    scene.plant.reset(q_goal)
    with RenderedMarkerSensor(
        scene.rig, [scene.marker], scene.transform_left_to_world, scene.plant
    ) as sensor:
        frames = [sensor.update(0.002 * k) for k in range(100)]
    assert all(f is None for f in frames[:17]) and frames[17] is not None  # t = 0.034 s
    delivered = {f.index: f for f in frames if f is not None}
    assert sorted(delivered) == [0, 1, 2, 3, 4]  # frame 5 (t = 0.168 s) is due at 0.201 s
    for f in delivered.values():
        assert f.t_available - f.t_capture == pytest.approx(1 / 30)
        assert f["tool"].complete


# ---------------------------------------------------------------------------------- closed loop
@pytest.fixture
def rendered_sensor(
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
) -> Iterator[RenderedMarkerSensor]:
    scene = regulation[0]
    sensor = RenderedMarkerSensor(
        scene.rig, [scene.marker], scene.transform_left_to_world, scene.plant
    )
    yield sensor
    sensor.close()


def test_6dvs_regulation_with_rendered_images_converges(
    regulation: tuple[VisionScene, pin.SE3, np.ndarray, np.ndarray],
    rendered_sensor: RenderedMarkerSensor,
) -> None:
    """§5.6.2 as in test_vs_control (adaptive torque law, kp = 1.5 /s, 356 mm and 0.32 rad
    away), every measurement from rendered images (30 Hz, one frame late): 180 frames in 6 s.

    Measured: 54 mm at 2 s, 3.9 mm at 4 s, 0.60 mm and 0.0086 rad at 6 s (the analytic sensor:
    0.18 mm at 6 s, 1e-5 rad at 8 s). The rest is the detector's bias (~0.2 px per corner,
    ~2 mm of stereo depth per corner at 1.4 m): the loop settles where the measured pose
    equals the goal. The marker is detected in every frame (no holding after the first
    frame's latency); 43 % of the largest torque limit."""
    scene, goal, q0, _ = regulation
    controller = six_dvs_controller(scene, goal)
    log = simulate(scene, controller, rendered_sensor, 6.0, q0=q0)
    start = float(np.linalg.norm(log.position[0] - goal.translation))
    at_2s = float(np.linalg.norm(log.position[log.index(2.0)] - goal.translation))
    position = float(np.linalg.norm(log.position[-1] - goal.translation))
    angle = rotation_angle(log.rotation[-1], goal.rotation)
    assert start > 0.3
    assert at_2s < 0.1, f"{at_2s * 1e3:.1f} mm"
    assert position < 1.5e-3, f"{position * 1e3:.3f} mm"
    assert angle < 0.02, f"{angle:.4f} rad"
    assert not log.holding[log.t > 0.1].any()
    assert np.all(np.abs(log.tau) <= scene.robot.limits.tau_max)
