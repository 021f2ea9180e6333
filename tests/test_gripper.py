"""The parallel gripper (models/tools/gripper.xml): the controller's rigid model of it against
the simulated fingers, the plant's gripper drive (width, grip force), and a task graph's
gripper (the phase key gripper:, the condition grasped: wbcf/graph/gripper.py)."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import wbcf
from tests.test_models import _discrepancies
from wbcf.errors import ConfigurationError
from wbcf.graph import GraphRunner, TaskGraphError, load_graph
from wbcf.graph.gripper import Grasped, GripperReading
from wbcf.graph.model import Context

Q_REST = [
    np.array([0.0, 0.35, 1.3, 0.0, 1.4915927, 0.0]),  # gripper down
    np.array([0.4, -0.3, 1.1, 0.7, -0.9, 1.2]),  # gripper sideways, turned
    np.array([-1.0, 0.8, 0.4, -1.5, 0.6, -2.0]),
]
FINGERS = ("tool/finger_a", "tool/finger_b")
FINGER_MASS = 0.05  # [kg], the file's


def _at_rest(plant: wbcf.MujocoPlant, q: np.ndarray, fingers: tuple[float, float]) -> None:
    """The plant's MuJoCo state at q, the fingers at the given joint positions, at rest."""
    m, d = plant.model, plant.data
    mujoco.mj_resetData(m, d)
    d.qpos[plant.qpos_addresses] = q
    for name, value in zip(FINGERS, fingers, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    mujoco.mj_forward(m, d)


def test_controller_model_leaves_the_fingers_out_and_carries_their_mass() -> None:
    bare = wbcf.Description("tx90")
    description = wbcf.Description("tx90", tool="gripper")
    assert description.joint_names == bare.joint_names
    assert description.tool_joints == list(FINGERS)
    assert description.pin_model.nq == description.pin_model.nv == 6
    plant = wbcf.MujocoPlant(description)
    assert plant.model.njnt == 8 and plant.model.nu == 8  # the fingers are simulated
    assert plant.tool_joint_names == list(FINGERS)
    assert plant.n_joints == 6 and plant.has_gripper
    pin_mass = sum(inertia.mass for inertia in description.pin_model.inertias)
    assert pin_mass == pytest.approx(float(np.sum(plant.model.body_mass)), abs=1e-9)
    assert pin_mass - float(np.sum(bare.robot_model.body_mass)) == pytest.approx(0.70, abs=1e-9)
    # the rigid model has the fingers where the file draws them: the joints' ref (20 mm)
    m = description.robot_model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    tcp = d.site("tool/tcp")
    for body, side in (("tool/finger_a", 1.0), ("tool/finger_b", -1.0)):
        offset = tcp.xmat.reshape(3, 3).T @ (d.body(body).xpos - tcp.xpos)
        np.testing.assert_allclose(offset, [side * 0.02, 0.0, -0.04], atol=1e-12)


def test_rigid_model_kinematics_and_dynamics_match_mujoco() -> None:
    worst = _discrepancies("tx90", "gripper", n_samples=20, seed=3)
    assert max(worst.values()) < 1e-8, worst


@pytest.mark.parametrize("q", Q_REST, ids=["down", "sideways", "turned"])
def test_gravity_torque_of_the_gripper_matches_mujoco_at_every_symmetric_opening(
    q: np.ndarray,
) -> None:
    """At rest MuJoCo's bias force is gravity; on the arm's joints it equals pinocchio's g(q)
    of the rigid model for any symmetric opening (the fingers' centre of mass stays on the
    tool's axis), and an asymmetric opening differs by exactly the moved finger mass."""
    description = wbcf.Description("tx90", tool="gripper")
    model = description.pin_model
    data = model.createData()
    plant = wbcf.MujocoPlant(description)
    g_pin = pin.computeGeneralizedGravity(model, data, q).copy()
    bare = wbcf.Description("tx90")
    g_bare = pin.computeGeneralizedGravity(bare.pin_model, bare.pin_model.createData(), q)
    assert np.max(np.abs(g_pin - g_bare)) > 0.5  # the gripper's 0.7 kg is felt [N·m]
    for opening in (0.002, 0.02, 0.045):
        _at_rest(plant, q, (opening, opening))
        bias = plant.data.qfrc_bias[plant.dof_addresses]
        np.testing.assert_allclose(bias, g_pin, atol=1e-9, rtol=0)
    # one finger moved by δ from its reference: the difference is its weight's moment over δ
    delta = 0.015
    _at_rest(plant, q, (0.02 + delta, 0.02))
    bias = plant.data.qfrc_bias[plant.dof_addresses]
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tcp = model.getFrameId("tool/tcp")
    J = pin.getFrameJacobian(model, data, tcp, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    shift = data.oMf[tcp].rotation[:, 0] * delta  # finger a slides along the tool's x
    weight = FINGER_MASS * plant.model.opt.gravity
    # a point mass moved by d on a body: its gravity torque changes by −J_ωᵀ (d × m g)
    expected = g_pin - J[3:].T @ np.cross(shift, weight)
    np.testing.assert_allclose(bias, expected, atol=1e-9, rtol=0)
    assert np.max(np.abs(bias - g_pin)) > 1e-3  # and the difference is real


def _holding_plant(scene: str | None = None) -> tuple[wbcf.MujocoPlant, np.ndarray]:
    description = wbcf.Description("tx90", tool="gripper", scene=scene)
    plant = wbcf.MujocoPlant(description)
    q0 = Q_REST[0]
    plant.reset(q0)
    return plant, q0


def _hold(plant: wbcf.MujocoPlant, robot: wbcf.Robot, q0: np.ndarray, steps: int) -> None:
    """Hold the arm at q0 (computed torque of the model, 400/s², 40/s) for ``steps`` periods."""
    for _ in range(steps):
        state = plant.state()
        robot.update(state.q, state.v)
        plant.step(robot.M @ (400.0 * (q0 - state.q) - 40.0 * state.v) + robot.h)


def test_set_gripper_reaches_the_width_and_reset_restores_the_reference() -> None:
    plant, q0 = _holding_plant()
    robot = wbcf.Robot(plant.description)
    assert plant.gripper_width() == pytest.approx(0.04)  # the file's opening (ref)
    assert plant.gripper_range() == pytest.approx((0.002, 0.09))
    for width in (0.07, 0.012):
        plant.set_gripper(width)
        _hold(plant, robot, q0, 300)
        assert plant.gripper_width() == pytest.approx(width, abs=2e-4)
        assert plant.gripper_force_command is None
    plant.grip(10.0)
    _hold(plant, robot, q0, 20)  # closing at force / damping: 10 N / 200 N·s/m = 50 mm/s
    np.testing.assert_allclose(plant.finger_speeds(), [-0.05, -0.05], rtol=0.02)
    _hold(plant, robot, q0, 300)
    np.testing.assert_allclose(plant.finger_speeds(), 0.0, atol=1e-6)
    assert plant.gripper_width() == pytest.approx(0.002, abs=1e-4)  # closed on nothing: stops
    plant.reset(q0)
    assert plant.gripper_force_command is None
    np.testing.assert_array_equal(
        plant.model.actuator_forcerange[-2:], [[-60.0, 60.0], [-60.0, 60.0]]
    )
    _hold(plant, robot, q0, 100)
    assert plant.gripper_width() == pytest.approx(0.04, abs=2e-4)


PLATE_SCENE = """<mujoco><worldbody>
  <geom name="plate" type="box" pos="{x} {y} {z}" size="0.002 0.03 0.02" rgba="0.5 0.5 0.5 1"
         solref="0.004 1"/>
</worldbody></mujoco>"""


@pytest.mark.parametrize("force", [5.0, 20.0, 45.0])
def test_grip_presses_a_fixed_plate_with_the_set_force(force: float) -> None:
    """A 4 mm plate welded to the world between the jaws: each finger's drive force and the
    contact force on each of the plate's faces equal the set grip force."""
    bare = wbcf.MujocoPlant(wbcf.Description("tx90", tool="gripper"))
    bare.reset(Q_REST[0])
    tcp = bare.data.site("tool/tcp").xpos.copy()
    scene = PLATE_SCENE.format(x=tcp[0], y=tcp[1], z=tcp[2] - 0.0125)  # between the pads
    plant, q0 = _holding_plant(scene)
    robot = wbcf.Robot(plant.description)
    plant.grip(force)
    assert plant.gripper_force_command == force
    _hold(plant, robot, q0, 1000)  # 18 mm at force / 200 N·s/m, then still
    np.testing.assert_allclose(plant.finger_forces(), [force, force], rtol=1e-3)
    assert 0.0035 < plant.gripper_width() < 0.0041  # on the plate, < 0.5 mm into it
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    plate = m.geom("plate").id
    per_pad: dict[str, float] = {}
    wrench = np.zeros(6)
    for i in range(d.ncon):
        contact = d.contact[i]
        if plate not in (contact.geom1, contact.geom2):
            continue
        other = contact.geom2 if contact.geom1 == plate else contact.geom1
        mujoco.mj_contactForce(m, d, i, wrench)
        name = m.geom(other).name
        per_pad[name] = per_pad.get(name, 0.0) + wrench[0]  # normal force [N]
    assert set(per_pad) == {"tool/finger_a_pad", "tool/finger_b_pad"}
    for name, normal in per_pad.items():
        assert normal == pytest.approx(force, rel=0.01), name


def test_gripper_bad_inputs_raise_configuration_errors() -> None:
    plant, _ = _holding_plant()
    with pytest.raises(ConfigurationError, match=r"outside the fingers' range \[0.002, 0.09\]"):
        plant.set_gripper(0.1)
    with pytest.raises(ConfigurationError, match="outside"):
        plant.set_gripper(float("nan"))
    for force in (0.0, -1.0, 61.0):
        with pytest.raises(ConfigurationError, match=r"grip force .* must be in \(0, 60\] N"):
            plant.grip(force)
    peg = wbcf.MujocoPlant(wbcf.Description("tx90", tool="peg"))
    assert not peg.has_gripper and peg.tool_joint_names == []
    with pytest.raises(ConfigurationError, match="the plant's tool has no gripper"):
        peg.set_gripper(0.02)
    with pytest.raises(ConfigurationError, match="no gripper"):
        peg.grip(5.0)


def test_tool_joint_kinds_and_actuators_are_checked() -> None:
    text = (wbcf.models.path("gripper", kind="tool")).read_text()
    ball = text.replace('type="slide" axis="1 0 0"', 'type="ball"', 1)
    with pytest.raises(ConfigurationError, match="'finger_a' is a ball joint"):
        wbcf.Description("tx90", tool=ball)
    with pytest.raises(ConfigurationError, match="equality"):
        wbcf.Description(
            "tx90",
            tool=text.replace(
                "</actuator>",
                '</actuator><equality><joint joint1="finger_a" joint2="finger_b"/></equality>',
            ),
        )


@pytest.mark.parametrize("actuation", ["position", "torque"])
def test_gripper_on_a_servo_driven_arm_keeps_its_own_servos(actuation: str) -> None:
    """cobot6's joints have position servos: in either actuation mode the arm's actuators
    change (torque-to-position model, or motors) and the fingers' servos stay servos."""
    description = wbcf.Description("cobot6", tool="gripper")
    plant = wbcf.MujocoPlant(description, actuation=actuation)
    assert plant.actuation == actuation and plant.has_gripper
    robot = wbcf.Robot(description)
    q0 = description.robot_model.qpos0.copy()
    plant.reset(q0)
    plant.set_gripper(0.066)
    _hold(plant, robot, q0, 300)
    assert plant.gripper_width() == pytest.approx(0.066, abs=2e-4)
    assert np.max(np.abs(plant.state().q - q0)) < 5e-4  # the arm held (measured ≤ 5e-5 rad)


# ------------------------------------------------------------------ the task graph's gripper
_GRAPH = """
name: jaws
robot: tx90
tool: TOOL
scene: cup_table
q0: [0.0, 0.35, 1.3, 0.0, 1.4915927, 0.0]
start: open
max_duration: 2 s
values: {opening: 30 mm, squeeze: 20 N}
phases:
  open:
    gripper: OPEN
    stack: [{type: posture}]
    transitions: [{when: {timeout: {after: 0.3 s}}, to: close}]
  close:
    gripper: CLOSE
    stack: [{type: posture}]
    transitions:
      - when: {grasped: {force: "${squeeze}", dwell: 50 ms}}
        to: success
      - when: {timeout: {after: 1 s}}
        to: failure
"""


def _gripper_graph(
    tool: str = "gripper", open_: str = '{width: "${opening}"}', close: str = '{grip: "${squeeze}"}'
) -> str:
    return _GRAPH.replace("TOOL", tool).replace("OPEN", open_).replace("CLOSE", close)


@pytest.mark.parametrize(
    ("tool", "open_", "close", "where", "message"),
    [
        ("gripper", "{width: 30 mm, grip: 20 N}", None, "open.gripper", "one of them"),
        ("gripper", "{}", None, "open.gripper", "one of them"),
        ("gripper", "{force: 20 N}", None, "open.gripper.force", "unknown parameter"),
        ("gripper", "{width: 20 N}", None, "open.gripper.width", "not a length unit"),
        ("gripper", "{width: 0.2 m}", None, "open.gripper.width", "outside the fingers' range"),
        ("gripper", "30 mm", None, "open.gripper", "expected a mapping"),
        ("gripper", None, "{grip: 100 N}", "close.gripper.grip", "at most 60 N"),
        ("gripper", None, "{grip: 0 N}", "close.gripper.grip", "out of range"),
        ("gripper", None, '{grip: "${opening}"}', "close.gripper.grip", "not a force unit"),
        ("probe", None, None, "open.gripper", "the tool 'probe' has no gripper"),
    ],
)
def test_a_bad_gripper_command_is_reported_with_its_place(
    tool: str, open_: str | None, close: str | None, where: str, message: str
) -> None:
    text = _gripper_graph(tool, open_ or '{width: "${opening}"}', close or '{grip: "${squeeze}"}')
    with pytest.raises(TaskGraphError) as info:
        load_graph(text=text)
    found = [str(p) for p in info.value.problems]
    assert any(f"phases.{where}" in p and message in p for p in found), found
    assert all(p.startswith("<string>:") for p in found), found  # file:line:col


def test_grasped_holds_when_both_jaws_are_still_and_press_with_the_force() -> None:
    ctx = Context(robot=None)  # type: ignore[arg-type]
    condition = Grasped(force=20.0, speed=5e-3, dwell=0.1)
    still, pressing = np.array([1e-3, -2e-3]), np.array([20.0, 19.9])
    ctx.gripper = GripperReading(0.005, still, pressing, 20.0)
    assert condition.holds(ctx)
    ctx.gripper = GripperReading(0.005, np.array([1e-3, 6e-3]), pressing, 20.0)
    assert not condition.holds(ctx)  # a jaw still moving
    ctx.gripper = GripperReading(0.005, still, np.array([20.0, 19.7]), 20.0)
    assert not condition.holds(ctx)  # 1.5 % short of the force
    ctx.gripper = GripperReading(0.005, still, pressing, None)
    assert not condition.holds(ctx)  # the jaws position-controlled: no grip
    assert Grasped().holds(
        replace(ctx, gripper=GripperReading(0.005, still, np.array([8.0, 8.0]), 8.0))
    )  # by default the grip force in effect
    # the dwell
    ctx.gripper = GripperReading(0.005, still, pressing, 20.0)
    fired = []
    for k in range(80):
        ctx.phase_t = 0.002 * k
        fired.append(condition.check(ctx))
    assert fired.index(True) == 50
    with pytest.raises(ConfigurationError, match="speed"):
        Grasped(speed=-1.0)
    with pytest.raises(ConfigurationError, match="force"):
        Grasped(force=0.0)


def test_a_graph_opens_grips_and_sees_the_jaws_close_on_nothing() -> None:
    """The phases' commands reach the plant: open to 30 mm, then a 20 N grip on nothing
    closes the jaws to their stop, where they press on it with 20 N each: grasped."""
    with pytest.raises(TaskGraphError, match="at most 60 N"):  # a value set is checked too
        load_graph(text=_gripper_graph(), sets=["values.squeeze=80 N"])
    graph = load_graph(text=_gripper_graph())
    result = GraphRunner(graph, solver="nullspace").run()
    assert result.outcome == "success", result.reason
    close = result.visits[1]
    assert close.name == "close" and close.end - close.start < 0.5
    plant = result.plant
    assert plant is not None and plant.gripper_force_command == 20.0
    assert plant.gripper_width() == pytest.approx(plant.gripper_range()[0], abs=2e-4)
