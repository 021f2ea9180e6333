"""VisualServoTask: visual servoing as an operational task below safety constraints.

Scene of §5.6.2 (see test_vs_control): the rig faces the goal W_bd; start 0.36 m and 0.6 rad
away. A tightened lower limit of joint 2 (−0.7 rad, the free motion goes to −0.85) and a 5 cm
ball just above where the forearm ends up (FCL world; the plant does not have it) sit above
the 6DVS task; both become active.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.collision import CollisionModel, Sphere
from wbcf.constraints import JointLimits, ObstacleAvoidance
from wbcf.errors import ConfigurationError, ShapeError
from wbcf.tasks import VisualServoTask
from wbcf.vision import FeatureTracker, Marker, SlidingGains, SphereObstacle, make_scheme
from wbcf.vision.scenario import (
    DT,
    MARKER_PLACEMENT,
    REGULATION_TARGET,
    VIRTUAL,
    StackServo,
    VisionScene,
    inverse_kinematics,
    pose_from_euler,
    rig_facing,
    rotation_angle,
    simulate,
)

SAFETY = 0.02
JOINT2_MIN = -0.7
BALL = np.array([-0.052, -0.441, 0.804])


def _scene() -> tuple[VisionScene, pin.SE3, np.ndarray]:
    goal = pose_from_euler(REGULATION_TARGET) * MARKER_PLACEMENT
    scene = VisionScene.create(rig_facing(goal, distance=1.4, lift=0.3))
    q_goal = inverse_kinematics(scene.robot, scene.marker, goal)
    start = pose_from_euler(REGULATION_TARGET + np.array([0.25, 0.2, 0.15, -0.3, 0.2, -0.4]))
    q0 = inverse_kinematics(scene.robot, scene.marker, start * MARKER_PLACEMENT, seed=q_goal)
    return scene, goal, q0


def _task(scene: VisionScene, **tracker_options: object) -> VisualServoTask:
    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(
        scheme,
        scene.marker,
        R_base_to_left=scene.transform_left_to_world.rotation.T,
        **tracker_options,  # type: ignore[arg-type]
    )
    return VisualServoTask(tracker, gains=SlidingGains(kp=1.0, k1=0.5, kv=10.0))


def test_task_terms_before_and_after_the_first_frame() -> None:
    scene, goal, q0 = _scene()
    task = _task(scene)
    assert task.name == "visual_servo:6dvs" and "6 rows" in task.describe()
    robot = scene.robot
    v = np.full(6, 0.1)
    robot.update(q0, v)
    task.set_target_pose(scene.pose_in_left(goal))
    task.set_measurement(None, 0.0)
    terms = task.compute(robot)  # no frame yet: the joints are damped to rest
    np.testing.assert_array_equal(terms.J, np.eye(6))
    np.testing.assert_allclose(terms.acc_ref, -task.gains.hold_kd * v)
    assert task.holding
    scene.plant.reset(q0)
    task.set_measurement(scene.sensor().capture(0.0, scene.plant), 0.002)
    terms = task.compute(robot)
    state = task.state
    assert state is not None and not task.holding
    np.testing.assert_array_equal(terms.J, state.J)
    np.testing.assert_array_equal(terms.drift, state.drift)
    target = task.tracker.scheme.from_pose(scene.pose_in_left(goal))
    np.testing.assert_allclose(terms.error, task.tracker.scheme.difference(target, state.s))
    with pytest.raises(ShapeError, match="target features"):
        task.set_target(np.zeros(5))
    with pytest.raises(ConfigurationError, match="FeatureTracker"):
        VisualServoTask("tracker")  # type: ignore[arg-type]


def _watch(scene: VisionScene) -> tuple[CollisionModel, wbcf.Robot]:
    monitor = CollisionModel.from_description(scene.description, scene_obstacles=False)
    monitor.add_obstacle("ball", Sphere(0.05), BALL)
    return monitor, wbcf.Robot(scene.description)


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_6dvs_below_joint_limits_and_obstacle_avoidance_never_violates_them(solver: str) -> None:
    """Measured: the ball comes from 108 mm to 21.8 (nullspace) / 22.0 mm (hqp) at the
    closest, never below 20 mm; joint 2 stops at −0.602 / −0.699 rad, never below −0.7. The
    task does what the remaining freedom allows: the marker centre ends 19.4 / 0.27 mm from
    the goal (from 356 mm), its orientation 1.04 / 0.79 rad off."""
    scene, goal, q0 = _scene()
    robot = scene.robot
    world = CollisionModel.from_description(scene.description, scene_obstacles=False)
    world.add_obstacle("ball", Sphere(0.05), BALL)
    q_min = robot.limits.q_min.copy()
    q_min[1] = JOINT2_MIN
    task = _task(scene)
    task.set_target_pose(scene.pose_in_left(goal))
    avoid = ObstacleAvoidance(world, safety_distance=SAFETY, influence_distance=0.12)
    stack = wbcf.Stack([JointLimits(q_min=q_min), avoid], task)
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    monitor, watcher = _watch(scene)
    distances = []

    def after(k: int, t: float, command: wbcf.Command) -> None:
        state = scene.plant.state()
        watcher.update(state.q, state.v)
        distances.append(
            min(d for pair, d in monitor.measure(watcher).items() if pair[1] == "ball")
        )

    log = simulate(
        scene, StackServo(controller, task), scene.sensor(), 8.0, q0=q0, after_tick=after
    )
    assert distances[0] > 0.1 and min(distances) >= SAFETY, min(distances)
    assert log.q[:, 1].min() >= JOINT2_MIN, log.q[:, 1].min()
    assert log.q[:, 1].min() < JOINT2_MIN + 0.11  # the limit was reached
    assert min(distances) < SAFETY + 0.005  # the ball was reached
    assert np.all(log.q >= q_min) and np.all(log.q <= robot.limits.q_max)
    start = np.linalg.norm(log.position[0] - goal.translation)
    end = np.linalg.norm(log.position[-1] - goal.translation)
    assert end < 0.1 * start


def test_the_robot_holds_while_the_marker_or_the_target_is_not_seen() -> None:
    """The desired pose comes from a target marker 15 cm beside the goal. An occluder hides
    the robot's marker for t in [1, 2) s, then the target is taken away for [3, 4) s. The
    robot stops (damped to rest, gravity compensated) and resumes when it sees both again.

    Measured: the hold starts 34 ms after each event (the next frame, one late) and ends 68 ms
    after it; braking from 0.5 rad/s the marker centre moves 22 mm, then < 0.15 mm over the
    last 0.5 s of each hold, joints at < 1e-4 rad/s; 0.59 mm and 0.6 mrad from the goal at
    10 s."""
    scene, goal, q0 = _scene()
    offset = pin.SE3(np.eye(3), np.array([-0.15, 0.0, 0.0]))  # robot marker in the target frame
    target_pose = goal * offset.inverse()
    away = pin.SE3(np.eye(3), np.array([0.0, 0.0, 3.0])) * target_pose
    task = _task(scene, target="target", target_offset=offset)
    controller = wbcf.Controller(scene.robot, wbcf.Stack(JointLimits(), task), "nullspace", dt=DT)
    sensor = scene.sensor(markers=(Marker("target", 0.08),))
    camera = np.array(scene.transform_left_to_world.translation)

    def on_tick(k: int, t: float, plant: wbcf.MujocoPlant) -> None:
        sensor.obstacles = ()
        if 1.0 <= t < 2.0:
            p = scene.marker.transform_to_world(plant).translation
            sensor.obstacles = (SphereObstacle(center=p + 0.3 * (camera - p), radius=0.1),)

    targets = {"target": lambda t: away if 3.0 <= t < 4.0 else target_pose}
    log = simulate(
        scene, StackServo(controller, task), sensor, 10.0, q0=q0, on_tick=on_tick, targets=targets
    )
    holding = log.holding
    for start, end in ((1.0, 2.0), (3.0, 4.0)):
        i, j = log.index(start), log.index(end)
        assert not holding[i - 1] and holding[log.index(start + 0.07)]
        assert holding[i + 40 : j].all()  # from at most 80 ms after the event to its end
        assert not holding[log.index(end + 0.07) : log.index(end + 0.5)].any()  # resumed
        k = log.index(end - 0.5)
        assert np.linalg.norm(log.position[j - 1] - log.position[k]) < 1e-3
        assert np.abs(log.v[j - 1]).max() < 1e-3
    moved = np.linalg.norm(log.position[log.index(9.0)] - log.position[log.index(4.1)])
    assert moved > 0.05  # it did resume
    assert np.linalg.norm(log.position[-1] - goal.translation) < 1e-3
    assert rotation_angle(log.rotation[-1], goal.rotation) < 0.01
