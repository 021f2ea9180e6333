"""apps/hri_tracking.yaml (dissertation §7.3.2, §7.5): the tool's marker follows the marker a
person carries, 0.2 m from it along the base y axis, through the stereo rig; the hand is hidden
for a second, the rig is moved once, the hand comes at the robot.

Every figure is recomputed here from the run's log (the joint positions: the tool marker's
true pose by the robot's kinematics), the scene's own definition of the person's path (the
hand marker's true pose), the sensor's record of what it saw, and a collision world of the
test's own placed at the true poses; the app's metrics are checked against them.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.collision import CollisionModel
from wbcf.graph import load_graph
from wbcf.graph.runner import GraphRunner, RunResult

APP = Path(__file__).resolve().parents[1] / "apps" / "hri_tracking.yaml"
SCENE = Path(__file__).resolve().parents[1] / "models" / "scenes" / "hri_cell.xml"

#: What the file says (checked below against the loaded graph).
OCCLUDED = (7.0, 8.0)
RIG_MOVED = 9.3
CLOSE = (12.6, 14.1)  # the hand comes at the robot and pauses (moves[4])
NEAR_TABLE = (15.6, 17.1)  # the hand's pause above the table (moves[5])
SAFETY, BAND = 0.05, 0.2
OFFSET_BASE = np.array([0.0, 0.2, 0.0])  # the tool marker from the hand marker, base axes
TOOL = pin.SE3(pin.rpy.rpyToMatrix(-math.pi / 2, 0, 0), np.array([0, 0.1, -0.03]))
HAND = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.07]))


@functools.cache
def run(solver: str) -> RunResult:
    return GraphRunner(load_graph(path=APP), solver=solver).run()


def truth(result: RunResult) -> dict[str, np.ndarray]:
    """Per tick (at the tick's start): the tool marker's true position (kinematics of log.q)
    and rotation, the desired one (the hand marker by the scene's path, plus the offset)."""
    graph = load_graph(path=APP)
    person = graph.scene_builder.person
    robot = result.robot
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("flange")
    t = np.asarray(result.log.t)
    tool, desired, angle = [], [], []
    for tk, q in zip(t, result.log.q, strict=True):
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid] * TOOL
        H = person.poses(float(tk))["hand"] * HAND
        tool.append(np.array(T.translation))
        desired.append(H.translation + OFFSET_BASE)
        angle.append(np.linalg.norm(pin.log3(T.rotation @ H.rotation.T)))
    tool, desired = np.asarray(tool), np.asarray(desired)
    return {
        "t": t,
        "tool": tool,
        "error": np.linalg.norm(tool - desired, axis=1),
        "angle": np.asarray(angle),
        "speed": np.r_[0.0, np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(t)],
    }


def test_the_file_and_the_nominal_scene() -> None:
    """The shipped scene is the generator's for the file's person; the events are where the
    docstring says; the offset is along the base y at the hand's start orientation."""
    graph = load_graph(path=APP)
    assert SCENE.read_text() == graph.scene_builder.xml
    rig = graph.vision.cameras["rig"]
    assert [(o["start"], o["end"]) for o in rig.occluders] == [OCCLUDED]
    assert rig.move["at"] == RIG_MOVED
    hand = graph.vision.markers["hand"]
    R = graph.scene_builder.person.path.rotations[0]
    offset = graph.values["offset"]
    np.testing.assert_allclose(R @ np.asarray(offset, dtype=float), OFFSET_BASE, atol=1e-6)
    assert hand.body == "hand"


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_tracking_with_occlusion_rig_move_and_the_arm_as_obstacle(solver: str) -> None:
    result = run(solver)
    assert result.outcome == "success", result.reason
    x = truth(result)
    t, error = x["t"], x["error"]
    vision = result.vision
    seen = vision["vs/target_seen"].astype(bool) & vision["vs/marker_seen"].astype(bool)
    # the occlusion (the file's interval) is what the sensor saw
    hidden = (t >= OCCLUDED[0] + 0.1) & (t < OCCLUDED[1])
    assert not seen[hidden].any() and seen[(t > 1.0) & (t < OCCLUDED[0])].all()

    # tracking: median < 1 cm while the target is seen (in the tracking phases, once the
    # tool has reached the target after the calibration and the re-estimation sweeps)
    phase = np.array([result.visits[i].name for i in result.phase_index])
    approach = np.zeros(t.shape, dtype=bool)
    for visit in result.visits:
        if visit.name == "track" and phase[np.searchsorted(t, visit.start) - 1] != "hold":
            under = t[(t >= visit.start) & (error < 0.01)]
            approach |= (t >= visit.start) & (t < under[0])
    tracking = seen & np.isin(phase, ["track", "hold"]) & ~approach
    assert approach.mean() < 0.2, approach.mean()
    median = float(np.median(error[tracking]))
    assert median < 0.01, median
    assert abs(result.metrics["tracking_error_median_mm"] - median * 1e3) < 0.5

    # the hold: < 1 mm/s from 0.3 s after the marker was hidden until it is seen again
    window = (t >= OCCLUDED[0] + 0.3) & (t < OCCLUDED[1])
    assert x["speed"][(t > OCCLUDED[0] - 0.5) & (t < OCCLUDED[0])].max() > 0.01  # it moved
    assert x["speed"][window].max() < 1e-3, x["speed"][window].max()
    names = [v.name for v in result.visits]
    assert "hold" in names and "reestimate" in names, names

    # the rig moved: detected, re-estimated (the robot sweeps), tracking resumed, the error
    # back under 1 cm within 3 s of the move
    moved = next(v for v in result.visits if v.name == "reestimate")
    assert RIG_MOVED < moved.start < RIG_MOVED + 0.3, moved.start
    resumed = result.visits[result.visits.index(moved) + 1]
    assert resumed.name == "track"
    back = t[(t >= resumed.start) & (error < 0.01)][0]
    assert back - RIG_MOVED < 3.0, back - RIG_MOVED
    rotation_error = np.degrees(vision["vs/rotation_error"])
    assert rotation_error[(t > RIG_MOVED) & (t < moved.start)].min() > 8.0  # stale: 10° off
    assert rotation_error[t > moved.end + 0.1].max() < 3.0

    # safety: joint limits, the q3 band, the distance to the person and the table
    q = np.asarray(result.log.q)
    model = result.robot.model
    assert (q > model.lowerPositionLimit).all() and (q < model.upperPositionLimit).all()
    assert np.abs(q[:, 2]).min() > BAND
    closest = _closest_distance(result)
    assert closest >= SAFETY - 1e-3, closest
    metrics = result.metrics
    assert metrics["obstacle_violations"] == 0 and metrics["contacts"] == 0
    assert abs(metrics["min_obstacle_distance_mm"] - closest * 1e3) < 2.0
    assert metrics["q3_band_violations"] == 0 and metrics["passed"], metrics


def _closest_distance(result: RunResult, every: int = 2) -> float:
    """The smallest robot-to-scene distance (the person at the scene's poses, the table) at
    every ``every``-th tick, from a collision world of the test's own."""
    graph = load_graph(path=APP)
    person = graph.scene_builder.person
    description = result.robot.description
    world = CollisionModel.from_description(
        description, influence_distance=0.2, self_collision=False
    )
    for name in [n for n in world.obstacles if n == "floor"]:
        world.remove_obstacle(name)
    robot = wbcf.Robot(description)
    offset = person.forearm_shift
    closest = math.inf
    for k in range(0, len(result.log.t), every):
        poses = person.poses(float(result.log.t[k]))
        for name, pose in poses.items():
            world.set_obstacle_pose(name, pose * offset if name == "forearm" else pose)
        q = result.log.q[k]
        robot.update(q, np.zeros_like(q))
        closest = min(closest, min(world.measure(robot).values(), default=math.inf))
    return closest


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "duration: 0.4, pause: 0.8}",
            "duration: -1, pause: 0.8}",
            "moves[1].duration: expected a number of seconds in [0.05, 60.0], got -1",
        ),
        (
            "to: [0.60, -0.12, 0.80]",
            "to: [0.60, 0.30, 0.80]",
            "m from the shoulder; the arm reaches [0.040, 0.655] m",
        ),
        ("rotate: [0, 0.25, 0], ", "rotate: [0, 0.25], ", "moves[0].rotate: expected 3 finite"),
        ("pause: 0.6}", "pause: 0.6, speed: 2}", "moves[6]: unknown keys ['speed']"),
    ],
)
def test_a_bad_move_is_located(old: str, new: str, message: str) -> None:
    from wbcf.graph.source import TaskGraphError

    text = APP.read_text()
    assert old in text
    with pytest.raises(TaskGraphError) as caught:
        load_graph(text=text.replace(old, new, 1), path="hri.yaml")
    (problem,) = caught.value.problems
    assert problem.field == "scene.moves" and message in problem.message, problem
    assert problem.location is not None and problem.location.file == "hri.yaml"
    moves = next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith("  moves:"))
    assert problem.location.line == moves + 1, problem  # the list (its first move)


