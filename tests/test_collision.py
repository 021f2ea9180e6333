"""The collision world: coal against MuJoCo and python-fcl, witness Jacobians, broad phase,
penetration."""

from __future__ import annotations

import math

import coal
import fcl
import mujoco
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from scipy.optimize import minimize, minimize_scalar

import wbcf
from tests.helpers import random_state
from wbcf import collision
from wbcf.collision import (
    GJK_TOLERANCE,
    Box,
    Capsule,
    CollisionModel,
    Cylinder,
    ObstacleNotFound,
    Sphere,
    point_acceleration,
)
from wbcf.errors import ConfigurationError

# One obstacle of each primitive type around the TX90's workspace (MuJoCo sizes: half sizes).
OBSTACLES_MJCF = """
<mujoco model="primitives">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="ob_sphere" type="sphere" size="0.08" pos="0.45 0.30 0.70"/>
    <geom name="ob_capsule" type="capsule" size="0.05 0.12" pos="0.50 -0.30 0.50"
          euler="0.3 0.5 0.1"/>
    <geom name="ob_box" type="box" size="0.10 0.07 0.12" pos="-0.40 0.40 0.60"
          euler="0.2 -0.4 0.7"/>
    <geom name="ob_cylinder" type="cylinder" size="0.07 0.10" pos="-0.40 -0.45 0.80"
          euler="1.0 0.3 0.0"/>
  </worldbody>
</mujoco>
"""
OBSTACLE_TYPES = {"ob_sphere": "sphere", "ob_capsule": "capsule", "ob_box": "box"}
OBSTACLE_TYPES["ob_cylinder"] = "cylinder"


@pytest.fixture(scope="module")
def primitives() -> tuple[wbcf.Description, CollisionModel, wbcf.Robot]:
    description = wbcf.Description("tx90", scene=OBSTACLES_MJCF)
    world = CollisionModel.from_description(description)
    return description, world, wbcf.Robot(description)


#: The world's request: signed, GJK and EPA at wbcf.collision.GJK_TOLERANCE.
_COAL = coal.DistanceRequest()
_COAL.gjk_tolerance = _COAL.epa_tolerance = GJK_TOLERANCE


def _shape_name(geom: object) -> str:
    return type(getattr(geom, "shape", None)).__name__.lower()


# ---------------------------------------------------------------------------------- distances
def test_distances_agree_with_mujoco_for_every_primitive_pair(primitives, rng) -> None:
    """100 configurations: every robot geom (capsules, cylinders) against a sphere, capsule,
    box and cylinder obstacle, and the robot's self pairs, within 1e-4 m of mj_geomDistance.

    MuJoCo 4's native CCD is exact for these pairs (see the next test), so it is the reference
    here; penetration depths are defined differently (MuJoCo's box-capsule and GJK/EPA's), so
    penetrating pairs only have to agree on the sign.
    """
    description, world, robot = primitives
    plant = description.compile_plant()
    data = mujoco.MjData(plant)
    gid = {plant.geom(g).name: g for g in range(plant.ngeom)}
    fromto = np.zeros(6)
    worst: dict[tuple[str, str], float] = {}
    compared = 0
    for _ in range(100):
        q, _ = random_state(robot, rng)
        robot.update(q, np.zeros(robot.nv))
        world.place(robot)
        data.qpos[:] = q
        mujoco.mj_kinematics(plant, data)
        pairs = [(g.name, o) for g in world.robot_geoms for o in OBSTACLE_TYPES]
        pairs += world.self_pair_names
        for a, b in pairs:
            d, point_a, point_b = world.distance(a, b)
            reference = mujoco.mj_geomDistance(plant, data, gid[a], gid[b], 10.0, fromto)
            kind_b = OBSTACLE_TYPES[b] if b in OBSTACLE_TYPES else _shape_name(world.geom(b))
            kind = (_shape_name(world.geom(a)), kind_b)
            if reference > 1e-3:
                error = abs(d - reference)
                worst[kind] = max(worst.get(kind, 0.0), error)
                # witness points need not be MuJoCo's (not unique for parallel features)
                assert np.linalg.norm(point_a - point_b) == pytest.approx(d, abs=1e-7)
                compared += 1
            elif reference < -1e-3:
                assert d < 0, f"{a}-{b}: MuJoCo says penetration {reference}, FCL {d}"
    assert compared > 2000
    assert set(worst) >= {(s, o) for s in ("capsule", "cylinder") for o in OBSTACLE_TYPES.values()}
    assert max(worst.values()) < 1e-4, worst


