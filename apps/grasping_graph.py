"""Rim grasping as a task graph (apps/rim_grasping.yaml): the builders of its entry types
(declared in apps/grasping_types.py) on the geometry of apps/grasping.py.

**What the graph knows.** The cup is perceived, as a cell's camera would report it: its rim
circle is the scene's site ``cup_top`` (centre, axis, radius) where the compiled cell has it
before anything moves (:func:`perceived`); nothing in the file says where the cup is or how
large. The grasp (:func:`grasp_of`) is chosen once per run, when the first rim entry is built
(the run's first phase): the §8.6.1 pose closest to the tool's pose then
(:func:`~wbcf.apps.grasping.rim_grasp`); every later rim entry of the run uses that grasp, so
the approach, the descent and the lift agree on one rim angle.

**Entries.** ``rim_pose``: a PoseTask to the grasp pose moved ``offset`` along the cup's axis
(the pre-grasp above the rim, the lifted pose); ``rim_grasp``: a CylinderRimTask at the
grasp's rim angle (the four constraints of §8.6.1); ``cup_table``: the cell per seed;
``rim_grasp`` metrics: :class:`RimGraspMetrics`, on MuJoCo's ground truth.
"""

from __future__ import annotations

import inspect
import math
import weakref
from typing import TYPE_CHECKING, Any

import mujoco
import pinocchio as pin

from wbcf.apps import grasping
from wbcf.apps.grasping import Cylinder, GraspRecord, RimGrasp
from wbcf.description import Description
from wbcf.errors import ConfigurationError
from wbcf.graph.model import Context, Metrics
from wbcf.robot import Robot
from wbcf.tasks import CylinderRimTask, PoseTask, Task
from wbcf.tasks.task import FrameOptions, RimOptions

if TYPE_CHECKING:
    from typing_extensions import Unpack

_PERCEIVED: weakref.WeakKeyDictionary[Description, dict[str, Cylinder]] = (
    weakref.WeakKeyDictionary()
)
_GRASPS: weakref.WeakKeyDictionary[Robot, dict[tuple[str, str], RimGrasp]] = (
    weakref.WeakKeyDictionary()
)


# ------------------------------------------------------------------------------- the scene
def cup_table_scene(**ranges: Any) -> Any:
    """The ``cup_table`` scene type: a seed → the cell's MJCF, the cup drawn within
    ``ranges`` (each ``[low, high]``, see :data:`~wbcf.apps.grasping.CUP_RANGES`)."""
    bounds = {name: tuple(float(v) for v in value) for name, value in ranges.items()}

    def build(seed: int) -> str:
        return grasping.cup_scene(seed, bounds)  # type: ignore[arg-type]

    return build


# ------------------------------------------------------------------------------- perception
def perceived(description: Description, site: str = "cup_top") -> Cylinder:
    """The cup's rim cylinder as the cell perceives it: the scene's ``site`` (a flat cylinder:
    centre, axis, radius) in the compiled cell before anything moves, once per description.

    Raises:
        ConfigurationError: the scene has no such site.
    """
    seen = _PERCEIVED.setdefault(description, {})
    if site not in seen:
        model = description.compile_plant()
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if site_id < 0:
            names = sorted(model.site(i).name for i in range(model.nsite))
            raise ConfigurationError(
                f"the scene has no site {site!r} (a cup's rim); sites: {names}"
            )
        xmat = data.site_xmat[site_id].reshape(3, 3)
        seen[site] = Cylinder(
            data.site_xpos[site_id].copy(), xmat[:, 2].copy(), float(model.site_size[site_id, 0])
        )
    return seen[site]


def grasp_of(ctx: Context, frame: str, site: str = "cup_top") -> tuple[Cylinder, RimGrasp]:
    """The perceived cup and the run's grasp of it: chosen the first time a rim entry is built
    in the run (closest to ``frame``'s pose when that phase started), the same afterwards."""
    cylinder = perceived(ctx.robot.description, site)
    chosen = _GRASPS.setdefault(ctx.robot, {})
    if (frame, site) not in chosen:
        chosen[(frame, site)] = grasping.rim_grasp(cylinder, ctx.pose(frame))
    return cylinder, chosen[(frame, site)]


