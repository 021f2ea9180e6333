"""The applications as task-graph files (apps/*.yaml), headless in MuJoCo: a fixed subset of
their seeded campaigns with both solvers, each run's metrics against the application's criteria
and against stored reference values (tests/reference/apps.json), so that a change that degrades
an application fails here.

The whole campaigns run with ``wbcf campaign <app> --seeds 20 --solver nullspace hqp``;
``python tests/reference/update_apps.py`` re-measures the reference values (after a change
that is meant to alter them: say why in its commit).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wbcf import apps
from wbcf.apps.peg_in_hole import run_peg_in_hole
from wbcf.graph import GraphRunner, load_graph
from wbcf.graph.runner import RunResult

REFERENCE = json.loads((Path(__file__).parent / "reference" / "apps.json").read_text())
#: how far a metric may move from its reference value before the test fails
TOLERANCE = REFERENCE["tolerance"]
RUNS = [
    (app, solver, int(seed))
    for app, by_solver in REFERENCE["runs"].items()
    for solver, by_seed in by_solver.items()
    for seed in by_seed
]

_results: dict[tuple[str, str, int], RunResult] = {}


def result(app: str, solver: str, seed: int) -> RunResult:
    key = (app, solver, seed)
    if key not in _results:
        graph = load_graph(apps.path(app))
        _results[key] = GraphRunner(graph, solver=solver, seed=seed).run()
    return _results[key]


@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_application_meets_its_criteria(app: str, solver: str, seed: int) -> None:
    r = result(app, solver, seed)
    m = r.metrics
    assert r.outcome == "success", r.reason
    assert m["passed"], m
    assert all(r.log.ok), "every tick's solver status is ok"
    if app.startswith("peg_in_hole"):
        # inserted: ≥ 20 mm deep, < 1 mm from the true hole axis, < 5° tilt
        assert m["depth_mm"] >= 20.0 and m["lateral_mm"] < 1.0 and m["tilt_deg"] < 5.0, m
        # the push on the surface while searching: 5 ± 1 N RMS (wrist sensor as read, and
        # MuJoCo's own contact force in 10 ms means)
        assert m["force_mean_N"] == pytest.approx(5.0, abs=0.1)
        assert m["force_rms_error_N"] < 1.0 and m["contact_rms_error_10ms_N"] < 1.0, m
        # found within the radial clearance of where the hole really is
        clearance = float(load_graph(apps.path(app)).values["clearance"])
        plant = r.plant
        assert plant is not None
        hole = plant.data.site("hole").xpos[:2]
        assert np.linalg.norm(r.store["hole_xy"] - hole) < clearance / 2 + 50e-6
    elif app == "erasing":
        # 10 N on the straight segments after settling: RMS error < 0.3 N, peak < 1.5 N (wrist
        # sensor as read, and MuJoCo's contact force); path error < 1 mm; tilt < 1°
        assert m["force_mean_N"] == pytest.approx(10.0, abs=0.05)
        assert m["force_rms_error_N"] < 0.3 and m["force_peak_error_N"] < 1.5, m
        assert m["contact_rms_error_N"] < 0.3 and m["contact_peak_error_N"] < 1.5, m
        assert m["path_error_mm"] < 1.0 and m["tilt_deg"] < 1.0, m
        assert m["straight_fraction"] > 0.6  # most of the wipe is measured
        assert m["force_peak_error_whole_N"] < 1.5  # corners and ramps included: no lift-off
    else:
        raise AssertionError(f"no criteria for {app}")


@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_application_metrics_match_their_reference(app: str, solver: str, seed: int) -> None:
    measured = result(app, solver, seed).metrics
    reference: dict[str, Any] = REFERENCE["runs"][app][solver][str(seed)]
    off = {
        key: (measured[key], value)
        for key, value in reference.items()
        if not math.isclose(measured[key], value, rel_tol=0.0, abs_tol=TOLERANCE[app][key])
    }
    assert not off, f"(measured, reference) beyond {TOLERANCE[app]}: {off}"


def test_peg_in_hole_file_and_python_reference_agree() -> None:
    """The YAML graph and the hand-written Python state machine (apps/peg_in_hole.py) are two
    implementations of the same application: same seed, same hole, same search."""
    from_file = result("peg_in_hole", "nullspace", 3)
    from_python = run_peg_in_hole("16", "nullspace", 3)
    assert from_python.inserted
    assert from_file.metrics["search_time_s"] == pytest.approx(from_python.search_time, abs=0.3)
    found = np.asarray(from_python.found_xy)
    assert np.linalg.norm(from_file.store["hole_xy"] - found) < 2e-4
    assert from_file.store["surface_z"] == pytest.approx(from_python.surface, abs=2e-6)
