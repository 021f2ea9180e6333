"""Rim grasping (dissertation §8.6.1): the cup cell, the grasp target, the closed-loop grasp.

**The object.** §8.6.1's parallel gripper grasps a cylinder *at its rim*: the gripper's plane
contains the cylinder's axis, its fingers are parallel to the axis and close radially, and the
point between the jaws lies on the rim circle, on the top plane. Closing radially at the rim
means one jaw inside the cylinder and one outside: the object is open at the top, a cup (or a
tube) whose wall the jaws pinch. Here it is a cup of wall thickness :data:`WALL`; its *rim
circle* is the wall's mid-line, of radius r (the ``radius`` drawn per seed), so the jaws,
centred on it, meet the wall's two faces at r ∓ WALL/2.

MuJoCo collides meshes as their convex hulls, so the wall is a ring of :data:`SEGMENTS` boxes
(the mid-line of each on the rim circle, their outer corners on the outer circle) standing on
a square base plate inscribed in the outer circle; only the plate touches the table (four
corner contacts, a stable stand), a visual disk draws the bottom. The cup is a free body of the
drawn mass, with the inertia of a thin-walled cup (wall and bottom of one thickness).

**The cell.** A table (top at :data:`TABLE_TOP`) in front of the TX90, the cup standing on it.
Its physics options (:data:`OPTION`) set elliptic friction cones with ``impratio`` 10: with
MuJoCo's default pyramidal cones a cup held by friction creeps down the jaws (measured, seed
0: 1.3 mm over the 2 s hold, 2.8 mm from closing to the end), with these 0.1-0.3 mm.
Contacts of the cup and table are those of the jaws' pads (solref 4 ms, MuJoCo's solimp).
Per seed (:func:`cup_layout`): radius, height, mass, the centre on the table and the yaw (the
orientation of the ring about its axis, which the ideal cylinder of the constraints does not
see), each uniform within the ranges of :data:`CUP_RANGES`. The ranges keep the start TCP
(:data:`Q0`) off every cup's axis by more than its radius, so the nearest rim point is
well defined and on the side facing the robot.

**The grasp target** (:func:`rim_grasp`): the four constraints of §8.6.1 leave a circle of
poses (and four discrete senses of the axes); the target is the one closest to the tool's
current pose: the rim point nearest the tool point (its angle φ about the axis), with the
senses of the finger and closing axes nearest the tool's rotation. :func:`rim_errors` measures
a pose against the constraint set, independently of ``tasks/cylinder_rim.py``.

**The grasp** (:func:`run_rim_grasp`): with the controller's ``Controller``, the plant's
``MujocoPlant`` and ``wbcf.loop.run``, one run per phase (a new stack each):

1. ``approach`` (PoseTask): to the target raised by ``approach_height`` along the axis, the
   fingers open at ``open_width``;
2. ``descend`` (CylinderRimTask at the target's rim angle): down onto the rim constraints;
3. ``close`` (same task): ``grip(force)``, until both jaws are still and press with the grip
   force (at most ``close_time``): the fingers close at force / damping (0.1 m/s at 20 N);
4. ``lift`` (PoseTask): the grasp pose raised by ``lift``, at ≤ ``lift_speed``;
5. ``hold``: ``hold_time`` at the lifted pose.

Every level sits under the safety level (joint position and torque limits), a posture last. The
metrics come from MuJoCo's ground truth (the TCP site, the cup's body), never from the tasks'
own targets or errors.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf import checks
from wbcf.apps.cell import FLOOR_ASSETS, ROOM
from wbcf.apps.grasping_types import CUP_RANGES  # rim radius, height, mass, x, y, yaw
from wbcf.errors import ConfigurationError

Array = npt.NDArray[np.float64]

#: Wall (and bottom) thickness of the cup [m].
WALL = 0.004
#: Boxes in the cup's wall.
SEGMENTS = 40
#: Height of the table's top in the world [m].
TABLE_TOP = 0.30
#: Centre of the table's top (x, y) [m] and its half sizes [m].
TABLE_CENTER = (0.66, -0.02)
TABLE_HALF = (0.3, 0.35)
#: Contact of the cup and the table (as the pads': 4 ms time constant, MuJoCo's solimp).
_SOLID = 'solref="0.004 1"'
#: Physics options of the cell: elliptic cones, impratio 10 (see the module docstring).
OPTION = 'cone="elliptic" impratio="10"'
#: A phase with an end condition checks it this often [s].
_CHUNK = 0.05
#: Tool axes by name.
_AXES = ("x", "y", "z")


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.12g}" for v in values)


# ------------------------------------------------------------------------------- the cup
@dataclass(frozen=True)
class Cylinder:
    """An ideal cylinder as §8.6.1 sees it, in the world frame.

    Attributes:
        center: centre of its top face [m] (Plane_A's point), shape (3,).
        axis: unit axis out of the top face (Axis_A), shape (3,).
        radius: the rim circle's radius [m].
    """

    center: Array
    axis: Array
    radius: float

    def basis(self) -> Array:
        """Rows b₁, b₂ ⊥ axis (b₁ × b₂ = axis) that rim angles are measured in: those of
        :class:`~wbcf.tasks.CylinderRimTask`, so an angle here is a ``rim_angle`` there."""
        from wbcf.tasks.plane import complement_basis

        return complement_basis(self.axis)

    def rim_point(self, angle: float) -> Array:
        """The rim point at angle φ [rad] (from b₁ toward b₂) [m]."""
        b = self.basis()
        return self.center + self.radius * (math.cos(angle) * b[0] + math.sin(angle) * b[1])


@dataclass(frozen=True)
class CupLayout:
    """Where a seed puts the cup and what it is.

    Attributes:
        base: centre of its base on the table [m]; yaw: about the vertical [rad]; radius: rim
        (wall mid-line) radius [m]; height: base to rim [m]; mass [kg].
    """

    base: Array
    yaw: float
    radius: float
    height: float
    mass: float

    def cylinder(self) -> Cylinder:
        """The cup's rim cylinder as placed (standing upright, before anything moves it)."""
        up = np.array([0.0, 0.0, 1.0])
        return Cylinder(self.base + self.height * up, up, self.radius)


def cup_layout(seed: int, ranges: dict[str, tuple[float, float]] | None = None) -> CupLayout:
    """The cup of a seed: each quantity uniform in its range (default :data:`CUP_RANGES`)."""
    bounds = dict(CUP_RANGES, **(ranges or {}))
    unknown = sorted(set(bounds) - set(CUP_RANGES))
    if unknown:
        raise ConfigurationError(f"cup ranges {unknown} are not among {sorted(CUP_RANGES)}")
    rng = np.random.default_rng([seed, 8_6_1])
    draw = {}
    for name in CUP_RANGES:  # a fixed order: one seed, one cup
        low, high = (float(v) for v in bounds[name])
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ConfigurationError(f"cup range {name!r} must be [low, high], got {bounds[name]}")
        draw[name] = float(rng.uniform(low, high))
    if draw["radius"] - WALL / 2 < 0.025:
        raise ConfigurationError(
            f"cup radius {draw['radius']:.4f} m leaves no room inside for a finger (the inner "
            f"jaw reaches 23 mm in from the wall): radius must be >= {0.025 + WALL / 2} m"
        )
    return CupLayout(
        base=np.array([draw["x"], draw["y"], TABLE_TOP]),
        yaw=draw["yaw"],
        radius=draw["radius"],
        height=draw["height"],
        mass=draw["mass"],
    )


def nominal_layout() -> CupLayout:
    """The cup at the middle of every range of :data:`CUP_RANGES` (models/scenes/cup_table.xml
    is its cell)."""
    middle = {name: (low + high) / 2 for name, (low, high) in CUP_RANGES.items()}
    return CupLayout(
        base=np.array([middle["x"], middle["y"], TABLE_TOP]),
        yaw=middle["yaw"],
        radius=middle["radius"],
        height=middle["height"],
        mass=middle["mass"],
    )


def cup_inertia(radius: float, height: float, mass: float) -> tuple[float, Array]:
    """Centre of mass height above the base [m] and principal inertia (xx, yy, zz) about it
    [kg·m²] of a thin-walled cup (wall of mid-radius ``radius``, bottom disk, one thickness)."""
    wall_area, bottom_area = 2 * math.pi * radius * height, math.pi * radius**2
    m_wall = mass * wall_area / (wall_area + bottom_area)
    m_bottom = mass - m_wall
    z_wall, z_bottom = height / 2, WALL / 2
    com = (m_wall * z_wall + m_bottom * z_bottom) / mass
    i_zz = m_wall * radius**2 + m_bottom * radius**2 / 2
    i_xx = (
        m_wall * (radius**2 / 2 + height**2 / 12)
        + m_wall * (z_wall - com) ** 2
        + m_bottom * radius**2 / 4
        + m_bottom * (z_bottom - com) ** 2
    )
    return com, np.array([i_xx, i_xx, i_zz])


def cup_body_xml(layout: CupLayout) -> str:
    """MJCF of the cup: a free body ``cup`` at its base centre, the wall ring ``cup_wall_*``,
    the base plate, and the site ``cup_top``: the rim circle (a flat cylinder of the rim's
    radius, centred on the top face, z along the axis, x at the yaw)."""
    r, h, m = layout.radius, layout.height, layout.mass
    outer = r + WALL / 2
    half_width = outer * math.tan(math.pi / SEGMENTS)
    com, inertia = cup_inertia(r, h, m)
    c, s = math.cos(layout.yaw / 2), math.sin(layout.yaw / 2)
    lines = [
        f'    <body name="cup" pos="{_fmt(*layout.base)}" quat="{_fmt(c, 0, 0, s)}">',
        '      <freejoint name="cup"/>',
        f'      <inertial pos="{_fmt(0, 0, com)}" mass="{m:.12g}" diaginertia="{_fmt(*inertia)}"/>',
        f'      <geom name="cup_base" type="box" pos="{_fmt(0, 0, WALL / 2)}" '
        f'size="{_fmt(outer / math.sqrt(2), outer / math.sqrt(2), WALL / 2)}" rgba="0 0 0 0" '
        f"{_SOLID}/>",
        f'      <geom name="cup_bottom" type="cylinder" pos="{_fmt(0, 0, WALL / 2)}" '
        f'size="{_fmt(outer, WALL / 2)}" material="cup" contype="0" conaffinity="0"/>',
    ]
    wall_half = (h - WALL) / 2
    for k in range(SEGMENTS):
        angle = 2 * math.pi * k / SEGMENTS
        qc, qs = math.cos(angle / 2), math.sin(angle / 2)
        lines.append(
            f'      <geom name="cup_wall_{k}" type="box" '
            f'pos="{_fmt(r * math.cos(angle), r * math.sin(angle), WALL + wall_half)}" '
            f'quat="{_fmt(qc, 0, 0, qs)}" size="{_fmt(WALL / 2, half_width, wall_half)}" '
            f'material="cup" {_SOLID}/>'
        )
    lines.append(  # the rim circle as a flat disk: its size is the perceived radius
        f'      <site name="cup_top" type="cylinder" pos="{_fmt(0, 0, h)}" '
        f'size="{_fmt(r, 0.0002)}" group="4"/>'
    )
    lines.append("    </body>")
    return "\n".join(lines)


def cup_scene_xml(layout: CupLayout) -> str:
    """MJCF of the cell: floor, light, table, the cup of ``layout``, two cameras."""
    tx, ty = TABLE_CENTER
    hx, hy = TABLE_HALF
    cx, cy, _ = layout.base
    top = TABLE_TOP + layout.height
    return f"""<mujoco model="cup_table">
  <!-- generated by apps.grasping -->
  <option {OPTION}/>
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
{FLOOR_ASSETS}
    <material name="wood" rgba="0.62 0.45 0.30 1"/>
    <material name="cup" rgba="0.85 0.35 0.25 1"/>
  </asset>
  <worldbody>
{ROOM}
    <geom name="table" type="box" pos="{_fmt(tx, ty, TABLE_TOP / 2)}"
          size="{_fmt(hx, hy, TABLE_TOP / 2)}" material="wood" {_SOLID}/>
    <site name="table_surface" pos="{_fmt(tx, ty, TABLE_TOP)}" group="4"/>
{cup_body_xml(layout)}
    <camera name="overview" pos="{_fmt(cx + 0.9, cy - 0.9, top + 0.6)}"
            xyaxes="0.707 0.707 0 -0.38 0.38 0.85"/>
    <camera name="closeup" pos="{_fmt(cx + 0.35, cy - 0.35, top + 0.2)}"
            xyaxes="0.707 0.707 0 -0.34 0.34 0.88"/>
  </worldbody>
</mujoco>
"""


def cup_scene(seed: int, ranges: dict[str, tuple[float, float]] | None = None) -> str:
    """The cell of a seed (:func:`cup_layout`, :func:`cup_scene_xml`)."""
    return cup_scene_xml(cup_layout(seed, ranges))


def cylinder_of(model: mujoco.MjModel, data: mujoco.MjData) -> Cylinder:
    """The cup's rim cylinder where the plant has it now (its site ``cup_top``: centre, axis,
    radius): what the cell's perception would report; the tasks are given this, never the
    seed's layout.

    Raises:
        ConfigurationError: the model has no site ``cup_top``.
    """
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "cup_top")
    if site_id < 0:
        raise ConfigurationError("the scene has no site 'cup_top' (the rim of a cup_scene)")
    site = data.site(site_id)
    radius = float(model.site_size[site_id, 0])
    return Cylinder(site.xpos.copy(), site.xmat.reshape(3, 3)[:, 2].copy(), radius)


