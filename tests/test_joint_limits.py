"""JointLimits' null-space lock at its zone's boundary: the hysteresis band and its state.

A joint pressed toward its limit by a task is held by the lock at the zone's boundary. Without
hysteresis, the lock (whose ÿ* is ≥ 0) let the joint leave the zone at the speed it had, the
lock turned off there, the task slammed the joint back in with its torque at the bound, and
the lock caught it again: one kick every 0.2 s (tests/fault_scenarios.py's ``past_limit``).
"""

from __future__ import annotations

import numpy as np
import pytest

import wbcf
from tests.fault_scenarios import SCENARIOS
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.loop import Log, run
from wbcf.tasks import JointTask, PostureTask

DT = 0.002
Q0 = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])  # TX90, the closed-loop tests' start
JOINT = 2  # joint3, the joint past_limit kicked on seed 1


def _reversals(tau: np.ndarray) -> np.ndarray:
    """Per joint, the torque steps of more than 50 N·m that reverse the step before."""
    step = np.diff(np.asarray(tau), axis=0)
    ringing = (step[1:] * step[:-1] < 0) & (np.abs(step[1:]) > 50.0)
    return np.asarray(ringing.sum(axis=0))


def _pressing(robot: wbcf.Robot, limits: JointLimits) -> wbcf.Stack:
    """JOINT driven 0.5 rad past its upper limit at full speed (kp 400), the others held."""
    lim = robot.limits
    target = dict(zip(robot.joint_names, Q0, strict=True))
    target[robot.joint_names[JOINT]] = lim.q_max[JOINT] + 0.5
    task = JointTask(target, kp=400.0, v_max=float(lim.v_max[JOINT]))
    return wbcf.Stack([limits, TorqueLimits()], task, PostureTask(Q0, kp=10))


def _pressed_run(
    duration: float,
) -> tuple[wbcf.Robot, wbcf.MujocoPlant, JointLimits, wbcf.Controller, Log]:
    """JOINT started 0.05 rad inside its zone (half the default margin), at rest, and
    pressed toward its limit, for ``duration`` [s] under the null-space solver."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    limits = JointLimits()
    q0 = Q0.copy()
    q0[JOINT] = robot.limits.q_max[JOINT] - 0.05
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(q0)
    robot.update(q0, np.zeros(robot.nv))
    controller = wbcf.Controller(robot, _pressing(robot, limits), "nullspace", dt=DT)
    return robot, plant, limits, controller, run(controller, plant, duration)


def test_a_joint_pressed_against_its_zone_boundary_does_not_chatter() -> None:
    """The lock pushes the joint out to the zone's boundary against the task; there the
    band's attractor slows it and holds it: no torque kick, the lock never released.
    Before the band: 19 reversals of more than 50 N·m on joint3 over the 2 s, its torque at
    the 200 N·m bound after 0.5 s, and the joint leaving the zone (y up to 0.10001 rad)."""
    robot, _, limits, _, log = _pressed_run(2.0)
    tau, q = np.asarray(log.tau), np.asarray(log.q)
    y = robot.limits.q_max[JOINT] - q[:, JOINT]
    assert _reversals(tau)[JOINT] <= 1, _reversals(tau)
    settled = np.asarray(log.t) > 0.5
    # the torque holds the joint, far from its bound (measured: 16 N·m at most)
    assert np.abs(tau[settled, JOINT]).max() < 0.25 * robot.limits.tau_max[JOINT]
    assert abs(log.v[-1][JOINT]) < 0.05
    # held in the band: out of the zone by less than the band's width, never near the limit
    assert limits.margin[JOINT] == pytest.approx(0.1) and limits.hysteresis[JOINT] > 0.01
    assert y.min() > 0.04
    assert y[settled].max() < limits.margin[JOINT] + limits.hysteresis[JOINT]
    assert abs(y[-1] - limits.margin[JOINT]) < 0.01


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_past_limit_under_the_null_space_solver_does_not_kick(seed: int) -> None:
    """The fault campaign's case: two joints driven past their limits at full speed (kp 400).
    Before the band: 22, 30 and 32 torque reversals of more than 50 N·m on seeds 1-3 (a
    ~200 N·m kick every 0.2 s); with it 1, 6 and 3, all while the joints reach their zones."""
    m = SCENARIOS["past_limit"]("nullspace", seed)
    assert m.error == "" and m.outcome == "completed"
    assert m.q_excess == 0.0
    assert m.log is not None
    assert _reversals(np.asarray(m.log.tau)).sum() <= 8, _reversals(np.asarray(m.log.tau))
    late = np.asarray(m.log.t) > 1.0  # the joints are at their zones by 0.5 s
    assert _reversals(np.asarray(m.log.tau)[late]).sum() == 0


# ------------------------------------------------------------------ the band's state
def _bound() -> tuple[wbcf.Robot, JointLimits]:
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    wbcf.Stack([limits, TorqueLimits()]).bind(robot)
    return robot, limits


def _rows(limits: JointLimits, robot: wbcf.Robot) -> dict[str, list[int]]:
    """The joints of each position lock (speed rows left out) at the robot's state."""
    out: dict[str, list[int]] = {}
    for lock in limits.locks(robot, DT).locks:
        if not lock.terms.name.endswith(":speed"):
            out[lock.terms.name] = np.flatnonzero(np.abs(lock.terms.J).sum(axis=0)).tolist()
    return out


