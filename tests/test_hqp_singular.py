"""The stacked QP's near-singular damping (HQPSolver ``damping``, ``singular_threshold``).

The TX90 stretched at its elbow singularity (q3 → 0) with a pose target out of reach: the
level's smallest singular value, in the null-space solver's whitened, row-scaled metric, is
σ ≈ 0.32 q3. Without damping the level asks for an acceleration ~ e / σ along that
direction; with it, the acceleration there is bounded through μ, while levels whose every σ
is at or above the threshold are solved exactly as without damping.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from tests.fault_scenarios import unreachable
from wbcf import controller
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.linalg import singular_damping, thin_svd, whitened_rows
from wbcf.solvers import hqp
from wbcf.solvers.command import stack_rows
from wbcf.tasks import JointTask, OrientationTask, PoseTask, PositionTask, PostureTask

DT = 0.002
DAMPING = THRESHOLD = 1e-3  # the defaults
#: the direction of the far target from the flange (1.5-2.5 m in the fault scenario)
FAR = 2.0 * np.array([1.0, 0.0, 0.3])


@pytest.fixture(scope="module")
def robot() -> wbcf.Robot:
    return wbcf.Robot(wbcf.Description("tx90"))


def _at(robot: wbcf.Robot, q3: float) -> np.ndarray:
    q = np.array([0.0, 0.4, q3, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    return q


def _far_pose(robot: wbcf.Robot, q3: float) -> wbcf.Stack:
    """Elbow at q3, a pose target 2.1 m away (out of reach), posture below."""
    q = _at(robot, q3)
    T = robot.transform("flange")
    target = pin.SE3(T.rotation, T.translation + FAR)
    pose = PoseTask("flange", target, kp=400.0, max_linear_speed=2.0, max_angular_speed=3.0)
    return wbcf.Stack(pose, PostureTask(q, kp=10))


def _whitened(robot: wbcf.Robot, J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The null-space solver's rows of J (unit weights): c J L⁻ᵀ, and D."""
    Lit = robot.whitening
    B, _, D = whitened_rows(J, np.ones(J.shape[0]), Lit, float((Lit * Lit).sum(axis=1).max()))
    _, S, Vt = thin_svd(B)
    return S, Vt, D


def _solve(stack: wbcf.Stack, robot: wbcf.Robot, **options: float) -> wbcf.solvers.Command:
    return hqp.HQPSolver(**options).solve(stack, robot, DT)


def _damped(command: wbcf.solvers.Command, level: int) -> bool:
    return "near-singular direction(s) damped" in command.status.levels[level].message


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()  # signs of zeros included


# ------------------------------------------------------------------------------ bounded
@pytest.mark.parametrize("q3", [1e-8, 1e-6, 1e-4, 3e-4])
def test_acceleration_along_the_singular_direction_is_bounded_by_mu(
    robot: wbcf.Robot, q3: float
) -> None:
    """At σ < threshold the level's cost gains μ²(σ) a² (a = ṽᵀΔy, Δy = Lᵀ (q̈ − q̈₀), q̈₀ =
    −M⁻¹h the free motion, ṽ the direction of σ in y). Its optimum costs no more than q̈₀:
    f* ≤ e² = ‖J q̈₀ − r‖² (the damping and ε terms vanish at q̈₀). Optimal in a alone,
    |a| ≤ σ / (σ² + μ²) ‖G w‖ / ‖G ũ‖ (w: the residual of the other directions, G = D^(1/2)
    the rows' metric), with ‖G w‖ ≤ √f* + σ |a| ‖G ũ‖; so |a| ≤ σ e / (μ² ‖G ũ‖) ≤
    σ e / (μ² √min D), the damped least squares' gain σ / μ², which vanishes at σ = 0 (and
    |a| ≤ e / (μ √min D) from f* ≤ e² alone). The lower levels cannot change a (ṽ is the
    level's own direction). Without damping a ~ e / σ: more than 10× the bound here."""
    stack = _far_pose(robot, q3)
    J, r, _ = stack_rows(stack.evaluate(robot, DT, hqp.Inequalities)[0].tasks)
    S, Vt, D = _whitened(robot, J)
    sigma, v = float(S[-1]), Vt[-1]
    assert 0.25 * q3 < sigma < 0.4 * q3 < THRESHOLD  # the elbow's direction, near-singular
    assert S[-2] > THRESHOLD  # the only one
    free = -np.linalg.solve(robot.M, robot.h)
    mu2 = float(singular_damping(np.array([sigma]), THRESHOLD, DAMPING)[0])
    e = float(np.linalg.norm(J @ free - r))
    bound = sigma * e / (mu2 * math.sqrt(float(D.min())))
    assert bound < e / (math.sqrt(mu2) * math.sqrt(float(D.min())))  # the tighter of the two
    Lt = np.linalg.inv(robot.whitening)  # Lᵀ

    damped = _solve(stack, robot)
    assert damped.status.ok and _damped(damped, 0)
    assert "1 near-singular direction(s)" in damped.status.levels[0].message
    assert abs(float(v @ Lt @ (damped.qdd - free))) <= bound
    undamped = _solve(stack, robot, damping=0.0)
    assert not _damped(undamped, 0)
    assert abs(float(v @ Lt @ (undamped.qdd - free))) > 10.0 * bound  # what the damping stops


