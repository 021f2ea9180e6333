"""The third pass's cheaper per-tick paths of the tasks give the numbers, to the bit, of the
forms they replace (kept here as the reference), over random and degenerate inputs (a zero
bound, signed zeros, NaN, infinities); the commits that made them give their figures
(tools/breakdown.py, bench/bench_tasks_speed.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.stack import Stack
from wbcf.tasks import OrientationTask, PoseTask
from wbcf.tasks.contact_force import ContactForceTask, _clip
from wbcf.tasks.frame import _blocks_in_axes, _in_axes

from .helpers import random_state

#: Floats where a comparison can go either way: signed zeros, NaN, infinities, ties.
SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 1e-300, -1e-300, np.nan, np.inf, -np.inf]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the bit (the sign of a zero and a NaN too), with the same shape."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("limit", [0.0, 1e-300, 1.0, 2.0, np.inf])
def test_clip_is_numpys_maximum_then_minimum(limit: float) -> None:
    """Every pair of special values, one and three entries: numpy's choice on a tie (the
    bound, which tells -0.0 from 0.0) and its NaN (kept)."""
    for n in (1, 3):
        for values in itertools.product(SPECIAL, repeat=n):
            x = np.array(values)
            want = np.minimum(np.maximum(x, -limit), limit)
            got = np.array([_clip(v, -limit, limit) for v in values])
            assert _same(got, want), (limit, values, got, want)


def _force_law_arrays(task: ContactForceTask, measured: np.ndarray, integral: np.ndarray):
    """The arrays' form the float loop replaces (main 6165ed9's ContactForceTask.compute)."""
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, as the floats give it
        error = task.desired_force - measured
        touching = np.abs(measured) > task.contact_threshold
        limit = task.integral_limit
        step = np.where(touching, task.ki_force * error * task.dt, 0.0)
        integral = np.minimum(np.maximum(integral + step, -limit), limit)
        return integral, task.desired_force + task.kp_force * error + integral


@pytest.mark.parametrize("axes", [("z",), ("x", "z"), ("x", "y", "z")])
@pytest.mark.parametrize("limit", [0.0, 0.5, 20.0])
def test_force_law_in_floats_is_the_arrays_form(
    rng: np.random.Generator, axes: tuple[str, ...], limit: float
) -> None:
    task = ContactForceTask(
        "tool/tip", force_axes=axes, force=[10.0] * len(axes), integral_limit=limit
    )
    n = len(axes)
    cases = 0
    for i in range(600):
        if i % 3 == 0:  # special values: ties with the threshold and the bounds, NaN, ±0
            measured = rng.choice([*SPECIAL, task.contact_threshold, -0.5, 10.0], n)
            integral = rng.choice([*SPECIAL, limit, -limit], n)
        else:
            measured = rng.normal(scale=20.0, size=n)
            integral = rng.uniform(-1.5 * limit, 1.5 * limit, n)
        task.desired_force = rng.normal(scale=10.0, size=n) if i % 5 else np.zeros(n)
        task.integral = integral.copy()
        want_integral, want_f = _force_law_arrays(task, measured, integral)
        got_f = task._force_law(measured)
        assert _same(task.integral, want_integral), (i, measured, integral)
        assert _same(np.array(got_f), want_f), (i, measured, integral)
        cases += bool(np.isnan(want_f).any())
    assert cases > 20  # NaN exercised


def test_contact_force_rows_are_the_fancy_indexed_form(rng: np.random.Generator) -> None:
    """compute's force rows: the motion rows' damping and f* at the force rows, the rest
    the PD reference and 0."""
    robot = wbcf.Robot("tx90", tool="eraser")
    R = pin.rpy.rpyToMatrix(0.2, -0.4, 0.9)
    task = ContactForceTask("tool/tip", task_rotation=R, force_axes=("x", "z"), force=[5.0, 9.0])
    Stack(task).bind(robot, 0.002)
    for _ in range(100):
        q, v = random_state(robot, rng)
        robot.update(q, v, rng.normal(scale=30.0, size=6))
        before = task.integral.copy()
        terms = task.compute(robot)
        k, velocity, _ = task._motion(robot)
        acc = task.reference(k, velocity)
        rows = task._force_rows
        acc[rows] = -task.force_damping * velocity[rows]
        task.integral = before
        want_integral, f_star = _force_law_arrays(task, task.applied_force(robot), before)
        force_ref = np.zeros(6)
        force_ref[rows] = f_star
        assert _same(terms.acc_ref, acc)
        assert _same(terms.force_ref, force_ref)
        assert _same(task.force_reference, f_star)
        task.integral = want_integral


def _in_axes_joined(RT: np.ndarray, x: np.ndarray) -> np.ndarray:
    """main 6165ed9's _in_axes: the two products joined."""
    return np.concatenate((RT.dot(x[:3]), RT.dot(x[3:])))