def _point_distance(kind: str, centre: np.ndarray, R: np.ndarray, size: tuple, x: np.ndarray):
    p = R.T @ (x - centre)
    if kind == "box":
        h = np.asarray(size)
        return float(np.linalg.norm(p - np.clip(p, -h, h)))
    r, h = size
    if kind == "cylinder":
        return math.hypot(max(math.hypot(p[0], p[1]) - r, 0.0), max(abs(p[2]) - h, 0.0))
    return max(float(np.linalg.norm(p - [0.0, 0.0, np.clip(p[2], -h, h)])) - r, 0.0)  # capsule


def _exact(pair: str, a: tuple, b: tuple) -> float:
    """Independent distance by minimizing the exact point-to-shape distance of b over shape a
    (capsule: over its axis, minus its radius; cylinder: over its volume)."""
    (ka, ca, Ra, sa), (kb, cb, Rb, sb) = a, b
    if ka == "capsule":
        r, h = sa
        end0, end1 = ca - h * Ra[:, 2], ca + h * Ra[:, 2]
        ts = np.linspace(0.0, 1.0, 101)
        k = int(np.argmin([_point_distance(kb, cb, Rb, sb, end0 + t * (end1 - end0)) for t in ts]))
        best = minimize_scalar(
            lambda t: _point_distance(kb, cb, Rb, sb, end0 + t * (end1 - end0)),
            bounds=(ts[max(k - 1, 0)], ts[min(k + 1, 100)]),
            method="bounded",
            options={"xatol": 1e-12},
        )
        return float(best.fun) - r
    r, h = sa

    def on_cylinder(u: np.ndarray) -> float:
        rho, z = r * np.clip(u[0], 0, 1), h * np.clip(u[2], -1, 1)
        x = ca + Ra @ [rho * math.cos(u[1]), rho * math.sin(u[1]), z]
        return _point_distance(kb, cb, Rb, sb, x)

    starts = [(1.0, th, z) for th in np.linspace(0, 2 * np.pi, 8, endpoint=False) for z in (-1, 1)]
    return min(
        minimize(on_cylinder, s, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-14}).fun
        for s in starts
    )


