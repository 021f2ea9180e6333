"""Human-robot interaction: the tool follows a marker a person carries (dissertation §7.3.2,
§7.5).

The cell (``hri_cell`` scene): the TX90 behind a table, a person standing at its side. The
person's hand holds an 8 cm marker; the hand, the forearm and the upper arm are MuJoCo mocap
bodies (a sphere and two capsules) moved every tick along a human-like path, and the same
shapes are moved in the run's python-fcl collision world (with their velocities), so the
obstacle-avoidance constraint sees the arm where it is. The torso and the head stand still.

**The hand's path.** Keyframes (hand position and a rotation in world axes from the start
orientation) joined by minimum-jerk segments — the bell-shaped speed profile of human reaching
movements (Flash and Hogan, 1985) — each followed by a pause; a short segment is a sudden move.
The elbow follows from the shoulder, the two arm lengths and the hand (two-link inverse
kinematics, the elbow hanging down).

**What the graph knows.** Nothing of the path: the tool's marker is driven by what the stereo
rig sees of both markers (6DVS toward the hand's marker times the offset). The metrics
(``hri_tracking``) score against the plant's ground truth: both markers' true poses every tick,
the robot-to-scene distances of a collision world of their own placed at the true poses, the
joint positions.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import mujoco
import numpy as np
import numpy.typing as npt

from wbcf._lazy import LazyModule
from wbcf.apps.cell import FLOOR_ASSETS, ROOM
from wbcf.errors import ConfigurationError
from wbcf.graph.model import Context, Metrics

if TYPE_CHECKING:
    import pinocchio as pin
else:  # imported on first use: the scene's check at load (wbcf validate) needs none
    pin = LazyModule("pinocchio", globals(), "pin")

Array = npt.NDArray[np.float64]

#: The person's moving bodies (mocap) and their geoms, by name.
ARM_BODIES = ("hand", "forearm", "upper_arm")


# ------------------------------------------------------------------------------- the path
def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1] and its first two derivatives in τ."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@dataclass(frozen=True)
class HandPath:
    """The hand's pose over time: keyframes joined by minimum-jerk segments, each followed by
    its pause.

    Attributes:
        positions: the keyframes' hand positions (K, 3), world [m].
        turns: the keyframes' rotation vectors from the start orientation (K, 3), world [rad].
        start_rpy: the start orientation (roll, pitch, yaw) [rad].
        starts: when each segment starts (K − 1) [s].
        durations: each segment's duration (K − 1) [s].
        end: when the last pause ends [s].
    """

    positions: Array
    turns: Array
    start_rpy: Array
    starts: Array
    durations: Array
    end: float

    @classmethod
    def from_moves(
        cls, start: Array, start_rpy: Array, moves: list[dict[str, Any]], wait: float
    ) -> HandPath:
        """The path of ``moves`` (each {to, rotate, duration, pause}: a position [m], a
        rotation vector [rad] in world axes from the start orientation, seconds) after
        ``wait`` seconds at the start."""
        positions, turns, starts, durations = [start], [np.zeros(3)], [], []
        t = wait
        for move in moves:
            positions.append(np.asarray(move["to"], dtype=float))
            turns.append(np.asarray(move["rotate"], dtype=float))
            starts.append(t)
            durations.append(move["duration"])
            t += move["duration"] + move["pause"]
        return cls(
            np.asarray(positions),
            np.asarray(turns),
            np.asarray(start_rpy, dtype=float),
            np.asarray(starts),
            np.asarray(durations),
            t,
        )

    @functools.cached_property
    def rotations(self) -> Array:
        """The keyframes' hand rotations (K, 3, 3), world."""
        R0 = pin.rpy.rpyToMatrix(*self.start_rpy)
        return np.asarray([pin.exp3(turn) @ R0 for turn in self.turns])

    def _segment(self, t: float) -> tuple[int, float, float]:
        """The segment at t (−1 before the first), and its minimum-jerk s and ṡ [1/s]."""
        k = int(np.searchsorted(self.starts, t, side="right")) - 1
        if k < 0:
            return k, 0.0, 0.0
        tau = (t - self.starts[k]) / self.durations[k]
        s, ds, _ = minimum_jerk(tau)
        return k, s, ds / self.durations[k] if tau < 1.0 else 0.0

    def position(self, t: float) -> Array:
        """The hand's position at t [m] (world)."""
        k, s, _ = self._segment(t)
        if k < 0:
            return self.positions[0].copy()
        return self.positions[k] + s * (self.positions[k + 1] - self.positions[k])

    def sample(self, t: float) -> tuple[Array, Array, Array, Array]:
        """Position [m], rotation, linear velocity [m/s] and angular velocity [rad/s] (world)
        at t [s]."""
        k, s, rate = self._segment(t)
        if k < 0:
            return self.positions[0].copy(), self.rotations[0].copy(), np.zeros(3), np.zeros(3)
        p0, p1 = self.positions[k], self.positions[k + 1]
        R0, R1 = self.rotations[k], self.rotations[k + 1]
        turn = pin.log3(R1 @ R0.T)
        return p0 + s * (p1 - p0), pin.exp3(s * turn) @ R0, rate * (p1 - p0), rate * turn


