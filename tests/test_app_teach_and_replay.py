"""Teach and replay (§7.3.1, apps/teach_and_replay.yaml): a hand demonstration filmed by the
stereo rig, replayed by 6DVS with the tool's marker, on both solvers.

Everything is checked from the run's log against the truth computed here, not from the
application's score: the tool marker's true pose (forward kinematics of the logged joint
positions) against the demonstration's true marker pose at the same replay time (the
demonstration drawn again from the seed with the file's parameters), with the issue's
criteria (2 mm and 1° median, 5 mm and 3° max); the torques' roughness against the same
replay from noise-free recorded features; a short replay through the rendered sensor.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from wbcf.graph import load_graph
from wbcf.graph.runner import GraphRunner, RunResult
from wbcf.graph.source import TaskGraphError
from wbcf.vision import Marker, MarkerSensor
from wbcf.vision.recording import (
    Recording,
    Straight,
    local_quadratic,
    minimum_jerk,
    record,
    table_and_sphere,
)
from wbcf.vision.scenario import stereo_rig

APP = Path(__file__).resolve().parents[1] / "apps" / "teach_and_replay.yaml"
SEED = 1
#: The tool marker as the file places it on the flange (checked against the file below).
PLACEMENT = pin.SE3(pin.rpy.rpyToMatrix(-math.pi / 2, 0.0, 0.0), np.array([0.0, 0.1, -0.03]))
#: The file's demonstration parameters (its values; checked against the file below).
DEMONSTRATION = {"arc": math.radians(70), "turn": math.radians(25), "speed": 0.08}


def demonstration(seed: int = SEED) -> Any:
    return table_and_sphere(seed, **DEMONSTRATION)


def run(solver: str, sets: list[str] | None = None, seed: int = SEED) -> RunResult:
    graph = load_graph(APP, sets=sets)
    return GraphRunner(graph, solver=solver, seed=seed).run()


def tool_poses(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """The tool marker's true centre (N, 3) and rotation (N, 3, 3) at every tick."""
    robot = result.robot
    assert robot is not None
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId("flange")
    positions, rotations = [], []
    for q in result.log.q:
        pin.framesForwardKinematics(model, data, q)
        T = data.oMf[fid] * PLACEMENT
        positions.append(np.array(T.translation))
        rotations.append(np.array(T.rotation))
    return np.asarray(positions), np.asarray(rotations)


def replay_errors(result: RunResult, seed: int = SEED) -> dict[str, np.ndarray]:
    """Per tick of the replay (replay time within the demonstration): replay time [s],
    position error [m] and rotation error [rad] of the tool marker against the
    demonstration's marker at the same replay time."""
    demo = demonstration(seed)
    visit = next(v for v in result.visits if v.name == "replay")
    t = np.asarray(result.log.t)
    position, rotation = tool_poses(result)
    # the replay's clock starts at the first tick of the replay phase
    first = int(np.searchsorted(t, visit.start - 1e-9))
    tau = t - t[first]
    inside = (tau >= 0.0) & (tau <= demo.duration) & (t <= visit.end)
    p_err, r_err = [], []
    for k in np.flatnonzero(inside):
        truth = demo.pose(float(tau[k]))
        p_err.append(np.linalg.norm(position[k] - truth.translation))
        r_err.append(np.linalg.norm(pin.log3(rotation[k] @ np.asarray(truth.rotation).T)))
    return {
        "tau": tau[inside],
        "position": np.asarray(p_err),
        "rotation": np.asarray(r_err),
        "ticks": np.flatnonzero(inside),
    }


def roughness(result: RunResult, ticks: np.ndarray) -> float:
    """RMS of the commanded torques' second difference over dt² [N·m/s²] over these ticks."""
    tau = np.asarray(result.log.tau)[ticks]
    dt = result.log.t[1] - result.log.t[0]
    return float(np.sqrt(np.mean((np.diff(tau, n=2, axis=0) / dt**2) ** 2)))