@pytest.mark.parametrize(
    "pair", ["capsule-box", "capsule-cylinder", "cylinder-box", "cylinder-cylinder"]
)
def test_mujoco_reference_is_exact_where_it_runs_gjk(pair: str, rng) -> None:
    """The pairs MuJoCo (and coal) solve with GJK rather than in closed form: both are checked
    against an independent exact minimization (MuJoCo's native CCD: ~1e-9 m here; the world's
    coal at its GJK tolerance of 1e-10 m: ~1e-9 m; python-fcl in millimetres, the world's
    backend before coal: ~1e-7 m; in metres up to 2e-4 m off)."""
    sizes = {"capsule": (0.06, 0.15), "cylinder": (0.07, 0.12), "box": (0.1, 0.05, 0.2)}
    ka, kb = pair.split("-")
    xml = f"""<mujoco><worldbody>
      <body mocap="true"><geom type="{ka}" size="{" ".join(map(str, sizes[ka]))}"/></body>
      <body mocap="true"><geom type="{kb}" size="{" ".join(map(str, sizes[kb]))}"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    shape = {"capsule": Capsule(*sizes["capsule"]), "cylinder": Cylinder(*sizes["cylinder"])}
    shape["box"] = Box(sizes["box"])
    world = CollisionModel([], [], influence_distance=1.0)
    world.add_obstacle("a", shape[ka])
    world.add_obstacle("b", shape[kb])
    checked = 0
    while checked < 8:
        poses = [pin.SE3.Random() for _ in range(2)]
        for k, T in enumerate(poses):
            T.translation = rng.uniform(-0.3, 0.3, 3)
            data.mocap_pos[k] = T.translation
            data.mocap_quat[k] = pin.Quaternion(T.rotation).coeffs()[[3, 0, 1, 2]]
        mujoco.mj_kinematics(model, data)
        d_mujoco = mujoco.mj_geomDistance(model, data, 0, 1, 1.0, None)
        if d_mujoco < 0.01:
            continue
        a = (ka, poses[0].translation, poses[0].rotation, sizes[ka])
        b = (kb, poses[1].translation, poses[1].rotation, sizes[kb])
        exact = _exact(pair, a, b)
        for k, T in enumerate(poses):
            world.set_obstacle_pose("ab"[k], T)
        oa, ob = world.obstacle("a"), world.obstacle("b")
        d_coal = coal.distance(
            oa.geometry, oa.transform, ob.geometry, ob.transform, _COAL, coal.DistanceResult()
        )
        assert abs(d_mujoco - exact) < 1e-6, (d_mujoco, exact)
        assert abs(d_coal - exact) < 1e-6, (d_coal, exact)
        checked += 1


def test_mesh_obstacles_match_their_primitive(primitives, rng) -> None:
    """A convex trimesh box measures like the Box primitive; a non-convex L of two boxes like
    the nearer of the two."""
    description, _, robot = primitives
    world = CollisionModel.from_description(description, scene_obstacles=False)
    pose = pin.SE3(pin.rpy.rpyToMatrix(0.2, -0.3, 0.5), np.array([0.5, 0.1, 0.5]))
    world.add_obstacle("box", Box((0.1, 0.15, 0.2)), pose)
    world.add_obstacle("mesh", trimesh.creation.box((0.2, 0.3, 0.4)), pose)
    part1 = trimesh.creation.box((0.3, 0.1, 0.1))
    part2 = trimesh.creation.box((0.1, 0.1, 0.3))
    part2.apply_translation([0.1, 0.0, 0.2])
    world.add_obstacle("ell", trimesh.util.concatenate([part1, part2]), [-0.5, 0.0, 0.6])
    world.add_obstacle("ell1", Box((0.15, 0.05, 0.05)), [-0.5, 0.0, 0.6])
    world.add_obstacle("ell2", Box((0.05, 0.05, 0.15)), [-0.4, 0.0, 0.8])
    for _ in range(30):
        q, _ = random_state(robot, rng)
        robot.update(q, np.zeros(robot.nv))
        world.place(robot)
        for g in world.robot_geoms:
            d_box = world.distance(g.name, "box")[0]
            if d_box > 1e-3:
                assert world.distance(g.name, "mesh")[0] == pytest.approx(d_box, abs=1e-6)
            d_ell = min(world.distance(g.name, "ell1")[0], world.distance(g.name, "ell2")[0])
            if d_ell > 1e-3:
                assert world.distance(g.name, "ell")[0] == pytest.approx(d_ell, abs=1e-6)


# ---------------------------------------------------------------------------------- broad phase
def test_broad_phase_hands_on_exactly_the_pairs_within_the_influence_distance(
    primitives, rng
) -> None:
    _, world, robot = primitives
    influence = world.influence_distance
    seen = 0
    for _ in range(40):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        world.update(robot)
        found = {p.pair: p.distance for p in world.obstacle_proximities + world.self_proximities}
        expected = {}
        for g in world.robot_geoms:
            for o in world.obstacles:
                d = world.distance(g.name, o)[0]
                if d < influence and g.moves:
                    expected[(g.name, o)] = d
        for a, b in world.self_pair_names:
            d = world.distance(a, b)[0]
            if d < influence:
                expected[(a, b)] = d
        assert found.keys() == expected.keys()
        for pair, d in found.items():
            assert d == expected[pair]
        seen += len(found)
    assert seen > 40


def test_self_pairs_follow_mujocos_contact_filter() -> None:
    description = wbcf.Description("tx90", tool="probe")
    world = CollisionModel.from_description(description, scene_obstacles=False)
    pairs = set(world.self_pair_names)
    assert ("link2_geom", "link4_geom") in pairs  # grandparent and grandchild
    assert ("base_geom", "link6_geom") in pairs
    # parent and child, one rigid group (flange geom and the tool), and the explicit exclude
    for excluded in [
        ("link1_geom", "link2_geom"),
        ("shoulder_geom", "link2_geom"),
        ("link5_geom", "link6_geom"),
        ("link6_geom", "tool/probe_ball"),
        ("link5_geom", "tool/probe_stick"),
        ("base_geom", "link1_geom"),
    ]:
        assert excluded not in pairs and excluded[::-1] not in pairs
    assert ("link4_geom", "tool/probe_ball") in pairs
    assert "link6_visual" not in world.geom_names  # contype = conaffinity = 0
    allowed = CollisionModel.from_description(
        description, allowed=[("link2", "link4_geom")], scene_obstacles=False
    )
    assert ("link2_geom", "link4_geom") not in set(allowed.self_pair_names)
    assert len(allowed.self_pairs) == len(world.self_pairs) - 1
    with pytest.raises(ConfigurationError, match="link9"):
        CollisionModel.from_description(description, allowed=[("link2", "link9")])


def test_scene_geoms_become_obstacles() -> None:
    description = wbcf.Description("tx90", scene="box_edge")
    world = CollisionModel.from_description(description)
    assert set(world.obstacles) == {"floor", "box"}
    robot = wbcf.Robot(description)
    world.place(robot)  # neutral: arm upright; link1's capsule ends 0.12 m above the floor
    assert world.distance("link1_geom", "floor")[0] == pytest.approx(0.12, abs=1e-6)
    with pytest.raises(ObstacleNotFound, match="'box'"):
        world.obstacle("boxx")


# ---------------------------------------------------------------------------------- penetration
@pytest.mark.parametrize("shape", [Sphere(0.05), Capsule(0.04, 0.1), Box((0.05, 0.08, 0.1))])
def test_penetration_gives_negative_distance_and_an_outward_normal(shape) -> None:
    """An obstacle sunk 2 cm into the forearm: d ≈ -2 cm, and n points out of the obstacle
    (moving the robot point along n by |d| + 1 mm separates them)."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.place(robot)
    forearm = world.geom("link4_geom")  # capsule r = 0.06 along the forearm
    axis_point = forearm.pose.translation
    up = np.array([0.0, 0.0, 1.0])  # the forearm is nearly horizontal here
    extent = {Sphere: 0.05, Capsule: 0.14, Box: 0.1}[type(shape)]  # half height along z
    centre = axis_point + up * (0.06 + extent - 0.02)
    world.add_obstacle("o", shape, centre)
    world.update(robot)
    (p,) = [p for p in world.obstacle_proximities if p.a == "link4_geom"]
    assert p.penetrating
    assert p.distance == pytest.approx(-0.02, abs=2e-3)
    assert p.normal @ (-up) > 0.95
    # the robot point moved out along n by |d| + 1 mm clears the obstacle
    world.set_obstacle_pose("o", centre - p.normal * (abs(p.distance) + 1e-3))
    world.place(robot)
    assert world.distance("link4_geom", "o")[0] == pytest.approx(1e-3, abs=5e-4)