def elbow_position(shoulder: Array, hand: Array, upper: float, fore: float) -> Array:
    """The elbow of a two-link arm from ``shoulder`` to ``hand`` (lengths ``upper`` and
    ``fore`` [m]), hanging down: in the vertical plane through both, below their line."""
    d_vec = hand - shoulder
    d = float(np.linalg.norm(d_vec))
    u = d_vec / d
    down = np.array([0.0, 0.0, -1.0]) - u * (-u[2])
    if np.linalg.norm(down) < 1e-9:
        down = np.array([1.0, 0.0, 0.0]) - u * u[0]
    w = down / np.linalg.norm(down)
    cos_a = np.clip((upper**2 + d**2 - fore**2) / (2.0 * upper * d), -1.0, 1.0)
    a = math.acos(cos_a)
    return np.asarray(shoulder + upper * (math.cos(a) * u + math.sin(a) * w))


def _cross(a: Array, b: Array) -> Array:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _segment_pose(a: Array, b: Array) -> pin.SE3:
    """A frame at the middle of a → b whose z points along it."""
    z = (b - a) / np.linalg.norm(b - a)
    x = (
        _cross(np.array([0.0, 1.0, 0.0]), z)
        if abs(z[1]) < 0.9
        else _cross(np.array([1.0, 0.0, 0.0]), z)
    )
    x /= np.linalg.norm(x)
    return pin.SE3(np.column_stack((x, _cross(z, x), z)), 0.5 * (a + b))


# ------------------------------------------------------------------------------- the cell
@dataclass(frozen=True)
class Person:
    """The person: a fixed shoulder, torso and head, an arm whose hand follows a path.

    Attributes:
        path: the hand's path.
        shoulder: the shoulder's position, world [m].
        upper_arm, forearm: the arm's lengths (shoulder-elbow, elbow-hand centre) [m].
        hand_radius, arm_radius: of the hand's sphere and the arm's capsules [m].
    """

    path: HandPath
    shoulder: Array
    upper_arm: float
    forearm: float
    hand_radius: float
    arm_radius: float

    @property
    def wrist_gap(self) -> float:
        """How far from the hand's centre the forearm's capsule ends [m] (the wrist): the
        marker's corners stay clear of it."""
        return 3.0 * self.hand_radius

    @property
    def forearm_shift(self) -> pin.SE3:
        """The forearm capsule's centre from the elbow-hand midpoint (toward the elbow)."""
        return pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.5 * self.wrist_gap]))

    def poses(self, t: float) -> dict[str, pin.SE3]:
        """The world pose of each moving body at t [s] (the capsules' z along the limb)."""
        hand, R, _, _ = self.path.sample(t)
        elbow = elbow_position(self.shoulder, hand, self.upper_arm, self.forearm)
        return {
            "hand": pin.SE3(R, hand),
            "forearm": _segment_pose(elbow, hand),
            "upper_arm": _segment_pose(self.shoulder, elbow),
        }

    def twists(self, t: float, h: float = 1e-3) -> dict[str, Array]:
        """[v; ω] of each moving body at t (central differences over ±h) [m/s; rad/s]."""
        before, after = self.poses(t - h), self.poses(t + h)
        return {
            name: np.concatenate(
                (
                    (after[name].translation - before[name].translation) / (2 * h),
                    pin.log3(after[name].rotation @ before[name].rotation.T) / (2 * h),
                )
            )
            for name in before
        }

    def check_reach(self, step: float = 0.01) -> None:
        """Refuse a path the arm cannot follow (the hand farther from the shoulder than the
        arm's reach, or closer than its fold)."""
        longest, shortest = self.upper_arm + self.forearm, abs(self.upper_arm - self.forearm)
        step = max(step, self.path.end / 10000)
        for t in np.arange(0.0, self.path.end + step, step):
            hand = self.path.position(float(t))
            d = float(np.linalg.norm(hand - self.shoulder))
            if not shortest + 0.02 <= d <= longest - 0.005:
                raise ConfigurationError(
                    f"scene hri_cell: at t = {t:.2f} s the hand {np.round(hand, 3).tolist()} is "
                    f"{d:.3f} m from the shoulder; the arm reaches [{shortest + 0.02:.3f}, "
                    f"{longest - 0.005:.3f}] m (upper_arm + forearm)"
                )


