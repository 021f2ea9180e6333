"""Start-up: what each command imports (issue 15 item 2). No timing here (bench/bench_startup.py
measures it); these tests catch an edit that brings a heavy import back into a light path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from wbcf._lazy import HEAVY_MODULES

#: Modules ``wbcf --help`` and ``import wbcf`` must not import (bench_startup.py reports them).
HEAVY = HEAVY_MODULES
#: Modules that listing and validating (which may load a robot) must still not import.
UNUSED_BY_LIST_AND_VALIDATE = (
    "trimesh",
    "matplotlib",
    "cv2",
    "wbcf.vision",
    "wbcf.plots",
    "wbcf.loop",
    "wbcf.graph.runner",
)


def run_cli(argvs: list[list[str]], watched: tuple[str, ...]) -> tuple[list[str], str]:
    """Run ``wbcf.cli.main`` on each argv in one fresh interpreter; the watched modules it
    imported and what it printed."""
    code = f"""
import contextlib, io, json, sys
import wbcf.cli
out = io.StringIO()
for argv in {argvs!r}:
    with contextlib.redirect_stdout(out):
        try:
            status = wbcf.cli.main(argv)
        except SystemExit as done:
            status = done.code
    assert status in (0, None), (argv, status)
print(json.dumps([sorted(m for m in {watched!r} if m in sys.modules), out.getvalue()]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    imported, printed = json.loads(done.stdout.splitlines()[-1])
    return imported, printed


def test_help_imports_nothing_heavy() -> None:
    commands = ["demo", "list", "run", "campaign", "validate", "graph"]
    imported, printed = run_cli([["--help"]] + [[c, "--help"] for c in commands], HEAVY)
    assert imported == []
    assert "vs-compare" in printed  # the top-level help lists every subcommand
    for command in commands:
        assert f"usage: wbcf {command}" in printed
    assert "--solver" in printed and "--overwrite" in printed


def test_vs_compare_options_are_added_when_it_is_used() -> None:
    imported, printed = run_cli([["vs-compare", "--help"]], ("wbcf.vision",))
    assert imported == ["wbcf.vision"]  # its choices are the vision package's tests and schemes
    assert "usage: wbcf vs-compare" in printed
    assert "--tests" in printed and "--schemes" in printed and "6dvs" in printed
    assert "Chapter 6 reproduced" in printed  # its description, set by configure_parser


def test_import_wbcf_is_light_and_its_names_still_resolve() -> None:
    code = f"""
import json, sys
import wbcf
light = sorted(m for m in {HEAVY!r} if m in sys.modules)
names = {{name: getattr(wbcf, name).__module__ for name in wbcf.__all__ if name[0].isupper()}}
print(json.dumps([light, names, sorted(set(wbcf.__all__) - set(dir(wbcf)))]))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    light, modules, undiscoverable = json.loads(done.stdout)
    assert light == []
    assert modules["Robot"] == "wbcf.robot" and modules["HQPSolver"] == "wbcf.solvers.hqp"
    assert modules["WbcfError"] == "wbcf.errors"
    assert undiscoverable == []
    import wbcf

    with pytest.raises(AttributeError, match="no attribute 'Robott'"):
        _ = wbcf.Robott  # type: ignore[attr-defined]


#: What validating a file does not need either: the QP solvers and the collision world (its
#: constraints' declarations are read, no distance is measured).
UNUSED_BY_VALIDATE = (
    *UNUSED_BY_LIST_AND_VALIDATE,
    "scipy",
    "proxsuite",
    "qpsolvers",
    "fcl",
    "wbcf.collision",
)
#: Listing reads no robot: neither MuJoCo nor pinocchio (nor coal, which pinocchio brings).
UNUSED_BY_LIST = (*UNUSED_BY_VALIDATE, "mujoco", "pinocchio", "coal", "wbcf.sim")


@pytest.mark.parametrize("argv", [["list"], ["validate", "erasing"]], ids=["list", "validate"])
def test_list_and_validate_leave_plots_vision_and_meshes_out(argv: list[str]) -> None:
    unused = UNUSED_BY_LIST if argv[0] == "list" else UNUSED_BY_VALIDATE
    imported, printed = run_cli([argv], unused)
    assert imported == []
    assert ("ok — 4 phases" in printed) if argv[0] == "validate" else ("QP backends" in printed)


def test_list_shows_every_declared_entry_with_its_classes_unimported() -> None:
    """The declarations ``wbcf list`` prints come with their modules (the tasks', the
    constraints'), whose pinocchio and collision world are imported on first use: all of them
    are listed, the collision constraints' parameters included, with neither imported."""
    imported, printed = run_cli([["list", "constraint"]], ("pinocchio", "wbcf.collision"))
    assert imported == []
    for name in ("obstacle_avoidance", "self_collision", "singularity", "joint_limits"):
        assert f"  {name} — " in printed
    assert "influence_distance" in printed


def test_validate_as_a_script_imports_mujoco_without_its_opengl() -> None:
    """``wbcf validate`` as the script (one command a process) turns MuJoCo's OpenGL off: no
    GLFW (whose loader probes the library in a subprocess); called with an argv, in a process
    that may render later, ``main`` leaves MUJOCO_GL as it was."""
    code = """
import contextlib, io, json, os, sys
from wbcf.cli import main
before = os.environ.get("MUJOCO_GL")
with contextlib.redirect_stdout(io.StringIO()):
    status = main(["validate", "erasing"]) if sys.argv[1] == "argv" else main()
print(json.dumps([status, before, os.environ.get("MUJOCO_GL"), "mujoco" in sys.modules,
                  sorted(m for m in ("glfw", "mujoco.egl", "mujoco.osmesa") if m in sys.modules)]))
"""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    script = subprocess.run(
        [sys.executable, "-c", code, "validate", "erasing"], capture_output=True, text=True, env=env
    )
    assert script.returncode == 0, script.stderr
    assert json.loads(script.stdout) == [0, None, "disable", True, []]
    for gl in ("egl", None):  # whatever the user set is kept
        env_gl = {**env, "MUJOCO_GL": gl} if gl else env
        called = subprocess.run(
            [sys.executable, "-c", code, "argv"], capture_output=True, text=True, env=env_gl
        )
        assert called.returncode == 0, called.stderr
        status, before, after, has_mujoco, _ = json.loads(called.stdout)
        assert (status, before, after, has_mujoco) == (0, gl, gl, True)


def test_list_finds_the_qp_backends_qpsolvers_finds() -> None:
    """``wbcf list`` finds the installed QP backends without importing them (qpsolvers
    imports them all, and scipy): the same names as qpsolvers."""
    import qpsolvers

    from wbcf.cli import installed_qp_backends

    assert installed_qp_backends() == sorted(qpsolvers.available_solvers)


# ------------------------------------------------ validate on MuJoCo's model (no pinocchio)
#: Every shipped robot with no tool and with each shipped tool.
SHIPPED = [
    (robot, tool)
    for robot in ("cobot6", "iiwa14", "ind6", "tx90")
    for tool in (None, "eraser", "gripper", "peg", "peg_12", "probe", "torch")
]


def test_the_shipped_list_is_every_shipped_robot_and_tool() -> None:
    from wbcf import models

    assert {r for r, _ in SHIPPED} == set(models.available("robot"))
    assert {t for _, t in SHIPPED} - {None} == set(models.available("tool"))


@pytest.mark.parametrize(("robot", "tool"), SHIPPED, ids=[f"{r}-{t}" for r, t in SHIPPED])
def test_mujoco_frames_equal_pinocchios_on_every_shipped_robot_and_tool(
    robot: str, tool: str | None
) -> None:
    """What validate checks a file against without pinocchio (MujocoFrames, on MuJoCo's
    compiled model) is pinocchio's: the frames' names in its order, their placements, the
    translational Jacobians, the gravity torques, the joints and their position limits; at q0
    and at 5 random configurations within the limits."""
    import numpy as np
    import pinocchio as pin

    from wbcf.description import Description, MujocoFrames

    description = Description(robot, tool=tool)
    model = description.pin_model
    frames = MujocoFrames(description.robot_model)
    assert frames.names == [f.name for f in model.frames][1:]  # all but "universe"
    assert [model.names[j] for j in range(1, model.njoints)] == description.joint_names
    limits = description.limits
    np.testing.assert_allclose(model.lowerPositionLimit, limits.q_min, atol=1e-12)
    np.testing.assert_allclose(model.upperPositionLimit, limits.q_max, atol=1e-12)
    data = model.createData()
    rng = np.random.default_rng(15)
    low, high = np.maximum(limits.q_min, -np.pi), np.minimum(limits.q_max, np.pi)
    configurations = [description.robot_model.qpos0.copy()]
    configurations += [rng.uniform(low, high) for _ in range(5)]
    loaded = 0.0  # the largest gravity torque seen: the comparison is not of zeros
    for q in configurations:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        gravity = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(frames.gravity(q), gravity, atol=1e-9)
        loaded = max(loaded, float(np.max(np.abs(gravity))))
        for i, frame in enumerate(model.frames[1:], start=1):
            rotation, position = frames.placement(frame.name, q)
            if model.getFrameId(frame.name) != i:
                continue  # a second frame of the name: getFrameId (and a file) finds the first
            np.testing.assert_allclose(position, data.oMf[i].translation, atol=1e-12)
            np.testing.assert_allclose(rotation, data.oMf[i].rotation, atol=1e-12)
            J = pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3]
            np.testing.assert_allclose(frames.jacobian(frame.name, q), J, atol=1e-12)
    assert loaded > 1.0


def _app_files() -> list[str]:
    from wbcf import apps

    return sorted(str(apps.path(name)) for name in apps.available())


@pytest.mark.parametrize("path", _app_files(), ids=lambda p: p.rsplit("/", 1)[-1])
def test_every_app_is_checked_alike_on_mujocos_model_and_on_pinocchios(path: str) -> None:
    """An application's file, checked against its robot read by MuJoCo alone (what validate
    does) and by pinocchio (what it did, and does for a user's robot file): the same frames,
    the same push capability of every frame at the file's q0, the same placements (the
    cameras' view of the markers), and the same graph."""
    import numpy as np

    from wbcf.graph.loader import RobotInfo, build, robot_info
    from wbcf.graph.source import load

    source = load(path)
    robot, tool = source.data["robot"], source.data.get("tool")
    light = robot_info(robot, tool)
    assert light.mujoco_frames is not None and not light.description.has_pin_model
    full = robot_info.__wrapped__(robot, tool)  # a fresh description
    full = RobotInfo(
        [f.name for f in full.description.pin_model.frames][1:],
        full.joints, full.q_min, full.q_max, full.tau_max, full.description, None,
    )  # fmt: skip
    assert light.frames == full.frames
    graph_light, graph_full = build(source, light), build(load(path), full)
    assert (graph_light.start, list(graph_light.phases)) == (
        graph_full.start,
        list(graph_full.phases),
    )
    q0 = graph_light.q0
    for frame in light.frames:
        np.testing.assert_allclose(
            light.push_capability(q0, frame), full.push_capability(q0, frame), rtol=1e-9
        )
        for a, b in zip(light.placement(frame, q0), full.placement(frame, q0), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)


def test_a_push_beyond_the_torque_limits_is_refused_alike_by_both() -> None:
    """The push capability's message, from MuJoCo's model and from pinocchio's: the same text,
    located at the same field."""
    from wbcf import apps
    from wbcf.graph.loader import RobotInfo, build, robot_info
    from wbcf.graph.source import TaskGraphError, load

    messages = []
    for use_mujoco in (True, False):
        source = load(apps.path("erasing"))
        for phase in source.data["phases"].values():
            for level in phase["stack"]:
                for item in level if isinstance(level, list) else [level]:
                    if item.get("type") == "contact_force":
                        item["force"] = [-900.0]
        info = robot_info("tx90", "eraser")
        if not use_mujoco:
            info = RobotInfo(
                info.frames, info.joints, info.q_min, info.q_max, info.tau_max,
                robot_info.__wrapped__("tx90", "eraser").description, None,
            )  # fmt: skip
        with pytest.raises(TaskGraphError) as error:
            build(source, info)
        messages.append([(p.field, p.message) for p in error.value.problems])
    assert messages[0] == messages[1]
    assert messages[0] and all(
        "needs more torque than the joints give" in m for _, m in messages[0]
    )


@pytest.mark.parametrize("name", sorted({Path(p).stem for p in _app_files()}))
def test_validate_reads_a_shipped_robot_with_mujoco_alone(name: str) -> None:
    """``wbcf validate`` of an application imports MuJoCo, not pinocchio: its robot and tool
    are shipped, their frames read on MuJoCo's model (checked equal to pinocchio's above);
    its scene builder is made when a run uses it."""
    imported, printed = run_cli([["validate", name]], ("pinocchio", "coal", "mujoco"))
    assert "ok — " in printed
    assert imported == ["mujoco"]  # hri_tracking's scene check too: its path in numpy


def test_validate_reads_a_robot_file_with_pinocchio_too(tmp_path: Path) -> None:
    """A file naming a robot file (not a shipped robot) is read by pinocchio as well, so that
    validate refuses what the controller's model cannot read, as it did; its frames are
    pinocchio's."""
    from wbcf import apps, models
    from wbcf.graph.loader import load_graph, robot_info

    robot = tmp_path / "arm.xml"
    robot.write_text(models.path("tx90", kind="robot").read_text())
    info = robot_info.__wrapped__(str(robot), "eraser")
    assert info.description.has_pin_model
    assert info.frames == [f.name for f in info.description.pin_model.frames][1:]
    assert info.frames == robot_info("tx90", "eraser").frames
    text = apps.path("erasing").read_text().replace("robot: tx90", f"robot: {robot}")
    assert f"robot: {robot}" in text
    graph = load_graph(tmp_path / "erasing.yaml", text=text)
    assert graph.robot == str(robot)


def test_the_poses_of_the_visibility_check_at_load_are_pinocchios() -> None:
    """The check that each camera sees each marker at load composes its poses in numpy
    (wbcf.graph.vision._Pose): the roll-pitch-yaw rotation, the product and the camera's
    look-at are pinocchio's (``rpy.rpyToMatrix``, ``SE3.__mul__``, the run's rig pose)."""
    import numpy as np

    from wbcf.graph.vision import _look_at, _look_at_axes, _placement, _Pose

    rng = np.random.default_rng(2)
    for _ in range(20):
        (p1, r1), (p2, r2) = [(rng.normal(size=3), rng.uniform(-np.pi, np.pi, 3)) for _ in "ab"]
        light = _Pose.of(p1, r1) * _Pose.of(p2, r2)
        full = _placement(p1, r1) * _placement(p2, r2)
        np.testing.assert_allclose(light.rotation, full.rotation, atol=1e-12)
        np.testing.assert_allclose(light.translation, full.translation, atol=1e-12)
        eye, target = rng.normal(size=3), rng.normal(size=3)
        up = np.array([0.0, 0.0, 1.0])
        axes, pose = _look_at_axes(eye, target, up), _look_at(eye, target, up)
        assert axes is not None and pose is not None
        np.testing.assert_allclose(axes, pose.rotation, atol=1e-15)
    identity = _Pose.of(None, None)
    assert np.array_equal(identity.rotation, np.eye(3)) and not identity.translation.any()
