"""Rim grasping (§8.6.1, apps/grasping.py): the cup cell, the grasp target against independent
computations and against what CylinderRimTask converges to, the closed-loop grasp in MuJoCo
with both solvers, scored on the plant's ground truth, and the application
(apps/rim_grasping.yaml) checked independently and against stored reference metrics
(tests/reference/grasping.json; ``python tests/reference/update_grasping.py`` re-measures it).
The 20-seed campaign: ``wbcf campaign rim_grasping --seeds 20 --solver nullspace hqp``."""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize_scalar

import wbcf
from wbcf import apps
from wbcf.apps import grasping, grasping_types
from wbcf.apps.grasping import CUP_RANGES, WALL, Cylinder, rim_errors, rim_grasp
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import ConfigurationError
from wbcf.graph import GraphRunner, load_graph
from wbcf.graph.runner import RunResult
from wbcf.graph.types import REGISTRY
from wbcf.loop import run
from wbcf.tasks import CylinderRimTask, PostureTask

from .helpers import off_reference, stored_reference

#: The issue's tolerances: grasp pose within 1 mm and 1° of the constraint set, the cup risen by
#: the lift ± 5 mm, slip in the fingers < 2 mm over the hold.
GRASP_MM, GRASP_DEG, LIFT_MM, SLIP_MM = 1.0, 1.0, 5.0, 2.0


# ------------------------------------------------------------------------------- the cell
def test_cup_layouts_stay_within_their_ranges_and_differ_per_seed() -> None:
    layouts = [grasping.cup_layout(seed) for seed in range(30)]
    for layout in layouts:
        for name, value in (
            ("radius", layout.radius),
            ("height", layout.height),
            ("mass", layout.mass),
            ("x", layout.base[0]),
            ("y", layout.base[1]),
            ("yaw", layout.yaw),
        ):
            low, high = CUP_RANGES[name]
            assert low <= value <= high, (name, value)
        assert layout.base[2] == grasping.TABLE_TOP
    radii = [layout.radius for layout in layouts]
    assert max(radii) - min(radii) > 0.5 * (CUP_RANGES["radius"][1] - CUP_RANGES["radius"][0])
    assert grasping.cup_layout(7).radius == grasping.cup_layout(7).radius  # one seed, one cup
    with pytest.raises(ConfigurationError, match=r"\['colour'\] are not among"):
        grasping.cup_layout(0, {"colour": (0, 1)})
    with pytest.raises(ConfigurationError, match="no room inside for a finger"):
        grasping.cup_layout(0, {"radius": (0.02, 0.02)})


def test_cup_stands_still_on_the_table_with_its_drawn_mass_and_rim() -> None:
    layout = grasping.cup_layout(3)
    model = mujoco.MjModel.from_xml_string(grasping.cup_scene_xml(layout))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert model.body("cup").mass[0] == pytest.approx(layout.mass)
    top = data.site("cup_top").xpos.copy()
    np.testing.assert_allclose(top, layout.base + np.array([0.0, 0.0, layout.height]), atol=1e-12)
    perceived = grasping.cylinder_of(model, data)
    np.testing.assert_allclose(perceived.center, top, atol=1e-12)
    np.testing.assert_allclose(perceived.axis, [0.0, 0.0, 1.0], atol=1e-12)
    assert perceived.radius == pytest.approx(layout.radius, abs=1e-12)
    with pytest.raises(ConfigurationError, match="no site 'cup_top'"):
        grasping.cylinder_of(mujoco.MjModel.from_xml_string("<mujoco/>"), data)
    # the wall: outer and inner faces at r ± WALL/2 from the axis (at the segments' middles)
    wall = [g for g in range(model.ngeom) if model.geom(g).name.startswith("cup_wall_")]
    assert len(wall) == grasping.SEGMENTS
    radial = np.linalg.norm(data.geom_xpos[wall][:, :2] - layout.base[:2], axis=1)
    np.testing.assert_allclose(radial, layout.radius, atol=1e-12)
    np.testing.assert_allclose(model.geom_size[wall][:, 0], WALL / 2)
    mujoco.mj_step(model, data, nstep=1000)  # 1 s at MuJoCo's 2 ms
    assert np.linalg.norm(data.site("cup_top").xpos - top) < 1e-4
    assert np.linalg.norm(data.qvel) < 1e-3