# ------------------------------------------------------------------------------- the target
@dataclass(frozen=True)
class RimGrasp:
    """A pose of the §8.6.1 constraint set: ``angle`` φ on the rim [rad] and the tool pose."""

    angle: float
    pose: pin.SE3


def _axis_index(name: str, what: str) -> int:
    return _AXES.index(checks.one_of(what, name, _AXES))


def rim_pose(
    cylinder: Cylinder, angle: float, finger_sign: float, closing_sign: float,
    along_axis: str = "z", radial_axis: str = "x",
) -> pin.SE3:  # fmt: skip
    """The constraint-set pose at rim angle φ with the tool's ``along_axis`` = ± the cylinder
    axis and ``radial_axis`` = ± the outward radial direction (signs ±1)."""
    i1 = _axis_index(along_axis, "along_axis")
    i2 = _axis_index(radial_axis, "radial_axis")
    if i1 == i2:
        raise ConfigurationError(f"along_axis and radial_axis are both {along_axis!r}")
    b = cylinder.basis()
    radial = math.cos(angle) * b[0] + math.sin(angle) * b[1]
    R = np.zeros((3, 3))
    R[:, i1] = math.copysign(1.0, finger_sign) * cylinder.axis
    R[:, i2] = math.copysign(1.0, closing_sign) * radial
    i3 = 3 - i1 - i2
    # right-handed: column i3 = column (i3+1) × column (i3+2), indices mod 3
    R[:, i3] = np.cross(R[:, (i3 + 1) % 3], R[:, (i3 + 2) % 3])
    return pin.SE3(R, cylinder.center + cylinder.radius * radial)