def high_frequency_share(result: RunResult, ticks: np.ndarray, above: float = 5.0) -> float:
    """The share of the commanded torques' power (mean removed, per joint) above ``above`` Hz."""
    tau = np.asarray(result.log.tau)[ticks]
    tau = tau - tau.mean(axis=0)
    dt = result.log.t[1] - result.log.t[0]
    power = np.abs(np.fft.rfft(tau, axis=0)) ** 2
    f = np.fft.rfftfreq(len(tau), dt)
    return float(power[f > above].sum() / power.sum())


_RUNS: dict[tuple[str, str], RunResult] = {}


def cached(solver: str, variant: str = "") -> RunResult:
    key = (solver, variant)
    if key not in _RUNS:
        sets = {"": None, "noise_free": ["values.recording_noise=0"]}[variant]
        _RUNS[key] = run(solver, sets)
    return _RUNS[key]


# ---------------------------------------------------------------------------- the file
def test_the_file_gives_the_tool_marker_and_the_demonstration_this_test_recomputes() -> None:
    graph = load_graph(APP)
    spec = graph.vision.markers["tool"]
    assert spec.frame == "flange" and math.isclose(spec.size, 0.08)
    assert np.allclose(spec.placement.homogeneous, PLACEMENT.homogeneous)
    values = graph.values
    assert math.isclose(values["arc"], DEMONSTRATION["arc"])
    assert math.isclose(values["turn"], DEMONSTRATION["turn"])
    assert math.isclose(values["speed"], DEMONSTRATION["speed"])


# ---------------------------------------------------------------------------- the replay
@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_the_replay_reproduces_the_demonstration_within_2_mm_1_deg_median_5_mm_3_deg_max(
    solver: str,
) -> None:
    """The tool marker's true pose follows the demonstration's true pose over the whole
    replay (two lines, the lift onto the sphere, the curve over it) within the issue's
    criteria, though the recording has 0.3 px of noise and missed frames; the robot really
    moved along (its marker's path as long as the demonstration's, within 5 %)."""
    result = cached(solver)
    assert result.outcome == "success", result.reason
    demo = demonstration()
    errors = replay_errors(result)
    assert errors["tau"][-1] >= demo.duration - 0.01  # the whole demonstration was replayed
    median_p, max_p = np.median(errors["position"]), np.max(errors["position"])
    median_r, max_r = np.median(errors["rotation"]), np.max(errors["rotation"])
    assert median_p < 2e-3 and max_p < 5e-3, (median_p, max_p)
    assert median_r < math.radians(1) and max_r < math.radians(3), (median_r, max_r)
    position, _ = tool_poses(result)
    path = np.sum(np.linalg.norm(np.diff(position[errors["ticks"]], axis=0), axis=1))
    truth = np.array([demo.pose(t).translation for t in np.arange(0, demo.duration, 0.002)])
    length = np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1))
    assert length > 0.5 and abs(path - length) < 0.05 * length, (path, length)
    # the application's own score says the same (it is not what this test relies on)
    metrics = result.metrics
    assert abs(metrics["median_position_mm"] - 1e3 * median_p) < 0.1
    assert abs(metrics["max_rotation_deg"] - math.degrees(max_r)) < 0.1
    assert 0.0 < metrics["dropout_fraction"] < 0.2  # missed frames were held and bridged


