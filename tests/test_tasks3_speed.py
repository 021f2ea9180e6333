"""The fifth pass's cheaper per-tick paths (tasks, graph hooks, loop) give the numbers of the
forms they replace (kept here as the reference); the commits that made them give their
figures (bench/README.md, "Fifth pass")."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.stack import Stack
from wbcf.tasks import PoseTask
from wbcf.tasks.contact_force import ContactForceTask

from .helpers import random_state


def _equal_but_zero_signs(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values, with the same shape; bits that differ only in the sign of a zero (what
    a product by the identity may change: 1·0 + 0·(−x) = +0 for a −0 entry)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or not np.array_equal(a, b):
        return False
    differs = a.view(np.uint64) != b.view(np.uint64)
    return bool((a[differs] == 0.0).all())


@pytest.mark.parametrize("axes", [None, ("x", "y", "z", "rz")])
def test_identity_task_frame_is_the_world_axes(
    rng: np.random.Generator, axes: tuple[str, ...] | None
) -> None:
    """A contact task's default task frame (the identity) takes the world's path: no product
    by Rᵀ = I; its terms, measured force and integral are the rotated form's."""
    robot = wbcf.Robot("tx90", tool="eraser")
    fast = ContactForceTask("tool/tip", axes=axes, kp_angular=900.0, name="fast")
    slow = ContactForceTask("tool/tip", axes=axes, kp_angular=900.0, name="slow")
    slow._world_axes = slow._all_world = False  # the rotated form, as before this pass
    assert fast._world_axes and fast.axes_frame == "fixed"
    Stack(fast, slow).bind(robot, 0.002)
    for i in range(200):
        q, v = random_state(robot, rng)
        robot.update(q, v, rng.normal(scale=30.0, size=6))
        target = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
        motion = (np.ones(6), np.ones(6)) if i % 2 else rng.standard_normal((2, 6))
        for task in (fast, slow):
            task.set_target(target)
            task.set_target_motion(*motion)
        a, b = fast.compute(robot), slow.compute(robot)
        for field in ("J", "drift", "acc_ref", "error", "velocity", "weight", "force_ref"):
            assert _equal_but_zero_signs(getattr(a, field), getattr(b, field)), (i, field)
        assert _equal_but_zero_signs(fast.measured_force, slow.measured_force)
        assert _equal_but_zero_signs(fast.integral, slow.integral)


def test_a_rotated_task_frame_is_not_the_world_axes() -> None:
    R = pin.rpy.rpyToMatrix(0.0, 0.0, 1e-9)  # next to the identity: still rotated
    assert not ContactForceTask("tool/tip", task_rotation=R)._world_axes
    assert not PoseTask("flange", None, axes_frame=R)._world_axes
    assert PoseTask("flange", None, axes_frame=np.eye(3))._all_world


def _set_old_way(task: PoseTask, start: pin.SE3, offset: list, velocity: list, acc: list) -> None:
    """main ff8f8b6's ActivePath.drive after the path's sample."""
    target = start.copy()
    target.translation = start.translation + np.array(offset)
    task.set_target(target)
    task.set_target_motion(np.array([*velocity, 0.0, 0.0, 0.0]), np.array([*acc, 0.0, 0.0, 0.0]))


@pytest.mark.parametrize(
    "bad",
    [
        ([np.nan, 0.0, 0.0], [0.0] * 3, [0.0] * 3),
        ([0.0] * 3, [0.0, np.inf, 0.0], [0.0] * 3),
        ([0.0] * 3, [0.0] * 3, [0.0, 0.0, -np.inf]),
        ([1e308, 0.0, 0.0], [1e308] * 3, [0.0] * 3),  # finite, but the sum overflows
        ([0.0] * 3, [0.0] * 2, [0.0] * 3),
        ([0.0] * 3, [0.0] * 3, ["fast", 0.0, 0.0]),
    ],
)
def test_a_target_along_a_path_is_set_targets_or_its_error(bad: tuple[list, list, list]) -> None:
    start = wbcf.Robot("tx90").transform("flange").copy()
    fast, old = PoseTask("flange", start, name="p"), PoseTask("flange", start, name="p")
    errors = []
    for set_it in (fast.set_target_along, lambda *a: _set_old_way(old, *a)):
        try:
            set_it(start, *bad)
        except Exception as error:  # compared below
            errors.append((type(error), str(error)))
    if errors:
        assert len(errors) == 2 and errors[0] == errors[1], errors
        assert "task 'p' target" in errors[0][1]
    else:  # the overflowing sum: the checks take the finite values
        for name in ("target_velocity", "target_acceleration"):
            assert np.array_equal(getattr(fast, name), getattr(old, name))
        assert np.array_equal(fast.target.homogeneous, old.target.homogeneous)


