"""Peg-in-hole with a spiral search, in MuJoCo (dissertation §8.6.4): the reference Python.

A round peg goes into a chamfer-free hole of a task board (NIST sizes: 16 mm in 16.5 mm,
12 mm in 12.2 mm) whose true position is offset from the nominal one by up to 10 mm, unknown
to the controller. The phases are a small state machine over two stacks (one Controller each):

1. ``approach`` — hybrid force/motion (:class:`~wbcf.tasks.ContactForceTask`): force control
   along world z toward the push (5 N), pose held on the other axes above the nominal hole. Ends
   when the wrist sensor reads the push for a dwell time; the tip height then is the measured
   surface.
2. ``search`` — same stack; the pose target of x, y runs along an Archimedean spiral around the
   nominal hole (pitch = the diametral clearance, constant tangential speed) while z keeps the
   push. Ends when the tip starts to fall, ``drop_start`` below the measured surface (to
   ``confirm``), or at the spiral's last turn (failed).
   ``confirm`` — same stack, x, y held where the tip started to fall: the hole is found when
   the tip is ``drop`` below the surface for ``drop_dwell`` (to ``insert``); if it comes back
   up, or does not fall that far within ``confirm_timeout``, back to ``search``, which
   resumes the spiral where it stopped.
3. ``insert`` — a pose task (:class:`~wbcf.tasks.PoseTask`): x, y held where the hole was
   found, z down to the insertion depth at a bounded speed. Ends at the depth (done), or on a
   timeout or an excessive force (failed).

Each phase reads only the plant's joint state and its wrist wrench
(``plant.wrench(gravity_compensated=True)``); the board's ground truth (site ``hole``) is read
only to score the result.

The application itself is the task graph ``apps/peg_in_hole.yaml`` (run over seeds with
``wbcf campaign peg_in_hole --seeds 20``); this module is its independent reference in plain
Python (tests/test_app_graphs.py checks that both find the same hole in the same time), and
holds the scoring both use (:func:`insertion_error`, :func:`search_force_statistics`,
:class:`InsertionMetrics`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

import wbcf
from wbcf.apps.peg_board import NOMINAL_HOLE_XY, SURFACE_HEIGHT, peg_board_xml
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.errors import ConfigurationError
from wbcf.filters import LowPass
from wbcf.graph.model import Context, Metrics
from wbcf.graph.paths import SpiralPath
from wbcf.tasks import ContactForceTask, PoseTask, PostureTask

Array = npt.NDArray[np.float64]

#: The tip less than this fraction of ``drop_start`` (the drop that stops the spiral) below the
#: measured surface is still on it: the search force is scored up to the last such tick.
SURFACE_BAND_FRACTION = 0.2
#: TX90 start: flange pointing down, peg tip at (0.640, 0.050, 0.494), 4 mm above the board.
Q0 = np.array([0.0, 0.5, 1.5, 0.0, np.pi - 2.0, 0.0])
#: Tool tip pointing down: tool axes to world (x flipped, z down).
TOOL_DOWN = np.diag([-1.0, 1.0, -1.0])


@dataclass(frozen=True)
class PegSize:
    """A peg and its hole: diameters [m] and the tool description."""

    peg_diameter: float
    hole_diameter: float
    tool: str

    @property
    def clearance(self) -> float:
        """Diametral clearance [m]."""
        return self.hole_diameter - self.peg_diameter


#: The NIST task-board pairs.
SIZES = {
    "16": PegSize(0.016, 0.0165, "peg"),
    "12": PegSize(0.012, 0.0122, "peg_12"),
}


@dataclass(frozen=True)
class PegInHoleConfig:
    """Parameters of the application (SI units).

    Attributes:
        contact_force: push on the surface during approach and search [N].
        contact_fraction: the fraction of it that counts as contact; contact_dwell: held this
        long [s].
        search_speed: tangential speed along the spiral [m/s].
        search_pitch: radial distance between turns [m]; None: the diametral clearance.
        search_radius: last radius of the spiral [m].
        search_max_rate: bound on the spiral's angular rate near its centre [rad/s].
        drop: tip below the measured surface that counts as the hole [m];
        drop_dwell: held this long [s]; drop_start: tip below the surface that stops the
        spiral to confirm [m]; confirm_timeout: time to reach ``drop`` before resuming the
        search [s].
        insert_depth: depth to insert to, below the measured surface [m];
        insert_speed: insertion speed [m/s]; insert_timeout [s]; insert_force_limit: push
        that aborts the insertion (jammed) [N].
        kp_search: stiffness of the contact task's pose axes [1/s²]; kp_force, ki_force,
        force_damping, integral_limit: its force law (ContactForceTask); approach_damping:
        its force_damping during the approach (sets the approach speed, ≈ 5 mm/s).
        kp_insert: stiffness of the insertion pose task [1/s²].
        offset_radius: the hole's true position is uniform in a disk of this radius around the
        nominal one [m].
        control_dt, physics_dt: control period and physics step [s].
        settle: time held after reaching the depth, before scoring [s].
    """

    contact_force: float = 5.0
    contact_fraction: float = 0.9
    contact_dwell: float = 0.1
    search_speed: float = 0.020
    search_pitch: float | None = None
    search_radius: float = 0.015
    search_max_rate: float = 4 * math.pi
    drop: float = 0.0004
    drop_dwell: float = 0.2
    drop_start: float = 0.00005
    confirm_timeout: float = 0.5
    insert_depth: float = 0.020
    insert_speed: float = 0.010
    insert_timeout: float = 5.0
    insert_force_limit: float = 30.0
    kp_search: float = 2500.0
    kp_force: float = 0.5
    ki_force: float = 20.0
    force_damping: float = 50.0
    approach_damping: float = 150.0
    integral_limit: float = 2.0
    kp_insert: float = 400.0
    sensor_cutoff: float | None = 50.0
    offset_radius: float = 0.010
    control_dt: float = 0.002
    physics_dt: float = 0.001
    settle: float = 0.3


@dataclass
class PegInHoleResult:
    """Outcome and measurements of one run (lengths [m], times [s], forces [N]).

    ``depth``, ``lateral`` and ``tilt`` [rad] are measured on the plant against the true hole
    axis at the end; ``force_rms_error`` is the RMS of (push − contact_force) during the search
    on the surface (up to the final drop into the hole), from the wrist sensor as the
    controller read it (``sensor_cutoff`` low-pass); ``contact_rms_error`` the same from MuJoCo's
    own contact forces each tick, ``contact_rms_error_10ms`` of their 10 ms means;
    ``penetration`` the deepest contact penetration MuJoCo reported (any phase: the largest is
    the peg's impact on the hole's wall as it falls in), ``penetration_surface`` the deepest
    while searching on the surface. ``insert_depth`` is the depth the run inserts to.
    """

    size: str
    solver: str
    seed: int
    hole_offset: tuple[float, float]
    insert_depth: float = 0.020
    outcome: str = "running"
    phase_times: dict[str, float] = field(default_factory=dict)
    search_time: float = math.nan
    false_alarms: int = 0
    surface: float = math.nan
    found_xy: tuple[float, float] = (math.nan, math.nan)
    depth: float = math.nan
    lateral: float = math.nan
    tilt: float = math.nan
    force_mean: float = math.nan
    force_rms_error: float = math.nan
    force_peak_error: float = math.nan
    contact_rms_error: float = math.nan
    contact_rms_error_10ms: float = math.nan
    insert_force_max: float = math.nan
    penetration: float = 0.0
    penetration_surface: float = 0.0
    sim_time: float = 0.0
    wall_time: float = 0.0
    solver_ok: bool = True

    @property
    def inserted(self) -> bool:
        """At least ``insert_depth`` deep, < 1 mm from the hole axis, < 5° tilt."""
        return (
            self.outcome == "done"
            and self.depth >= self.insert_depth - 1e-6
            and self.lateral < 0.001
            and self.tilt < math.radians(5.0)
        )


def hole_offset(seed: int, radius: float = 0.010) -> Array:
    """The hole's true offset from nominal for a seed: uniform in a disk of ``radius`` [m]."""
    rng = np.random.default_rng(seed)
    r = radius * math.sqrt(rng.uniform())
    phi = rng.uniform(0.0, 2 * math.pi)
    return np.array([r * math.cos(phi), r * math.sin(phi)])


