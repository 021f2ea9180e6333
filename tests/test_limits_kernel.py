"""The compiled joint-limit tests (wbcf/_limits.pyx) against their numpy specification.

``JointLimits._acceleration_bounds`` and ``_any_near_or_fast`` run the kernel where it is
built; ``_acceleration_bounds_numpy`` and ``_any_near_or_fast_numpy`` are the forms it follows
(and runs in a source tree without it). Both must give the same numbers to the bit (the sign
of a zero included; NaN in the same places, whichever NaN: see :func:`bits`) over random
states inside, on and past the limits, at zero, signed-zero and huge speeds, with NaN and
±inf in q, v, h and M's diagonal, with and without a TorqueLimits in the stack (the rare
path, bounds the torques cannot meet, called alike), joints without position or speed
limits, and before the robot has a state.
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import numpy as np
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.constraints import joint_limits as module
from wbcf.constraints.constraint import lock_zone
from wbcf.stack import Stack

Array = np.ndarray

#: Values a state's entries take besides ordinary ones.
NONFINITE = (np.nan, -np.nan, np.inf, -np.inf)


def bits(x: Any) -> Any:
    """What two results must share to be the same: the bytes of an array (the sign of a zero
    too) with its NaNs in the same places, None, or a bool.

    Not the NaN's own bits: where both operands of an addition or a product are NaN, IEEE 754
    leaves which one the result is (x86 gives the first operand's, and a C compiler may swap
    the operands of a commutative operation: q + v Δt with q = −NaN, v = +NaN gave +NaN in
    the kernel and −NaN in NumPy)."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind == "f":
            x = np.where(np.isnan(x), np.nan, x)  # one NaN
        return (x.shape, x.dtype.str, x.tobytes())
    return x


def test_the_kernel_is_built() -> None:
    """The installed package has the compiled kernel (pip install builds it): without it
    JointLimits runs the numpy forms, ~15x slower, and the tests below would compare them to
    themselves."""
    assert module._limits is not None, "kernel not built: wbcf._limits is missing (pip install)"
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits]).bind(robot)
    assert limits._pack is not None


def test_the_kernel_reads_the_modules_constants() -> None:
    """The kernel's braking share and floor are JointLimits', and its pack has the rows it
    names, in its order."""
    kernel = module._limits
    assert kernel is not None, "kernel not built"
    assert kernel.BRAKE_SHARE == module.BRAKE_SHARE
    assert kernel.A_FLOOR == module.A_FLOOR
    robot = wbcf.Robot("iiwa14")
    limits, torques = JointLimits(buffer=0.01), TorqueLimits(scale=0.5)
    Stack([limits, torques]).bind(robot)
    assert limits._pack is not None
    assert limits._pack.shape == (len(kernel.PACK_ROWS), robot.nv)
    q_min, q_max = robot.limits.q_min, robot.limits.q_max
    want = {
        "q_max": q_max,
        "q_min": q_min,
        "q_max_in": q_max - 0.01,
        "q_min_in": q_min + 0.01,
        "v_max": robot.limits.v_max,
        "a_max": limits.a_max,
        "tau_limit": np.minimum(robot.limits.tau_max, torques.tau_max),  # the stack's
        "mid": (q_max + q_min) / 2,
        "margin": limits.margin,
        "watch": module.SPEED_WATCH * (0.9 * robot.limits.v_max),
    }
    assert set(want) == set(kernel.PACK_ROWS)
    for row, name in zip(limits._pack, kernel.PACK_ROWS, strict=True):
        assert bits(row) == bits(np.asarray(want[name], dtype=np.float64)), name