def test_thin_walled_cup_inertia() -> None:
    """Against a fine discretisation of the wall (rings) and the bottom (annuli)."""
    r, h, m = 0.04, 0.1, 0.3
    com, inertia = grasping.cup_inertia(r, h, m)
    area = 2 * math.pi * r * h + math.pi * r * r
    sigma = m / area  # mass per area
    zs = (np.arange(2000) + 0.5) * h / 2000
    rings = sigma * 2 * math.pi * r * (h / 2000) * np.ones_like(zs)
    rs = (np.arange(2000) + 0.5) * r / 2000
    annuli = sigma * 2 * math.pi * rs * (r / 2000)
    total = rings.sum() + annuli.sum()
    z_com = (rings @ zs + annuli.sum() * WALL / 2) / total
    i_zz = rings.sum() * r * r + annuli @ rs**2
    i_xx = (
        rings @ (r * r / 2 + (zs - z_com) ** 2)
        + annuli @ (rs**2 / 2)
        + annuli.sum() * (WALL / 2 - z_com) ** 2
    )
    assert total == pytest.approx(m, rel=1e-9)
    assert com == pytest.approx(z_com, rel=1e-6)
    assert inertia[2] == pytest.approx(i_zz, rel=1e-5)
    assert inertia[0] == pytest.approx(i_xx, rel=1e-4) and inertia[1] == inertia[0]


# ------------------------------------------------------------------------------- the target
def _random_case(rng: np.random.Generator) -> tuple[Cylinder, pin.SE3]:
    axis = rng.normal(size=3)
    axis[2] = abs(axis[2]) + 1.0  # mostly upright, any tilt up to ~60°
    axis /= np.linalg.norm(axis)
    cylinder = Cylinder(rng.uniform(-0.5, 0.5, 3), axis, float(rng.uniform(0.02, 0.08)))
    tool = pin.SE3(pin.exp3(rng.normal(size=3)), cylinder.center + rng.uniform(-0.3, 0.3, 3))
    return cylinder, tool


def _brute_force(cylinder: Cylinder, tool: pin.SE3) -> tuple[float, np.ndarray, np.ndarray]:
    """The closest rim point by a minimisation over φ (grid, then Brent), and of every signed
    permutation of (axis, radial, tangential) that satisfies the constraints, the rotation
    nearest the tool's."""
    b = cylinder.basis()

    def point(phi: float) -> np.ndarray:
        return cylinder.center + cylinder.radius * (np.cos(phi) * b[0] + np.sin(phi) * b[1])

    def distance(phi: float) -> float:
        return float(np.linalg.norm(tool.translation - point(phi)))

    grid = np.linspace(-math.pi, math.pi, 3601)
    k = int(np.argmin([distance(p) for p in grid]))
    best = minimize_scalar(
        distance, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 3600)]), method="bounded",
        options={"xatol": 1e-12},
    )  # fmt: skip
    phi = float(best.x)
    radial = (point(phi) - cylinder.center) / cylinder.radius
    frame = np.column_stack([cylinder.axis, radial, np.cross(cylinder.axis, radial)])
    candidates = []
    for perm in [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)]:
        for signs in np.ndindex(2, 2, 2):
            P = np.zeros((3, 3))
            for row, (col, sign) in enumerate(zip(perm, signs, strict=True)):
                P[col, row] = 1.0 if sign else -1.0
            R = frame @ P
            if np.linalg.det(R) < 0:
                continue
            pose = pin.SE3(R, point(phi))
            e = rim_errors(cylinder, pose)
            radial_ok = abs(abs(float(R[:, 0] @ radial)) - 1.0) < 1e-12
            if e["parallel"] < 1e-6 and e["line_plane"] < 1e-12 and radial_ok:
                candidates.append(R)
    assert len(candidates) == 4  # fingers ±axis × closing ±radial
    turns = [np.linalg.norm(pin.log3(tool.rotation.T @ R)) for R in candidates]
    return phi, point(phi), candidates[int(np.argmin(turns))]


def test_rim_grasp_matches_a_brute_force_minimisation() -> None:
    rng = np.random.default_rng(861)
    for _ in range(40):
        cylinder, tool = _random_case(rng)
        target = rim_grasp(cylinder, tool)
        phi, point, rotation = _brute_force(cylinder, tool)
        assert math.remainder(target.angle - phi, math.tau) == pytest.approx(0.0, abs=1e-7)
        np.testing.assert_allclose(target.pose.translation, point, atol=1e-8)
        np.testing.assert_allclose(target.pose.rotation, rotation, atol=1e-7)
        errors = rim_errors(cylinder, target.pose)
        for name in ("line_plane", "radius", "height", "parallel"):
            assert errors[name] < 1e-7, (name, errors)
    with pytest.raises(ConfigurationError, match="on the cylinder's axis"):
        cylinder, _ = _random_case(rng)
        rim_grasp(cylinder, pin.SE3(np.eye(3), cylinder.center + 0.1 * cylinder.axis))


