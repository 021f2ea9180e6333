"""Vision in task graphs: cameras:, markers:, the visual_servo task, the visual conditions and
the rig-moved phase, run through the one closed loop; every bad input located.

The scene is §5.6.2's (see tests/test_vs_task.py): the TX90, an 8 cm marker beside its flange,
a 640×480 stereo pair (f = 800 px, baseline 0.25 m) 1.4 m in front of the goal and 0.3 m
above it; the start is 0.36 m and 0.6 rad from the goal.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from wbcf.graph import load_graph
from wbcf.graph.runner import GraphRunner, RunResult
from wbcf.graph.source import TaskGraphError

#: The left camera (wbcf.vision.scenario.rig_facing(goal, 1.4, 0.3)) and the goal marker centre.
EYE = [1.09673908, 0.30942126, 0.97068128]
GOAL_MARKER = [0.05838616, -0.61918341, 0.5309796]
#: §5.6.2's start (inverse_kinematics of the goal moved by [0.25, 0.2, 0.15, -0.3, 0.2, -0.4]).
Q0 = [2.08905717, -0.33237776, -1.6752022, -2.02672348, 0.2187634, -0.94398867]
#: W_bd of §5.6.2: the flange's goal, position and ZYX Euler angles (= roll, pitch, yaw here).
GOAL = ([0.0, -0.7, 0.5], [3.0, math.pi / 4, 2.2])

HEAD = f"""
name: visual
robot: tx90
solver: {{solver}}
max_duration: {{duration}}
q0: {Q0}
start: {{start}}
cameras:
  rig:
    eye: {EYE}
    look_at: {GOAL_MARKER}
    noise: {{noise}}
    sensor: {{sensor}}
{{camera}}
markers:
  tool: {{{{size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}}}}
defaults:
  servo: &servo
    type: visual_servo
    name: vs
    marker: tool
    camera: rig
    goal_position: {GOAL[0]}
    goal_rpy: {GOAL[1]}
    rotation: {{rotation}}
    hold_kd: 25
phases:
"""

REGULATION = """
  servo:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.5 s}}
        to: success
"""


def graph_text(
    phases: str,
    *,
    solver: str = "nullspace",
    duration: str = "12 s",
    start: str = "servo",
    noise: float = 0.0,
    sensor: str = "analytic",
    camera: str = "",
    rotation: str = "known",
) -> str:
    head = HEAD.format(
        solver=solver,
        duration=duration,
        start=start,
        noise=noise,
        sensor=sensor,
        camera=camera,
        rotation=rotation,
    )
    return head + phases


def run(text: str) -> RunResult:
    return GraphRunner(load_graph(text=text, path="visual.yaml")).run()


def marker_poses(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """The true marker centre (N, 3) and rotation (N, 3, 3) at every tick."""
    robot = result.robot
    assert robot is not None
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("flange")
    placement = pin.SE3(pin.rpy.rpyToMatrix(-math.pi / 2, 0, 0), np.array([0, 0.1, -0.03]))
    positions, rotations = [], []
    for q in result.log.q:
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid] * placement
        positions.append(np.array(T.translation))
        rotations.append(np.array(T.rotation))
    return np.asarray(positions), np.asarray(rotations)


def goal_marker_pose() -> pin.SE3:
    flange = pin.SE3(pin.rpy.rpyToMatrix(*GOAL[1]), np.array(GOAL[0]))
    return flange * pin.SE3(pin.rpy.rpyToMatrix(-math.pi / 2, 0, 0), np.array([0, 0.1, -0.03]))


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_graph_regulates_the_tool_marker_through_6dvs_as_the_python_scenario_does(
    solver: str,
) -> None:
    """The graph's 6DVS regulation ends on its visual condition (1 mm, 0.01 rad for 0.5 s),
    the true marker then < 1 mm and < 0.01 rad from the goal; the Python scenario (the same
    scene, sensor, task and stack through wbcf.vision.scenario.simulate) is at the same place
    at the same time."""
    import wbcf
    from wbcf.constraints import JointLimits
    from wbcf.tasks import VisualServoTask
    from wbcf.vision import FeatureTracker, SlidingGains, make_scheme
    from wbcf.vision.scenario import VIRTUAL, StackServo, VisionScene, rig_facing, simulate

    result = run(graph_text(REGULATION, solver=solver))
    assert result.outcome == "success", result.reason
    position, rotation = marker_poses(result)
    goal = goal_marker_pose()
    error = np.linalg.norm(position[-1] - goal.translation)
    angle = np.linalg.norm(pin.log3(rotation[-1] @ goal.rotation.T))
    assert error < 1e-3 and angle < 0.01, (error, angle)
    assert np.linalg.norm(position[0] - goal.translation) > 0.3
    vision = result.vision
    np.testing.assert_allclose(
        vision["vs/cartesian_error"][-1, :3], position[-1] - goal.translation
    )
    assert vision["vs/marker_seen"][100:].all() and not vision["vs/holding"][100:].any()

    # the Python path: the same scene and task through the scenario's loop
    scene = VisionScene.create(rig_facing(goal, distance=1.4, lift=0.3))
    np.testing.assert_allclose(scene.transform_left_to_world.translation, EYE, atol=1e-8)
    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(
        scheme, scene.marker, R_base_to_left=scene.transform_left_to_world.rotation.T
    )
    task = VisualServoTask(tracker, gains=SlidingGains(kp=1.0, k1=0.5, kv=10.0))
    task.set_target_pose(scene.pose_in_left(goal))
    controller = wbcf.Controller(scene.robot, wbcf.Stack(JointLimits(), task), solver, dt=0.002)
    log = simulate(
        scene, StackServo(controller, task), scene.sensor(), result.duration, q0=np.array(Q0)
    )
    python_error = np.linalg.norm(log.position[-1] - goal.translation)
    assert abs(python_error - error) < 1e-4, (python_error, error)
    np.testing.assert_allclose(log.position[-1], position[-1], atol=1e-4)


#: An opaque ball on the line of sight to the goal from t = 3 s to 4.5 s.
OCCLUDED_FROM, OCCLUDED_UNTIL = 3.0, 4.5
_BALL = (np.array(GOAL_MARKER) + 0.3 * (np.array(EYE) - np.array(GOAL_MARKER))).round(4).tolist()
OCCLUDER = f"""    occluders:
      - {{center: {_BALL}, radius: 0.15, start: {OCCLUDED_FROM} s, end: {OCCLUDED_UNTIL} s}}"""

HOLD = """
  servo:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {target_lost: {task: vs, dwell: 0.1 s}}
        to: hold
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.5 s}}
        to: success
  hold:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {target_seen: {task: vs, dwell: 0.2 s}}
        to: servo