def contact_force_z(data: mujoco.MjData) -> float:
    """Vertical part of MuJoCo's normal contact forces, summed (elliptic cones) [N]."""
    return _force_z(data, data.contact) if data.ncon else 0.0


def contact_readings(data: mujoco.MjData) -> tuple[float, float]:
    """The deepest penetration of MuJoCo's contacts (−min dist, 0 without contact) [m] and
    :func:`contact_force_z` [N], from one view of the contacts."""
    if not data.ncon:
        return 0.0, 0.0
    contact = data.contact  # a new view of every field each time it is read: once
    return _penetration(contact.dist), _force_z(data, contact)


# Both read the contacts' fields whole: data.contact has ncon entries.
def _force_z(data: mujoco.MjData, contact: Any) -> float:
    address = contact.efc_address
    normal_z = np.abs(contact.frame[:, 2])
    if min(address.tolist()) >= 0:  # every contact has its rows: no selection (the same dot)
        return float(data.efc_force[address].dot(normal_z))
    valid = address >= 0
    return float(data.efc_force[address[valid]] @ normal_z[valid])


def _penetration(dist: Array) -> float:
    """−min(dist), the least of the floats (numpy's where a zero's sign or a NaN could make
    them differ)."""
    distances = dist.tolist()
    least = min(distances)
    if least == 0.0 or math.isnan(sum(distances)):
        least = float(dist.min())
    return -least