def _fmt(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _quat(R: Array) -> str:
    q = pin.Quaternion(np.asarray(R, dtype=float))
    q.normalize()
    return _fmt(q.w, q.x, q.y, q.z)


def cell_xml(person: Person) -> str:
    """The cell's MJCF, the arm at its start pose (models/scenes/hri_cell.xml is the nominal
    cell's)."""
    poses = person.poses(0.0)
    hand, fore, upper = poses["hand"], poses["forearm"], poses["upper_arm"]
    s = person.shoulder
    body = np.array([s[0] + 0.05, s[1] - 0.12, 0.0])
    torso_top, torso_bottom = s[2] - 0.05, 0.75
    half_fore = 0.5 * (person.forearm - person.wrist_gap)
    fore_pose = fore * person.forearm_shift
    return f"""<mujoco model="hri_cell">
  <!-- generated by wbcf.apps.hri_tracking.cell_xml -->
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>
  <asset>
{FLOOR_ASSETS}
    <material name="wood" rgba="0.62 0.45 0.30 1"/>
    <material name="skin" rgba="0.87 0.67 0.55 1"/>
    <material name="shirt" rgba="0.25 0.42 0.70 1"/>
  </asset>
  <worldbody>
{ROOM}
    <body name="table" pos="0.65 0 0.225">
      <geom name="table_top" type="box" size="0.3 0.4 0.225" material="wood"/>
    </body>
    <body name="person" pos="{_fmt(*body)}">
      <geom name="torso" type="capsule" fromto="0 0 {torso_bottom:.4g} 0 0 {torso_top:.4g}"
            size="0.16" material="shirt"/>
      <geom name="head" type="sphere" pos="0 0 {torso_top + 0.27:.4g}" size="0.11"
            material="skin"/>
      <geom name="legs" type="capsule" fromto="0 0 0.1 0 0 {torso_bottom:.4g}" size="0.12"
            material="shirt"/>
    </body>
    <body name="upper_arm" mocap="true" pos="{_fmt(*upper.translation)}"
          quat="{_quat(upper.rotation)}">
      <geom name="upper_arm" type="capsule" material="shirt"
            size="{person.arm_radius + 0.01:.4g} {0.5 * person.upper_arm:.4g}"/>
    </body>
    <body name="forearm" mocap="true" pos="{_fmt(*fore_pose.translation)}"
          quat="{_quat(fore_pose.rotation)}">
      <geom name="forearm" type="capsule" size="{person.arm_radius:.4g} {half_fore:.4g}"
            material="skin"/>
    </body>
    <body name="hand" mocap="true" pos="{_fmt(*hand.translation)}" quat="{_quat(hand.rotation)}">
      <geom name="hand" type="sphere" size="{person.hand_radius:.4g}" material="skin"/>
    </body>
    <camera name="overview" pos="2.1 -1.5 1.6" xyaxes="0.6 0.8 0 -0.35 0.26 0.9"/>
  </worldbody>
</mujoco>
"""


class HriCell:
    """The ``hri_cell`` scene: its MJCF (the same for every seed) and the hook that moves
    the person during a run (:class:`PersonMotion`)."""

    def __init__(self, person: Person) -> None:
        self.person = person
        self.xml = cell_xml(person)

    def __call__(self, seed: int) -> str:
        return self.xml

    def hook(self, runner: Any, ctx: Context) -> PersonMotion:
        return PersonMotion(self.person, runner.plant, ctx)


def _vector(value: Any) -> Array:
    """Numbers as an array, or an empty one for anything else (refused by the caller)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return np.zeros(0)


def _moves(moves: Any) -> list[dict[str, Any]]:
    """The scene's moves, checked: each {to: [x, y, z] m, rotate: [rx, ry, rz] rad,
    duration: s > 0, pause: s ≥ 0}."""
    if not isinstance(moves, list) or not moves:
        raise ConfigurationError("scene hri_cell: moves is a list of {to, rotate, duration, pause}")
    out = []
    for i, move in enumerate(moves):
        where = f"scene hri_cell: moves[{i}]"
        if not isinstance(move, dict):
            raise ConfigurationError(f"{where}: a move is {{to, rotate, duration, pause}}")
        unknown = sorted(set(move) - {"to", "rotate", "duration", "pause"})
        if unknown:
            raise ConfigurationError(
                f"{where}: unknown keys {unknown}; known: to, rotate, duration, pause"
            )
        to, rotate = _vector(move.get("to")), _vector(move.get("rotate", [0.0, 0.0, 0.0]))
        duration, pause = move.get("duration"), move.get("pause", 0.0)
        if to.shape != (3,) or not np.isfinite(to).all():
            raise ConfigurationError(
                f"{where}.to: expected 3 finite numbers [m], got {move.get('to')!r}"
            )
        if rotate.shape != (3,) or not np.isfinite(rotate).all():
            raise ConfigurationError(f"{where}.rotate: expected 3 finite numbers [rad]")
        for key, value, low, high in (
            ("duration", duration, 0.05, 60.0),
            ("pause", pause, 0.0, 600.0),
        ):
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not low <= value <= high
            ):
                raise ConfigurationError(
                    f"{where}.{key}: expected a number of seconds in [{low}, {high}], got {value!r}"
                )
        seconds = cast(float, duration), cast(float, pause)  # checked above
        out.append({"to": to, "rotate": rotate, "duration": seconds[0], "pause": seconds[1]})
    return out


def hri_cell_scene(**params: Any) -> HriCell:
    """The ``hri_cell`` scene type (see the module docstring): the cell with the person that
    :func:`hri_person` makes of ``params`` (its parameters, with its defaults)."""
    return HriCell(hri_person(**params))


def hri_person(
    hand: Any,
    hand_rpy: Any,
    shoulder: Any,
    moves: Any,
    wait: float = 1.0,
    upper_arm: float = 0.32,
    forearm: float = 0.3,
    hand_radius: float = 0.035,
    arm_radius: float = 0.04,
) -> Person:
    """The person of an ``hri_cell`` scene, its moves and reach checked (what the file's
    check at load runs: numpy only, no cell built)."""
    path = HandPath.from_moves(
        np.asarray(hand, dtype=float),
        np.asarray(hand_rpy, dtype=float),
        _moves(moves),
        float(wait),
    )
    person = Person(
        path, np.asarray(shoulder, dtype=float), upper_arm, forearm, hand_radius, arm_radius
    )
    person.check_reach()
    return person


class PersonMotion:
    """A hook of the closed loop: before each command, the person's moving bodies at their
    pose of the time — in the plant (mocap bodies, kinematics recomputed so the sensor sees
    the hand where it is) and in the run's collision world (pose and velocity)."""

    def __init__(self, person: Person, plant: Any, ctx: Context) -> None:
        self.person, self.plant, self.ctx = person, plant, ctx
        model = plant.model
        self._mocap = {name: int(model.body(name).mocapid[0]) for name in ARM_BODIES}
        self._offsets = {"forearm": person.forearm_shift}

    def place(self, t: float) -> None:
        poses, twists = self.person.poses(t), self.person.twists(t)
        data = self.plant.data
        world = self.ctx.world(obstacles=True)
        for name, pose in poses.items():
            pose = pose * self._offsets.get(name, pin.SE3.Identity())
            k = self._mocap[name]
            data.mocap_pos[k] = pose.translation
            data.mocap_quat[k] = pin.Quaternion(pose.rotation).coeffs()[[3, 0, 1, 2]]
            world.set_obstacle_pose(name, pose, velocity=twists[name])
        mujoco.mj_kinematics(self.plant.model, data)

    def start(self, loop: Any) -> None:
        self.place(0.0)

    def before(self, tick: Any) -> None:
        self.place(tick.t)


