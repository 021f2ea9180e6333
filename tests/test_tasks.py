"""Every task's Jacobian and drift against finite differences on the manifold."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.graph.schema import REQUIRED
from wbcf.stack import Stack
from wbcf.tasks import JointTask, OrientationTask, PoseTask, PositionTask, PostureTask
from wbcf.tasks.task import Gains, Task, pd_reference

from .helpers import random_state

EPS = 1e-6


def _frame_measure(
    robot: wbcf.Robot, frame: str, R_axes: np.ndarray | None
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Central difference of a frame's placement between two configurations, on SE(3).

    Returns the world-aligned displacement [Δp; log3(R_b R_aᵀ)], rotated into fixed axes R_axes.
    """

    def displacement(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        robot.update(qa, np.zeros(robot.nv))
        Ta = robot.transform(frame).copy()
        robot.update(qb, np.zeros(robot.nv))
        Tb = robot.transform(frame).copy()
        d = np.concatenate((Tb.translation - Ta.translation, pin.log3(Tb.rotation @ Ta.rotation.T)))
        if R_axes is not None:
            d = np.concatenate((R_axes.T @ d[:3], R_axes.T @ d[3:]))
        return d

    return displacement


FRAME_TASKS = [
    lambda: PoseTask("flange"),
    lambda: PositionTask("wrist_center"),
    lambda: OrientationTask("flange"),
    lambda: PoseTask("flange", axes=("x", "z", "ry")),
    lambda: PoseTask("flange", axes=("y", "rx", "rz"), axes_frame="local"),
    lambda: PositionTask("flange", axes_frame="link3"),
]


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
@pytest.mark.parametrize("make", FRAME_TASKS)
def test_frame_task_jacobian_and_drift_match_finite_differences(
    robot_name: str, make: Callable[[], PoseTask], rng: np.random.Generator
) -> None:
    robot = wbcf.Robot(robot_name)
    task = make()
    task.bind(robot)
    rows = np.array([wbcf.tasks.AXES.index(a) for a in task.axes])
    for _ in range(20):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        task.set_target(pin.SE3.Random())
        terms = task.compute(robot)
        R_axes = task._axes_rotation(robot, robot.transform(task.frame), task.target)
        R_axes = None if R_axes is None else R_axes.copy()
        J, drift, velocity = terms.J.copy(), terms.drift.copy(), terms.velocity.copy()
        np.testing.assert_allclose(velocity, J @ v, atol=1e-12)
        measure = _frame_measure(robot, task.frame, R_axes)
        delta = rng.normal(size=robot.nv)
        fd = measure(
            pin.integrate(robot.model, q, -EPS * delta), pin.integrate(robot.model, q, EPS * delta)
        ) / (2 * EPS)
        np.testing.assert_allclose(J @ delta, fd[rows], atol=1e-7)

        # drift: d/dt (J(q(t)) v) at q̈ = 0, J with the axes held fixed
        def Jv(qq: np.ndarray, v: np.ndarray = v, R_axes: np.ndarray | None = R_axes) -> np.ndarray:
            robot.update(qq, v)
            Jw = robot.jacobian(task.frame)
            if R_axes is not None:
                Jw = np.vstack((R_axes.T @ Jw[:3], R_axes.T @ Jw[3:]))
            return Jw[rows] @ v

        fd_drift = (
            Jv(pin.integrate(robot.model, q, EPS * v)) - Jv(pin.integrate(robot.model, q, -EPS * v))
        ) / (2 * EPS)
        np.testing.assert_allclose(drift, fd_drift, atol=1e-6)


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_joint_tasks_jacobian_match_finite_differences(
    robot_name: str, rng: np.random.Generator
) -> None:
    robot = wbcf.Robot(robot_name)
    names = robot.joint_names
    for task in (PostureTask(), JointTask({names[1]: 0.2, names[3]: -0.4})):
        task.bind(robot)
        for _ in range(10):
            q, v = random_state(robot, rng)
            robot.update(q, v)
            terms = task.compute(robot)
            delta = rng.normal(size=robot.nv)
            qa, qb = (
                pin.integrate(robot.model, q, -EPS * delta),
                pin.integrate(robot.model, q, EPS * delta),
            )
            robot.update(qb, v)
            eb = task.compute(robot).error
            robot.update(qa, v)
            ea = task.compute(robot).error
            # error = target − x: its derivative is −J
            np.testing.assert_allclose(-(eb - ea) / (2 * EPS), terms.J @ delta, atol=1e-8)
            np.testing.assert_array_equal(terms.drift, 0.0)


def test_pose_error_is_the_displacement_to_the_target() -> None:
    robot = wbcf.Robot("tx90")
    q = np.array([0.1, 0.4, 1.1, 0.2, 0.7, -0.3])
    robot.update(q, np.zeros(6))
    current = robot.transform("flange")
    offset = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 0.3), np.array([0.02, -0.03, 0.05]))
    target = pin.SE3(offset.rotation @ current.rotation, current.translation + offset.translation)
    error = PoseTask("flange", target).compute(robot).error
    np.testing.assert_allclose(error[:3], offset.translation, atol=1e-12)
    np.testing.assert_allclose(pin.exp3(error[3:]), offset.rotation, atol=1e-12)


