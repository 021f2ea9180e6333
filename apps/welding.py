"""Seam and point welding (dissertation §8.6.2): the cells, the torch tasks, the metrics.

The torch (models/tools/torch.xml) has its tool-centre point "tool/tip" at the wire's tip, 15 mm
past the contact tip, z along the wire. Each run's seed places the workpiece:

* ``weld_plate`` (apps/seam_welding.yaml): a plate on a post, inclined up to ``max_incline``
  about a random horizontal axis, carrying a straight seam of ``length`` in [0.2, 0.4] m whose
  centre and heading are drawn per seed. Sites ``seam_start`` and ``seam_end`` mark its ends,
  x along the seam (the sense of travel), z out of the plate.
* ``weld_block`` (apps/point_welding.yaml): a block on the table, at a seeded position and yaw,
  with ``points`` weld points drawn on its top face (sites ``weld_0`` …, z out of the face).

**What the graph knows.** The workpiece's placement is the cell's *fixture pose*: a welding cell
clamps the part in a fixture whose pose is calibrated, and the program's seams and points are
given in it (touch sensing then corrects millimetres of part tolerance, which this plant does
not have). So the torch tasks here (``seam_line``, ``seam_travel``, ``torch_angles``,
``weld_point``) read the sites of the run's scene when their phase starts, as a cell reads its
fixture table; nothing in the file states where the seam is. The metrics score against the
plant's ground truth instead: the tip's MuJoCo site position and axis every tick, and the sites
of the compiled MuJoCo model.

**Torch angles.** For a seam direction u, plate normal n (out of the plate) and b = n × u, the
torch axis d (tool z, towards the work) with travel angle a (push > 0: the wire points along the
travel) and work angle w (between the torch and the plate, across the seam; 90° upright) is

.. math::

    d = -\\cos a \\cos \\ell \\, n + \\sin a \\, u + \\cos a \\sin \\ell \\, b,
    \\qquad \\ell = 90° - w,

so that :math:`a = \\arcsin(d \\cdot u)` and w is the angle of d's projection on the plane ⊥ u
from the plate. ``torch_angles`` is an orientation task toward the band's centre (it fixes the
roll about the torch axis too, at the roll the tool has when the phase starts), one level below
the seam's line and travel. It is not an inequality band: on the 6-joint TX90 the line (2 rows),
the travel (1) and the angles (3) take every joint, so a band would only hand its slack to the
posture. What keeps the line from being traded for the angles is the strict priority of the
levels; the metrics check that the angles stayed in the band (± ``angle_band``).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf import checks
from wbcf.apps.cell import FLOOR_ASSETS, ROOM, placed_by_seed
from wbcf.description import Description
from wbcf.errors import ConfigurationError
from wbcf.graph.model import Context, Metrics
from wbcf.graph.schema import Ref
from wbcf.tasks import CoincidentPointTask, LineVelocityTask, OrientationTask, PointOnLineTask

Array = npt.NDArray[np.float64]

#: Contact of the workpieces with the torch's neck and nozzle (the wire does not collide).
_SOLID = 'solref="0.005 1" solimp="0.95 0.99 0.001"'


# ------------------------------------------------------------------------------- geometry
def _fmt(*values: float) -> str:
    return " ".join(f"{v:.12g}" for v in values)


def _quat(rotation: Array) -> str:
    q = pin.Quaternion(np.asarray(rotation, dtype=float))
    q.normalize()
    return _fmt(q.w, q.x, q.y, q.z)


def frame_from(x_axis: Array, z_axis: Array) -> Array:
    """The rotation whose z is ``z_axis`` and whose x is ``x_axis`` made ⊥ to it."""
    z = np.asarray(z_axis, dtype=float) / np.linalg.norm(z_axis)
    x = np.asarray(x_axis, dtype=float) - (np.asarray(x_axis) @ z) * z
    norm = np.linalg.norm(x)
    if norm < 1e-9:
        raise ConfigurationError(f"x axis {x_axis} is parallel to z axis {z_axis}")
    x /= norm
    return np.column_stack((x, np.cross(z, x), z))


def torch_axis(u: Array, n: Array, travel_angle: float, work_angle: float) -> Array:
    """The torch axis d (towards the work) for a seam direction u on a plate of normal n (see
    the module docstring) [unit vector, world]."""
    b = np.cross(n, u)
    lean = math.pi / 2 - work_angle
    a = travel_angle
    return -math.cos(a) * math.cos(lean) * n + math.sin(a) * u + math.cos(a) * math.sin(lean) * b


def torch_angles_of(d: Array, u: Array, n: Array) -> tuple[Array, Array]:
    """Travel and work angles [rad] of torch axes d (N × 3) on a seam u of a plate n."""
    d = np.atleast_2d(d)
    travel = np.arcsin(np.clip(d @ u, -1.0, 1.0))
    b = np.cross(n, u)
    work = np.arctan2(-(d @ n), d @ b)  # from the plate (towards +b) to the projection of d
    return travel, work


def _axis_angle(axis: npt.ArrayLike, angle: float) -> Array:
    return pin.exp3(np.asarray(axis, dtype=float) / np.linalg.norm(axis) * angle)


def _cell(body: str, center: Array, name: str) -> str:
    """Floor, light, table and cameras around a workpiece whose centre is ``center``."""
    cx, cy, cz = center
    table_top = 0.30
    return f"""<mujoco model="{name}">
  <!-- generated by wbcf.apps.welding -->
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
{FLOOR_ASSETS}
    <material name="steel" rgba="0.62 0.64 0.68 1" reflectance="0.2"/>
  </asset>
  <worldbody>
{ROOM}
    <geom name="table" type="box" pos="{_fmt(cx, cy, table_top / 2)}"
          size="{_fmt(0.3, 0.35, table_top / 2)}" rgba="0.62 0.45 0.30 1"/>
{body}
    <camera name="overview" pos="{_fmt(cx + 0.75, cy - 0.75, cz + 0.55)}"
            xyaxes="0.707 0.707 0 -0.38 0.38 0.85"/>
    <camera name="closeup" pos="{_fmt(cx + 0.32, cy - 0.32, cz + 0.2)}"
            xyaxes="0.707 0.707 0 -0.34 0.34 0.88"/>
  </worldbody>