def test_rim_errors_measure_each_constraint() -> None:
    cylinder = Cylinder(np.array([0.6, 0.0, 0.4]), np.array([0.0, 0.0, 1.0]), 0.04)
    target = grasping.rim_pose(cylinder, 0.3, -1.0, 1.0)
    R = target.rotation
    moved = pin.SE3(R, target.translation + 0.002 * R[:, 1])  # along the plane's normal
    assert rim_errors(cylinder, moved)["line_plane"] == pytest.approx(0.002)
    moved = pin.SE3(R, target.translation + 0.003 * R[:, 0])  # radially
    assert rim_errors(cylinder, moved)["radius"] == pytest.approx(0.003)
    moved = pin.SE3(R, target.translation - 0.001 * cylinder.axis)
    assert rim_errors(cylinder, moved)["height"] == pytest.approx(0.001)
    tilted = pin.SE3(R @ pin.exp3(np.array([0.0, 0.02, 0.0])), target.translation)
    assert rim_errors(cylinder, tilted)["parallel"] == pytest.approx(0.02)
    assert rim_errors(cylinder, target)["angle"] == pytest.approx(0.3)
    with pytest.raises(ConfigurationError, match="both 'x'"):
        grasping.rim_pose(cylinder, 0.3, 1.0, 1.0, along_axis="x", radial_axis="x")
    with pytest.raises(ConfigurationError, match="along_axis"):
        grasping.rim_pose(cylinder, 0.3, 1.0, 1.0, along_axis="w")


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_cylinder_rim_task_converges_to_the_closest_rim_pose(solver: str) -> None:
    """CylinderRimTask with no rim angle (the closest rim point, re-resolved every tick) at
    the top of the stack, in MuJoCo: the gripper ends at rim_grasp's target for its start
    pose (within 0.05 mm and 0.05°), and the task's own constraint errors agree with
    rim_errors."""
    description = wbcf.Description("tx90", tool="gripper")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description)
    plant.reset(grasping.Q0)
    site = plant.data.site(grasping.TCP)
    start = pin.SE3(site.xmat.reshape(3, 3).copy(), site.xpos.copy())
    # a virtual cup (no geometry) below and in front of the gripper, its axis tilted by 10°
    axis = pin.exp3(np.array([0.1, 0.12, 0.0])) @ np.array([0.0, 0.0, 1.0])
    cylinder = Cylinder(np.array([0.70, -0.05, 0.45]), axis, 0.045)
    expected = rim_grasp(cylinder, start)
    task = CylinderRimTask(
        grasping.TCP, cylinder.center, cylinder.axis, cylinder.radius, kp=100.0,
        max_speed=0.2, max_angular_speed=1.0,
    )  # fmt: skip
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], task, PostureTask(grasping.Q0, kp=10.0))
    robot.update(plant.state().q, plant.state().v)
    log = run(wbcf.Controller(robot, stack, solver), plant, 4.0)
    assert log.outcome == "completed" and all(log.ok)
    plant.forward()
    site = plant.data.site(grasping.TCP)
    final = pin.SE3(site.xmat.reshape(3, 3).copy(), site.xpos.copy())
    travel, turn = grasping.pose_error(start, expected.pose)
    assert travel > 0.15 and turn > 0.3  # a real move
    distance, angle = grasping.pose_error(final, expected.pose)
    # measured: 1.1 µm and 0.0011° after a 0.19 m, 50° move (the damped rim row lets φ drift)
    assert distance < 5e-5 and math.degrees(angle) < 0.05, (distance, math.degrees(angle))
    errors = rim_errors(cylinder, final)
    robot.update(plant.state().q, plant.state().v)
    theirs = task.constraint_errors(robot)
    for name in ("line_plane", "radius", "height", "parallel"):
        assert errors[name] < 1e-5, (name, errors)
        assert theirs[name] == pytest.approx(errors[name], abs=1e-9)