def test_exact_singularity_is_not_a_direction_of_the_level(robot: wbcf.Robot) -> None:
    """At q3 = 0 the level has rank 5 (σ ~ 1e-16 is no direction): nothing to damp, the
    command is the undamped one bit for bit, and bounded along the singular direction by the
    same bound with μ = damping (σ = 0): the posture level decides it."""
    stack = _far_pose(robot, 0.0)
    J, r, _ = stack_rows(stack.evaluate(robot, DT, hqp.Inequalities)[0].tasks)
    S, Vt, D = _whitened(robot, J)
    assert S[-1] < 1e-12
    damped, undamped = _solve(stack, robot), _solve(stack, robot, damping=0.0)
    assert _bits(damped.qdd) == _bits(undamped.qdd) and _bits(damped.tau) == _bits(undamped.tau)
    free = -np.linalg.solve(robot.M, robot.h)
    Lt = np.linalg.inv(robot.whitening)
    bound = float(np.linalg.norm(J @ free - r)) / (DAMPING * math.sqrt(float(D.min())))
    assert abs(float(Vt[-1] @ Lt @ (damped.qdd - free))) <= bound


# ------------------------------------------------------------------------------ continuity
def _crossing(robot: wbcf.Robot) -> float:
    """q3 where the level's σ_min equals the threshold (bisection; σ grows with q3 here)."""
    lo, hi = 1e-3, 1e-2
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        _at(robot, mid)
        S, _, _ = _whitened(robot, robot.jacobian("flange"))
        lo, hi = (mid, hi) if S[-1] < THRESHOLD else (lo, mid)
    return 0.5 * (lo + hi)


def test_command_is_continuous_across_the_threshold(robot: wbcf.Robot) -> None:
    """μ²(σ) → 0 as σ → threshold: the damped command meets the undamped one there. The
    jump of q̈ across the crossing shrinks with the step (Lipschitz), 1000× for 1000×
    smaller steps; a damping that switched on at a finite μ would leave a jump."""
    q3 = _crossing(robot)
    jumps = []
    for step in (1e-4, 1e-7):
        low = _solve(_far_pose(robot, q3 * (1 - step)), robot)
        high = _solve(_far_pose(robot, q3 * (1 + step)), robot)
        assert _damped(low, 0) and not _damped(high, 0)
        jumps.append(float(np.linalg.norm(low.qdd - high.qdd)))
    assert jumps[1] <= 1e-2 * jumps[0]
    # just below the threshold the damping is a small change of a large command
    near = _solve(_far_pose(robot, q3 * (1 - 1e-7)), robot)
    plain = _solve(_far_pose(robot, q3 * (1 - 1e-7)), robot, damping=0.0)
    assert np.linalg.norm(near.qdd - plain.qdd) <= 1e-4 * np.linalg.norm(plain.qdd)


