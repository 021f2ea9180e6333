"""Seam and point welding (apps/seam_welding.yaml, apps/point_welding.yaml, apps/welding.py):
the geometry of their per-seed cells and torch angles, their metrics on synthetic runs, and the
applications headless in MuJoCo — one seed per solver, against the issue's criteria and against
stored reference metrics (tests/reference/welding.json).

The 20-seed campaigns run with ``wbcf campaign seam_welding --seeds 20 --solver nullspace hqp``
(and ``point_welding``); ``python tests/reference/update_welding.py`` re-measures the reference.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from wbcf import apps
from wbcf.apps.welding import (
    PointMetrics,
    SeamMetrics,
    fixture_sites,
    seam_layout,
    torch_angles_of,
    torch_axis,
    weld_block_layout,
    weld_block_xml,
    weld_plate_xml,
)
from wbcf.description import Description
from wbcf.errors import ConfigurationError
from wbcf.graph import GraphRunner, TaskGraphError, load_graph
from wbcf.graph.model import Context
from wbcf.graph.runner import RunResult
from wbcf.graph.schema import Ref

from .helpers import off_reference, record_speed, stored_reference

REFERENCE, RUNS = stored_reference("welding")
TOLERANCE = REFERENCE["tolerance"]
_results: dict[tuple[str, str, int], RunResult] = {}


def result(app: str, solver: str, seed: int) -> RunResult:
    key = (app, solver, seed)
    if key not in _results:
        _results[key] = GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed).run()
        record_speed(f"{app} {solver} {seed}", _results[key])
    return _results[key]


# ------------------------------------------------------------------------ geometry, no physics
def _unit(rng: np.random.Generator) -> Any:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def test_torch_angles_of_inverts_torch_axis_over_random_seams() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        n = _unit(rng)
        u = _unit(rng)
        u -= (u @ n) * n
        u /= np.linalg.norm(u)
        a, w = rng.uniform(-1.4, 1.4), rng.uniform(0.05, math.pi - 0.05)
        d = torch_axis(u, n, a, w)
        assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-12)
        travel, work = torch_angles_of(d, u, n)
        assert travel[0] == pytest.approx(a, abs=1e-9)
        assert work[0] == pytest.approx(w, abs=1e-9)
    # upright, no travel angle: the torch points straight into the plate
    n, u = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    assert torch_axis(u, n, 0.0, math.pi / 2) == pytest.approx([0.0, 0.0, -1.0])
    # push: the wire points along the travel
    assert torch_axis(u, n, math.radians(10), math.pi / 2) @ u > 0


@pytest.mark.parametrize("seed", range(40))
def test_a_seam_layout_stays_in_its_stated_ranges(seed: int) -> None:
    center, spread = np.array([0.62, 0.05, 0.45]), np.array([0.04, 0.05, 0.03])
    heading, heading_spread, incline = -math.pi / 2, math.radians(30), math.radians(15)
    layout = seam_layout(
        seed, center, spread, np.array([0.2, 0.4]), heading, heading_spread, incline
    )
    start, end, n = layout["start"], layout["end"], layout["normal"]
    length = np.linalg.norm(end - start)
    u = (end - start) / length
    assert 0.2 <= length <= 0.4
    assert np.all(np.abs((start + end) / 2 - center) <= spread + 1e-12)
    assert abs(u @ n) < 1e-12  # the seam lies in the plate
    assert math.acos(n[2]) <= incline + 1e-12
    assert abs(math.atan2(u[1], u[0]) - heading) <= heading_spread + incline  # turned by the tilt
    assert seed == 0 or not np.allclose(
        start,
        seam_layout(0, center, spread, np.array([0.2, 0.4]), heading, heading_spread, incline)[
            "start"
        ],
    )


def test_the_fixture_a_task_reads_is_the_scene_the_seed_built() -> None:
    """The graph's knowledge of the seam (the compiled scene's sites) is where the seed put the
    seam, in position and in the plate's orientation."""
    layout = seam_layout(
        7,
        np.array([0.62, 0.05, 0.45]),
        np.full(3, 0.03),
        np.array([0.2, 0.4]),
        -math.pi / 2,
        0.5,
        math.radians(15),
    )
    description = Description("tx90", tool="torch", scene=weld_plate_xml(**layout))
    sites = fixture_sites(description)
    assert "tool/tip" not in sites and "attachment" not in sites  # only the scene's
    start, end = sites["seam_start"], sites["seam_end"]
    assert start.translation == pytest.approx(layout["start"], abs=1e-9)
    assert end.translation == pytest.approx(layout["end"], abs=1e-9)
    u = (layout["end"] - layout["start"]) / np.linalg.norm(layout["end"] - layout["start"])
    assert start.rotation[:, 0] == pytest.approx(u, abs=1e-9)
    assert start.rotation[:, 2] == pytest.approx(layout["normal"], abs=1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_weld_points_are_apart_and_inside_the_face(seed: int) -> None:
    size = np.array([0.24, 0.18, 0.05])
    layout = weld_block_layout(
        seed,
        np.array([0.62, 0.05, 0.42]),
        np.array([0.04, 0.05, 0.02]),
        math.radians(30),
        size,
        6,
        0.03,
        0.02,
    )
    points, R, top = layout["points"], layout["rotation"], layout["top"]
    assert len(points) == 6
    gaps = np.linalg.norm(points[:, None] - points[None], axis=2) + np.eye(6)
    assert gaps.min() >= 0.03
    local = (points - top) @ R
    assert np.all(np.abs(local[:, :2]) <= size[:2] / 2 - 0.02 + 1e-12)
    assert np.abs(local[:, 2]).max() < 1e-12  # on the top face
    assert weld_block_xml(top, R, size, points).count('<site name="weld_') == 6


def test_points_that_cannot_fit_are_refused_with_the_numbers() -> None:
    with pytest.raises(ConfigurationError, match=r"cannot place 50 weld points 0\.05 m apart"):
        weld_block_layout(
            0, np.zeros(3), np.zeros(3), 0.0, np.array([0.1, 0.1, 0.02]), 50, 0.05, 0.0
        )


def test_a_missing_site_names_the_scenes_sites() -> None:
    text = Path(apps.path("point_welding")).read_text().replace("site: weld_0}", "site: weld_9}", 1)
    graph = load_graph(text=text)
    with pytest.raises(ConfigurationError, match="'weld_9' is not in the scene; its sites are"):
        GraphRunner(graph, seed=0).run()


def test_the_welding_files_load_and_a_bad_value_is_located() -> None:
    for app in ("seam_welding", "point_welding"):
        assert app in apps.available()
        load_graph(apps.path(app))
    broken = (
        Path(apps.path("seam_welding"))
        .read_text()
        .replace("max_distance: 0.2 mm", "max_distance: 0.2 N")
    )
    with pytest.raises(TaskGraphError, match="not a length unit") as error:
        load_graph(text=broken)
    assert error.value.problems[0].field == "metrics.max_distance"


# ------------------------------------------------------------------------ metrics, synthetic
def _synthetic_seam(speed: float, store: dict[str, Any], offset: float = 0.0) -> dict[str, Any]:
    """Score a tip that runs a 0.2 m seam on z = 0.4 at ``speed``, torch pushed 10°,
    ``offset`` [m] off the line, against the values in ``store``."""
    metrics = SeamMetrics(
        "tool/tip",
        "seam",
        ["weld"],
        "weld",
        Ref("speed"),
        Ref("travel"),
        Ref("work"),
        Ref("band"),
        0.2,
        0.01,
        2e-4,
        0.02,
    )
    u, n = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    R = np.column_stack((u, np.cross(n, u), n))
    metrics.sites = {
        "seam_start": pin.SE3(R, np.array([0.5, 0.0, 0.4])),
        "seam_end": pin.SE3(R, np.array([0.7, 0.0, 0.4])),
    }
    metrics.store = store
    d = torch_axis(u, n, math.radians(10), math.pi / 2)
    for t in np.arange(0.0, 0.2 / speed, 0.002):
        metrics.t.append(t)
        metrics.phase.append("weld")
        metrics.phase_t.append(t)
        metrics.tip.append(np.array([0.5 + speed * t, offset, 0.4]))
        metrics.axis.append(d)
    return metrics.score(SimpleNamespace(outcome="success"))


def test_seam_metrics_read_their_thresholds_from_the_files_values() -> None:
    """The speed, angles and band come from the file's values (``${name}``): the same run passes
    against the values it ran with and fails against others."""
    values = {
        "speed": 0.03,
        "travel": math.radians(10),
        "work": math.pi / 2,
        "band": math.radians(5),
    }
    ok = _synthetic_seam(0.03, values)
    assert ok["passed"], ok
    assert ok["speed_mean_mm_s"] == pytest.approx(30.0, rel=1e-6)
    assert ok["travel_angle_max_deg"] == pytest.approx(10.0, abs=1e-9)
    assert not _synthetic_seam(0.03, {**values, "speed": 0.04})["passed"]
    assert not _synthetic_seam(0.03, {**values, "travel": math.radians(16)})["passed"]
    assert _synthetic_seam(0.03, {**values, "travel": math.radians(14.9)})["passed"]
    off = _synthetic_seam(0.03, values, offset=2.5e-4)
    assert off["seam_distance_mm"] == pytest.approx(0.25) and not off["passed"]


def test_point_metrics_measure_the_dwell_and_the_jog() -> None:
    metrics = PointMetrics(
        "tool/tip",
        ["weld_0"],
        ["weld_0"],
        Ref("dwell"),
        "jog",
        "weld_0",
        Ref("jog"),
        2e-4,
        math.radians(0.5),
    )
    point = np.array([0.6, 0.0, 0.4])
    metrics.sites = {"weld_0": pin.SE3(np.eye(3), point)}
    metrics.store = {"dwell": 0.5, "jog": math.radians(30)}
    for t in np.arange(0.0, 1.0, 0.002):  # arrives: 1 mm off until t = 0.5, then 0.1 mm
        metrics.phase.append("weld_0")
        metrics.phase_t.append(t)
        metrics.tip.append(point + np.array([1e-3 if t < 0.49 else 1e-4, 0, 0]))
        metrics.axis.append(np.array([0.0, 0.0, -1.0]))
    for k, t in enumerate(np.arange(0.0, 1.0, 0.002)):  # turns 30° about x, tip still
        angle = math.radians(30) * min(1.0, t / 0.5)
        metrics.phase.append("jog")
        metrics.phase_t.append(t)
        metrics.tip.append(point + np.array([0, 5e-5 * (k % 2), 0]))
        metrics.axis.append(np.array([0.0, math.sin(angle), -math.cos(angle)]))
    out = metrics.score(SimpleNamespace(outcome="success"))
    assert out["point_error_max_mm"] == pytest.approx(0.1)  # the last 0.5 s only
    assert out["jog_swept_deg"] == pytest.approx(30.0)
    assert out["jog_tip_error_mm"] == pytest.approx(0.05)
    assert out["passed"], out
    metrics.store["jog"] = math.radians(40)  # the file asks for more than was swept
    assert not metrics.score(SimpleNamespace(outcome="success"))["passed"]
    metrics.store.update(jog=math.radians(30), dwell=0.52)  # the dwell reaches back to 1 mm
    assert not metrics.score(SimpleNamespace(outcome="success"))["passed"]


def test_the_metrics_record_the_plant_at_the_ticks_time() -> None:
    """What the metrics record is MuJoCo's tip at the state the step ended in, whether or not a
    step hook (a video frame) brought MuJoCo's kinematics up to date: a free-falling arm,
    compared with pinocchio's forward kinematics of the plant's own q, every tick."""
    runner = GraphRunner(load_graph(apps.path("seam_welding")), seed=0)
    plant, robot = runner.plant, runner.robot
    plant.reset(runner.graph.q0)
    ctx = Context(robot=robot, phase="weld")
    metrics = SeamMetrics(
        "tool/tip", "seam", ["weld"], "weld", 0.04, 0.0, 0.0, 0.1, 0.2, 0.01, 2e-4, 0.02
    )
    hooked = []
    for k in range(60):
        if k == 30:  # from here a hook refreshes MuJoCo's kinematics, as a video recorder does
            plant.add_step_hook(lambda p: (p.forward(), hooked.append(p.time)))
        state = plant.step(np.zeros(6))
        metrics.record(ctx, plant)
        robot.update(state.q, state.v)
        assert np.linalg.norm(metrics.tip[-1] - robot.position("tool/tip")) < 1e-9, k
    assert hooked and np.linalg.norm(state.v) > 0.1  # it moved, and the hook ran


# ------------------------------------------------------------------------ the applications
@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_welding_meets_its_criteria(app: str, solver: str, seed: int) -> None:
    r = result(app, solver, seed)
    m, values = r.metrics, load_graph(apps.path(app)).values
    assert r.outcome == "success", r.reason
    assert m["passed"], m
    assert all(r.log.ok), "every tick's solver status is ok"
    assert m["safety_violations"] == 0
    if app == "seam_welding":
        # the tip on the seam within 0.2 mm over the arc phases (MuJoCo's tip against the
        # compiled plant's seam), the whole seam welded
        assert m["seam_distance_mm"] < 0.2, m
        assert m["welded_m"] == pytest.approx(m["seam_length_m"], abs=1e-3)
        # travel speed within 2 % after the 0.2 s ramp
        assert m["speed_error_pct"] < 2.0
        assert m["speed_mean_mm_s"] == pytest.approx(1e3 * values["speed"], rel=0.02)
        band = math.degrees(values["angle_band"])
        for angle, key in ((values["travel_angle"], "travel"), (values["work_angle"], "work")):
            target = math.degrees(angle)
            assert (
                target - band
                <= m[f"{key}_angle_min_deg"]
                <= m[f"{key}_angle_max_deg"]
                <= target + band
            )
        assert 0.2 <= m["seam_length_m"] <= 0.4
    elif app == "point_welding":
        assert m["points"] >= 5 and m["points_reached"] == m["points"]
        assert m["point_error_max_mm"] < 0.2 and m["jog_tip_error_mm"] < 0.2, m
        assert m["jog_swept_deg"] >= math.degrees(values["jog"]) - 0.5
    else:
        raise AssertionError(f"no criteria for {app}")


@pytest.mark.parametrize(("app", "solver", "seed"), RUNS)
def test_welding_metrics_match_their_reference(app: str, solver: str, seed: int) -> None:
    measured = result(app, solver, seed).metrics
    reference: dict[str, Any] = REFERENCE["runs"][app][solver][str(seed)]
    off = off_reference(measured, reference, TOLERANCE[app])
    assert not off, f"(measured, reference) beyond {TOLERANCE[app]}: {off}"