# ------------------------------------------------------------------------------- the grasp
@pytest.mark.parametrize(("solver", "seed"), [("nullspace", 0), ("hqp", 1)])
def test_closed_loop_rim_grasp_lift_and_hold(solver: str, seed: int) -> None:
    settings = grasping.GraspSettings()
    metrics = grasping.run_rim_grasp(seed, solver, settings)
    assert all(o == "completed" for o in metrics["outcomes"].values()), metrics["outcomes"]
    assert set(metrics["outcomes"]) == {"approach", "descend", "close", "lift", "hold"}
    assert metrics["durations_s"]["close"] < settings.close_time  # the jaws set on the wall
    for name in ("line_plane", "radius", "height", "position"):
        assert metrics[f"grasp_{name}_mm"] < GRASP_MM, (name, metrics)
    assert metrics["grasp_parallel_deg"] < GRASP_DEG
    assert metrics["grasp_rotation_deg"] < GRASP_DEG
    assert abs(metrics["grasp_rim_angle_deg"]) < GRASP_DEG
    # and still once the jaws have closed on the wall, which barely moved the cup
    assert metrics["closed_position_mm"] < GRASP_MM and metrics["closed_rotation_deg"] < GRASP_DEG
    assert metrics["cup_pushed_mm"] < 1.0, metrics
    assert abs(metrics["height_gain_mm"] - 1e3 * settings.lift) < LIFT_MM, metrics
    assert metrics["slip_mm"] < SLIP_MM, metrics
    # the jaws are on the wall (its thickness, plus the flat inner jaw's sagitta on the
    # concave inside), not closed on nothing
    assert 1e3 * WALL - 0.5 < metrics["width_held_mm"] < 1e3 * WALL + 2.0, metrics
    record = metrics["record"]
    assert metrics["approach_distance_mm"] > 150.0  # the gripper came from afar
    cup_start = record.cup[0].translation
    assert np.linalg.norm(record.cup[record.last("descend")].translation - cup_start) < 1e-4


def test_shipped_cup_table_scene_is_the_nominal_cell() -> None:
    shipped = wbcf.models.path("cup_table", kind="scene").read_text()
    generated = grasping.cup_scene_xml(grasping.nominal_layout())

    def without_comments(text: str) -> str:
        return re.sub(r"\s*<!--.*?-->", "", text, flags=re.S).strip()

    assert without_comments(shipped) == without_comments(generated)
    layout = grasping.nominal_layout()
    for name, (low, high) in CUP_RANGES.items():
        value = {"radius": layout.radius, "height": layout.height, "mass": layout.mass,
                 "x": layout.base[0], "y": layout.base[1], "yaw": layout.yaw}[name]  # fmt: skip
        assert value == pytest.approx((low + high) / 2)
    plant = wbcf.Description("tx90", tool="gripper", scene="cup_table").compile_plant()
    assert plant.body("cup").mass[0] == pytest.approx(layout.mass)
    assert plant.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_too_weak_a_grip_drops_the_cup_and_the_metrics_say_so() -> None:
    """Seed 0's cup weighs 3.08 N; at 1.5 N per finger friction carries at most 2 μ F = 3 N
    (μ = 1, the pads'), so the jaws slide up the wall and close on nothing (at 3 N the cup
    tips in the jaws and slips 4.5 mm, 20 N holds it: measured). The ground truth shows it:
    no height gain, the whole lift as slip."""
    settings = dataclasses.replace(grasping.GraspSettings(), grip_force=1.5)
    metrics = grasping.run_rim_grasp(0, "nullspace", settings)
    assert metrics["layout"]["mass_kg"] * 9.81 > 2 * 1.0 * settings.grip_force
    assert metrics["durations_s"]["close"] < settings.close_time  # the jaws did close
    assert abs(metrics["height_gain_mm"]) < LIFT_MM
    assert metrics["slip_lift_mm"] > 1e3 * settings.lift - LIFT_MM
    assert metrics["width_held_mm"] < 1e3 * WALL - 1.0  # the jaws closed on nothing


# ------------------------------------------------------------------------------- the application
#: apps/rim_grasping.yaml's runs, one per (solver, seed) of the stored reference
_APP_RUNS: dict[tuple[str, int], RunResult] = {}
APP_REFERENCE, APP_RUNS = stored_reference("grasping")


def app_result(solver: str, seed: int) -> RunResult:
    if (solver, seed) not in _APP_RUNS:
        graph = load_graph(apps.path("rim_grasping"))
        _APP_RUNS[(solver, seed)] = GraphRunner(graph, solver=solver, seed=seed).run()
    return _APP_RUNS[(solver, seed)]


