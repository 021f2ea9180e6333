"""The MuJoCo plant: periods, stepping, torque holding, wrist wrench, video."""

from __future__ import annotations

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

import wbcf
from wbcf.errors import (
    ConfigurationError,
    FrameNotFound,
    NonFiniteError,
    NotFoundError,
    ShapeError,
    WbcfError,
)
from wbcf.sim import MujocoPlant, PlantState, VideoRecorder

# A floor, a light and a free ball: the robot's joints do not start at qpos[0].
SCENE = """
<mujoco model="test_scene">
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="ball" pos="1.5 1.5 0.05">
      <freejoint/>
      <geom type="sphere" size="0.05"/>
    </body>
    <camera name="overview" pos="2.5 -2.5 1.8" xyaxes="1 1 0 -0.3 0.3 1"/>
  </worldbody>
</mujoco>
"""

TOOL_MASS = 1.0
# A 1 kg box whose centre of mass is off the flange axis, with a tilted site at its tip.
TOOL = f"""
<mujoco model="box_tool">
  <worldbody>
    <body name="box" pos="0 0 0.05">
      <inertial pos="0.03 -0.02 0.04" mass="{TOOL_MASS}" diaginertia="0.002 0.002 0.001"/>
      <geom type="box" size="0.04 0.04 0.05" mass="0" contype="0" conaffinity="0"/>
      <site name="tip" pos="0.01 0 0.1" euler="0.3 -0.2 0.5"/>
    </body>
  </worldbody>
</mujoco>
"""

Q_TILTED = np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
Q_GENERIC = np.array([0.3, 0.5, 0.8, 0.2, -0.4, 0.1])


@pytest.fixture(scope="module")
def tx90() -> wbcf.Description:
    return wbcf.Description("tx90", scene=SCENE)


@pytest.fixture(scope="module")
def tx90_tool() -> wbcf.Description:
    return wbcf.Description("tx90", tool=TOOL)


def hold(plant: MujocoPlant, q0: np.ndarray, seconds: float, extra=None) -> None:
    """Step the plant with MuJoCo's own bias forces (gravity compensation) from rest at q0."""
    for _ in range(round(seconds / plant.control_dt)):
        plant.forward()
        tau = plant.data.qfrc_bias[plant.dof_addresses].copy()
        if extra is not None:
            tau -= extra(plant)
        plant.step(tau)


def wrench_about_world_origin(plant: MujocoPlant, w: np.ndarray, frame: str) -> np.ndarray:
    """World-axes wrench about the world origin, from a wrench expressed at a site."""
    site = plant.model.site(frame).id
    R, p = plant.data.site_xmat[site].reshape(3, 3), plant.data.site_xpos[site]
    f = R @ w[:3]
    return np.concatenate([f, R @ w[3:] + np.cross(p, f)])


# ---------------------------------------------------------------------------- periods
@pytest.mark.parametrize(
    ("control_dt", "physics_dt", "nearest"),
    [(0.0025, 0.001, "0.002"), (0.0005, 0.001, "0.001"), (0.0035, 0.002, "0.004")],
)
def test_control_dt_must_be_a_multiple_of_physics_dt(tx90, control_dt, physics_dt, nearest):
    with pytest.raises(ConfigurationError) as info:
        MujocoPlant(tx90, control_dt=control_dt, physics_dt=physics_dt)
    message = str(info.value)
    assert repr(control_dt) in message and repr(physics_dt) in message
    assert f"nearest valid control_dt is {nearest}" in message


@pytest.mark.parametrize("physics_dt", [0.0, -0.001, float("nan")])
def test_physics_dt_must_be_positive(tx90, physics_dt):
    with pytest.raises(ConfigurationError):
        MujocoPlant(tx90, control_dt=0.002, physics_dt=physics_dt)


def test_valid_periods(tx90):
    plant = MujocoPlant(tx90, control_dt=0.003, physics_dt=0.001)  # 0.003/0.001 = 2.999...
    assert plant.n_substeps == 3
    assert plant.model.opt.timestep == 0.001
    plant.step(np.zeros(6))
    assert plant.time == pytest.approx(0.003, abs=1e-12)