</mujoco>
"""


def _uniform(rng: np.random.Generator, bounds: Any) -> float:
    low, high = (float(v) for v in np.asarray(bounds, dtype=float))
    return float(rng.uniform(low, high))


def seam_layout(
    seed: int,
    center: Array,
    spread: Array,
    length: Array,
    heading: float,
    heading_spread: float,
    max_incline: float,
) -> dict[str, Array]:
    """Where a seed puts the seam: its start, end and the plate normal (world) [m]."""
    rng = np.random.default_rng([seed, 8_6_2])
    c = placed_by_seed(rng, center, spread)
    incline = rng.uniform(0.0, max_incline)
    tilt_about = rng.uniform(0.0, 2 * math.pi)
    n = _axis_angle([math.cos(tilt_about), math.sin(tilt_about), 0.0], incline) @ [0, 0, 1.0]
    yaw = heading + rng.uniform(-heading_spread, heading_spread)
    u = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    u -= (u @ n) * n
    u /= np.linalg.norm(u)
    half = _uniform(rng, length) / 2
    return {"start": c - half * u, "end": c + half * u, "normal": n}


def weld_plate_xml(start: Array, end: Array, normal: Array, thickness: float = 0.008) -> str:
    """MJCF of a plate on a post with a straight seam from ``start`` to ``end`` on its top face
    (normal ``normal``) and the sites ``seam_start``, ``seam_end`` (x along the seam, z out)."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    u = (end - start) / np.linalg.norm(end - start)
    R = frame_from(u, normal)
    n = R[:, 2]
    mid = (start + end) / 2
    half_length = float(np.linalg.norm(end - start)) / 2
    plate = mid - n * thickness / 2
    post_top = plate[2] - 0.05
    body = f"""    <geom name="plate" type="box" pos="{_fmt(*plate)}" quat="{_quat(R)}"
          size="{_fmt(half_length + 0.05, 0.09, thickness / 2)}" material="steel" {_SOLID}/>
    <geom name="post" type="box" pos="{_fmt(mid[0], mid[1], (post_top + 0.30) / 2)}"
          size="{_fmt(0.04, 0.04, (post_top - 0.30) / 2)}" rgba="0.3 0.3 0.33 1" {_SOLID}/>
    <geom name="seam" type="capsule" fromto="{_fmt(*start)} {_fmt(*end)}" size="0.0015"
          rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>
    <site name="seam_start" pos="{_fmt(*start)}" quat="{_quat(R)}" size="0.003" group="4"/>
    <site name="seam_end" pos="{_fmt(*end)}" quat="{_quat(R)}" size="0.003" group="4"/>"""
    return _cell(body, mid, "weld_plate")