"""


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_target_lost_fires_when_the_marker_is_occluded_and_the_robot_holds(solver: str) -> None:
    """A ball hides the marker for t in [3, 4.5) s (the sensor says so: its rays to the
    corners hit it). The task holds from the next frame delivered (one late, 34 ms at 30 Hz);
    target_lost (dwell 0.1 s) takes the graph to 'hold' within 0.1 s + two frames; the tool
    is below 1 mm/s 0.3 s after the occlusion began, and still until it ends; target_seen
    takes it back and the regulation ends as before.

    Measured (nullspace): 35 mm/s when hidden, 0.3 mm/s at 3.3 s, hold at 3.068 s, 'hold'
    entered at 3.17 s."""
    result = run(graph_text(HOLD, camera=OCCLUDER, duration="14 s", solver=solver))
    assert result.outcome == "success", result.reason
    names = [v.name for v in result.visits]
    assert names == ["servo", "hold", "servo"], names
    hold = result.visits[1]
    assert OCCLUDED_FROM < hold.start <= OCCLUDED_FROM + 0.1 + 2 / 30 + 0.01, hold.start
    assert OCCLUDED_UNTIL < hold.end <= OCCLUDED_UNTIL + 0.2 + 2 / 30 + 0.01, hold.end
    t = np.asarray(result.log.t)
    position, _ = marker_poses(result)
    speed = np.linalg.norm(np.diff(position, axis=0), axis=1) / 0.002
    lost = (t[:-1] >= OCCLUDED_FROM + 0.3) & (t[:-1] < OCCLUDED_UNTIL)
    before = (t[:-1] > OCCLUDED_FROM - 0.1) & (t[:-1] < OCCLUDED_FROM)
    assert speed[before].min() > 0.01  # it was moving when the marker was hidden
    assert speed[lost].max() < 1e-3, speed[lost].max()
    holding = result.vision["vs/holding"].astype(bool)
    seen = result.vision["vs/marker_seen"].astype(bool)
    assert (holding == ~seen)[100:].all()
    assert holding[(t >= OCCLUDED_FROM + 2 / 30 + 0.004) & (t < OCCLUDED_UNTIL)].all()
    assert not holding[(t > 1.0) & (t < OCCLUDED_FROM)].any()


#: At 12 s the rig is carried around the workspace: turned by 15° about the vertical (yaw)
#: and shifted so that the goal, as the rig now sees it, is 10 cm from the old one along y
#: (toward the base): the features the task regulates to are those of that pose.
MOVED_AT = 12.0
_YAW = pin.exp3(np.array([0.0, 0.0, math.radians(15.0)]))
_NEW_GOAL = np.array(GOAL_MARKER) + np.array([0.0, 0.1, 0.0])
_SHIFT = (_NEW_GOAL - np.array(EYE) - _YAW @ (np.array(GOAL_MARKER) - np.array(EYE))).round(6)
MOVE = f"""    move: {{at: {MOVED_AT} s, rotate: [0, 0, 15 deg], translate: {_SHIFT.tolist()}}}
    estimate_pairs: 60"""

SWEEP = """{type: pose, name: sweep, frame: flange, kp: 100,
                path: {type: rectangle, size: [0.25, 0.25], speed: 0.15 m/s, normal: [0, 0, 1]}}"""
MOVED = f"""
  calibrate:
    stack: [{{type: joint_limits}}, {SWEEP}]
    transitions:
      - when: {{rig_estimated: {{camera: rig}}}}
        to: servo
  servo:
    stack: [{{type: joint_limits}}, *servo]
    transitions:
      - when: {{rig_moved: {{camera: rig}}}}
        to: recalibrate
  recalibrate:
    stack: [{{type: joint_limits}}, {SWEEP}]
    transitions:
      - when: {{rig_estimated: {{camera: rig}}}}
        to: back
  back:
    stack: [{{type: joint_limits}}, *servo]
    transitions:
      - when: {{visual_error_below: {{task: vs, position: 5 mm, rotation: 0.1 rad, dwell: 0.3 s}}}}
        to: success