def _applied_force_z(robot: wbcf.Robot) -> float:
    """Force the robot applies on the environment along world z, from the wrist sensor [N]."""
    if robot.wrench is None:
        return 0.0
    return float(-(robot.rotation(robot.sensor_frame) @ robot.wrench[:3])[2])


class PegInHole:
    """One peg-in-hole run: the scene, the two stacks and the phase machine, which is the
    closed loop's hook (:class:`wbcf.loop.Hook`: :meth:`before`, :meth:`after`, :meth:`stop`).

    Args:
        size: "16" (16 mm peg, 16.5 mm hole) or "12" (12 mm, 12.2 mm), or a PegSize.
        solver: "nullspace" or "hqp".
        seed: seed of the hole's offset from nominal.
        config: the application parameters.
    """

    def __init__(
        self,
        size: str | PegSize = "16",
        solver: str = "nullspace",
        seed: int = 0,
        config: PegInHoleConfig | None = None,
    ) -> None:
        if isinstance(size, str):
            if size not in SIZES:
                raise ConfigurationError(f"unknown size {size!r}; sizes are: {sorted(SIZES)}")
            self.size_name, self.size = size, SIZES[size]
        else:
            self.size_name, self.size = f"{size.peg_diameter * 1e3:g}", size
        self.config = cfg = config or PegInHoleConfig()
        self.nominal = np.array(NOMINAL_HOLE_XY)
        self.offset = hole_offset(seed, cfg.offset_radius)
        self.scene = peg_board_xml(
            self.size.hole_diameter, self.nominal + self.offset, SURFACE_HEIGHT
        )
        self.description = wbcf.Description("tx90", tool=self.size.tool, scene=self.scene)
        self.robot = wbcf.Robot(self.description)
        self.plant = wbcf.MujocoPlant(
            self.description, control_dt=cfg.control_dt, physics_dt=cfg.physics_dt
        )
        self.result = PegInHoleResult(
            self.size_name,
            solver,
            seed,
            (float(self.offset[0]), float(self.offset[1])),
            cfg.insert_depth,
        )
        self.plant.reset(Q0)
        self.robot.update(Q0, np.zeros(6))
        start = pin.SE3(TOOL_DOWN, np.array([*self.nominal, self.robot.position("tool/tip")[2]]))
        safety = [JointLimits(), TorqueLimits()]
        self.contact = ContactForceTask(
            "tool/tip",
            start,
            force_axes=("z",),
            force=(-cfg.contact_force,),
            kp_force=cfg.kp_force,
            ki_force=cfg.ki_force,
            force_damping=cfg.approach_damping,
            integral_limit=cfg.integral_limit,
            dt=cfg.control_dt,
            kp=cfg.kp_search,
        )
        self.insert = PoseTask(
            "tool/tip", start, kp=cfg.kp_insert, max_linear_speed=cfg.insert_speed
        )
        posture = PostureTask(Q0)
        self.controllers = {
            "contact": wbcf.Controller(
                self.robot, wbcf.Stack(safety, self.contact, posture), solver, cfg.control_dt
            ),
            "insert": wbcf.Controller(
                self.robot,
                wbcf.Stack([JointLimits(), TorqueLimits()], self.insert, PostureTask(Q0)),
                solver,
                cfg.control_dt,
            ),
        }
        pitch = self.size.clearance if cfg.search_pitch is None else cfg.search_pitch
        self.spiral = SpiralPath(
            pitch, cfg.search_speed, cfg.search_radius, max_rate=cfg.search_max_rate
        )
        self.phase = "approach"
        self.phase_start = 0.0
        self.search_start = math.nan
        self.since: float | None = None  # start of the current condition's dwell
        from wbcf.loop import Log  # here: validating a task-graph file needs no control loop

        self.log = Log(joint_names=list(self.plant.joint_names))
        self.loop: Any = None  # the closed loop of the run (wbcf.loop.ClosedLoop)
        self.max_time = math.inf
        self.phase_log: list[str] = []
        self.push: list[float] = []  # force applied along −z [N], per tick
        self.tip: list[Array] = []
        self.penetration: list[float] = []  # deepest contact penetration per tick [m]
        self.contact_force: list[float] = []  # MuJoCo's contact force along z per tick [N]

    # ------------------------------------------------------------------ phases
    def _held(self, condition: bool, t: float, dwell: float) -> bool:
        """Whether ``condition`` has held for ``dwell`` seconds up to time t."""
        if not condition:
            self.since = None
            return False
        if self.since is None:
            self.since = t
        return t - self.since >= dwell - 1e-9

    def _enter(self, phase: str, t: float) -> None:
        times = self.result.phase_times
        times[self.phase] = times.get(self.phase, 0.0) + t - self.phase_start
        self.phase, self.phase_start, self.since = phase, t, None

    def _hold(self, xy: npt.ArrayLike) -> None:
        """Pose target of the contact task: tool down at (x, y), no feed-forward motion."""
        target = self.contact.target
        assert target is not None
        x, y = np.asarray(xy, dtype=np.float64)[:2]
        self.contact.set_target(pin.SE3(TOOL_DOWN, np.array([x, y, target.translation[2]])))
        self.contact.set_target_motion(None, None)

    def _update_phase(self, t: float) -> None:
        """Phase transitions and targets, from the state the robot was updated with."""
        cfg, robot = self.config, self.robot
        tip = robot.position("tool/tip")
        push = -_applied_force_z(robot)
        if self.phase == "approach":
            if self._held(push >= cfg.contact_fraction * cfg.contact_force, t, cfg.contact_dwell):
                self.result.surface = float(tip[2])
                self.contact.force_damping = cfg.force_damping
                self.search_start = t
                self._enter("search", t)
        elif self.phase == "search":
            if self.result.surface - tip[2] >= cfg.drop_start:
                self._hold(tip)  # stop the spiral where the tip fell in
                self._enter("confirm", t)
                return
            if self.spiral.done(t):
                self.result.outcome = "not found"
                self._enter("failed", t)
                return
            self.spiral.advance(cfg.control_dt)
            offset, v, a = self.spiral.point()
            self._hold(self.nominal + offset[:2])
            self.contact.set_target_motion(
                np.array([v[0], v[1], 0, 0, 0, 0]), np.array([a[0], a[1], 0, 0, 0, 0])
            )
        elif self.phase == "confirm":
            drop = self.result.surface - tip[2]
            if self._held(drop >= cfg.drop, t, cfg.drop_dwell):
                self.result.found_xy = (float(tip[0]), float(tip[1]))
                self.result.search_time = t - self.search_start
                z = self.result.surface - cfg.insert_depth - 0.001
                self.insert.set_target(pin.SE3(TOOL_DOWN, np.array([tip[0], tip[1], z])))
                self._enter("insert", t)
            elif drop < cfg.drop_start or (
                self.since is None and t - self.phase_start >= cfg.confirm_timeout
            ):
                self.result.false_alarms += 1
                self._enter("search", t)  # a false alarm: resume the spiral where it stopped
        elif self.phase == "insert":
            depth = self.result.surface - tip[2]
            if depth >= cfg.insert_depth:
                self._enter("settle", t)
            elif t - self.phase_start > cfg.insert_timeout or push > cfg.insert_force_limit:
                self.result.outcome = "jammed"
                self._enter("failed", t)
        elif self.phase == "settle" and t - self.phase_start >= cfg.settle:
            self.result.outcome = "done"
            self._enter("done", t)

    def controller(self) -> wbcf.Controller:
        return self.controllers["insert" if self.phase in ("insert", "settle") else "contact"]

    # ------------------------------------------------------------------ loop
    def run(self, max_time: float | None = None) -> PegInHoleResult:
        """Run the phases to the end (done or failed) or ``max_time`` [s] of simulated time.

        The run is a :class:`~wbcf.loop.ClosedLoop` whose hook is this object: its
        :meth:`before` picks the phase's stack, :meth:`after` records, :meth:`stop` takes the
        transitions. The wrist sensor is read through the loop's fault monitor, with the
        sensor's low-pass (``sensor_cutoff``).
        """
        from wbcf.faults import FaultMonitor  # here: validating a task-graph file needs no
        from wbcf.loop import ClosedLoop  # control loop

        cfg = self.config
        if max_time is None:
            search = math.pi * cfg.search_radius**2 / self.spiral.pitch
            max_time = 3.0 + search / cfg.search_speed + cfg.insert_timeout + cfg.settle + 2.0
        plant, robot = self.plant, self.robot
        sensor = None if cfg.sensor_cutoff is None else LowPass(cfg.sensor_cutoff, cfg.control_dt)
        monitor = FaultMonitor(robot, cfg.control_dt, wrench_filter=sensor)
        self.loop = ClosedLoop(self.controller(), plant, [self], monitor=monitor)
        self.log = self.loop.log
        wall = time.perf_counter()
        self.max_time = max_time
        self.loop.run(math.ceil((max_time - plant.time) / cfg.control_dt) + 1)
        res = self.result
        if self.phase not in ("done", "failed"):  # "timeout", or how the loop ended the run
            res.outcome = "timeout" if self.log.outcome == "completed" else self.log.outcome
        res.sim_time = plant.time
        res.wall_time = time.perf_counter() - wall
        res.penetration = max(self.penetration, default=0.0)
        res.solver_ok = all(self.log.ok)
        self._score()
        return res

    def before(self, tick: Any) -> None:
        """The loop's hook before each command: the stack of the phase."""
        assert self.loop is not None
        self.loop.controller = self.controller()

    def after(self, tick: Any) -> None:
        """The loop's hook after each step: what the scoring reads (the robot holds the state
        of the tick's start, the plant that of its end)."""
        robot, d = self.robot, self.plant.data
        self.phase_log.append(self.phase)
        self.push.append(-_applied_force_z(robot))
        self.tip.append(robot.position("tool/tip"))
        depth, force = contact_readings(d)
        self.penetration.append(depth)
        self.contact_force.append(force)

    def stop(self, tick: Any) -> str | None:
        """The loop's stop condition: the phase transitions, at the tick's end, from the state
        the robot was updated with at its start (one tick late); the outcome once done or
        failed, "timeout" at ``max_time``."""
        self._update_phase(tick.after.t)
        if self.phase in ("done", "failed"):
            return self.result.outcome
        return "timeout" if tick.after.t >= self.max_time else None

    def _score(self) -> None:
        """Depth, lateral error and tilt against the true hole axis; search force statistics."""
        res = self.result
        res.depth, res.lateral, res.tilt = insertion_error(self.plant)
        phases = np.asarray(self.phase_log)
        stats = search_force_statistics(
            phases,
            ("search", "confirm"),
            res.outcome in ("done", "jammed"),
            res.surface - np.asarray(self.tip)[:, 2] if self.tip else np.zeros(0),
            np.asarray(self.push),
            np.asarray(self.contact_force),
            np.asarray(self.penetration),
            self.config.contact_force,
            self.config.control_dt,
            SURFACE_BAND_FRACTION * self.config.drop_start,
        )
        for key, value in stats.items():
            setattr(res, key, value)
        inserting = phases == "insert"
        if inserting.any():
            res.insert_force_max = float(np.abs(np.asarray(self.push)[inserting]).max())


