"""Task graphs: the YAML layer checks everything first and runs phases in MuJoCo."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.graph import (
    ForceAbove,
    GraphRunner,
    Phase,
    TaskGraph,
    TaskGraphError,
    Timeout,
    Transition,
    load_graph,
)
from wbcf.graph.export import to_dot, to_mermaid
from wbcf.graph.units import UnitError, to_si
from wbcf.tasks import ContactForceTask, CylinderRimTask, PostureTask

GRAPHS = Path(__file__).parent / "graphs"
BROKEN = sorted((GRAPHS / "broken").glob("*.yaml"))


def test_quantities_carry_their_units() -> None:
    assert to_si("5 mm", "length") == pytest.approx(0.005)
    assert to_si("deg(30)", "angle") == pytest.approx(np.pi / 6)
    assert to_si("30 deg", "angle") == pytest.approx(np.pi / 6)
    assert to_si(0.3, "angle") == 0.3  # a plain number is SI: radians, never degrees
    assert to_si("50 ms", "time") == pytest.approx(0.05)
    for value, dimension in (
        ("5 N", "length"),
        ("30", "angle"),
        ("fast", "speed"),
        (float("nan"), "time"),
    ):
        with pytest.raises(UnitError):
            to_si(value, dimension)


@pytest.mark.parametrize("path", BROKEN, ids=[p.stem for p in BROKEN])
def test_broken_file_names_file_line_column_and_field(path: Path) -> None:
    expect = re.match(r"# expect: (\d+):(\d+) (\S+): (.*)", path.read_text().splitlines()[1])
    assert expect, "each broken file says what it expects on its second line"
    line, column, field, fragment = expect.groups()
    with pytest.raises(TaskGraphError) as error:
        load_graph(path)
    first = error.value.problems[0]
    assert first.location is not None and first.location.file.endswith(path.name)
    assert (first.location.line, first.location.column) == (int(line), int(column))
    assert first.field == field
    assert fragment in first.message
    assert f"{path.name}:{line}:{column}: {field}: " in str(error.value)


def test_at_least_20_broken_files() -> None:
    assert len(BROKEN) >= 20


def test_broken_files_print_one_clear_message_without_traceback() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "wbcf.cli", "validate", str(BROKEN[0])],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert BROKEN[0].name in result.stderr and "unknown type" in result.stderr


@pytest.mark.parametrize("path", BROKEN, ids=[p.stem for p in BROKEN])
def test_every_broken_file_is_one_message_from_the_command_line(path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from wbcf.cli import main

    expect = re.match(r"# expect: (\d+):(\d+) (\S+): ", path.read_text().splitlines()[1])
    assert expect
    line, column, field = expect.groups()
    for command in ("validate", "run", "graph"):
        assert main([command, str(path)]) == 2  # an uncaught exception would fail the test
        err = capsys.readouterr().err
        assert err.startswith("wbcf: error: ") and "Traceback" not in err
        assert f"{path.name}:{line}:{column}: {field}: " in err or (
            field == "(syntax)" and f"{path.name}:{line}:{column}" in err
        )


def test_valid_file_validates_and_exports() -> None:
    graph = load_graph(GRAPHS / "press.yaml")
    assert set(graph.phases) == {"approach", "hold"} and graph.start == "approach"
    mermaid, dot = to_mermaid(graph), to_dot(graph)
    assert "approach -->|" in mermaid and "| hold" in mermaid and "hold -->|" in mermaid
    assert '"approach" -> "hold"' in dot and '"hold" -> "success"' in dot


def test_set_overrides_a_value_and_is_checked() -> None:
    graph = load_graph(GRAPHS / "press.yaml", sets=["solver=nullspace", "max_duration=3"])
    assert graph.solver == "nullspace" and graph.max_duration == 3.0
    with pytest.raises(TaskGraphError, match="out of range"):
        load_graph(GRAPHS / "press.yaml", sets=["phases.hold.transitions[0].when.timeout.after=-1"])


def test_includes_and_merges(tmp_path: Path) -> None:
    (tmp_path / "safety.yaml").write_text(
        "[{type: joint_limits}, {type: torque_limits, scale: 0.9}]\n"
    )
    text = (
        (GRAPHS / "press.yaml")
        .read_text()
        .replace(
            "safety: &safety [{type: joint_limits}, {type: torque_limits}]",
            "safety: &safety !include safety.yaml",
        )
    )
    (tmp_path / "main.yaml").write_text(text)
    graph = load_graph(tmp_path / "main.yaml")
    assert graph.phases["approach"].transitions[0].to == "hold"
    (tmp_path / "bad.yaml").write_text("[{type: joint_limits, scale: 2}]\n")
    (tmp_path / "main2.yaml").write_text(text.replace("safety.yaml", "bad.yaml"))
    with pytest.raises(TaskGraphError) as error:
        load_graph(tmp_path / "main2.yaml")
    assert "bad.yaml:1:" in str(error.value)  # a problem inside an included file names that file


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_press_graph_runs_its_phases(solver: str, tmp_path: Path) -> None:
    graph = load_graph(GRAPHS / "press.yaml")
    result = GraphRunner(graph, solver=solver).run()
    assert result.outcome == "success", result.reason
    assert [v.name for v in result.visits] == ["approach", "hold"]
    # the contact was found at the table's height (0.45 m), the probe barely in it
    assert result.store["surface_z"] == pytest.approx(0.45, abs=5e-4)
    hold = result.visits[1]
    assert hold.end - hold.start == pytest.approx(1.0, abs=0.01)
    files = result.save(tmp_path)
    log = np.load(files[0])
    assert set(np.unique(log["phase_index"])) == {0, 1}
    assert "errors/press" in log.files


def test_python_api_does_what_the_file_does() -> None:
    """The same two phases, built from Python objects, give the same run as press.yaml."""
    q0 = np.array([0, 0.5, 1.5, 0, 1.1415927, 0])
    graph = TaskGraph(
        robot="tx90",
        tool="probe",
        scene="table",
        q0=q0,
        start="approach",
        max_duration=5.0,
        name="press",
    )
    graph.add(
        Phase(
            "approach",
            stack=lambda ctx: [
                [JointLimits(), TorqueLimits()],
                ContactForceTask(
                    "tool/tip", ctx.pose("tool/tip"), force=(-5.0,), name="press", dt=ctx.dt
                ),
                PostureTask(ctx.robot.q.copy()),
            ],
            transitions=[
                Transition(ForceAbove(4.0, dwell=0.05), "hold", {"surface_z": "tool/tip.z"}),
                Transition(Timeout(2.0), "failure"),
            ],
        )
    )
    graph.add(
        Phase(
            "hold",
            stack=lambda ctx: [
                [JointLimits(), TorqueLimits()],
                ContactForceTask(
                    "tool/tip", ctx.pose("tool/tip"), force=(-10.0,), name="press", dt=ctx.dt
                ),
            ],
            transitions=[Transition(Timeout(1.0), "success")],
        )
    )
    from_python = GraphRunner(graph).run()
    from_file = GraphRunner(load_graph(GRAPHS / "press.yaml")).run()
    assert from_python.outcome == from_file.outcome == "success"
    assert [round(v.end, 3) for v in from_python.visits] == [
        round(v.end, 3) for v in from_file.visits
    ]
    np.testing.assert_allclose(
        np.asarray(from_python.log.q), np.asarray(from_file.log.q), atol=1e-9
    )


def test_max_visits_ends_a_retry_loop_in_failure() -> None:
    q0 = np.array([0, 0.5, 1.5, 0, 1.1415927, 0])
    graph = TaskGraph(robot="tx90", q0=q0, start="a", max_duration=2.0)
    graph.add(
        Phase(
            "a",
            stack=lambda ctx: [PostureTask(q0)],
            transitions=[Transition(Timeout(0.1), "a")],
            max_visits=3,
        )
    )
    result = GraphRunner(graph).run()
    assert result.outcome == "failure" and "max_visits" in result.reason
    assert len(result.visits) == 3


def test_wbcf_run_writes_log_plot_and_summary(tmp_path: Path) -> None:
    from wbcf.cli import main

    assert (
        main(
            [
                "run",
                str(GRAPHS / "press.yaml"),
                "--out",
                str(tmp_path),
                "--quiet",
                "--solver",
                "hqp",
            ]
        )
        == 0
    )
    assert (tmp_path / "run.png").read_bytes()[:4] == b"\x89PNG"
    assert '"outcome": "success"' in (tmp_path / "summary.json").read_text()
    assert wbcf.__version__


def test_paths_velocity_and_acceleration_are_the_derivatives_of_their_offset() -> None:
    from wbcf.graph.paths import LinePath, RectanglePath, SpiralPath

    dt = 1e-4
    for make, times in (
        (lambda: SpiralPath(0.0005, 0.02, 0.015), (0.3, 1.1, 2.7)),
        (lambda: RectanglePath(np.array([0.2, 0.1]), 0.05), (0.3, 1.1, 2.7)),
        (lambda: LinePath(np.array([1.0, 1.0, 0.0]), 0.1, 0.05), (0.3, 1.1, 1.9)),
        # rounded corners and speed ramps: on the first ramp, a side, the first and the third
        # arc, the last ramp
        (
            lambda: RectanglePath(np.array([0.2, 0.1]), 0.03, corner_radius=0.01, ramp=0.5),
            (0.3, 3.0, 6.7, 16.8, 19.9),
        ),
    ):
        a, b, c = make(), make(), make()
        for t in times:
            p0, v0, _ = a.sample(t - dt)
            _, v1, _ = b.sample(t)
            p2, v2, _ = c.sample(t + dt)
            assert np.allclose((p2 - p0) / (2 * dt), v1, atol=1e-4 * max(1.0, norm(v1)))
            assert np.allclose((v2 - v0) / (2 * dt), b.sample(t)[2], rtol=2e-2, atol=2e-3)
    rounded = RectanglePath(np.array([0.2, 0.1]), 0.03, corner_radius=0.01, ramp=0.5)
    assert rounded.length == pytest.approx(0.6 - 6 * 0.01 + 1.5 * np.pi * 0.01)
    assert rounded.duration == pytest.approx(rounded.length / 0.03 + 0.5)
    assert norm(rounded.sample(0.0)[1]) == 0.0 and norm(rounded.sample(rounded.duration)[1]) == 0
    assert norm(rounded.sample(6.7)[2]) == pytest.approx(0.03**2 / 0.01, rel=1e-9)  # v² / r
    with pytest.raises(wbcf.ConfigurationError, match="corner_radius"):
        RectanglePath(np.array([0.2, 0.1]), 0.03, corner_radius=0.06)
    spiral = SpiralPath(0.0005, 0.02, 0.015, max_rate=2.0)
    spiral.sample(0.5)
    assert spiral.theta == pytest.approx(1.0, rel=1e-9)  # bounded near the centre


def test_rectangle_distance_equals_the_distance_to_its_sampled_outline() -> None:
    """RectanglePath.distance (exact: sides and quarter circles) against brute force over
    points of the loop sampled every 20 µm (their spacing bounds the difference), for tilted
    planes, sharp and rounded corners, points on, inside, outside and off the plane."""
    from wbcf.graph.paths import RectanglePath

    rng = np.random.default_rng(7)
    for radius in (0.0, 0.01, 0.05):
        for _ in range(2):
            normal = rng.normal(size=3)
            path = RectanglePath(np.array([0.2, 0.1]), 0.03, corner_radius=radius, normal=normal)
            outline = np.array([path.geometry(s)[0] for s in np.linspace(0.0, path.length, 20_000)])
            unit = normal / np.linalg.norm(normal)
            on = outline[rng.integers(len(outline), size=50)]
            points = np.concatenate(
                (on, rng.uniform(-0.05, 0.25, size=(200, 3)), [np.zeros(3), 0.3 * unit])
            )
            flat = points - np.outer(points @ unit, unit)
            brute = np.linalg.norm(flat[:, None] - outline[None], axis=2).min(axis=1)
            exact = path.distance(points)
            spacing = path.length / 20_000
            assert np.all(exact <= brute + 1e-12) and np.all(brute - exact <= spacing)
            assert np.all(exact[:50] < 1e-12 + spacing)  # on the outline
            assert exact[-1] == pytest.approx(exact[-2], abs=1e-12)  # off the plane: no matter


def norm(v: np.ndarray) -> float:
    return float(np.linalg.norm(v))


_SEARCH = """
name: resume
robot: tx90
tool: probe
scene: floor
q0: [0, 0.5, 1.5, 0, 1.1415927, 0]
start: circle
max_duration: 3 s
values: {pitch: 2 mm, speed: 20 mm/s, far: 8 mm}
phases:
  circle:
    max_visits: 4
    stack:
      - {type: position, name: tip, frame: tool/tip, kp: 400,
         path: {type: spiral, pitch: "${pitch}", speed: "${speed}", max_radius: 20 mm,
                resume: RESUME}}
      - {type: posture}
    transitions:
      - when: {timeout: {after: 0.3 s}}
        to: pause
  pause:
    stack:
      - {type: position, name: tip, frame: tool/tip, kp: 400}
      - {type: posture}
    transitions:
      - when: {not: {timeout: {after: 0.2 s}, dwell: 0.1 s}}
        to: circle