def test_in_axes_into_one_array_is_the_joined_products(rng: np.random.Generator) -> None:
    for i in range(300):
        RT = pin.rpy.rpyToMatrix(*rng.uniform(-3, 3, 3)).T
        if i % 7 == 0:
            RT = np.asfortranarray(RT)
        x = rng.standard_normal((6, 7)) if i % 2 else rng.standard_normal(6)
        if i % 3 == 0:  # degenerate rows: zeros of both signs, NaN, infinities
            x.flat[rng.integers(0, x.size, 3)] = rng.choice(SPECIAL, 3)
        if i % 5 == 0:  # pinocchio's column-major Jacobian
            x = np.asfortranarray(x)
        assert _same(_in_axes(RT, x), _in_axes_joined(RT, x)), i
        linear, angular = x[:3].copy(), x[3:].copy()  # given apart, as the error's blocks
        assert _same(_blocks_in_axes(RT, linear, angular, np.empty(x.shape)), _in_axes(RT, x))


@pytest.mark.parametrize("make", ["orientation", "pose_selected", "local"])
def test_frame_kinematics_error_is_the_world_error_rotated(
    rng: np.random.Generator, make: str
) -> None:
    """The error's blocks rotated as computed (the world error never built) = the world
    error rotated: an orientation task (its position error 0), a selection, local axes."""
    robot = wbcf.Robot("tx90")
    R = pin.rpy.rpyToMatrix(-0.6, 0.25, 2.0)
    if make == "orientation":
        task = OrientationTask("flange", None, axes_frame=R)
    elif make == "pose_selected":
        task = PoseTask("flange", None, axes=("y", "rx", "rz"), axes_frame=R)
    else:
        task = PoseTask("flange", None, axes_frame="local")
    world = PoseTask("flange", None, name="world")
    for _ in range(60):
        robot.update(*random_state(robot, rng))
        target = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-1, 1, 3))
        task.set_target(target)
        world.set_target(target)
        got, w = task.kinematics(robot), world.kinematics(robot)
        error = w.error.copy()
        if make == "orientation":
            error[:3] = 0.0
        axes = R if make != "local" else robot.transform(task._fid).rotation
        want = _in_axes_joined(axes.T, error)[task._rows]
        assert _same(got.error, want)


def test_task_terms_init_sets_the_fields_of_the_dataclass() -> None:
    """TaskTerms' own __init__ takes the dataclass's fields, in their order, with their
    defaults, and leaves an instance that behaves as the generated one: frozen, equal by
    value, replaced by dataclasses.replace."""
    import dataclasses
    import inspect

    from wbcf.tasks.task import TaskTerms

    fields = dataclasses.fields(TaskTerms)
    params = list(inspect.signature(TaskTerms.__init__).parameters.values())[1:]
    assert [p.name for p in params] == [f.name for f in fields]
    for p, f in zip(params, fields, strict=True):
        assert p.default == (
            inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
        )
    a = np.arange(3.0)
    values = {f.name: (f"n{i}" if f.name == "name" else a + i) for i, f in enumerate(fields)}
    terms = TaskTerms(**values)
    positional = TaskTerms(*values.values())
    for f in fields:
        assert getattr(terms, f.name) is values[f.name]
        assert getattr(positional, f.name) is values[f.name]
    short = TaskTerms("t", a, a, a, a, a, a)
    assert short.force_selection is None and short.force_ref is None and short.unilateral is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        terms.J = a  # type: ignore[misc]
    replaced = dataclasses.replace(terms, name="other")
    assert replaced.name == "other" and replaced.J is terms.J
    assert TaskTerms("t", a, a, a, a, a, a) == TaskTerms("t", a, a, a, a, a, a) is not None
    assert vars(terms).keys() == {f.name for f in fields}
    with pytest.raises(TypeError):
        TaskTerms("t", a, a, a, a, a)  # type: ignore[call-arg]


