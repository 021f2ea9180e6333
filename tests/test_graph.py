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
from wbcf.tasks import ContactForceTask, PostureTask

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
