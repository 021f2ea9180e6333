"""The cheaper per-tick paths of the closed loop around the controller (the plant's Python, the
sensing, the fault monitor) give the same results, to the bit, as the forms they replace, over
random and degenerate inputs (NaN, ±inf, zeros of both signs, values at the bounds, overflows)."""

from __future__ import annotations

import math
import re
from typing import Any

import mujoco
import numpy as np
import pytest

import wbcf
from wbcf.checks import SMALL_VECTOR, all_finite, finite_vector
from wbcf.errors import NonFiniteError, ShapeError
from wbcf.faults import POSITION_TOLERANCE, FaultMonitor, _magnitudes_within
from wbcf.loop import Log
from wbcf.sim import MujocoPlant

SPECIALS = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e155, -1e-300]


def _same(a: Any, b: Any) -> bool:
    """Equal to the bit (the sign of a zero and a NaN's payload too), with the same shape."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _vectors(rng: np.random.Generator, count: int, sizes: range) -> list[np.ndarray]:
    """Random float vectors, some with special values in random places, some at extreme scales."""
    out = []
    for i in range(count):
        x = rng.standard_normal(int(rng.choice(sizes))) * 10.0 ** rng.integers(-300, 300)
        if x.size and i % 3:
            for _ in range(int(rng.integers(1, 3))):
                x[rng.integers(x.size)] = SPECIALS[rng.integers(len(SPECIALS))]
        out.append(x)
    return out


# ------------------------------------------------------------------------------- all_finite
def test_all_finite_is_numpys_check(rng: np.random.Generator) -> None:
    cases: list[Any] = _vectors(rng, 4000, range(0, 3 * SMALL_VECTOR))
    cases += [np.array([s] * n) for s in SPECIALS for n in (1, 2, 6, SMALL_VECTOR + 1)]
    cases += [np.array([1e308, 1e308]), np.full(40, 1e200), np.array([1e308] * 3 + [math.nan])]
    cases += [np.zeros(0), np.zeros(7)[::2], np.array([[1.0, math.inf]]), np.eye(3)]
    cases += [np.arange(5), np.array([1.0, math.nan], dtype=np.float32), [1.0, math.inf], 3.0]
    overflowing = 0
    with np.errstate(over="ignore"):
        dots = [x.dot(x) if isinstance(x, np.ndarray) and x.ndim == 1 else 0.0 for x in cases]
    for x, dot in zip(cases, dots, strict=True):
        assert all_finite(x) is bool(np.isfinite(x).all()), x
        if isinstance(x, np.ndarray) and x.ndim == 1 and np.isfinite(x).all():
            overflowing += not math.isfinite(sum(x.tolist())) or not math.isfinite(dot)
    assert overflowing > 10  # the full check decided some finite vectors whose sums overflow


# ------------------------------------------------------------------------------- the plant
def _plant(rng: np.random.Generator, *, tool: str | None = None) -> MujocoPlant:
    """A TX90 plant whose torque motors have random gears and gains and random (or no)
    limits at each stage of MuJoCo's clipping chain (ctrl, actuator force, joint force)."""
    description = wbcf.Description("tx90", tool=tool)
    compile_plant = description.compile_plant

    def compiled() -> mujoco.MjModel:
        m = compile_plant()
        n = m.nu
        m.actuator_gear[:, 0] = rng.choice([1.0, -1.0, 0.1, 3.7, 100.0], n)
        m.actuator_gainprm[:, 0] = rng.choice([1.0, 0.5, 7.3, -2.0], n)
        for limited, ranges in (
            (m.actuator_ctrllimited, m.actuator_ctrlrange),
            (m.actuator_forcelimited, m.actuator_forcerange),
            (m.jnt_actfrclimited[:n], m.jnt_actfrcrange[:n]),
        ):
            limited[:] = rng.random(n) < 0.5
            half = rng.choice([50.0, 300.0, 2000.0], n)
            ranges[:] = np.column_stack([-half, half])
            odd = rng.random(n) < 0.1  # a zero-width range, or one that excludes zero
            ranges[odd] = rng.choice([0.0, -1.0, 1.0]) + np.array([0.0, rng.choice([0.0, 5.0])])
        return m

    description.compile_plant = compiled  # type: ignore[method-assign]
    return MujocoPlant(description)


def _commands(rng: np.random.Generator, plant: MujocoPlant, count: int) -> list[np.ndarray]:
    """Torques in and beyond every stage's range, zeros of both signs, a stage's bound
    exactly (as a torque and as an actuator input)."""
    bounds = np.concatenate([np.concatenate(stage) for stage in plant._clip_chain])
    bounds = bounds[np.isfinite(bounds)]
    out = []
    n = plant.n_joints
    for i in range(count):
        tau = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3)
        if i % 4 == 1:
            tau[rng.integers(n)] = rng.choice([0.0, -0.0, 5e-324, 1e300])
        if i % 4 == 2 and bounds.size:
            j = rng.integers(n)
            tau[j] = rng.choice(bounds) * (plant._ctrl_scale[j] if i % 8 == 2 else 1.0)
        out.append(tau)
    return out