def _locked(limits: JointLimits, robot: wbcf.Robot, joint: int = JOINT) -> bool:
    return any(joint in rows for rows in _rows(limits, robot).values())


def _at(robot: wbcf.Robot, y: float, speed: float) -> None:
    """JOINT at distance y [rad] from its upper limit, moving away from it at ``speed``."""
    q, v = Q0.copy(), np.zeros(robot.nv)
    q[JOINT], v[JOINT] = robot.limits.q_max[JOINT] - y, -speed
    robot.update(q, v)


def test_a_joint_leaving_its_zone_stays_locked_until_the_bands_end() -> None:
    """Along a joint moving out of its zone at 0.5 rad/s (1 mrad a tick): locked inside the
    zone, and in the band past it until margin + hysteresis, with a row that slows it; a
    constraint without hysteresis lets it go at the zone's boundary."""
    robot, limits = _bound()
    plain_robot, plain = wbcf.Robot("tx90"), JointLimits(hysteresis=0.0)
    wbcf.Stack([plain]).bind(plain_robot)
    margin, band = float(limits.margin[JOINT]), float(limits.hysteresis[JOINT])
    assert band == pytest.approx(0.2 * margin)
    speed, seen_band = 0.5, 0
    for k in range(40):
        y = margin - 0.0045 + speed * DT * k  # never on a boundary, to the rounding
        _at(robot, y, speed)
        _at(plain_robot, y, speed)
        assert _locked(limits, robot) == (y < margin + band), (k, y)
        assert _locked(plain, plain_robot) == (y < margin), (k, y)
        assert bool(limits.held[JOINT]) == (y < margin + band)
        if margin <= y < margin + band:
            seen_band += 1
            # the band's row slows the joint (an inequality: it never pushes it on)
            lock = next(k for k in limits.locks(robot, DT).locks if k.terms.name.endswith(":hold"))
            assert lock.release == "reference"
            assert lock.terms.acc_ref[0] * robot.v[JOINT] < 0
    assert seen_band >= 15


def test_a_joint_thrown_out_of_its_zone_is_let_go_at_the_boundary() -> None:
    """Faster out of the zone than the attractor moves a joint (min(k_p/k_d · margin,
    lock_speed) = 1 rad/s by default), the joint is moved away by something else (a task, a
    push): the band does not hold it, so it spends no torque slowing a motion away from the
    limit (measured on the fault campaign's push, seed 0: a hold row at 0.566 s, torques
    saturated, set off a 1.45 × v_max overspeed of joint5 at 1.02 s)."""
    robot, limits = _bound()
    margin = float(limits.margin[JOINT])
    for speed, held_past in ((0.9, True), (1.2, False)):
        robot, limits = _bound()
        y = margin - 0.0045
        while y < margin + 0.005:
            _at(robot, y, speed)
            assert _locked(limits, robot) == (y < margin or held_past), (speed, y)
            y += speed * DT


def _held_in_band(robot: wbcf.Robot, limits: JointLimits) -> float:
    """Walk JOINT out of its zone into the band; the y [rad] it is left at, held."""
    margin = float(limits.margin[JOINT])
    y = margin - 0.003
    for _ in range(8):
        _at(robot, y, 0.5)
        limits.locks(robot, DT)
        y += 0.5 * DT
    _at(robot, y, 0.5)
    assert y > margin and _locked(limits, robot)  # held in the band
    return y