def insertion_error(
    plant: wbcf.MujocoPlant, frame: str = "tool/tip", hole_site: str = "hole"
) -> tuple[float, float, float]:
    """Depth below the hole's top [m], distance from its axis [m] and tilt of the tool axis from
    it [rad], measured on the plant (the ground truth the controller never reads)."""
    plant.forward()
    m, d = plant.model, plant.data
    hole = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, hole_site)]
    tip_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, frame)
    tip = d.site_xpos[tip_site]
    axis = d.site_xmat[tip_site].reshape(3, 3)[:, 2]
    return (
        float(hole[2] - tip[2]),
        float(np.linalg.norm(tip[:2] - hole[:2])),
        float(math.acos(min(1.0, -axis[2]))),
    )


def search_force_statistics(
    phases: npt.NDArray[np.str_],
    search_phases: Sequence[str],
    found: bool,
    drop: Array,
    push: Array,
    contact_force: Array,
    penetration: Array,
    force: float,
    dt: float,
    surface_band: float = 1e-5,
) -> dict[str, float]:
    """Force statistics of the search on the surface (per-tick arrays).

    The search on the surface runs through ``search_phases`` up to the final fall into the hole
    (when ``found``): the last tick the tip was less than ``surface_band`` below the surface
    (``drop``; the application's is :data:`SURFACE_BAND_FRACTION` of its ``drop_start``, the
    drop that stops the spiral); earlier near misses and false alarms stay in. ``push`` is the
    force along −z the controller read (wrist sensor), ``contact_force`` MuJoCo's own,
    ``penetration`` the deepest contact.
    """
    searching = np.isin(phases, list(search_phases))
    if found and searching.any():
        on_surface = np.flatnonzero(searching & (drop < surface_band))
        if on_surface.size:
            searching[on_surface[-1] + 1 :] = False
    out: dict[str, float] = {}
    if not searching.any():
        return out
    error = push[searching] - force
    truth = contact_force[searching] - force
    out["penetration_surface"] = float(penetration[searching].max())
    out["force_mean"] = float(push[searching].mean())
    out["force_rms_error"] = float(np.sqrt(np.mean(error**2)))
    out["force_peak_error"] = float(np.abs(error).max())
    out["contact_rms_error"] = float(np.sqrt(np.mean(truth**2)))
    window = max(1, round(0.010 / dt))
    if truth.size >= window:
        mean = np.convolve(truth, np.ones(window) / window, mode="valid")
        out["contact_rms_error_10ms"] = float(np.sqrt(np.mean(mean**2)))
    return out


