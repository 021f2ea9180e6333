"""Bad input gives a clear WbcfError subclass that lists the valid options."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import (
    ConfigurationError,
    FrameNotFound,
    JointNotFound,
    NonFiniteError,
    ShapeError,
    SolverNotFound,
)
from wbcf.tasks import JointTask, PoseTask, PositionTask, PostureTask


@pytest.fixture(scope="module")
def robot() -> wbcf.Robot:
    return wbcf.Robot("tx90")


def test_unknown_frame_lists_the_frames(robot: wbcf.Robot) -> None:
    stack = wbcf.Stack(PoseTask("tol_tip"))
    with pytest.raises(FrameNotFound) as error:
        wbcf.Controller(robot, stack)
    message = str(error.value)
    assert "'tol_tip'" in message and "'flange'" in message and "'wrist_center'" in message
    assert isinstance(error.value, wbcf.WbcfError)


def test_unknown_joint_lists_the_joints(robot: wbcf.Robot) -> None:
    with pytest.raises(JointNotFound) as error:
        wbcf.Controller(robot, wbcf.Stack(JointTask({"elbow": 0.3})))
    assert "'elbow'" in str(error.value) and "'joint3'" in str(error.value)


def test_unknown_solver_and_backend_list_the_valid_ones(robot: wbcf.Robot) -> None:
    with pytest.raises(SolverNotFound) as error:
        wbcf.Controller(robot, wbcf.Stack(PostureTask()), solver="qp")
    assert "'nullspace'" in str(error.value) and "'hqp'" in str(error.value)
    with pytest.raises(SolverNotFound) as error:
        wbcf.HQPSolver(backend="gurobi")
    assert "'proxqp'" in str(error.value)


@pytest.mark.parametrize(
    "bad",
    [np.eye(3), np.zeros((4, 4)), np.full((4, 4), np.nan), "flange"],
    ids=["3x3", "not-a-rotation", "nan", "string"],
)
def test_target_of_the_wrong_shape(bad: object) -> None:
    with pytest.raises(wbcf.WbcfError):
        PoseTask("flange", bad)  # type: ignore[arg-type]


def test_targets_set_later_are_checked(robot: wbcf.Robot) -> None:
    task = PositionTask("flange")
    with pytest.raises(ShapeError, match=r"expected shape \(3,\)"):
        task.set_target_position([0.1, 0.2])
    posture = PostureTask()
    wbcf.Controller(robot, wbcf.Stack(posture))
    with pytest.raises(ShapeError, match=r"expected shape \(6,\)"):
        posture.set_target(np.zeros(7))


@pytest.mark.parametrize("q", [np.zeros(5), np.zeros((6, 1)), [0, 0, 0, 0, 0, "a"]])
def test_state_of_the_wrong_shape(robot: wbcf.Robot, q: object) -> None:
    controller = wbcf.Controller(robot, wbcf.Stack(PostureTask()))
    with pytest.raises(ShapeError, match="joint positions"):
        controller.step(q, np.zeros(6))  # type: ignore[arg-type]


def test_non_finite_state(robot: wbcf.Robot) -> None:
    controller = wbcf.Controller(robot, wbcf.Stack(PostureTask()))
    with pytest.raises(NonFiniteError, match=r"indices \[2\]"):
        controller.step(np.array([0, 0, np.nan, 0, 0, 0.0]), np.zeros(6))
    with pytest.raises(NonFiniteError):
        controller.step(np.zeros(6), np.full(6, np.inf))


def test_bad_parameters_are_refused_in_constructors() -> None:
    with pytest.raises(ConfigurationError, match="axes"):
        PoseTask("flange", axes=("x", "w"))
    with pytest.raises(ConfigurationError, match="kp"):
        PoseTask("flange", kp=-1.0)
    with pytest.raises(ConfigurationError, match="weights"):
        PoseTask("flange", weight=0.0)
    with pytest.raises(ConfigurationError, match="scale"):
        TorqueLimits(scale=2.0)
    with pytest.raises(ConfigurationError, match="velocity_activation"):
        JointLimits(velocity_activation=0.0)
    with pytest.raises(ConfigurationError, match="unique"):
        wbcf.Stack(PoseTask("flange"), PoseTask("flange"))
    with pytest.raises(ConfigurationError, match="dt"):
        wbcf.Controller(wbcf.Robot("tx90"), wbcf.Stack(PostureTask()), dt=0.0)


def test_stack_lookup_lists_the_names() -> None:
    stack = wbcf.Stack(PoseTask("flange", pin.SE3.Identity()), PostureTask())
    with pytest.raises(wbcf.WbcfError) as error:
        stack["pose:flang"]
    assert "'pose:flange'" in str(error.value) and "'posture'" in str(error.value)