def weld_block_layout(
    seed: int,
    center: Array,
    spread: Array,
    yaw_spread: float,
    size: Array,
    points: int,
    min_spacing: float,
    margin: float,
) -> dict[str, Any]:
    """Where a seed puts the block (centre of its top face, yaw) and its weld points."""
    rng = np.random.default_rng([seed, 8_6_2_1])
    c = placed_by_seed(rng, center, spread)
    yaw = rng.uniform(-yaw_spread, yaw_spread)
    R = _axis_angle([0, 0, 1.0], yaw)
    half = np.asarray(size, dtype=float)[:2] / 2 - margin
    chosen: list[Array] = []
    for _ in range(10_000):
        p = rng.uniform(-1, 1, 2) * half
        if all(np.linalg.norm(p - q) >= min_spacing for q in chosen):
            chosen.append(p)
            if len(chosen) == points:
                break
    else:
        raise ConfigurationError(
            f"cannot place {points} weld points {min_spacing} m apart on a "
            f"{size[0]} × {size[1]} m face"
        )
    chosen.sort(key=lambda p: (p[0], p[1]))  # a short tour: row by row
    world = [c + R[:, :2] @ p for p in chosen]
    return {"top": c, "rotation": R, "points": np.array(world)}


def weld_block_xml(top: Array, rotation: Array, size: Array, points: Array) -> str:
    """MJCF of a block whose top face is centred at ``top`` with weld points (sites
    ``weld_0`` …, a small visual marker each, z out of the face)."""
    R = np.asarray(rotation, dtype=float)
    sx, sy, sz = (float(v) for v in np.asarray(size, dtype=float))
    center = np.asarray(top, dtype=float) - R[:, 2] * sz / 2
    lines = [
        f'    <geom name="block" type="box" pos="{_fmt(*center)}" quat="{_quat(R)}" '
        f'size="{_fmt(sx / 2, sy / 2, sz / 2)}" material="steel" {_SOLID}/>'
    ]
    post_top = center[2] - sz / 2
    lines.append(
        f'    <geom name="post" type="box" pos="{_fmt(center[0], center[1], (post_top + 0.3) / 2)}"'
        f' size="{_fmt(0.05, 0.05, (post_top - 0.3) / 2)}" rgba="0.3 0.3 0.33 1" {_SOLID}/>'
    )
    for k, p in enumerate(np.asarray(points, dtype=float)):
        lines.append(
            f'    <geom name="weld_mark_{k}" type="cylinder" pos="{_fmt(*p)}" quat="{_quat(R)}" '
            f'size="0.004 0.0003" rgba="0.9 0.2 0.1 1" contype="0" conaffinity="0"/>'
        )
        lines.append(
            f'    <site name="weld_{k}" pos="{_fmt(*p)}" quat="{_quat(R)}" size="0.002" group="4"/>'
        )
    return _cell("\n".join(lines), np.asarray(top, dtype=float), "weld_block")


# ------------------------------------------------------------------------------- scenes
def weld_plate_scene(**params: Any) -> Any:
    """The ``weld_plate`` scene type: a seed → the plate's MJCF."""

    def build(seed: int) -> str:
        layout = seam_layout(seed, **params)
        return weld_plate_xml(layout["start"], layout["end"], layout["normal"])

    return build


def weld_block_scene(size: Any, **params: Any) -> Any:
    """The ``weld_block`` scene type: a seed → the block's MJCF."""

    def build(seed: int) -> str:
        layout = weld_block_layout(seed, size=size, **params)
        return weld_block_xml(layout["top"], layout["rotation"], size, layout["points"])

    return build