def test_the_calls_go_to_the_kernel(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the kernel built, the per-tick methods do not run the numpy forms."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits, TorqueLimits()]).bind(robot)

    def numpy_form(*args: object) -> None:
        raise AssertionError("the numpy form ran")

    monkeypatch.setattr(limits, "_acceleration_bounds_numpy", numpy_form)
    monkeypatch.setattr(limits, "_any_near_or_fast_numpy", numpy_form)
    lower, upper, _ = limits._acceleration_bounds(robot.q, robot.v, 0.002)
    assert np.all(lower <= upper)
    assert limits._any_near_or_fast(robot.q, robot.v) in (True, False)


CONFIGURATIONS = ("tx90", "tx90+torques", "iiwa14", "iiwa14+torques", "unlimited")


def configuration(name: str) -> tuple[wbcf.Robot, JointLimits]:
    """Bound JointLimits: two robots, with and without a TorqueLimits (weak torques: the rare
    path), and one with a joint without position limits and one without a speed limit."""
    if name != "unlimited":
        robot = wbcf.Robot(name.split("+")[0])
        limits = JointLimits()
        Stack([limits, TorqueLimits(scale=0.2)] if "+" in name else [limits]).bind(robot)
        return robot, limits
    robot = wbcf.Robot("iiwa14")
    n = robot.nv
    q_min, q_max = robot.limits.q_min.copy(), robot.limits.q_max.copy()
    q_min[0], q_max[0] = -np.inf, np.inf
    v_max = robot.limits.v_max.copy()
    v_max[2] = np.inf
    limits = JointLimits(q_min=q_min, q_max=q_max, v_max=v_max, a_max=np.full(n, 50.0))
    with np.errstate(invalid="ignore"):  # bind's mid-range of joint 0: inf + -inf, then 0
        Stack([limits, TorqueLimits(scale=0.5)]).bind(robot)
    return robot, limits


def position(limits: JointLimits, i: int, rng: np.random.Generator) -> float:
    """Joint i's position: inside, on one of the limits' landmarks (or a hair beside it),
    past a limit, or not finite."""
    lo, hi = float(limits.q_min[i]), float(limits.q_max[i])
    lo_, hi_ = (lo, hi) if np.isfinite(hi - lo) else (-4.0, 4.0)
    kind = rng.integers(6)
    if kind == 0:
        return float(rng.uniform(lo_, hi_))
    if kind == 1:  # near a limit
        edge = hi_ if rng.random() < 0.5 else lo_
        return edge + float(rng.normal(scale=0.2))
    if kind == 2:  # on a landmark, or the next double
        marks = [lo, hi, limits._q_min_in[i], limits._q_max_in[i], limits._zone_lo[i]]
        marks += [limits._zone_hi[i], limits._mid[i], limits.q_min[i] + limits._release[i]]
        mark = float(rng.choice(np.array(marks)))
        return (
            float(np.nextafter(mark, rng.choice([-np.inf, np.inf]))) if rng.random() < 0.5 else mark
        )
    if kind == 3:  # far past
        return (hi_ if rng.random() < 0.5 else lo_) + float(
            rng.choice([-1, 1]) * 10 ** rng.uniform(-3, 3)
        )
    if kind == 4:
        return float(rng.choice(NONFINITE)) if rng.random() < 0.3 else float(limits._mid[i])
    return float(rng.uniform(lo_, hi_))


def speed(limits: JointLimits, i: int, rng: np.random.Generator) -> float:
    """Joint i's speed: zero (of either sign), ordinary, about the watch and the limit, huge,
    or not finite."""
    kind = rng.integers(7)
    if kind == 0:
        return float(rng.choice([0.0, -0.0]))
    if kind == 1:
        return float(rng.normal(scale=0.3))
    if kind == 2:  # about the speed watch, or the speed limit
        mark = float(rng.choice([limits._watch[i], limits.v_max[i], limits._fast[i]]))
        return float(rng.choice([-1, 1])) * mark * (1 + float(rng.choice([0.0, 1e-12, -0.01])))
    if kind == 3:
        return float(rng.choice([-1, 1]) * 10 ** rng.uniform(1, 300))
    if kind == 4:
        return float(rng.choice(NONFINITE)) if rng.random() < 0.3 else 0.0
    return float(rng.normal(scale=2.0))


def state(
    robot: wbcf.Robot, limits: JointLimits, rng: np.random.Generator
) -> tuple[Array, Array, float]:
    """A state (q, v) and a period; the robot's M and h those of another state, some of
    their entries made huge, zero, negative or not finite; sometimes no robot state."""
    n = robot.nv
    lo = np.where(np.isfinite(limits.q_min), limits.q_min, -np.pi)
    hi = np.where(np.isfinite(limits.q_max), limits.q_max, np.pi)
    # each joint's entries extreme with this probability, else those of an arm at work
    wild = float(rng.choice([0.0, 0.1, 0.3, 1.0]))
    q = rng.uniform(lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo))
    v = rng.normal(scale=0.1, size=n)
    for i in range(n):
        if rng.random() < wild:
            q[i] = position(limits, i, rng)
        if rng.random() < wild:
            v[i] = speed(limits, i, rng)
    robot.update(rng.uniform(lo, hi), rng.normal(scale=1.0, size=n))
    M, h = robot.M.copy(), robot.h.copy()
    for i in range(n):
        if rng.random() < 0.5 * wild:
            h[i] = float(rng.choice([*NONFINITE, 1e6, -1e6, 0.0, -0.0, 1e300]))
        if rng.random() < 0.3 * wild:
            M[i, i] = float(rng.choice([*NONFINITE, 0.0, -1.0, 1e-12, 1e300]))
    robot.M, robot.h = M, h
    limits._robot = robot if rng.random() < 0.9 else None  # None: no state, a_max
    dt = float(rng.choice([0.002, 0.002, 0.001, 0.01, 1.0, 1e-9]))
    return q, v, dt