# ------------------------------------------------------------------------------- condition
# ------------------------------------------------------------------------------- metrics
def acquiring(
    t: Array, error: Array, visits: Any, tracking: Any, tolerance: float
) -> npt.NDArray[np.bool_]:
    """The ticks when the tool approaches the target after a phase that does not track (the
    calibration, the re-estimation sweep): from the start of the tracking phase that follows
    until the position error first drops under ``tolerance``."""
    out = np.zeros(t.shape, dtype=bool)
    for before, visit in itertools.pairwise(visits):
        if visit.name in tracking and before.name not in tracking:
            under = t[(t >= visit.start) & (error < tolerance)]
            out |= (t >= visit.start) & (t < (under[0] if under.size else math.inf))
    return out


class HriMetrics(Metrics):
    """Tracking error, visibility, distances and joint margins on the plant's ground truth.

    Each tick (after the step): the true poses of the tool's and the hand's markers (the
    plant's flange and hand bodies), the desired pose (the hand's marker times ``offset``),
    the robot's smallest distance to the scene (a collision world of its own, the person at
    the plant's poses) and to itself, the joint positions. Scored (:meth:`score`): the
    median and 95th percentile of the position error while the target is seen in the
    tracking phases (once acquired: :func:`acquiring`), the tool's speed from ``hold_delay``
    after each loss until the target is seen again, the time from the rig's move until the
    error is under ``tolerance`` with the tracking resumed, the minimum distances and joint
    margins.
    """

    def __init__(
        self,
        task: str,
        tool_marker: str,
        hand_marker: str,
        offset: Any,
        safety_distance: float,
        band: float,
        tolerance: float = 0.01,
        hold_delay: float = 0.3,
        tracking_phases: Any = ("track", "hold"),
        rig_moved_at: float | None = None,
        obstacles: Any = None,
    ) -> None:
        self.obstacles = list(obstacles or [])
        self.rig_moved_at = rig_moved_at
        self.task, self.tool_marker, self.hand_marker = task, tool_marker, hand_marker
        self.offset = pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        self.safety, self.band, self.tolerance = safety_distance, band, tolerance
        self.hold_delay = hold_delay
        self.tracking_phases = list(tracking_phases)
        self.t: list[float] = []
        self.error: list[Array] = []
        self.tool: list[Array] = []
        self.obstacle: list[float] = []
        self.self_distance: list[float] = []
        self.q: list[Array] = []
        self.contacts = 0
        self._monitor: Any = None
        self._robot: Any = None

    def _setup(self, ctx: Context, plant: Any) -> None:
        import wbcf
        from wbcf.collision import CollisionModel

        description = ctx.robot.description
        self._robot = wbcf.Robot(description)
        self._monitor = CollisionModel.from_description(description, influence_distance=0.15)
        for name in [n for n in self._monitor.obstacles if n not in self.obstacles]:
            self._monitor.remove_obstacle(name)
        m = plant.model
        self._robot_geoms = {m.geom(g.name).id for g in self._monitor.robot_geoms}
        self._bodies = {name: m.body(name).id for name in ARM_BODIES}

    def record(self, ctx: Context, plant: Any) -> None:
        if self._monitor is None:
            self._setup(ctx, plant)
        vision = ctx.vision
        tool = vision.markers[self.tool_marker].transform_to_world(plant)
        hand = vision.markers[self.hand_marker].transform_to_world(plant)
        desired = hand * self.offset
        self.t.append(float(plant.data.time))
        self.error.append(
            np.concatenate(
                (
                    tool.translation - desired.translation,
                    pin.log3(tool.rotation @ desired.rotation.T),
                )
            )
        )
        self.tool.append(np.array(tool.translation))
        d = plant.data
        for name, body in self._bodies.items():
            self._monitor.set_obstacle_pose(
                name, pin.SE3(d.xmat[body].reshape(3, 3).copy(), d.xpos[body].copy())
            )
        q = np.array(d.qpos[plant.qpos_addresses])
        self._robot.update(q, np.zeros_like(q))
        distances = self._monitor.measure(self._robot)
        obstacles = [d for (_, b), d in distances.items() if b in self._monitor.obstacles]
        others = [d for (_, b), d in distances.items() if b not in self._monitor.obstacles]
        self.obstacle.append(min(obstacles, default=math.inf))
        self.self_distance.append(min(others, default=math.inf))
        self.q.append(q)
        for i in range(d.ncon):
            g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            self.contacts += (g1 in self._robot_geoms) != (g2 in self._robot_geoms)

    def score(self, result: Any) -> dict[str, Any]:
        t = np.asarray(self.t)
        error = np.linalg.norm(np.asarray(self.error)[:, :3], axis=1)
        angle = np.linalg.norm(np.asarray(self.error)[:, 3:], axis=1)
        # a run that ended before its visual task started (a short --set max_duration) has
        # no visibility recorded: nothing was seen, and nothing tracked
        unseen = np.zeros(len(t), dtype=bool)
        seen = np.asarray(
            result.vision.get(f"{self.task}/target_seen", unseen), dtype=bool
        ) & np.asarray(result.vision.get(f"{self.task}/marker_seen", unseen), dtype=bool)
        phase = np.array([result.visits[i].name for i in result.phase_index])
        tracking = (
            seen
            & np.isin(phase, self.tracking_phases)
            & ~acquiring(t, error, result.visits, self.tracking_phases, self.tolerance)
        )
        lost_at = t[1:][~seen[1:] & seen[:-1] & np.isin(phase[1:], self.tracking_phases)]
        tool = np.asarray(self.tool)
        speed = np.r_[0.0, np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(t)]
        holds = []
        for t_lost in lost_at:
            after = t[(t > t_lost) & seen]
            t_back = after[0] if after.size else t[-1]
            window = (t >= t_lost + self.hold_delay) & (t < t_back)
            holds.append(float(speed[window].max()) if window.any() else math.nan)
        recovered = []
        if self.rig_moved_at is not None:
            # from the move until the error is under tolerance again, tracking resumed
            resumed = [
                v.start for v in result.visits if v.name == "track" and v.start > self.rig_moved_at
            ]
            under = t[(t >= (resumed[0] if resumed else math.inf)) & (error < self.tolerance)]
            recovered.append(float(under[0] - self.rig_moved_at) if under.size else math.inf)
        q = np.asarray(self.q)
        robot = result.robot
        lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
        joint_margin = float(np.min(np.minimum(q - lower, upper - q)))
        q3 = float(np.min(np.abs(q[:, 2])))
        tracked, turned = error[tracking], angle[tracking]
        if not tracked.size:  # no tick tracked a seen target: no figure, and not passed
            tracked = turned = np.array([math.nan])
        out: dict[str, Any] = {
            "tracking_error_median_mm": float(np.median(tracked) * 1e3),
            "tracking_error_p95_mm": float(np.percentile(tracked, 95) * 1e3),
            "tracking_error_max_mm": float(tracked.max() * 1e3),
            "tracking_angle_median_deg": float(np.degrees(np.median(turned))),
            "seen_fraction": float(seen.mean()),
            "losses": len(lost_at),
            "hold_speed_max_mm_s": [h * 1e3 for h in holds],
            "rig_recovery_s": recovered,
            "min_obstacle_distance_mm": float(min(self.obstacle) * 1e3),
            "min_self_distance_mm": float(min(self.self_distance) * 1e3),
            "obstacle_violations": int(np.sum(np.asarray(self.obstacle) < self.safety - 1e-4)),
            "contacts": int(self.contacts),
            "joint_limit_margin_rad": joint_margin,
            "q3_min_rad": q3,
            "q3_band_violations": int(np.sum(np.abs(q[:, 2]) < self.band)),
        }
        out["passed"] = bool(
            result.outcome == "success"
            and out["tracking_error_median_mm"] < self.tolerance * 1e3
            and out["obstacle_violations"] == 0
            and out["contacts"] == 0
            and joint_margin > 0.0
            and out["q3_band_violations"] == 0
            and all(h < 1e-3 for h in holds)
            and all(r < 3.0 for r in recovered)
        )
        return out


__all__ = [
    "ARM_BODIES",
    "HandPath",
    "HriCell",
    "HriMetrics",
    "Person",
    "PersonMotion",
    "acquiring",
    "cell_xml",
    "elbow_position",
    "hri_cell_scene",
    "hri_person",
    "minimum_jerk",
]
