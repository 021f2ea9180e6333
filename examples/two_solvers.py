"""Both solvers on the same stack: null-space projection and the stacked QP agree.

The stack on the iiwa14 has 6 + 1 rows for 7 joints: every level can be met exactly, and far
from the limits no inequality is active. Then the two solvers give the same torque (their
metrics differ only in what a level leaves unresolved). With a full posture level instead of
one joint, the last level cannot be met and each solver resolves it in its own metric.

Run: ``python examples/two_solvers.py``
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import JointTask, PoseTask, PostureTask

DT = 0.002
Q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])


def worst_difference(robot: wbcf.Robot, last_level: object, states: int = 100) -> float:
    """Largest relative torque difference of the two solvers over random states."""
    robot.update(Q0, np.zeros(7))
    start = robot.transform("flange")
    target = pin.SE3(start.rotation, start.translation + np.array([0.1, 0.1, -0.1]))
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], PoseTask("flange", target), last_level)
    nullspace = wbcf.Controller(robot, stack, solver="nullspace", dt=DT)
    hqp = wbcf.Controller(robot, stack, solver="hqp", dt=DT)
    rng, worst = np.random.default_rng(0), 0.0
    for _ in range(states):
        q, v = Q0 + rng.uniform(-0.3, 0.3, 7), rng.normal(scale=0.2, size=7)
        a, b = nullspace.step(q, v), hqp.step(q, v)
        assert a.status.ok and not a.status.locks and b.status.ok  # no inequality active
        difference = float(np.linalg.norm(a.tau - b.tau))
        worst = max(worst, difference / max(1.0, float(np.linalg.norm(a.tau))))
    return float(worst)


def closed_loop(solver: str, duration: float = 1.5) -> np.ndarray:
    """Joint positions of a closed loop on the MuJoCo plant, one row per tick."""
    description = wbcf.Description("iiwa14")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(Q0)
    robot.update(Q0, np.zeros(7))
    start = robot.transform("flange")
    target = pin.SE3(start.rotation, start.translation + np.array([0.1, 0.1, -0.1]))
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits()], PoseTask("flange", target), JointTask({"joint3": 0.3})
    )
    controller = wbcf.Controller(robot, stack, solver=solver, dt=DT)
    return np.asarray(wbcf.run(controller, plant, duration).q)


def main() -> dict[str, float]:
    robot = wbcf.Robot("iiwa14")
    q_ns, q_qp = closed_loop("nullspace"), closed_loop("hqp")
    figures = {
        "achievable_torque_difference": worst_difference(robot, JointTask({"joint3": 0.3})),
        "posture_torque_difference": worst_difference(robot, PostureTask(Q0)),
        "closed_loop_joint_difference_rad": float(np.abs(q_ns - q_qp).max()),
        "joint3_travel_rad": float(abs(q_ns[-1, 2] - Q0[2])),
    }
    for name, value in figures.items():
        print(f"{name:>34}: {value:.3g}")
    return figures


if __name__ == "__main__":
    main()