"""


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_the_rig_moved_phase_re_estimates_the_rotation(solver: str) -> None:
    """With 0.5 px of noise and the rotation estimated online (60 pairs): a sweep (a 25 cm
    square of the flange) gives the first estimate, the servo regulates, then the rig is
    moved (15° of yaw). rig_moved fires within a few frames, the graph sweeps again until
    rig_estimated, and the servo regulates to what the rig now sees.

    Measured (nullspace): first estimate 0.08° off at 8 s; detected at 12.20 s (5 frames);
    re-estimated at 16.97 s, 0.04° off, 0.14° at the end; the marker 0.3 mm and 2.6 mrad
    from the new goal."""
    text = graph_text(
        MOVED, camera=MOVE, duration="30 s", start="calibrate", rotation="estimated", noise=0.5
    )
    result = run(text)
    assert result.outcome == "success", result.reason
    names = [v.name for v in result.visits]
    assert names == ["calibrate", "servo", "recalibrate", "back"], names
    moved = result.visits[2]
    assert MOVED_AT < moved.start < MOVED_AT + 8 / 30 + 0.01, moved.start  # patience: 5 frames
    t = np.asarray(result.log.t)
    rotation_error = np.degrees(result.vision["vs/rotation_error"])
    servo = (t > result.visits[1].start + 0.1) & (t < MOVED_AT)
    assert rotation_error[servo].max() < 1.0
    assert rotation_error[(t > MOVED_AT) & (t < moved.start)].min() > 14.0  # stale: 15° off
    back = t > result.visits[3].start
    assert rotation_error[back].max() < 1.0, rotation_error[back].max()
    cartesian = result.vision["vs/cartesian_error"]
    assert np.linalg.norm(cartesian[-1, :3]) < 5e-3 and np.linalg.norm(cartesian[-1, 3:]) < 0.05
    assert np.linalg.norm(cartesian[(t > MOVED_AT) & (t < moved.start)][0, :3]) > 0.09
    position, _ = marker_poses(result)
    np.testing.assert_allclose(position[-1], _NEW_GOAL, atol=5e-3)  # where the rig sees the goal


def _problems(text: str) -> list:
    with pytest.raises(TaskGraphError) as caught:
        load_graph(text=text, path="visual.yaml")
    return caught.value.problems


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


#: A hand marker 20 cm along -y of the tool's goal, carried 8 cm along +y at 1 cm/s from t = 0;
#: the tool's marker follows it at the offset that puts it on the goal (then moved with it).
_HAND = pin.SE3(
    goal_marker_pose().rotation, goal_marker_pose().translation + np.array([0, -0.2, 0])
)
_OFFSET = (_HAND.inverse() * goal_marker_pose()).translation.round(6).tolist()
CARRIED = (
    graph_text(
        """
  follow:
    stack: [{type: joint_limits}, *servo]
    transitions:
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.5 s}}
        to: success