# ------------------------------------------------------------------------------- fixtures
_FIXTURES: weakref.WeakKeyDictionary[Description, dict[str, pin.SE3]] = weakref.WeakKeyDictionary()


def fixture_sites(description: Description) -> dict[str, pin.SE3]:
    """The world placements of the scene's sites (not the robot's or tool's): the cell's
    fixture table, compiled once per description."""
    if description not in _FIXTURES:
        model = description.compile_plant()
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        robot_sites = {
            description.robot_model.site(i).name for i in range(description.robot_model.nsite)
        }
        _FIXTURES[description] = {
            model.site(i).name: pin.SE3(
                data.site_xmat[i].reshape(3, 3).copy(), data.site_xpos[i].copy()
            )
            for i in range(model.nsite)
            if model.site(i).name not in robot_sites
        }
    return _FIXTURES[description]


def fixture(ctx: Context, site: str) -> pin.SE3:
    """A site of the run's scene as the cell's fixture knows it."""
    sites = fixture_sites(ctx.robot.description)
    if site not in sites:
        raise ConfigurationError(
            f"site {site!r} is not in the scene; its sites are: {sorted(sites)}"
        )
    return sites[site]


def _seam(ctx: Context, seam: str) -> tuple[Array, Array, float]:
    start = fixture(ctx, f"{seam}_start").translation
    end = fixture(ctx, f"{seam}_end").translation
    length = float(np.linalg.norm(end - start))
    return start, (end - start) / length, length


def _value(value: Any, ctx: Context) -> Any:
    from wbcf.graph.types import resolve

    return resolve(value, ctx)


def _resolving(build: Any) -> Any:
    """A task builder whose ``${name}`` parameters are resolved when its phase starts."""

    def resolved(ctx: Context, **params: Any) -> Any:
        return build(
            ctx, **{k: _value(v, ctx) if isinstance(v, Ref) else v for k, v in params.items()}
        )

    return resolved


# ------------------------------------------------------------------------------- tasks
def _seam_line(
    ctx: Context,
    frame: str,
    seam: str,
    kp: float,
    kd: float | None,
    max_speed: float | None,
    weight: float,
    name: str | None = None,
) -> PointOnLineTask:
    start, u, _ = _seam(ctx, seam)
    return PointOnLineTask(
        frame, start, u, kp=kp, kd=kd, max_speed=max_speed, weight=weight, name=name
    )


def _seam_travel(
    ctx: Context,
    frame: str,
    seam: str,
    speed: Any,
    kd: float,
    kp: float | None,
    weight: float,
    name: str | None = None,
) -> LineVelocityTask:
    start, u, length = _seam(ctx, seam)
    return LineVelocityTask(
        frame,
        start,
        u,
        float(speed),
        length=length,
        kd=kd,
        kp=kp,
        weight=weight,
        name=name,
    )


def _torch_angles(
    ctx: Context,
    frame: str,
    site: str,
    travel_angle: Any,
    work_angle: Any,
    jog: Any,
    kp: float,
    kd: float | None,
    max_angular_speed: float | None,
    weight: float,
    name: str | None = None,
) -> OrientationTask:
    placement = fixture(ctx, site)
    return torch_orientation(
        frame,
        placement.rotation[:, 0],
        placement.rotation[:, 2],
        ctx.pose(frame).rotation[:, 0],
        travel_angle,
        work_angle,
        jog,
        kp=kp,
        kd=kd,
        max_angular_speed=max_angular_speed,
        weight=weight,
        name=name,
    )


#: The range of the torch's travel, work and jog angles (as the task-graph entry declares).
TORCH_ANGLE = checks.Range(-math.pi, math.pi, "rad")


