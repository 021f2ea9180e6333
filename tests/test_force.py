"""Hybrid force/motion in MuJoCo: pressing a table with 10 N, both solvers."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import ConfigurationError
from wbcf.loop import run
from wbcf.tasks import ContactForceTask, PostureTask

DT = 0.002
Q0 = np.array([0.0, 0.5, 1.5, 0.0, np.pi - 2.0, 0.0])  # probe pointing down, 4 mm above the top


def contact_force_on_table(plant: wbcf.MujocoPlant) -> float:
    """Normal force of every contact on the table top, from MuJoCo's contact solver [N]."""
    m, d = plant.model, plant.data
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    total = 0.0
    wrench = np.zeros(6)
    for i, c in enumerate(d.contact[: d.ncon]):
        if table in (c.geom1, c.geom2):
            mujoco.mj_contactForce(m, d, i, wrench)
            total += wrench[0]
    return total


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_pressing_a_table_with_10_newtons(solver: str) -> None:
    description = wbcf.Description("tx90", tool="probe", scene="table")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(Q0)
    robot.update(Q0, np.zeros(6))
    start = robot.transform("tool/tip").copy()
    # task frame = world (the table's normal is +z); the robot pushes down: −10 N along z
    press = ContactForceTask("tool/tip", start, force_axes=("z",), force=(-10.0,), dt=DT)
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], press, PostureTask(Q0))
    log = run(wbcf.Controller(robot, stack, solver, dt=DT), plant, 3.0)

    # the force the robot applies along z, from the wrist sensor (its tool weight compensated)
    applied = []
    for q, w in zip(log.q, log.wrench, strict=True):
        robot.update(q, np.zeros(6))
        applied.append(-(robot.rotation("ft_sensor") @ w[:3])[2])
    force, t = np.asarray(applied), np.asarray(log.t)
    touch = t[np.argmax(force < -1.0)]
    assert 0.0 < touch < 0.5, f"contact at {touch:.3f} s"
    settled = t > touch + 0.5
    error = force[settled] + 10.0
    rms, peak = float(np.sqrt(np.mean(error**2))), float(np.abs(error).max())
    assert rms < 0.3, f"force RMS error {rms:.3f} N"
    assert peak < 1.0, f"force peak error {peak:.3f} N"
    # independent check: MuJoCo's own contact force on the table at the end
    assert contact_force_on_table(plant) == pytest.approx(10.0, abs=0.2)
    # the motion axes held the tip in place on the surface
    robot.update(plant.state().q, np.zeros(6))
    drift = robot.position("tool/tip")[:2] - start.translation[:2]
    assert np.linalg.norm(drift) < 1e-3
    assert all(log.ok), log.messages


def test_contact_force_task_checks_its_parameters() -> None:
    with pytest.raises(ConfigurationError, match="force_axes"):
        ContactForceTask("tool/tip", force_axes=("w",))
    with pytest.raises(ConfigurationError, match="ki_force"):
        ContactForceTask("tool/tip", ki_force=-1.0)
    with pytest.raises(wbcf.ShapeError):
        ContactForceTask("tool/tip", force_axes=("z",), force=(1.0, 2.0))


def test_contact_force_task_on_a_subset_of_axes() -> None:
    robot = wbcf.Robot(wbcf.Description("tx90", tool="probe"))
    robot.update(Q0, np.zeros(6))
    task = ContactForceTask(
        "tool/tip", axes=("x", "y", "z", "rz"), force_axes=("z",), force=(-5.0,)
    )
    terms = task.compute(robot)
    assert terms.J.shape == (4, 6)
    assert terms.force_selection is not None and terms.force_selection.shape == (4, 4)
    assert terms.force_selection[2, 2] == 1.0 and terms.force_selection.sum() == 1.0
    # no contact measured: f* = F_des + k_p (F_des − 0) = −5 + 0.5 · (−5)
    assert terms.force_ref is not None and terms.force_ref[2] == pytest.approx(-7.5)
    with pytest.raises(ConfigurationError, match="must be among its axes"):
        ContactForceTask("tool/tip", axes=("x", "y"), force_axes=("z",))


def test_contact_force_task_orientation_gains() -> None:
    # default: the orientation axes use kp, kd (the old behaviour)
    task = ContactForceTask("tool/tip", kp=2500.0)
    assert task.angular_gains.kp == task.linear_gains.kp == 2500.0
    assert task.angular_gains.kd == task.linear_gains.kd == pytest.approx(100.0)
    # a stiffer orientation, critically damped unless kd_angular is given
    stiff = ContactForceTask("tool/tip", kp=2500.0, kp_angular=10000.0, max_angular_speed=1.0)
    assert (stiff.linear_gains.kp, stiff.linear_gains.kd) == (2500.0, pytest.approx(100.0))
    assert (stiff.angular_gains.kp, stiff.angular_gains.kd) == (10000.0, pytest.approx(200.0))
    assert stiff.angular_gains.v_max == 1.0
    damped = ContactForceTask("tool/tip", kp=2500.0, kd=80.0, kd_angular=150.0)
    assert (damped.angular_gains.kp, damped.angular_gains.kd) == (2500.0, 150.0)
    with pytest.raises(ConfigurationError, match="kp"):
        ContactForceTask("tool/tip", kp_angular=-1.0)
