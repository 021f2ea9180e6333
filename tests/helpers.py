"""Shared helpers of the tests: random states within limits, tolerances, task terms."""

from __future__ import annotations

import json
import math
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

import wbcf
from wbcf.stack import LevelTerms
from wbcf.tasks.task import TaskTerms

Array = npt.NDArray[np.float64]


def random_state(
    robot: wbcf.Robot, rng: np.random.Generator, shrink: float = 0.8
) -> tuple[Array, Array]:
    """A configuration inside the joint ranges (shrunk toward the middle) and a velocity."""
    lo, hi = robot.limits.q_min, robot.limits.q_max
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * shrink
    q = rng.uniform(mid - half, mid + half)
    v = rng.normal(scale=0.5, size=robot.nv)
    return q, v


def task_terms(name: str, J: npt.NDArray[Any], r: npt.NDArray[Any], **extra: Any) -> TaskTerms:
    """A task's terms for one tick, rows J and reference r: no drift and weights 1 (in J's
    dtype) unless ``extra`` gives them (drift, weight, force_selection, force_ref)."""
    m = J.shape[0]
    return TaskTerms(
        name=name,
        J=J,
        drift=extra.get("drift", np.zeros(m, dtype=J.dtype)),
        acc_ref=r,
        error=np.zeros(m),
        velocity=np.zeros(m),
        weight=extra.get("weight", np.ones(m, dtype=J.dtype)),
        force_selection=extra.get("force_selection"),
        force_ref=extra.get("force_ref"),
    )


class TermsStack:
    """A stack whose evaluation returns given terms, to hand a solver levels as they are:
    each level a LevelTerms, or a sequence of task terms (without constraints)."""

    def __init__(self, *levels: LevelTerms[Any] | Sequence[TaskTerms]) -> None:
        self.levels = [
            lt if isinstance(lt, LevelTerms) else LevelTerms(tuple(lt), ()) for lt in levels
        ]

    def evaluate(self, robot: wbcf.Robot, dt: float, form: object) -> list[LevelTerms[Any]]:
        return self.levels


def relative_error(a: Array, b: Array) -> float:
    """‖a − b‖ / max(1, ‖b‖)."""
    return float(np.linalg.norm(a - b) / max(1.0, float(np.linalg.norm(b))))


def regulation_scene() -> tuple[Any, pin.SE3, Array, Array]:
    """§5.6.2's regulation: the vision scene (rig 1.4 m from the goal), the goal pose of the
    marker W_bd, the start (356 mm and 0.32 rad away) and goal joint positions."""
    from wbcf.vision.scenario import (
        MARKER_PLACEMENT,
        REGULATION_TARGET,
        VisionScene,
        inverse_kinematics,
        pose_from_euler,
        rig_facing,
    )

    goal = pose_from_euler(REGULATION_TARGET) * MARKER_PLACEMENT
    scene = VisionScene.create(rig_facing(goal, distance=1.4, lift=0.3))
    q_goal = inverse_kinematics(scene.robot, scene.marker, goal)
    start = pose_from_euler(REGULATION_TARGET + REGULATION_START_OFFSET) * MARKER_PLACEMENT
    q0 = inverse_kinematics(scene.robot, scene.marker, start, seed=q_goal)
    return scene, goal, q0, q_goal


#: §5.6.2's start, offset from W_bd [m, rad] (356 mm and 0.32 rad from the goal).
REGULATION_START_OFFSET = np.array([0.25, 0.2, 0.15, -0.3, 0.2, -0.4])


def six_dvs_controller(scene: Any, goal: pin.SE3) -> Any:
    """The 6DVS controller of the regulation tests (adaptive torque law, kp = 1.5 /s), its
    target the goal pose."""
    from wbcf.vision import (
        AdaptiveTorqueLaw,
        FeatureTracker,
        SlidingGains,
        VisualServoController,
        make_scheme,
    )
    from wbcf.vision.scenario import VIRTUAL

    scheme = make_scheme("6dvs", scene.rig, scene.marker, virtual=VIRTUAL)
    tracker = FeatureTracker(
        scheme, scene.marker, R_base_to_left=scene.transform_left_to_world.rotation.T
    )
    controller = VisualServoController(
        scene.robot,
        tracker,
        SlidingGains(kp=1.5, k1=0.5, k2=0.05, kappa=2.0, mu=10.0),
        AdaptiveTorqueLaw(scene.robot),
    )
    controller.set_target_pose(scene.pose_in_left(goal))
    return controller


#: (run, simulated time [s], the closed loop's wall time [s]) of each application run the
#: regression tests made, printed with the real-time factors at the end of the session
#: (conftest.py).
RUN_SPEEDS: list[tuple[str, float, float]] = []


def record_speed(label: str, result: Any) -> None:
    """Note a run's simulated and wall time (a :class:`wbcf.graph.runner.RunResult`)."""
    RUN_SPEEDS.append((label, float(result.duration), float(result.timing["simulate_s"])))


def off_reference(
    measured: dict[str, Any], reference: dict[str, float], tolerance: dict[str, float]
) -> dict[str, tuple[Any, float]]:
    """The stored reference metrics (tests/reference/*.json) a run moved beyond their
    tolerances, as {metric: (measured, reference)}."""
    return {
        key: (measured[key], value)
        for key, value in reference.items()
        if not math.isclose(measured[key], value, rel_tol=0.0, abs_tol=tolerance[key])
    }


def stored_reference(name: str) -> tuple[dict[str, Any], list[tuple[str, str, int]]]:
    """A file of reference metrics, tests/reference/<name>.json (written by its update_*.py:
    {"tolerance": {app: {metric: abs}}, "runs": {app: {solver: {seed: metrics}}}}), and its
    runs as (app, solver, seed)."""
    reference = json.loads((Path(__file__).parent / "reference" / f"{name}.json").read_text())
    runs = [
        (app, solver, int(seed))
        for app, by_solver in reference["runs"].items()
        for solver, by_seed in by_solver.items()
        for seed in by_seed
    ]
    return reference, runs


def ctrl_c_as_at_a_terminal() -> None:
    """``preexec_fn`` of a child a test sends SIGINT to: Ctrl-C's default disposition, as a
    shell at a terminal gives it. A test runner started in the background by a shell without
    job control (``cmd &`` in a script, as CI tools do) inherits SIGINT ignored, and a Python
    started with it ignored installs no KeyboardInterrupt handler: the test's Ctrl-C would
    be lost (fresh-ci failed both Ctrl-C tests so)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def video_frames(path: Path) -> npt.NDArray[np.uint8]:
    """Every frame of a video file, decoded (imageio's ffmpeg reader)."""
    import imageio.v2 as imageio

    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        return np.asarray([np.asarray(frame) for frame in reader])
    finally:
        reader.close()
