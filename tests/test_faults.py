"""Faults in closed loop, both solvers: bad and missing sensor readings, unreachable targets,
joints driven past their limits, weak torques, a 3 kN push (tests/fault_scenarios.py).

Every run: no exception, no non-finite torque, applied torques within the limits in force,
joint position limits held wherever the torques allow it (a violation is only accepted when
the run reports it with the joints whose torques were at their bounds, or during a push),
and the outcome and every fault in the run's summary.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.fault_scenarios import SCENARIOS, Measured
from wbcf.filters import LowPass

SOLVERS = ["nullspace", "hqp"]
HOLD = 0.05  # the fault monitor's default hold time [s]


def _common(m: Measured) -> None:
    assert m.error == "", m.error
    assert m.ticks > 100
    assert m.nonfinite_tau == 0
    assert m.tau_ratio <= 1.0 + 1e-9, f"applied torque at {m.tau_ratio:.4f} of its limit"
    assert m.unexplained == [], m.unexplained
    json.dumps(m.faults)  # the faults are JSON as written to summary.json


def _run(name: str, solver: str, seed: int = 0) -> Measured:
    m = SCENARIOS[name](solver, seed)
    _common(m)
    return m


@pytest.mark.parametrize("solver", SOLVERS)
def test_nan_and_inf_bursts_are_ridden_through_by_a_task_graph(solver: str) -> None:
    m = _run("sensor_bursts", solver)
    result = m.summary["_result"]
    assert m.outcome == "success", result.reason
    wrench = [f for f in m.faults if f["kind"] == "wrench"]
    state = [f for f in m.faults if f["kind"] == "state"]
    assert len(state) == 2 and all(f["end"] is not None for f in state)
    # a burst can fall before the sensor is read again after a phase change, so at least 5
    assert 5 <= len(wrench) <= 6 and all(f["end"] is not None for f in wrench)
    assert all(f["worst"] < HOLD for f in wrench + state)
    assert "safe stop" not in m.kinds()
    assert m.summary["faults"] == m.faults  # in summary.json
    # the low-pass never took a bad sample: the wrench read stays finite, the press reaches 10 N
    read = np.asarray(result.log.wrench)
    assert np.isfinite(read).all()
    hold = np.asarray(result.phase_index) == 1
    assert abs(abs(read[hold][-1, 2]) - 10.0) < 0.2
    assert m.q_excess == 0.0 and m.v_ratio < 1.0


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_wrist_sensor_that_stops_ends_in_a_safe_stop(solver: str) -> None:
    m = _run("wrench_stop", solver)
    result = m.summary["_result"]
    assert m.outcome == "failure"
    assert result.reason.startswith("safe stop: wrench sensor: no sample"), result.reason
    assert [v.name for v in result.visits][-1] == "safe_stop"
    dropout = next(f for f in m.faults if f["kind"] == "wrench")
    stop = next(f for f in m.faults if f["kind"] == "safe stop")
    assert dropout["end"] is None  # it never came back
    assert 0 < stop["start"] - dropout["start"] <= HOLD + 0.0021
    log = result.log
    assert np.asarray(log.ok)[np.asarray(log.t) >= stop["start"]].sum() == 0
    # a damped hold: the arm comes to rest, without falling
    assert np.max(np.abs(log.v[-1])) < 0.05
    assert np.max(np.abs(np.asarray(log.q[-1]) - np.asarray(log.q[0]))) < 0.2
    assert {"wrench", "safe stop"} <= m.kinds() and m.summary["faults"] == m.faults


@pytest.mark.parametrize("solver", SOLVERS)
def test_nan_joint_readings_are_ridden_through(solver: str) -> None:
    m = _run("state_nan", solver)
    assert m.outcome == "completed"
    state = [f for f in m.faults if f["kind"] == "state"]
    assert len(state) == 3 and all(f["end"] is not None for f in state)
    assert "safe stop" not in m.kinds()
    assert m.log is not None and len(m.log.t) == 1000
    assert m.q_excess == 0.0 and m.v_ratio < 1.0


@pytest.mark.parametrize("solver", SOLVERS)
def test_joint_encoders_that_stop_end_in_a_safe_stop(solver: str) -> None:
    m = _run("state_stop", solver)
    assert m.outcome == "safe stop"
    assert {"state", "safe stop"} <= m.kinds()
    assert m.log is not None and len(m.log.t) < 1000  # the run ended with the stop
    assert m.q_excess == 0.0


def _limits_held(m: Measured) -> None:
    """Both solvers hold the position limits (the stacked QP by its acceleration bounds, the
    null-space solver by its locks, kept when its torques saturate). The stacked QP holds the
    speed limits too; the null-space solver's speed rows hold them as long as its torques do
    not saturate: a speed passed is reported with the joints whose torques were at their
    bounds. (Over 10 seeds, bench/fault_campaign.py: the null-space solver passed a position
    limit in 2 of 10 unreachable-target runs, by 0.0055 rad at most, its torques at their
    bounds and its status saying the locks could not be held; these seeds hold them.)"""
    assert m.q_excess == 0.0, m.faults
    assert not {"position limit"} & m.kinds()
    if m.solver == "hqp":
        assert m.v_ratio <= 1.02, m.faults
        assert not {"velocity limit"} & m.kinds()
        return
    for f in m.faults:
        if f["kind"] == "velocity limit":
            assert f["saturated"], f


@pytest.mark.parametrize("solver", SOLVERS)
def test_unreachable_target_keeps_every_limit(solver: str) -> None:
    m = _run("unreachable", solver)
    assert m.outcome == "completed"
    _limits_held(m)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_joints_driven_past_their_limits_stop_at_them(solver: str, seed: int) -> None:
    """Seed 2 is the stacked QP's hard case: joint 2 reaches its lower limit with gravity
    pulling it on, and the bounds are widened to what the torques can do (before: to a
    "stop" accelerating it past the limit, 0.0023 rad with torques within bounds)."""
    m = _run("past_limit", solver, seed)
    assert m.outcome == "completed"
    _limits_held(m)
    if solver == "hqp":  # the joints settle at their limits: the torques do not ring there
        assert m.log is not None
        step = np.diff(np.asarray(m.log.tau), axis=0)
        ringing = (step[1:] * step[:-1] < 0) & (np.abs(step[1:]) > 50.0)  # N·m
        # before the two-step position bound: 1,046, 1,872 and 2,166 for seeds 0, 1, 2
        assert ringing.sum() <= 10, ringing.sum(axis=0)


@pytest.mark.parametrize("solver", SOLVERS)
def test_torque_limits_at_ten_percent_are_kept_and_limits_held_where_they_can(
    solver: str,
) -> None:
    m = _run("weak_torques", solver)
    assert m.tau_ratio <= 1.0 + 1e-9
    assert m.log is not None
    # 10 % cannot hold the arm against gravity (joint2 needs ~23 % at the start): where a
    # position limit is passed, the run says so, with the saturated joints in the fault and
    # in the status of the ticks it lasts
    for f in m.faults:
        if f["kind"] == "position limit":
            assert f["saturated"], f
            during = [
                ok
                for t, ok in zip(m.log.t, m.log.ok, strict=True)
                if f["start"] + 1e-6 < t < (f["end"] or math.inf) - 1e-6  # times to the µs
            ]
            assert not any(during), f


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_3_kN_push_is_reported_and_the_limits_held_once_it_is_over(solver: str) -> None:
    m = _run("push", solver)
    assert m.outcome == "completed"
    assert m.log is not None
    t = np.asarray(m.log.t)
    q = np.asarray(m.log.q)
    from wbcf.robot import Robot

    limits = Robot("tx90").limits
    after = t > 1.0  # the push ends by 0.45 s
    assert np.all(q[after] <= limits.q_max) and np.all(q[after] >= limits.q_min)
    assert np.all(np.abs(np.asarray(m.log.v)[after]) <= 1.02 * limits.v_max)
    for f in m.faults:
        assert f["kind"] in ("position limit", "velocity limit"), f
        assert f["end"] is not None and f["end"] < 1.0, f


def test_low_pass_holds_a_channel_through_bad_samples() -> None:
    f = LowPass(50.0, 0.002)
    f(np.zeros(6))
    f(np.ones(6))
    before = f.value.copy()  # type: ignore[union-attr]
    bad = np.ones(6)
    bad[[1, 4]] = [np.nan, np.inf]
    out = f(bad)
    assert np.isfinite(out).all()
    assert out[1] == before[1] and out[4] == before[4]  # held
    assert out[0] > before[0]  # the good channels go on
    later = f(np.ones(6))
    assert np.isfinite(later).all() and later[1] > before[1]  # and the held ones recover
