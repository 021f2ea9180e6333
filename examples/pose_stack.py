"""A pose stack on the 7-DOF KUKA iiwa14: safety, a flange pose, a posture in what is left.

Level 1 keeps the joints inside their position, velocity and torque limits, level 2 moves the
flange 20 cm and turns it 30°, level 3 holds the start posture in the one direction the pose
leaves free (the elbow's swivel), strictly below the pose.

Run: ``python examples/pose_stack.py``
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import PoseTask, PostureTask

DT = 0.002  # control period [s]


def main(solver: str = "nullspace", duration: float = 2.5) -> dict[str, float]:
    description = wbcf.Description("iiwa14")  # one MJCF for MuJoCo and pinocchio
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    plant.reset(q0)
    robot.update(q0, np.zeros(7))
    start = robot.transform("flange")  # maps flange coordinates to world coordinates
    turn = pin.exp3(np.radians(30.0) * np.array([0.0, 0.0, 1.0]))
    target = pin.SE3(start.rotation @ turn, start.translation + np.array([0.1, 0.15, -0.1]))

    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits()],  # 1: safety
        PoseTask("flange", target, max_linear_speed=0.3, max_angular_speed=1.0),  # 2
        PostureTask(q0, kp=25.0),  # 3: the residual redundancy
    )
    controller = wbcf.Controller(robot, stack, solver=solver, dt=DT)
    print(stack)

    log = wbcf.run(controller, plant, duration)  # each tick: read, solve, apply; all logged
    state = plant.state()

    robot.update(state.q, state.v)
    reached = robot.transform("flange")
    position_error = float(np.linalg.norm(reached.translation - target.translation))
    angle_error = float(np.linalg.norm(pin.log3(target.rotation.T @ reached.rotation)))
    figures = {
        "position_error_mm": 1e3 * position_error,
        "angle_error_deg": float(np.degrees(angle_error)),
        "posture_error_rad": float(np.linalg.norm(state.q - q0)),
        "final_speed_rad_s": float(np.linalg.norm(state.v)),
        "all_ok": float(all(log.ok)),
    }
    for name, value in figures.items():
        print(f"{name:>20}: {value:.4g}")
    return figures


if __name__ == "__main__":
    main()
