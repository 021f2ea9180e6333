"""The cheaper per-tick paths of the task graph's hooks and the applications' recorders give
the same numbers, to the bit, as the plain forms they replace (bench/bench_hooks_speed.py
measures them)."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
import pytest

import wbcf
from wbcf.apps.peg_in_hole import contact_force_z, contact_readings
from wbcf.apps.welding import _SafetyBounds
from wbcf.graph.gripper import Grasped, GripperReading
from wbcf.graph.model import ActivePath, Context, DropBelow, ForceAbove, ForceBelow
from wbcf.graph.paths import LinePath, RectanglePath, SpiralPath, sample_floats
from wbcf.tasks import PoseTask

from .helpers import random_state


def _same(a: Any, b: Any) -> bool:
    """Equal to the bit (the sign of a zero too), with the same shape and type."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


# ------------------------------------------------------------------- the applied force
def test_applied_force_is_the_rotated_wrench_once_per_update(rng: np.random.Generator) -> None:
    robot = wbcf.Robot("tx90", tool="peg")
    ctx = Context(robot=robot)
    sensor = robot.frame_id(robot.sensor_frame)
    for _ in range(300):
        q, v = random_state(robot, rng)
        wrench = rng.standard_normal(6) * 10.0 ** rng.uniform(-3, 2)
        robot.update(q, v, wrench)
        force = ctx.applied_force()
        assert _same(force, -(robot.rotation(sensor) @ wrench[:3]))  # the plain form
        assert ctx.applied_force() is force  # the same update: the same value, not redone
        assert not force.flags.writeable
        below, above = ForceBelow(-force[2], "-z"), ForceAbove(-force[2], "-z")
        assert not below.holds(ctx) and not above.holds(ctx)  # at the value: neither
        assert ForceAbove(float(force @ [1.0, 0, 0]) - 1e-9, "x").holds(ctx)
    robot.update(q, v, wrench)  # the same numbers, a new update: worked out again, equal
    again = ctx.applied_force()
    assert again is not force and _same(again, force)
    robot.wrench = wrench.copy()  # a new reading without an update: not the old one's
    assert ctx.applied_force() is not again
    robot.update(q, v)  # no sensor reading: zero
    assert _same(ctx.applied_force(), np.zeros(3))
    other = wbcf.Robot("tx90", tool="peg")  # another robot in the context
    other.update(q, v, 2 * wrench)
    ctx.robot = other
    assert _same(ctx.applied_force(), -(other.rotation(sensor) @ (2 * wrench[:3])))


def test_drop_below_reads_the_frames_height(rng: np.random.Generator) -> None:
    robot = wbcf.Robot("tx90", tool="peg")
    ctx = Context(robot=robot)
    for _ in range(200):
        robot.update(*random_state(robot, rng))
        z = float(robot.position("tool/tip")[2])
        for reference, depth in ((z + 0.01, 0.01), (z + 0.02, 0.01), (z, 0.0), (z + 1.0, 0.5)):
            condition = DropBelow("tool/tip", reference, depth)
            assert condition.holds(ctx) == (z < reference - depth)


