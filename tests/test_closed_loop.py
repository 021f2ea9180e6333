"""Closed loop in MuJoCo: both robots, both solvers, the real plant."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.loop import run
from wbcf.tasks import JointTask, PoseTask, PostureTask

DT = 0.002
START = {
    "tx90": np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0]),
    "iiwa14": np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]),
}


def setup(
    robot_name: str, solver: str, levels_of: callable
) -> tuple[wbcf.Controller, wbcf.MujocoPlant, wbcf.Robot]:
    description = wbcf.Description(robot_name)
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    q0 = START[robot_name]
    plant.reset(q0)
    robot.update(q0, np.zeros(robot.nv))
    stack = wbcf.Stack(*levels_of(robot, q0))
    return wbcf.Controller(robot, stack, solver, dt=DT), plant, robot


def flange_errors(robot: wbcf.Robot, q: np.ndarray, target: pin.SE3) -> tuple[float, float]:
    robot.update(q, np.zeros(robot.nv))
    T = robot.transform("flange")
    return float(np.linalg.norm(T.translation - target.translation)), float(
        np.linalg.norm(pin.log3(target.rotation.T @ T.rotation))
    )


def assert_torques_within_limits(log: wbcf.loop.Log, robot: wbcf.Robot) -> None:
    tau = np.abs(np.asarray(log.tau_applied))
    assert np.all(tau <= robot.limits.tau_max + 1e-9)
    commanded = np.abs(np.asarray(log.tau))
    assert np.all(commanded <= robot.limits.tau_max * (1 + 1e-9)), (
        "a command exceeded the torque limits"
    )


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_pose_target_reached_within_3_s(robot_name: str, solver: str) -> None:
    targets: dict[str, pin.SE3] = {}

    def levels(robot: wbcf.Robot, q0: np.ndarray) -> list:
        T = robot.transform("flange")
        targets["flange"] = pin.SE3(
            pin.rpy.rpyToMatrix(0.2, -0.1, 0.3) @ T.rotation,
            T.translation + np.array([-0.1, 0.15, 0.05]),
        )
        pose = PoseTask(
            "flange", targets["flange"], kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0
        )
        return [[JointLimits(), TorqueLimits()], pose, PostureTask(q0, kp=10.0)]

    controller, plant, robot = setup(robot_name, solver, levels)
    log = run(controller, plant, 3.0)
    position, angle = flange_errors(robot, plant.state().q, targets["flange"])
    start = flange_errors(robot, log.q[0], targets["flange"])
    assert start[0] > 0.15 and start[1] > 0.3  # a real move: ~0.19 m and ~0.38 rad
    assert position < 1e-3, f"position error {position * 1e3:.3f} mm after 3 s"
    assert angle < 1e-3, f"orientation error {angle * 1e3:.3f} mrad after 3 s"
    assert all(log.ok), log.messages
    assert_torques_within_limits(log, robot)


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_elbow_posture_keeps_the_end_effector_still(solver: str) -> None:
    """iiwa14: the posture swings the elbow (self-motion); the flange stays within 0.1 mm."""
    targets: dict[str, pin.SE3] = {}

    def levels(robot: wbcf.Robot, q0: np.ndarray) -> list:
        targets["flange"] = robot.transform("flange").copy()
        pose = PoseTask("flange", targets["flange"], kp=400.0)
        posture = PostureTask(q0 + np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]), kp=25.0)
        return [[JointLimits(), TorqueLimits()], pose, posture]

    controller, plant, robot = setup("iiwa14", solver, levels)
    elbow_start = robot.position("elbow")
    log = run(controller, plant, 3.0)
    errors = [flange_errors(robot, q, targets["flange"])[0] for q in log.q]
    assert max(errors) < 1e-4, f"flange moved {max(errors) * 1e3:.4f} mm"
    robot.update(plant.state().q, np.zeros(7))
    moved = np.linalg.norm(robot.position("elbow") - elbow_start)
    assert moved > 0.05, f"the elbow moved only {moved * 1e3:.1f} mm"
    assert_torques_within_limits(log, robot)


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_joint_limit_is_never_crossed_while_the_others_go_on(robot_name: str, solver: str) -> None:
    """A target beyond a joint's upper limit: that joint stops short, the others arrive."""
    goal: dict[str, np.ndarray] = {}
    limited, others = (2, [0, 1]) if robot_name == "tx90" else (4, [0, 2])

    def levels(robot: wbcf.Robot, q0: np.ndarray) -> list:
        target = q0.copy()
        target[limited] = robot.limits.q_max[limited] + 0.5
        target[others[0]] = q0[others[0]] + 0.5
        target[others[1]] = q0[others[1]] - 0.3
        goal["q"] = target
        return [
            [JointLimits(), TorqueLimits()],
            JointTask(dict(zip(robot.joint_names, target, strict=True)), kp=60.0, v_max=1.2),
        ]

    controller, plant, robot = setup(robot_name, solver, levels)
    log = run(controller, plant, 4.0)
    q = np.asarray(log.q)
    v = np.asarray(log.v)
    limits = robot.limits
    violations = int(np.sum((q > limits.q_max) | (q < limits.q_min)))
    assert violations == 0, f"{violations} samples past a position limit"
    assert int(np.sum(np.abs(v) > limits.v_max)) == 0, "a velocity limit was exceeded"
    assert q[:, limited].max() > limits.q_max[limited] - 0.15  # it did go to the limit
    np.testing.assert_allclose(q[-1, others], goal["q"][others], atol=5e-3)
    assert_torques_within_limits(log, robot)