def test_unclipped_torques_in_floats_are_numpys(rng: np.random.Generator) -> None:
    fast = 0
    for _ in range(6):
        plant = _plant(rng)
        for tau in _commands(rng, plant, 1500):
            ctrl = tau / plant._ctrl_scale
            applied = plant._applied_torque(tau, ctrl)
            result = plant._unclipped_in_floats(tau.tolist())
            # what the chain does with each stage: nothing (x strictly within its bounds)?
            (c_lo, c_hi), (f_lo, f_hi), (j_lo, j_hi) = plant._clip_chain
            force, torque = plant._gain * ctrl, plant._gear * plant._gain * ctrl
            inside = (
                np.all((c_lo < ctrl) & (ctrl < c_hi))
                and np.all((f_lo < force) & (force < f_hi))
                and np.all((j_lo < torque) & (torque < j_hi))
            )
            assert (result is not None) == inside, tau
            if result is not None:
                fast += 1
                assert _same(np.array(result[0]), ctrl) and _same(np.array(result[1]), applied)
        for bad in (math.nan, math.inf, -math.inf):
            tau = np.ones(plant.n_joints)
            tau[2] = bad
            assert plant._unclipped_in_floats(tau.tolist()) is None
    assert 1000 < fast < 8000  # both paths taken often


def test_step_is_the_numpy_chains_step(rng: np.random.Generator) -> None:
    """Two plants of the same random actuators, one with the float path switched off: the
    same torques applied, clipped flags, actuator inputs and trajectory, to the bit."""
    seed = int(rng.integers(1 << 30))
    plant = _plant(np.random.default_rng(seed))
    numpy_only = _plant(np.random.default_rng(seed))
    numpy_only._unclipped_in_floats = lambda tau: None  # type: ignore[method-assign]
    q0 = np.array([0.3, 0.5, 0.8, 0.2, -0.4, 0.1])
    clipped = 0
    for k, tau in enumerate(_commands(rng, plant, 600)):
        if k % 100 == 0:
            plant.reset(q0)
            numpy_only.reset(q0)
        tau = np.clip(tau, -300.0, 300.0)  # a command the arm survives for 100 ticks
        a, b = plant.step(tau), numpy_only.step(tau)
        assert _same(a.q, b.q) and _same(a.v, b.v) and a.t == b.t
        assert _same(plant.tau_applied, numpy_only.tau_applied)
        assert _same(plant.tau_clipped, numpy_only.tau_clipped)
        assert _same(plant.data.ctrl, numpy_only.data.ctrl)
        clipped += bool(plant.tau_clipped.any())
    assert 50 < clipped < 550
    with pytest.raises(NonFiniteError, match="tau must be finite"):
        plant.step(np.array([0.0, math.nan, 0.0, 0.0, 0.0, 0.0]))


def _tool_weight_as_before(plant: MujocoPlant) -> list[float]:
    """The comprehension :meth:`MujocoPlant._tool_weight` replaced."""
    xmat, site_position, com = plant._sensor_rows
    R = xmat.tolist()
    p, c = site_position.tolist(), com.tolist()
    mass = float(plant.model.body_subtreemass[plant._sensor_body])
    weight = [mass * g for g in plant.model.opt.gravity.tolist()]
    a = [c[0] - p[0], c[1] - p[1], c[2] - p[2]]
    torque = [
        a[1] * weight[2] - a[2] * weight[1],
        a[2] * weight[0] - a[0] * weight[2],
        a[0] * weight[1] - a[1] * weight[0],
    ]
    return [
        R[i] * x[0] + R[3 + i] * x[1] + R[6 + i] * x[2] for x in (weight, torque) for i in range(3)
    ]


def test_tool_weight_is_the_comprehensions(rng: np.random.Generator) -> None:
    plant = MujocoPlant(wbcf.Description("tx90", tool="peg"))
    gravities = [[0.0, 0.0, -9.81], [0.0, 0.0, 0.0], [-0.0, 0.0, -0.0], [math.nan, 0.0, 1.0]]
    gravities += [[math.inf, -math.inf, 1e308], rng.standard_normal(3).tolist()]
    for i in range(300):
        plant.reset(rng.uniform(-2.0, 2.0, 6))
        plant.model.opt.gravity[:] = gravities[i % len(gravities)]
        plant.kinematics()
        assert _same(plant._tool_weight(), _tool_weight_as_before(plant))


# ------------------------------------------------------------------------------- the monitor
def _monitor() -> FaultMonitor:
    robot = wbcf.Robot("tx90")
    return FaultMonitor(robot, 0.002)