""",
        start="follow",
        camera="    occlusion: false",  # at this pose the arm hides a corner of the hand
    )
    .replace(
        "markers:\n",
        f"markers:\n  hand: {{size: 8 cm, position: {_HAND.translation.round(6).tolist()}, "
        f"rpy: {pin.rpy.matrixToRpy(_HAND.rotation).round(6).tolist()}, "
        "path: {type: line, direction: [0, 1, 0], length: 8 cm, speed: 1 cm/s}}\n",
        1,
    )
    .replace(
        f"    goal_position: {GOAL[0]}\n    goal_rpy: {GOAL[1]}\n",
        f"    target: hand\n    offset_position: {_OFFSET}\n",
        1,
    )
)


def test_the_tool_follows_a_marker_carried_along_a_path() -> None:
    """``target: hand`` with the hand carried on a line path: while the hand moves (1 cm/s)
    the tool lags it by v / kp = 10 mm (the target's velocity is not fed forward: see the
    next test), then the
    graph ends on its visual condition after the hand stops (8 s), the tool < 1 mm from it."""
    result = run(CARRIED)
    assert result.outcome == "success", result.reason
    t = np.asarray(result.log.t)
    assert 8.0 < t[-1] < 12.0, t[-1]
    position, _ = marker_poses(result)
    wanted = goal_marker_pose().translation + np.outer(np.minimum(0.01 * t, 0.08), [0, 1, 0])
    error = np.linalg.norm(position - wanted, axis=1)
    moving = (t > 6.0) & (t < 8.0)
    assert 0.008 < error[moving].min() and error[moving].max() < 0.012, error[moving]
    assert error[-1] < 1e-3, error[-1]
    seen = result.vision["vs/target_seen"].astype(bool)
    assert seen[t > 0.1].all()


def test_the_target_velocity_fed_forward_removes_the_lag() -> None:
    """The same carried hand with ``feed_forward: 0.1 s``: the task estimates the hand's
    feature velocity from the frames (the change between the last two, filtered) and feeds
    it forward, its features carried to now: while the hand moves the tool is < 2 mm from
    where it should be (10 mm without), the graph ends on its condition while the hand still
    moves (error < 1 mm for 0.5 s), < 1 mm from it.

    Measured: lag during t in (6, 8) s median 10.19 mm without, 0.74 mm with (max 1.87 mm);
    success at 10.46 s without (after the hand stops), 7.90 s with."""
    text = CARRIED.replace("    target: hand\n", "    target: hand\n    feed_forward: 0.1 s\n", 1)
    assert text != CARRIED
    result = run(text)
    assert result.outcome == "success", result.reason
    t = np.asarray(result.log.t)
    assert 6.5 < t[-1] < 8.0, t[-1]  # before the hand stops at 8 s
    position, _ = marker_poses(result)
    wanted = goal_marker_pose().translation + np.outer(np.minimum(0.01 * t, 0.08), [0, 1, 0])
    error = np.linalg.norm(position - wanted, axis=1)
    moving = (t > 6.0) & (t < t[-1])
    assert error[moving].max() < 2e-3 and np.median(error[moving]) < 1e-3, error[moving]
    assert error[-1] < 1e-3, error[-1]
    # a goal does not move: feed_forward without a target is refused, located
    problems = _problems(
        graph_text(REGULATION).replace(
            "    hold_kd: 25\n", "    hold_kd: 25\n    feed_forward: 0.1 s\n"
        )
    )
    assert [p.field for p in problems] == ["phases.servo.stack[1].feed_forward"], problems
    assert "feed_forward follows a target marker: give target" in problems[0].message


@pytest.mark.parametrize(
    ("old", "new", "field", "message"),
    [
        # a marker or a camera that does not exist, with the valid names
        (
            "marker: tool\n",
            "marker: tol\n",
            "marker",
            "marker 'tol' does not exist; the robot's markers: ['tool']",
        ),
        ("camera: rig\n", "camera: rigg\n", "camera", "no camera 'rigg'; cameras: ['rig']"),
        (
            "{task: vs, position",
            "{task: v5, position",
            "task",
            "no visual_servo task 'v5' in this phase's stack; its visual tasks: ['vs']",
        ),
        # intrinsics that are not finite or not positive
        ("    noise: 0.0\n", "    noise: 0.0\n    fx: .nan\n", "fx", "expected a finite number"),
        ("    noise: 0.0\n", "    noise: 0.0\n    fy: 0\n", "fy", "out of range"),
        ("    noise: 0.0\n", "    noise: 0.0\n    baseline: -0.1\n", "baseline", "out of range"),
        ("    noise: 0.0\n", "    noise: 0.0\n    width: 0\n", "width", ""),
    ],
)
def test_bad_vision_input_is_located(old: str, new: str, field: str, message: str) -> None:
    text = graph_text(REGULATION)
    assert old in text
    bad = text.replace(old, new, 1)
    problems = _problems(bad)
    assert len(problems) == 1, problems
    (problem,) = problems
    assert problem.field.endswith(field), problem
    assert message in problem.message, problem
    assert problem.location is not None and problem.location.file == "visual.yaml"
    assert problem.location.line == _line_of(bad, new.strip().splitlines()[-1]), problem


@pytest.mark.parametrize(
    ("keyword", "value", "message"),
    [
        ("kp", -1.0, "visual_servo kp must be in (0, 1000] [1/s], got -1"),
        ("weight", math.nan, "visual_servo weight must be a finite number"),
        ("rotation_error", 5.0, "visual_servo rotation_error must be in [0, 1.6], got 5"),
        ("feed_forward", -1.0, "visual_servo feed_forward must be in [0, 10] [s], got -1"),
        ("feed_forward", 0.1, "visual_servo feed_forward follows a target marker: give target"),
    ],
)
def test_the_python_visual_servo_task_refuses_what_a_file_refuses(
    keyword: str, value: float, message: str
) -> None:
    """Checked before the cameras are looked for: the numbers' ranges are the declaration's."""
    from wbcf.errors import WbcfError
    from wbcf.graph.vision import visual_servo_task

    with pytest.raises(WbcfError) as error:
        visual_servo_task("tool", "rig", **{keyword: value})
    assert message in str(error.value)


_AWAY = (2 * np.array(EYE) - np.array(GOAL_MARKER)).round(4).tolist()
_SIDE = (
    (
        np.array(EYE)
        + pin.exp3(np.array([0.0, 0.0, math.radians(40.0)]))
        @ (np.array(GOAL_MARKER) - np.array(EYE))
    )
    .round(4)
    .tolist()
)


@pytest.mark.parametrize(
    ("look_at", "why"),
    [
        (_AWAY, "behind the left camera"),  # looking away from the workspace
        (_SIDE, "outside the left image"),  # looking 40° to the side
    ],
)
def test_a_camera_that_cannot_see_the_workspace_is_refused_at_load(
    look_at: list[float], why: str
) -> None:
    """The tool marker at q0 and at the goal must project inside both images, in front."""
    bad = graph_text(REGULATION).replace(f"look_at: {GOAL_MARKER}", f"look_at: {look_at}", 1)
    problems = _problems(bad)
    assert problems and all(p.field == "cameras.rig" for p in problems), problems
    messages = [p.message for p in problems]
    assert any("cannot see marker 'tool' at q0" in m and why in m for m in messages), messages
    assert any("at the goal (visual.yaml:" in m for m in messages), messages
    assert problems[0].location is not None
    assert problems[0].location.line == _line_of(bad, "    eye:")  # the camera's mapping


def test_a_short_regulation_through_the_rendered_sensor(tmp_path: Path) -> None:
    """The same graph with the rendered sensor (MuJoCo images of both cameras, ArUco
    detection) for 2 s: the marker is detected in every frame after the first, and the
    servo brings it from 0.36 m to a fraction of that, as the analytic sensor does.

    Measured: 0.356 m -> 0.093 m in 2 s, the analytic sensor's run within 0.4 mm of it."""
    pytest.importorskip("cv2")
    rendered = run(graph_text(REGULATION, sensor="rendered", duration="2 s"))
    analytic = run(graph_text(REGULATION, duration="2 s"))
    for result in (rendered, analytic):
        assert result.outcome == "failure" and "max_duration" in result.reason
    assert rendered.vision["vs/marker_seen"][100:].all()
    goal = goal_marker_pose().translation
    start = np.linalg.norm(marker_poses(rendered)[0][0] - goal)
    end = np.linalg.norm(marker_poses(rendered)[0][-1] - goal)
    end_analytic = np.linalg.norm(marker_poses(analytic)[0][-1] - goal)
    assert start > 0.3 and end < 0.5 * start, (start, end)
    assert abs(end - end_analytic) < 5e-3, (end, end_analytic)
    # what `wbcf run --out` writes: the visual signals in log.npz, the visual plot
    analytic.save(tmp_path)
    saved = np.load(tmp_path / "log.npz")
    np.testing.assert_array_equal(
        saved["vision/vs/visual_error"], analytic.vision["vs/visual_error"]
    )
    assert saved["vision/vs/visual_error"].shape == (len(analytic.log.t), 6)
    from wbcf.plots import plot_graph_run

    png = plot_graph_run(analytic, analytic.robot, tmp_path / "run.png", "flange")
    assert png.stat().st_size > 20_000


def _with_values(text: str, values: str) -> str:
    return text.replace("\ncameras:\n", f"\nvalues:\n{values}\ncameras:\n", 1)


