"""6DVS robust to the camera-to-base rotation (§5.6.1, §7.3.2.3), with 1 px pixel noise.

§5.6.1's circle (radius 0.2 m, orientation of §5.6.2) at ω = 1 rad/s (0.2 m/s; the source
prints 10 rad/s), centred at (0.3, −0.5, 0.7) m where the TX90 can follow it (see
:func:`~wbcf.vision.scenario.circle_trajectory`). The rig faces the circle's centre from
1.4 m. The controller starts with :math:`\\hat R_{C_l}^b` 20 % off (‖R̂ − R‖_F = 0.2 ‖R‖_F:
14.07° about (1, 1, 1) of the left camera) and an online estimate (60 pairs, 1 px noise); at
t = 6 s the tripod is turned by 15° about the vertical through the circle's centre. The
desired visual trajectory is the one the (current) rig would see of the desired pose, as in
§5.6.1 ("we simulate the 6D visual desired pose").
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

import wbcf
from wbcf.vision import (
    AdaptiveTorqueLaw,
    FeatureTracker,
    RigRotationEstimator,
    SlidingGains,
    VisualServoController,
    make_scheme,
)
from wbcf.vision.scenario import (
    CIRCLE_START,
    MARKER_PLACEMENT,
    VIRTUAL,
    VisionScene,
    circle_trajectory,
    inverse_kinematics,
    perturbed_rotation,
    pose_from_euler,
    rig_facing,
    rotation_angle,
    simulate,
)

MOVE_AT = 6.0  # [s]
DURATION = 14.0  # [s]


def run_circle() -> dict[str, float]:
    """The run; returns the measured figures (errors in m, angles in degrees, times in s)."""
    W = circle_trajectory(omega=1.0)
    desired = lambda t: pose_from_euler(W(t)) * MARKER_PLACEMENT  # noqa: E731
    centre = pose_from_euler(np.array([0.3, -0.5, 0.7, 3.0, math.pi / 4, 2.2])) * MARKER_PLACEMENT
    T_wl = rig_facing(centre, distance=1.4, lift=0.3)
    pivot = pin.SE3(np.eye(3), np.array(centre.translation))
    turn = pin.SE3(pin.exp3(np.array([0.0, 0.0, math.radians(15.0)])), np.zeros(3))
    T_moved = pivot * turn * pivot.inverse() * T_wl
    scene = VisionScene.create(T_wl)
    q0 = inverse_kinematics(scene.robot, scene.marker, desired(0.0), seed=CIRCLE_START)
    R_true = T_wl.rotation.T
    guess = perturbed_rotation(R_true, 0.2)
    assert math.degrees(rotation_angle(guess, R_true)) > 14.0
    estimator = RigRotationEstimator(min_pairs=60, threshold=0.02, sigma_factor=3.0)
    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(
        scheme, scene.marker, R_base_to_left=guess, estimator=estimator, smoothing=0.5
    )
    controller = VisualServoController(
        scene.robot, tracker, SlidingGains(kp=2.0, k1=0.5), AdaptiveTorqueLaw(scene.robot)
    )
    sensor = scene.sensor(noise_px=1.0, seed=3)
    rig = {"seen": T_wl}  # the rig pose of the frames in use (frames arrive one late)

    def on_tick(k: int, t: float, plant: wbcf.MujocoPlant) -> None:
        if abs(t - MOVE_AT) < 1e-9:
            sensor.move_rig(T_moved)
        captured = tracker.last_capture_time
        if captured is not None and captured >= MOVE_AT - 1e-9:
            rig["seen"] = T_moved
        h = 1e-3
        a, b, c = (scheme.from_pose(rig["seen"].inverse() * desired(x)) for x in (t - h, t, t + h))
        controller.set_target(
            b,
            scheme.difference(c, a) / (2 * h),
            (scheme.difference(c, b) - scheme.difference(b, a)) / h**2,
        )

    R_error = []

    def after(k: int, t: float, command: wbcf.Command) -> None:
        R_error.append(math.degrees(rotation_angle(tracker.R_base_to_left, rig["seen"].rotation.T)))

    log = simulate(scene, controller, sensor, DURATION, q0=q0, on_tick=on_tick, after_tick=after)
    t = log.t
    error = np.array(
        [np.linalg.norm(log.position[k] - desired(x).translation) for k, x in enumerate(t)]
    )
    R_err = np.array(R_error)
    ready = float(t[np.flatnonzero(R_err < 1.0)[0]])  # first estimate
    after_move = t > MOVE_AT + 0.1
    recovered = float(t[np.flatnonzero(after_move & (R_err < 1.0))[0]])  # estimate after the move

    def rms(a: float, b: float) -> float:
        window = (t >= a) & (t < b)
        return float(np.sqrt(np.mean(error[window] ** 2)))

    return {
        "guess_error_deg": math.degrees(rotation_angle(guess, R_true)),
        "estimate_ready_s": ready,
        "estimate_error_deg": float(R_err[(t > ready) & (t < MOVE_AT)].max()),
        "restarts": float(estimator.restarts),
        "recovered_s": recovered,
        "stale_error_deg": float(R_err[(t > MOVE_AT + 0.1) & (t < recovered)].min()),
        "new_estimate_error_deg": float(R_err[t > recovered].max()),
        "rms_with_guess": rms(2.0, ready),
        "rms_with_estimate": rms(ready + 1.0, MOVE_AT),
        "max_while_stale": float(error[(t > MOVE_AT) & (t < recovered)].max()),
        "rms_after_recovery": rms(recovered + 1.5, DURATION),
        "held_after_start": float(np.sum(log.holding[t > 0.1])),
        "max_torque_ratio": float(np.max(np.abs(log.tau) / scene.robot.limits.tau_max)),
    }


def test_20_percent_rotation_error_and_a_moved_rig() -> None:
    """Measured (seed 3): guess 14.07° off. First estimate (60 pairs) at 4.17 s, then ≤ 0.20°
    off. Tracking RMS 15.6 mm with the guess (t in [2, 4.17) s), 7.6 mm with the estimate
    (1 px noise: the filtered marker centre alone is 2-5 mm off). The move is detected once;
    with the stale estimate (14.8° off) the error stays < 21 mm; the new estimate (≤ 0.50°)
    is ready at 9.83 s, 3.8 s after the move; tracking resumes at 9.3 mm RMS. Never lost,
    52 % of the largest torque limit."""
    m = run_circle()
    assert m["guess_error_deg"] > 14.0
    assert 2.0 < m["estimate_ready_s"] < MOVE_AT
    assert m["estimate_error_deg"] < 1.0
    assert m["restarts"] == 1.0
    assert m["recovered_s"] < MOVE_AT + 6.0
    assert m["stale_error_deg"] > 14.0
    assert m["new_estimate_error_deg"] < 1.0
    assert m["rms_with_guess"] < 0.025
    assert m["rms_with_estimate"] < 0.012
    assert m["max_while_stale"] < 0.05
    assert m["rms_after_recovery"] < 0.015
    assert m["held_after_start"] == 0.0
    assert m["max_torque_ratio"] <= 1.0
