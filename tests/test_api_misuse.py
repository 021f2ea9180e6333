"""Misuses of the Python API: each raises a WbcfError subclass at the call that is wrong.

The table below lists, per misuse, the object set up beforehand (which must build), the wrong
call, the error class it must raise and the pieces the message must contain: the name of the
parameter and the valid range, options or names. Every task of ``wbcf.tasks.__all__`` and
every constraint of ``wbcf.constraints.__all__`` has its cases (checked by
``test_every_task_and_constraint_has_misuses``). A second test checks that a value outside a
range a task-graph file declares is refused by the Python constructor too.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import wbcf
import wbcf.constraints
import wbcf.tasks
from wbcf import checks
from wbcf.apps import grasping_graph
from wbcf.collision import CollisionModel
from wbcf.constraints import (
    Constraint,
    JointLimits,
    ObstacleAvoidance,
    SelfCollisionAvoidance,
    SingularityAvoidance,
    TorqueLimits,
)
from wbcf.errors import (
    ConfigurationError,
    FrameNotFound,
    JointNotFound,
    ModelNotFound,
    NonFiniteError,
    ParameterTypeError,
    ShapeError,
    SolverNotFound,
    WbcfError,
)
from wbcf.graph.schema import EntryType
from wbcf.graph.types import REGISTRY
from wbcf.solvers import available_backends
from wbcf.tasks import (
    CoincidentPointTask,
    ContactForceTask,
    CylinderRimTask,
    FrameTask,
    JointTask,
    LineVelocityTask,
    OrientationTask,
    PlaneAlignmentTask,
    PlaneTask,
    PointOnLineTask,
    PoseTask,
    PositionTask,
    PostureTask,
    Task,
    VisualServoTask,
)

TIP = "tool/tip"
P = [0.6, 0.0, 0.4]
N = [0.0, 0.0, 1.0]
Q0 = np.array([0.0, 0.3, 1.6, 0.0, 1.2, 0.0])
NAN = float("nan")
INF = float("inf")


class Env:
    """What the cases build on, made once per module (a robot with a probe, a collision
    world, a visual feature tracker)."""

    @functools.cached_property
    def description(self) -> wbcf.Description:
        return wbcf.Description("tx90", tool="probe")

    @functools.cached_property
    def robot(self) -> wbcf.Robot:
        robot = wbcf.Robot(self.description)
        robot.update(Q0, np.zeros(6))
        return robot

    @functools.cached_property
    def world(self) -> CollisionModel:
        return CollisionModel.from_description(self.description, scene_obstacles=False)

    def tracker(self) -> Any:
        from wbcf.vision import FeatureTracker, make_scheme
        from wbcf.vision.scenario import VIRTUAL, stereo_rig, tool_marker

        marker = tool_marker()
        scheme = make_scheme("6dvs", stereo_rig(), marker, virtual=VIRTUAL)
        return FeatureTracker(scheme, marker, R_base_to_left=np.eye(3))

    def controller(self, *levels: Any, **options: Any) -> wbcf.Controller:
        return wbcf.Controller(self.robot, wbcf.Stack(*levels), **options)


@dataclass(frozen=True)
class Misuse:
    """One wrong call: ``call(env, setup(env))`` must raise ``error`` with ``needles`` in its
    message; ``setup`` (the valid part) must not raise."""

    subject: str
    id: str
    call: Callable[[Env, Any], object]
    error: type[WbcfError]
    needles: tuple[str, ...]
    setup: Callable[[Env], Any] | None = None


def case(
    subject: str,
    id: str,
    call: Callable[..., object],
    error: type[WbcfError],
    *needles: str,
    setup: Callable[[Env], Any] | None = None,
) -> Misuse:
    return Misuse(subject, id, call, error, needles, setup)


def nan_pose() -> pin.SE3:
    T = pin.SE3.Identity()
    T.translation = np.array([0.5, NAN, 0.4])
    return T


def _plane(env: Env) -> PlaneTask:
    return PlaneTask(TIP, P, N)


MISUSES: list[Misuse] = [
    # ------------------------------------------------------------------ frame tasks
    case(
        "PoseTask",
        "nan-se3-target",
        lambda e, _: PoseTask(TIP, nan_pose()),
        NonFiniteError,
        "target",
        "non-finite",
        "indices",
    ),
    case(
        "PoseTask",
        "set-nan-se3-target",
        lambda e, t: t.set_target(nan_pose()),
        NonFiniteError,
        "target",
        setup=lambda e: PoseTask(TIP),
    ),
    case(
        "PoseTask",
        "inf-4x4-target",
        lambda e, _: PoseTask(TIP, np.diag([1, 1, 1, INF])),
        NonFiniteError,
        "target",
    ),
    case(
        "PoseTask",
        "target-not-a-rotation",
        lambda e, _: PoseTask(TIP, np.diag([2.0, 1, 1, 1])),
        ConfigurationError,
        "rotation matrix",
    ),
    case(
        "PoseTask",
        "target-3x3",
        lambda e, _: PoseTask(TIP, np.eye(3)),
        ShapeError,
        "(4, 4)",
        "pin.SE3",
    ),
    case(
        "PoseTask",
        "max-linear-speed-500",
        lambda e, _: PoseTask(TIP, max_linear_speed=500),
        ConfigurationError,
        "max_linear_speed",
        "[1e-06, 10] [m/s]",
        "500",
    ),
    case(
        "PoseTask",
        "max-angular-speed-negative",
        lambda e, _: PoseTask(TIP, max_angular_speed=-1),
        ConfigurationError,
        "max_angular_speed",
        "[1e-06, 50] [rad/s]",
    ),
    case(
        "PoseTask",
        "negative-kp",
        lambda e, _: PoseTask(TIP, kp=-1.0),
        ConfigurationError,
        "kp",
        "[0, 100000] [1/s²]",
    ),
    case(
        "PoseTask",
        "kd-text",
        lambda e, _: PoseTask(TIP, kd="stiff"),
        ParameterTypeError,
        "kd",
        "a number",
        "'stiff'",
    ),
    case("PoseTask", "nan-kp", lambda e, _: PoseTask(TIP, kp=NAN), NonFiniteError, "kp", "finite"),
    case(
        "PoseTask",
        "weights-of-the-wrong-size",
        lambda e, _: PoseTask(TIP, weight=[1, 2]),
        ShapeError,
        "weights",
        "6 values (one per row)",
    ),
    case(
        "PoseTask",
        "zero-weight",
        lambda e, _: PoseTask(TIP, weight=0.0),
        ConfigurationError,
        "weights",
        "≥ 1e-09",
    ),
    case(
        "PoseTask",
        "unknown-axis",
        lambda e, _: PoseTask(TIP, axes=("x", "w")),
        ConfigurationError,
        "axes",
        "'rx'",
        "'rz'",
    ),
    case(
        "PoseTask",
        "axes-as-one-text",
        lambda e, _: PoseTask(TIP, axes="xyz"),
        ParameterTypeError,
        "axes",
        "sequence",
    ),
    case(
        "PoseTask",
        "axes-frame-4x4",
        lambda e, _: PoseTask(TIP, axes_frame=np.eye(4)),
        ShapeError,
        "axes_frame",
        "(3, 3)",
    ),
    case(
        "PoseTask",
        "axes-frame-reserved",
        lambda e, _: PoseTask(TIP, axes_frame="fixed"),
        ConfigurationError,
        "axes_frame",
        "'world'",
        "'local'",
        "'target'",
    ),
    case(
        "PoseTask",
        "frame-not-a-text",
        lambda e, _: PoseTask(3),
        ParameterTypeError,
        "frame",
        "text",
    ),
    case(
        "PoseTask",
        "unknown-frame-lists-frames",
        lambda e, _: e.controller(PoseTask("tol/tip")),
        FrameNotFound,
        "'tol/tip'",
        "'tool/tip'",
        "'flange'",
    ),
    case(
        "PoseTask",
        "unknown-axes-frame-lists-frames",
        lambda e, _: e.controller(PoseTask(TIP, axes=("z",), axes_frame="surfac")),
        FrameNotFound,
        "'surfac'",
        "'tool/tip'",
    ),
    case(
        "PoseTask",
        "name-not-a-text",
        lambda e, _: PoseTask(TIP, name=5),
        ParameterTypeError,
        "name",
        "text",
    ),
    case(
        "PoseTask",
        "nan-feed-forward",
        lambda e, t: t.set_target_motion(velocity=[0, 0, NAN, 0, 0, 0]),
        NonFiniteError,
        "target velocity",
        "indices [2]",
        setup=lambda e: PoseTask(TIP),
    ),
    case(
        "FrameTask",
        "nan-target-position",
        lambda e, t: t.set_target_position([0.5, INF, 0.4]),
        NonFiniteError,
        "target position",
        setup=lambda e: FrameTask(TIP),
    ),
    case(
        "FrameTask",
        "target-position-size",
        lambda e, t: t.set_target_position([0.5, 0.4]),
        ShapeError,
        "(3,)",
        setup=lambda e: FrameTask(TIP),
    ),
    case(
        "PositionTask",
        "nan-vector-target",
        lambda e, _: PositionTask(TIP, [0.5, NAN, 0.4]),
        NonFiniteError,
        "target",
        "indices [1]",
    ),
    case(
        "PositionTask",
        "target-text",
        lambda e, _: PositionTask(TIP, "home"),
        ShapeError,
        "target",
        "pin.SE3",
    ),
    case(
        "OrientationTask",
        "nan-rotation-target",
        lambda e, t: t.set_target_rotation(np.full((3, 3), NAN)),
        NonFiniteError,
        "target",
        setup=lambda e: OrientationTask(TIP),
    ),
    case(
        "OrientationTask",
        "position-axis",
        lambda e, _: OrientationTask(TIP, axes=("x",)),
        ConfigurationError,
        "axes",
        "'rx'",
        "'ry'",
        "'rz'",
    ),
    # ------------------------------------------------------------------ joint tasks
    case(
        "JointTask",
        "nan-joint-target",
        lambda e, _: JointTask({"joint2": NAN}),
        NonFiniteError,
        "target of 'joint2'",
    ),
    case(
        "JointTask",
        "joints-as-one-text",
        lambda e, _: JointTask("joint2"),
        ParameterTypeError,
        "joints",
        "sequence",
    ),
    case(
        "JointTask",
        "no-joint",
        lambda e, _: JointTask([]),
        ConfigurationError,
        "joints",
        "at least one",
    ),
    case(
        "JointTask",
        "repeated-joint",
        lambda e, _: JointTask(["joint1", "joint1"]),
        ConfigurationError,
        "distinct",
    ),
    case(
        "JointTask",
        "unknown-joint-lists-joints",
        lambda e, _: e.controller(JointTask({"elbow": 0.3})),
        JointNotFound,
        "'elbow'",
        "'joint3'",
    ),
    case(
        "JointTask",
        "negative-v-max",
        lambda e, _: JointTask(["joint1"], v_max=-1.0),
        ConfigurationError,
        "v_max",
        "> 0 [rad/s]",
    ),
    case(
        "JointTask",
        "set-target-size",
        lambda e, t: t.set_target([0.1, 0.2]),
        ShapeError,
        "(1,)",
        setup=lambda e: JointTask(["joint1"]),
    ),
    case(
        "PostureTask",
        "nan-posture",
        lambda e, _: PostureTask([0, 0, NAN, 0, 0, 0]),
        NonFiniteError,
        "target",
        "indices [2]",
    ),
    case(
        "PostureTask",
        "posture-of-the-wrong-size-at-the-controller",
        lambda e, _: e.controller(PostureTask(np.zeros(7))),
        ShapeError,
        "(6,)",
        "(7,)",
    ),
    case(
        "PostureTask",
        "negative-weight",
        lambda e, _: PostureTask(weight=-1.0),
        ConfigurationError,
        "weights",
        "≥ 1e-09",
    ),
    # ------------------------------------------------------------------ force
    case(
        "ContactForceTask",
        "unknown-force-axis",
        lambda e, _: ContactForceTask(TIP, force_axes=("w",)),
        ConfigurationError,
        "force_axes",
        "'x'",
        "'y'",
        "'z'",
    ),
    case(
        "ContactForceTask",
        "nan-force",
        lambda e, _: ContactForceTask(TIP, force=NAN),
        NonFiniteError,
        "force",
    ),
    case(
        "ContactForceTask",
        "set-force-size",
        lambda e, t: t.set_force([1.0, 2.0]),
        ShapeError,
        "force",
        "1 values (one per force axis)",
        setup=lambda e: ContactForceTask(TIP),
    ),
    case(
        "ContactForceTask",
        "kp-force-over-range",
        lambda e, _: ContactForceTask(TIP, kp_force=1e3),
        ConfigurationError,
        "kp_force",
        "[0, 100]",
    ),
    case(
        "ContactForceTask",
        "negative-dt",
        lambda e, _: ContactForceTask(TIP, dt=-0.002),
        ConfigurationError,
        "dt",
        "> 0 [s]",
    ),
    case(
        "ContactForceTask",
        "task-rotation-not-a-rotation",
        lambda e, _: ContactForceTask(TIP, task_rotation=np.ones((3, 3))),
        ConfigurationError,
        "task_rotation",
        "rotation matrix",
    ),
    case(
        "ContactForceTask",
        "kp-angular-over-range",
        lambda e, _: ContactForceTask(TIP, kp_angular=1e7),
        ConfigurationError,
        "kp_angular",
        "[0, 1e+06]",
    ),
    # ------------------------------------------------------------------ geometric tasks
    case(
        "PlaneTask",
        "zero-normal",
        lambda e, _: PlaneTask(TIP, P, [0.0, 0.0, 0.0]),
        ConfigurationError,
        "normal",
        "unit vector",
        "norm 0",
    ),
    case(
        "PlaneTask",
        "non-unit-normal",
        lambda e, _: PlaneTask(TIP, P, [0.0, 0.0, 1.01]),
        ConfigurationError,
        "normal",
        "1 ± 0.001",
    ),
    case(
        "PlaneTask",
        "unknown-mode",
        lambda e, _: PlaneTask(TIP, P, N, mode="onto"),
        ConfigurationError,
        "mode",
        "'to'",
        "'on'",
    ),
    case(
        "PlaneTask",
        "set-nan-plane",
        lambda e, t: t.set_plane([NAN, 0, 0], N),
        NonFiniteError,
        "point",
        setup=_plane,
    ),
    case(
        "PlaneTask",
        "reach-tolerance-zero",
        lambda e, _: PlaneTask(TIP, P, N, reach_tolerance=0.0),
        ConfigurationError,
        "reach_tolerance",
        "> 0 [m]",
    ),
    case(
        "PlaneAlignmentTask",
        "not-a-plane-task",
        lambda e, _: PlaneAlignmentTask(PoseTask(TIP)),
        ParameterTypeError,
        "plane",
        "PlaneTask",
    ),
    case(
        "PlaneAlignmentTask",
        "unknown-tool-axis",
        lambda e, plane: PlaneAlignmentTask(plane, tool_axis="up"),
        ConfigurationError,
        "tool_axis",
        "'into'",
        "'out'",
        setup=_plane,
    ),
    case(
        "PointOnLineTask",
        "zero-direction",
        lambda e, _: PointOnLineTask(TIP, P, [0.0, 0.0, 0.0]),
        ConfigurationError,
        "direction",
        "unit vector",
    ),
    case(
        "PointOnLineTask",
        "max-speed-over-range",
        lambda e, _: PointOnLineTask(TIP, P, N, max_speed=50.0),
        ConfigurationError,
        "max_speed",
        "[1e-06, 10] [m/s]",
    ),
    case(
        "LineVelocityTask",
        "speed-over-range",
        lambda e, _: LineVelocityTask(TIP, P, N, speed=20.0),
        ConfigurationError,
        "speed",
        "[1e-06, 10] [m/s]",
    ),
    case(
        "LineVelocityTask",
        "set-speed-nan",
        lambda e, t: t.set_speed(NAN),
        NonFiniteError,
        "speed",
        setup=lambda e: LineVelocityTask(TIP, P, N, speed=0.04),
    ),
    case(
        "LineVelocityTask",
        "kd-text",
        lambda e, _: LineVelocityTask(TIP, P, N, 0.04, kd="a"),
        ParameterTypeError,
        "kd",
        "a number",
    ),
    case(
        "CoincidentPointTask",
        "nan-offset",
        lambda e, _: CoincidentPointTask(TIP, P, offset=[0.0, NAN, 0.0]),
        NonFiniteError,
        "offset",
    ),
    case(
        "CoincidentPointTask",
        "set-target-inf",
        lambda e, t: t.set_target([INF, 0.0, 0.0]),
        NonFiniteError,
        "target",
        setup=lambda e: CoincidentPointTask(TIP),
    ),
    case(
        "CylinderRimTask",
        "radius-zero",
        lambda e, _: CylinderRimTask(TIP, P, N, 0.0),
        ConfigurationError,
        "radius",
        "≥ 1e-06 [m]",
    ),
    case(
        "CylinderRimTask",
        "same-axes",
        lambda e, _: CylinderRimTask(TIP, P, N, 0.05, along_axis="x", radial_axis="x"),
        ConfigurationError,
        "two different axes",
    ),
    case(
        "CylinderRimTask",
        "unknown-along-axis",
        lambda e, _: CylinderRimTask(TIP, P, N, 0.05, along_axis="w"),
        ConfigurationError,
        "along_axis",
        "'x'",
        "'y'",
        "'z'",
    ),
    case(
        "CylinderRimTask",
        "nan-rim-angle",
        lambda e, t: t.set_rim_angle(NAN),
        NonFiniteError,
        "rim_angle",
        setup=lambda e: CylinderRimTask(TIP, P, N, 0.05),
    ),
    # ------------------------------------------------------------------ visual servoing
    case(
        "VisualServoTask",
        "not-a-tracker",
        lambda e, _: VisualServoTask("tracker"),
        ParameterTypeError,
        "tracker",
        "FeatureTracker",
    ),
    case(
        "VisualServoTask",
        "dt-zero",
        lambda e, tracker: VisualServoTask(tracker, dt=0.0),
        ConfigurationError,
        "dt",
        "> 0 [s]",
        setup=lambda e: e.tracker(),
    ),
    case(
        "VisualServoTask",
        "nan-features",
        lambda e, task: task.set_target(np.full(6, NAN)),
        NonFiniteError,
        "target features",
        "non-finite",
        setup=lambda e: VisualServoTask(e.tracker()),
    ),
    case(
        "VisualServoTask",
        "nan-time",
        lambda e, task: task.set_measurement(None, NAN),
        NonFiniteError,
        "time",
        setup=lambda e: VisualServoTask(e.tracker()),
    ),
    # ------------------------------------------------------------------ constraints
    case(
        "TorqueLimits",
        "tau-max-of-the-wrong-size",
        lambda e, _: e.controller(TorqueLimits(tau_max=[1, 2, 3]), PostureTask()),
        ShapeError,
        "tau_max",
        "6 values (one per joint)",
        "got 3",
    ),
    case(
        "TorqueLimits",
        "tau-max-negative",
        lambda e, _: TorqueLimits(tau_max=[1, -2, 3]),
        ConfigurationError,
        "tau_max",
        "> 0 [N·m]",
        "indices [1]",
    ),
    case(
        "TorqueLimits",
        "tau-max-nan",
        lambda e, _: TorqueLimits(tau_max=NAN),
        NonFiniteError,
        "tau_max",
        "NaN",
    ),
    case(
        "TorqueLimits",
        "scale-over-one",
        lambda e, _: TorqueLimits(scale=2.0),
        ConfigurationError,
        "scale",
        "[0.001, 1]",
    ),
    case(
        "JointLimits",
        "margin-over-range",
        lambda e, _: JointLimits(margin=2.0),
        ConfigurationError,
        "margin",
        "[0, 1] [rad]",
    ),
    case(
        "JointLimits",
        "q-min-of-the-wrong-size",
        lambda e, _: e.controller(JointLimits(q_min=[-1.0, -1.0]), PostureTask()),
        ShapeError,
        "q_min",
        "6 values (one per joint)",
    ),
    case(
        "JointLimits",
        "q-min-above-q-max-names-the-joints",
        lambda e, _: e.controller(JointLimits(q_min=0.5, q_max=0.4), PostureTask()),
        ConfigurationError,
        "q_min must be below q_max",
        "'joint1'",
    ),
    case(
        "JointLimits",
        "velocity-activation-zero",
        lambda e, _: JointLimits(velocity_activation=0.0),
        ConfigurationError,
        "velocity_activation",
        "(0, 1]",
    ),
    case(
        "JointLimits",
        "nan-v-max",
        lambda e, _: JointLimits(v_max=[1, 1, NAN, 1, 1, 1]),
        NonFiniteError,
        "v_max",
        "indices [2]",
    ),
    case(
        "ObstacleAvoidance",
        "not-a-world",
        lambda e, _: ObstacleAvoidance("world"),
        ParameterTypeError,
        "world",
        "CollisionModel",
    ),
    case(
        "ObstacleAvoidance",
        "influence-over-range",
        lambda e, _: ObstacleAvoidance(e.world, influence_distance=5.0),
        ConfigurationError,
        "influence_distance",
        "[0.001, 2] [m]",
    ),
    case(
        "ObstacleAvoidance",
        "obstacles-as-one-text",
        lambda e, _: ObstacleAvoidance(e.world, obstacles="ball"),
        ParameterTypeError,
        "obstacles",
        "sequence",
    ),
    case(
        "ObstacleAvoidance",
        "lock-cosine-zero",
        lambda e, _: ObstacleAvoidance(e.world, lock_cosine=0.0),
        ConfigurationError,
        "lock_cosine",
        "(0, 1]",
    ),
    case(
        "ObstacleAvoidance",
        "potential-alpha-negative",
        lambda e, _: ObstacleAvoidance(e.world, potential_alpha=-1.0),
        ConfigurationError,
        "potential_alpha",
        "> 0 [1/m]",
    ),
    case(
        "SelfCollisionAvoidance",
        "margin-over-range",
        lambda e, _: SelfCollisionAvoidance(e.world, margin=0.8, influence_distance=0.9),
        ConfigurationError,
        "margin",
        "≤ 0.5 [m]",
    ),
    case(
        "SelfCollisionAvoidance",
        "influence-nan",
        lambda e, _: SelfCollisionAvoidance(e.world, influence_distance=NAN),
        NonFiniteError,
        "influence_distance",
    ),
    case(
        "SingularityAvoidance",
        "threshold-over-range",
        lambda e, _: SingularityAvoidance(threshold=2.0),
        ConfigurationError,
        "threshold",
        "[0.001, 1.5] [rad]",
    ),
    case(
        "SingularityAvoidance",
        "joints-not-a-mapping",
        lambda e, _: SingularityAvoidance(["joint3"]),
        ParameterTypeError,
        "joints",
        "mapping",
    ),
    case(
        "SingularityAvoidance",
        "a-max-negative",
        lambda e, _: SingularityAvoidance(a_max=-1.0),
        ConfigurationError,
        "a_max",
        "> 0",
    ),
    case(
        "SingularityAvoidance",
        "unknown-joint-lists-joints",
        lambda e, _: e.controller(SingularityAvoidance({"elbow": 0.2}), PostureTask()),
        JointNotFound,
        "'elbow'",
        "'joint3'",
    ),
    # ------------------------------------------------------------------ stack
    case(
        "Stack",
        "empty-level",
        lambda e, _: wbcf.Stack(PoseTask(TIP), []),
        ConfigurationError,
        "level 2",
        "empty",
        "at least one task or constraint",
    ),
    case("Stack", "no-level", lambda e, _: wbcf.Stack(), ConfigurationError, "at least one level"),
    case(
        "Stack",
        "not-a-task",
        lambda e, _: wbcf.Stack([PoseTask(TIP), "posture"]),
        ParameterTypeError,
        "level 1",
        "tasks",
        "constraints",
        "str",
    ),
    case(
        "Stack",
        "a-text-as-a-level",
        lambda e, _: wbcf.Stack("posture"),
        ParameterTypeError,
        "level 1",
        "a task, a constraint or a sequence",
    ),
    case(
        "Stack",
        "a-task-class-not-an-instance",
        lambda e, _: wbcf.Stack(PostureTask),
        ParameterTypeError,
        "level 1",
    ),
    case(
        "Stack",
        "repeated-names",
        lambda e, _: wbcf.Stack(PoseTask(TIP), PoseTask(TIP)),
        ConfigurationError,
        "unique",
        "'pose:tool/tip'",
    ),
    # ------------------------------------------------------------------ controller
    case(
        "Controller",
        "unknown-solver-lists-solvers",
        lambda e, _: e.controller(PostureTask(), solver="qp"),
        SolverNotFound,
        "'qp'",
        "'nullspace'",
        "'hqp'",
        "'potential'",
    ),
    case(
        "Controller",
        "dt-zero",
        lambda e, _: e.controller(PostureTask(), dt=0.0),
        ConfigurationError,
        "dt",
        "> 0 [s]",
    ),
    case(
        "Controller",
        "dt-nan",
        lambda e, _: e.controller(PostureTask(), dt=NAN),
        NonFiniteError,
        "dt",
    ),
    case(
        "Controller",
        "dt-inf",
        lambda e, _: e.controller(PostureTask(), dt=INF),
        NonFiniteError,
        "dt",
    ),
    case(
        "Controller",
        "stack-as-a-list",
        lambda e, _: wbcf.Controller(e.robot, [PostureTask()]),
        ParameterTypeError,
        "stack",
        "wbcf.Stack",
    ),
    case(
        "Controller",
        "robot-as-a-name",
        lambda e, _: wbcf.Controller("tx90", wbcf.Stack(PostureTask())),
        ParameterTypeError,
        "robot",
        "wbcf.Robot",
    ),
    case(
        "Controller",
        "solver-not-a-solver",
        lambda e, _: e.controller(PostureTask(), solver=42),
        ParameterTypeError,
        "solver",
        "'nullspace'",
    ),
    case(
        "make_solver",
        "unknown-option-lists-options",
        lambda e, _: wbcf.make_solver("hqp", tolerence=1e-6),
        ConfigurationError,
        "'tolerence'",
        "'tolerance'",
        "'regularization'",
        "'backend'",
    ),
    case(
        "make_solver",
        "potential-takes-no-option",
        lambda e, _: wbcf.make_solver("potential", damping=1e-3),
        ConfigurationError,
        "'damping'",
        "none",
    ),
    # ------------------------------------------------------------------ solvers
    case(
        "HQPSolver",
        "tolerance-text",
        lambda e, _: wbcf.HQPSolver(tolerance="tight"),
        ParameterTypeError,
        "tolerance",
        "a number",
        "'tight'",
    ),
    case(
        "HQPSolver",
        "tolerance-zero",
        lambda e, _: wbcf.HQPSolver(tolerance=0.0),
        ConfigurationError,
        "tolerance",
        "(0, 1]",
    ),
    case(
        "HQPSolver",
        "regularization-negative",
        lambda e, _: wbcf.HQPSolver(regularization=-1),
        ConfigurationError,
        "regularization",
        "[0, 1]",
    ),
    case(
        "HQPSolver",
        "unknown-backend-lists-installed",
        lambda e, _: wbcf.HQPSolver(backend="gurobi"),
        SolverNotFound,
        "'gurobi'",
        *(repr(b) for b in available_backends()),
    ),
    case(
        "HQPSolver",
        "backend-not-a-text",
        lambda e, _: wbcf.HQPSolver(backend=None),
        ParameterTypeError,
        "backend",
        "text",
    ),
    case(
        "NullspaceSolver",
        "damping-text",
        lambda e, _: wbcf.NullspaceSolver(damping="a"),
        ParameterTypeError,
        "damping",
        "a number",
        "'a'",
    ),
    case(
        "NullspaceSolver",
        "rcond-one",
        lambda e, _: wbcf.NullspaceSolver(rcond=1.0),
        ConfigurationError,
        "rcond",
        "(0, 1)",
    ),
    case(
        "NullspaceSolver",
        "singular-threshold-negative",
        lambda e, _: wbcf.NullspaceSolver(singular_threshold=-1e-3),
        ConfigurationError,
        "singular_threshold",
        "≥ 0",
    ),
    # ------------------------------------------------------------------ robot, models, plant
    case(
        "Robot.update",
        "q-of-the-wrong-size",
        lambda e, r: r.update(np.zeros(7), np.zeros(6)),
        ShapeError,
        "joint positions q",
        "(6,)",
        setup=lambda e: wbcf.Robot("tx90"),
    ),
    case(
        "Robot.update",
        "nan-v",
        lambda e, r: r.update(np.zeros(6), [0, NAN, 0, 0, 0, 0]),
        NonFiniteError,
        "joint velocities v",
        "indices [1]",
        setup=lambda e: wbcf.Robot("tx90"),
    ),
    case(
        "Robot.update",
        "nan-wrench",
        lambda e, r: r.update(np.zeros(6), np.zeros(6), [NAN] * 6),
        NonFiniteError,
        "wrench",
        setup=lambda e: wbcf.Robot("tx90"),
    ),
    case(
        "Controller.step",
        "q-text",
        lambda e, c: c.step(["a"] * 6, np.zeros(6)),
        ShapeError,
        "joint positions q",
        setup=lambda e: e.controller(PostureTask()),
    ),
    case(
        "Description",
        "unknown-robot-lists-robots",
        lambda e, _: wbcf.Description("tx9"),
        ModelNotFound,
        "'tx9'",
        "'tx90'",
        "'iiwa14'",
    ),
    case(
        "Description",
        "unknown-tool-lists-tools",
        lambda e, _: wbcf.Description("tx90", tool="prob"),
        ModelNotFound,
        "'prob'",
        "'probe'",
    ),
    case(
        "MujocoPlant",
        "control-dt-not-a-multiple",
        lambda e, _: wbcf.MujocoPlant(
            wbcf.Description("tx90"), control_dt=0.0025, physics_dt=0.001
        ),
        ConfigurationError,
        "control_dt",
        "integer multiple",
        "physics_dt",
    ),
]


@pytest.fixture(scope="module")
def env() -> Env:
    return Env()


def test_the_table_is_large_and_its_ids_unique() -> None:
    ids = [f"{m.subject}:{m.id}" for m in MISUSES]
    assert len(ids) == len(set(ids)) and len(ids) >= 40


@pytest.mark.parametrize("misuse", MISUSES, ids=[f"{m.subject}:{m.id}" for m in MISUSES])
def test_a_misuse_raises_at_the_wrong_call_with_the_valid_values(env: Env, misuse: Misuse) -> None:
    subject = None if misuse.setup is None else misuse.setup(env)  # the valid part builds
    with pytest.raises(WbcfError) as info:
        misuse.call(env, subject)
    error = info.value
    assert isinstance(error, misuse.error), f"{type(error).__name__}: {error}"
    message = str(error)
    missing = [n for n in misuse.needles if n not in message]
    assert not missing, f"{missing} not in {message!r}"
    assert len(message) < 2000  # a message, not a dump


def test_every_task_and_constraint_has_misuses() -> None:
    concrete = [
        name
        for module, base in ((wbcf.tasks, Task), (wbcf.constraints, Constraint))
        for name in module.__all__
        if inspect.isclass(cls := getattr(module, name))
        and issubclass(cls, base)
        and cls is not base  # Constraint has no abstract method (each form is optional)
        and not inspect.isabstract(cls)
    ]
    assert len(concrete) >= 19
    # a task-graph entry type's class is covered by its declaration: the values out of its
    # declared ranges and garbage in each argument (the tests below), with no line here
    covered = {m.subject for m in MISUSES} | {c.__name__ for c in _declared_classes()}
    assert not [name for name in concrete if name not in covered]


def test_a_nan_pose_target_raises_where_it_is_set_and_the_controller_is_unharmed(
    env: Env,
) -> None:
    """Issue 9: a NaN pose target used to be accepted (then 43 s of proxqp iterations)."""
    task = PoseTask("flange")
    controller = env.controller(task, PostureTask(Q0), solver="hqp")
    command = controller.step(Q0, np.zeros(6))
    target = env.robot.transform("flange").copy()
    before = task.target.copy()
    for bad in (nan_pose(), np.full((4, 4), NAN)):
        with pytest.raises(NonFiniteError, match="target"):
            task.set_target(bad)
        assert task.target == before  # the target in force is kept
    moved = target.copy()
    moved.translation = target.translation + np.array([0.0, 0.0, 0.05])
    task.set_target(moved)
    again = controller.step(Q0, np.zeros(6))
    assert command.status.ok and again.status.ok and np.all(np.isfinite(again.tau))


def test_near_unit_vectors_are_normalized_and_others_refused() -> None:
    plane = PlaneTask(TIP, P, [0.7071, 0.7071, 0.0])
    assert np.linalg.norm(plane.normal) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(plane.normal, [math.sqrt(0.5)] * 2 + [0.0], atol=1e-15)
    line = PointOnLineTask(TIP, P, [0.0, 0.0, 1.0 + 0.9e-3])
    assert line.direction[2] == pytest.approx(1.0, abs=1e-15)
    for bad in ([0.0, 0.0, 1.0 + 1.1e-3], [0.0, 0.0, 1e-12], [0.0, 0.0, 0.0]):
        with pytest.raises(ConfigurationError, match="unit vector"):
            CylinderRimTask(TIP, P, bad, 0.05)


def _torch(
    travel_angle: float = 0.17, work_angle: float = 1.57, jog: float = 0.0, **kw: Any
) -> object:
    from wbcf.apps.welding import torch_orientation

    x, z = [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    return torch_orientation(TIP, x, z, x, travel_angle, work_angle, jog, **kw)


def _valid_arguments(entry: Any, env: Env) -> dict[str, Any] | None:
    """Valid values of the arguments an entry type's constructor requires, made from its
    declaration (a frame, a point, a unit vector, a quantity inside its range), the scene's
    collision world, or an example plane task; None if one cannot be made so."""
    declared = {p.name: p for p in entry.params}
    args: dict[str, Any] = {}
    for name, param in inspect.signature(entry.constructor).parameters.items():
        if param.default is not inspect.Parameter.empty or param.kind is param.VAR_KEYWORD:
            break
        p = declared.get(name)
        if name == "frame":
            args[name] = TIP
        elif name == "world":
            args[name] = env.world
        elif "PlaneTask" in str(param.annotation):
            args[name] = _plane(env)
        elif p is not None and p.kind == "vector" and p.size == 3:
            args[name] = P
        elif p is not None and p.kind == "vector":
            args[name] = np.full(p.size or 3, 0.2)
        elif p is not None and p.kind == "text":
            args[name] = TIP
        elif p is not None and p.kind == "direction":
            args[name] = N
        elif p is not None and p.kind == "quantity":
            low = 0.0 if p.low is None else p.low
            args[name] = min(max(low, 0.04), math.inf if p.high is None else p.high)
        else:
            return None
    return args


def _python_entry(kind: str, name: str, env: Env) -> Callable[..., object] | None:
    """The Python constructor a task-graph entry type maps onto, with valid other arguments
    (from its declaration: a new entry type needs no line here)."""
    welding = {
        # the welding entries (wbcf.apps.welding) build these at phase start
        "seam_line": lambda **kw: PointOnLineTask(TIP, P, N, **kw),
        "seam_travel": lambda **kw: LineVelocityTask(TIP, P, N, **{"speed": 0.04, **kw}),
        "weld_point": lambda **kw: CoincidentPointTask(TIP, **kw),
        "torch_angles": lambda **kw: _torch(**kw),
        # the rim grasping entries (wbcf.apps.grasping_graph) check their numbers first
        "rim_pose": lambda **kw: grasping_graph.rim_pose(None, **kw),  # type: ignore[arg-type]
        "rim_grasp": lambda **kw: grasping_graph.rim_grasp(None, **kw),  # type: ignore[arg-type]
    }
    entry = REGISTRY.get(kind, name)
    if kind not in BOUNDED_KINDS or entry is None:
        return None
    if name in welding:
        return welding[name]
    args = _valid_arguments(entry, env)
    if args is None:
        return None
    return functools.partial(entry.constructor, **args)


#: Where the Python API deliberately accepts more than a task-graph file: a negative safety
#: distance or margin tolerates a penetration (DistanceConstraint's documented use).
WIDER_IN_PYTHON = {
    ("obstacle_avoidance", "safety_distance", "low"),
    ("self_collision", "margin", "low"),
}


#: The kinds of entry whose Python constructors check the ranges their declarations give.
BOUNDED_KINDS = ("task", "constraint", "path", "condition")


def _bounded_numbers() -> list[tuple[str, str, str, float]]:
    cases = []
    for kind in BOUNDED_KINDS:
        for name in REGISTRY.names(kind):
            entry = REGISTRY.get(kind, name)
            assert entry is not None
            for param in entry.params:
                if param.kind != "quantity":
                    continue
                for side, bound in (("low", param.low), ("high", param.high)):
                    if bound is None or (name, param.name, side) in WIDER_IN_PYTHON:
                        continue
                    step = 0.5 * abs(bound) + 1e-3
                    outside = bound - step if side == "low" else bound + step
                    cases.append((kind, name, param.name, outside))
    return cases


@pytest.mark.parametrize(
    ("kind", "entry", "param", "outside"),
    _bounded_numbers(),
    ids=[f"{e}.{p}={v:g}" for _, e, p, v in _bounded_numbers()],
)
def test_python_refuses_what_a_task_graph_file_refuses(
    env: Env, kind: str, entry: str, param: str, outside: float
) -> None:
    build = _python_entry(kind, entry, env)
    assert build is not None, f"no Python constructor known for {kind} {entry!r}"
    with pytest.raises(ConfigurationError, match=param):
        build(**{param: outside})


def test_checks_accept_numpy_numbers_and_one_element_arrays() -> None:
    assert checks.number("x", np.float32(0.5), checks.FRACTION) == 0.5
    assert checks.number("x", np.array([0.25]), checks.FRACTION) == 0.25
    assert checks.number("x", np.int64(3)) == 3.0
    with pytest.raises(ParameterTypeError, match="x must be a number"):
        checks.number("x", True)
    with pytest.raises(ShapeError, match="one number"):
        checks.number("x", np.zeros(2))


# ---------------------------------------------------------------------------------- garbage in
GARBAGE: tuple[Any, ...] = (
    None,
    "a",
    "",
    [],
    [1, 2],
    [[1], [1, 2]],
    NAN,
    -1,
    0,
    1e9,
    INF,
    object(),
    {},
    True,
    np.zeros((2, 2)),
    (NAN,) * 3,
    list(range(7)),
)


def _constructors(env: Env) -> dict[Any, tuple[tuple[Any, ...], Callable[..., object]]]:
    """Each class of the API with valid positional arguments."""
    return {
        **_declared_constructors(env),
        PoseTask: ((TIP,), PoseTask),
        PositionTask: ((TIP,), PositionTask),
        OrientationTask: ((TIP,), OrientationTask),
        ContactForceTask: ((TIP,), ContactForceTask),
        JointTask: ((["joint1"],), JointTask),
        PostureTask: ((), PostureTask),
        PlaneTask: ((TIP, P, N), PlaneTask),
        PlaneAlignmentTask: ((_plane(env),), PlaneAlignmentTask),
        PointOnLineTask: ((TIP, P, N), PointOnLineTask),
        LineVelocityTask: ((TIP, P, N, 0.04), LineVelocityTask),
        CoincidentPointTask: ((TIP,), CoincidentPointTask),
        CylinderRimTask: ((TIP, P, N, 0.05), CylinderRimTask),
        JointLimits: ((), JointLimits),
        TorqueLimits: ((), TorqueLimits),
        ObstacleAvoidance: ((env.world,), ObstacleAvoidance),
        SelfCollisionAvoidance: ((env.world,), SelfCollisionAvoidance),
        SingularityAvoidance: ((), SingularityAvoidance),
        wbcf.HQPSolver: ((), wbcf.HQPSolver),
        wbcf.NullspaceSolver: ((), wbcf.NullspaceSolver),
        **_declared_constructors(env),
    }


def _declared_constructors(env: Env) -> dict[Any, tuple[tuple[Any, ...], Callable[..., object]]]:
    """The other classes of the task-graph entry types, with arguments from their
    declarations (a new task type is covered without a line here)."""
    out: dict[Any, tuple[tuple[Any, ...], Callable[..., object]]] = {}
    for kind in ("task", "constraint"):
        for name in REGISTRY.names(kind):
            entry = REGISTRY.get(kind, name)
            if entry is None or isinstance(entry.target, str):
                continue
            args = _valid_arguments(entry, env)
            if args is not None:  # the required arguments, in the constructor's order
                out[entry.target] = (tuple(args.values()), entry.target)
    return out


def _declared_classes() -> list[type]:
    return [
        e.target
        for kind in ("task", "constraint")
        for name in REGISTRY.names(kind)
        if isinstance((e := REGISTRY.get(kind, name)), EntryType) and isinstance(e.target, type)
    ]


#: The classes the garbage test calls: those listed with their arguments, and every class of
#: a task-graph entry type (its arguments from its declaration).
CONSTRUCTED = list(
    dict.fromkeys(
        [
            PoseTask,
            PositionTask,
            OrientationTask,
            ContactForceTask,
            JointTask,
            PostureTask,
            PlaneTask,
            PlaneAlignmentTask,
            PointOnLineTask,
            LineVelocityTask,
            CoincidentPointTask,
            CylinderRimTask,
            JointLimits,
            TorqueLimits,
            ObstacleAvoidance,
            SelfCollisionAvoidance,
            SingularityAvoidance,
            wbcf.HQPSolver,
            wbcf.NullspaceSolver,
            *_declared_classes(),
        ]
    )
)


@pytest.mark.parametrize("cls", CONSTRUCTED, ids=[c.__name__ for c in CONSTRUCTED])
def test_garbage_in_any_argument_raises_a_wbcf_error_or_builds(env: Env, cls: type) -> None:
    """Every argument of every constructor, given each value of GARBAGE in turn: the call
    builds (and binds to the robot), or raises a WbcfError, never another exception."""
    args, build = _constructors(env)[cls]
    bare = []
    for i, param in enumerate(p for p in inspect.signature(cls).parameters.values()):
        for value in GARBAGE:
            positional, keywords = list(args), {}
            if i < len(positional):
                positional[i] = value
            else:
                keywords[param.name] = value
            try:
                made = build(*positional, **keywords)
                if hasattr(made, "bind"):
                    made.bind(env.robot)
            except WbcfError:
                pass
            except Exception as exc:
                bare.append(f"{param.name}={value!r}: {type(exc).__name__}: {exc}")
    assert not bare, bare


SETTERS: list[tuple[str, Callable[[Env], Any], str]] = [
    ("PoseTask", lambda e: PoseTask(TIP), "set_target"),
    ("PoseTask", lambda e: PoseTask(TIP), "set_target_position"),
    ("PoseTask", lambda e: PoseTask(TIP), "set_target_motion"),
    ("OrientationTask", lambda e: OrientationTask(TIP), "set_target_rotation"),
    ("JointTask", lambda e: JointTask(["joint1", "joint2", "joint3"]), "set_target"),
    ("JointTask", lambda e: JointTask(["joint1", "joint2", "joint3"]), "set_target_velocity"),
    ("ContactForceTask", lambda e: ContactForceTask(TIP), "set_force"),
    ("PlaneTask", _plane, "set_target"),
    ("PlaneTask", lambda e: PlaneTask(TIP, P, N, mode="on"), "set_target"),
    ("PointOnLineTask", lambda e: PointOnLineTask(TIP, P, N), "set_line"),
    ("LineVelocityTask", lambda e: LineVelocityTask(TIP, P, N, 0.04), "set_speed"),
    ("CoincidentPointTask", lambda e: CoincidentPointTask(TIP), "set_target"),
    ("CylinderRimTask", lambda e: CylinderRimTask(TIP, P, N, 0.05), "set_cylinder"),
    ("CylinderRimTask", lambda e: CylinderRimTask(TIP, P, N, 0.05), "set_rim_angle"),
    ("VisualServoTask", lambda e: VisualServoTask(e.tracker()), "set_target"),
    ("VisualServoTask", lambda e: VisualServoTask(e.tracker()), "set_measurement"),
    ("Robot", lambda e: wbcf.Robot("tx90"), "update"),
]


@pytest.mark.parametrize(
    ("subject", "make", "setter"), SETTERS, ids=[f"{s}.{m}" for s, _, m in SETTERS]
)
def test_garbage_in_a_setter_raises_a_wbcf_error_and_keeps_the_value(
    env: Env, subject: str, make: Callable[[Env], Any], setter: str
) -> None:
    """Each setter, given GARBAGE in each of its arguments (the others valid ones taken from
    a call that works), raises a WbcfError and leaves the object's state as it was, or
    accepts a value that is valid (None where None is documented)."""
    obj = make(env)
    valid = {
        "set_target": None,
        "set_target_position": ([0.5, 0.0, 0.4],),
        "set_target_motion": (np.zeros(6), np.zeros(6)),
        "set_target_rotation": (np.eye(3),),
        "set_target_velocity": (np.zeros(3),),
        "set_force": (5.0,),
        "set_line": (P, N),
        "set_speed": (0.04,),
        "set_cylinder": (P, N, 0.05),
        "set_rim_angle": (0.3,),
        "set_measurement": (None, 0.1),
        "update": (np.zeros(6), np.zeros(6)),
    }[setter]
    if valid is None:
        valid = {
            "PoseTask": (pin.SE3.Identity(),),
            "JointTask": ([0.1, 0.2, 0.3],),
            "PlaneTask": ([0.5, 0.1, 0.4],),
            "CoincidentPointTask": ([0.5, 0.1, 0.4],),
            "VisualServoTask": (np.zeros(6),),
        }[subject]
    method = getattr(obj, setter)
    if subject == "PlaneTask" and obj.mode == "to":
        with pytest.raises(ConfigurationError, match="mode 'on'"):
            method(*valid)
        return
    method(*valid)  # the valid call works
    bare, accepted = [], []
    for k in range(len(valid)):
        for value in GARBAGE:
            arguments = list(valid)
            arguments[k] = value
            before = {key: _copy(v) for key, v in vars(obj).items()}
            try:
                method(*arguments)
            except WbcfError:
                changed = [key for key, v in vars(obj).items() if not _same(before[key], v)]
                assert not changed, f"{setter}{tuple(arguments)!r} failed but changed {changed}"
                continue
            except Exception as exc:
                bare.append(f"{k}={value!r}: {type(exc).__name__}: {exc}")
                continue
            accepted.append((k, value))
    assert not bare, bare
    # None may clear an optional value; a rim angle, a scalar force, a time and a radius may
    # be finite numbers; nothing else of GARBAGE is a valid argument of these setters
    numbers = {("set_rim_angle", 0), ("set_force", 0), ("set_measurement", 1), ("set_cylinder", 2)}
    for k, value in accepted:
        assert value is None or (
            (setter, k) in numbers
            and isinstance(value, int | float)
            and not isinstance(value, bool)
            and math.isfinite(value)
        ), f"{setter} accepted argument {k} = {value!r}"


def _copy(value: Any) -> Any:
    if isinstance(value, np.ndarray | pin.SE3):
        return value.copy()
    return value


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=True)
        )
    if isinstance(a, pin.SE3) and isinstance(b, pin.SE3):
        return bool(np.array_equal(a.homogeneous, b.homogeneous))
    return a is b or a == b