def test_cameras_and_markers_read_the_graphs_values() -> None:
    """A ${name} in cameras: or markers: reads values: (and --set), checked against the
    parameter it gives like any other use; a value stored during a run is refused there."""
    text = graph_text(REGULATION)
    text = text.replace("    noise: 0.0\n", "    noise: ${noise}\n    baseline: ${base}\n", 1)
    text = text.replace("{size: 8 cm, frame: flange,", "{size: '${side}', frame: flange,", 1)
    text = _with_values(text, "  noise: 0.4\n  base: 30 cm\n  side: 6 cm")
    graph = load_graph(text=text, path="visual.yaml")
    rig, tool = graph.vision.cameras["rig"], graph.vision.markers["tool"]
    assert rig.params["noise"] == pytest.approx(0.4)
    assert rig.params["baseline"] == pytest.approx(0.3)
    assert tool.size == pytest.approx(0.06)
    graph = load_graph(text=text, path="visual.yaml", sets=["values.noise=0.1"])
    assert graph.vision.cameras["rig"].params["noise"] == pytest.approx(0.1)

    # a value the parameter cannot take: located where it is read, naming the value
    problems = _problems(text.replace("  base: 30 cm", "  base: -30 cm", 1))
    assert len(problems) == 1, problems
    assert problems[0].field.endswith("baseline"), problems
    assert "values.base" in problems[0].message and "out of range" in problems[0].message
    assert problems[0].location is not None
    assert problems[0].location.line == _line_of(text, "baseline: ${base}")
    # a name that is not a constant of values:
    problems = _problems(text.replace("${noise}", "${nois}", 1))
    assert len(problems) == 1, problems
    assert problems[0].field.endswith("noise") and "${nois}" in problems[0].message, problems


# ------------------------------------------------------------------ the orthogonal rig
#: tests/graphs/vision/orthogonal.yaml: four cameras on a 2 m ring around the workspace; a
#: ball hides camera 0 for t in [1, 2) s, two balls hide cameras 1 and 3 for t in [2.5, 3) s.
ORTHOGONAL = Path(__file__).parent / "graphs" / "vision" / "orthogonal.yaml"
HIDDEN_0, HIDDEN_13 = (1.0, 2.0), (2.5, 3.0)
#: the marker's corners 12 cm beyond the flange on its axis (tool_marker's frame: the flange's)
ORTHOGONAL_PLACEMENT = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.12]))
FRAME = 1 / 30


def _flange_poses(result: RunResult, placement: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    robot = result.robot
    assert robot is not None
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("flange")
    positions, rotations = [], []
    for q in result.log.q:
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid] * placement
        positions.append(np.array(T.translation))
        rotations.append(np.array(T.rotation))
    return np.asarray(positions), np.asarray(rotations)


def _orthogonal_python_run(duration: float) -> np.ndarray:
    """The file's run in ten lines of Python: the rig, its sensor (the balls given by time),
    a tracker of the located pose, the task, the same stack; the marker's positions."""
    import dataclasses

    import wbcf
    from wbcf.constraints import JointLimits
    from wbcf.tasks import VisualServoTask
    from wbcf.vision import (
        FeatureTracker,
        Marker,
        PinholeCamera,
        SlidingGains,
        SphereObstacle,
        look_at,
        make_scheme,
    )
    from wbcf.vision.orthogonal import OrthogonalRig, OrthogonalSensor
    from wbcf.vision.scenario import VIRTUAL, StackServo, VisionScene, simulate

    graph = load_graph(ORTHOGONAL)
    spec = graph.vision.cameras["ring"]
    poses = [look_at(v["eye"], v["look_at"]) for v in spec.views]
    rig = OrthogonalRig([PinholeCamera(800.0, 800.0, 319.5, 239.5)] * 4, poses, spec.origin)
    marker = Marker("tool", 0.08, "flange", ORTHOGONAL_PLACEMENT)
    scene = dataclasses.replace(VisionScene.create(poses[0]), marker=marker)
    sensor = OrthogonalSensor(rig, [marker], plant=scene.plant)
    balls = [(o, SphereObstacle(o["center"], o["radius"])) for o in spec.occluders]

    def hide(tick: int, t: float, plant: object) -> None:
        sensor.obstacles = tuple(b for o, b in balls if o["start"] <= t < o["end"])

    scheme = make_scheme("6dvs", scene.rig, marker, virtual=VIRTUAL)
    tracker = FeatureTracker(scheme, marker, R_base_to_left=poses[0].rotation.T, refine=False)
    task = VisualServoTask(tracker, gains=SlidingGains(kp=2.0, k1=0.5, kv=10.0, hold_kd=25.0))
    goal = pin.SE3(pin.rpy.rpyToMatrix(*GOAL[1]), np.array(GOAL[0])) * ORTHOGONAL_PLACEMENT
    task.set_target_pose(poses[0].inverse() * goal)
    controller = wbcf.Controller(scene.robot, wbcf.Stack(JointLimits(), task), "nullspace", 0.002)
    log = simulate(
        scene, StackServo(controller, task), sensor, duration, q0=np.array(Q0), on_tick=hide
    )
    return np.asarray(log.position)


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_the_orthogonal_rig_regulates_and_another_pair_takes_over(solver: str) -> None:
    """6DVS from the pose the four-camera rig locates (§4.2.3): the pair (0, 3) locates the
    marker until a ball hides camera 0; from the next frame delivered the pair (2, 1) does,
    without a held tick (noise-free pixels: the located pose is the same whatever the pair);
    with cameras 1 and 3 hidden no orthogonal pair is left (0 and 2 face each other): the
    task holds, target_lost takes the graph to 'hold', the tool stops (< 1 mm/s 0.3 s
    later), and when the balls are gone the pair (0, 3) is taken again and the regulation
    ends on its visual condition, the true marker < 1 mm and 0.01 rad from its goal. The same
    run in Python (OrthogonalRig, OrthogonalSensor, FeatureTracker, VisualServoTask) ends at
    the same place.

    Measured (nullspace): pair (2, 1) from 1.034 s, no pair 2.568-3.068 s, 'hold' 2.67-3.17 s,
    0.05 mm/s at 2.8 s, success at 5.47 s."""
    result = GraphRunner(load_graph(ORTHOGONAL, sets=[f"solver={solver}"])).run()
    assert result.outcome == "success", result.reason
    assert [v.name for v in result.visits] == ["servo", "hold", "servo"]
    hold = result.visits[1]
    assert HIDDEN_13[0] < hold.start <= HIDDEN_13[0] + 0.1 + 2 * FRAME + 0.01, hold.start
    assert HIDDEN_13[1] < hold.end <= HIDDEN_13[1] + 0.1 + 2 * FRAME + 0.01, hold.end
    t = np.asarray(result.log.t)
    pair = result.vision["vs/pair"]
    holding = result.vision["vs/holding"].astype(bool)

    def during(a: float, b: float) -> np.ndarray:
        return (t >= a + 2 * FRAME + 0.004) & (t < b)  # a frame late, at most one more to come

    np.testing.assert_array_equal(pair[during(0.0, HIDDEN_0[0])], [[0, 3]] * during(0.0, 1.0).sum())
    in_2_1 = during(*HIDDEN_0) | during(HIDDEN_0[1], HIDDEN_13[0])
    np.testing.assert_array_equal(pair[in_2_1], [[2, 1]] * in_2_1.sum())
    assert np.isnan(pair[during(*HIDDEN_13)]).all() and holding[during(*HIDDEN_13)].all()
    assert not holding[(t > 0.1) & (t < HIDDEN_13[0] + FRAME)].any()  # the take-over: no hold
    np.testing.assert_array_equal(
        pair[t > HIDDEN_13[1] + 2 * FRAME], [[0, 3]] * (t > 3.0 + 2 * FRAME).sum()
    )

    position, rotation = _flange_poses(result, ORTHOGONAL_PLACEMENT)
    speed = np.linalg.norm(np.diff(position, axis=0), axis=1) / 0.002
    assert speed[(t[:-1] > HIDDEN_0[0]) & (t[:-1] < HIDDEN_0[0] + 0.2)].min() > 0.05  # moving
    still = (t[:-1] >= HIDDEN_13[0] + 0.3) & (t[:-1] < HIDDEN_13[1])
    assert speed[still].max() < 1e-3, speed[still].max()
    goal = pin.SE3(pin.rpy.rpyToMatrix(*GOAL[1]), np.array(GOAL[0])) * ORTHOGONAL_PLACEMENT
    error = np.linalg.norm(position[-1] - goal.translation)
    angle = np.linalg.norm(pin.log3(rotation[-1] @ goal.rotation.T))
    assert np.linalg.norm(position[0] - goal.translation) > 0.3
    assert error < 1e-3 and angle < 0.01, (error, angle)
    np.testing.assert_allclose(
        result.vision["vs/cartesian_error"][-1, :3], position[-1] - goal.translation, atol=1e-9
    )
    if solver == "nullspace":
        python = _orthogonal_python_run(result.duration)
        np.testing.assert_allclose(python[-1], position[-1], atol=1e-4)