# ---------------------------------------------------------------------------- stepping
def test_joints_mapped_by_name_in_a_scene(tx90):
    plant = MujocoPlant(tx90)
    assert plant.joint_names == [f"joint{i}" for i in range(1, 7)]
    np.testing.assert_array_equal(plant.qpos_addresses, np.arange(7, 13))  # after the ball
    np.testing.assert_array_equal(plant.dof_addresses, np.arange(6, 12))
    assert [plant.model.actuator(a).name for a in plant.actuator_ids] == [
        f"motor{i}" for i in range(1, 7)
    ]


def test_zero_torque_falls_and_matches_a_hand_stepped_mujoco(tx90):
    plant = MujocoPlant(tx90, control_dt=0.002, physics_dt=0.001)
    state = plant.reset(Q_TILTED)
    assert isinstance(state, PlantState) and state.t == 0.0
    for _ in range(250):  # 0.5 s
        state = plant.step(np.zeros(6))
        plant.wrench()  # reading the sensor must not change the trajectory
    assert state.t == pytest.approx(0.5, abs=1e-9)
    assert state.q[1] > Q_TILTED[1] + 0.1  # joint 2 falls further under gravity
    assert not state.q.flags.writeable

    model = tx90.compile_plant()
    model.opt.timestep = 0.001
    data = mujoco.MjData(model)
    qadr = [model.joint(name).qposadr[0] for name in tx90.joint_names]
    vadr = [model.joint(name).dofadr[0] for name in tx90.joint_names]
    data.qpos[qadr] = Q_TILTED
    for _ in range(500):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(state.q, data.qpos[qadr], rtol=0, atol=1e-12)
    np.testing.assert_allclose(state.v, data.qvel[vadr], rtol=0, atol=1e-12)


# SCENE and a mocap slab under the arm's hand, which the falling arm lands on.
SLAB_SCENE = SCENE.replace(
    "<camera",
    '<body name="slab" mocap="true" pos="0.55 0 0.55"><geom type="box" size="0.3 0.3 0.02"/>'
    "</body>\n    <camera",
)


@pytest.mark.parametrize("integrator", ["mjINT_EULER", "mjINT_IMPLICITFAST", "mjINT_RK4"])
def test_split_steps_are_mujocos_steps_with_contacts_and_moves(integrator):
    """A control period reuses the position and velocity stages its predecessor ended with
    (mj_step1, then mj_step2): the same trajectory to the last bit as mj_step, in contact,
    with a mocap body and a free body moved between periods (which the plant must notice);
    the stages a reader gets at the tick's end are mj_forward's."""
    description = wbcf.Description("tx90", tool=TOOL, scene=SLAB_SCENE)
    plant = MujocoPlant(description, control_dt=0.002, physics_dt=0.001)
    plant.model.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)
    plant.reset(Q_TILTED)
    model = description.compile_plant()
    model.opt.timestep = 0.001
    model.opt.integrator = plant.model.opt.integrator
    data = mujoco.MjData(model)
    qadr = [model.joint(name).qposadr[0] for name in description.joint_names]
    data.qpos[qadr] = Q_TILTED
    ball = model.joint(model.body("ball").jntadr[0]).qposadr[0]
    fresh = mujoco.MjData(model)
    contacts = 0
    for tick in range(300):
        if tick % 50 == 25:  # move the slab (a mocap body) and the ball between two periods
            for d in (plant.data, data):
                d.mocap_pos[0, 2] -= 0.002
                d.qpos[ball] += 0.01
        plant.step(np.zeros(6))
        mujoco.mj_step(model, data, nstep=2)
        assert np.array_equal(plant.data.qpos, data.qpos), tick
        assert np.array_equal(plant.data.qvel, data.qvel), tick
        if tick % 20 == 0:  # what a reader gets at the tick's end: mj_forward's, all stages
            mujoco.mj_copyData(fresh, model, plant.data)
            mujoco.mj_forward(model, fresh)
            assert np.array_equal(plant.data.xpos, fresh.xpos)
            assert plant.data.ncon == fresh.ncon
            assert np.array_equal(plant.data.contact.dist, fresh.contact.dist)
            plant.forward()
            assert np.array_equal(plant.data.sensordata, fresh.sensordata)
            assert np.array_equal(plant.data.efc_force, fresh.efc_force)
        contacts += plant.data.ncon > 0
    assert contacts > 100  # the arm lies on the slab most of the run


