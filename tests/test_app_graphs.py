"""The applications as task-graph files (apps/*.yaml), headless in MuJoCo: a fixed subset of
their seeded campaigns with both solvers, each run's metrics against the application's criteria
and against stored reference values (tests/reference/apps.json), so that a change that degrades
an application fails here.

The whole campaigns run with ``wbcf campaign <app> --seeds 20 --solver nullspace hqp``;
``python tests/reference/update_apps.py`` re-measures the reference values (after a change
that is meant to alter them: say why in its commit). Each application also runs at another
value of its push (OTHER_VALUES), against criteria that follow its values.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from wbcf import apps
from wbcf.apps.peg_in_hole import run_peg_in_hole
from wbcf.graph import GraphRunner, load_graph
from wbcf.graph.runner import RunResult

from .helpers import off_reference, record_speed, stored_reference

REFERENCE, RUNS = stored_reference("apps")
#: how far a metric may move from its reference value before the test fails
TOLERANCE = REFERENCE["tolerance"]

#: Runs at another value of each application's main parameter, its push (with one solver:
#: the application's own), scored against their own values (erasing holds 10 N by default,
#: 5 N and 15 N are the range of a hand on a whiteboard eraser; the peg pushes 5 N, here 10 N)
OTHER_VALUES = [
    ("erasing", "hqp", 0, "values.push=[-5 N]"),
    ("erasing", "hqp", 0, "values.push=[-15 N]"),
    ("peg_in_hole", "nullspace", 3, "values.push=[-10 N]"),
]

_results: dict[tuple[str, str, int, str], RunResult] = {}


def result(app: str, solver: str, seed: int, sets: str = "") -> RunResult:
    key = (app, solver, seed, sets)
    if key not in _results:
        graph = load_graph(apps.path(app), sets=[sets] if sets else None)
        _results[key] = GraphRunner(graph, solver=solver, seed=seed).run()
        record_speed(" ".join([app, solver, str(seed), sets]).strip(), _results[key])
    return _results[key]


def meets_its_criteria(app: str, r: RunResult, sets: str = "") -> None:
    """A run against its application's criteria, read from the values it ran with."""
    values = load_graph(apps.path(app), sets=[sets] if sets else None).values
    push = float(np.linalg.norm(values["push"]))
    m = r.metrics
    assert r.outcome == "success", r.reason
    assert m["passed"], m
    assert all(r.log.ok), "every tick's solver status is ok"
    if app.startswith("peg_in_hole"):
        # inserted: ≥ insert_depth deep, < 1 mm from the true hole axis, < 5° tilt
        assert m["depth_mm"] >= 1e3 * values["insert_depth"] and m["lateral_mm"] < 1.0, m
        assert m["tilt_deg"] < 5.0, m
        # the push on the surface while searching: within 2 %, RMS error < 20 % (wrist sensor
        # as read, and MuJoCo's own contact force in 10 ms means): 5 ± 1 N at 5 N
        assert m["force_mean_N"] == pytest.approx(push, rel=0.02)
        assert m["force_rms_error_N"] < 0.2 * push and m["contact_rms_error_10ms_N"] < 0.2 * push
        # found within the radial clearance of where the hole really is
        plant = r.plant
        assert plant is not None
        hole = plant.data.site("hole").xpos[:2]
        assert np.linalg.norm(r.store["hole_xy"] - hole) < values["clearance"] / 2 + 50e-6
    elif app == "erasing":
        # the push on the straight segments after settling: within 0.5 %, RMS error < 3 %,
        # peak < 15 % of it (wrist sensor as read, and MuJoCo's contact force): 0.3 N and
        # 1.5 N at 10 N; path error < 1 mm; tilt < 1°
        assert m["force_mean_N"] == pytest.approx(push, rel=0.005)
        assert m["force_rms_error_N"] < 0.03 * push and m["force_peak_error_N"] < 0.15 * push
        assert m["contact_rms_error_N"] < 0.03 * push, m
        assert m["contact_peak_error_N"] < 0.15 * push, m
        assert m["path_error_mm"] < 1.0 and m["tilt_deg"] < 1.0, m
        assert m["straight_fraction"] > 0.6  # most of the wipe is measured
        # corners and ramps included: no lift-off
        assert m["force_peak_error_whole_N"] < 0.15 * push
    else:
        raise AssertionError(f"no criteria for {app}")


@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_application_meets_its_criteria(app: str, solver: str, seed: int) -> None:
    meets_its_criteria(app, result(app, solver, seed))


@pytest.mark.parametrize(("app", "solver", "seed", "sets"), OTHER_VALUES)
def test_application_meets_its_criteria_at_another_push(
    app: str, solver: str, seed: int, sets: str
) -> None:
    """The application at another push scores itself against that push (its metrics and
    thresholds read its values), and meets the same criteria, scaled with it."""
    r = result(app, solver, seed, sets)
    push = float(np.linalg.norm(load_graph(apps.path(app), sets=[sets]).values["push"]))
    default = float(np.linalg.norm(load_graph(apps.path(app)).values["push"]))
    assert abs(push - default) > 0.2 * default  # another push indeed
    meets_its_criteria(app, r, sets)
    # the contact was made at 90 % of this push: the surface is where the tip stopped
    assert r.store["surface_z"] == pytest.approx(
        result(app, solver, seed).store["surface_z"], abs=1e-4
    )


@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_application_metrics_match_their_reference(app: str, solver: str, seed: int) -> None:
    measured = result(app, solver, seed).metrics
    reference: dict[str, Any] = REFERENCE["runs"][app][solver][str(seed)]
    off = off_reference(measured, reference, TOLERANCE[app])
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
