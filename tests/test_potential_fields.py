"""Potential fields versus the hierarchy (§7.1 against §8.2): an obstacle that conflicts with
the global task."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.collision import CollisionModel
from wbcf.constraints import JointLimits, ObstacleAvoidance, TorqueLimits
from wbcf.tasks import PoseTask, PostureTask

from .test_avoidance import DT, SAFETY, TX90_START, watched_run


def reach_next_to_the_box(solver: str) -> tuple[float, float, int]:
    """The probe tip goes to a target 3 cm in front of the box's face: within the influence
    distance of the obstacle (15 cm), outside its safety distance (2 cm).

    Returns the final distance to the target [m], the smallest robot-obstacle distance [m]
    and the count of MuJoCo contacts with the box.
    """
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(TX90_START)
    robot.update(TX90_START, np.zeros(6))
    tip = robot.transform("tool/tip")
    world = CollisionModel.from_description(description, self_collision=False)
    # the box's face nearest the robot is x = 0.63 m (box_edge.xml); the target is 3 cm before it
    target = pin.SE3(tip.rotation, np.array([0.63 - 0.03 - 0.01, 0.40, 0.50]))
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), ObstacleAvoidance(world)],
        PoseTask("tool/tip", target, kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0),
        PostureTask(TX90_START, kp=10.0),
    )
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    _, watch = watched_run(controller, plant, 3.0, monitor, "obstacle", frame="tool/tip")
    final = float(np.linalg.norm(watch.flange[-1].translation - target.translation))
    return final, watch.minimum, watch.contacts


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_the_hierarchy_reaches_a_target_near_the_obstacle_keeping_the_safety_distance(
    solver: str,
) -> None:
    final, closest, contacts = reach_next_to_the_box(solver)
    assert final < 1e-3, f"{solver}: {final * 1e3:.2f} mm from the target"
    assert closest >= SAFETY and contacts == 0


def test_potential_fields_stall_short_of_the_same_target() -> None:
    final, closest, contacts = reach_next_to_the_box("potential")
    # the repulsion and the task's attraction balance far from the target: the task fails
    assert final > 0.01, f"potential fields reached the target ({final * 1e3:.2f} mm)"
    assert contacts == 0 and closest > SAFETY
