"""The third pass's shortcuts of the null-space solver give the commands, to the bit, of the
forms they replace (kept here as the reference): the tasks' projection reused when the lock
release keeps no lock row, the hold's rows made once per size."""

from __future__ import annotations

import numpy as np
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.constraints.constraint import Locks
from wbcf.solvers.command import (
    SolveStatus,
    damped_hold,
    hold_acceleration,
    torque_bounds,
    unit_rows,
)
from wbcf.solvers.nullspace import RELEASE_PASSES, NullspaceSolver, _any
from wbcf.tasks import PoseTask, PostureTask


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _solve_6165ed9(solver: NullspaceSolver, levels, robot):  # type: ignore[no-untyped-def]
    """main 6165ed9's solve up to its status: the tasks' hierarchy for the release, then the
    groups projected again whatever the release kept."""
    locks = {
        (index, j, k): lock
        for index, lt in enumerate(levels, 1)
        for j, c in enumerate(lt.constraints)
        for k, lock in enumerate(c.locks)
    }
    keeps = {}
    if locks:
        _, qdd_free = solver.hierarchy(robot, [lt.tasks for lt in levels if lt.tasks])
        keeps = {k: solver._needed(lock.terms, qdd_free, lock.release) for k, lock in locks.items()}
    groups, _, active, top = solver._groups(levels, keeps)
    bounds = torque_bounds(levels, robot.nv)
    for attempt in range(RELEASE_PASSES + 1):
        tau, qdd, dropped, _ = solver.project(robot, groups)
        saturated, held = False, True
        if bounds is not None and _any((tau < bounds[0]) | (tau > bounds[1])):
            saturated = True
            tau, held = solver._saturate(robot, groups[:top], tau, bounds)
            qdd = robot.M_inv.dot(tau - robot.h)
        if not locks or attempt == RELEASE_PASSES:
            break
        more = False
        for key, lock in locks.items():
            need = solver._needed(lock.terms, qdd, lock.release)
            keep = keeps[key]
            if need is not None and keep is not None and _any(need & ~keep):
                keeps[key] = keep | need
                more = True
        if not more:
            break
        groups, _, active, top = solver._groups(levels, keeps)
    return tau, qdd, saturated, held, tuple(active), dropped


@pytest.mark.parametrize("scale", [1.0, 0.05])
def test_a_release_that_keeps_no_lock_row_is_the_tasks_projection(
    rng: np.random.Generator, scale: float
) -> None:
    """A joint just below its limit moving away, pulled away: its lock is evaluated and
    released. The command (τ, q̈, saturation, locks) is the old form's, to the bit; with
    tight torque limits (scale 0.05) most of them saturate too."""
    robot = wbcf.Robot("tx90")
    solver = NullspaceSolver()
    released = saturated = 0
    for i in range(240):
        mid = (robot.limits.q_min + robot.limits.q_max) / 2
        q = mid + rng.uniform(-0.3, 0.3, robot.nv)
        j = i % robot.nv
        q[j] = robot.limits.q_max[j] - rng.uniform(1e-4, 0.05)
        v = rng.normal(scale=0.2, size=robot.nv)
        v[j] = -abs(v[j]) if i % 5 else abs(v[j])  # one in five toward the limit: kept
        robot.update(q, v)
        target = q.copy()
        target[j] -= 0.3
        tasks = [PostureTask(target)]
        if i % 2:
            tasks.insert(0, PoseTask("flange", robot.transform("flange").copy()))
        stack = wbcf.Stack([JointLimits(), TorqueLimits(scale=scale)], *tasks)
        command = solver.solve(stack, robot, 0.002)
        levels = stack.evaluate(robot, 0.002, Locks)
        tau, qdd, sat, _, active, _ = _solve_6165ed9(solver, levels, robot)
        assert _same(command.tau, tau), i
        assert _same(command.qdd, qdd), i
        assert isinstance(command.status, SolveStatus)
        assert command.status.saturated == sat and command.status.locks == active
        has_locks = any(c.locks for lt in levels for c in lt.constraints)
        released += has_locks and not active
        saturated += sat
    assert released > (100 if scale == 1.0 else 30)  # the shortcut was taken
    if scale < 1.0:
        assert saturated > 50


def test_hold_rows_are_the_ones_built_each_time(rng: np.random.Generator) -> None:
    robot = wbcf.Robot("iiwa14")
    for _ in range(50):
        q = rng.uniform(-1.0, 1.0, robot.nq)
        v = rng.normal(scale=1.0, size=robot.nv)
        robot.update(q, v)
        assert _same(hold_acceleration(robot), damped_hold(robot)[1])
        assert _same(hold_acceleration(robot, 3.0), damped_hold(robot, 3.0)[1])
    eye, zeros, ones = unit_rows(robot.nv)
    assert _same(eye, np.eye(robot.nv)) and _same(zeros, np.zeros(robot.nv))
    assert _same(ones, np.ones(robot.nv))
    assert unit_rows(robot.nv)[0] is eye  # made once
    for a in (eye, zeros, ones):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 2.0