"""


@pytest.mark.parametrize("resume", [True, False])
def test_a_path_that_resumes_goes_on_where_its_phase_left_it(resume: bool) -> None:
    graph = load_graph(text=_SEARCH.replace("RESUME", str(resume).lower()))
    result = GraphRunner(graph, solver="hqp").run()
    assert result.outcome == "failure" and "max_visits" in result.reason
    names = [v.name for v in result.visits]
    assert names == ["circle", "pause"] * 4  # the fifth start of circle is one too many
    # `not (timeout 0.2 s)` holds at once: the pause lasts its dwell, 0.1 s
    pauses = [v.end - v.start for v in result.visits if v.name == "pause"]
    assert pauses == pytest.approx([0.1] * 4, abs=3e-3)
    # where each circle visit ended: farther and farther out on one spiral around the first
    # start (resume), or as far from its own start each time (a new spiral per visit)
    tip = _tip_positions(result)
    ticks = np.asarray(result.phase_index)
    circles = [k for k, v in enumerate(result.visits) if v.name == "circle"]
    first = tip[np.flatnonzero(ticks == 0)[0]]
    ends = []
    for k in circles:
        visit = np.flatnonzero(ticks == k)
        origin = first if resume else tip[visit[0]]
        ends.append(float(np.linalg.norm((tip[visit[-1]] - origin)[:2])))
    if resume:
        assert ends[0] < ends[1] < ends[2] < ends[3]
    else:
        assert ends == pytest.approx([ends[0]] * 4, abs=3e-4)


def _tip_positions(result) -> np.ndarray:  # type: ignore[no-untyped-def]
    robot = result.robot
    out = []
    for q in result.log.q:
        robot.update(q, np.zeros(robot.nv))
        out.append(robot.position("tool/tip").copy())
    return np.asarray(out)


def test_graph_values_sensor_filter_and_carried_force_integral() -> None:
    text = (GRAPHS / "press.yaml").read_text()
    text = text.replace(
        "max_duration: 5 s", "max_duration: 5 s\nsensor_cutoff: 50 Hz\nvalues: {push: [-10 N]}"
    )
    text = text.replace("force: [-10 N]", 'force: "${push}"')
    graph = load_graph(text=text)
    assert graph.values["push"].tolist() == [-10.0] and graph.sensor_cutoff == 50.0
    result = GraphRunner(graph).run()
    assert result.outcome == "success"
    wrench = np.asarray(result.log.wrench)
    hold = np.asarray(result.phase_index) == 1
    # the push reaches 10 N (±0.1) after half a second in hold
    t = np.asarray(result.log.t)[hold]
    late = t > t[0] + 0.5
    push = np.abs(wrench[hold, 2][late])
    assert np.all(np.abs(push - 10.0) < 0.1), (push.min(), push.max())


def test_low_pass_step_response() -> None:
    from wbcf.filters import LowPass

    f = LowPass(50.0, 0.002)
    alpha = 0.002 / (0.002 + 1 / (2 * np.pi * 50.0))
    f(np.zeros(6))
    out = [f(np.ones(6))[0] for _ in range(10)]
    assert out == pytest.approx([1 - (1 - alpha) ** (n + 1) for n in range(10)], rel=1e-12)


def test_contact_force_task_carries_its_integral_over_to_its_successor() -> None:
    import pinocchio as pin

    a = ContactForceTask("tool/tip", pin.SE3.Identity(), force=(-5.0,), integral_limit=2.0)
    b = ContactForceTask("tool/tip", pin.SE3.Identity(), force=(-10.0,), integral_limit=1.0)
    c = ContactForceTask("tool/tip", pin.SE3.Identity(), force_axes=("x", "z"), force=(0, -5))
    a.integral[:] = 1.5
    b.carry_over(a)
    c.carry_over(a)
    assert b.integral.tolist() == [1.0]  # within its own anti-windup bound
    assert c.integral.tolist() == [0.0, 0.0]  # other axes: nothing to take over


def test_task_errors_in_the_log_line_up_with_the_ticks() -> None:
    result = GraphRunner(load_graph(GRAPHS / "press.yaml")).run()
    n = len(result.log.t)
    posture = np.asarray(result.log.errors["posture"])
    assert posture.shape == (n,)
    # the posture task is only in the approach phase
    approach = np.asarray(result.phase_index) == 0
    assert np.all(np.isfinite(posture[approach])) and np.all(np.isnan(posture[~approach]))


def test_wbcf_campaign_prints_its_table_and_writes_json(tmp_path: Path) -> None:
    import json

    from wbcf.cli import main

    out = tmp_path / "campaign.json"
    press = str(GRAPHS / "press.yaml")
    code = main(["campaign", press, "--seeds", "2", "--jobs", "1", "--quiet", "--json", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    (row,) = data["summary"]
    assert row["runs"] == 2 and row["successes"] == 2 and row["passed"] == 2
    assert [r["seed"] for r in data["runs"]] == [0, 1]
    assert row["phase_time_s"]["hold"]["median"] == pytest.approx(1.0, abs=0.01)


def test_wbcf_list_shows_every_type_with_its_parameters(capsys) -> None:  # type: ignore[no-untyped-def]
    from wbcf.cli import main
    from wbcf.graph.types import REGISTRY

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for kind in ("task", "constraint", "path", "condition", "scene", "metrics"):
        for name in REGISTRY.names(kind):
            entry = REGISTRY.get(kind, name)
            assert f"  {name} — " in out
            for param in entry.params:  # type: ignore[union-attr]
                assert param.describe() in out
    assert "peg_in_hole — " in out and "clearance: 0.5 mm" in out  # the apps and their values
    assert "erasing — " in out and "push: [-10 N]" in out


_BOX_EDGE = """
name: reach past a box edge
robot: tx90
tool: probe
scene: box_edge
q0: [0.0, 0.4, 1.2, 0.0, 0.8, 0.0]
start: reach
max_duration: 5 s
phases:
  reach:
    stack:
      - [{type: joint_limits}, {type: torque_limits}, {type: singularity},
         {type: obstacle_avoidance, safety_distance: 2 cm, influence_distance: 15 cm}]
      - {type: pose, name: tip, frame: tool/tip, target: {position: [0.5, 0.55, 0.5]},
         kp: 100, max_linear_speed: 0.5 m/s, max_angular_speed: 1 rad/s}
      - {type: posture, kp: 10}
    transitions:
      - when: {error_below: {task: tip, value: 0.001, dwell: 0.2 s}}
        to: success