_RING = ORTHOGONAL.read_text()
_CAMERA_1 = "- {eye: [-1.256, 0.895, 0.581], look_at: [0.158, -0.519, 0.581]}"
_CAMERA_2 = "- {eye: [-1.256, -1.933, 0.581], look_at: [0.158, -0.519, 0.581]}"


@pytest.mark.parametrize(
    ("old", "new", "field", "message"),
    [
        # camera 2 looking 0.2 m up at 2 m: tilted 5.71°, its image's v axis no longer vertical
        (
            _CAMERA_2,
            _CAMERA_2.replace("0.581]}", "0.781]}"),
            "cameras.ring.cameras[2]",
            "camera 2 of 'ring' is orthogonal to no other (tolerance 1.00°): 45.34° from "
            "camera 0, 5.71° from camera 1, 2.86° from camera 3",
        ),
        # camera 1 moved 3 m to its left (still orthogonal): the workspace is out of its image
        (
            _CAMERA_1,
            "- {eye: [-4.256, -2.105, 0.581], look_at: [-2.842, -3.519, 0.581]}",
            "cameras.ring.cameras[1]",
            "camera 1 of 'ring' cannot see the workspace: marker 'tool' at q0 (visual.yaml:",
        ),
        ("    fx: 800\n", "    fx: .nan\n", "cameras.ring.fx", "expected a finite number"),
        (
            _CAMERA_2,
            _CAMERA_2.replace("0.581]}", "0.581], fy: .inf}"),
            "cameras.ring.cameras[2].fy",
            "expected a finite number, got inf",
        ),
        (
            "    noise: 0.0\n",
            "    noise: 0.0\n    origin: [3, 3, 0.581]\n",
            "cameras.ring.origin",
            "the origin of O_v [3.0, 3.0, 0.581] is not in front of cameras 0 and 3",
        ),
        (
            "{eye: [1.572, 0.895, 0.581],",
            "{zoom: 2, eye: [1.572, 0.895, 0.581],",
            "cameras.ring.cameras[0].zoom",
            "its parameters are: ['cx', 'cy', 'eye', 'fx', 'fy', 'height', 'look_at', 'up', ",
        ),
        (
            "    fy: 800\n",
            "    fy: 800\n    baseline: 0.25\n",
            "cameras.ring.baseline",
            "unknown parameter of camera 'orthogonal'; its parameters are: ['cameras', 'cx',",
        ),
        (
            "{target_lost: {task: vs, dwell: 0.1 s}}",
            "{rig_moved: {camera: ring}}",
            "rig_moved.camera",
            "camera 'ring' is an orthogonal rig, calibrated in the world: it has no online "
            "rotation estimate",
        ),
    ],
)
def test_bad_orthogonal_rigs_are_located(old: str, new: str, field: str, message: str) -> None:
    """A non-orthogonal placement, a camera that cannot see the workspace, intrinsics that are
    not finite, an origin of O_v behind a camera, unknown names (the valid ones listed): one
    problem each, at the line written."""
    text = _RING
    assert old in text, old
    bad = text.replace(old, new, 1)
    problems = _problems(bad)
    assert len(problems) == 1, problems
    (problem,) = problems
    assert problem.field.endswith(field), problem
    assert message in problem.message, problem
    assert problem.location is not None and problem.location.file == "visual.yaml"
    assert problem.location.line == _line_of(bad, new.strip().splitlines()[-1]), problem


