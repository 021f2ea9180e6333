"""Obstacle avoidance: the TX90's probe reaches behind a box, around its edge, at 2 cm.

The straight path from the start to the target behind the box cuts 5 cm into the box's edge.
ObstacleAvoidance, at the safety level, keeps every robot geom at least 2 cm from every
obstacle of the scene (python-fcl distances from the same MJCF), and the pose task gets there
in what remains. A second collision world, outside the controller, measures the distance on
the plant's state at every tick; without the constraint the same reach hits the box.

Run: ``python examples/obstacle_avoidance.py``
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import wbcf
from wbcf.constraints import CollisionModel, JointLimits, ObstacleAvoidance, TorqueLimits
from wbcf.tasks import PoseTask, PostureTask

DT = 0.002
Q0 = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
SAFETY = 0.02  # safety distance [m]


def reach(avoid: bool, duration: float = 3.5) -> dict[str, float]:
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    state = plant.reset(Q0)
    robot.update(Q0, np.zeros(6))
    target = pin.SE3(robot.rotation("tool/tip"), np.array([0.5, 0.55, 0.5]))  # behind the box
    world = CollisionModel.from_description(description, self_collision=False)
    safety = [ObstacleAvoidance(world, safety_distance=SAFETY)] if avoid else []
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), *safety],
        PoseTask("tool/tip", target, max_linear_speed=0.5, max_angular_speed=1.0),
        PostureTask(Q0, kp=10.0),
    )
    controller = wbcf.Controller(robot, stack, solver="hqp", dt=DT)
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )
    watcher = wbcf.Robot(description)  # the plant's state, for the monitor
    closest = np.inf
    for _ in range(round(duration / DT)):
        state = plant.step(controller.step(state.q, state.v).tau)
        watcher.update(state.q, state.v)
        distances = monitor.measure(watcher).values()  # every robot-obstacle pair in 0.3 m
        closest = min(closest, *distances, np.inf)
    error = np.linalg.norm(watcher.position("tool/tip") - target.translation)
    return {"closest_mm": 1e3 * closest, "final_error_mm": 1e3 * float(error)}


def main() -> dict[str, float]:
    avoided, straight = reach(avoid=True), reach(avoid=False)
    figures = {
        "safety_distance_mm": 1e3 * SAFETY,
        "closest_with_avoidance_mm": avoided["closest_mm"],
        "final_error_with_avoidance_mm": avoided["final_error_mm"],
        "closest_without_avoidance_mm": straight["closest_mm"],
    }
    for name, value in figures.items():
        print(f"{name:>30}: {value:.4g}")
    return figures


if __name__ == "__main__":
    main()