def test_the_recorded_noise_does_not_chatter_in_the_torques() -> None:
    """The same replay from noise-free recorded features (the live measurement of the tool's
    marker keeps its 0.3 px): the recorded noise adds less than 10 % to the torques'
    second-difference RMS and to the share of their power above 5 Hz, and the noise-free
    replay is closer to the demonstration.

    Measured (seed 1, nullspace): 4.06e5 against 3.99e5 N·m/s² (+1.7 %), 2.36 % against
    2.28 % of the power above 5 Hz (what there is comes from the live measurement's frames);
    median 0.58 against 0.49 mm, max 3.9 against 1.6 mm."""
    noisy, clean = cached("nullspace"), cached("nullspace", "noise_free")
    assert noisy.outcome == "success" and clean.outcome == "success"
    errors_noisy, errors_clean = replay_errors(noisy), replay_errors(clean)
    a, b = errors_noisy["ticks"], errors_clean["ticks"]
    n = min(len(a), len(b))
    rough_noisy, rough_clean = roughness(noisy, a[:n]), roughness(clean, b[:n])
    share_noisy, share_clean = (
        high_frequency_share(noisy, a[:n]),
        high_frequency_share(clean, b[:n]),
    )
    assert rough_noisy < 1.1 * rough_clean, (rough_noisy, rough_clean)
    assert share_noisy < 1.1 * share_clean, (share_noisy, share_clean)
    assert np.median(errors_clean["position"]) < np.median(errors_noisy["position"])
    assert np.max(errors_clean["position"]) < np.max(errors_noisy["position"])


def test_a_short_replay_through_the_rendered_sensor_follows_the_demonstration() -> None:
    """MuJoCo renders both cameras, ArUco finds the tool's marker: from the recording's first
    pose (q0 there), the start of the replay (a rest and most of line 1, 2 s) stays within
    5 mm and 3° of the demonstration, and the rendered sensor saw the marker."""
    from wbcf.vision.scenario import inverse_kinematics

    graph = load_graph(APP)
    robot = GraphRunner(graph).robot
    start = demonstration().pose(0.0)
    q = inverse_kinematics(robot, Marker("tool", 0.08, "flange", PLACEMENT), start, graph.q0)
    sets = [
        "cameras.rig.sensor=rendered",
        "max_duration=3.5 s",
        f"q0={[round(float(x), 6) for x in q]}",
    ]
    result = run("nullspace", sets)
    assert [v.name for v in result.visits] == ["approach", "replay"], result.visits
    errors = replay_errors(result)
    assert errors["tau"][-1] > 1.5
    moved = demonstration().pose(float(errors["tau"][-1])).translation - start.translation
    assert np.linalg.norm(moved) > 0.05  # the demonstration moved meanwhile
    assert np.max(errors["position"]) < 5e-3, np.max(errors["position"])
    assert np.max(errors["rotation"]) < math.radians(3), np.max(errors["rotation"])
    assert np.mean(result.vision["teach/marker_seen"]) > 0.9


# ---------------------------------------------------------------------------- the recording
def test_minimum_jerk_rests_at_both_ends_and_is_symmetric() -> None:
    u = np.linspace(0.0, 1.0, 1001)
    s = minimum_jerk(u)
    ds, dds = np.gradient(s, u), np.gradient(np.gradient(s, u), u)
    assert s[0] == 0.0 and s[-1] == 1.0 and np.all(np.diff(s) >= 0.0)
    assert abs(ds[0]) < 1e-2 and abs(ds[-1]) < 1e-2 and abs(dds[1]) < 0.1
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)
    assert abs(ds.max() - 1.875) < 1e-3


def test_the_demonstration_has_two_orthogonal_lines_on_the_table_and_a_curve_on_the_sphere() -> (
    None
):
    demo = demonstration(4)
    _table, sphere = demo.props
    lines = [s for s, n in zip(demo.segments, demo.names, strict=True) if n.startswith("line")]
    assert len(lines) == 2
    directions = []
    for line in lines:
        assert isinstance(line, Straight)
        d = np.asarray(line.end.translation - line.start.translation)
        assert abs(line.start.translation[2] - 0.3) < 1e-12 and abs(d[2]) < 1e-12
        directions.append(d / np.linalg.norm(d))
        turn = np.linalg.norm(pin.log3(line.start.rotation.T @ line.end.rotation))
        assert turn > math.radians(5)  # the marker turns while it slides
    assert abs(directions[0] @ directions[1]) < 1e-12
    starts = demo.starts
    k = demo.names.index("curve")
    for t in np.linspace(starts[k], starts[k] + demo.segments[k].duration, 20):
        pose = demo.pose(float(t))
        radial = pose.translation - sphere.center
        assert abs(np.linalg.norm(radial) - (sphere.size[0] + 0.002)) < 1e-9
        np.testing.assert_allclose(pose.rotation[:, 2], radial / np.linalg.norm(radial), atol=1e-9)
    # another seed draws another demonstration
    assert abs(demonstration(5).duration - demo.duration) > 1e-3