@pytest.mark.parametrize(
    ("old", "new"), [("scheme: 6dvs", "scheme: ibvs"), ("scheme: 6dvs", "scheme: 2.5d")]
)
def test_an_orthogonal_rig_drives_only_the_schemes_of_a_located_pose(old: str, new: str) -> None:
    """IBVS and 2½D need a stereo rig's pixels: refused in the file (each phase's task,
    the valid schemes listed) and by the Python API."""
    problems = _problems(_RING.replace(old, new, 1))
    assert [p.field for p in problems] == [
        "phases.servo.stack[1].scheme",
        "phases.hold.stack[1].scheme",
    ]
    assert all("its schemes are ['6dvs', 'pbvs']" in p.message for p in problems), problems
    from wbcf.errors import ConfigurationError
    from wbcf.graph.model import Context
    from wbcf.graph.vision import visual_servo_task

    graph = load_graph(ORTHOGONAL)
    runner = GraphRunner(graph)
    vision = graph.vision.runtime(runner, Context(robot=runner.robot, dt=graph.control_dt))
    with pytest.raises(ConfigurationError, match=r"its schemes are \['6dvs', 'pbvs'\]"):
        visual_servo_task("tool", "ring", new.split()[-1], GOAL[0], GOAL[1], vision=vision)
    assert visual_servo_task("tool", "ring", "pbvs", GOAL[0], GOAL[1], vision=vision).dim == 6


def test_the_python_orthogonal_rig_refuses_what_a_file_refuses() -> None:
    """The same placements through wbcf.vision: the tilted camera is refused with the file's
    figures (one computation of the orthogonality, mirrored without pinocchio at load), the
    non-finite focal length by the camera."""
    from wbcf.errors import ConfigurationError
    from wbcf.vision import PinholeCamera, look_at
    from wbcf.vision.orthogonal import OrthogonalRig

    spec = load_graph(ORTHOGONAL).vision.cameras["ring"]
    poses = [look_at(v["eye"], v["look_at"]) for v in spec.views]
    camera = PinholeCamera(800.0, 800.0, 319.5, 239.5)
    rig = OrthogonalRig([camera] * 4, poses, spec.origin)
    assert sorted(rig.pairs) == sorted(spec.pairs) == [(0, 3), (1, 0), (2, 1), (3, 2)]
    tilted = [*poses]
    tilted[2] = look_at(spec.views[2]["eye"], spec.views[2]["look_at"] + np.array([0, 0, 0.2]))
    with pytest.raises(ConfigurationError) as error:
        OrthogonalRig([camera] * 4, tilted, spec.origin)
    assert (
        "camera 2 is orthogonal to no other (tolerance 1.00°): 45.34° from camera 0, 5.71° from "
        "camera 1, 2.86° from camera 3" in str(error.value)
    )
    with pytest.raises(ConfigurationError, match="not in front of both"):
        OrthogonalRig([camera] * 4, poses, origin=[3.0, 3.0, 0.581])
    with pytest.raises(ConfigurationError, match=r"fx \[px\] must be finite and > 0, got nan"):
        PinholeCamera(math.nan, 800.0, 319.5, 239.5)


# ------------------------------------------------------------------ the schemes of chapter 6
#: tests/graphs/vision/schemes.yaml: §5.6.2's regulation (the scene above), kp = 2 /s.
SCHEMES = Path(__file__).parent / "graphs" / "vision" / "schemes.yaml"


@functools.cache
def _python_scheme_run(scheme: str, duration: float, solver: str) -> tuple[np.ndarray, np.ndarray]:
    """The graph's task in Python: make_scheme, the tracker, the task, the same stack, solver
    and sensor through wbcf.vision.scenario.simulate; the marker's positions and rotations."""
    import wbcf
    from wbcf.constraints import JointLimits
    from wbcf.tasks import VisualServoTask
    from wbcf.vision import FeatureTracker, SlidingGains, make_scheme
    from wbcf.vision.scenario import VIRTUAL, StackServo, VisionScene, rig_facing, simulate

    scene = VisionScene.create(rig_facing(goal_marker_pose(), distance=1.4, lift=0.3))
    features = make_scheme(scheme, scene.rig, scene.marker, virtual=VIRTUAL)
    R = scene.transform_left_to_world.rotation.T
    tracker = FeatureTracker(features, scene.marker, R_base_to_left=R)
    task = VisualServoTask(tracker, gains=SlidingGains(kp=2.0, k1=0.5, kv=10.0))
    task.set_target_pose(scene.pose_in_left(goal_marker_pose()))
    controller = wbcf.Controller(scene.robot, wbcf.Stack(JointLimits(), task), solver, 0.002)
    log = simulate(scene, StackServo(controller, task), scene.sensor(), duration, q0=np.array(Q0))
    return np.asarray(log.position), np.asarray(log.rotation)