def test_placement_views_follow_each_update(rng: np.random.Generator) -> None:
    """The views a robot hands out once are its frame's placement at every later update,
    read-only; a fresh robot's pinocchio pass gives the same bits."""
    robot, other = wbcf.Robot("tx90"), wbcf.Robot("tx90")
    placement, position, rotation = robot.placement_views("flange")
    assert robot.placement_views(robot.frame_id("flange"))[1] is position
    assert robot.transform("flange") is placement
    for _ in range(20):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        other.update(q, v)
        fresh = other.data.oMf[other.frame_id("flange")]
        assert position.tobytes() == fresh.translation.tobytes()
        assert rotation.tobytes() == fresh.rotation.tobytes()
    with pytest.raises(ValueError, match="read-only"):
        position[0] = 1.0


def test_a_targets_views_see_it_changed_in_place() -> None:
    """A frame task reads its target through views made once per target object: a target
    changed in place (its translation or rotation set) or replaced is what it regulates to."""
    robot = wbcf.Robot("tx90")
    task = PoseTask("flange", None)
    Stack(task).bind(robot)
    task.kinematics(robot)
    here = robot.transform("flange")
    moved = here.translation + np.array([0.01, -0.02, 0.03])
    task.target.translation = moved
    assert np.allclose(task.kinematics(robot).error[:3], [0.01, -0.02, 0.03], atol=1e-15)
    turned = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.2), np.zeros(3)) * here
    task.target.rotation = turned.rotation
    assert np.allclose(task.kinematics(robot).error[3:], [0.0, 0.0, 0.2], atol=1e-12)
    task.set_target(here)
    assert np.abs(task.kinematics(robot).error).max() < 1e-12


SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-300, 1e308, -1e308, np.nan, np.inf, -np.inf]