def outcome(f: Any, *args: Any) -> Any:
    """f's result as bits, or the type of what it raised."""
    try:
        result = f(*args)
    except Exception as error:
        return type(error)
    return tuple(bits(x) for x in result) if isinstance(result, tuple) else bits(result)


class Reachable:
    """A stand-in for ``JointLimits._reachable`` (a proxsuite QP, slow on the extreme
    numbers here: it is the same Python after either form) that records the bounds it is
    given and returns a stop derived from them: below the lower bound, or None."""

    def __init__(self) -> None:
        self.calls: list[Any] = []

    def __call__(self, lower: Array, upper: Array) -> Array | None:
        self.calls.append((bits(lower), bits(upper)))
        if len(self.calls) % 3 == 0:
            return None
        return np.where(np.isfinite(lower), lower, 0.0) - 1.0


@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_the_kernel_gives_the_numpy_forms_numbers_to_the_bit(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Over random, extreme and non-finite states: the same bounds, the same call of the rare
    path with the same bounds (torque-linked), the same widened joints, the same answer
    "near or fast" (the numpy forms' and the arrays' lock_zone test)."""
    robot, limits = configuration(name)
    rng = np.random.default_rng(CONFIGURATIONS.index(name))
    seen = {"nan": 0, "inf": 0, "rare": 0, "near": 0, "far": 0, "no state": 0}
    with np.errstate(all="ignore"):
        for trial in range(1500):
            q, v, dt = state(robot, limits, rng)
            tick = robot.tick
            if trial % 50 == 0:
                robot.tick = 0  # tick 0: the state not read
            results, calls = [], []
            for form in (limits._acceleration_bounds, limits._acceleration_bounds_numpy):
                spy = Reachable()
                monkeypatch.setattr(limits, "_reachable", spy)
                results.append(outcome(form, q, v, dt))
                calls.append(spy.calls)
            assert results[0] == results[1], (name, trial, q, v, dt)
            assert calls[0] == calls[1], (name, trial, q, v, dt)
            near = limits._any_near_or_fast(q, v)
            assert near == limits._any_near_or_fast_numpy(q, v), (name, trial, q, v)
            upper = q - limits._mid > 0
            y = np.where(upper, limits.q_max - q, q - limits.q_min)
            yd = np.where(upper, -1.0, 1.0) * v
            a_brake = limits._braking_toward(upper)
            arrays = lock_zone(y, np.minimum(yd, 0.0), limits.margin, a_brake)
            assert near == bool(arrays.any() or (np.abs(v) > limits._watch).any()), (q, v)
            seen["no state"] += limits._robot is None or robot.tick == 0
            robot.tick = tick
            seen["near" if near else "far"] += 1
            seen["rare"] += bool(calls[0])
            if isinstance(results[0], tuple):  # not an error: the bits of lower, upper
                both = np.frombuffer(results[0][0][2] + results[0][1][2], dtype=np.float64)
                seen["nan"] += bool(np.isnan(both).any())
                seen["inf"] += bool(np.isinf(both).any())
    assert min(seen[k] for k in ("nan", "inf", "near", "far", "no state")) > 20, seen
    if limits._torque_linked:
        assert seen["rare"] > 20, seen  # the rare path ran, from the kernel's flag


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14", "exact"])
def test_landmarks_and_signed_zeros(robot_name: str) -> None:
    """Every joint on one landmark of its limits (the limit, the buffered limit, the zone's
    boundary, mid-range, or the next double beside them) at a speed of +0, −0 or ±the
    smallest double: where the bounds are ±0, the same zero (NumPy's maximum and minimum of
    equal operands give the second one). "exact": limits ±1, margin 1/16, a_max 8 and
    v_max 4, all binary fractions, so that a joint is exactly on its zone's boundary
    (y = margin) or exactly on its braking distance's (y − ẏ²/(2 a_max) = margin at
    q = ∓7/8, q̇ = ∓1): the comparisons' equal case."""
    robot = wbcf.Robot("iiwa14" if robot_name == "exact" else robot_name)
    n = robot.nv
    if robot_name == "exact":
        limits = JointLimits(q_min=-1.0, q_max=1.0, margin=0.0625, a_max=8.0, v_max=4.0)
    else:
        limits = JointLimits()
    Stack([limits]).bind(robot)
    marks = [limits.q_min, limits._q_min_in, limits._zone_lo, limits._mid]
    marks += [limits._zone_hi, limits._q_max_in, limits.q_max]
    marks += [np.full(n, -0.875), np.full(n, 0.875)]
    marks += [np.nextafter(m, side) for m in marks[:] for side in (-np.inf, np.inf)]
    speeds = (0.0, -0.0, 5e-324, -5e-324, 1.0, -1.0)
    negative_zero = ties = 0
    for state_of in (True, False):
        limits._robot = robot if state_of else None
        for q in marks:
            y = np.minimum(q - limits.q_min, limits.q_max - q)
            for s in speeds:
                v = np.full(robot.nv, s)
                stop = y - v * v / (2.0 * limits.a_max)  # where the joint approaches
                ties += int(np.count_nonzero((y == limits.margin) | (stop == limits.margin)))
                for dt in (0.002, 1.0):
                    got = outcome(limits._acceleration_bounds, q, v, dt)
                    assert got == outcome(limits._acceleration_bounds_numpy, q, v, dt), (q, s)
                    lower, upper, _ = limits._acceleration_bounds(q, v, dt)
                    both = np.concatenate([lower, upper])
                    negative_zero += int(((both == 0) & np.signbit(both)).sum())
                assert limits._any_near_or_fast(q, v) == limits._any_near_or_fast_numpy(q, v)
    assert negative_zero > 0  # a −0 among the bounds: the zeros' signs were compared
    if robot_name == "exact":
        assert ties > 0


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_ordinary_states_and_the_rare_path(robot_name: str) -> None:
    """States of a running arm (inside the limits, moderate speeds; and past them, fast, with
    weak torques: the real rare path, the torques' QP), the robot's own M and h at them:
    the same bounds, widened joints and answer, to the bit."""
    robot = wbcf.Robot(robot_name)
    limits = JointLimits()
    Stack([limits, TorqueLimits(scale=0.2)]).bind(robot)
    rng = np.random.default_rng(7)
    lo, hi = limits.q_min, limits.q_max
    widened = 0
    for trial in range(400):
        if trial % 2:
            q = rng.uniform(lo, hi)
            v = rng.normal(scale=rng.choice([0.05, 0.5]), size=robot.nv)
        else:  # near or past a limit, heading out
            side = rng.random(robot.nv) < 0.5
            q = np.where(side, hi, lo) + rng.normal(scale=0.05, size=robot.nv)
            v = np.where(side, 1.0, -1.0) * rng.uniform(0.0, 2.0, robot.nv)
        robot.update(q, v)
        for dt in (0.002, 0.001):
            got = outcome(limits._acceleration_bounds, q, v, dt)
            assert got == outcome(limits._acceleration_bounds_numpy, q, v, dt), (q, v, dt)
            widened += got[2] is not None
        assert limits._any_near_or_fast(q, v) == limits._any_near_or_fast_numpy(q, v)
    assert widened > 20  # the torques' QP widened bounds