class InsertionMetrics(Metrics):
    """Scores a peg-in-hole task graph (the ``peg_in_hole`` metrics of a file): inserted or
    not against the true hole, the search time and the search force, as
    :class:`PegInHole` scores the Python reference.

    Args:
        force: the push while searching [N] (the file's ``|${push}|``).
        depth: the depth the peg must reach [m] (the file's ``${insert_depth}``).
        frame, hole_site: the tool point and the scene's site at the hole's top.
        lateral, tilt: bounds on the distance from the hole axis [m] and the tilt [rad].
        surface_band: the tip less than this below the surface is on it [m] (see
            :func:`search_force_statistics`).
        surface: the stored surface height; search_phases, insert_phase: the phases' names.
    """

    def __init__(
        self,
        force: float,
        depth: float,
        frame: str = "tool/tip",
        hole_site: str = "hole",
        lateral: float = 0.001,
        tilt: float = math.radians(5.0),
        surface_band: float = 1e-5,
        surface: str = "surface_z",
        search_phases: Sequence[str] = ("search", "confirm"),
        insert_phase: str = "insert",
    ) -> None:
        self.frame, self.hole_site = frame, hole_site
        self.limits = (depth, lateral, tilt)
        self.force, self.surface, self.surface_band = force, surface, surface_band
        self.search_phases, self.insert_phase = tuple(search_phases), insert_phase
        self.phases: list[str] = []
        self.push: list[float] = []
        self.tip_z: list[float] = []
        self.penetration: list[float] = []
        self.contact_force: list[float] = []

    def record(self, ctx: Context, plant: Any) -> None:
        d = plant.data
        self.phases.append(ctx.phase)
        self.push.append(-float(ctx.applied_force()[2]))
        self.tip_z.append(float(ctx.robot.placement_views(ctx.frame_id(self.frame))[1][2]))
        depth, force = contact_readings(d)
        self.penetration.append(depth)
        self.contact_force.append(force)

    def score(self, result: Any) -> dict[str, Any]:
        depth, lateral, tilt = insertion_error(result.plant, self.frame, self.hole_site)
        starts: dict[str, float] = {}
        for visit in result.visits:
            starts.setdefault(visit.name, visit.start)
        search_start = starts.get(self.search_phases[0], math.nan)
        found = self.insert_phase in starts
        surface = float(result.store.get(self.surface, math.nan))
        stats = search_force_statistics(
            np.asarray(self.phases),
            self.search_phases,
            found,
            surface - np.asarray(self.tip_z),
            np.asarray(self.push),
            np.asarray(self.contact_force),
            np.asarray(self.penetration),
            self.force,
            result.log.t[1] - result.log.t[0] if len(result.log.t) > 1 else 0.002,
            self.surface_band,
        )
        out: dict[str, Any] = {
            "depth_mm": 1e3 * depth,
            "lateral_mm": 1e3 * lateral,
            "tilt_deg": math.degrees(tilt),
            "search_time_s": starts[self.insert_phase] - search_start if found else math.nan,
            "false_alarms": max(
                0, sum(v.name == self.search_phases[-1] for v in result.visits) - int(found)
            ),
            "surface_m": surface,
            "penetration_um": 1e6 * max(self.penetration, default=0.0),
        }
        units = {"penetration_surface": ("_um", 1e6)}
        for key, value in stats.items():
            suffix, scale = units.get(key, ("_N", 1.0))
            out[key + suffix] = scale * value
        max_depth, max_lateral, max_tilt = self.limits
        out["passed"] = bool(
            result.outcome == "success"
            and depth >= max_depth - 1e-6
            and lateral < max_lateral
            and tilt < max_tilt
        )
        return out