def _same(a: object, b: object) -> bool:
    """Equal to the bit (the sign of a zero and a NaN too), with the same shape."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


class _ArraysLowPass:
    """main ff8f8b6's LowPass.__call__ (the arrays' form)."""

    def __init__(self, alpha: float) -> None:
        self.alpha, self.value = alpha, None

    def __call__(self, sample: np.ndarray) -> np.ndarray:
        x = np.asarray(sample, dtype=np.float64)
        if self.value is None:
            self.value = x.copy()
        elif np.isfinite(x).all() and np.isfinite(self.value).all():
            self.value = self.value + self.alpha * (x - self.value)
        else:
            good, started = np.isfinite(x), np.isfinite(self.value)
            step = np.where(started, self.value + self.alpha * (x - self.value), x)
            self.value = np.where(good, step, self.value)
        return self.value


def test_low_pass_in_floats_is_the_arrays_form(rng: np.random.Generator) -> None:
    from wbcf.filters import LowPass

    fast, old = LowPass(30.0, 0.002), _ArraysLowPass(LowPass(30.0, 0.002).alpha)
    for i in range(3000):
        x = rng.normal(scale=10.0 ** rng.integers(-3, 4), size=6)
        if i % 5 == 0:  # bad channels, huge values (an overflow), zeros of both signs
            x[rng.integers(0, 6, 2)] = rng.choice(SPECIAL, 2)
        if i == 1500:
            x[:] = 1e308  # every channel near the top: the output's sum overflows
        with np.errstate(over="ignore", invalid="ignore"):
            assert _same(fast(x), old(x)), i


def test_force_along_an_axis_is_the_product_by_its_unit_vector(rng: np.random.Generator) -> None:
    from wbcf.graph.model import Context, ForceAbove

    ctx = Context(robot=wbcf.Robot("tx90"))
    for axis in ("x", "y", "z", "-x", "-y", "-z"):
        condition = ForceAbove(5.0, axis=axis)
        for i in range(400):
            force = rng.normal(scale=20.0, size=3)
            if i % 3 == 0:
                force[rng.integers(0, 3, 2)] = rng.choice(SPECIAL, 2)
            ctx.applied_force = lambda f=force: f  # type: ignore[method-assign]
            with np.errstate(invalid="ignore"):  # 0 · ∞ in the product
                got, want = condition.along(ctx), float(force @ condition._unit)
                held = condition.holds(ctx)
            # the same value (a zero's sign may differ: the unit vector's zeros add +0)
            assert got == want or (np.isnan(got) and np.isnan(want)), (axis, force)
            assert held == (want > 5.0)


def test_plant_state_is_the_joints_entries(rng: np.random.Generator) -> None:
    """The state read through slices (consecutive joints) is the fancy-indexed copy, read-only;
    joints out of order keep their index arrays."""
    from wbcf.sim import MujocoPlant, _as_slice

    plant = MujocoPlant(wbcf.Robot("tx90", tool="eraser").description)
    assert isinstance(plant._q_rows, slice) and isinstance(plant._v_rows, slice)
    plant.step(rng.normal(scale=5.0, size=6))
    state = plant.state()
    assert _same(state.q, plant.data.qpos[plant.qpos_addresses])
    assert _same(state.v, plant.data.qvel[plant.dof_addresses])
    assert not state.q.flags.writeable and state.q.base is None
    shuffled = np.array([2, 0, 1])
    assert _as_slice(shuffled) is shuffled
    assert _as_slice(np.array([3, 4, 5])) == slice(3, 6)


@pytest.mark.parametrize("force_axes", [("z",), ("x", "y"), ("z", "x")])
def test_measured_force_entries_are_the_fancy_indexed_ones(
    rng: np.random.Generator, force_axes: tuple[str, ...]
) -> None:
    robot = wbcf.Robot("tx90", tool="eraser")
    task = ContactForceTask("tool/tip", force_axes=force_axes, force=[5.0] * len(force_axes))
    Stack(task).bind(robot, 0.002)
    assert isinstance(task._force_entries, slice) == (force_axes != ("z", "x"))
    for _ in range(50):
        robot.update(*random_state(robot, rng), rng.normal(scale=30.0, size=6))
        on_tool = robot.transform(robot.sensor_frame).rotation @ robot.wrench[:3]
        assert _same(task.applied_force(robot), -on_tool[task._force_linear])


@pytest.mark.parametrize(
    ("make", "rotated"),
    [("orientation", False), ("position", False), ("position", True), ("orientation", True)],
)
def test_a_block_of_rows_is_the_pose_tasks_rows(
    rng: np.random.Generator, make: str, rotated: bool
) -> None:
    """An orientation or position task (its rotation's or position's three rows, the other
    block's error never computed) gives the rows of a pose task's terms, to the bit."""
    from wbcf.tasks import OrientationTask, PositionTask

    robot = wbcf.Robot("tx90")
    R = pin.rpy.rpyToMatrix(0.4, -0.3, 1.2) if rotated else None
    frame = {} if R is None else {"axes_frame": R}
    cls = OrientationTask if make == "orientation" else PositionTask
    task = cls("flange", None, **frame)
    pose = PoseTask("flange", None, name="pose", **frame)
    rows = slice(3, 6) if make == "orientation" else slice(0, 3)
    for i in range(60):
        robot.update(*random_state(robot, rng))
        target = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
        motion = rng.standard_normal((2, 6)) if i % 2 else (None, None)
        for t in (task, pose):
            t.set_target(target)
            t.set_target_motion(*motion)
        got, want = task.kinematics(robot), pose.kinematics(robot)
        for a, b in zip(got, want, strict=True):
            assert (a is None) == (b is None)
            if a is not None:
                assert _same(a, b[rows]), i