def test_inputs_the_kernel_does_not_take_run_the_numpy_form() -> None:
    """Lists, float32 and integer vectors, and vectors of the wrong length: the numpy form's
    result or error."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits, TorqueLimits()]).bind(robot)
    n = robot.nv
    q, v = robot.q.copy(), np.full(n, 0.1)
    for qq, vv in (
        (q.tolist(), v.tolist()),
        (q.astype(np.float32), v),
        (np.zeros(n, dtype=int), v),
        (q[::-1], v[::-1]),  # strided: taken by the kernel
    ):
        assert outcome(limits._acceleration_bounds, qq, vv, 0.002) == outcome(
            limits._acceleration_bounds_numpy, qq, vv, 0.002
        )
        assert outcome(limits._any_near_or_fast, qq, vv) == outcome(
            limits._any_near_or_fast_numpy, qq, vv
        )
    with pytest.raises(ValueError, match="broadcast"):
        limits._acceleration_bounds(np.zeros(n + 1), v, 0.002)
    with pytest.raises(ZeroDivisionError):
        limits._acceleration_bounds(q, v, 0.0)
    with pytest.raises(ZeroDivisionError):
        limits._acceleration_bounds_numpy(q, v, 0.0)


def test_without_the_kernel_the_numpy_forms_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """JointLimits bound while the compiled module is absent has no pack and runs the numpy
    forms: the same numbers as one bound with it."""
    robot = wbcf.Robot("iiwa14")
    built = JointLimits()
    Stack([built, TorqueLimits()]).bind(robot)
    assert built._pack is not None, "kernel not built"
    with monkeypatch.context() as patch:
        patch.setattr(module, "_limits", None)
        plain = JointLimits()
        Stack([plain, TorqueLimits()]).bind(robot)
    assert plain._pack is None
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.uniform(plain.q_min - 0.1, plain.q_max + 0.1)
        v = rng.normal(scale=1.0, size=robot.nv)
        robot.update(q, v)
        got = outcome(plain._acceleration_bounds, q, v, 0.002), plain._any_near_or_fast(q, v)
        want = outcome(built._acceleration_bounds, q, v, 0.002), built._any_near_or_fast(q, v)
        assert got == want


def test_a_tree_without_the_module_runs() -> None:
    """Python started with wbcf._limits unimportable (a source tree not built): the
    constraint imports, binds and gives its bounds and locks."""
    code = (
        "import sys; sys.modules['wbcf._limits'] = None\n"
        "import numpy as np, wbcf\n"
        "from wbcf.constraints import joint_limits, JointLimits, TorqueLimits\n"
        "from wbcf.stack import Stack\n"
        "assert joint_limits._limits is None\n"
        "robot = wbcf.Robot('tx90'); limits = JointLimits()\n"
        "Stack([limits]).bind(robot)\n"
        "assert limits._pack is None\n"
        "robot.update(robot.limits.q_max, np.full(robot.nv, 0.5))  # on the limits, going out\n"
        "lower, upper = limits.acceleration_bounds(robot.q, robot.v, 0.002)\n"
        "assert (upper < 0).all() and (lower <= upper).all(), (lower, upper)\n"
        "assert limits.locks(robot, 0.002).locks\n"
        "print('ran')\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0 and done.stdout.strip() == "ran", done.stderr


def test_nothing_locked_is_one_empty_container() -> None:
    """locks() far from the limits: no lock, under the constraint's (current) name; near a
    limit: the lock's rows."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits]).bind(robot)
    lo, hi = limits.q_min, limits.q_max
    robot.update((lo + hi) / 2, np.zeros(robot.nv))
    first = limits.locks(robot, 0.002)
    assert first.locks == () and first.name == limits.name and first.unmet == ""
    robot.update((lo + hi) / 2 + 0.01, np.full(robot.nv, 0.01))
    assert limits.locks(robot, 0.002) is first
    limits.name = "renamed"
    assert limits.locks(robot, 0.002).name == "renamed"
    q = (lo + hi) / 2
    q[1] = hi[1] - 0.5 * limits.margin[1]  # inside the zone
    robot.update(q, np.zeros(robot.nv))
    (lock,) = limits.locks(robot, 0.002).locks
    assert lock.terms.J.shape == (1, robot.nv) and lock.terms.J[0, 1] == 1.0


def test_a_pack_without_the_module_runs_the_numpy_forms(monkeypatch: pytest.MonkeyPatch) -> None:
    """A constraint bound with the kernel, then the module gone (None, as where a bound
    object would arrive in a process without it): the numpy forms run, not an error."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    Stack([limits, TorqueLimits()]).bind(robot)
    q = (limits.q_min + limits.q_max) / 2 + 0.3
    v = np.full(robot.nv, 0.4)
    robot.update(q, v)
    want = outcome(limits._acceleration_bounds, q, v, 0.002)
    near = limits._any_near_or_fast(q, v)
    monkeypatch.setattr(module, "_limits", None)
    assert limits._pack is not None
    assert outcome(limits._acceleration_bounds, q, v, 0.002) == want
    assert limits._any_near_or_fast(q, v) == near
