"""Obstacle and self-collision avoidance: the rows, and closed loops in MuJoCo with both solvers.

Every closed loop measures, at every tick, the distances on the plant's own state with a
separate FCL world (``CollisionModel.measure``) and counts MuJoCo's contacts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.collision import CollisionModel, ObstacleNotFound, Sphere
from wbcf.constraints import (
    JointLimits,
    ObstacleAvoidance,
    SelfCollisionAvoidance,
    SingularityAvoidance,
    TorqueLimits,
)
from wbcf.errors import ConfigurationError
from wbcf.loop import run
from wbcf.tasks import JointTask, PoseTask, PositionTask, PostureTask

DT = 0.002
TX90_START = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
IIWA_START = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
SAFETY = 0.02


@dataclass
class Watch:
    """What a closed loop did near its obstacles, tick by tick (plant's state)."""

    distances: list[float] = field(default_factory=list)
    closest: list[tuple[str, str]] = field(default_factory=list)
    contacts: int = 0
    flange: list[pin.SE3] = field(default_factory=list)

    @property
    def minimum(self) -> float:
        return min(self.distances)


def watched_run(
    controller: wbcf.Controller,
    plant: wbcf.MujocoPlant,
    duration: float,
    monitor: CollisionModel,
    kind: str,
    before: Callable[[float], None] | None = None,
    frame: str = "flange",
) -> tuple[wbcf.loop.Log, Watch]:
    """Run the loop; record the smallest robot-obstacle ("obstacle") or self ("self") distance
    and MuJoCo's contacts of that kind at every tick."""
    watch = Watch()
    robot = wbcf.Robot(controller.robot.description)
    m = plant.model
    robot_geoms = {m.geom(g.name).id for g in monitor.robot_geoms}

    def on_tick(k: int, t: float, c: wbcf.Controller) -> None:
        if before is not None:
            before(t)
        state = plant.state()
        robot.update(state.q, state.v)
        measured = monitor.measure(robot)
        pairs = {
            pair: d
            for pair, d in measured.items()
            if (pair[1] in monitor.obstacles) == (kind == "obstacle")
        }
        pair, d = min(pairs.items(), key=lambda item: item[1], default=(("", ""), np.inf))
        watch.distances.append(d)
        watch.closest.append(pair)
        watch.flange.append(robot.transform(frame).copy())
        contact = plant.data.contact
        for i in range(plant.data.ncon):
            g1, g2 = int(contact.geom1[i]), int(contact.geom2[i])
            mine = (g1 in robot_geoms) + (g2 in robot_geoms)
            watch.contacts += mine == (1 if kind == "obstacle" else 2)

    log = run(controller, plant, duration, on_tick=on_tick)
    return log, watch


def pose_errors(T: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    return (
        float(np.linalg.norm(T.translation - target.translation)),
        float(np.linalg.norm(pin.log3(target.rotation.T @ T.rotation))),
    )


# ---------------------------------------------------------------------------------- rows
def test_rows_of_both_forms() -> None:
    """Far from every obstacle: no rows. Near: one damper row per pair for the QP, and the
    lock only with the rows that push away, unilateral toward decreasing d (sign −1)."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, scene_obstacles=False)
    constraint = ObstacleAvoidance(world)
    robot.update(TX90_START, np.zeros(6))
    world.add_obstacle("ball", Sphere(0.05), [0.44, 0.05, 1.5])
    assert constraint.inequalities(robot, DT).C is None
    assert constraint.locks(robot, DT).locks == ()
    world.place(robot)
    forearm = world.geom("link4_geom").pose.translation  # capsule of radius 6 cm
    world.set_obstacle_pose("ball", forearm + np.array([0.0, 0.0, 0.17]))  # ~6 cm above it
    robot.update(TX90_START, np.zeros(6))
    terms = constraint.inequalities(robot, DT)
    rows = constraint.proximities(robot, DT)
    assert terms.C is not None and terms.lower is not None and terms.upper is not None
    assert terms.C.shape == (len(rows), 6) and np.all(np.isinf(terms.upper))
    target = SAFETY + constraint.buffer
    for k, p in enumerate(rows):
        expected = -20.0 * p.velocity - 100.0 * (p.distance - target) - p.drift
        assert terms.lower[k] == pytest.approx(expected)
    assert constraint.locks(robot, DT).locks == ()  # at rest, 6 cm away: no push
    # approaching at 1 m/s: the pair pushes
    (row,) = [p for p in rows if p.a == "link4_geom"]
    robot.update(TX90_START, -row.J / float(row.J @ row.J))
    (found,) = constraint.locks(robot, DT).locks
    lock = found.terms
    assert found.release == "reference" and lock.dim >= 1
    assert np.all(lock.unilateral == -1.0) and np.all(lock.acc_ref > 0)
    assert np.all(lock.velocity < 0)


def test_constructor_errors() -> None:
    description = wbcf.Description("tx90", scene="floor")
    world = CollisionModel.from_description(description, self_collision=False)
    with pytest.raises(ConfigurationError, match="influence_distance"):
        ObstacleAvoidance(world, safety_distance=0.2, influence_distance=0.1)
    with pytest.raises(ObstacleNotFound, match="floor"):
        ObstacleAvoidance(world, obstacles=["flor"])
    with pytest.raises(ConfigurationError, match="self-collision"):
        SelfCollisionAvoidance(world)
    with pytest.raises(ConfigurationError, match="CollisionModel"):
        ObstacleAvoidance("world")  # type: ignore[arg-type]


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_no_effect_far_from_obstacles(solver: str, rng) -> None:
    """With every obstacle beyond the influence distance, the command is the same as without
    the constraint."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, self_collision=False)
    world.add_obstacle("far", Sphere(0.1), [0.0, 0.0, 3.0])
    robot.update(TX90_START, np.zeros(6))
    target = robot.transform("flange").copy()
    target.translation += [0.1, -0.1, 0.05]

    def stack(*extra: object) -> wbcf.Stack:
        return wbcf.Stack(
            [JointLimits(), TorqueLimits(), *extra], PoseTask("flange", target), PostureTask()
        )

    with_it = wbcf.Controller(wbcf.Robot(description), stack(ObstacleAvoidance(world)), solver)
    without = wbcf.Controller(wbcf.Robot(description), stack(), solver)
    for _ in range(5):
        q = TX90_START + rng.uniform(-0.2, 0.2, 6)
        v = rng.normal(scale=0.3, size=6)
        np.testing.assert_allclose(with_it.step(q, v).tau, without.step(q, v).tau, atol=1e-9)


# ---------------------------------------------------------------------------------- closed loops
def reach_past_box_edge(solver: str, avoid: bool = True) -> tuple[Watch, pin.SE3]:
    """TX90 with the probe tool: its tip goes from in front of the box to behind its edge."""
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(TX90_START)
    robot.update(TX90_START, np.zeros(6))
    tip = robot.transform("tool/tip")
    target = pin.SE3(tip.rotation, np.array([0.5, 0.55, 0.5]))  # behind the box, 0.65 m away
    world = CollisionModel.from_description(description, self_collision=False)
    safety = [ObstacleAvoidance(world)] if avoid else []
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), *safety],
        PoseTask("tool/tip", target, kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0),
        PostureTask(TX90_START, kp=10.0),
    )
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    log, watch = watched_run(controller, plant, 3.5, monitor, "obstacle", frame="tool/tip")
    assert all(log.ok), log.messages
    return watch, target


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_reach_past_a_box_edge_keeps_the_safety_distance(solver: str) -> None:
    """Every robot-obstacle distance ≥ 2 cm at every tick, no contact, and the target behind
    the box edge reached (measured: min 2.57 cm null-space, 2.46 cm stacked QP)."""
    watch, target = reach_past_box_edge(solver)
    assert watch.minimum >= SAFETY, (watch.minimum, watch.closest[np.argmin(watch.distances)])
    assert watch.minimum < SAFETY + 0.01  # the constraint was active: it went round the edge
    assert watch.contacts == 0
    position, angle = pose_errors(watch.flange[-1], target)
    assert position < 1e-3 and angle < 1e-2, (position, angle)