def _last_tick(result: RunResult, phase: str) -> int:
    visits = [i for i, v in enumerate(result.visits) if v.name == phase]
    return int(np.flatnonzero(np.isin(result.phase_index, visits))[-1])


def test_the_application_declares_the_cup_ranges_of_the_cell() -> None:
    assert grasping_types.CUP_RANGES == CUP_RANGES
    assert "rim_grasping" in apps.available()
    scene = REGISTRY.get("scene", "cup_table")
    assert scene is not None
    assert {p.name: tuple(p.default) for p in scene.params} == CUP_RANGES


@pytest.mark.parametrize(("solver", "seed"), [(s, seed) for _, s, seed in APP_RUNS])
def test_rim_grasping_app_grasps_lifts_and_holds_checked_independently(
    solver: str, seed: int
) -> None:
    """The YAML application against the issue's criteria, computed here from the run's log
    (the arm's joints every tick), the seed's cell and a brute-force closest rim pose, not
    from the metrics' own computation; then the metrics against the same numbers."""
    result = app_result(solver, seed)
    m = result.metrics
    assert result.outcome == "success" and m["passed"], (result.reason, m)
    assert [v.name for v in result.visits] == ["approach", "descend", "close", "lift", "hold"]
    layout = grasping.cup_layout(seed)  # what the seed drew: the cup as it stands
    cylinder = layout.cylinder()
    robot = wbcf.Robot(wbcf.Description("tx90", tool="gripper", scene=grasping.cup_scene(seed)))
    log = result.log

    def tcp(tick: int) -> pin.SE3:
        robot.update(log.q[tick], log.v[tick])
        return robot.transform(grasping.TCP).copy()

    phi, point, rotation = _brute_force(cylinder, tcp(0))
    assert m["rim_angle_deg"] == pytest.approx(math.degrees(phi), abs=1e-3)
    for phase in ("descend", "close"):  # the jaws about to close, and closed on the wall
        pose = tcp(_last_tick(result, phase))
        assert np.linalg.norm(pose.translation - point) < 1e-3 * GRASP_MM, phase
        turn = np.linalg.norm(pin.log3(rotation.T @ pose.rotation))
        assert math.degrees(turn) < GRASP_DEG, phase
        # each constraint of §8.6.1, written out: the axis in the jaws' plane (normal: tool
        # y), the TCP on the rim circle and the top plane, the fingers along the axis
        w = pose.translation - cylinder.center
        height = float(w @ cylinder.axis)
        assert abs(float(pose.rotation[:, 1] @ w)) < 1e-3 * GRASP_MM
        assert abs(np.linalg.norm(w - height * cylinder.axis) - cylinder.radius) < 1e-3 * GRASP_MM
        assert abs(height) < 1e-3 * GRASP_MM
        tilt = math.acos(min(1.0, abs(float(pose.rotation[:, 2] @ cylinder.axis))))
        assert math.degrees(tilt) < GRASP_DEG
    # the cup where the run left it (the plant), risen by the lift: 0.1 m ± 5 mm
    lift, hold = result.store["lift"], result.store["hold"]
    assert lift == pytest.approx(0.1) and hold == pytest.approx(2.0)
    risen = result.plant.data.body("cup").xpos[2] - layout.base[2]  # type: ignore[union-attr]
    assert abs(1e3 * risen - 1e3 * lift) < LIFT_MM
    assert m["height_gain_mm"] == pytest.approx(1e3 * risen, abs=m["cup_pushed_mm"] + 0.05)
    assert result.time_in("hold") >= hold - 1e-9
    assert m["slip_mm"] < SLIP_MM, m
    assert 1e3 * WALL - 0.5 < m["width_held_mm"] < 1e3 * WALL + 2.0, m
    # the jaws closed on the wall in far less than the phase's 2 s, pressing with the grip
    assert m["durations_s"]["close"] < 1.0


@pytest.mark.parametrize(("app", "solver", "seed"), APP_RUNS)
def test_rim_grasping_metrics_match_their_reference(app: str, solver: str, seed: int) -> None:
    measured = app_result(solver, seed).metrics
    reference = APP_REFERENCE["runs"][app][solver][str(seed)]
    tolerance = APP_REFERENCE["tolerance"][app]
    off = off_reference(measured, reference, tolerance)
    assert not off, f"(measured, reference) beyond {tolerance}: {off}"