def torch_orientation(
    frame: str,
    u: npt.ArrayLike,
    n: npt.ArrayLike,
    x_axis: npt.ArrayLike,
    travel_angle: float,
    work_angle: float,
    jog: float = 0.0,
    **options: Any,
) -> OrientationTask:
    """The orientation task of a torch on a weld feature: seam direction ``u`` on a surface of
    normal ``n`` [unit vectors, world], the travel and work angles (and an operator's ``jog``
    about u) [rad], the roll about the torch axis taken from ``x_axis`` (the tool's at phase
    start); ``options`` go to :class:`~wbcf.tasks.OrientationTask`."""
    travel = checks.number("travel_angle", travel_angle, TORCH_ANGLE)
    work = checks.number("work_angle", work_angle, TORCH_ANGLE)
    jog_angle = checks.number("jog", jog, TORCH_ANGLE)
    u_ = checks.unit_vector("u", u)
    d = torch_axis(u_, checks.unit_vector("n", n), travel, work)
    if jog_angle:
        d = _axis_angle(u_, jog_angle) @ d  # the operator tilts the torch across the seam
    rotation = frame_from(checks.finite_vector("x_axis", x_axis, 3), d)
    return OrientationTask(frame, rotation, **options)


def _weld_point(
    ctx: Context,
    frame: str,
    site: str,
    standoff: Any,
    kp: float,
    kd: float | None,
    max_speed: float | None,
    weight: float,
    name: str | None = None,
) -> CoincidentPointTask:
    placement = fixture(ctx, site)
    target = placement.translation + float(standoff) * placement.rotation[:, 2]
    return CoincidentPointTask(
        frame, target, kp=kp, kd=kd, max_speed=max_speed, weight=weight, name=name
    )


# ------------------------------------------------------------------------------- metrics
def _si(value: Any, store: dict[str, Any]) -> float:
    """A metric parameter: a number, or a ``${name}`` of the file's values."""
    if isinstance(value, Ref):
        if value.name not in store:
            raise ConfigurationError(f"${{{value.name}}} is not a value; values: {sorted(store)}")
        return float(store[value.name])
    return float(value)


@dataclass(frozen=True)
class _SafetyBounds:
    """A robot's joint limits widened by ``tol``, as Python floats: the safety level's counts
    joint by joint (numpy's per-call cost is most of the time on 6 entries)."""

    limits: Any  # the JointLimits they are from
    low: list[float]  # q_min - tol
    high: list[float]  # q_max + tol
    speed: list[float]  # v_max + tol
    torque: list[float]  # tau_max + tol

    @classmethod
    def of(cls, limits: Any, tol: float) -> _SafetyBounds:
        return cls(
            limits,
            (limits.q_min - tol).tolist(),
            (limits.q_max + tol).tolist(),
            (limits.v_max + tol).tolist(),
            (limits.tau_max + tol).tolist(),
        )

    def outside(self, q: list[float]) -> bool:
        """``(q < q_min - tol).any() or (q > q_max + tol).any()``."""
        return any(x < lo or x > hi for x, lo, hi in zip(q, self.low, self.high, strict=True))

    def too_fast(self, v: list[float]) -> bool:
        """``(np.abs(v) > v_max + tol).any()``."""
        return any(abs(x) > bound for x, bound in zip(v, self.speed, strict=True))

    def too_strong(self, tau: list[float]) -> bool:
        """``(np.abs(tau) > tau_max + tol).any()``."""
        return any(abs(x) > bound for x, bound in zip(tau, self.torque, strict=True))


class _TorchRecord(Metrics):
    """The plant's ground truth every tick: the tip's MuJoCo position and axis, the phase, and
    the ticks that broke the safety level (joint position, velocity or torque limits)."""

    def __init__(self, frame: str) -> None:
        self.frame = frame
        self.t: list[float] = []
        self.phase: list[str] = []
        self.phase_t: list[float] = []
        self.tip: list[Array] = []
        self.axis: list[Array] = []
        self.violations = {"position": 0, "velocity": 0, "torque": 0}
        self.sites: dict[str, pin.SE3] = {}
        self.store: dict[str, Any] = {}
        self._site: tuple[Any, int] | None = None  # (the plant's model, the frame's site id)
        self._bounds: _SafetyBounds | None = None  # of the robot's limits (a frozen JointLimits)

    def record(self, ctx: Context, plant: Any) -> None:
        # the state at the tick's end: the loop brought MuJoCo's positions there already
        # (mj_forward, see wbcf.loop.Hook.after; then this is a no-op), a caller outside the
        # loop may not have
        plant.forward()
        data = plant.data
        if not self.sites:
            model = plant.model
            self.sites = {
                model.site(i).name: pin.SE3(
                    data.site_xmat[i].reshape(3, 3).copy(), data.site_xpos[i].copy()
                )
                for i in range(model.nsite)
            }
            self.store = ctx.store
        if self._site is None or self._site[0] is not plant.model:  # by name once (its error)
            self._site = (plant.model, data.site(self.frame).id)
        site = self._site[1]
        self.t.append(float(data.time))
        self.phase.append(ctx.phase)
        self.phase_t.append(ctx.phase_t)
        self.tip.append(data.site_xpos[site].copy())
        self.axis.append(data.site_xmat[site, 2::3].copy())  # the z axis: column 2 of 3×3
        limits = ctx.robot.description.limits
        bounds = self._bounds
        if bounds is None or bounds.limits is not limits:
            bounds = self._bounds = _SafetyBounds.of(limits, 1e-9)
        # the plant's joint state now (what plant.state() copies), in floats
        violations = self.violations
        violations["position"] += bounds.outside(data.qpos[plant.qpos_addresses].tolist())
        violations["velocity"] += bounds.too_fast(data.qvel[plant.dof_addresses].tolist())
        violations["torque"] += bounds.too_strong(plant.tau_applied.tolist())

    def in_phases(self, phases: list[str]) -> npt.NDArray[np.bool_]:
        return np.isin(np.asarray(self.phase), phases)