def rim_grasp(
    cylinder: Cylinder, tool: pin.SE3, along_axis: str = "z", radial_axis: str = "x"
) -> RimGrasp:
    """The §8.6.1 grasp closest to the tool's pose: the rim point nearest the tool point, and
    of the four senses of the axes the rotation nearest the tool's (smallest angle).

    Raises:
        ConfigurationError: the tool point on the cylinder's axis (every rim point is as
            near).
    """
    w = tool.translation - cylinder.center
    b = cylinder.basis()
    u, v = float(b[0] @ w), float(b[1] @ w)
    if math.hypot(u, v) < 1e-9:
        raise ConfigurationError(
            "the tool point is on the cylinder's axis: every rim point is as near; move it off"
        )
    angle = math.atan2(v, u)
    best: pin.SE3 | None = None
    best_angle = math.inf
    for finger in (1.0, -1.0):
        for closing in (1.0, -1.0):
            pose = rim_pose(cylinder, angle, finger, closing, along_axis, radial_axis)
            turn = float(np.linalg.norm(pin.log3(tool.rotation.T @ pose.rotation)))
            if turn < best_angle:
                best, best_angle = pose, turn
    assert best is not None
    return RimGrasp(angle, best)


def rim_errors(
    cylinder: Cylinder, pose: pin.SE3, along_axis: str = "z", radial_axis: str = "x"
) -> dict[str, float]:
    """A tool pose against the four constraints of §8.6.1 [m, m, m, rad], and its rim angle.

    ``line_plane``: distance of the axis from the tool's (along, radial) plane along its
    normal; ``radius``: |ρ − r|; ``height``: distance from the top plane; ``parallel``: angle
    between the finger axis and the cylinder's axis (either sense); ``angle``: φ [rad].
    """
    i1 = _axis_index(along_axis, "along_axis")
    i2 = _axis_index(radial_axis, "radial_axis")
    R = pose.rotation
    w = pose.translation - cylinder.center
    a = cylinder.axis
    h = float(a @ w)
    radial = w - h * a
    b = cylinder.basis()
    cosine = abs(float(R[:, i1] @ a))
    return {
        "line_plane": abs(float(R[:, 3 - i1 - i2] @ w)),
        "radius": abs(float(np.linalg.norm(radial)) - cylinder.radius),
        "height": abs(h),
        "parallel": math.acos(min(1.0, cosine)),
        "angle": math.atan2(float(b[1] @ w), float(b[0] @ w)),
    }


