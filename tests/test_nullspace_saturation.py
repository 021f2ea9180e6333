"""The null-space solver's saturation fallback (NullspaceSolver._saturate): when the top-level
locks and the damped hold need more torque than the bounds allow, the torques within the bounds
that keep the speed limit of every joint and the locks wherever the torques can.

Checked against an independent LP (scipy's HiGHS): wherever some torques within the bounds keep
every lock row and every joint's speed bound, the command keeps them too; and against the
clipping it replaced, which on the same states passes speed bounds it could have kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

import wbcf
from tests.fault_scenarios import SCENARIOS
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.constraints.constraint import Locks
from wbcf.solvers.command import torque_bounds
from wbcf.solvers.nullspace import NullspaceSolver, speed_rows
from wbcf.tasks import PoseTask, PostureTask

DT = 0.002
#: Slack of the LP's feasibility test and of the rows' check [rad/s²]: the QP meets its rows to
#: ~1e-9 in whitened units (a few 1e-7 rad/s² on the lightest joint), far below any excess
#: that matters (1 rad/s² is 2 mrad/s over one tick).
TOL = 1e-4


def _state(robot: wbcf.Robot, rng: np.random.Generator) -> int:
    """A TX90 state with one joint fast (0.6-0.88 of v_max) toward a limit it is near."""
    lim = robot.limits
    mid = (lim.q_min + lim.q_max) / 2
    q = mid + rng.uniform(-0.6, 0.6, robot.nv)
    v = rng.uniform(-0.3, 0.3, robot.nv) * lim.v_max
    j = int(rng.integers(robot.nv))
    side = rng.choice([-1.0, 1.0])
    limit = lim.q_max[j] if side > 0 else lim.q_min[j]
    q[j] = limit - side * rng.uniform(0.05, 0.4)
    v[j] = side * rng.uniform(0.6, 0.88) * lim.v_max[j]
    robot.update(q, v)
    return j


def _stack(robot: wbcf.Robot, rng: np.random.Generator, scale: float) -> wbcf.Stack:
    """Joint limits and weak torques above a pose target out of reach (kp 400) and a posture."""
    T = robot.transform("flange").copy()
    direction = rng.normal(size=3)
    T.translation = T.translation + 2.0 * direction / np.linalg.norm(direction)
    return wbcf.Stack(
        [JointLimits(), TorqueLimits(scale=scale)],
        PoseTask("flange", T, kp=400.0, max_linear_speed=2.0),
        PostureTask(robot.q.copy(), kp=10.0),
    )


def _rows(stack: wbcf.Stack, robot: wbcf.Robot, levels):  # type: ignore[no-untyped-def]
    """Every joint's speed bound and every row of the top level's locks (released or not:
    more than the solver keeps), the rows of a lock with release "reference" one-sided, the
    others equalities, as lower ≤ A q̈ ≤ upper."""
    lo, hi = speed_rows(_joint_limits(stack), robot.v, DT)
    A, lower, upper = [np.eye(robot.nv)], [lo], [hi]
    for c in levels[0].constraints:
        assert isinstance(c, Locks)
        for lock in c.locks:
            t = lock.terms
            r = t.acc_ref - t.drift
            u = t.unilateral if lock.release == "reference" else None
            A.append(t.J)
            lower.append(r if u is None else np.where(u > 0, -np.inf, r))
            upper.append(r if u is None else np.where(u < 0, np.inf, r))
    return np.vstack(A), np.concatenate(lower), np.concatenate(upper)


def _keepable(
    robot: wbcf.Robot, A: np.ndarray, lower: np.ndarray, upper: np.ndarray, bounds
) -> bool:  # type: ignore[no-untyped-def]
    """Whether some τ within ``bounds`` keeps lower ≤ A M⁻¹(τ − h) ≤ upper (HiGHS LP)."""
    B = A @ robot.M_inv
    off = B @ robot.h
    fin_u, fin_l = np.isfinite(upper), np.isfinite(lower)
    A_ub = np.vstack((B[fin_u], -B[fin_l]))
    b_ub = np.concatenate((upper[fin_u] + off[fin_u] + TOL, -(lower[fin_l] + off[fin_l]) + TOL))
    res = linprog(
        np.zeros(robot.nv),
        A_ub=A_ub,
        b_ub=b_ub,
        bounds=list(zip(*bounds, strict=True)),
        method="highs",
    )
    return bool(res.status == 0)


def _joint_limits(stack: wbcf.Stack) -> JointLimits:
    return next(c for c in stack.constraints if isinstance(c, JointLimits))


def _excess(qdd_rows: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    return float(np.max(np.maximum(qdd_rows - upper, lower - qdd_rows), initial=0.0))


def test_the_fallback_keeps_every_speed_bound_the_torques_can_keep() -> None:
    """Random fast states near a limit with torques at 10-30 %: every command is within the
    torque bounds; wherever the LP finds torques that keep all the rows, the command keeps
    them (to TOL); the clipped projection (the fallback this replaced) passes them on some of
    those states, by hundreds of rad/s² (so the states test what they should)."""
    rng = np.random.default_rng(11)
    robot = wbcf.Robot("tx90")
    solver = NullspaceSolver()
    keepable = clip_failed = 0
    worst_clip = 0.0
    for i in range(60):
        _state(robot, rng)
        stack = _stack(robot, rng, float(rng.choice([0.1, 0.2, 0.3])))
        command = solver.solve(stack, robot, DT)
        bounds = torque_bounds(command.terms, robot.nv)
        assert bounds is not None
        tau = command.tau
        assert np.all(tau >= bounds[0] - 1e-9) and np.all(tau <= bounds[1] + 1e-9), i
        assert np.allclose(command.qdd, robot.M_inv @ (tau - robot.h))
        if not command.status.saturated:
            continue
        A, lower, upper = _rows(stack, robot, command.terms)
        if not _keepable(robot, A, lower, upper, bounds):
            continue
        keepable += 1
        assert _excess(A @ command.qdd, lower, upper) <= TOL, (i, command.status.message)
        # the old fallback: the projection of the locks (every row) and the tasks, clipped
        levels = command.terms
        keeps = {
            (i, j, k): None
            for i, lt in enumerate(levels, 1)
            for j, c in enumerate(lt.constraints)
            for k, _ in enumerate(c.locks)
        }
        groups = solver._groups(levels, keeps)[0]
        clipped = np.clip(solver.project(robot, groups).tau, *bounds)
        old = _excess(A @ (robot.M_inv @ (clipped - robot.h)), lower, upper)
        clip_failed += old > 1.0
        worst_clip = max(worst_clip, old)
    assert keepable >= 20, keepable
    assert clip_failed >= 5 and worst_clip > 100.0, (clip_failed, worst_clip)


def test_a_speed_bound_the_torques_cannot_keep_is_braked_as_hard_as_they_allow() -> None:
    """A joint at 1.5 × v_a with 2 % of the torques: its speed bound (back to v_a in one tick)
    cannot be met (the LP says so). The command stays within the torque bounds and brakes the
    joint as hard as the torques allow (an LP over the torque box; gravity and Coriolis can
    leave that an acceleration), where no position lock competes with it (where one does, the
    exact penalty trades the two rows' excess in the inertia metric: not checked here)."""
    rng = np.random.default_rng(5)
    robot = wbcf.Robot("tx90")
    solver = NullspaceSolver()
    lim = robot.limits
    alone = 0
    for _ in range(30):
        q = (lim.q_min + lim.q_max) / 2 + rng.uniform(-0.5, 0.5, robot.nv)
        v = rng.uniform(-0.2, 0.2, robot.nv) * lim.v_max
        j = int(rng.integers(robot.nv))
        v[j] = rng.choice([-1.0, 1.0]) * 1.5 * 0.9 * lim.v_max[j]
        robot.update(q, v)
        stack = _stack(robot, rng, 0.02)
        command = solver.solve(stack, robot, DT)
        bounds = torque_bounds(command.terms, robot.nv)
        assert bounds is not None
        assert command.status.saturated
        assert np.all(command.tau >= bounds[0] - 1e-9) and np.all(command.tau <= bounds[1] + 1e-9)
        lo, hi = speed_rows(_joint_limits(stack), robot.v, DT)
        assert not _keepable(robot, np.eye(robot.nv)[[j]], lo[[j]], hi[[j]], bounds)
        s = np.sign(v[j])
        res = linprog(s * robot.M_inv[j], bounds=list(zip(*bounds, strict=True)), method="highs")
        hardest = res.fun - s * robot.M_inv[j] @ robot.h  # least s q̈_j within the torques
        got = s * command.qdd[j]
        if all(name.startswith("joint_limits:speed") for name in command.status.locks):
            alone += 1
            assert got == pytest.approx(hardest, rel=1e-4, abs=1e-3), (got, hardest)
    assert alone >= 8, alone


@pytest.mark.parametrize("where", ["velocity", "bound"])
def test_nan_in_the_state_or_a_bound_gives_nan_not_a_plausible_torque(where: str) -> None:
    """A NaN joint velocity (through the speed bounds) or a NaN torque bound reaching the
    fallback gives NaN torques (the fault monitor then stops), never a finite answer computed
    for other numbers."""
    rng = np.random.default_rng(2)
    robot = wbcf.Robot("tx90")
    _state(robot, rng)
    solver = NullspaceSolver()
    stack = _stack(robot, rng, 0.1)
    command = solver.solve(stack, robot, DT)
    assert command.status.saturated  # the fallback is reached from this state
    levels = command.terms
    bounds = torque_bounds(levels, robot.nv)
    assert bounds is not None
    speed = solver._speed(stack, robot, DT)
    assert speed is not None
    if where == "velocity":
        speed = (speed[0].copy(), speed[1].copy())
        speed[0][2] = speed[1][2] = np.nan
    else:
        bounds = (bounds[0].copy(), bounds[1].copy())
        bounds[1][3] = np.nan
    groups = [list(lt.tasks) for lt in levels if lt.tasks]
    tau = solver.project(robot, groups).tau
    # no lock group: τ₀ is the damped hold; a far target drives τ out of the bounds
    out, held = solver._saturate(robot, [], [], tau * 50.0, bounds, speed)
    assert np.isnan(out).all() and not held


def test_an_unreachable_target_keeps_every_speed_limit_in_closed_loop() -> None:
    """The fault campaign's unreachable target (seed 1, MuJoCo, 2 s): the saturated shoulder
    whipped the wrist joints to 4.8× their speed limit with τ clipped (3.9× on this seed's
    neighbour 0, 4.77× here); now every joint stays within 1.05 × v_max, no position limit is
    passed, and the torques stay within their limits."""
    m = SCENARIOS["unreachable"]("nullspace", 1)
    assert m.error == "" and m.nonfinite_tau == 0
    assert m.tau_ratio <= 1.0 + 1e-9
    assert m.v_ratio <= 1.05, m.v_ratio
    assert m.q_excess == 0.0
    assert not {"velocity limit", "position limit"} & m.kinds(), m.faults
    assert m.log is not None
    assert any(not ok for ok in m.log.ok)  # it did saturate (status not ok)
    assert math.isfinite(m.v_ratio) and m.v_ratio > 0.5  # the arm moved fast