class SeamMetrics(_TorchRecord):
    """Scores seam welding against the plant: tip-to-seam distance over the arc phases, travel
    speed along the seam after ``settle`` s of the weld phase (and before its last
    ``end_margin`` m), travel and work angles, and the safety level's violations."""

    def __init__(
        self,
        frame: str,
        seam: str,
        arc_phases: list[str],
        weld_phase: str,
        speed: Any,
        travel_angle: Any,
        work_angle: Any,
        angle_band: Any,
        settle: float,
        end_margin: float,
        max_distance: float,
        speed_tolerance: float,
    ) -> None:
        super().__init__(frame)
        self.seam, self.arc_phases, self.weld_phase = seam, arc_phases, weld_phase
        self.speed, self.travel_angle, self.work_angle = speed, travel_angle, work_angle
        self.angle_band, self.settle, self.end_margin = angle_band, settle, end_margin
        self.max_distance, self.speed_tolerance = max_distance, speed_tolerance

    def score(self, result: Any) -> dict[str, Any]:
        start = self.sites.get(f"{self.seam}_start")
        end = self.sites.get(f"{self.seam}_end")
        weld = np.asarray(self.phase) == self.weld_phase
        if start is None or end is None or not weld.any():
            return {"passed": False, "reason": f"no seam {self.seam!r} or no {self.weld_phase!r}"}
        p0, p1 = start.translation, end.translation
        length = float(np.linalg.norm(p1 - p0))
        u, n = (p1 - p0) / length, start.rotation[:, 2]
        tip, axis = np.asarray(self.tip), np.asarray(self.axis)
        arc = self.in_phases(self.arc_phases)
        s = (tip - p0) @ u
        off_line = np.linalg.norm((tip - p0) - s[:, None] * u, axis=1)
        t = np.asarray(self.t)
        speed = np.gradient(s[weld], t[weld])
        cruise = (np.asarray(self.phase_t)[weld] >= self.settle) & (
            s[weld] < length - self.end_margin
        )
        travel, work = torch_angles_of(axis[arc], u, n)
        v = _si(self.speed, self.store)
        band = _si(self.angle_band, self.store)
        travel_target = _si(self.travel_angle, self.store)
        work_target = _si(self.work_angle, self.store)
        out: dict[str, Any] = {
            "seam_length_m": length,
            "incline_deg": math.degrees(math.acos(np.clip(n[2], -1.0, 1.0))),
            "welded_m": float(s[weld][-1] - s[weld][0]),
            "seam_distance_mm": 1e3 * float(off_line[arc].max()),
            "speed_mean_mm_s": 1e3 * float(speed[cruise].mean()) if cruise.any() else 0.0,
            "speed_error_pct": 100 * float(np.abs(speed[cruise] - v).max() / v)
            if cruise.any()
            else math.inf,
            "travel_angle_min_deg": math.degrees(float(travel.min())),
            "travel_angle_max_deg": math.degrees(float(travel.max())),
            "work_angle_min_deg": math.degrees(float(work.min())),
            "work_angle_max_deg": math.degrees(float(work.max())),
            "safety_violations": int(sum(self.violations.values())),
        }
        out["passed"] = bool(
            result.outcome == "success"
            and cruise.any()
            and out["seam_distance_mm"] < 1e3 * self.max_distance
            and out["speed_error_pct"] < 100 * self.speed_tolerance
            and np.abs(travel - travel_target).max() <= band
            and np.abs(work - work_target).max() <= band
            and out["welded_m"] > length - self.end_margin
            and out["safety_violations"] == 0
        )
        return out


