"""SingularityAvoidance: the TX90's elbow (q3 = 0) and wrist (q5 = 0), and low manipulability."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.constraints import JointLimits, SingularityAvoidance, TorqueLimits
from wbcf.constraints.singularity import manipulability_gradient
from wbcf.loop import run
from wbcf.tasks import JointTask, PositionTask, PostureTask

from .helpers import random_state

DT = 0.002
THRESHOLD = 0.2
START = np.array([0.2, 0.3, 1.6, 0.1, 0.55, 0.0])  # q3 = 1.6, q5 = 0.55: far from both


def _tx90(solver: str, levels: Callable[[wbcf.Robot], list]) -> tuple:
    description = wbcf.Description("tx90", tool="probe")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(START)
    robot.update(START, np.zeros(6))
    controller = wbcf.Controller(robot, wbcf.Stack(*levels(robot)), solver, dt=DT)
    return controller, plant, robot


def _beyond_reach(robot: wbcf.Robot) -> np.ndarray:
    """A tip target 1.15 m from the shoulder, out of the arm's reach (1.07 m): stretches it."""
    tip, shoulder = robot.position("tool/tip"), robot.position("link2")
    return shoulder + 1.15 * (tip - shoulder) / np.linalg.norm(tip - shoulder)


# ---------------------------------------------------------------------------------- unit
@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_manipulability_gradient_and_drift_match_finite_differences(
    robot_name: str, rng: np.random.Generator
) -> None:
    robot = wbcf.Robot(robot_name)
    guard = SingularityAvoidance({}, min_manipulability=1e-3)
    guard.bind(robot)
    model = robot.model
    for _ in range(10):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        w, grad = guard.manipulability(robot)
        J = robot.jacobian("flange")
        assert w == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-12)
        if w < 1e-3:  # w = √det(J Jᵀ) has a kink at the singularity: not smooth nearby
            continue
        drift = guard._w_drift(robot)

        def w_at(qq: np.ndarray, v: np.ndarray = v) -> float:
            robot.update(qq, v)
            return guard.manipulability(robot)[0]

        delta = rng.normal(size=robot.nv)
        eps = 1e-5
        fd = w_at(pin.integrate(model, q, eps * delta)) - w_at(
            pin.integrate(model, q, -eps * delta)
        )
        assert grad @ delta == pytest.approx(fd / (2 * eps), rel=1e-6, abs=1e-10)
        # q̇ᵀ∇²w q̇ = d²w/dt² along q(t) = q ⊕ t q̇
        h = 1e-4
        second = (
            w_at(pin.integrate(model, q, h * v))
            - 2 * w_at(q)
            + w_at(pin.integrate(model, q, -h * v))
        ) / (h * h)
        assert drift == pytest.approx(second, rel=1e-4, abs=1e-6)


def test_manipulability_gradient_vanishes_at_a_singularity() -> None:
    robot = wbcf.Robot("tx90")
    robot.update(np.array([0.0, 0.3, 0.0, 0.0, 0.5, 0.0]), np.zeros(6))  # elbow stretched
    w, grad = manipulability_gradient(robot.jacobian("flange"), robot.position("flange"))
    assert w < 1e-9
    assert np.all(np.isfinite(grad))


def test_no_effect_far_from_the_singularities() -> None:
    """Far from q3 = 0, q5 = 0: no lock, and both solvers give the command they give without."""
    for solver in ("nullspace", "hqp"):
        commands = []
        for guard in ([], [SingularityAvoidance(min_manipulability=1e-3)]):
            robot = wbcf.Robot(wbcf.Description("tx90", tool="probe"))
            robot.update(START, np.zeros(6))
            target = robot.position("tool/tip") + np.array([0.05, -0.05, 0.02])
            stack = wbcf.Stack(
                [JointLimits(), TorqueLimits(), *guard],
                PositionTask("tool/tip", target),
                PostureTask(START),
            )
            controller = wbcf.Controller(robot, stack, solver, dt=DT)
            command = controller.step(START, np.full(6, 0.3))
            assert not any(name.startswith("singularity") for name in command.status.locks)
            commands.append(command.tau)
        np.testing.assert_allclose(commands[1], commands[0], rtol=1e-6, atol=1e-6)