def test_touching_pair_keeps_its_last_normal() -> None:
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    robot.update(np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0]), np.zeros(6))
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.place(robot)
    top = world.geom("link4_geom").pose.translation + np.array([0.0, 0.0, 0.06])
    world.add_obstacle("o", Sphere(0.05), top + np.array([0.0, 0.0, 0.06]))
    world.update(robot)
    before = next(p for p in world.obstacle_proximities if p.a == "link4_geom")
    # sphere moved along the normal onto the witness point: touching, no direction from FCL
    world.set_obstacle_pose("o", before.point_a - before.normal * 0.05)
    world.update(robot)
    touching = next(p for p in world.obstacle_proximities if p.a == "link4_geom")
    assert abs(touching.distance) < 1e-6
    np.testing.assert_allclose(touching.normal, before.normal, atol=1e-9)


# ---------------------------------------------------------------------------------- Jacobians
def _distance_at(world: CollisionModel, robot: wbcf.Robot, q: np.ndarray, a: str, b: str):
    robot.update(q, np.zeros(robot.nv))
    world.place(robot)
    return world.distance(a, b)[0]


def test_repulsion_rows_match_finite_differences_of_the_distance(primitives, rng) -> None:
    """ḋ = J q̇ against central differences of d(q) on the manifold, for obstacle and self
    pairs; the look-ahead drift against the second difference of d along q̇ (q̈ = 0)."""
    description, world, robot = primitives
    probe = wbcf.Robot(description)
    checked = {"obstacle": 0, "self": 0}
    eps = 1e-4  # GJK pairs are exact to ~1e-9 m: noise ~1e-5 m/s, truncation ~1e-8 m/s
    for _ in range(60):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        world.update(robot, horizon=1e-4)
        rows = [p for p in world.obstacle_proximities + world.self_proximities if p.distance > 0]
        for p in rows:
            d = [
                _distance_at(world, probe, pin.integrate(robot.model, q, v * t), p.a, p.b)
                for t in (-eps, 0.0, eps)
            ]
            assert d[1] == p.distance
            assert p.velocity == pytest.approx((d[2] - d[0]) / (2 * eps), abs=1e-4, rel=1e-3)
            np.testing.assert_allclose(p.J @ v, p.velocity, atol=1e-12)
            if p.b == "ob_sphere":  # closed-form pair: d smooth to machine precision
                h = 2e-3
                dd = [
                    _distance_at(world, probe, pin.integrate(robot.model, q, v * t), p.a, p.b)
                    for t in (-h, 0.0, h)
                ]
                second = (dd[0] - 2 * dd[1] + dd[2]) / h**2
                assert p.drift == pytest.approx(second, abs=0.02, rel=0.02)
            checked[p.kind] += 1
        world.place(robot)
    assert checked["obstacle"] > 20 and checked["self"] > 20, checked