def test_jacobian_times_velocity_is_matmul_for_every_layout(rng: np.random.Generator) -> None:
    """Task._motion's J q̇ (``_times``) = J @ q̇, to the bit, for the Jacobians the tasks hand
    over: row-major, column-major, rows of either (slices, fancy indexed; ``dot`` alone
    differs on a column-major one's row slices), with degenerate rows (zeros, NaN, inf)."""
    from wbcf.tasks.task import _times

    for i in range(400):
        nv = 6 + i % 2
        J = rng.standard_normal((6, nv)) * 10.0 ** rng.integers(-8, 4)
        if i % 4 == 0:
            J[rng.integers(0, 6)] = 0.0
        if i % 6 == 0:
            J.flat[rng.integers(0, J.size, 2)] = rng.choice(SPECIAL, 2)
        v = rng.standard_normal(nv)
        layouts = [J, np.asfortranarray(J)]
        for base in list(layouts):
            layouts += [base[0:3], base[3:], base[1:5], base[::2], base[[0, 2, 5]], base[2:3]]
        for A in layouts:
            with np.errstate(invalid="ignore", over="ignore"):
                assert _same(_times(A, v), A @ v), (i, A.flags)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the 1e160 case
def test_robot_state_checked_at_once_is_as_vectors_answer(rng: np.random.Generator) -> None:
    """Robot.update's one check of q, v and the wrench says True only where as_vector takes
    each unchanged, and update gives the same state whichever way it went; bad values
    (NaN, inf, an overflowing sum, other dtypes, shapes, lists) still get
    as_vector's conversions and errors."""
    from wbcf.errors import WbcfError
    from wbcf.robot import _finite_vectors, as_vector

    robot, other = wbcf.Robot("tx90"), wbcf.Robot("tx90")
    taken = 0
    for i in range(400):
        q, v = random_state(robot, rng)
        wrench: object = rng.normal(scale=30.0, size=6) if i % 3 else None
        choice = i % 8
        if choice == 1:
            q[rng.integers(0, 6)] = rng.choice([np.nan, np.inf, -np.inf])
        elif choice == 2:
            v = np.full(robot.nv, 1e308)  # finite entries whose sum overflows
        elif choice == 3:
            v = v.astype(np.float32)
        elif choice == 4:
            q = q.tolist()
        elif choice == 5:
            wrench = np.zeros(5)
        elif choice == 6:
            q = q.reshape(2, 3) if i % 16 < 8 else None
        values = ((q, robot.nq), (v, robot.nv), (wrench, 6))
        if wrench is None:
            values = values[:2]
        fast = _finite_vectors(values)
        assert fast == (choice in (0, 7)), i  # every clean state taken, no other
        if fast:
            taken += 1
            for value, size in values:
                assert as_vector(value, size, "x") is value
        errors: list[str] = []
        for r, checked in ((robot, fast), (other, False)):
            try:
                if checked:
                    r.update(q, v, wrench)
                else:  # every value through as_vector, as before the shortcut
                    r.update(
                        as_vector(q, r.nq, "joint positions q"),
                        as_vector(v, r.nv, "joint velocities v"),
                        None if wrench is None else as_vector(wrench, 6, "wrench"),
                    )
            except WbcfError as error:
                errors.append(str(error))
        if errors:
            assert not fast and len(errors) == 2 and errors[0] == errors[1], errors
            continue
        for a, b in ((robot.q, other.q), (robot.v, other.v), (robot.M, other.M)):
            assert _same(a, b)
        assert _same(robot.h, other.h)
        assert (robot.wrench is None) == (other.wrench is None)
        if robot.wrench is not None:
            assert _same(robot.wrench, other.wrench)
    assert taken == 100