@pytest.mark.parametrize(
    ("scheme", "solver"),
    [
        *(
            (scheme, solver)
            for scheme in ("pbvs", "ibvs", "2.5d")
            for solver in ("nullspace", "hqp")
        ),
        ("ibvs-left", "nullspace"),
    ],
)
def test_a_graph_regulates_with_the_schemes_of_chapter_6(scheme: str, solver: str) -> None:
    """IBVS (stereo, and the left camera's), PBVS and 2½D through a task-graph file, both
    solvers: the graph ends on its visual condition (1 mm, 0.01 rad for 0.2 s) within 5 s,
    the true marker then < 1 mm and < 0.05° from its goal, the marker seen all along; the
    Python run of the scheme (make_scheme, the same task, stack, solver and sensor) is at the
    same place at the same time (1e-4 m; IBVS's 16 rows for 6 joints are solved in the
    least-squares sense, differently by the two solvers: its hqp run ends 0.12 mm from the
    Python nullspace run). What tells them apart here: PBVS regulates the marker centre's
    position, which goes straight to the goal (< 0.2 mm off the start-goal chord);
    2½D regulates a corner's image point and depth (Malis' reference point, corner 0), so
    the centre's path bends while the marker turns (> 1 mm off).

    Measured (nullspace): success at 4.29 s (PBVS), 4.34 (IBVS), 4.36 (2½D), 4.34 (left
    IBVS); final 0.70, 0.67, 0.70, 0.71 mm, 0.038, 0.027, 0.034, 0.038°; the centre's largest
    distance off the chord PBVS 0.06 mm, IBVS 0.39 mm, 2½D 1.96 mm (6DVS 0.10 mm)."""
    graph = load_graph(SCHEMES, sets=[f"phases.servo.stack[1].scheme={scheme}", f"solver={solver}"])
    result = GraphRunner(graph).run()
    assert result.outcome == "success", result.reason
    assert 3.0 < result.duration < 5.0, result.duration
    position, rotation = marker_poses(result)
    goal = goal_marker_pose()
    error = np.linalg.norm(position[-1] - goal.translation)
    angle = np.degrees(np.linalg.norm(pin.log3(rotation[-1] @ goal.rotation.T)))
    assert np.linalg.norm(position[0] - goal.translation) > 0.3
    assert error < 1e-3 and angle < 0.05, (error, angle)
    assert result.vision["vs/marker_seen"][100:].all()
    assert not result.vision["vs/holding"][100:].any()
    from wbcf.vision.scenario import path_straightness

    deviation, _ = path_straightness(position)
    if scheme == "pbvs":
        assert deviation < 2e-4, deviation
    elif scheme == "2.5d":
        assert deviation > 1e-3, deviation
    python_position, python_rotation = _python_scheme_run(scheme, result.duration, solver)
    np.testing.assert_allclose(python_position[-1], position[-1], atol=1e-4)
    R = python_rotation[-1] @ rotation[-1].T
    assert np.linalg.norm(pin.log3(R)) < 1e-3


#: A plate (a scene body) 15 cm below the goal, its marker the visual target; the offset puts
#: the tool's marker on §5.6.2's goal. (Not a file of tests/graphs/: the fuzzer mutates those,
#: and an inline MJCF scene is read when the run starts, not when the file loads.)
SCENE_TARGET = """\
name: scene_target
robot: tx90
solver: nullspace
max_duration: 5 s
q0: [2.08905717, -0.33237776, -1.6752022, -2.02672348, 0.2187634, -0.94398867]
start: servo
scene: |
  <mujoco model="plate">
    <worldbody>
      <light name="sun" pos="0.5 -1 3" dir="-0.2 0.3 -1" directional="true"/>
      <geom name="floor" type="plane" size="3 3 0.05" rgba="0.3 0.33 0.37 1"/>
      <body name="plate" pos="0.053936 -0.623163 0.380381"
            quat="0.540041 0.017009 0.670684 0.508182">
        <geom name="plate" type="box" size="0.06 0.06 0.004" rgba="0.9 0.9 0.9 1"/>
      </body>
    </worldbody>
  </mujoco>
cameras:
  rig: {eye: [1.09673908, 0.30942126, 0.97068128], look_at: [0.05838616, -0.61918341, 0.5309796]}
markers:
  tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}
  plate: {size: 8 cm, body: plate, position: [0, 0, 0.006]}   # 2 mm off the plate's face
phases:
  servo:
    stack:
      - {type: joint_limits}
      - {type: visual_servo, name: vs, marker: tool, camera: rig, kp: 2, target: plate,
         offset_position: [-0.106066, 0.105005, 0.014968]}
    transitions:
      - when: {visual_error_below: {task: vs, position: 1 mm, rotation: 0.01 rad, dwell: 0.2 s}}
        to: success
"""


def test_a_marker_on_a_scene_body_is_the_visual_target() -> None:
    """``target: plate`` with the marker on the scene's body ``plate``: the sensor reads the
    plate's pose from the plant (MuJoCo body) every frame, the desired features come from the
    marker it sees there, and the tool's marker reaches the goal the offset puts it on: the
    graph ends on its visual condition within 5 s, the true marker < 1 mm and 0.05° from the
    goal; noise-free, the desired pose the task aims at is the goal itself (the recorded
    Cartesian error equals the truth's to 1e-9 m); the plate seen in every frame.

    Measured: success at 4.29 s, 0.70 mm and 0.039° from the goal (the fixed goal's run of
    schemes.yaml with 6DVS ends at the same place)."""
    graph = load_graph(text=SCENE_TARGET, path="scene_target.yaml")
    plate = graph.vision.markers["plate"]
    assert plate.body == "plate" and plate.frame is None
    result = GraphRunner(graph).run()
    assert result.outcome == "success", result.reason
    assert result.duration < 5.0
    position, rotation = marker_poses(result)
    goal = goal_marker_pose()
    assert np.linalg.norm(position[0] - goal.translation) > 0.3
    error = np.linalg.norm(position[-1] - goal.translation)
    angle = np.degrees(np.linalg.norm(pin.log3(rotation[-1] @ goal.rotation.T)))
    assert error < 1e-3 and angle < 0.05, (error, angle)
    cartesian = result.vision["vs/cartesian_error"]
    np.testing.assert_allclose(cartesian[-1, :3], position[-1] - goal.translation, atol=1e-6)
    assert result.vision["vs/target_seen"][100:].all()
    assert not result.vision["vs/holding"][100:].any()