def test_point_acceleration_is_the_classical_acceleration_of_a_body_fixed_point(rng) -> None:
    """J̇_p q̇ = a_o + α × r + ω × (ω × r) against differences of the point's velocity J_p q̇
    along q(t) = q + q̇ t."""
    robot = wbcf.Robot("iiwa14")
    fid = robot.frame_id("link5")
    r_local = np.array([0.03, -0.02, 0.1])
    q, v = random_state(robot, rng)
    v = v * 4.0  # fast enough that ω × (ω × r) matters

    def point_velocity(t: float) -> np.ndarray:
        robot.update(pin.integrate(robot.model, q, v * t), v)
        T = robot.transform(fid)
        r = T.rotation @ r_local
        J = robot.jacobian(fid)
        return (J[:3] - pin.skew(r) @ J[3:]) @ v

    h = 1e-6
    fd = (point_velocity(h) - point_velocity(-h)) / (2 * h)
    robot.update(q, v)
    point = robot.transform(fid).act(r_local)
    analytic = point_acceleration(robot, fid, point)
    np.testing.assert_allclose(analytic, fd, atol=1e-5 * (1 + np.linalg.norm(fd)))
    w = robot.frame_velocity(fid)[3:]
    assert np.linalg.norm(np.cross(w, np.cross(w, point - robot.position(fid)))) > 0.1


def test_a_moving_obstacle_enters_the_distance_rate() -> None:
    """ḋ = J q̇ − nᵀ v_o, and the drift sees the obstacle's acceleration."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.place(robot)
    centre = world.geom("link4_geom").pose.translation + np.array([0.0, 0.05, 0.2])
    v_o, a_o = np.array([0.1, -0.3, -0.2]), np.array([0.0, 0.0, -2.0])
    world.add_obstacle("ball", Sphere(0.05), centre)
    world.set_obstacle_pose("ball", centre, velocity=v_o, acceleration=a_o)
    world.update(robot, horizon=1e-4)
    (p,) = [p for p in world.obstacle_proximities if p.a == "link4_geom"]
    assert p.velocity == pytest.approx(-p.normal @ v_o, abs=1e-12)

    def d_at(t: float) -> float:
        world.set_obstacle_pose("ball", centre + v_o * t + 0.5 * a_o * t * t)
        world.place(robot)
        return world.distance("link4_geom", "ball")[0]

    h = 1e-3
    assert p.velocity == pytest.approx((d_at(h) - d_at(-h)) / (2 * h), abs=1e-6)
    assert p.drift == pytest.approx((d_at(h) - 2 * d_at(0.0) + d_at(-h)) / h**2, abs=0.01)


def test_update_is_done_once_per_tick_unless_something_moved() -> None:
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.add_obstacle("ball", Sphere(0.05), [0.5, 0.05, 0.95])
    robot.update(np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0]), np.zeros(6))
    world.update(robot)
    first = world.obstacle_proximities
    world.update(robot)
    assert world.obstacle_proximities is first
    world.set_obstacle_pose("ball", [0.5, 0.05, 1.0])
    world.update(robot)
    assert world.obstacle_proximities is not first
    assert {p.a for p in world.obstacle_proximities} >= {"link4_geom"}


def test_the_broad_phase_follows_obstacles_added_moved_and_removed_after_a_tick() -> None:
    """The broad phase's candidate arrays are made at the first tick: an obstacle added, moved
    (its rows set in place) or removed after it is seen, as the distances say, at the next."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.add_obstacle("far", Sphere(0.05), [3.0, 0.0, 1.0])
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))

    def near() -> dict[tuple[str, str], float]:
        world.update(robot, force=True)
        return {p.pair: p.distance for p in world.obstacle_proximities}

    def expected() -> dict[tuple[str, str], float]:
        out = {}
        for g in world.robot_geoms:
            for name in world.obstacles:
                d = world.distance(g.name, name)[0]
                if g.moves and d < world.influence_distance:
                    out[(g.name, name)] = d
        return out

    assert near() == {} == expected()
    world.add_obstacle("ball", Sphere(0.05), [0.5, 0.05, 0.95])
    found = near()
    assert found == expected() and {a for a, _ in found} >= {"link4_geom"}
    world.set_obstacle_pose("far", [0.5, 0.05, 1.0])  # the far ball next to the arm
    found = near()
    assert found == expected() and {b for _, b in found} == {"ball", "far"}
    world.set_obstacle_pose("ball", [-3.0, 0.0, 1.0])
    found = near()
    assert found == expected() and {b for _, b in found} == {"far"}
    world.remove_obstacle("far")
    assert near() == {} == expected()