def test_lock_and_bound_at_the_threshold() -> None:
    """Inside the zone, heading for q3 = 0: a unilateral lock pushing back, and a QP bound that
    keeps q3 outside the band after the next step whatever the rest of the stack asks."""
    robot = wbcf.Robot("tx90")
    guard = SingularityAvoidance(threshold=THRESHOLD)
    q = np.array([0.0, 0.4, 0.25, 0.0, -0.9, 0.0])
    v = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    robot.update(q, v)
    (found,) = guard.locks(robot, DT).locks
    lock = found.terms
    assert found.release == "motion"
    np.testing.assert_array_equal(lock.J, np.eye(6)[[2]])  # joint3 only; q5 = −0.9 is far
    assert lock.unilateral is not None and lock.unilateral[0] == -1.0  # holds back q3 ↓
    assert lock.acc_ref[0] > 0.0
    terms = guard.inequalities(robot, DT)
    assert terms.acc_lower is not None and terms.acc_upper is not None
    lower = terms.acc_lower[2]
    assert q[2] + v[2] * DT + 0.5 * lower * DT * DT >= THRESHOLD
    assert np.isinf(np.delete(terms.acc_lower, 2)).all()
    assert np.isinf(np.delete(terms.acc_upper, 4)).all()
    assert terms.acc_upper[4] > 1e3  # q5 = −0.9, on the negative side: a loose upper bound
    # the other side: q5 = −0.25 moving up toward 0 gets an upper bound
    q[4], v[4] = -0.25, 1.0
    robot.update(q, v)
    terms = guard.inequalities(robot, DT)
    assert terms.acc_upper is not None
    assert q[4] + v[4] * DT + 0.5 * terms.acc_upper[4] * DT * DT <= -THRESHOLD
    potentials = guard.potentials(robot, DT)
    assert potentials.force is not None
    assert potentials.force[0] > 0 and potentials.force[1] < 0  # pushed away


def test_configuration_is_validated() -> None:
    with pytest.raises(wbcf.ConfigurationError, match="threshold"):
        SingularityAvoidance(threshold=0.0)
    with pytest.raises(wbcf.ConfigurationError, match="threshold of 'joint3'"):
        SingularityAvoidance({"joint3": -0.1})
    with pytest.raises(wbcf.ConfigurationError, match="min_manipulability"):
        SingularityAvoidance(min_manipulability=-1.0)
    robot = wbcf.Robot("tx90")
    with pytest.raises(wbcf.JointNotFound, match="joint3"):
        SingularityAvoidance({"elbow": 0.2}).bind(robot)
    with pytest.raises(wbcf.ConfigurationError, match="not guarded"):
        SingularityAvoidance({"joint3": 0.2}, singular_positions={"joint5": 0.0}).bind(robot)
    with pytest.raises(wbcf.ConfigurationError, match="no singular joints known"):
        SingularityAvoidance().bind(wbcf.Robot("iiwa14"))
    SingularityAvoidance({"joint4": 0.2}).bind(wbcf.Robot("iiwa14"))  # iiwa elbow: given