def run_peg_in_hole(
    size: str = "16",
    solver: str = "nullspace",
    seed: int = 0,
    config: PegInHoleConfig | None = None,
) -> PegInHoleResult:
    """One run of the application; see :class:`PegInHole`."""
    return PegInHole(size, solver, seed, config).run()


def format_run(r: PegInHoleResult) -> str:
    """One line for a run."""
    offset = 1e3 * math.hypot(*r.hole_offset)
    return (
        f"{r.size:>3} {r.solver:>9} seed {r.seed:>2} offset {offset:5.2f} mm {r.outcome:>9} "
        f"search {r.search_time:6.2f} s depth {1e3 * r.depth:6.2f} mm "
        f"lateral {1e3 * r.lateral:6.3f} mm tilt {math.degrees(r.tilt):6.4f}° "
        f"F {r.force_mean:5.2f} N RMS err {r.force_rms_error:5.3f} N (contact 10 ms "
        f"{r.contact_rms_error_10ms:5.3f}) pen {1e6 * r.penetration:5.1f} µm "
        f"wall {r.wall_time:5.1f} s"
    )


__all__ = [
    "Q0",
    "SIZES",
    "SURFACE_BAND_FRACTION",
    "TOOL_DOWN",
    "InsertionMetrics",
    "PegInHole",
    "PegInHoleConfig",
    "PegInHoleResult",
    "PegSize",
    "contact_force_z",
    "contact_readings",
    "format_run",
    "hole_offset",
    "insertion_error",
    "run_peg_in_hole",
    "search_force_statistics",
]