def test_pairs_with_a_mesh_are_bounded_first_and_follow_obstacles_moved_after_a_tick(
    rng,
) -> None:
    """The pairs of two primitives are all measured exactly (one pin.computeDistances); a pair
    with a mesh goes through the bounding-volume test of the candidate arrays first. Either
    way the update hands on exactly the pairs within the influence distance, with
    distance()'s values, as meshes (a convex box, a non-convex L) are moved, added and
    removed between ticks."""
    description = wbcf.Description("tx90", tool="probe")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, scene_obstacles=False)
    world.add_obstacle("ball", Sphere(0.05), [0.5, 0.05, 0.95])
    world.add_obstacle("mesh", trimesh.creation.box((0.2, 0.3, 0.4)), [3.0, 0.0, 1.0])
    part1, part2 = trimesh.creation.box((0.3, 0.1, 0.1)), trimesh.creation.box((0.1, 0.1, 0.3))
    part2.apply_translation([0.1, 0.0, 0.2])
    ell = trimesh.util.concatenate([part1, part2])

    def check() -> set[tuple[str, str]]:
        world.update(robot, force=True)
        found = {p.pair: p.distance for p in world.obstacle_proximities + world.self_proximities}
        expected = {}
        for g in world.robot_geoms:
            for name in world.obstacles:
                d = world.distance(g.name, name)[0]
                if g.moves and d < world.influence_distance:
                    expected[(g.name, name)] = d
        for a, b in world.self_pair_names:
            d = world.distance(a, b)[0]
            if d < world.influence_distance:
                expected[(a, b)] = d
        assert found == expected
        return {b for _, b in found}

    seen: set[str] = set()
    for k in range(40):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        if k == 10:
            world.add_obstacle("ell", ell, [0.4, -0.3, 0.8])
        if k == 30:
            world.remove_obstacle("ell")
        centre = robot.position("flange") + rng.uniform(-0.15, 0.15, 3)
        world.set_obstacle_pose("mesh", pin.SE3(pin.SE3.Random().rotation, centre))
        if "ell" in world.obstacles:
            world.set_obstacle_pose("ell", robot.position("link4") + rng.uniform(-0.2, 0.2, 3))
        seen |= check()
    assert seen >= {"ball", "mesh", "ell"}, seen


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_a_distance_moves_no_more_than_its_sweep_bound(robot_name: str, rng, monkeypatch) -> None:
    """The bound that lets the broad phase skip a pair: between two configurations, small or
    large steps, a checked pair apart at one of them is at the other no closer than that
    distance less Σ_j |Δq_j| L_j (its geoms' L_j: hinges of both robots, the iiwa's unaligned
    one included). (Penetration depths are left out: EPA's jump between features, and a pair
    below the influence distance is measured anyway.)"""
    monkeypatch.setattr(collision, "SWEEP_PAIRS", 0)  # the bound with a few pairs too
    description = wbcf.Description(robot_name, scene=OBSTACLES_MJCF)
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description)
    robot.update(*random_state(robot, rng))
    world.update(robot)
    scene = world._scene
    assert scene is not None and scene.sweep is not None
    keys = [scene.keys[k] for k in scene.direct]
    assert any(key[0] == "self" for key in keys) and any(key[0] == "obstacle" for key in keys)

    def distances(q: np.ndarray) -> np.ndarray:
        robot.update(q, np.zeros(robot.nv))
        world.place(robot)
        names = [
            (world.robot_geoms[i].name, b if isinstance(b, str) else world.robot_geoms[b].name)
            for _, i, b in keys
        ]
        return np.array([world.distance(a, b)[0] for a, b in names])

    tightest = np.inf
    for step in (1e-3, 1e-2, 0.1, 1.0):
        for _ in range(15):
            q0, _ = random_state(robot, rng)
            q1 = q0 + step * rng.uniform(-1.0, 1.0, robot.nv)
            bound = scene.sweep @ np.abs(q1 - q0)
            d0, d1 = distances(q0), distances(q1)
            for a, b in ((d0, d1), (d1, d0)):
                apart = a > 0
                assert np.all(b[apart] >= a[apart] - bound[apart] - 1e-9), step
                if apart.any():
                    tightest = min(tightest, float((b - (a - bound))[apart].min()))
    assert tightest < 0.05  # not a vacuous bound