def test_a_bad_state_is_a_divergence_not_a_silent_reset(tx90):
    """MuJoCo resets a state with a huge or NaN velocity (mjWARN_BADQVEL) when it steps; the
    plant reports it as a divergence instead of going on from the reset state."""
    plant = MujocoPlant(tx90)
    plant.reset(Q_GENERIC)
    plant.step(np.zeros(6))
    plant.data.qvel[plant.dof_addresses[2]] = 1e12
    with pytest.raises(WbcfError, match="diverged"):
        plant.step(np.zeros(6))


def test_gravity_compensated_hold(tx90):
    plant = MujocoPlant(tx90)
    plant.reset(Q_GENERIC)
    hold(plant, Q_GENERIC, 1.0)
    state = plant.state()
    assert state.t == pytest.approx(1.0, abs=1e-9)
    assert np.max(np.abs(state.q - Q_GENERIC)) < 1e-3
    assert not plant.tau_clipped.any()


def test_torque_clipping_is_reported(tx90):
    plant = MujocoPlant(tx90)
    plant.reset(Q_GENERIC)
    tau = np.array([1000.0, -1000.0, 10.0, 1000.0, 0.0, -1000.0])
    plant.step(tau)
    limits = tx90.limits.tau_max
    np.testing.assert_array_equal(plant.tau_clipped, [True, True, False, True, False, True])
    np.testing.assert_allclose(plant.tau_applied, np.clip(tau, -limits, limits))
    np.testing.assert_allclose(plant.data.qfrc_actuator[plant.dof_addresses], plant.tau_applied)


@pytest.mark.parametrize(
    ("tau", "error", "text"),
    [
        (np.zeros(5), ShapeError, "(6,)"),
        (np.zeros((6, 1)), ShapeError, "(6,)"),
        ([0, 0, float("nan"), 0, 0, 0], NonFiniteError, "finite"),
        ([0, 0, 0, 0, 0, float("inf")], NonFiniteError, "finite"),
    ],
)
def test_bad_tau_is_rejected(tx90, tau, error, text):
    plant = MujocoPlant(tx90)
    with pytest.raises(error, match=text.replace("(", r"\(").replace(")", r"\)")):
        plant.step(tau)
    assert plant.time == 0.0


def test_bad_reset_is_rejected(tx90):
    plant = MujocoPlant(tx90)
    with pytest.raises(ShapeError, match=r"\(6,\)"):
        plant.reset(np.zeros(7))
    with pytest.raises(NonFiniteError):
        plant.reset(Q_GENERIC, v=[np.nan] * 6)


def test_a_joint_without_motor_is_rejected():
    robot = """
    <mujoco model="two_link">
      <worldbody>
        <body name="base">
          <body name="l1"><joint name="j1" axis="0 0 1"/>
            <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
            <body name="l2" pos="0.2 0 0"><joint name="j2" axis="0 0 1"/>
              <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
            </body>
          </body>
        </body>
      </worldbody>
      <actuator><motor joint="j1"/></actuator>
    </mujoco>
    """
    with pytest.raises(ConfigurationError, match="'j2' must be driven by exactly one motor"):
        MujocoPlant(wbcf.Description(robot))


# ---------------------------------------------------------------------------- wrench
def test_hanging_tool_reads_its_weight(tx90_tool):
    plant = MujocoPlant(tx90_tool)
    plant.reset(Q_GENERIC)
    hold(plant, Q_GENERIC, 0.2)
    g = np.linalg.norm(plant.model.opt.gravity)
    raw = plant.wrench()
    assert abs(np.linalg.norm(raw[:3]) - TOOL_MASS * g) < 1e-3
    assert np.linalg.norm(raw[3:]) > 0.1  # the centre of mass is off the sensor
    # sign: the tool pulls the flange down
    np.testing.assert_allclose(plant.wrench("world")[:3], [0, 0, -TOOL_MASS * g], atol=1e-3)
    assert np.max(np.abs(plant.wrench(gravity_compensated=True))) < 1e-3
    assert np.max(np.abs(plant.wrench("tool/tip", gravity_compensated=True))) < 1e-3


