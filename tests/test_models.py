"""The shipped MJCF models: pinocchio and MuJoCo compute the same kinematics and dynamics.

Each quantity is computed independently by both libraries from the one description
(``mujoco.mj_forward`` on the compiled plant, ``pin.computeAllTerms`` +
``pin.updateFramePlacements`` on the model built by ``pin.buildModelFromMJCF``), at random
configurations within the joint limits and random velocities.
"""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin
import pytest

from wbcf import Description, Robot
from wbcf.errors import ModelNotFound

TOLERANCE = 1e-8
N_SAMPLES = 100

ROBOTS = ["tx90", "iiwa14"]
ZOO_ROBOTS = ["cobot6", "ind6"]  # users' files: tests/test_zoo.py
TOOLS = ["peg", "probe", "eraser", "peg_12"]
TOOL_LENGTHS = {"peg": 0.08, "probe": 0.12, "eraser": 0.03, "peg_12": 0.08}  # attachment to tip [m]

IIWA14_DATASHEET = {
    "q_max_deg": [170, 120, 170, 120, 170, 120, 175],
    "v_max_deg_s": [85, 85, 100, 75, 130, 135, 135],
    "tau_max": [320, 320, 176, 176, 110, 40, 40],
}


def _sample_state(
    description: Description, rng: np.random.Generator
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """A configuration uniform within the joint limits [rad] and a velocity within ±v_max."""
    limits = description.limits
    q_min = np.where(np.isfinite(limits.q_min), limits.q_min, -np.pi)
    q_max = np.where(np.isfinite(limits.q_max), limits.q_max, np.pi)
    v_max = np.where(np.isfinite(limits.v_max), limits.v_max, 2.0)
    return rng.uniform(q_min, q_max), rng.uniform(-v_max, v_max)


def _rotation_error(R_a: npt.NDArray[np.float64], R_b: npt.NDArray[np.float64]) -> float:
    return float(np.max(np.abs(R_a - R_b)))


def _discrepancies(robot: str, tool: str | None, n_samples: int, seed: int) -> dict[str, float]:
    """Largest |pinocchio - MuJoCo| of each quantity over random states of one model."""
    description = Description(robot, tool=tool)
    m = description.robot_model
    d = mujoco.MjData(m)
    model = description.pin_model
    data = model.createData()

    # MuJoCo joint i -> pinocchio index in q and v (matched by name, not assumed equal).
    q_index = np.empty(m.njnt, dtype=int)
    v_index = np.empty(m.njnt, dtype=int)
    for j in range(m.njnt):
        joint = model.joints[model.getJointId(m.joint(j).name)]
        q_index[m.jnt_qposadr[j]] = joint.idx_q
        v_index[m.jnt_dofadr[j]] = joint.idx_v
    P = np.zeros((m.nv, m.nv))  # v_pin = P v_mj
    P[v_index, np.arange(m.nv)] = 1.0

    def frame_id(name: str, frame_type: pin.FrameType) -> int:
        assert model.existFrame(name, frame_type), f"pinocchio has no {frame_type} {name!r}"
        return int(model.getFrameId(name, frame_type))

    sites = [(s, frame_id(m.site(s).name, pin.FrameType.OP_FRAME)) for s in range(m.nsite)]
    bodies = [(b, frame_id(m.body(b).name, pin.FrameType.BODY)) for b in range(1, m.nbody)]
    assert len(sites) >= 1 and len(bodies) == m.nbody - 1

    worst = dict.fromkeys(
        (
            "site position",
            "site rotation",
            "body position",
            "body rotation",
            "site Jacobian",
            "mass matrix",
            "bias forces",
            "passive forces",
        ),
        0.0,
    )
    robot = Robot(description)  # the controller's model: h = C q̇ + g − passive
    rng = np.random.default_rng(seed)
    M_mj = np.zeros((m.nv, m.nv))
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    for _ in range(n_samples):
        q_mj, v_mj = _sample_state(description, rng)
        d.qpos[:], d.qvel[:] = q_mj, v_mj
        mujoco.mj_forward(m, d)

        q = np.empty(model.nq)
        q[q_index] = q_mj
        v = P @ v_mj
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        M = np.triu(data.M) + np.triu(data.M, 1).T  # pinocchio fills the upper triangle

        for s, f in sites:
            oMf = data.oMf[f]
            worst["site position"] = max(
                worst["site position"], float(np.max(np.abs(oMf.translation - d.site_xpos[s])))
            )
            worst["site rotation"] = max(
                worst["site rotation"],
                _rotation_error(oMf.rotation, d.site_xmat[s].reshape(3, 3)),
            )
            J = pin.getFrameJacobian(model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            mujoco.mj_jacSite(m, d, jacp, jacr, s)
            J_mj = np.vstack([jacp, jacr]) @ P.T  # columns in pinocchio's order
            worst["site Jacobian"] = max(worst["site Jacobian"], float(np.max(np.abs(J - J_mj))))
        for b, f in bodies:
            oMf = data.oMf[f]
            worst["body position"] = max(
                worst["body position"], float(np.max(np.abs(oMf.translation - d.xpos[b])))
            )
            worst["body rotation"] = max(
                worst["body rotation"], _rotation_error(oMf.rotation, d.xmat[b].reshape(3, 3))
            )
        mujoco.mj_fullM(m, d, M_mj)
        worst["mass matrix"] = max(worst["mass matrix"], float(np.max(np.abs(M - P @ M_mj @ P.T))))
        worst["bias forces"] = max(
            worst["bias forces"], float(np.max(np.abs(data.nle - P @ d.qfrc_bias)))
        )
        robot.update(q, v)
        worst["passive forces"] = max(
            worst["passive forces"],
            float(np.max(np.abs(robot.passive - P @ d.qfrc_passive))),
            float(np.max(np.abs(robot.h - P @ (d.qfrc_bias - d.qfrc_passive)))),
        )
    return worst


@pytest.mark.parametrize("tool", [None, *TOOLS])
@pytest.mark.parametrize("robot", ROBOTS)
def test_pinocchio_and_mujoco_agree(robot: str, tool: str | None) -> None:
    worst = _discrepancies(robot, tool, N_SAMPLES, seed=ROBOTS.index(robot))
    too_large = {k: v for k, v in worst.items() if not v < TOLERANCE}
    assert not too_large, f"{robot} + {tool}: discrepancies above {TOLERANCE}: {too_large}"


@pytest.mark.parametrize("tool", [None, "probe"])
@pytest.mark.parametrize("robot", ZOO_ROBOTS)
def test_users_robots_agree_with_mujoco_including_passive_forces(
    robot: str, tool: str | None
) -> None:
    """cobot6 (Menagerie-style MJCF: armature, damping, a base turned about z, the tool at a
    site away from its body's origin) and ind6 (URDF: damping), whose passive forces are not
    zero."""
    description = Description(robot)
    assert np.any(description.passive.damping > 0)
    worst = _discrepancies(robot, tool, N_SAMPLES // 2, seed=len(robot))
    too_large = {k: v for k, v in worst.items() if not v < TOLERANCE}
    assert not too_large, f"{robot}: discrepancies above {TOLERANCE}: {too_large}"


def test_tx90_flange_at_zero_matches_denavit_hartenberg() -> None:
    description = Description("tx90")
    m = description.robot_model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    expected = np.array([0.05, 0.05, 1.428])  # a1, d2, d1 + a2 + forearm + flange [m]
    np.testing.assert_allclose(d.site("flange").xpos, expected, atol=1e-12)

    model = description.pin_model
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    flange = data.oMf[model.getFrameId("flange")]
    np.testing.assert_allclose(flange.translation, expected, atol=1e-12)
    np.testing.assert_allclose(flange.rotation, np.eye(3), atol=1e-12)


def _pinocchio_mass(model: pin.Model) -> float:
    # Bodies welded to the world (the base) are lumped into the universe's inertia, which
    # pin.computeTotalMass leaves out.
    return float(sum(inertia.mass for inertia in model.inertias))


@pytest.mark.parametrize(("robot", "low", "high"), [("tx90", 110, 112), ("iiwa14", 25, 35)])
def test_total_mass(robot: str, low: float, high: float) -> None:
    description = Description(robot)
    mass_mj = float(np.sum(description.robot_model.body_mass))
    assert low <= mass_mj <= high
    assert _pinocchio_mass(description.pin_model) == pytest.approx(mass_mj, abs=1e-12)


@pytest.mark.parametrize("tool", TOOLS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_tool_attaches_with_tip_along_flange_z(robot: str, tool: str) -> None:
    bare, tooled = Description(robot), Description(robot, tool=tool)
    m = tooled.robot_model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    flange, tip = d.site("flange"), d.site("tool/tip")
    R_flange = flange.xmat.reshape(3, 3)
    np.testing.assert_allclose(tip.xmat.reshape(3, 3), R_flange, atol=1e-12)
    offset_in_flange = R_flange.T @ (tip.xpos - flange.xpos)
    np.testing.assert_allclose(offset_in_flange, [0, 0, TOOL_LENGTHS[tool]], atol=1e-12)

    tool_mass = float(np.sum(m.body_mass) - np.sum(bare.robot_model.body_mass))
    assert 0.01 < tool_mass < 0.5
    root = m.body(m.body("tool0").id + 1)  # the tool's body, attached under tool0
    assert root.name.startswith("tool/") and root.parentid[0] == m.body("tool0").id
    assert root.mass[0] == pytest.approx(tool_mass)
    assert any(m.geom_bodyid[g] == root.id for g in range(m.ngeom))
    assert _pinocchio_mass(tooled.pin_model) == pytest.approx(float(np.sum(m.body_mass)))
    assert tooled.pin_model.existFrame("tool/tip")


def test_iiwa14_limits_match_datasheet() -> None:
    description = Description("iiwa14")
    limits = description.limits
    q_max = np.deg2rad(IIWA14_DATASHEET["q_max_deg"])
    # The file carries 6 significant digits.
    np.testing.assert_allclose(limits.q_max, q_max, atol=1e-5)
    np.testing.assert_allclose(limits.q_min, -q_max, atol=1e-5)
    np.testing.assert_allclose(limits.v_max, np.deg2rad(IIWA14_DATASHEET["v_max_deg_s"]), atol=1e-5)
    np.testing.assert_array_equal(limits.tau_max, IIWA14_DATASHEET["tau_max"])

    m = description.robot_model
    assert m.nu == 7
    for a in range(m.nu):  # torque limits are both the joint's and its motor's
        j = m.actuator_trnid[a, 0]
        np.testing.assert_array_equal(m.jnt_actfrcrange[j], m.actuator_ctrlrange[a])
    model = description.pin_model
    np.testing.assert_allclose(model.upperPositionLimit, limits.q_max, atol=1e-12)
    np.testing.assert_allclose(model.effortLimit, limits.tau_max, atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_wrist_sensor_and_frames(robot: str) -> None:
    m = Description(robot).robot_model
    for name in ("wrist_force", "wrist_torque"):
        sensor = m.sensor(name)
        assert sensor.objtype[0] == mujoco.mjtObj.mjOBJ_SITE
        assert m.site(sensor.objid[0]).name == "ft_sensor"
    assert m.body(m.site("ft_sensor").bodyid[0]).name == "tool0"
    assert m.body(m.site("attachment").bodyid[0]).name == "tool0"
    assert m.site("flange").bodyid[0] == m.body("tool0").parentid[0]


def test_iiwa14_elbow_site_is_on_joint4_axis() -> None:
    m = Description("iiwa14").robot_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.random.default_rng(0).uniform(-1, 1, m.nq)
    mujoco.mj_kinematics(m, d)
    # A point on the J4 axis does not move when q4 changes.
    elbow = d.site("elbow").xpos.copy()
    d.qpos[3] += 0.7
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site("elbow").xpos, elbow, atol=1e-12)
    np.testing.assert_allclose(d.xanchor[m.joint("joint4").id], elbow, atol=1e-12)


@pytest.mark.parametrize("robot", ["tx90", "iiwa14"])
def test_no_contact_at_zero_configuration(robot: str) -> None:
    m = Description(robot).robot_model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    pairs = [(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[: d.ncon]]
    assert not pairs, f"{robot} touches itself at q = 0: {pairs}"


def test_unknown_robot_lists_valid_names() -> None:
    with pytest.raises(ModelNotFound) as error:
        Description("ur5")
    message = str(error.value)
    assert "'ur5'" in message
    for name in ROBOTS:
        assert f"'{name}'" in message


def test_unknown_tool_lists_valid_names() -> None:
    with pytest.raises(ModelNotFound) as error:
        Description("tx90", tool="vacuum_cup")
    message = str(error.value)
    assert "'vacuum_cup'" in message
    for name in TOOLS:
        assert f"'{name}'" in message


def test_scene_composes() -> None:
    plant = Description("tx90", tool="peg", scene="floor").compile_plant()
    floor = plant.geom("floor")
    assert plant.geom_type[floor.id] == mujoco.mjtGeom.mjGEOM_PLANE
    assert plant.geom_bodyid[floor.id] == 0
    assert plant.nu == 6
    for a in range(plant.nu):  # motors: unit gain on a joint, no bias
        assert plant.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert plant.actuator_gainprm[a, 0] == 1.0
        assert plant.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
    assert plant.site("tool/tip") is not None
    assert plant.sensor("wrist_force") is not None
    camera = plant.camera("overview")
    assert 2.0 < float(np.linalg.norm(plant.cam_pos[camera.id])) < 3.0
    assert plant.vis.global_.offwidth >= 640
    assert plant.vis.global_.offheight >= 480