# ---------------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_joint_targets_across_q3_and_q5_stop_at_the_thresholds(solver: str) -> None:
    """q3: 1.6 → −0.9 and q5: 0.55 → −0.6 would cross both singularities; the others arrive."""
    goal = np.array([0.6, 0.6, -0.9, -0.4, -0.6, 0.3])

    def levels(robot: wbcf.Robot) -> list:
        names = robot.joint_names
        crossing = JointTask({names[i]: goal[i] for i in (2, 4)}, kp=60.0, v_max=1.5)
        others = JointTask({names[i]: goal[i] for i in (0, 1, 3, 5)}, kp=60.0, v_max=1.5)
        safety = [JointLimits(), TorqueLimits(), SingularityAvoidance(threshold=THRESHOLD)]
        return [safety, [crossing, others]]

    controller, plant, _ = _tx90(solver, levels)
    log = run(controller, plant, 2.5)
    q = np.asarray(log.q)
    assert np.abs(q[:, 2]).min() >= THRESHOLD, f"min |q3| = {np.abs(q[:, 2]).min():.4f}"
    assert np.abs(q[:, 4]).min() >= THRESHOLD, f"min |q5| = {np.abs(q[:, 4]).min():.4f}"
    assert q[:, 2].min() < THRESHOLD + 0.12 and q[:, 4].min() < THRESHOLD + 0.12  # went close
    np.testing.assert_allclose(q[-1, [0, 1, 3, 5]], goal[[0, 1, 3, 5]], atol=2e-3)
    assert all(log.ok), log.messages


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_target_beyond_reach_does_not_stretch_the_arm_through_q3_0(solver: str) -> None:
    """The tip pulled past the arm's reach: without the constraint q3 and q5 go through 0 (the
    null-space case is run as the control); with it neither comes within the thresholds."""

    def levels_with(guard: list) -> Callable[[wbcf.Robot], list]:
        def levels(robot: wbcf.Robot) -> list:
            reach = PositionTask("tool/tip", _beyond_reach(robot), max_linear_speed=0.2)
            return [[JointLimits(), TorqueLimits(), *guard], reach, PostureTask(START)]

        return levels

    if solver == "nullspace":
        controller, plant, _ = _tx90(solver, levels_with([]))
        q = np.asarray(run(controller, plant, 2.5).q)
        assert np.abs(q[:, 2]).min() < 0.05 and np.abs(q[:, 4]).min() < 0.05  # it does cross
    guard = SingularityAvoidance(threshold=THRESHOLD)
    controller, plant, _ = _tx90(solver, levels_with([guard]))
    q = np.asarray(run(controller, plant, 2.5).q)
    assert np.abs(q[:, 2]).min() >= THRESHOLD, f"min |q3| = {np.abs(q[:, 2]).min():.4f}"
    assert np.abs(q[:, 4]).min() >= THRESHOLD, f"min |q5| = {np.abs(q[:, 4]).min():.4f}"


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_manipulability_stays_above_its_minimum(solver: str) -> None:
    """No joint guards: a reachable tip target 1 m from the shoulder would take w from 0.055 to
    1e-4 (through q5 = 0); the manipulability guard keeps w ≥ w_min = w(start) / 2."""
    robot = wbcf.Robot(wbcf.Description("tx90", tool="probe"))
    robot.update(START, np.zeros(6))
    w_start, _ = manipulability_gradient(robot.jacobian("flange"), robot.position("flange"))
    guard = SingularityAvoidance({}, min_manipulability=0.5 * w_start)

    def levels(robot: wbcf.Robot) -> list:
        tip, shoulder = robot.position("tool/tip"), robot.position("link2")
        target = shoulder + 1.0 * (tip - shoulder) / np.linalg.norm(tip - shoulder)
        reach = PositionTask("tool/tip", target, max_linear_speed=0.2)
        return [[JointLimits(), TorqueLimits(), guard], reach, PostureTask(START)]

    controller, plant, robot = _tx90(solver, levels)
    log = run(controller, plant, 2.5)
    w = []
    for q in log.q:
        robot.update(q, np.zeros(6))
        w.append(guard.manipulability(robot)[0])
    assert guard.min_manipulability is not None
    assert min(w) >= guard.min_manipulability * (1 - 1e-3), f"min w = {min(w):.5f}"
    assert min(w) < 1.6 * guard.min_manipulability  # the guard did work
    assert all(log.ok), log.messages
