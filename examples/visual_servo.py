"""6D visual servoing: an eye-to-hand stereo pair drives the TX90's flange marker to a pose.

A simulated stereo rig (640 x 480, 25 cm baseline, 30 Hz, one frame late, the robot's own
links occluding) watches an 8 cm marker on the flange. The 6DVS features W_s = [x_s, y_s,
z_s, θ_s] live in the virtual visual space of two virtual orthogonal cameras (chapter 5);
the VisualServoTask regulates them below the joint and torque limits. The controller is
uncalibrated: it knows the cameras' intrinsics and baseline, not where the rig stands, and
its guess of the rig's rotation is 10° off.

Run: ``python examples/visual_servo.py``
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import VisualServoTask
from wbcf.vision import (
    FeatureTracker,
    Marker,
    MarkerSensor,
    PinholeCamera,
    SlidingGains,
    StereoRig,
    VirtualCamera,
    look_at,
    make_scheme,
)

DT = 0.002
Q_GOAL = np.array([0.3, 0.3, 1.3, 0.2, 0.6, -0.4])
Q0 = Q_GOAL + np.array([-0.25, 0.15, -0.2, 0.3, -0.3, 0.4])


def main(duration: float = 8.0) -> dict[str, float]:
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    face_y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # marker to flange
    marker = Marker("tool", 0.08, "flange", pin.SE3(face_y, np.array([0.0, 0.1, -0.03])))
    robot.update(Q_GOAL, np.zeros(6))
    goal = marker.transform_to_world(robot).copy()  # marker to world, at the goal
    centre, normal = goal.translation, goal.rotation[:, 2]
    left_to_world = look_at(centre + 1.4 * normal + [0.0, 0.0, 0.3], centre)  # rig's truth
    camera = PinholeCamera(fx=800.0, fy=800.0, cx=320.0, cy=240.0, width=640, height=480)
    rig = StereoRig.parallel(camera, 0.25)
    sensor = MarkerSensor(rig, [marker], left_to_world, plant=plant, seed=0)

    scheme = make_scheme("6dvs", rig, marker, virtual=VirtualCamera(f_beta=5.0e4, lam=50.0))
    guess = pin.exp3(np.radians(10.0) * np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0))
    tracker = FeatureTracker(scheme, marker, R_base_to_left=guess @ left_to_world.rotation.T)
    task = VisualServoTask(tracker, gains=SlidingGains(kp=1.0, k1=0.5, kv=10.0))
    task.set_target_pose(left_to_world.inverse() * goal)  # desired features W_s*
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], task)
    controller = wbcf.Controller(robot, stack, solver="nullspace", dt=DT)

    state = plant.reset(Q0)
    start_error = float(np.linalg.norm(marker.transform_to_world(plant).translation - centre))
    holding = 0
    for _ in range(round(duration / DT)):  # the sensor, the task's measurement, one tick
        task.set_measurement(sensor.update(state.t, plant), state.t)
        command = controller.step(state.q, state.v)
        holding += task.holding
        state = plant.step(command.tau)

    reached = marker.transform_to_world(plant)
    figures = {
        "start_error_mm": 1e3 * start_error,
        "final_error_mm": 1e3 * float(np.linalg.norm(reached.translation - centre)),
        "final_angle_deg": float(
            np.degrees(np.linalg.norm(pin.log3(goal.rotation.T @ reached.rotation)))
        ),
        "feature_error": command.errors[task.name],  # ‖W_s* ⊖ W_s‖ [px and rad]
        "held_s": holding * DT,  # waiting for the first (late) frame
    }
    for name, value in figures.items():
        print(f"{name:>16}: {value:.4g}")
    return figures


if __name__ == "__main__":
    main()