"""


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_file_keeps_the_robot_off_the_scene_with_fcl_distances(solver: str) -> None:
    """tests/test_avoidance.py's reach past a box edge, written as a file: every distance of
    the robot and tool to the box ≥ 2 cm at every tick (measured on the plant's states with a
    separate FCL world), no MuJoCo contact, the target behind the edge reached."""
    from wbcf.collision import CollisionModel

    graph = load_graph(text=_BOX_EDGE)
    result = GraphRunner(graph, solver=solver).run()
    assert result.outcome == "success", result.reason
    robot, plant = result.robot, result.plant
    assert robot is not None and plant is not None
    monitor = CollisionModel.from_description(
        robot.description, influence_distance=0.3, self_collision=False
    )
    closest = np.inf
    for q in result.log.q[::5]:
        robot.update(q, np.zeros(robot.nv))
        distances = [d for (_, b), d in monitor.measure(robot).items() if b != "floor"]
        closest = min([closest, *distances])
    assert 0.02 - 1e-3 <= closest < 0.04, closest  # the constraint was active, and held
    assert plant.data.ncon == 0


_WELD = """
name: plane then seam
robot: tx90
tool: probe
q0: [0.2, 0.3, 1.6, 0.1, 0.55, 0.0]   # tip at (0.692, 0.203, 0.578), tilted 40° from down
start: to_plane
max_duration: 15 s
values: {normal: [0, 0, 1], direction: [0, -1, 0]}
phases:
  to_plane:                # Fig. 8.4 (1): down to z = 0.45 m, then turn about the tip
    stack:
      - [{type: joint_limits}, {type: torque_limits}]
      - {type: plane, name: table, frame: tool/tip, point: [0.6, 0.1, 0.45],
         normal: "${normal}", max_speed: 0.3 m/s}
      - {type: plane_alignment, plane: table, max_angular_speed: 1 rad/s}
      - {type: posture}
    transitions:
      - when: {timeout: {after: 3.5 s}}
        to: seam
        store: {start: tool/tip.position}
  seam:                    # §8.6.2: 0.2 m along -y at 40 mm/s on the line
    stack:
      - [{type: joint_limits}, {type: torque_limits}]
      - {type: point_on_line, name: on_line, frame: tool/tip, point: "${start}",
         direction: "${direction}"}
      - {type: orientation, frame: tool/tip, kp: 25}
      - {type: line_velocity, name: along, frame: tool/tip, point: "${start}",
         direction: "${direction}", speed: 40 mm/s, length: 0.2 m}
      - {type: posture}
    transitions:
      - when: {error_below: {task: along, value: 0.0002, dwell: 0.2 s}}
        to: success
      - when: {timeout: {after: 8 s}}
        to: failure