def test_within_limits_implies_numpys_verdict(rng: np.random.Generator) -> None:
    """Whenever the float check says no joint is past a limit, the arrays say so too; and a
    monitor on the float path records the same faults as one on the arrays alone."""
    fast, plain = _monitor(), _monitor()
    plain._within_limits = lambda q, v: False  # type: ignore[method-assign]
    limits = fast.robot.limits
    q_mid, q_half = (limits.q_max + limits.q_min) / 2, (limits.q_max - limits.q_min) / 2
    applied, clipped = np.zeros(6), np.zeros(6, dtype=bool)
    inside = 0
    for i in range(6000):
        scale = rng.choice([0.5, 0.999, 1.0, 1.002])
        q = q_mid + q_half * scale * rng.uniform(-1.0, 1.0, 6)
        v = limits.v_max * scale * rng.uniform(-1.03, 1.03, 6)
        if i % 5 == 0:
            j = rng.integers(6)
            (q if i % 2 else v)[j] = SPECIALS[rng.integers(len(SPECIALS))]
        if i % 7 == 0:  # exactly at a limit plus its tolerance
            q[rng.integers(6)] = limits.q_max[0] + POSITION_TOLERANCE
        over_q = np.maximum(q - limits.q_max, limits.q_min - q)
        over_v = np.abs(v) - limits.v_max
        if fast._within_limits(q, v):
            inside += 1
            assert not (over_q > POSITION_TOLERANCE).any()
            assert not (over_v > fast._v_tolerance).any()
        t = 0.002 * i
        fast.observe(t, q, v, applied, clipped)
        plain.observe(t, q, v, applied, clipped)
        assert len(fast.events) == len(plain.events)
        assert list(fast._limit_events) == list(plain._limit_events)
    assert fast.faults == plain.faults
    assert 1000 < inside < 5500 and len(fast.events) > 100


def test_within_bounds_is_numpys(rng: np.random.Generator) -> None:
    from wbcf.solvers.command import Command, SolveStatus

    monitor = _monitor()
    taus, bounds = _vectors(rng, 3000, range(6, 7)), _vectors(rng, 3000, range(6, 7))
    for tau, bound in zip(taus, bounds, strict=True):
        bound = np.abs(bound) if rng.random() < 0.8 else bound
        monitor._bound = bound
        command = Command(tau, np.zeros(6), SolveStatus(ok=True, fallback=0, message="ok"))
        kept = monitor._within_bounds(command) is command
        assert kept == bool((np.abs(tau) <= bound).all())
    for values, bounds in [  # other shapes: numpy's broadcasting decides, as before
        (np.array([1.0, -2.0]), np.array(2.0)),
        (np.array([[1.0, -3.0], [0.0, 1.0]]), np.array([1.0, 3.0])),
        (np.array(-1.0), np.array([1.0, 0.5])),
        (np.zeros(0), np.zeros(0)),
    ]:
        assert _magnitudes_within(values, bounds) == bool((np.abs(values) <= bounds).all())


def test_finite_vector_is_the_full_check(rng: np.random.Generator) -> None:
    for x in _vectors(rng, 3000, range(1, 3 * SMALL_VECTOR)):
        if np.isfinite(x).all():
            assert finite_vector("x", x, x.size) is x  # the vector itself, unchanged
        else:
            bad = np.flatnonzero(~np.isfinite(x)).tolist()
            with pytest.raises(
                NonFiniteError, match=re.escape(f"x: non-finite values at indices {bad}")
            ):
                finite_vector("x", x, x.size)
    with pytest.raises(ShapeError, match=r"expected shape \(7,\), got shape \(6,\)"):
        finite_vector("x", np.zeros(6), 7)


# ------------------------------------------------------------------------------- the log
class _LogAsBefore(Log):
    """The log's append of the errors, which the cheaper one replaces."""

    def append(self, t: float, q: Any, v: Any, command: Any, applied: Any, wrench: Any) -> None:
        self.t.append(t)
        tick = len(self.t) - 1
        for name, value in command.errors.items():
            values = self.errors.setdefault(name, [])
            values.extend([math.nan] * (tick - len(values)))
            values.append(value)
        for values in self.errors.values():
            if len(values) == tick:
                values.append(math.nan)


def test_log_errors_are_as_before(rng: np.random.Generator) -> None:
    """Tasks that come and go (phases), a first tick with no task, NaN errors: the same lists."""
    from wbcf.solvers.command import Command, SolveStatus

    log, before = Log(joint_names=["j"]), _LogAsBefore(joint_names=["j"])
    names = ["pose", "posture", "force", "plane", "gaze"]
    zero, status = np.zeros(1), SolveStatus(ok=True, fallback=0, message="ok")
    for tick in range(2000):
        present = [n for n in names if rng.random() < 0.5] if tick else []
        errors = {n: float(rng.choice([rng.random(), math.nan, 0.0])) for n in present}
        command = Command(zero, zero, status, errors=errors)
        log.append(0.002 * tick, zero, zero, command, zero, None)
        before.append(0.002 * tick, zero, zero, command, zero, None)
        assert list(log.errors) == list(before.errors)
        for name in log.errors:
            assert len(log.errors[name]) == tick + 1
            assert _same(np.array(log.errors[name]), np.array(before.errors[name]))