# ------------------------------------------------------------------------------- tasks
def _options(kind: type[Task]) -> tuple[str, ...]:
    """The keys of a task type's options TypedDict (kp, kd, speed limits, weight, name)."""
    keys: list[str] = []
    for klass in reversed(kind.options.__mro__):
        keys += [k for k in getattr(klass, "__annotations__", {}) if k not in keys]
    return tuple(keys)


def _check(task: str, kind: type[Task], **numbers: Any) -> None:
    """A rim task's numbers checked against its declaration (as a file's are) before the
    phase's context is read: Python refuses what a file refuses, and an option its task type
    (``kind``) does not take as the task would."""
    from wbcf.apps.grasping_types import ENTRIES

    entry = next(e for e in ENTRIES if e.kind == "task" and e.name == task)
    own = [p.name for p in entry.params if p.name not in _options(kind)]
    for name, value in numbers.items():
        if name not in own and name not in _options(kind):
            raise TypeError(
                f"{task}() got an unexpected keyword argument {name!r}; it takes "
                f"{sorted(own + list(_options(kind)))}"
            )
        if name != "name":
            entry.param(name).check_optional(task, value)


def _takes_options_of(kind: type[Task]) -> Any:
    """A rim builder's signature (its own parameters, then ``**options``) written out with its
    task type's options and their defaults, as ``help`` and ``inspect`` show the task's."""

    def decorate(build: Any) -> Any:
        signature = inspect.signature(build)
        own = [p for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
        task = inspect.signature(kind).parameters
        options = [task[name] for name in _options(kind)]
        build.__signature__ = signature.replace(parameters=own + options)
        return build

    return decorate


@_takes_options_of(PoseTask)
def rim_pose(
    ctx: Context,
    frame: str = "tool/tcp",
    site: str = "cup_top",
    offset: float = 0.0,
    **options: Unpack[FrameOptions],
) -> PoseTask:
    """The ``rim_pose`` task: the run's grasp pose moved ``offset`` [m] along the cup's axis;
    ``options`` (:class:`~wbcf.tasks.task.FrameOptions`: kp, kd, max_linear_speed,
    max_angular_speed, weight, name) go to the :class:`~wbcf.tasks.PoseTask`."""
    _check("rim_pose", PoseTask, offset=offset, **options)
    cylinder, grasp = grasp_of(ctx, frame, site)
    target = pin.SE3(grasp.pose.rotation, grasp.pose.translation + float(offset) * cylinder.axis)
    return PoseTask(frame, target, **options)


@_takes_options_of(CylinderRimTask)
def rim_grasp(
    ctx: Context,
    frame: str = "tool/tcp",
    site: str = "cup_top",
    **options: Unpack[RimOptions],
) -> CylinderRimTask:
    """The ``rim_grasp`` task: §8.6.1's rim constraints on the perceived cup at the run's
    grasp angle; ``options`` (:class:`~wbcf.tasks.task.RimOptions`: kp, kd, max_speed,
    max_angular_speed, weight, name) go to the :class:`~wbcf.tasks.CylinderRimTask`."""
    _check("rim_grasp", CylinderRimTask, **options)
    cylinder, grasp = grasp_of(ctx, frame, site)
    return CylinderRimTask(
        frame, cylinder.center, cylinder.axis, cylinder.radius, rim_angle=grasp.angle, **options
    )


# ------------------------------------------------------------------------------- metrics
class RimGraspMetrics(Metrics):
    """Scores a rim grasp on MuJoCo's ground truth (:func:`~wbcf.apps.grasping.grasp_metrics`
    on the TCP site, the cup body and the jaws' opening every tick).

    The target is computed here, independently of the tasks: from the cup's site and the TCP
    at the first tick, the §8.6.1 pose closest to the TCP. It passes when the run succeeded,
    the TCP at the end of ``descend_phase`` and of ``close_phase`` is within ``max_grasp_error``
    [m] and ``max_grasp_angle`` [rad] of the target (and of each constraint), the cup rose by
    ``lift`` ± ``lift_tolerance`` [m] from the end of the close to the end of the hold, the
    hold lasted ``hold`` [s] and the cup slipped less than ``max_slip`` [m] in the jaws over it.
    """

    def __init__(
        self,
        lift: float,
        hold: float,
        frame: str = "tool/tcp",
        body: str = "cup",
        site: str = "cup_top",
        descend_phase: str = "descend",
        close_phase: str = "close",
        hold_phase: str = "hold",
        max_grasp_error: float = 1e-3,
        max_grasp_angle: float = math.radians(1.0),
        lift_tolerance: float = 5e-3,
        max_slip: float = 2e-3,
    ) -> None:
        self.frame, self.body, self.site = frame, body, site
        self.phases = {"descend": descend_phase, "close": close_phase, "hold": hold_phase}
        self.lift, self.hold = float(lift), float(hold)
        self.max_grasp_error, self.max_grasp_angle = float(max_grasp_error), float(max_grasp_angle)
        self.lift_tolerance, self.max_slip = float(lift_tolerance), float(max_slip)
        self.rec = GraspRecord()
        self.cylinder: Cylinder | None = None
        self._names = {v: k for k, v in self.phases.items()}
        self._ids: tuple[Any, int, int] | None = None  # (the plant's model, site id, body id)

    def record(self, ctx: Context, plant: Any) -> None:
        plant.forward()  # a no-op in the loop (it forwards first); right for a caller outside it
        d = plant.data
        if self.cylinder is None:
            try:
                self.cylinder = grasping.cylinder_of(plant.model, d)
            except ConfigurationError:
                return
        if self._ids is None or self._ids[0] is not plant.model:  # by name once (its error)
            self._ids = (plant.model, d.site(self.frame).id, d.body(self.body).id)
        _, site, body = self._ids
        rec = self.rec
        rec.t.append(float(d.time))
        rec.phase.append(self._names.get(ctx.phase, ctx.phase))
        rec.tcp.append(pin.SE3(d.site_xmat[site].reshape(3, 3).copy(), d.site_xpos[site].copy()))
        rec.cup.append(pin.SE3(d.xmat[body].reshape(3, 3).copy(), d.xpos[body].copy()))
        rec.width.append(plant.gripper_width() if plant.has_gripper else math.nan)

    def score(self, result: Any) -> dict[str, Any]:
        rec, cylinder = self.rec, self.cylinder
        seen = set(rec.phase)
        missing = [self.phases[k] for k in ("descend", "close", "hold") if k not in seen]
        if cylinder is None or missing or not rec.tcp:
            why = "no cup site" if cylinder is None else f"phases never run: {missing}"
            return {"passed": False, "reason": why}
        rec.outcomes = {name: "completed" for name in ("descend", "close", "hold")}
        rec.durations = {}
        for visit in result.visits:
            key = self._names.get(visit.name, visit.name)
            rec.durations[key] = rec.durations.get(key, 0.0) + visit.end - visit.start
        grasp = grasping.rim_grasp(cylinder, rec.tcp[0])
        out = grasping.grasp_metrics(rec, cylinder, grasp, grasping.GraspSettings())
        out["durations_s"] = {
            self.phases.get(k, k): v for k, v in out["durations_s"].items()
        }  # the file's names
        del out["outcomes"]
        error_mm, angle_deg = 1e3 * self.max_grasp_error, math.degrees(self.max_grasp_angle)
        lengths = ("line_plane", "radius", "height", "position")
        out["passed"] = bool(
            result.outcome == "success"
            and all(out[f"grasp_{k}_mm"] < error_mm for k in lengths)
            and out["grasp_parallel_deg"] < angle_deg
            and out["grasp_rotation_deg"] < angle_deg
            and abs(out["grasp_rim_angle_deg"]) < angle_deg
            and out["closed_position_mm"] < error_mm
            and out["closed_rotation_deg"] < angle_deg
            and abs(out["height_gain_mm"] - 1e3 * self.lift) < 1e3 * self.lift_tolerance
            and out["durations_s"][self.phases["hold"]] >= self.hold - 1e-6
            and out["slip_mm"] < 1e3 * self.max_slip
        )
        return out


__all__ = [
    "RimGraspMetrics",
    "cup_table_scene",
    "grasp_of",
    "perceived",
    "rim_grasp",
    "rim_pose",
]
