"""Solver properties over degenerate and random stacks: a status of ok means the result is right.

* Structurally zero rows (a point that moves on a sphere, in its local axes) give bounded
  torques, and strict priority holds, over random 2-4 level stacks with rank-deficient rows
  (tests/random_stacks.py; the full runs: bench/fuzz_solvers.py).
* A broken priority is never reported ok (the null-space solver's own check).
* The stacked QP solves every level the solution above it leaves feasible, also when torque
  bounds bind at many rows, and a far target; its fallback holds the robot against gravity.
* Non-finite terms never reach a QP backend: a non-ok status and the safe fallback.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import pytest

import wbcf
import wbcf.linalg
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.loop import run
from wbcf.solvers.command import HOLD_DAMPING
from wbcf.solvers.qp import available_backends
from wbcf.tasks import JointTask, PoseTask, PositionTask, PostureTask

from .helpers import relative_error
from .random_stacks import (
    achieved,
    check_priority,
    dropped_solvable,
    feasible,
    joint_stack,
    random_stack,
)

DT = 0.002
ELBOW_Q = np.array([0.3, 0.5, -0.4, -1.2, 0.2, 0.6, 0.0])
# osqp (first-order, 1e-3-accurate by default) cannot meet 1e-6 priority tolerances
BACKENDS = [b for b in available_backends() if b != "osqp"]


def elbow_stack(robot: wbcf.Robot) -> list[list]:
    """§ issue 9: the iiwa14's elbow in its local axes (the radial row is ~1e-17), posture."""
    robot.update(ELBOW_Q, np.zeros(7))
    target = robot.position("elbow") + np.array([0.05, -0.03, 0.04])
    return [[PositionTask("elbow", target, axes_frame="local")], [PostureTask(ELBOW_Q)]]


def make(name: str) -> wbcf.NullspaceSolver | wbcf.HQPSolver:
    return wbcf.NullspaceSolver() if name == "nullspace" else wbcf.HQPSolver(backend=name[4:])


@pytest.mark.parametrize("solver_name", ["nullspace", "hqp-proxqp"])
def test_structurally_zero_row_gives_bounded_torques_and_keeps_priority(
    solver_name: str,
) -> None:
    robot = wbcf.Robot("iiwa14")
    levels = elbow_stack(robot)
    radial = levels[0][0].compute(robot).J[2]
    assert 0 < np.abs(radial).max() < 1e-15  # zero up to rounding, not exactly
    full = make(solver_name).solve(wbcf.Stack(*levels), robot, DT)
    alone = make(solver_name).solve(wbcf.Stack(*levels[:1]), robot, DT)
    assert full.status.ok, full.status.message
    assert np.isfinite(full.tau).all()
    # 44.9 N·m from both solvers (was 8e17 from the null-space solver)
    assert np.all(np.abs(full.tau) < 0.5 * robot.limits.tau_max)
    a_full, a_alone = achieved(robot, levels[0], full.qdd), achieved(robot, levels[0], alone.qdd)
    assert relative_error(a_full, a_alone) < 1e-9


def test_both_solvers_agree_on_the_elbow_stack() -> None:
    robot = wbcf.Robot("iiwa14")
    levels = elbow_stack(robot)
    ns = wbcf.NullspaceSolver().solve(wbcf.Stack(*levels), robot, DT)
    hqp = wbcf.HQPSolver().solve(wbcf.Stack(*levels), robot, DT)
    assert relative_error(ns.tau, hqp.tau) < 1e-6


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
@pytest.mark.parametrize("solver_name", ["nullspace", "hqp-proxqp"])
def test_random_stacks_with_rank_deficient_rows_keep_strict_priority(
    robot_name: str, solver_name: str
) -> None:
    """300 random stacks: no status ok with a higher level changed by more than 1e-6
    (relative) or a non-finite command. Before: 13 of 300 on the iiwa14 (null space)."""
    robot = wbcf.Robot(robot_name)
    rng = np.random.default_rng(9)
    checks = [
        check_priority(lambda: make(solver_name), robot, random_stack(robot, rng))
        for _ in range(300)
    ]
    failed = [c for c in checks if c.failed]
    assert not failed, f"{len(failed)} stacks: {[(c.worst, c.tau_max) for c in failed[:5]]}"
    ok = sum(c.ok for c in checks)
    assert ok >= 200, f"only {ok} of 300 stacks ok: the check compared too little"