def test_the_band_forgets_a_jump_in_the_state() -> None:
    """A state that jumps (a reset, a replayed state) starts the hysteresis afresh, even
    landing in the band; the same step taken at the joint's speed keeps the lock."""
    robot, limits = _bound()
    y = _held_in_band(robot, limits)
    _at(robot, y + 0.5 * DT, 0.5)  # the next tick, where the speed takes the joint
    assert _locked(limits, robot)
    _at(robot, y + 0.5 * DT + 0.004, 0.5)  # 4 mrad more than the speed explains: a jump
    assert not _locked(limits, robot) and not limits.held.any()
    # at rest, a jump of 1 mrad is one too
    robot2, limits2 = _bound()
    y = _held_in_band(robot2, limits2)
    _at(robot2, y, 0.0)
    assert _locked(limits2, robot2)
    _at(robot2, y + 0.001, 0.0)
    assert not _locked(limits2, robot2)


def test_the_band_resets_on_a_missed_tick_a_rebind_and_not_on_a_second_evaluation() -> None:
    robot, limits = _bound()
    y = _held_in_band(robot, limits)
    first = _rows(limits, robot)
    assert _rows(limits, robot) == first  # evaluated again in the same tick: the same rows
    assert limits.held[JOINT]
    # a tick the constraint did not see (a phase's entry updates the robot before the new
    # controller's first tick): what it held is stale
    _at(robot, y + 0.5 * DT, 0.5)
    _at(robot, y + 1.0 * DT, 0.5)
    assert not _locked(limits, robot) and not limits.held.any()
    # bound again (to a robot, a new stack): nothing held
    y = _held_in_band(robot, limits)
    limits.bind(robot)
    assert not limits.held.any()
    _at(robot, y + 0.5 * DT, 0.5)
    assert not _locked(limits, robot)


def test_a_new_phase_starts_the_band_afresh() -> None:
    """Closed loop: a joint pressed against its zone's boundary is held in the band. The
    phase going on keeps its lock at its next tick; a new phase (the robot updated at its
    entry, then a new stack and controller, as wbcf.graph's runner does) reusing the same
    JointLimits starts with nothing held: its command is a new JointLimits' to the bit."""
    robot, plant, limits, controller, _ = _pressed_run(1.0)
    state = plant.state()
    y = robot.limits.q_max[JOINT] - state.q[JOINT]
    assert limits.margin[JOINT] < y < limits.margin[JOINT] + limits.hysteresis[JOINT]
    assert limits.held[JOINT]
    # the phase going on: its next tick keeps the lock in the band
    going_on = controller.step(state.q, state.v)
    assert any(
        name.startswith("joint_limits:hold") or name.startswith("joint_limits[")
        for name in going_on.status.locks
    ), going_on.status.locks
    assert limits.held[JOINT]
    # a new phase reusing the constraint, then one with a new constraint, at the same state
    robot.update(state.q, state.v)  # the entry's update (GraphRunner._enter)
    reused = wbcf.Controller(robot, _pressing(robot, limits), "nullspace", dt=DT)
    assert not limits.held.any()  # bound to the new stack: nothing held
    command = reused.step(state.q, state.v)
    assert not limits.held.any()
    fresh_limits = JointLimits()
    fresh = wbcf.Controller(robot, _pressing(robot, fresh_limits), "nullspace", dt=DT)
    expected = fresh.step(state.q, state.v)
    assert not fresh_limits.held.any()
    assert command.status.locks == expected.status.locks
    assert np.array_equal(command.tau, expected.tau)
    assert not np.array_equal(command.tau, going_on.tau)  # the band's lock is what differs


def test_a_bad_hysteresis_is_refused_with_its_name() -> None:
    from wbcf.errors import ConfigurationError, NonFiniteError

    with pytest.raises(ConfigurationError, match=r"joint_limits: hysteresis must be ≥ 0"):
        JointLimits(hysteresis=-0.01)
    with pytest.raises(NonFiniteError, match=r"joint_limits: hysteresis: non-finite"):
        JointLimits(hysteresis=float("nan"))
    robot = wbcf.Robot("tx90")
    # margin 0.1 + hysteresis 2.5 reaches past mid-range on joints 2, 3 and 5 (ranges < 5.2)
    match = r"margin \+ hysteresis .* not for \['joint2', 'joint3', 'joint5'\]"
    with pytest.raises(ConfigurationError, match=match):
        wbcf.Stack([JointLimits(hysteresis=2.5)]).bind(robot)
    limits = JointLimits(hysteresis=[0.0, 0.01, 0.02, 0.0, 0.0, 0.0])
    wbcf.Stack([limits]).bind(robot)
    assert limits.hysteresis.tolist() == [0.0, 0.01, 0.02, 0.0, 0.0, 0.0]