# ------------------------------------------------------------------------------ unchanged
def test_well_conditioned_stacks_are_solved_bit_for_bit_as_without_damping(
    robot: wbcf.Robot, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Random configurations away from the singularities, random pose / position / joint
    levels (weighted rows too) with joint and torque limits: the default solver and the one
    with damping 0 give the same q̈ and τ, to the bit. Adversarially close to the threshold
    (σ_min 1.0001 × threshold) the cheap bound cannot rule damping out, the level's SVD runs,
    and the command is still the undamped one's; 1 % below it, it is not. (The cheap bound,
    σ_r(A Z) / √(max D · trace M), is loose by up to ~50× for a pose level of the TX90: it
    leaves some of the random configurations to the SVD too.)"""
    svds = []
    monkeypatch.setattr(hqp, "thin_svd", lambda A: svds.append(A.shape) or thin_svd(A))
    limits = robot.limits
    for trial in range(40):
        q = rng.uniform(0.6 * limits.q_min, 0.6 * limits.q_max)
        q[2] = rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 1.5)  # the elbow away from 0
        q[4] = rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 1.5)  # the wrist away from 0
        v = rng.uniform(-0.5, 0.5, 6) * limits.v_max
        robot.update(q, v)
        T = robot.transform("flange")
        offset = rng.normal(size=3) * 0.2
        target = pin.SE3(T.rotation, T.translation + offset)
        kind = trial % 3
        if kind == 0:
            levels = [PoseTask("flange", target, kp=100.0)]
        elif kind == 1:
            weight = rng.uniform(0.1, 3.0, 3)
            levels = [
                JointTask({"joint1": q[0] + 0.2}, kp=50.0),
                PositionTask("flange", target.translation, kp=100.0, weight=weight),
            ]
        else:
            levels = [
                PositionTask("flange", target.translation, kp=100.0),
                JointTask({"joint4": q[3] - 0.3, "joint6": q[5]}, kp=50.0),
            ]
        stack = wbcf.Stack([JointLimits(), TorqueLimits()], *levels, PostureTask(q, kp=10))
        a, b = _solve(stack, robot), _solve(stack, robot, damping=0.0)
        assert _bits(a.qdd) == _bits(b.qdd) and _bits(a.tau) == _bits(b.tau), trial
        assert a.status == b.status
    assert svds  # some of those the cheap bound left to the SVD (which added nothing)
    # just above the threshold: the bound fails, the SVD decides, nothing is added
    q3 = _crossing(robot)
    svds.clear()
    stack = _far_pose(robot, q3 * 1.0001)
    a, b = _solve(stack, robot), _solve(stack, robot, damping=0.0)
    assert svds and not _damped(a, 0)
    assert _bits(a.qdd) == _bits(b.qdd) and _bits(a.tau) == _bits(b.tau)
    stack = _far_pose(robot, q3 * 0.99)
    a, b = _solve(stack, robot), _solve(stack, robot, damping=0.0)
    assert _damped(a, 0) and not np.array_equal(a.qdd, b.qdd)


# ------------------------------------------------------------------------------ priority
def test_damping_a_lower_level_keeps_the_levels_above(robot: wbcf.Robot) -> None:
    """An orientation level above a far position level at q3 = 1e-4 (its σ_min, within what
    the orientation leaves free, below the threshold): what the level above achieves, J₁ q̈, is
    the same with the lower level damped, undamped, or absent (to the solver's tolerance),
    while the damping changes the lower level's command by orders of magnitude."""
    q = _at(robot, 1e-4)
    T = robot.transform("flange")
    turned = pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.1, 0.3) @ T.rotation, T.translation)
    top = OrientationTask("flange", turned, kp=50.0)
    low = PositionTask("flange", T.translation + FAR, kp=400.0, max_linear_speed=2.0)
    stacks = [wbcf.Stack(top, low, PostureTask(q, kp=10)), wbcf.Stack(top, PostureTask(q, kp=10))]
    J1 = stack_rows(stacks[0].evaluate(robot, DT, hqp.Inequalities)[0].tasks)[0]
    damped = _solve(stacks[0], robot)
    undamped = _solve(stacks[0], robot, damping=0.0)
    alone = _solve(stacks[1], robot)
    assert damped.status.ok and _damped(damped, 1) and not _damped(undamped, 1)
    achieved = J1 @ alone.qdd
    tol = 1e-9 * max(1.0, float(np.linalg.norm(achieved)))
    assert np.linalg.norm(J1 @ damped.qdd - achieved) <= tol
    assert np.linalg.norm(J1 @ undamped.qdd - achieved) <= tol
    assert np.linalg.norm(damped.qdd) < 1e-2 * np.linalg.norm(undamped.qdd)