def test_pd_reference_saturates_the_approach_speed() -> None:
    gains = Gains(kp=100.0, v_max=0.1)
    assert gains.kd == pytest.approx(20.0)
    error = np.array([1.0, 0.0, 0.0])  # v_des = 5 m/s, saturated to 0.1 m/s
    acc = pd_reference(error, np.zeros(3), gains)
    np.testing.assert_allclose(acc, [20.0 * 0.1, 0.0, 0.0])
    # at the saturated speed the reference acceleration vanishes
    np.testing.assert_allclose(pd_reference(error, np.array([0.1, 0, 0]), gains), 0.0, atol=1e-12)
    # inside the saturation it is the plain PD law
    small = np.array([1e-3, 0.0, 0.0])
    np.testing.assert_allclose(
        pd_reference(small, np.array([0.01, 0, 0]), gains),
        100 * small - 20 * np.array([0.01, 0, 0]),
    )


@pytest.mark.parametrize(
    "make", [lambda: PoseTask("flange", kp=50.0), lambda: PostureTask(kp=50.0)]
)
def test_task_alone_converges(make: Callable[[], PoseTask]) -> None:
    """Integrating the task's own reference (J q̈ = ẍ* − J̇q̇ solved exactly) drives its error to 0."""
    robot = wbcf.Robot("iiwa14")
    q, v = np.array([0.1, 0.6, -0.2, -1.1, 0.3, 0.9, 0.1]), np.zeros(7)
    robot.update(q, v)
    task = make()
    task.bind(robot)
    if isinstance(task, PoseTask):
        T = robot.transform("flange")
        task.set_target(
            pin.SE3(
                pin.rpy.rpyToMatrix(0.1, 0.1, -0.1) @ T.rotation,
                T.translation + np.array([0.05, -0.05, 0.03]),
            )
        )
    else:
        task.set_target(q + 0.2)
    dt, norms = 0.002, []
    for _ in range(1000):
        robot.update(q, v)
        t = task.compute(robot)
        qdd = np.linalg.lstsq(t.J, t.acc_ref - t.drift, rcond=None)[0]
        v = v + qdd * dt
        q = q + v * dt
        norms.append(np.linalg.norm(t.error))
    assert norms[-1] < 1e-4 * norms[0]
    assert all(b <= a + 1e-12 for a, b in zip(norms[::50], norms[50::50], strict=False))


# ------------------------------------------------------------------ every task, generically
#: Tasks whose example cannot be made from a robot alone, and where their Jacobian is checked.
NEEDS_MORE = {"VisualServoTask": "a camera rig's features: tests/test_vision_jacobians.py"}


def _declared(cls: type) -> dict[str, Any]:
    """The declared parameters (wbcf.graph.schema.Param) of a task class, by name."""
    from wbcf.graph.types import REGISTRY

    found: dict[str, Any] = {}
    for entry in REGISTRY.entries():
        if not isinstance(entry.target, str) and entry.target is cls:
            found.update({p.name: p for p in entry.params})
    return found


def _example(cls: type, robot: wbcf.Robot, rng: np.random.Generator) -> Task | None:
    """An instance of a task class from its constructor's signature and its declaration, on
    the robot's "flange" at the current state, or None: its frame; a point, centre or other
    required position near the frame; a required direction along the frame's −z (the tool's
    approach: a plane alignment holds then); every declared quantity a value in its range
    (an optional one too, so that a seam's end or a rim angle is set); a task argument an
    example of its class; what may be None, None; the rest its default."""
    declared = _declared(cls)
    T = robot.transform("flange")
    kwargs: dict[str, Any] = {}
    for name, p in inspect.signature(cls).parameters.items():
        param = declared.get(name)
        annotation = str(p.annotation)
        task_class = getattr(wbcf.tasks, annotation, None)
        if name == "frame":
            kwargs[name] = "flange"
        elif isinstance(task_class, type) and issubclass(task_class, Task):
            kwargs[name] = _example(task_class, robot, rng)
        elif param is not None and param.kind == "quantity" and param.default in (None, REQUIRED):
            low = 0.0 if param.low is None else param.low
            kwargs[name] = min(max(low, 0.05), np.inf if param.high is None else param.high)
        elif p.default is not inspect.Parameter.empty:
            continue
        elif param is not None and param.kind == "vector" and param.size == 3:
            kwargs[name] = T.translation + rng.uniform(-0.02, 0.02, 3)
        elif param is not None and param.kind == "direction":
            kwargs[name] = -T.rotation[:, 2]
        elif "None" in annotation:
            kwargs[name] = None
        else:
            return None
    return cls(**kwargs)  # type: ignore[no-any-return]