def test_the_recording_keeps_the_last_good_sample_where_the_marker_was_lost(tmp_path: Path) -> None:
    """Frames the detector missed, and a while the marker is hidden behind a ball, keep the
    last good sample, flagged; the others are the sensor's (noise included); the file
    round-trips."""
    from wbcf.vision.camera import look_at
    from wbcf.vision.sensor import SphereObstacle

    demo = demonstration()
    rig = stereo_rig()
    pose = look_at([1.69, -0.16, 1.16], [0.65, -0.16, 0.38])
    hand = Marker("hand", 0.08)
    k = demo.names.index("line 2")
    hidden_at = float(demo.starts[k] + 0.5 * demo.segments[k].duration)
    where = demo.pose(hidden_at).translation
    ball = SphereObstacle(where + 0.3 * (np.asarray(pose.translation) - where), 0.03)
    sensor = MarkerSensor(rig, [hand], pose, noise_px=0.3, rate=30.0, seed=3, obstacles=[ball])
    recording = record(demo, sensor, hand, miss_rate=0.05, seed=2)
    held = np.flatnonzero(~recording.fresh)
    assert 0.05 < recording.dropout_fraction < 0.6
    for k in held:
        assert np.array_equal(recording.pixels_left[k], recording.pixels_left[k - 1])
    t_hidden = recording.t[held]
    assert np.any(np.abs(t_hidden - hidden_at) < 0.05)  # the ball hid it
    fresh = np.flatnonzero(recording.fresh)
    exact = MarkerSensor(rig, [hand], pose).capture(
        float(recording.t[fresh[5]]), {"hand": demo.pose(float(recording.t[fresh[5]]))}
    )
    noise = recording.pixels_left[fresh[5]] - exact["hand"].pixels_left
    assert 0.0 < np.abs(noise).max() < 2.0
    again = Recording.load(recording.save(tmp_path / "demo.npz"))
    assert np.array_equal(again.pixels_right, recording.pixels_right)
    assert np.array_equal(again.fresh, recording.fresh)


def test_the_local_regression_is_exact_for_a_quadratic_and_bridges_a_gap() -> None:
    t = np.arange(0.0, 3.0, 1 / 30)
    y = np.column_stack((1.0 + 2.0 * t - 0.5 * t**2, np.sin(t)))
    weight = np.ones_like(t)
    weight[40:46] = 0.0  # 0.2 s missed
    grid = np.arange(0.0, 3.0, 0.01)
    fit = local_quadratic(t, y, weight, grid, 0.2)
    np.testing.assert_allclose(fit[:, 0], 1.0 + 2.0 * grid - 0.5 * grid**2, atol=1e-9)
    assert np.max(np.abs(fit[:, 1] - np.sin(grid))) < 2e-3


def test_a_teach_replay_naming_a_marker_or_camera_that_does_not_exist_is_located() -> None:
    text = APP.read_text().replace("    marker: tool\n", "    marker: hand\n", 1)
    with pytest.raises(TaskGraphError) as error:
        load_graph(text=text, path="teach.yaml")
    message = str(error.value)
    assert "teach.yaml:" in message and "marker 'hand' does not exist" in message
    assert "['tool']" in message