def reach_past_box_edge_position_only(solver: str) -> tuple[wbcf.loop.Log, Watch]:
    """The reach past the box edge with a position task (3 rows: the tool's orientation is
    free) and a singularity guard, as tests/test_graph.py's file with a position task."""
    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(TX90_START)
    robot.update(TX90_START, np.zeros(6))
    world = CollisionModel.from_description(description, self_collision=False)
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), SingularityAvoidance(), ObstacleAvoidance(world)],
        PositionTask("tool/tip", np.array([0.5, 0.55, 0.5]), kp=100.0, max_linear_speed=0.5),
        PostureTask(TX90_START, kp=10.0),
    )
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    return watched_run(controller, plant, 3.5, monitor, "obstacle", frame="tool/tip")


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_position_only_reach_past_a_box_edge_keeps_the_safety_distance(solver: str) -> None:
    """With the orientation free the null-space lock went to −0.83 mm with 17 MuJoCo contacts
    and stopped 0.75 m from the target (the file's run: −1.4 mm, −11.5 mm before the
    contact-patch rows). Causes: the patch rows' drift had the α × r term with the wrong sign
    (alone it fixes the distance: 2.31 cm), and their rim points, fixed to the flange disk's
    body, let the lock meet a row by spinning joint 6 about the disk's own axis, which moves
    no part of the disk (48.8 rad/s; now 1.1 rad/s). Now ≥ 2 cm at every tick, no contact, the
    tip at the target (measured: min 2.200 cm null-space, 2.104 cm stacked QP). Tolerance:
    none below d_safe (the rows aim 2 mm above it, at d_t = 2.2 cm)."""
    log, watch = reach_past_box_edge_position_only(solver)
    assert watch.minimum >= SAFETY, (watch.minimum, watch.closest[np.argmin(watch.distances)])
    assert watch.minimum < SAFETY + 0.015  # the constraint was active
    assert watch.contacts == 0
    error = np.linalg.norm(watch.flange[-1].translation - np.array([0.5, 0.55, 0.5]))
    assert error < 1e-3, error
    if solver == "nullspace":  # the lock does not spin the flange disk (the stacked QP,
        # whose cylinder rows are the pair's own, turns joint 6 up to 13 rad/s, orientation free)
        assert np.abs(np.asarray(log.v)[:, 5]).max() < 5.0