@pytest.mark.parametrize("backend", [b for b in BACKENDS if b != "proxqp"])
@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_random_stacks_keep_strict_priority_with_every_backend(
    robot_name: str, backend: str
) -> None:
    robot = wbcf.Robot(robot_name)
    rng = np.random.default_rng(10)
    checks = [
        check_priority(lambda: make(f"hqp-{backend}"), robot, random_stack(robot, rng))
        for _ in range(60)
    ]
    assert not [c for c in checks if c.failed]
    assert sum(c.ok for c in checks) >= 40


def test_a_broken_priority_is_never_reported_ok(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the negligible-row rule (the old whitening), the elbow's rounding noise becomes
    a unit row: the null-space solver's check catches the change it makes to level 1, drops
    level 2, and holds what level 1 leaves free against gravity."""
    monkeypatch.setattr(wbcf.linalg, "NEGLIGIBLE_ROW", 0.0)
    robot = wbcf.Robot("iiwa14")
    levels = elbow_stack(robot)
    robot.update(ELBOW_Q, np.full(7, 0.2))
    command = wbcf.NullspaceSolver().solve(wbcf.Stack(*levels), robot, DT)
    assert not command.status.ok
    assert command.status.fallback == 2, command.status.message
    assert "level 2 dropped" in command.status.message
    assert not command.status.levels[1].solved


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_levels_the_solution_above_leaves_feasible_are_solved(
    robot_name: str, backend: str
) -> None:
    """Torque bounds binding at many rows: three JointTasks below TorqueLimits (every level
    feasible), and random stacks below joint and torque limits; a level is dropped only when
    its inequalities and those above cannot be met (checked independently).
    Before: proxqp dropped 137 of 300 such three-JointTask stacks on the TX90."""
    robot = wbcf.Robot(robot_name)
    rng = np.random.default_rng(11)
    dropped = []
    for i in range(60):
        stack = (
            joint_stack(robot, rng)
            if i % 2
            else random_stack(robot, rng, constraints=True, torque_limits=True)
        )
        robot.update(stack.q, stack.v)
        command = wbcf.HQPSolver(backend=backend).solve(wbcf.Stack(*stack.levels), robot, DT)
        if dropped_solvable(command, stack, robot):
            dropped.append((i, command.status.message))
        if command.status.ok:
            (limits,) = [e for e in stack.levels[0] if isinstance(e, TorqueLimits)]
            assert np.all(np.abs(command.tau) <= limits.tau_max * (1 + 1e-6) + 1e-6)
    assert not dropped, dropped


def test_the_feasibility_check_tells_an_empty_set() -> None:
    """The independent check the test above leans on: torque bounds that gravity alone
    violates, with joint accelerations bounded too, cannot be met."""
    robot = wbcf.Robot("tx90")
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    stop, weak = unmeetable(robot)
    assert feasible(robot, [[JointLimits(), TorqueLimits()]])
    assert feasible(robot, [[stop]]) and feasible(robot, [[weak]])
    assert not feasible(robot, [[stop, weak]])


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_a_far_target_is_solved_within_the_torque_limits(robot_name: str) -> None:
    """10⁶ m away, unsaturated: ẍ* = 10⁸ m/s². Before: proxqp stopped at its iteration limit
    and the fallback commanded 1e-10 τ_max (the arm fell)."""
    robot = wbcf.Robot(robot_name)
    q = np.array([0.1, 0.5, 1.1, 0.2, 0.6, -0.2, 0.0][: robot.nv])
    robot.update(q, np.zeros(robot.nv))
    T = robot.transform("flange")
    far = pin.SE3(T.rotation, T.translation + np.array([1e6, 0.0, 0.0]))
    for options in ({}, {"max_linear_speed": 0.5, "max_angular_speed": 1.0}):
        stack = wbcf.Stack(
            [JointLimits(), TorqueLimits()], PoseTask("flange", far, **options), PostureTask(q)
        )
        command = wbcf.HQPSolver().solve(stack, robot, DT)
        assert command.status.ok, (options, command.status.message)
        assert np.abs(command.tau).max() <= robot.limits.tau_max.max() * (1 + 1e-6)
        # it pushes toward the target as hard as the limits allow
        t = stack["pose:flange"].compute(robot)
        assert (t.J @ command.qdd + t.drift)[0] > 0


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_hqp_fallback_holds_against_gravity_with_damping(robot_name: str) -> None:
    """Level 2 cannot be solved (a non-finite target, past the setters' checks): level 1
    (constraints only) is kept and the command is the hold, τ = h − k M q̇ — not the least
    torque, which lets the arm fall."""
    robot = wbcf.Robot(robot_name)
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0, 0.0][: robot.nv])
    v = np.linspace(-0.3, 0.3, robot.nv)
    robot.update(q, v)
    bad = JointTask({"joint2": 0.5}, name="unreachable")
    stack = wbcf.Stack([JointLimits()], [bad, PostureTask(q)])
    stack.bind(robot)
    bad.target = np.array([np.nan])
    command = wbcf.HQPSolver().solve(stack, robot, DT)
    assert command.status.fallback == 2 and not command.status.ok
    assert "level 2" in command.status.message
    hold = robot.h - HOLD_DAMPING * (robot.M @ v)
    np.testing.assert_allclose(command.tau, hold, rtol=1e-5, atol=1e-4)


def unmeetable(robot: wbcf.Robot) -> list:
    """Constraints that gravity alone violates: every joint stopped (1e-6 rad/s) within one
    step, with at most 1e-3 N·m."""
    return [JointLimits(v_max=np.full(robot.nv, 1e-6), name="stop"), TorqueLimits(tau_max=1e-3)]


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_joint_limits_the_torques_cannot_hold_brake_hardest_and_say_so(robot_name: str) -> None:
    """Joint bounds the torque limits cannot meet (every joint stopped within a step with
    1e-3 N·m, against gravity) are widened to the hardest stop those torques allow: the
    torque limits hold, and the status is not ok and names the joints. Where the two joint
    limits' widened boxes still miss each other with those torques (the iiwa14 here), level 2
    is dropped and the rest holds against gravity with damping, and the status says both."""
    robot = wbcf.Robot(robot_name)
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0, 0.0][: robot.nv])
    v = np.linspace(-0.3, 0.3, robot.nv)
    robot.update(q, v)
    levels = [[JointLimits()], [*unmeetable(robot), PostureTask(q)]]
    assert feasible(robot, levels[:1]) and not feasible(robot, levels)
    command = wbcf.HQPSolver().solve(wbcf.Stack(*levels), robot, DT)
    assert not command.status.ok
    assert "stop:" in command.status.message and "cannot be kept" in command.status.message
    if command.status.fallback is None:
        # to the QP's primal tolerance (proxsuite's eps_abs, 1e-7): the hardest stop is a
        # vertex of the torque box, every torque on its bound (3.2e-9 N·m over, TX90)
        assert np.abs(command.tau).max() <= 1e-3 + 1e-7
    else:
        assert command.status.fallback == 2 and "level 2" in command.status.message
        hold = robot.h - HOLD_DAMPING * (robot.M @ v)
        np.testing.assert_allclose(command.tau, hold, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_a_widened_joint_bound_is_the_hardest_stop_the_coupled_torques_give(
    robot_name: str,
) -> None:
    """One joint at or past a limit, moving on toward it, the others inside: where the
    torques cannot meet its bound, the bound is widened to (0.1 % short of) the largest
    acceleration back inside that the coupled arm can give with every torque in its box and
    every other joint within its bounds — a linear program, solved here independently by
    scipy's HiGHS. Before: τ* = M q̈* + h clipped joint by joint and mapped back through M⁻¹
    gave TX90 joint 2 −38.7 rad/s², on toward its limit, with torques within bounds."""
    from scipy.optimize import linprog

    rng = np.random.default_rng(7)
    robot = wbcf.Robot(robot_name)
    lim = robot.limits
    torques = TorqueLimits(scale=rng.uniform(0.3, 1.0))
    limits = JointLimits()
    torques.bind(robot)
    limits.bind(robot)
    limits.bind_stack([torques])
    tau_lim = torques.tau_max
    assert tau_lim is not None
    checked = 0
    for _ in range(80):
        q = rng.uniform(lim.q_min + 0.3, lim.q_max - 0.3)
        v = rng.uniform(-0.1, 0.1, robot.nv)
        j = int(rng.integers(robot.nv))
        side = rng.choice([-1.0, 1.0])  # +1: at the upper limit
        q[j] = (lim.q_max[j] if side > 0 else lim.q_min[j]) + side * rng.uniform(-1e-3, 5e-3)
        v[j] = side * rng.uniform(0.2, 0.8) * lim.v_max[j]
        robot.update(q, v)
        bounds = limits.inequalities(robot, DT)
        lower, upper = bounds.acc_lower, bounds.acc_upper
        alone = f"{robot.joint_names[j]} cannot be kept within their limits by the torques"
        if bounds.unmet != alone:
            continue  # met, or another joint's bound was widened too
        got = -side * (lower[j] if side < 0 else upper[j])  # the bound's, back inside
        box = [(lower[i], upper[i]) for i in range(robot.nv)]
        box[j] = (None, upper[j]) if side < 0 else (lower[j], None)  # the far side kept
        lp = linprog(
            side * np.eye(robot.nv)[j],  # maximise −side q̈_j
            A_ub=np.vstack((robot.M, -robot.M)),
            b_ub=np.concatenate((tau_lim - robot.h, tau_lim + robot.h)),
            bounds=box,
            method="highs",
        )
        if lp.status != 0:
            continue  # the other joints' bounds cannot all be kept either
        best = -lp.fun
        assert best - 2e-3 * (1 + abs(best)) - 1e-6 <= got <= best + 1e-6, (got, best)
        checked += 1
    assert checked >= 10, f"only {checked} states needed a widened bound"


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_fallback_holds_the_arm_in_closed_loop(solver: str) -> None:
    """MuJoCo, 200 ticks, a level 2 that can never be met (a non-finite target): the joints
    stay put (before: the arm fell)."""
    description = wbcf.Description("iiwa14")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    q0 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    plant.reset(q0)
    robot.update(q0, np.zeros(7))
    bad = JointTask({"joint2": 0.5}, name="unreachable")
    controller = wbcf.Controller(robot, wbcf.Stack([JointLimits()], [bad]), solver, dt=DT)
    bad.target = np.array([np.nan])  # past the setters' checks: the solvers' own guard
    log = run(controller, plant, 0.4)
    assert not any(log.ok)
    drift = np.abs(np.asarray(log.q) - q0).max()
    assert drift < 2e-3, f"the joints moved {drift:.4f} rad while holding"


@pytest.mark.parametrize("solver_name", ["nullspace", "hqp-proxqp"])
def test_non_finite_terms_give_a_safe_fallback_at_once(solver_name: str) -> None:
    """A NaN target bypassing the setters: the level is dropped before any QP iterates
    (before: 43.6 s of proxqp iterations for 10 ticks), the levels above are kept."""
    robot = wbcf.Robot("tx90")
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    pose = PoseTask("flange", robot.transform("flange"))
    joint = JointTask({"joint1": 0.3}, name="nan")
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], pose, [joint, PostureTask(q)])
    stack.bind(robot)
    joint.target = np.array([np.nan])  # past the setters' checks: the solvers' own guard
    solver = make(solver_name)
    start = time.perf_counter()
    for _ in range(10):
        command = solver.solve(stack, robot, DT)
    assert time.perf_counter() - start < 30.0  # a hang guard, not a speed claim
    assert not command.status.ok and command.status.fallback == 3, command.status.message
    assert "non-finite" in command.status.message and "nan" in command.status.message
    assert np.isfinite(command.tau).all()
    t = pose.compute(robot)
    np.testing.assert_allclose(t.J @ command.qdd + t.drift, t.acc_ref, atol=1e-6)