def pose_error(pose: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    """Distance [m] and rotation angle [rad] between two poses."""
    distance = float(np.linalg.norm(pose.translation - target.translation))
    return distance, float(np.linalg.norm(pin.log3(target.rotation.T @ pose.rotation)))


# ------------------------------------------------------------------------------- the grasp
#: The TX90's start: gripper down, TCP 0.2-0.25 m above the rims, off every cup's axis.
Q0 = np.array([0.0, 0.35, 1.3, 0.0, 1.4915927, 0.0])
TCP = "tool/tcp"


@dataclass(frozen=True)
class GraspSettings:
    """The grasp's parameters (SI units).

    Attributes:
        open_width: opening while approaching [m]; approach_height: pre-grasp height of the
        TCP above the grasp pose, along the axis [m]; grip_force: per finger [N]; lift [m];
        lift_speed [m/s]; approach_time, descend_time, lift_time, hold_time: phase durations
        [s]; close_time: the longest the jaws may take to close [s]; kp: stiffness of the pose
        and rim tasks [1/s²]; max_speed: approach speed [m/s]; descend_speed [m/s];
        control_dt, physics_dt [s].
    """

    open_width: float = 0.03
    approach_height: float = 0.06
    grip_force: float = 20.0
    lift: float = 0.1
    lift_speed: float = 0.1
    approach_time: float = 3.0
    descend_time: float = 2.0
    close_time: float = 2.0
    lift_time: float = 2.0
    hold_time: float = 2.0
    kp: float = 400.0
    max_speed: float = 0.3
    descend_speed: float = 0.05
    control_dt: float = 0.002
    physics_dt: float = 0.001


@dataclass
class GraspRecord:
    """The plant's ground truth every tick: time, phase, TCP pose, cup pose, finger opening."""

    t: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    tcp: list[pin.SE3] = field(default_factory=list)
    cup: list[pin.SE3] = field(default_factory=list)
    width: list[float] = field(default_factory=list)
    outcomes: dict[str, str] = field(default_factory=dict)
    durations: dict[str, float] = field(default_factory=dict)

    def add(self, plant: Any, phase: str) -> None:
        plant.forward()
        d = plant.data
        site, body = d.site(TCP), d.body("cup")
        self.t.append(float(d.time))
        self.phase.append(phase)
        self.tcp.append(pin.SE3(site.xmat.reshape(3, 3).copy(), site.xpos.copy()))
        self.cup.append(pin.SE3(body.xmat.reshape(3, 3).copy(), body.xpos.copy()))
        self.width.append(plant.gripper_width())

    def last(self, phase: str) -> int:
        """Index of the last tick of a phase."""
        return int(np.flatnonzero(np.asarray(self.phase) == phase)[-1])

    def first(self, phase: str) -> int:
        """Index of the first tick of a phase."""
        return int(np.flatnonzero(np.asarray(self.phase) == phase)[0])


def run_rim_grasp(
    seed: int,
    solver: str = "hqp",
    settings: GraspSettings | None = None,
    ranges: dict[str, tuple[float, float]] | None = None,
    on_phase: Callable[[str, Any], None] | None = None,
) -> dict[str, Any]:
    """Grasp the seed's cup at its rim, lift it and hold it; the metrics (see
    :func:`grasp_metrics`) with the record under ``"record"``.

    Args:
        seed: places and shapes the cup (:func:`cup_layout`).
        solver: "nullspace" or "hqp".
        settings: the grasp's parameters.
        ranges: the cup's ranges (default :data:`CUP_RANGES`).
        on_phase: called ``(phase, plant)`` when each phase starts (e.g. to film).
    """
    from wbcf import Controller, Description, MujocoPlant, Robot, Stack
    from wbcf.constraints import JointLimits, TorqueLimits
    from wbcf.loop import run
    from wbcf.tasks import CylinderRimTask, PoseTask, PostureTask

    s = settings or GraspSettings()
    layout = cup_layout(seed, ranges)
    description = Description("tx90", tool="gripper", scene=cup_scene_xml(layout))
    robot = Robot(description)
    plant = MujocoPlant(description, control_dt=s.control_dt, physics_dt=s.physics_dt)
    plant.reset(Q0)
    plant.set_gripper(s.open_width)
    record = GraspRecord()
    # the cell perceives the cup once, standing (its pose in the plant, not the seed's layout)
    cylinder = cylinder_of(plant.model, plant.data)
    plant.forward()
    site = plant.data.site(TCP)
    start = pin.SE3(site.xmat.reshape(3, 3).copy(), site.xpos.copy())
    grasp = rim_grasp(cylinder, start)
    pre = pin.SE3(grasp.pose.rotation, grasp.pose.translation + s.approach_height * cylinder.axis)
    lifted = pin.SE3(grasp.pose.rotation, grasp.pose.translation + np.array([0.0, 0.0, s.lift]))

    def safety() -> list[Any]:
        return [JointLimits(), TorqueLimits()]

    def posture() -> PostureTask:
        return PostureTask(Q0, kp=10.0)

    def pose_task(target: pin.SE3, speed: float) -> PoseTask:
        return PoseTask(TCP, target, kp=s.kp, max_linear_speed=speed, max_angular_speed=1.0)

    def rim_task() -> CylinderRimTask:
        return CylinderRimTask(
            TCP, cylinder.center, cylinder.axis, cylinder.radius, rim_angle=grasp.angle,
            kp=s.kp, max_speed=s.descend_speed, max_angular_speed=1.0,
        )  # fmt: skip

    phases: list[tuple[str, float, Callable[[], list[Any]], Callable[[], None] | None]] = [
        ("approach", s.approach_time, lambda: [safety(), pose_task(pre, s.max_speed), posture()],
         None),
        ("descend", s.descend_time, lambda: [safety(), rim_task(), posture()], None),
        ("close", s.close_time, lambda: [safety(), rim_task(), posture()],
         lambda: plant.grip(s.grip_force)),
        ("lift", s.lift_time, lambda: [safety(), pose_task(lifted, s.lift_speed), posture()],
         None),
        ("hold", s.hold_time, lambda: [safety(), pose_task(lifted, s.lift_speed), posture()],
         None),
    ]  # fmt: skip

    def jaws_set() -> bool:
        """Both fingers still (< 1 mm/s) and pressing with the grip force (±1 %)."""
        speeds = plant.finger_speeds()
        pressing = np.abs(plant.finger_forces() - s.grip_force) <= 0.01 * s.grip_force
        return bool(np.all(np.abs(speeds) < 1e-3) and np.all(pressing))

    until: dict[str, Callable[[], bool]] = {"close": jaws_set}
    for name, duration, levels, action in phases:
        if action is not None:
            action()
        if on_phase is not None:
            on_phase(name, plant)
        state = plant.state()
        robot.update(state.q, state.v)
        controller = Controller(robot, Stack(*levels()), solver, dt=s.control_dt)

        def hook(k: int, t: float, c: Any, phase: str = name) -> None:
            record.add(plant, phase)

        done = until.get(name)
        start_t, outcome = plant.time, "completed"
        # a phase with an end condition runs in chunks until it holds (or its time is up)
        chunk = duration if done is None else _CHUNK
        while plant.time - start_t < duration - 1e-9:
            log = run(controller, plant, min(chunk, duration - (plant.time - start_t)), hook)
            outcome = log.outcome
            if outcome != "completed" or (done is not None and done()):
                break
        record.outcomes[name] = outcome
        record.durations[name] = plant.time - start_t
        if outcome != "completed":
            break
    metrics = grasp_metrics(record, cylinder, grasp, s)
    metrics["layout"] = {
        "radius_m": layout.radius, "height_m": layout.height, "mass_kg": layout.mass,
        "base_m": layout.base.tolist(), "yaw_rad": layout.yaw,
    }  # fmt: skip
    metrics["record"] = record
    return metrics


def grasp_metrics(
    record: GraspRecord, cylinder: Cylinder, grasp: RimGrasp, settings: GraspSettings
) -> dict[str, Any]:
    """The grasp scored on the plant's ground truth.

    * ``rim_angle_deg``: the chosen rim angle; ``approach_*``: how far the TCP started from the
      target [mm, deg];
    * ``grasp_*``: the TCP at the end of ``descend`` (the jaws about to close) against the
      constraint set (:func:`rim_errors`) and against the target pose at the chosen rim angle
      (:func:`pose_error`) [mm, deg];
    * ``closed_*``: the TCP against the target once the jaws have closed (end of ``close``),
      and ``cup_pushed_mm``: how far the cup moved on the table until then [mm, deg];
    * ``height_gain_mm``: the cup's rise from the end of ``close`` to the end of ``hold``;
    * ``slip_mm``: over ``hold``, how far the cup point that was at the TCP when the hold began
      moved relative to the TCP; ``slip_lift_mm``: the same from the end of ``close``.
    """
    out: dict[str, Any] = {"outcomes": dict(record.outcomes), "durations_s": dict(record.durations)}
    if any(o != "completed" for o in record.outcomes.values()) or "hold" not in record.outcomes:
        out["passed"] = False
        return out
    k = record.last("descend")
    tcp = record.tcp[k]
    errors = rim_errors(cylinder, tcp)
    distance, turn = pose_error(tcp, grasp.pose)
    travel, swing = pose_error(record.tcp[0], grasp.pose)
    out.update(
        rim_angle_deg=math.degrees(grasp.angle),
        approach_distance_mm=1e3 * travel,
        approach_turn_deg=math.degrees(swing),
        grasp_line_plane_mm=1e3 * errors["line_plane"],
        grasp_radius_mm=1e3 * errors["radius"],
        grasp_height_mm=1e3 * errors["height"],
        grasp_parallel_deg=math.degrees(errors["parallel"]),
        grasp_rim_angle_deg=math.degrees(math.remainder(errors["angle"] - grasp.angle, math.tau)),
        grasp_position_mm=1e3 * distance,
        grasp_rotation_deg=math.degrees(turn),
    )
    closed, held, end = record.last("close"), record.first("hold"), len(record.t) - 1
    distance, turn = pose_error(record.tcp[closed], grasp.pose)
    out["closed_position_mm"], out["closed_rotation_deg"] = 1e3 * distance, math.degrees(turn)
    pushed = record.cup[closed].translation - record.cup[0].translation
    out["cup_pushed_mm"] = 1e3 * float(np.linalg.norm(pushed))
    rise = record.cup[end].translation[2] - record.cup[closed].translation[2]
    out["height_gain_mm"] = 1e3 * float(rise)

    def slip(since: int) -> float:
        # the cup point at the TCP at `since`, in the cup's frame, then in the TCP's at the end
        point = record.cup[since].actInv(record.tcp[since].translation)
        now = record.tcp[end].actInv(record.cup[end].act(point))
        return 1e3 * float(np.linalg.norm(now))

    out["slip_mm"] = slip(held)
    out["slip_lift_mm"] = slip(closed)
    out["width_held_mm"] = 1e3 * record.width[end]
    return out


__all__ = [
    "CUP_RANGES",
    "CupLayout",
    "Cylinder",
    "GraspRecord",
    "GraspSettings",
    "RimGrasp",
    "cup_body_xml",
    "cup_inertia",
    "cup_layout",
    "cup_scene",
    "cup_scene_xml",
    "cylinder_of",
    "grasp_metrics",
    "nominal_layout",
    "pose_error",
    "rim_errors",
    "rim_grasp",
    "rim_pose",
    "run_rim_grasp",
]