def test_an_external_push_reads_as_itself(tx90_tool):
    """At rest, a force F on the tool reads +F (compensated): the load on the flange."""
    plant = MujocoPlant(tx90_tool)
    plant.reset(Q_GENERIC)
    body = plant.model.body("tool/box").id
    push = np.array([2.0, -3.0, 5.0])  # [N], at the tool's centre of mass, world axes

    def generalized_push(p: MujocoPlant) -> np.ndarray:
        jacp = np.zeros((3, p.model.nv))
        mujoco.mj_jacBodyCom(p.model, p.data, jacp, None, body)
        return (jacp.T @ push)[p.dof_addresses]

    plant.data.xfrc_applied[body, :3] = push
    hold(plant, Q_GENERIC, 0.2, extra=generalized_push)
    assert np.max(np.abs(plant.state().q - Q_GENERIC)) < 1e-6
    w = plant.wrench("world", gravity_compensated=True)
    np.testing.assert_allclose(w[:3], push, atol=1e-6)
    np.testing.assert_allclose(w[3:], np.cross(plant.data.xipos[body], push), atol=1e-6)


def test_wrench_frames_express_the_same_wrench(tx90_tool):
    plant = MujocoPlant(tx90_tool)
    plant.reset(Q_GENERIC, v=np.array([0.2, -0.1, 0.3, 0.5, -0.2, 0.4]))
    plant.step(np.array([5.0, -20.0, 10.0, 1.0, -2.0, 0.5]))  # moving: inertial terms too
    at_sensor = plant.wrench()
    assert plant.sensor_site == "ft_sensor"
    np.testing.assert_array_equal(plant.wrench("ft_sensor"), at_sensor)
    reference = wrench_about_world_origin(plant, at_sensor, "ft_sensor")
    np.testing.assert_allclose(plant.wrench("world"), reference, atol=1e-10)
    for frame in ("tool/tip", "wrist_center", "flange"):
        w = wrench_about_world_origin(plant, plant.wrench(frame), frame)
        np.testing.assert_allclose(w, reference, atol=1e-10)
    with pytest.raises(FrameNotFound, match="'tool/tip'"):
        plant.wrench("tool/tipp")


def test_no_sensor_is_a_configuration_error(tx90):
    plant = MujocoPlant(tx90, force_sensor="nope")
    with pytest.raises(ConfigurationError, match="wrist_force"):
        plant.wrench()


# ---------------------------------------------------------------------------- display, video
def test_viewer_needs_a_display(tx90, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    plant = MujocoPlant(tx90)
    with pytest.raises(ConfigurationError, match="no display"):
        plant.viewer()
    with pytest.raises(ConfigurationError, match="no display"):
        MujocoPlant(tx90, render=True)


@pytest.mark.parametrize(("control_dt", "size"), [(0.002, (640, 480)), (0.05, (160, 120))])
def test_video_is_written_offscreen(tx90, gl, tmp_path, control_dt, size):
    plant = MujocoPlant(tx90, control_dt=control_dt, physics_dt=0.001)
    plant.reset(Q_TILTED)
    path = tmp_path / "videos" / "fall.mp4"
    width, height = size
    with VideoRecorder(plant, path, fps=30, width=width, height=height, camera="overview") as rec:
        for _ in range(round(0.5 / control_dt)):
            plant.step(np.zeros(6))
    expected = 1 + 15  # the initial frame, then one per 1/30 s over 0.5 s
    assert rec.frames_written == expected
    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        assert reader.count_frames() == expected
        frame = reader.get_data(0)
    finally:
        reader.close()
    assert frame.shape == (height, width, 3)
    assert frame.std() > 5  # not a blank image
    plant.step(np.zeros(6))  # the recorder is detached once closed
    assert rec.frames_written == expected


def test_video_rejects_an_unknown_camera(tx90, gl, tmp_path):
    plant = MujocoPlant(tx90)
    with pytest.raises(NotFoundError, match="'overview'"):
        VideoRecorder(plant, tmp_path / "x.mp4", camera="overveiw")