def test_the_same_reach_without_avoidance_hits_the_box() -> None:
    watch, _ = reach_past_box_edge("hqp", avoid=False)
    assert watch.minimum < 0.0 and watch.contacts > 0


def slide_flange_on_box_top(solver: str) -> tuple[wbcf.loop.Log, Watch]:
    """TX90 without a tool: its flange turns face down and goes for a target 1 cm inside the
    top face of the box (z = 0.70 m), at its edge, then slides 0.25 m along it at 0.1 m/s: the
    flange disk (a cylinder, r = 3.7 cm) lies flat on the face at the safety distance and
    arrives over the edge still tilted."""
    description = wbcf.Description("tx90", scene="box_edge")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(TX90_START)
    robot.update(TX90_START, np.zeros(6))
    down = np.diag([1.0, -1.0, -1.0])
    start, speed, length = np.array([0.60, 0.40, 0.69]), 0.1, 0.25
    task = PoseTask(
        "flange", pin.SE3(down, start), kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0
    )
    world = CollisionModel.from_description(description, self_collision=False)
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )

    def slide(t: float) -> None:
        moving = 1.5 < t < 1.5 + length / speed
        s = min(max(t - 1.5, 0.0) * speed, length)
        task.set_target(pin.SE3(down, start + np.array([s, 0.0, 0.0])))
        task.set_target_motion([speed, 0, 0, 0, 0, 0] if moving else None)

    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), ObstacleAvoidance(world)],
        task,
        PostureTask(TX90_START, kp=10.0),
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    return watched_run(controller, plant, 4.0, monitor, "obstacle", before=slide)


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_flat_flange_sliding_on_a_box_face_keeps_the_safety_distance(solver: str) -> None:
    """The flat cap turns about its closest point within a tick: one witness row per pair let
    the null-space lock through to −1.0 mm and 68 MuJoCo contacts, with the torques saturated
    (the stacked QP: 2.197 cm). With the contact-patch rows (rim points against the separating
    plane) and the damper release rule: ≥ 2 cm at every tick, no contact, torques within their
    limits (measured: min 2.054 cm null-space, 2.197 cm stacked QP). Tolerance: none below d_safe,
    i.e. the constraint's own 2 mm buffer below the rows' target d_t = 2.2 cm; the lock's rows
    switching on and off cost up to 1.5 mm of it here."""
    log, watch = slide_flange_on_box_top(solver)
    assert watch.minimum >= SAFETY, (watch.minimum, watch.closest[np.argmin(watch.distances)])
    assert watch.minimum < SAFETY + 0.005  # it did press onto the face
    assert watch.contacts == 0
    # torque saturated at 1 tick of 2000 null-space (30 before), none stacked QP
    assert np.mean(log.ok) >= 0.999, [m for m in log.messages if m[1] != "ok"][:3]


