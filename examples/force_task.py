"""A constant contact force: the TX90's probe presses a table with 10 N (hybrid force/motion).

One ContactForceTask controls the tip's z axis in force (a PI law on the wrist sensor's
reading) and its five other axes in motion (hold x, y and the orientation). The tip starts
4 mm above the table: the force axis first approaches at a damped speed, then pushes.
Checked against MuJoCo's own contact force on the table, not only the sensor.

Run: ``python examples/force_task.py``
"""

from __future__ import annotations

import mujoco
import numpy as np

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import ContactForceTask, PostureTask

DT = 0.002
Q0 = np.array([0.0, 0.5, 1.5, 0.0, np.pi - 2.0, 0.0])  # probe pointing down, 4 mm above


def table_force(plant: wbcf.MujocoPlant) -> float:
    """Normal force of the contacts on the table top, from MuJoCo's contact solver [N]."""
    table = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    total, wrench = 0.0, np.zeros(6)
    for i, contact in enumerate(plant.data.contact[: plant.data.ncon]):
        if table in (contact.geom1, contact.geom2):
            mujoco.mj_contactForce(plant.model, plant.data, i, wrench)
            total += wrench[0]
    return total


def main(solver: str = "nullspace", duration: float = 2.0) -> dict[str, float]:
    description = wbcf.Description("tx90", tool="probe", scene="table")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    state = plant.reset(Q0)
    robot.update(Q0, np.zeros(6))
    start = robot.transform("tool/tip").copy()
    # task frame = world (the table's normal is +z): the robot pushes with −10 N along z
    press = ContactForceTask("tool/tip", start, force_axes=("z",), force=(-10.0,))
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], press, PostureTask(Q0))
    controller = wbcf.Controller(robot, stack, solver=solver, dt=DT)

    t, forces = [], []
    for _ in range(round(duration / DT)):
        wrench = plant.wrench(gravity_compensated=True)  # sensor frame, tool weight removed
        command = controller.step(state.q, state.v, wrench)
        t.append(state.t)
        forces.append(float(press.measured_force[0]))  # what the task read this tick
        state = plant.step(command.tau)

    t_, force = np.asarray(t), np.asarray(forces)
    touch = float(t_[np.argmax(force < -1.0)])
    settled = force[t_ > touch + 0.5] + 10.0  # error once the contact has settled
    robot.update(state.q, np.zeros(6))
    figures = {
        "contact_time_s": touch,
        "force_rms_error_N": float(np.sqrt(np.mean(settled**2))),
        "force_peak_error_N": float(np.abs(settled).max()),
        "mujoco_contact_force_N": table_force(plant),
        "lateral_drift_mm": 1e3
        * float(np.linalg.norm(robot.position("tool/tip")[:2] - start.translation[:2])),
    }
    for name, value in figures.items():
        print(f"{name:>24}: {value:.4g}")
    return figures


if __name__ == "__main__":
    main()
