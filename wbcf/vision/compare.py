"""Chapter 6 reproduced: tests 1-5 for IBVS, PBVS, 2½D and 6DVS, and Table 6.3 recomputed.

Every scheme runs through the same law: the nominal reference with the second-order sliding
surface (5.55-5.58), the uncalibrated joint reference (5.61) and the torque law (5.63-5.64),
on the TX90 in MuJoCo, the stereo sensor at 30 Hz one frame late.

The tests (§6.2) start and end at the marker poses whose left-image corners are those of
Table 6.2 (fitted with :func:`~wbcf.vision.pose.pose_from_pixels` for the 8 cm marker and
the 800 px cameras; the fits leave at most 0.41 px RMS), except the starts of tests 3 and 3b
(below). The desired features are taught by showing: what each scheme measures, with the
controller's rig model, at the desired pose.

* test 1: large translation and rotation; test 2: 90° about the optical axis;
* test 3: the local minimum: the stereo IBVS (16×6) stops with a residual feature error,
  6DVS reaches the goal. From Table 6.2's test-3 pixels (:data:`TABLE_6_2_TEST3`) the
  stereo IBVS has no local minimum at all, so the test runs to Table 6.2's test-5 goal from a
  start found by a search. The IBVS velocity :math:`-k_p L^+ e` (current L, true depths;
  :math:`e = s - s^*`) vanishes where :math:`L^T e = 0`, and there the Jacobian of the
  closed loop in the 6 pose coordinates is :math:`-k_p (L^T L)^{-1} \\nabla^2 (\\tfrac12
  \\lVert e\\rVert^2)`: the attracting equilibria are the local minima of
  :math:`\\lVert s - s^*\\rVert^2` (the integral of the reference does not change this).
  Levenberg-Marquardt from 21 000 poses (every rotation, 0.7-2 m) and the IBVS flow from
  36 000 poses seen by both cameras find none but the goal for Table 6.2's test-3 goal (nor
  for test 1's); for test 5's (the marker 45° from the line of sight) they find one: the
  marker turned 79.2° about an axis in its plane, 5.3 mm off, 5.0 px RMS left (4.1 px
  right) of residual, Hessian positive definite, eigenvalues of the linearization
  −0.89 … −1.02 :math:`k_p`, reachable and seen by both cameras, with an index-1 saddle
  (6.5 px, 44.7°) between it and the goal. Half of the starts in view flow to it; the start
  here is one (90° from the goal about that axis, 19 cm away; 95 % of ±3 px perturbations
  of its pixels flow there too), chosen so that 6DVS's straight path in
  :math:`\\theta_s` keeps the marker facing both cameras (≤ 51°), given by its left pixels;
* test 3b (added): Table 6.2's test-3 goal from a start tilted to the mirror side, where the
  left-camera IBVS (8×6, the textbook case, run as an extra column in tests 3 and 3b; in
  test 3 it turns the marker out of view) settles at the mirrored pose (the stereo IBVS
  does not: the right image removes that minimum once it weighs 1.4 % of the left one);
* test 4: test 1 with :math:`\\hat f = 1.1 f` (both cameras) and
  :math:`\\hat T_c^b = 1.1\\,T_c^b` read as a 10 % error of :math:`R_{C_l}^b`
  (:func:`~wbcf.vision.scenario.perturbed_rotation`: 7.0°; the controllers use no
  translation of the rig); test 5: test 5's pixels, then at ``change_time`` (30 s in the
  source; 10 s by default here) only the desired orientation changes, by 0.8 rad about the
  marker's normal.

Defaults: tests 1-4 last 12 s, test 5 20 s; gains kp = 1 /s, k1 = 0.5 /s, κ = 2 /s, the
model's exact inertial parameters (no adaptation), noise-free pixels.

The rig: the left camera at (1.01, −0.97, 0.99) m looking at (0.64, 0.27, 0.83) m, image
upright: every start and goal of the 5 tests reachable with ≥ 0.1 rad to the joint limits
and seen completely by both cameras.

The configurations (:func:`chapter6_configurations`) do not come from random restarts: each
test names the branch of its goal by a configuration near it (:attr:`Chapter6Test.goal_branch`),
the goal is followed from there and the start from the goal
(:func:`~wbcf.vision.scenario.follow_pose`), so start and goal are on one branch of the
inverse kinematics (shoulder, elbow and wrist), joined by the screw motion between their
poses with every joint ≥ 0.1 rad from its limits along it: the margin is there in the
direction of the motion. (Restarts found test 2's start on the other wrist branch, where
joint 6 reaches its stop 1.2 s into the turn.) A run in which a joint still reaches a limit
(within :data:`LIMIT_TOLERANCE`) is reported as such, with the joint and the time, and not
scored in the table.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.loop import jsonable
from wbcf.outputs import atomic, prepare_folder, write_text
from wbcf.vision.adaptive import AdaptiveTorqueLaw
from wbcf.vision.camera import PinholeCamera, look_at
from wbcf.vision.control import SlidingGains, VisualServoController
from wbcf.vision.pose import pose_from_pixels
from wbcf.vision.scenario import (
    CAMERA,
    VIRTUAL,
    ServoLog,
    VisionScene,
    follow_pose,
    path_straightness,
    perturbed_rotation,
    rotation_angle,
    simulate,
    stereo_rig,
    tool_marker,
)
from wbcf.vision.schemes import SCHEMES, FeatureScheme, make_scheme
from wbcf.vision.sensor import MarkerSensor
from wbcf.vision.stereo import StereoRig
from wbcf.vision.tracking import FeatureTracker

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

#: The rig of chapter 6's tests: left camera position and the point it looks at [m].
RIG_EYE = np.array([1.01, -0.97, 0.99])
RIG_LOOK_AT = np.array([0.64, 0.27, 0.83])
#: Scheme names in the order of the table.
SCHEME_ORDER = ("ibvs", "pbvs", "2.5d", "6dvs")
LABELS = {
    "ibvs": "IBVS (stereo)",
    "ibvs-left": "IBVS (left)",
    "pbvs": "PBVS",
    "2.5d": "HYVS (2½D)",
    "6dvs": "6DVS",
}


@dataclass(frozen=True)
class Chapter6Test:
    """One test of §6.2.

    Attributes:
        number, title: as in the source.
        initial, desired: left-image corner pixels (Table 6.2; the starts of tests 3 and 3b
            are found, see the module), shape (4, 2) [px].
        focal_error: relative error of the controller's focal lengths (test 4: 0.1).
        rotation_error: relative error of the controller's :math:`R_{C_l}^b` (test 4: 0.1).
        orientation_change: rotation vector of the change of the desired orientation, in the
            marker frame [rad] (test 5), applied at ``change_time``.
        goal_branch: a configuration near the goal that names its branch of the inverse
            kinematics [rad]; the goal's configuration is followed from it (default: test 1's
            goal, elbow up, wrist q5 > 0).
    """

    number: str
    title: str
    initial: tuple[tuple[float, float], ...]
    desired: tuple[tuple[float, float], ...]
    focal_error: float = 0.0
    rotation_error: float = 0.0
    orientation_change: tuple[float, float, float] | None = None
    goal_branch: tuple[float, ...] = (-0.15, 0.83, 0.78, 1.85, 0.79, 1.18)


#: How close to a joint limit counts as reaching it [rad].
LIMIT_TOLERANCE = 0.005

_TEST1_I = ((207, 254), (194, 212), (213, 200), (225, 238))
_TEST1_D = ((422, 379), (406, 307), (471, 290), (486, 360))
_TEST5_D = ((291, 444), (304, 382), (367, 376), (354, 434))
#: Table 6.2's test 3 (initial, desired left pixels): no scheme stalls from it here; its goal
#: is test 3b's.
TABLE_6_2_TEST3: tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]] = (
    ((318, 224), (304, 191), (312, 177), (325, 208)),
    ((226, 228), (200, 184), (244, 159), (269, 203)),
)

TESTS: dict[str, Chapter6Test] = {
    "1": Chapter6Test("1", "large translation and rotation", _TEST1_I, _TEST1_D),
    "2": Chapter6Test(
        "2",
        "90° about the optical axis",
        ((195, 177), (236, 153), (260, 195), (219, 219)),
        ((219, 219), (195, 177), (236, 153), (260, 195)),
        # wrist q5 < 0: from the default branch joint 4 would run into its stop on the way
        goal_branch=(0.61, 0.13, 1.50, 0.54, -0.69, 2.46),
    ),
    # the start found by the search of the stereo IBVS's local minima (module docstring)
    "3": Chapter6Test(
        "3", "local minimum", ((285, 263), (347, 251), (360, 331), (298, 349)), _TEST5_D
    ),
    "3b": Chapter6Test(
        "3b",
        "local minimum, mirrored tilt",
        ((280, 201), (242, 178), (264, 160), (302, 184)),
        TABLE_6_2_TEST3[1],
    ),
    "4": Chapter6Test("4", "calibration errors f̂ = 1.1 f, T̂ = 1.1 T", _TEST1_I, _TEST1_D, 0.1, 0.1),
    "5": Chapter6Test(
        "5",
        "pure orientation change",
        _TEST1_I,
        _TEST5_D,
        orientation_change=(0.0, 0.0, 0.8),
    ),
}


@dataclass
class CompareConfig:
    """Options of the comparison.

    Attributes:
        duration: length of tests 1-4 [s].
        change_time: test 5, when the desired orientation changes [s] (30 s in the source).
        test5_duration: length of test 5 [s].
        gains: the nominal reference's gains (the same for every scheme).
        noise_px: pixel noise of the sensor [px].
        gamma: adaptation gain of the torque law (0: the model's parameters, no adaptation).
        seed: seed of the sensor noise.
    """

    duration: float = 12.0
    change_time: float = 10.0
    test5_duration: float = 20.0
    gains: SlidingGains = field(
        default_factory=lambda: SlidingGains(kp=1.0, k1=0.5, k2=0.0, kappa=2.0)
    )
    noise_px: float = 0.0
    gamma: float = 0.0
    seed: int = 0


def chapter6_rig_pose() -> pin.SE3:
    """The left camera's pose in the world for the chapter 6 tests (maps left to world)."""
    return look_at(RIG_EYE, RIG_LOOK_AT)


def scaled_rig(rig: StereoRig, focal_error: float) -> StereoRig:
    """The rig with both cameras' focal lengths scaled by (1 + focal_error)."""
    if focal_error == 0.0:
        return rig

    def scaled(c: PinholeCamera) -> PinholeCamera:
        s = 1.0 + focal_error
        return PinholeCamera(c.fx * s, c.fy * s, c.cx, c.cy, c.width, c.height, c.distortion)

    return StereoRig(scaled(rig.left), scaled(rig.right), rig.transform_left_to_right)


def start_and_goal(test: Chapter6Test) -> tuple[pin.SE3, pin.SE3, float]:
    """The initial and desired marker poses in the left camera frame and the worst fit [px]."""
    marker = tool_marker()
    start = pose_from_pixels(CAMERA, marker, test.initial)
    goal = pose_from_pixels(CAMERA, marker, test.desired)
    return start.pose, goal.pose, max(start.rms, goal.rms)


@dataclass
class SchemeRun:
    """One scheme on one test: the log and the measured figures."""

    test: str
    scheme: str
    log: ServoLog
    desired_world: pin.SE3
    desired_pixels: Array
    metrics: dict[str, Any]


def _view_at(scene: VisionScene, sensor: MarkerSensor, q: Array) -> Any:
    scene.plant.reset(q)
    return sensor.capture(0.0, scene.plant)[scene.marker.name]


def _make_controller(
    scene: VisionScene, scheme: FeatureScheme, R_hat: Array, config: CompareConfig
) -> VisualServoController:
    tracker = FeatureTracker(scheme, scene.marker, R_base_to_left=R_hat)
    law = AdaptiveTorqueLaw(scene.robot, gamma=config.gamma)
    return VisualServoController(scene.robot, tracker, config.gains, law, dt=scene.plant.control_dt)


@dataclass(frozen=True)
class Chapter6Configurations:
    """A test's joint configurations [rad], on the goal's branch (see the module).

    Attributes:
        goal: the marker at the goal; start: at the start; changed: at test 5's changed goal
            (None for the other tests).
    """

    goal: Array
    start: Array
    changed: Array | None


def _marker_poses(test: Chapter6Test, scene: VisionScene) -> tuple[pin.SE3, pin.SE3, pin.SE3]:
    """The start, goal and final goal (test 5: after the change) marker poses in the world."""
    T_wl = scene.transform_left_to_world
    start_left, goal_left, _ = start_and_goal(test)
    goal_world = T_wl * goal_left
    final = goal_world
    if test.orientation_change is not None:
        change = pin.SE3(pin.exp3(np.asarray(test.orientation_change)), np.zeros(3))
        final = goal_world * change
    return T_wl * start_left, goal_world, final


def chapter6_configurations(
    test: Chapter6Test, scene: VisionScene, *, max_step: float = 0.02
) -> Chapter6Configurations:
    """The goal followed from ``test.goal_branch``, the start and the changed goal from the goal
    (:func:`~wbcf.vision.scenario.follow_pose`, ≥ 0.1 rad from the limits all along).

    Raises:
        WbcfError: a path comes within 0.1 rad of a limit or crosses a singularity.
    """
    robot, marker = scene.robot, scene.marker
    start_world, goal_world, final_world = _marker_poses(test, scene)
    q_goal = follow_pose(robot, marker, test.goal_branch, goal_world, max_step=max_step)
    q0 = follow_pose(robot, marker, q_goal, start_world, max_step=max_step)
    changed = None
    if test.orientation_change is not None:
        changed = follow_pose(robot, marker, q_goal, final_world, max_step=max_step)
    return Chapter6Configurations(q_goal, q0, changed)


def run_test(
    test: Chapter6Test,
    scheme_name: str,
    config: CompareConfig | None = None,
    scene: VisionScene | None = None,
    *,
    q0: npt.ArrayLike | None = None,
) -> SchemeRun:
    """Run one scheme on one test and measure it (see :func:`measure`).

    Args:
        q0: a start configuration instead of :func:`chapter6_configurations`' (it must put
            the marker at the test's start, within 1 µm and 1 µrad) [rad].
    """
    config = config or CompareConfig()
    scene = scene or VisionScene.create(chapter6_rig_pose())
    T_wl = scene.transform_left_to_world
    start_world, goal_world, changed_world = _marker_poses(test, scene)
    robot = scene.robot
    configurations = chapter6_configurations(test, scene)
    q_goal = configurations.goal
    if q0 is None:
        q0 = configurations.start
    else:
        q0 = np.asarray(q0, dtype=np.float64)
        off = pin.log6(scene.marker_pose(q0).inverse() * start_world).vector
        if q0.shape != (robot.nq,) or float(np.abs(off).max()) > 1e-6:
            raise ConfigurationError(
                f"test {test.number}: q0 must be {robot.nq} joint positions that put the "
                f"marker at the test's start (off by {np.abs(off).max():.3g} m / rad)"
            )
    model_rig = scaled_rig(scene.rig, test.focal_error)
    scheme = make_scheme(scheme_name, model_rig, scene.marker, virtual=VIRTUAL)
    R_hat = perturbed_rotation(T_wl.rotation.T, test.rotation_error)
    controller = _make_controller(scene, scheme, R_hat, config)
    teach = scene.sensor(occlusion=False)

    def taught(q: Array, what: str) -> Array:
        """Teach by showing: the features the tracker measures with the robot at q."""
        measured = controller.tracker.measure(_view_at(scene, teach, q))
        if measured is None:
            raise ConfigurationError(f"test {test.number}: {what} is not seen completely")
        return measured[1]

    desired = taught(q_goal, "the goal")
    controller.set_target(desired)
    duration = config.duration
    on_tick = None
    if configurations.changed is not None:
        duration = config.test5_duration
        changed_features = taught(configurations.changed, "the changed goal")

        def on_tick(k: int, t: float, plant: Any) -> None:
            if abs(t - config.change_time) < 0.5 * plant.control_dt:
                controller.set_target(changed_features)

    sensor = scene.sensor(noise_px=config.noise_px, seed=config.seed)
    log = simulate(scene, controller, sensor, duration, q0=q0, on_tick=on_tick)
    metrics = measure(log, scene, goal_world, changed_world, test, config)
    return SchemeRun(
        test.number, scheme_name, log, changed_world, scene.left_pixels(changed_world), metrics
    )


def measure(
    log: ServoLog,
    scene: VisionScene,
    goal_world: pin.SE3,
    final_goal_world: pin.SE3,
    test: Chapter6Test,
    config: CompareConfig,
) -> dict[str, Any]:
    """The figures of one run.

    * ``cartesian_straightness``: max deviation of the marker-centre path from its chord
      divided by the path length (for test 5: until the change).
    * ``feature_straightness``: the same for each corner's left-image path, the worst corner.
    * ``final_position_error_mm``, ``final_orientation_error_deg``: marker pose against the
      (final) goal, at the end; ``final_pixel_error_px``: RMS of the left-image corner errors.
    * ``final_speed_mm_s``, ``final_turn_rate_deg_s``: marker-centre speed and turn rate over
      the last 0.5 s.
    * ``local_minimum``: the run ends away from the goal (> 2 mm or > 1°) with a residual
      feature error (> 0.05 px) and settles there: over the last quarter of the run (of its
      last phase for test 5) the marker moved (and turned) less than half the error that
      is left: V → 0 with s ≠ s_d.
    * ``translation_mm`` (tests 2 and 5): the translation a pure rotation causes: how far the
      marker centre strays, after the rotation began (t = 0 for test 2, the change for
      test 5), from the segment joining where it was then to the goal position (any residual
      convergence along that segment is not counted).
    * ``joint_limit``: the first joint that came within :data:`LIMIT_TOLERANCE` of a limit
      (``joint``, time ``t_s``, position ``q_rad``, ``limit_rad``), or None. A run with one
      is not scored in the table (:func:`table_rows`): its figures measure the stop, not the
      scheme.
    """
    end = len(log.t) - 1
    phase_end = end
    phase_start = 0.0
    if test.orientation_change is not None:
        phase_end = log.index(config.change_time)
        phase_start = config.change_time
    path = log.position[: phase_end + 1]
    deviation, length = path_straightness(path)
    feature = []
    for i in range(4):
        d, n = path_straightness(log.pixels[: phase_end + 1, i])
        feature.append(d / n if n > 1e-9 else 0.0)
    goal_pixels = scene.left_pixels(final_goal_world)
    pixel_error = float(np.sqrt(np.mean((log.pixels[end] - goal_pixels) ** 2)))
    position_error = float(np.linalg.norm(log.position[end] - final_goal_world.translation))
    angle_error = rotation_angle(log.rotation[end], final_goal_world.rotation)
    k_half = log.index(log.t[end] - 0.5)
    span = max(log.t[end] - log.t[k_half], 1e-9)
    speed = float(np.linalg.norm(log.position[end] - log.position[k_half]) / span)
    turn_rate = rotation_angle(log.rotation[end], log.rotation[k_half]) / span
    metrics: dict[str, Any] = {
        "path_length_m": length,
        "cartesian_deviation_mm": deviation * 1e3,
        "cartesian_straightness": deviation / length if length > 1e-9 else 0.0,
        "feature_straightness": float(max(feature)),
        "final_position_error_mm": position_error * 1e3,
        "final_orientation_error_deg": math.degrees(angle_error),
        "final_pixel_error_px": pixel_error,
        "final_speed_mm_s": speed * 1e3,
        "final_turn_rate_deg_s": math.degrees(turn_rate),
        "local_minimum": _stalled(log, final_goal_world, phase_start, pixel_error),
        "held_ticks": int(np.sum(log.holding)),
        "max_torque_ratio": float(np.max(np.abs(log.tau) / scene.robot.limits.tau_max)),
        "joint_limit": joint_limit(log, scene),
    }
    goal_position = np.asarray(final_goal_world.translation)
    if test.number == "2":
        metrics["translation_mm"] = _off_segment(log.position, goal_position) * 1e3
    if test.orientation_change is not None:
        k = log.index(config.change_time)
        metrics["translation_mm"] = _off_segment(log.position[k:], goal_position) * 1e3
        metrics["error_before_change_mm"] = float(
            np.linalg.norm(log.position[k] - goal_world.translation) * 1e3
        )
    return metrics


def joint_limit(log: ServoLog, scene: VisionScene) -> dict[str, Any] | None:
    """The first tick at which a joint is within :data:`LIMIT_TOLERANCE` of a limit (or past
    it): the joint, the time [s], its position and the limit [rad]; None if none is."""
    limits = scene.robot.limits
    lo, hi = limits.q_min, limits.q_max
    spare = np.minimum(log.q - lo, hi - log.q)
    reached = np.argwhere(spare <= LIMIT_TOLERANCE)
    if len(reached) == 0:
        return None
    k, i = (int(x) for x in reached[0])  # row-major: the earliest tick, then the first joint
    q = float(log.q[k, i])
    return {
        "joint": scene.robot.joint_names[i],
        "t_s": float(log.t[k]),
        "q_rad": q,
        "limit_rad": float(lo[i] if q - lo[i] < hi[i] - q else hi[i]),
    }


def _stalled(log: ServoLog, goal: pin.SE3, phase_start: float, pixel_error: float) -> bool:
    """Whether the run settles away from the goal (see :func:`measure`)."""
    end = len(log.t) - 1
    earlier = log.index(log.t[end] - 0.25 * (log.t[end] - phase_start))
    p = float(np.linalg.norm(log.position[end] - goal.translation))
    a = rotation_angle(log.rotation[end], goal.rotation)
    moved_p = float(np.linalg.norm(log.position[end] - log.position[earlier]))
    moved_a = rotation_angle(log.rotation[end], log.rotation[earlier])
    far_p, far_a = p > 2e-3, a > math.radians(1.0)
    if pixel_error <= 0.05 or not (far_p or far_a):
        return False
    return (not far_p or moved_p < 0.5 * p) and (not far_a or moved_a < 0.5 * a)


def _off_segment(path: Array, goal: Array) -> float:
    """Largest distance of the points of ``path`` from the segment path[0] → goal."""
    a = path[0]
    d = goal - a
    n2 = float(d @ d)
    s = np.zeros(len(path)) if n2 < 1e-18 else np.clip((path - a) @ d / n2, 0.0, 1.0)
    return float(np.max(np.linalg.norm(path - (a + s[:, None] * d), axis=1)))


def path_deviation(path: Array, reference: Array) -> float:
    """Largest distance from a point of ``path`` to the polyline ``reference`` [same units]."""
    a, b = reference[:-1], reference[1:]
    d = b - a
    n2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
    worst = 0.0
    for p in path[:: max(1, len(path) // 400)]:
        s = np.clip(np.sum((p - a) * d, axis=1) / n2, 0.0, 1.0)
        worst = max(worst, float(np.min(np.linalg.norm(a + s[:, None] * d - p, axis=1))))
    return worst


@dataclass
class Comparison:
    """Every run of a comparison, by test and scheme."""

    config: CompareConfig
    runs: dict[str, dict[str, SchemeRun]] = field(default_factory=dict)
    fit_rms_px: dict[str, float] = field(default_factory=dict)

    def metrics(self) -> dict[str, dict[str, dict[str, Any]]]:
        """The measured figures, by test and scheme (with test 4's deviation from test 1)."""
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for test, by_scheme in self.runs.items():
            out[test] = {}
            for scheme, run in by_scheme.items():
                m = dict(run.metrics)
                if test == "4" and scheme in self.runs.get("1", {}):
                    reference_run = self.runs["1"][scheme]
                    if reference_run.metrics["joint_limit"] is not None:
                        m["reference_joint_limit"] = reference_run.metrics["joint_limit"]
                    reference = reference_run.log.position
                    deviation = path_deviation(run.log.position, reference)
                    m["deviation_from_calibrated_path_mm"] = deviation * 1e3
                    m["deviation_from_calibrated_path"] = deviation / max(m["path_length_m"], 1e-9)
                out[test][scheme] = m
        return out


def run_comparison(
    tests: Sequence[str] = ("1", "2", "3", "3b", "4", "5"),
    schemes: Sequence[str] = SCHEME_ORDER,
    config: CompareConfig | None = None,
    progress: bool = False,
) -> Comparison:
    """Run the chapter 6 tests for the schemes (the left-only IBVS is added for 3 and 3b)."""
    config = config or CompareConfig()
    unknown = [t for t in tests if t not in TESTS]
    if unknown:
        raise ConfigurationError(f"unknown tests {unknown}; tests are: {list(TESTS)}")
    result = Comparison(config)
    scene = VisionScene.create(chapter6_rig_pose())
    for number in tests:
        test = TESTS[number]
        result.fit_rms_px[number] = start_and_goal(test)[2]
        names = list(schemes)
        if number in ("3", "3b") and "ibvs" in names and "ibvs-left" not in names:
            names.insert(names.index("ibvs") + 1, "ibvs-left")
        result.runs[number] = {}
        for name in names:
            start = time.perf_counter()
            run = result.runs[number][name] = run_test(test, name, config, scene)
            reached = run.metrics["joint_limit"]
            if reached is not None:
                logger.warning(
                    "test %s %s: %s reached its limit at %.2f s (not scored)",
                    number,
                    name,
                    reached["joint"],
                    reached["t_s"],
                )
            if progress:
                print(
                    f"test {number} {name}: {time.perf_counter() - start:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return result


def _unscored(v: dict[str, Any]) -> str | None:
    """The cell of a run that reached a joint limit (or whose reference run, test 1 for test
    4, did), None for a run that is scored."""
    for key, where in (("joint_limit", ""), ("reference_joint_limit", " in test 1")):
        reached = v.get(key)
        if reached is not None:
            return f"not scored: {reached['joint']} at its limit at {reached['t_s']:.2f} s{where}"
    return None


def _mark(ok: bool) -> str:
    return "✓" if ok else "✗"


def _robust(v: dict[str, Any]) -> bool:
    deviation = v.get("deviation_from_calibrated_path", 1.0)
    return bool(v["final_position_error_mm"] < 2.0 and deviation < 0.05)


def table_rows(result: Comparison) -> list[tuple[str, dict[str, str]]]:
    """Table 6.3 recomputed: one (criterion, {scheme: cell}) per row.

    Marks: straight paths when max deviation / length < 2 %; no local minimum when the run
    does not stop away from the goal; robust to calibration errors when test 4 ends < 2 mm
    from the goal (it converges to the taught goal) with a path within 5 % (of its length)
    of test 1's; decoupled when the pure
    orientation change (test 5) or the pure rotation (test 2) moves the marker centre < 1 mm.
    A run in which a joint reached its limit is not scored: its cell names the joint and the
    time.
    """
    m = result.metrics()
    rows: list[tuple[str, dict[str, str]]] = []

    def row(label: str, test: str, cell: Any) -> None:
        if test in m:
            rows.append((label, {s: _unscored(v) or cell(v) for s, v in m[test].items()}))

    row(
        "Straight Cartesian path (test 1, max dev / length)",
        "1",
        lambda v: (
            f"{_mark(v['cartesian_straightness'] < 0.02)} {100 * v['cartesian_straightness']:.2f} %"
        ),
    )
    row(
        "Straight feature path (test 1, worst corner, left image)",
        "1",
        lambda v: (
            f"{_mark(v['feature_straightness'] < 0.02)} {100 * v['feature_straightness']:.2f} %"
        ),
    )
    row(
        "Final error (test 1): mm / deg / px",
        "1",
        lambda v: (
            f"{v['final_position_error_mm']:.3f} / {v['final_orientation_error_deg']:.3f}"
            f" / {v['final_pixel_error_px']:.3f}"
        ),
    )
    for t in ("3", "3b"):
        row(
            f"No local minimum (test {t}): stopped at mm / deg, residual px",
            t,
            lambda v: (
                f"{_mark(not v['local_minimum'])} {v['final_position_error_mm']:.2f} / "
                f"{v['final_orientation_error_deg']:.2f}, {v['final_pixel_error_px']:.3f}"
            ),
        )
    row(
        "Robust to calibration errors (test 4): path dev. from test 1 mm (%), final mm",
        "4",
        lambda v: (
            f"{_mark(_robust(v))} "
            f"{v.get('deviation_from_calibrated_path_mm', float('nan')):.1f} "
            f"({100 * v.get('deviation_from_calibrated_path', float('nan')):.1f} %), "
            f"{v['final_position_error_mm']:.2f}"
        ),
    )
    row(
        "Decoupled: translation by a pure orientation change (test 5) mm",
        "5",
        lambda v: f"{_mark(v['translation_mm'] < 1.0)} {v['translation_mm']:.2f}",
    )
    row(
        "Decoupled: translation during the 90° optical-axis rotation (test 2) mm",
        "2",
        lambda v: f"{_mark(v['translation_mm'] < 1.0)} {v['translation_mm']:.2f}",
    )
    return rows


def format_table(result: Comparison) -> str:
    """Table 6.3 recomputed, as a Markdown table."""
    schemes: list[str] = []
    for by_scheme in result.runs.values():
        for s in by_scheme:
            if s not in schemes:
                schemes.append(s)
    order = [s for s in (*SCHEME_ORDER[:1], "ibvs-left", *SCHEME_ORDER[1:]) if s in schemes]
    order += [s for s in schemes if s not in order]
    header = "| criterion | " + " | ".join(LABELS.get(s, s) for s in order) + " |"
    lines = [header, "|" + "---|" * (len(order) + 1)]
    for label, cells in table_rows(result):
        lines.append(f"| {label} | " + " | ".join(cells.get(s, "—") for s in order) + " |")
    return "\n".join(lines)


def plot_test(result: Comparison, test: str, path: str | Path) -> Path:
    """Left-image corner paths (top) and the marker centre's Cartesian path (bottom), per scheme."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result.runs[test]
    n = len(runs)
    fig = plt.figure(figsize=(4.2 * n, 8.0), constrained_layout=True)
    fig.suptitle(f"test {test}: {TESTS[test].title}")
    for col, (scheme, run) in enumerate(runs.items()):
        ax = fig.add_subplot(2, n, col + 1)
        log = run.log
        for i in range(4):
            ax.plot(log.pixels[:, i, 0], log.pixels[:, i, 1], lw=1.2)
            ax.plot(*log.pixels[0, i], "o", color="k", ms=4)
        ax.plot(run.desired_pixels[:, 0], run.desired_pixels[:, 1], "x", color="r", ms=7)
        ax.set_xlim(0, CAMERA.width)
        ax.set_ylim(CAMERA.height, 0)
        ax.set_aspect("equal")
        ax.set_title(f"{LABELS.get(scheme, scheme)}: left image [px]")
        ax3 = fig.add_subplot(2, n, n + col + 1, projection="3d")
        p = log.position
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.5)
        ax3.plot(*p[0], "o", color="k")
        ax3.plot(*np.asarray(run.desired_world.translation), "x", color="r")
        centre = (p.max(axis=0) + p.min(axis=0)) / 2
        half = max(float(np.max(p.max(axis=0) - p.min(axis=0))) / 2, 0.01) * 1.1
        ax3.set_xlim(centre[0] - half, centre[0] + half)
        ax3.set_ylim(centre[1] - half, centre[1] + half)
        ax3.set_zlim(centre[2] - half, centre[2] + half)
        ax3.set_title("marker centre, base frame [m]")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return path


def write_json(result: Comparison, path: str | Path) -> Path:
    """Every measured figure, the table and the setup as JSON."""
    c = result.config
    data = {
        "setup": {
            "rig_left_camera_position_m": RIG_EYE,
            "rig_looks_at_m": RIG_LOOK_AT,
            "camera": {"fx": CAMERA.fx, "fy": CAMERA.fy, "cx": CAMERA.cx, "cy": CAMERA.cy},
            "baseline_m": stereo_rig().baseline,
            "marker_size_m": tool_marker().size,
            "virtual_camera": {"f_beta": VIRTUAL.f_beta, "lambda_m": VIRTUAL.lam},
            "duration_s": c.duration,
            "change_time_s": c.change_time,
            "test5_duration_s": c.test5_duration,
            "gains": {
                k: jsonable(getattr(c.gains, k))
                for k in ("kp", "k1", "k2", "kappa", "mu", "kv", "hold_kd")
            },
            "noise_px": c.noise_px,
            "gamma": c.gamma,
            "pose_fit_rms_px": result.fit_rms_px,
        },
        "metrics": result.metrics(),
        "table": [{"criterion": label, **cells} for label, cells in table_rows(result)],
    }
    return write_text(path, json.dumps(jsonable(data), indent=2, ensure_ascii=False))


DESCRIPTION = (
    "Chapter 6 reproduced: tests 1-5 for IBVS, PBVS, 2½D and 6DVS on the TX90 in MuJoCo; "
    "prints Table 6.3 recomputed, writes plots (PNG), the table (Markdown) and every figure "
    "(JSON)."
)


def configure_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``wbcf vs-compare`` to a parser (a subcommand's, or a new one)."""
    parser.description = parser.description or DESCRIPTION
    parser.add_argument(
        "--tests",
        nargs="+",
        default=["1", "2", "3", "3b", "4", "5"],
        choices=list(TESTS),
        help="tests to run (default: all)",
    )
    parser.add_argument(
        "--schemes",
        nargs="+",
        default=list(SCHEME_ORDER),
        choices=list(SCHEMES),
        help="schemes (default: the four; the left-camera IBVS is added to tests 3 and 3b)",
    )
    parser.add_argument("--out", default="vs-compare", help="output folder (default: vs-compare)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an earlier comparison's files in --out (checked before the runs)",
    )
    parser.add_argument("--duration", type=float, default=12.0, help="tests 1-4 length [s]")
    parser.add_argument(
        "--change-time",
        type=float,
        default=10.0,
        help="test 5: when the desired orientation changes [s] (source: 30)",
    )
    parser.add_argument("--test5-duration", type=float, default=20.0, help="test 5 length [s]")
    parser.add_argument("--noise", type=float, default=0.0, help="pixel noise [px]")
    parser.add_argument("--gamma", type=float, default=0.0, help="adaptation gain (0: off)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def build_parser() -> argparse.ArgumentParser:
    """The stand-alone parser of ``wbcf vs-compare``."""
    return configure_parser(argparse.ArgumentParser(prog="wbcf vs-compare"))


def run_from_args(args: argparse.Namespace) -> int:
    """Run with parsed options: print the table, write ``<out>/table.md``,
    ``<out>/vs_compare.json`` and ``<out>/test<N>.png``."""
    if args.change_time >= args.test5_duration:
        raise ConfigurationError("--change-time must be before the end of test 5")
    config = CompareConfig(
        duration=args.duration,
        change_time=args.change_time,
        test5_duration=args.test5_duration,
        noise_px=args.noise,
        gamma=args.gamma,
    )
    files = ["table.md", "vs_compare.json", *(f"test{t}.png" for t in TESTS)]
    out = prepare_folder(args.out, files, overwrite=args.overwrite)  # before minutes of runs
    result = run_comparison(args.tests, args.schemes, config, progress=not args.quiet)
    table = format_table(result)
    print(table)
    write_text(out / "table.md", table + "\n")
    write_json(result, out / "vs_compare.json")
    if not args.no_plots:
        for test in result.runs:
            plot_test(result, test, out / f"test{test}.png")
    plots = "" if args.no_plots else f" and {len(result.runs)} PNG"
    print(f"wrote {out / 'table.md'}, {out / 'vs_compare.json'}{plots}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``wbcf vs-compare`` as a program (``python -m wbcf.vision.compare``)."""
    return run_from_args(build_parser().parse_args(argv))


__all__ = [
    "DESCRIPTION",
    "LABELS",
    "LIMIT_TOLERANCE",
    "RIG_EYE",
    "RIG_LOOK_AT",
    "SCHEME_ORDER",
    "TABLE_6_2_TEST3",
    "TESTS",
    "Chapter6Configurations",
    "Chapter6Test",
    "CompareConfig",
    "Comparison",
    "SchemeRun",
    "build_parser",
    "chapter6_configurations",
    "chapter6_rig_pose",
    "configure_parser",
    "format_table",
    "joint_limit",
    "main",
    "measure",
    "path_deviation",
    "plot_test",
    "run_comparison",
    "run_from_args",
    "run_test",
    "scaled_rig",
    "start_and_goal",
    "table_rows",
    "write_json",
]


if __name__ == "__main__":
    raise SystemExit(main())
