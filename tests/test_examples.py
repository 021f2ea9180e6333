"""Every script in examples/ runs and does what its docstring says.

The scripts are found by glob: a new example is run (its ``main()`` must return a dict of
finite figures) without being listed here. The bounds below are the physics of each example,
set from measured figures with a margin (the measured value is in each comment).
"""

from __future__ import annotations

import ast
import importlib
import math
import re
import runpy
from collections.abc import Callable
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))

Figures = dict[str, float]


def _pose_stack(f: Figures) -> None:
    assert f["position_error_mm"] < 0.1  # measured 3.5e-6 mm after 2.5 s
    assert f["angle_error_deg"] < 0.01  # 2e-7°
    assert f["final_speed_rad_s"] < 1e-3  # at rest
    assert f["posture_error_rad"] > 0.1  # the posture below gave way to the pose (1.09 rad)
    assert f["all_ok"] == 1.0


def _two_solvers(f: Figures) -> None:
    assert f["achievable_torque_difference"] < 1e-6  # 1.6e-8, the tolerance of test_solvers
    assert f["posture_torque_difference"] > 1e-3  # 0.27: a level not met, two metrics
    assert f["closed_loop_joint_difference_rad"] < 1e-6  # 1.2e-8 over 1.5 s
    assert f["joint3_travel_rad"] == pytest.approx(0.3, abs=1e-3)  # the 1-row level was met


def _force_task(f: Figures) -> None:
    assert 0.0 < f["contact_time_s"] < 0.5  # 0.21 s: 4 mm at the damped approach speed
    assert f["force_rms_error_N"] < 0.3  # 2e-4 N once settled
    assert f["force_peak_error_N"] < 1.0  # 1.3e-3 N
    assert f["mujoco_contact_force_N"] == pytest.approx(10.0, abs=0.2)  # MuJoCo's own: 10.0
    assert f["lateral_drift_mm"] < 2.0  # 0.94 mm


def _obstacle_avoidance(f: Figures) -> None:
    # never under the safety distance, and close to it (the constraint was active): 24.6 mm
    assert f["safety_distance_mm"] <= f["closest_with_avoidance_mm"] < 35.0
    assert f["final_error_with_avoidance_mm"] < 1.0  # the target behind the box: 1e-6 mm
    assert f["closest_without_avoidance_mm"] < 0.0  # the same reach hits the box: −2.8 mm


def _task_graph(f: Figures) -> None:
    assert f["success"] == 1.0
    assert 0.1 < f["contact_found_s"] < 1.0  # 0.45 s: 4 mm down, then 4 N held 50 ms
    assert f["surface_z_error_mm"] < 0.5  # the stored height is the table top's: 0.03 mm
    assert f["final_contact_force_N"] == pytest.approx(10.0, abs=0.2)  # 10.0 N
    assert f["duration_s"] == pytest.approx(f["contact_found_s"] + 1.0, abs=0.01)


def _visual_servo(f: Figures) -> None:
    assert f["start_error_mm"] > 100.0  # 233 mm away
    assert f["final_error_mm"] < 1.0  # 0.17 mm after 8 s, with a 10° rotation error
    assert f["final_angle_deg"] < 0.5  # 0.044°
    assert f["feature_error"] < 1.0  # 0.17 (px and rad)
    assert 0.0 < f["held_s"] < 0.1  # held until the first frame came, 34 ms late


CHECKS: dict[str, Callable[[Figures], None]] = {
    "pose_stack": _pose_stack,
    "two_solvers": _two_solvers,
    "force_task": _force_task,
    "obstacle_avoidance": _obstacle_avoidance,
    "task_graph": _task_graph,
    "visual_servo": _visual_servo,
}


def test_the_examples_are_found() -> None:
    assert len(SCRIPTS) >= len(CHECKS)
    missing = sorted(set(CHECKS) - {s.stem for s in SCRIPTS})
    assert not missing, f"checks for examples that do not exist: {missing}"


#: The packages an example may import from wbcf: the public API, so that the library's
#: restructuring does not break them.
PUBLIC = ("wbcf", "wbcf.tasks", "wbcf.constraints", "wbcf.graph", "wbcf.vision")


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_examples_use_only_the_public_api(script: Path) -> None:
    for node in ast.walk(ast.parse(script.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("wbcf"):
                    assert alias.name in PUBLIC, f"{script.name} imports {alias.name}"
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("wbcf"):
            assert node.module in PUBLIC, f"{script.name} imports from {node.module}"
            public = importlib.import_module(node.module).__all__
            private = [a.name for a in node.names if a.name not in public]
            assert not private, f"{script.name}: {private} not in {node.module}.__all__"


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_example(script: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = script.read_text()
    assert "Run: ``python examples/" in text, "the docstring says how to run it"
    assert 'if __name__ == "__main__":' in text
    namespace = runpy.run_path(str(script), run_name="example")
    figures = namespace["main"]()
    assert isinstance(figures, dict) and figures, "main() returns its key figures"
    bad = {k: v for k, v in figures.items() if not math.isfinite(float(v))}
    assert not bad, f"non-finite figures: {bad}"
    printed = capsys.readouterr().out
    assert all(name in printed for name in figures), "main() prints what it returns"
    check = CHECKS.get(script.stem)
    if check is not None:
        check(figures)


def test_every_example_is_in_the_docs_index_and_the_links_resolve() -> None:
    docs = EXAMPLES.parent / "docs"
    index = (docs / "README.md").read_text()
    unlisted = [s.name for s in SCRIPTS if f"../examples/{s.name}" not in index]
    assert not unlisted, f"docs/README.md does not list {unlisted}"
    for page in (docs / "README.md", docs / "design.md", EXAMPLES.parent / "README.md"):
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" not in target:
                assert (page.parent / target).exists(), f"{page.name} links to {target}"