def test_pairs_skipped_by_the_sweep_bound_are_the_far_ones_along_a_smooth_path(
    rng, monkeypatch
) -> None:
    """Along a smooth closed path (small steps, as in a control loop, with a moving ball) the
    update measures only the pairs its sweep bound cannot rule out, and hands on exactly the
    pairs within the influence distance, with distance()'s values, at every tick."""
    monkeypatch.setattr(collision, "SWEEP_PAIRS", 0)
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description)
    world.add_obstacle("ball", Sphere(0.06), [0.6, 0.0, 0.8])
    q0, _ = random_state(robot, rng)
    q1 = q0 + rng.uniform(-1.0, 1.0, robot.nv)
    skipped = measured = 0
    for t in np.linspace(0.0, 1.0, 300):
        q = q0 + (q1 - q0) * (3 * t**2 - 2 * t**3)
        robot.update(q, np.zeros(robot.nv))
        world.set_obstacle_pose("ball", [0.6, 0.0, 0.5 + 0.5 * t])
        world.update(robot)
        found = {p.pair: p.distance for p in world.obstacle_proximities + world.self_proximities}
        expected = {}
        for g in world.robot_geoms:
            for name in world.obstacles:
                d = world.distance(g.name, name)[0]
                if g.moves and d < world.influence_distance:
                    expected[(g.name, name)] = d
        for a, b in world.self_pair_names:
            d = world.distance(a, b)[0]
            if d < world.influence_distance:
                expected[(a, b)] = d
        assert found == expected
        scene = world._scene
        assert scene is not None
        fresh = np.all(scene.anchor_q == q, axis=1)
        skipped += int((~fresh).sum())
        measured += int(fresh.sum())
    assert skipped > measured, (skipped, measured)


MESH_ROBOT = """
<mujoco model="meshbot">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <asset>
    <mesh name="wedge" vertex="0 0 0  0.2 0 0  0 0.1 0  0 0 0.15  0.2 0.1 0  0.1 0.05 0.2"/>
  </asset>
  <worldbody>
    <body name="base_link">
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="joint1" axis="0 0 1" range="-3 3"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <body name="link2" pos="0 0 0.1">
          <joint name="joint2" axis="0 1 0" range="-2 2"/>
          <inertial pos="0 0 0.1" mass="1" diaginertia="0.01 0.01 0.01"/>
          <geom name="wedge_geom" type="mesh" mesh="wedge" pos="0.05 0 0.1" euler="0.3 0.2 0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_a_robot_mesh_geom_is_its_convex_hull_as_in_mujoco(rng) -> None:
    scene = """<mujoco><worldbody>
      <geom name="ball" size="0.05" pos="0.25 0.1 0.35"/>
    </worldbody></mujoco>"""
    description = wbcf.Description(MESH_ROBOT, scene=scene)
    world = CollisionModel.from_description(description)
    assert isinstance(world.geom("wedge_geom").shape, trimesh.Trimesh)
    plant = description.compile_plant()
    data = mujoco.MjData(plant)
    robot = wbcf.Robot(description)
    wedge, ball = plant.geom("wedge_geom").id, plant.geom("ball").id
    compared = 0
    for _ in range(50):
        q = rng.uniform(-1.5, 1.5, 2)
        robot.update(q, np.zeros(2))
        world.place(robot)
        data.qpos[:] = q
        mujoco.mj_kinematics(plant, data)
        reference = mujoco.mj_geomDistance(plant, data, wedge, ball, 10.0, None)
        if reference > 1e-3:
            assert world.distance("wedge_geom", "ball")[0] == pytest.approx(reference, abs=1e-6)
            compared += 1
    assert compared > 30


def _fcl_geometry(shape: object) -> fcl.CollisionGeometry:
    """The python-fcl geometry of a primitive, in millimetres: the world's backend before coal."""
    k = 1000.0
    if isinstance(shape, Sphere):
        return fcl.Sphere(k * shape.radius)
    if isinstance(shape, Capsule):
        return fcl.Capsule(k * shape.radius, 2 * k * shape.half_length)
    if isinstance(shape, Cylinder):
        return fcl.Cylinder(k * shape.radius, 2 * k * shape.half_length)
    assert isinstance(shape, Box)
    return fcl.Box(*(2 * k * np.asarray(shape.half_extents)))