"""


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_file_moves_to_a_plane_aligns_and_welds_a_seam(solver: str) -> None:
    """The geometric tasks of §8.4-8.6 from a file: reach the plane z = 0.45 m and turn the
    probe onto its normal about the tip, then run 0.2 m along a line at 40 mm/s."""
    result = GraphRunner(load_graph(text=_WELD), solver=solver).run()
    assert result.outcome == "success", result.reason
    robot = result.robot
    assert robot is not None
    phases = np.asarray(result.phase_index)
    tips, axes = [], []
    for q in result.log.q:
        robot.update(q, np.zeros(robot.nv))
        tips.append(robot.position("tool/tip").copy())
        axes.append(robot.rotation("tool/tip")[:, 2].copy())
    tip, axis = np.asarray(tips), np.asarray(axes)
    end_of_plane = np.flatnonzero(phases == 0)[-1]
    assert abs(tip[end_of_plane, 2] - 0.45) < 5e-4  # on the plane
    assert np.degrees(np.arccos(-axis[end_of_plane, 2])) < 0.5  # perpendicular to it
    seam = phases == 1
    start = result.store["start"]
    offset = tip[seam] - start
    assert np.abs(offset[:, [0, 2]]).max() < 5e-4  # on the line all along
    assert offset[-1, 1] == pytest.approx(-0.2, abs=5e-4)  # to its end
    t = np.asarray(result.log.t)[seam]
    cruise = (-offset[:, 1] > 0.05) & (-offset[:, 1] < 0.15)
    speed = -np.gradient(offset[:, 1], t)[cruise]
    assert np.abs(speed - 0.04).max() < 0.04 * 0.01  # 40 mm/s within 1 %


def test_a_plane_alignment_names_a_plane_task_above_it() -> None:
    broken = _WELD.replace("plane: table,", "plane: tabel,")
    with pytest.raises(TaskGraphError, match="'tabel' is not a plane task above it") as error:
        load_graph(text=broken)
    assert error.value.problems[0].field == "phases.to_plane.stack[2].plane"


_RIM = """
name: rim then point
robot: tx90
tool: probe
q0: [0.2, 0.3, 1.6, 0.1, 0.55, 0.0]
start: rim
max_duration: 5 s
phases:
  rim:                     # §8.6.1: a 16 cm cylinder whose top face is 12 cm below the tip
    stack:
      - [{type: joint_limits}, {type: torque_limits}]
      - {type: cylinder_rim, frame: tool/tip, center: [0.64174, 0.32295, 0.45771],
         axis: [0, 0, 1], radius: 8 cm, max_speed: 0.3 m/s, max_angular_speed: 1 rad/s}
      - {type: posture}
    transitions:
      - when: {timeout: {after: 2 s}}
        to: point
  point:                   # point welding: the tip onto a point, the orientation free
    stack:
      - [{type: joint_limits}, {type: torque_limits}]
      - {type: coincident_point, name: weld, frame: tool/tip, target: [0.65, 0.25, 0.55],
         max_speed: 0.2 m/s}
      - {type: posture}
    transitions:
      - when: {error_below: {task: weld, value: 0.0001, dwell: 0.2 s}}
        to: success
      - when: {timeout: {after: 3 s}}
        to: failure
"""


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_file_grasps_a_rim_then_welds_a_point(solver: str) -> None:
    result = GraphRunner(load_graph(text=_RIM), solver=solver).run()
    assert result.outcome == "success", result.reason
    robot = result.robot
    assert robot is not None
    end_of_rim = np.flatnonzero(np.asarray(result.phase_index) == 0)[-1]
    robot.update(result.log.q[end_of_rim], np.zeros(robot.nv))
    rim = CylinderRimTask("tool/tip", [0.64174, 0.32295, 0.45771], [0, 0, 1], 0.08)
    errors = rim.constraint_errors(robot)  # measured by an independent instance
    for key in ("line_plane", "radius", "height"):
        assert errors[key] < 5e-4, (key, errors[key])
    assert np.degrees(errors["parallel"]) < 0.5
    robot.update(result.log.q[-1], np.zeros(robot.nv))
    assert np.linalg.norm(robot.position("tool/tip") - [0.65, 0.25, 0.55]) < 1e-4