def test_potential_fields_lose_the_global_task_where_the_constraints_act() -> None:
    """§7.5: the same run with the potential-field composition (7.1-7.9). Nothing gives the
    constraints priority: their forces are added to the task's torque. While the target is
    hidden the task holds still, but the fields go on pushing the robot (it drifts at
    21 mm/s, measured); when the hand comes at the robot the task's torque overpowers the
    repulsion and the safety distance is crossed (44.6 mm for 50 mm, measured). The
    hierarchy holds (0.03 mm/s) and keeps the distance (51.9 mm) on the same run.
    Elsewhere both track alike (median 5.05 mm hierarchy, 5.33 mm fields; 2.2 and 2.4 mm
    while the hand rests above the table, 10 cm above it: the fields' influence)."""
    hierarchy, fields = run("nullspace"), run("potential")
    assert fields.outcome == "success", fields.reason
    h, f = truth(hierarchy), truth(fields)
    t = f["t"]
    near = (t >= NEAR_TABLE[0]) & (t < NEAR_TABLE[1])
    close = (t >= CLOSE[0]) & (t < CLOSE[1])
    hidden = (t >= OCCLUDED[0] + 0.3) & (t < OCCLUDED[1])
    closest = (_closest_distance(hierarchy), _closest_distance(fields))
    figures = {
        "near_table_error_mm": [float(np.median(x["error"][near]) * 1e3) for x in (h, f)],
        "hand_close_error_max_mm": [float(x["error"][close].max() * 1e3) for x in (h, f)],
        "hold_speed_mm_s": [float(x["speed"][hidden].max() * 1e3) for x in (h, f)],
        "median_mm": [r.metrics["tracking_error_median_mm"] for r in (hierarchy, fields)],
        "closest_mm": [c * 1e3 for c in closest],
    }
    print("hierarchy vs potential fields:", figures)
    assert figures["hold_speed_mm_s"][0] < 1.0 < figures["hold_speed_mm_s"][1], figures
    assert closest[0] >= SAFETY - 1e-3 > closest[1], figures  # the fields let the hand in
    assert fields.metrics["obstacle_violations"] > 0 and hierarchy.metrics["passed"]
    assert not fields.metrics["passed"]


def test_a_run_ended_before_tracking_is_scored_not_passed_without_a_traceback() -> None:
    """``--set max_duration=0.3 s``: the run ends in the calibration phase, before the visual
    task ever saw the target (before: a KeyError on its visibility, and at 1.6 s an
    IndexError on the percentile of no tracked samples)."""
    graph = load_graph(path=APP, sets=["max_duration=0.3 s"])
    result = GraphRunner(graph).run()
    m = result.metrics
    assert result.duration == pytest.approx(0.3, abs=0.01)
    assert m["seen_fraction"] == 0.0 and m["losses"] == 0
    assert math.isnan(m["tracking_error_median_mm"]) and m["passed"] is False
    assert m["obstacle_violations"] == 0 and m["joint_limit_margin_rad"] > 0.0


def test_the_hand_path_position_alone_is_the_sampled_one() -> None:
    """The scene's check at load samples the hand's position in numpy alone (no rotations,
    no pinocchio); it is the position the run samples, at every 10 ms of the app's path."""
    graph = load_graph(path=APP)
    path = graph.scene_builder.person.path
    for t in np.arange(0.0, path.end + 0.5, 0.01):
        np.testing.assert_array_equal(path.position(float(t)), path.sample(float(t))[0])