def sphere_toward_forearm(solver: str, avoid: bool = True) -> tuple[Watch, pin.SE3]:
    """iiwa14 holding its flange pose; a 5 cm sphere comes at its forearm at 0.3 m/s for 1.13 s
    and stops where the forearm was (its surface 5.5 cm into the forearm's)."""
    start, velocity, moving = np.array([0.31, 0.40, 0.715]), np.array([0.0, -0.3, 0.0]), 1.13
    scene = f"""<mujoco model="ball"><worldbody>
      <body name="ball" mocap="true" pos="{start[0]} {start[1]} {start[2]}">
        <geom name="ball" type="sphere" size="0.05"/>
      </body></worldbody></mujoco>"""
    description = wbcf.Description("iiwa14", scene=scene)
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(IIWA_START)
    robot.update(IIWA_START, np.zeros(7))
    target = robot.transform("flange").copy()
    world = CollisionModel.from_description(description, self_collision=False)
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, self_collision=False
    )
    mocap = plant.model.body("ball").mocapid[0]

    def move_ball(t: float) -> None:
        position = start + velocity * min(t, moving)
        plant.data.mocap_pos[mocap] = position
        world.set_obstacle_pose("ball", position, velocity=velocity if t < moving else None)
        monitor.set_obstacle_pose("ball", position)

    safety = [ObstacleAvoidance(world)] if avoid else []
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), *safety],
        PoseTask("flange", target, kp=400.0),
        PostureTask(IIWA_START, kp=10.0),
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    log, watch = watched_run(controller, plant, 2.0, monitor, "obstacle", before=move_ball)
    assert all(log.ok), log.messages
    return watch, target


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_sphere_coming_at_the_forearm_is_evaded_while_the_flange_holds(solver: str) -> None:
    """Distance ≥ 2 cm at every tick and no contact. The elbow swings out (self-motion); the
    flange gives way only while the sphere moves faster than the joint speed limits let the
    elbow swing (measured: ≤ 2.4 mm, 0.32 rad null-space; ≤ 3.2 cm, 4 mrad stacked QP — the
    null-space solver spends the light wrist, the QP's least-torque metric the position) and
    is back on its pose within 0.1 mm once the sphere stops."""
    watch, target = sphere_toward_forearm(solver)
    assert watch.minimum >= SAFETY, (watch.minimum, watch.closest[np.argmin(watch.distances)])
    assert watch.contacts == 0
    transient = np.array([pose_errors(T, target) for T in watch.flange])
    assert transient[:, 0].max() < 0.05 and transient[:, 1].max() < 0.5
    position, angle = transient[-1]
    assert position < 1e-4 and angle < 1e-3, (position, angle)


def test_the_sphere_hits_the_forearm_without_avoidance() -> None:
    watch, _ = sphere_toward_forearm("hqp", avoid=False)
    assert watch.minimum < 0.0 and watch.contacts > 0


def fold(solver: str, avoid: bool = True) -> tuple[Watch, np.ndarray]:
    """TX90 driven to a configuration that folds the flange into its base column."""
    description = wbcf.Description("tx90")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=DT, physics_dt=0.001)
    plant.reset(TX90_START)
    robot.update(TX90_START, np.zeros(6))
    goal = np.array([0.0, 1.5, 2.5, 0.0, 0.8, 0.0])
    world = CollisionModel.from_description(description)
    safety = [SelfCollisionAvoidance(world, margin=SAFETY)] if avoid else []
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), *safety],
        JointTask(dict(zip(robot.joint_names, goal, strict=True)), kp=25.0, v_max=0.8),
    )
    monitor = CollisionModel.from_description(
        description, influence_distance=0.3, scene_obstacles=False
    )
    controller = wbcf.Controller(robot, stack, solver, dt=DT)
    log, watch = watched_run(controller, plant, 3.0, monitor, "self")
    assert all(log.ok), log.messages
    return watch, goal


@pytest.mark.parametrize("solver", ["nullspace", "hqp"])
def test_a_folding_target_keeps_every_self_collision_distance_above_the_margin(
    solver: str,
) -> None:
    """The goal puts the flange 6.8 cm into link 1; with the constraint every self-collision
    distance stays ≥ 2 cm (measured: 2.199 cm both) and MuJoCo sees no self-contact."""
    watch, _ = fold(solver)
    assert watch.minimum >= SAFETY, (watch.minimum, watch.closest[np.argmin(watch.distances)])
    assert watch.minimum < SAFETY + 0.005  # it did fold up to the margin
    assert watch.contacts == 0


def test_the_fold_without_the_constraint_collides() -> None:
    watch, _ = fold("hqp", avoid=False)
    assert watch.minimum < 0.0 and watch.contacts > 0
