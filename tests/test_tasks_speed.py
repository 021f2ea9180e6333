"""The cheaper per-tick paths of the tasks, constraints and robot give the same numbers, to the
bit, as the plain forms they replace (bench/bench_tasks_speed.py measures them)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import FrameNotFound
from wbcf.stack import Stack
from wbcf.tasks import PoseTask
from wbcf.tasks.contact_force import ContactForceTask
from wbcf.tasks.task import Gains, Kinematics, pd_reference

from .helpers import random_state


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the bit (the sign of a zero too), with the same shape."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    ("robot_name", "tool"),
    [("tx90", None), ("iiwa14", None), ("cobot6", None), ("tx90", "eraser")],
)
def test_frame_id_is_pinocchios(robot_name: str, tool: str | None) -> None:
    robot = wbcf.Robot(robot_name, tool=tool)
    names = [f.name for f in robot.model.frames]
    assert len(names) > 10
    for name in names:
        assert robot.frame_id(name) == robot.model.getFrameId(name), name
    assert robot.frame_id("universe") == 0
    with pytest.raises(FrameNotFound, match=f"did you mean .*'{names[-1]}'"):
        robot.frame_id(names[-1][:-1])
    with pytest.raises(FrameNotFound, match=r"frame '3' not found in robot .* frames are: "):
        robot.frame_id(3)  # type: ignore[arg-type]


def test_per_row_reference_is_each_groups_pd_law(rng: np.random.Generator) -> None:
    task = PoseTask("flange", np.eye(4))
    J, drift = np.zeros((6, 6)), np.zeros(6)
    saturated = 0
    for i in range(3000):
        linear = Gains(
            float(rng.uniform(0.0, 1e4)),
            float(rng.uniform(1.0, 300.0)) if i % 2 else None,
            float(rng.uniform(0.01, 2.0)) if i % 3 else None,
        )
        angular = Gains(float(rng.uniform(1.0, 1e4)), None, 0.5 if i % 5 else None)
        task.linear_gains, task.angular_gains = linear, angular
        task.set_laws()
        error = rng.standard_normal(6) * 10.0 ** rng.integers(-6, 2)
        velocity = rng.standard_normal(6)
        feed_v = rng.standard_normal(6) if i % 4 == 0 else None
        feed_a = rng.standard_normal(6) if i % 7 == 0 else None
        got = task.reference(Kinematics(J, drift, error, None, feed_v, feed_a), velocity)
        want = np.concatenate(
            [
                pd_reference(
                    error[rows],
                    velocity[rows],
                    gains,
                    None if feed_v is None else feed_v[rows],
                    None if feed_a is None else feed_a[rows],
                )
                for rows, gains in task.laws
            ]
        )
        assert _same(got, want), (i, got, want)
        v_des = (linear.kp / float(linear.kd)) * error[:3]  # type: ignore[arg-type]
        saturated += linear.v_max is not None and np.linalg.norm(v_des) > linear.v_max
    assert saturated > 100  # the saturation was exercised
    # gains changed in place are read at the next call
    task.linear_gains.kp *= 2.0
    error, velocity = rng.standard_normal(6), rng.standard_normal(6)
    got = task.reference(Kinematics(J, drift, error), velocity)
    assert _same(got[:3], pd_reference(error[:3], velocity[:3], task.linear_gains))


def test_one_sided_braking_is_braking_toward_the_nearer_limit(
    rng: np.random.Generator,
) -> None:
    robot = wbcf.Robot("tx90")
    limits, torques = JointLimits(), TorqueLimits(scale=0.3)
    Stack([limits, torques]).bind(robot)
    for _ in range(300):
        robot.update(*random_state(robot, rng, shrink=1.0))
        upper = rng.random(robot.nv) > 0.5
        a_hi, a_lo = limits.braking()
        assert _same(limits._braking_toward(upper), np.where(upper, a_hi, a_lo))


@pytest.mark.parametrize("axes", [None, ("x", "z", "rx", "ry")])
def test_rotated_frame_task_is_the_world_terms_rotated(
    rng: np.random.Generator, axes: tuple[str, ...] | None
) -> None:
    robot = wbcf.Robot("tx90")
    R = pin.rpy.rpyToMatrix(0.3, -0.7, 1.1)
    task = PoseTask("flange", None, axes=axes, axes_frame=R)
    world = PoseTask("flange", None, name="world")
    for _ in range(50):
        robot.update(*random_state(robot, rng))
        target = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
        task.set_target(target)
        world.set_target(target)
        task.set_target_motion(rng.standard_normal(6), rng.standard_normal(6))
        got, w = task.kinematics(robot), world.kinematics(robot)
        RT = R.T
        rows = task._rows
        want_J = np.vstack((RT @ w.J[:3], RT @ w.J[3:]))[rows]
        assert _same(got.J, want_J)
        for mine, theirs in (
            (got.drift, w.drift),
            (got.error, w.error),
            (got.target_velocity, task.target_velocity),
            (got.target_acceleration, task.target_acceleration),
        ):
            assert theirs is not None
            assert _same(mine, np.concatenate((RT @ theirs[:3], RT @ theirs[3:]))[rows])
        assert got.J is not robot.jacobian(task._fid)  # a new array, not the robot's


def test_contact_force_terms_and_integral(rng: np.random.Generator) -> None:
    robot = wbcf.Robot("tx90", tool="eraser")
    task = ContactForceTask("tool/tip", force=15.0, integral_limit=2.0)
    Stack(task).bind(robot, 0.002)
    integral = task.integral.copy()
    largest = 0.0
    for i in range(200):
        q, v = random_state(robot, rng)
        robot.update(q, v, rng.normal(scale=30.0, size=6))
        terms = task.compute(robot)
        measured = task.measured_force
        error = task.desired_force - measured
        touching = np.abs(measured) > task.contact_threshold
        integral = np.clip(integral + np.where(touching, 20.0 * error * 0.002, 0.0), -2.0, 2.0)
        assert _same(task.integral, integral), i
        assert _same(terms.acc_ref[2:3], -task.force_damping * terms.velocity[2:3])
        assert _same(terms.force_ref[2:3], task.desired_force + 0.5 * error + integral)
        assert terms.force_selection is task.force_selection
        largest = max(largest, float(np.abs(integral).max()))
    assert largest == 2.0  # the anti-windup bound was reached


def test_joint_limits_common_case_test_is_the_arrays(rng: np.random.Generator) -> None:
    """JointLimits' scalar test "nothing near, nothing fast" gives the answer of the arrays'
    form it skips (lock_zone at the braking toward the nearer limit, or a speed row)."""
    from wbcf.constraints.constraint import lock_zone

    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits, TorqueLimits()]).bind(robot)
    answers = {True: 0, False: 0}
    for i in range(3000):
        q, v = random_state(robot, rng, shrink=1.02)
        v *= rng.choice([0.01, 0.3, 2.0])
        if i % 2:  # a state: the braking of its torques (else a_max, before any update)
            robot.update(q, v)
        else:
            limits._robot = None
        upper = q - limits._mid > 0
        y = np.where(upper, limits.q_max - q, q - limits.q_min)
        yd = np.where(upper, -1.0, 1.0) * v
        a_brake = limits._braking_toward(upper)
        near = lock_zone(y, np.minimum(yd, 0.0), limits.margin, a_brake)
        want = bool(near.any() or (np.abs(v) > limits._watch).any())
        got = limits._any_near_or_fast(q, v)
        assert got == want, (i, q, v)
        answers[got] += 1
        assert (limits._locks(q, v, 0.002) != ()) == want
        limits._robot = robot
    assert min(answers.values()) > 300  # both answers exercised