TASK_CLASSES = [
    name
    for name in wbcf.tasks.__all__
    if isinstance(getattr(wbcf.tasks, name), type)
    and issubclass(getattr(wbcf.tasks, name), Task)
    and getattr(wbcf.tasks, name) is not Task  # the base: no kinematics of its own
]


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
@pytest.mark.parametrize("name", TASK_CLASSES)
def test_every_task_jacobian_and_drift_match_finite_differences(
    name: str, robot_name: str, rng: np.random.Generator
) -> None:
    """Each task of wbcf.tasks.__all__, made from its declaration (no list of tasks here), at
    random states: velocity = J v; J δ = −(e(q + εδ) − e(q − εδ)) / 2ε with the targets the
    task holds from the state (its error 0 there, or linear in the frame's position); the
    drift the derivative of J(q) v along v."""
    cls = getattr(wbcf.tasks, name)
    robot = wbcf.Robot(robot_name)
    for _ in range(5):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        task = _example(cls, robot, rng)
        if task is None:
            assert name in NEEDS_MORE, f"cannot make an example {name} from its declaration"
            pytest.skip(f"{name} needs {NEEDS_MORE[name]}")
        Stack(task).bind(robot, 0.002)
        robot.update(q, v)
        terms = task.compute(robot)
        J = terms.J.copy()
        np.testing.assert_allclose(terms.velocity, J @ v, atol=1e-12)

        def at(qq: np.ndarray, vv: np.ndarray, task: Task = task) -> Any:
            robot.update(qq, vv)
            return task.compute(robot)

        delta = rng.normal(size=robot.nv)
        plus, minus = (pin.integrate(robot.model, q, s * EPS * delta) for s in (1.0, -1.0))
        fd = -(at(plus, v).error - at(minus, v).error) / (2 * EPS)
        np.testing.assert_allclose(J @ delta, fd, atol=1e-6, err_msg=f"{name} J")
        ahead, behind = (pin.integrate(robot.model, q, s * EPS * v) for s in (1.0, -1.0))
        fd_drift = (at(ahead, v).J @ v - at(behind, v).J @ v) / (2 * EPS)
        np.testing.assert_allclose(terms.drift, fd_drift, atol=1e-6, err_msg=f"{name} drift")


def test_the_controllers_period_reaches_the_tasks_that_use_one() -> None:
    """Stack.bind(robot, dt) gives a contact task the controller's dt (its force integral
    runs over it); a dt given that is not the controller's is refused, naming both."""
    from wbcf.errors import ConfigurationError
    from wbcf.tasks import ContactForceTask

    robot = wbcf.Robot("tx90", tool="probe")
    press = ContactForceTask("tool/tip", force=(-5.0,))
    assert press.dt == 0.002  # DEFAULT_DT until a controller binds it
    wbcf.Controller(robot, Stack(press), "hqp", dt=0.004)
    assert press.dt == 0.004
    robot.update(np.zeros(6), np.zeros(6), np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]))
    press.compute(robot)  # one period of the force integral: ki (f_des − f) dt
    assert press.measured_force[0] == pytest.approx(-2.0)  # the sensor's 2 N, pushing down
    assert press.integral[0] == pytest.approx(20.0 * (-5.0 + 2.0) * 0.004, rel=1e-12)
    mismatched = ContactForceTask("tool/tip", force=(-5.0,), dt=0.001)
    with pytest.raises(ConfigurationError, match=r"dt = 0\.001 s.*controller runs at dt = 0\.004"):
        wbcf.Controller(robot, Stack(mismatched), "hqp", dt=0.004)
    same = ContactForceTask("tool/tip", force=(-5.0,), dt=0.004)
    wbcf.Controller(robot, Stack(same), "hqp", dt=0.004)
    assert same.dt == 0.004