def _fcl_distance(shape_a: object, Ta: pin.SE3, shape_b: object, Tb: pin.SE3) -> float:
    """python-fcl's distance [m]: unsigned, and signed (EPA) when overlapping."""
    objects = [
        fcl.CollisionObject(_fcl_geometry(shape), fcl.Transform(T.rotation, 1000.0 * T.translation))
        for shape, T in ((shape_a, Ta), (shape_b, Tb))
    ]
    unsigned = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=False)
    d = fcl.distance(*objects, unsigned, fcl.DistanceResult())
    if d < 0:
        signed = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        d = min(fcl.distance(*objects, signed, fcl.DistanceResult()), 0.0)
    return d / 1000.0


def _coal_distance(geometry_a: object, Ta: pin.SE3, geometry_b: object, Tb: pin.SE3) -> float:
    """coal's signed distance [m] of two geometries at fresh transforms."""
    return float(
        coal.distance(
            geometry_a,
            coal.Transform3s(Ta.rotation, Ta.translation),
            geometry_b,
            coal.Transform3s(Tb.rotation, Tb.translation),
            _COAL,
            coal.DistanceResult(),
        )
    )


def test_coal_rows_match_python_fcl_and_fresh_transforms_over_random_configurations(rng) -> None:
    """The world (coal, a bounding-volume broad phase, transforms set in place, the geoms
    welded to the world placed once, the look-ahead on transforms of its own) against its
    backend before (python-fcl in millimetres) and against coal at fresh transforms, over
    random configurations of the box-edge scene with a moving ball: the same pairs within the
    influence distance; python-fcl's distance within 1e-6 m (apart: its GJK's ~1e-7 m;
    overlapping, EPA against EPA, within 1e-4 m); the row, rate and look-ahead drift those of
    coal at fresh transforms (at q + q̇ h for the look-ahead) to 1e-9; and distance() after
    the update at the robot's poses (the look-ahead moved nothing)."""
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, self_collision=False)
    ball_velocity = np.array([0.1, -0.2, 0.05, 0.0, 0.0, 0.0])
    world.add_obstacle("ball", Sphere(0.06), [0.6, 0.0, 0.8], velocity=ball_velocity)
    h = world.horizon
    model = robot.model
    ahead_data = model.createData()
    checked = penetrating = 0
    for _ in range(60):
        q, v = random_state(robot, rng)
        ball = pin.SE3(pin.SE3.Random().rotation, rng.uniform([0.3, -0.4, 0.3], [0.9, 0.4, 1.2]))
        world.set_obstacle_pose("ball", ball, velocity=ball_velocity)
        robot.update(q, v)
        world.update(robot)
        rows = {p.pair: p for p in world.obstacle_proximities}
        pin.framesForwardKinematics(model, ahead_data, pin.integrate(model, q, v * h))
        expected = set()
        for g in world.robot_geoms:
            if not g.moves:
                continue
            T = robot.data.oMf[g.frame_id] * g.offset
            T_ahead = ahead_data.oMf[g.frame_id] * g.offset
            for name, o in world.obstacles.items():
                d = _coal_distance(g.geometry, T, o.geometry, o.pose)
                d_fcl = _fcl_distance(g.shape, T, o.shape, o.pose)
                assert abs(d - d_fcl) < (1e-6 if d_fcl > 0 else 1e-4), (g.name, name, d, d_fcl)
                assert world.distance(g.name, name)[0] == pytest.approx(d, abs=1e-12)
                if d >= world.influence_distance:
                    continue
                expected.add((g.name, name))
                p = rows[(g.name, name)]
                assert p.distance == pytest.approx(d, abs=1e-12)
                if d <= 0.0:
                    penetrating += 1
                    continue
                pa, pb = p.point_a, p.point_b
                assert np.linalg.norm(pa - pb) == pytest.approx(d, abs=1e-9)
                np.testing.assert_allclose(p.normal, (pa - pb) / d, atol=1e-9)
                J6 = pin.getFrameJacobian(model, robot.data, g.frame_id, pin.LOCAL_WORLD_ALIGNED)
                r = pa - robot.data.oMf[g.frame_id].translation
                n = p.normal
                J = n @ (J6[:3] - pin.skew(r) @ J6[3:])
                np.testing.assert_allclose(p.J, J, atol=1e-9)
                rate = float(J @ v) - float(n @ o.point_velocity(pb))
                assert abs(p.velocity - rate) < 1e-9
                T_o = o.pose_after(h) if o.moves else o.pose
                d_ahead = _coal_distance(g.geometry, T_ahead, o.geometry, T_o)
                drift = 2.0 * (d_ahead - d - rate * h) / h**2
                assert abs(p.drift - drift) < 1e-6 * max(1.0, abs(drift)), (p.drift, drift)
                checked += 1
        assert set(rows) == expected
    assert checked > 50 and penetrating > 0, (checked, penetrating)