# ------------------------------------------------------------------------------ closed loop
def _reversals(tau: np.ndarray) -> int:
    """Torque reversals > 50 N·m (the fault campaign's count: a step > 50 N·m against the
    previous one)."""
    d = np.diff(tau, axis=0)
    return int(((d[1:] * d[:-1] < 0) & (np.abs(d[1:]) > 50.0)).sum())


def test_unreachable_target_chatters_far_less(monkeypatch: pytest.MonkeyPatch) -> None:
    """The fault campaign's unreachable scenario, seed 1 (hqp, 2 s): the elbow crosses its
    singularity back and forth with τ bang-bang. Measured: 66 torque reversals > 50 N·m
    undamped (as on main 8f44748), 25 with the default damping; with threshold and damping
    1e-2, 1 (the defaults damp only σ < 1e-3, |q3| ≲ 3 mrad, while the arm swings through
    ±40 mrad)."""
    plain = unreachable_with(monkeypatch, damping=0.0)
    default = unreachable_with(monkeypatch)
    wide = unreachable_with(monkeypatch, damping=1e-2, singular_threshold=1e-2)
    assert plain >= 50
    assert default <= 40 and default <= 0.6 * plain
    assert wide <= 10


def unreachable_with(monkeypatch: pytest.MonkeyPatch, **options: float) -> int:
    """Torque reversals of the unreachable scenario, seed 1, with the HQP's options."""
    solver = hqp.HQPSolver(**options)
    with monkeypatch.context() as m:
        m.setattr(controller, "make_solver", lambda name, **_: solver)
        run = unreachable("hqp", 1)
    assert not run.error and run.nonfinite_tau == 0
    assert run.log is not None and run.q_excess == 0.0
    return _reversals(np.asarray(run.log.tau))


# ------------------------------------------------------------------------------ options
def test_options_are_checked_as_the_null_space_solvers() -> None:
    """The same defaults as NullspaceSolver's, through make_solver too, and the same checks."""
    ns, qp = wbcf.NullspaceSolver(), hqp.HQPSolver()
    assert (qp.damping, qp.singular_threshold) == (ns.damping, ns.singular_threshold) == (1e-3,) * 2
    made = controller.make_solver("hqp", damping=0.02, singular_threshold=0.05)
    assert isinstance(made, hqp.HQPSolver)
    assert (made.damping, made.singular_threshold) == (0.02, 0.05)
    for options, words in (
        ({"damping": -1e-3}, ("HQPSolver damping", "≥ 0", "-0.001")),
        ({"singular_threshold": -1.0}, ("HQPSolver singular_threshold", "≥ 0")),
        ({"singular_threshold": math.nan}, ("HQPSolver singular_threshold", "finite")),
        ({"damping": "x"}, ("HQPSolver damping", "number", "'x'")),
    ):
        with pytest.raises(wbcf.errors.WbcfError) as raised:
            hqp.HQPSolver(**options)  # type: ignore[arg-type]
        assert all(w in str(raised.value) for w in words), str(raised.value)