# ------------------------------------------------------------------------------ the paths
def _old_sample(path: Any, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The numpy forms the float ones replace (LinePath's and RectanglePath's end)."""
    if isinstance(path, LinePath):
        s = min(path.speed * t, path.length)
        d = path._d
        return d * s, d * (path.speed if s < path.length else 0.0), np.zeros(3)
    zero = np.zeros(3)
    return zero, zero, zero


class _Oscillation:
    """A path of another kind: only ``sample`` and ``done`` (the Python API accepts it)."""

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 3.0
        return (
            np.array([0.01 * math.sin(w * t), 0.0, -0.0]),
            np.array([0.01 * w * math.cos(w * t), 0.0, 0.0]),
            np.array([-0.01 * w * w * math.sin(w * t), 0.0, 0.0]),
        )

    def done(self, t: float) -> bool:
        return t > 1.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: SpiralPath(0.0005, 0.02, 0.005),
        lambda: RectanglePath(np.array([0.2, 0.1]), 0.05, corner_radius=0.02, ramp=0.3),
        lambda: LinePath(np.array([1.0, -2.0, 0.5]), 0.1, 0.05),
        _Oscillation,
    ],
)
def test_a_driven_target_is_the_paths_sample(make: Any) -> None:
    """drive sets the target and its motion from the floats as the arrays of ``sample`` did
    (``np.concatenate`` with zeros), for each kind of path, and ``sample`` is its floats."""
    start = wbcf.Robot("tx90").transform("flange").copy()
    paths, reference = make(), make()  # one driven, one sampled the old way (state: spiral)
    task = PoseTask("flange", start)
    active = ActivePath(task, paths, start.copy(), ("p", "flange"))
    fastest = 0.0
    for t in np.arange(0.0, 6.0, 0.002):
        active.drive(float(t))
        offset, velocity, acceleration = reference.sample(float(t))
        if isinstance(reference, LinePath) or (
            isinstance(reference, RectanglePath) and t >= reference.duration
        ):
            old = _old_sample(reference, float(t))
            assert all(
                _same(a, b) for a, b in zip((offset, velocity, acceleration), old, strict=True)
            )
        zero = np.zeros(3)
        assert _same(task.target.translation, start.translation + offset)
        assert _same(task.target.rotation, start.rotation)
        assert _same(task.target_velocity, np.concatenate((velocity, zero)))
        assert _same(task.target_acceleration, np.concatenate((acceleration, zero)))
        fastest = max(fastest, float(np.linalg.norm(velocity)))
    assert fastest > 0.01  # the target moved
    floats = sample_floats(make(), 0.5)
    assert all(type(x) is float for part in floats for x in part) and len(floats[0]) == 3


def test_a_spirals_point_is_its_floats() -> None:
    spiral = SpiralPath(0.0005, 0.02, 0.005)
    for t in np.arange(0.0, 3.0, 0.01):
        arrays = spiral.sample(float(t))
        floats = spiral.point_floats()
        assert all(_same(a, np.array(f)) for a, f in zip(arrays, floats, strict=True))
        assert all(_same(a, b) for a, b in zip(arrays, spiral.point(), strict=True))


# ----------------------------------------------------------------------------- contacts
_BOXES = """
<mujoco>
  <option timestep="0.002" cone="elliptic"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="box" pos="0 0 0.11">
      <freejoint/>
      <geom type="box" size="0.1 0.1 0.1" mass="2"/>
    </body>
    <body name="tilted" pos="0.5 0 0.2" euler="15 20 0">
      <freejoint/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" margin="0.03" gap="0.03"/>
      <site name="corner" pos="0.05 0.05 0.05" euler="10 0 30"/>
    </body>
  </worldbody>
</mujoco>
"""


def _old_force_z(data: Any) -> float:
    n = data.ncon
    if not n:
        return 0.0
    contact = data.contact
    address = contact.efc_address[:n]
    normal_z = np.abs(contact.frame[:n, 2])
    valid = address >= 0
    return float(data.efc_force[address[valid]] @ normal_z[valid])


def test_contact_readings_are_the_masked_forms() -> None:
    """The contact force with every contact active (no selection) and with inactive ones
    (within the margin, beyond the gap: no constraint rows), and the penetration, as the
    plain forms, on MuJoCo's contacts of two falling boxes."""
    model = mujoco.MjModel.from_xml_string(_BOXES)
    data = mujoco.MjData(model)
    seen = {"none": 0, "all active": 0, "some inactive": 0}
    for _ in range(1000):
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        n = data.ncon
        contact = data.contact  # its fields have ncon entries: read whole
        assert contact.dist.shape == contact.efc_address.shape == (n,)
        assert contact.frame.shape == (n, 9)
        if n:
            seen["all active" if data.contact.efc_address[:n].min() >= 0 else "some inactive"] += 1
        else:
            seen["none"] += 1
        old_depth = float(-data.contact.dist[:n].min()) if n else 0.0
        depth, force = contact_readings(data)
        assert _same(force, _old_force_z(data)) and _same(contact_force_z(data), force)
        assert _same(depth, old_depth)
    assert min(seen.values()) > 10, seen  # each case many times
    weight = 3.0 * -model.opt.gravity[2]  # both boxes at rest on the floor: their weight
    assert contact_force_z(data) == pytest.approx(weight, rel=0.02)


def test_penetration_with_zeros_nans_and_infinities() -> None:
    """Where Python's min and numpy's may differ (a zero's sign, NaN), numpy's decides."""
    model = mujoco.MjModel.from_xml_string(_BOXES)
    data = mujoco.MjData(model)
    for _ in range(300):
        mujoco.mj_step(model, data)
    n = data.ncon
    assert n >= 4
    dist = data.contact.dist
    cases = [
        [0.0, -0.0, 1e-3, 2e-3],
        [-0.0, 0.0, 1e-3, 2e-3],
        [1e-3, math.nan, -1e-3, 0.0],
        [math.inf, -math.inf, 1.0, 2.0],
        [math.inf, 1e-3, 1e-4, 2.0],
        [-2e-4, -2e-4, 5e-5, -1e-9],
    ]
    for values in cases:
        dist[:n] = (values * n)[:n]
        expected = float(-data.contact.dist[:n].min())
        assert _same(contact_readings(data)[0], expected), values


# ------------------------------------------------------------------------ safety levels
def test_violations_in_floats_are_numpys(rng: np.random.Generator) -> None:
    tol = 1e-9
    specials = [0.0, -0.0, math.nan, math.inf, -math.inf, 1.0, 1.0 + tol, -1.0 - tol]
    for _ in range(5000):
        n = int(rng.integers(1, 8))
        limits = wbcf.description.JointLimits(
            -rng.uniform(0.5, 2.0, n),
            rng.uniform(0.5, 2.0, n),
            rng.uniform(0.5, 2.0, n),
            rng.uniform(0.5, 2.0, n),
        )
        if rng.uniform() < 0.2:
            limits.q_max[rng.integers(n)], limits.q_min[rng.integers(n)] = math.inf, -math.inf
        bounds = _SafetyBounds.of(limits, tol)
        x = rng.uniform(-2.5, 2.5, n)
        at = rng.integers(n)
        pick = rng.uniform()
        if pick < 0.3:  # exactly at a bound ± tol
            x[at] = (
                (limits.q_max[at] + tol)
                if pick < 0.1
                else (limits.q_min[at] - tol)
                if pick < 0.2
                else (limits.v_max[at] + tol)
            )
        elif pick < 0.5:
            x[at] = specials[rng.integers(len(specials))]
        outside = bool((x < limits.q_min - tol).any()) or bool((x > limits.q_max + tol).any())
        assert bounds.outside(x.tolist()) == outside
        assert bounds.too_fast(x.tolist()) == bool((np.abs(x) > limits.v_max + tol).any())
        assert bounds.too_strong(x.tolist()) == bool((np.abs(x) > limits.tau_max + tol).any())
    with pytest.raises(ValueError):
        bounds.too_fast([0.0] * (n + 1))  # a state of another robot


# ------------------------------------------------------------------------------ gripper
def test_grasped_in_floats_is_numpys(rng: np.random.Generator) -> None:
    specials = [0.0, -0.0, math.nan, math.inf, 5e-3, -5e-3, 20.2, 19.8]
    ctx = Context(robot=None)  # type: ignore[arg-type]
    held = 0
    for i in range(5000):
        condition = Grasped(force=None if i % 3 else 20.0, speed=5e-3, tolerance=0.01)
        grip = 20.0 if i % 5 else None
        speeds = rng.normal(0.0, 4e-3, 2)
        forces = 20.0 + rng.normal(0.0, 0.15, 2)
        if i % 4 == 0:
            speeds[rng.integers(2)] = specials[rng.integers(len(specials))]
        if i % 4 == 1:
            forces[rng.integers(2)] = specials[rng.integers(len(specials))]
        ctx.gripper = GripperReading(0.04, speeds, forces, grip)
        force = grip if condition.force is None else condition.force
        expected = grip is not None and bool(
            np.all(np.abs(speeds) < condition.speed)
            and np.all(np.abs(forces - force) <= condition.tolerance * force)
        )
        assert condition.holds(ctx) == expected
        held += expected
    assert 500 < held < 4500  # both answers, many times


# ------------------------------------------------------------------- lookups by name once
def test_a_site_and_a_body_read_by_id_are_read_by_name() -> None:
    """The rim-grasp recorder reads its site and body by their ids, found once (MuJoCo's
    named views, each a lookup, every tick before); the teach recorder its frame's id from the
    context (pinocchio's getFrameId searched the frames every tick)."""
    model = mujoco.MjModel.from_xml_string(_BOXES)
    data = mujoco.MjData(model)
    site, body = data.site("corner").id, data.body("tilted").id
    for _ in range(50):
        mujoco.mj_step(model, data)
        named_site, named_body = data.site("corner"), data.body("tilted")
        assert _same(data.site_xmat[site].reshape(3, 3), named_site.xmat.reshape(3, 3))
        assert _same(data.site_xpos[site], named_site.xpos)
        assert _same(data.xmat[body].reshape(3, 3), named_body.xmat.reshape(3, 3))
        assert _same(data.xpos[body], named_body.xpos)
    assert float(data.xpos[body][2]) < 0.2  # it fell
    robot = wbcf.Robot("tx90", tool="peg")
    ctx = Context(robot=robot)
    for frame in robot.model.frames:
        assert ctx.frame_id(frame.name) == robot.model.getFrameId(frame.name)