class PointMetrics(_TorchRecord):
    """Scores point welding against the plant: the tip's largest distance to each weld point
    over the last ``dwell`` s of its weld phase, and over the jog phase the tip's distance to
    its point and how far the torch axis turned."""

    def __init__(
        self,
        frame: str,
        sites: list[str],
        weld_phases: list[str],
        dwell: Any,
        jog_phase: str,
        jog_site: str,
        jog: Any,
        max_distance: float,
        jog_tolerance: float,
    ) -> None:
        super().__init__(frame)
        if len(sites) != len(weld_phases):
            raise ConfigurationError(
                f"point_welding metrics: {len(sites)} sites for {len(weld_phases)} weld phases"
            )
        self.point_sites, self.weld_phases, self.dwell = sites, weld_phases, dwell
        self.jog_phase, self.jog_site, self.jog = jog_phase, jog_site, jog
        self.max_distance, self.jog_tolerance = max_distance, jog_tolerance

    def score(self, result: Any) -> dict[str, Any]:
        tip, axis = np.asarray(self.tip), np.asarray(self.axis)
        phase, phase_t = np.asarray(self.phase), np.asarray(self.phase_t)
        dwell = _si(self.dwell, self.store)
        errors = []
        for site, name in zip(self.point_sites, self.weld_phases, strict=True):
            ticks = np.flatnonzero(phase == name)
            if site not in self.sites or not len(ticks):
                errors.append(math.inf)
                continue
            last = ticks[phase_t[ticks] >= phase_t[ticks[-1]] - dwell]
            errors.append(
                float(np.linalg.norm(tip[last] - self.sites[site].translation, axis=1).max())
            )
        jog = np.flatnonzero(phase == self.jog_phase)
        out: dict[str, Any] = {
            "points": len(errors),
            "points_reached": int(sum(e < self.max_distance for e in errors)),
            "point_error_max_mm": 1e3 * max(errors),
        }
        if len(jog) and self.jog_site in self.sites:
            target = self.sites[self.jog_site].translation
            out["jog_tip_error_mm"] = 1e3 * float(np.linalg.norm(tip[jog] - target, axis=1).max())
            turned = np.arccos(np.clip(axis[jog] @ axis[jog[0]], -1.0, 1.0))
            out["jog_swept_deg"] = math.degrees(float(turned.max()))
        jog_angle = _si(self.jog, self.store)
        out["safety_violations"] = int(sum(self.violations.values()))
        out["passed"] = bool(
            result.outcome == "success"
            and out["points_reached"] == len(errors)
            and "jog_tip_error_mm" in out
            and out["jog_tip_error_mm"] < 1e3 * self.max_distance
            and out["jog_swept_deg"] >= math.degrees(jog_angle - self.jog_tolerance)
            and out["safety_violations"] == 0
        )
        return out


# ------------------------------------------------------------------------------- builders
#: the builders of the task-graph entries (declared in apps/welding_types.py)
seam_line = _resolving(_seam_line)
seam_travel = _resolving(_seam_travel)
torch_angles = _resolving(_torch_angles)
weld_point = _resolving(_weld_point)


def seam_metrics(**params: Any) -> Any:
    return lambda: SeamMetrics(**params)


def point_metrics(**params: Any) -> Any:
    return lambda: PointMetrics(**params)


__all__ = [
    "PointMetrics",
    "SeamMetrics",
    "fixture",
    "fixture_sites",
    "frame_from",
    "seam_layout",
    "torch_angles_of",
    "torch_axis",
    "weld_block_layout",
    "weld_block_xml",
    "weld_plate_xml",
]
