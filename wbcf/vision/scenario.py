"""The TX90 visual-servoing scene of chapters 5-6 and a closed-loop runner that logs it.

The scene: the TX90 (``models/tx90.xml``) simulated in MuJoCo, an 8 cm marker on a bracket
beside its flange (printed face along the flange's y axis, centre 10 cm off the flange axis),
and a stereo pair of 640×480 cameras (f = 800 px, baseline 0.25 m) on a tripod that the
controller does not know. The end-effector pose :math:`W_b = [X_b; \\theta_b]` of §5.6 is the
flange's (position and ZYX Euler angles in the base frame); the controlled point is the
marker centre.

:func:`rig_facing` puts the rig in front of a marker pose; :func:`inverse_kinematics` finds a
configuration for a marker pose; :func:`simulate` closes the loop (sensor at 30 Hz with
latency, controller at 500 Hz, MuJoCo) and logs what the comparison needs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.description import Description
from wbcf.errors import ConfigurationError, WbcfError
from wbcf.robot import Robot
from wbcf.sim import MujocoPlant
from wbcf.vision.camera import PinholeCamera, look_at
from wbcf.vision.geometry import rotation_zyx
from wbcf.vision.sensor import Marker, MarkerSensor, Obstacle, StereoFrame
from wbcf.vision.stereo import StereoRig
from wbcf.vision.virtual import VirtualCamera

if TYPE_CHECKING:
    from wbcf.solvers.command import Command

Array = npt.NDArray[np.float64]

#: The cameras' intrinsics (both): 640×480, f = 800 px, principal point at the centre.
CAMERA = PinholeCamera(fx=800.0, fy=800.0, cx=320.0, cy=240.0, width=640, height=480)
#: Stereo baseline [m].
BASELINE = 0.25
#: Side of the marker [m].
MARKER_SIZE = 0.08
#: The marker on the flange: face along the flange's y axis, centre 0.1 m along y and 0.03 m
#: back along z (maps marker coordinates to flange coordinates).
MARKER_PLACEMENT = pin.SE3(
    np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]), np.array([0.0, 0.1, -0.03])
)
#: The virtual orthogonal cameras: λ = 50 m, fβ = 5·10⁴ px (1 px of X_s ≈ 1 mm near O_v): far
#: enough for the map X_b → X_s to be nearly affine over the robot's workspace (a straight line
#: in X_s bends by 0.2 % of its length over test 1's move at λ = 50 m, 1 % at λ = 10 m).
VIRTUAL = VirtualCamera(f_beta=5.0e4, lam=50.0)
#: Control period and physics step [s].
DT = 0.002
PHYSICS_DT = 0.001


def tool_marker(name: str = "tool") -> Marker:
    """The marker on the TX90's flange."""
    return Marker(name, MARKER_SIZE, "flange", MARKER_PLACEMENT)


def stereo_rig(camera: PinholeCamera = CAMERA, baseline: float = BASELINE) -> StereoRig:
    """The rectified stereo pair."""
    return StereoRig.parallel(camera, baseline)


def pose_from_euler(W: npt.ArrayLike) -> pin.SE3:
    """:math:`W = [X, Y, Z, \\alpha, \\beta, \\gamma]` (position [m], ZYX Euler angles [rad]) as
    an SE3 (maps the frame's coordinates to the base's)."""
    W = np.asarray(W, dtype=np.float64)
    return pin.SE3(rotation_zyx(W[3:]), W[:3].copy())


def rig_facing(
    transform_marker_to_world: pin.SE3,
    distance: float = 1.4,
    lift: float = 0.3,
    side: float = 0.0,
) -> pin.SE3:
    """A rig placement in front of a marker pose: the left camera's pose in the world.

    The left camera sits ``distance`` along the marker's normal (+z), raised by ``lift`` and
    moved by ``side`` horizontally (perpendicular to the normal), looking at the marker
    centre, image upright.
    """
    T = transform_marker_to_world
    normal = np.asarray(T.rotation)[:, 2]
    horizontal = np.cross([0.0, 0.0, 1.0], normal)
    if np.linalg.norm(horizontal) > 1e-9:
        horizontal /= np.linalg.norm(horizontal)
    centre = np.asarray(T.translation)
    eye = centre + distance * normal + np.array([0.0, 0.0, lift]) + side * horizontal
    return look_at(eye, centre)


def perturbed_rotation(
    R: npt.ArrayLike, relative_error: float, axis: npt.ArrayLike = (1.0, 1.0, 1.0)
) -> Array:
    """A rotation with a relative error: :math:`\\hat R = E R`, :math:`\\lVert \\hat R - R
    \\rVert_F = \\epsilon \\lVert R \\rVert_F`.

    E turns about ``axis`` (in the frame R maps to, e.g. the left camera's for
    :math:`R_{C_l}^b`) by :math:`\\phi = 2\\arcsin(\\epsilon\\sqrt{3} / 2\\sqrt{2})`, since
    :math:`\\lVert E R - R \\rVert_F = 2\\sqrt2 \\sin(\\phi/2)` and
    :math:`\\lVert R \\rVert_F = \\sqrt 3`: a 20 % error (§5.6.1) is φ = 14.07°, 10 % is 7.02°.
    """
    eps = float(relative_error)
    s = eps * math.sqrt(3.0) / (2.0 * math.sqrt(2.0))
    if not 0.0 <= s <= 1.0:
        raise ConfigurationError(f"relative rotation error must be in [0, 1.63], got {eps!r}")
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    return pin.exp3(2.0 * math.asin(s) * a) @ np.asarray(R, dtype=np.float64)


def _solve_pose(
    robot: Robot,
    data: pin.Data,
    frame_id: int,
    q: Array,
    target: pin.SE3,
    iterations: int,
    *,
    clip: bool = False,
) -> tuple[Array, float]:
    """Damped Newton on SE(3) from q for the frame to reach ``target`` (clipped to the joint
    limits at every step if ``clip``): the configuration and the last error norm [m, rad]."""
    model = robot.model
    lo, hi = robot.limits.q_min, robot.limits.q_max
    error = math.inf
    for _ in range(iterations):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[frame_id].inverse() * target
        err = pin.log6(M).vector
        error = float(np.linalg.norm(err))
        if error < 1e-11:
            break
        J = pin.Jlog6(M) @ pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
        q = q + np.linalg.solve(J.T @ J + 1e-8 * np.eye(6), J.T @ err)
        if clip:
            q = np.clip(q, lo, hi)
    return q, error


def inverse_kinematics(
    robot: Robot,
    marker: Marker,
    transform_marker_to_world: pin.SE3,
    seed: npt.ArrayLike | None = None,
    *,
    attempts: int = 24,
    rng: np.random.Generator | None = None,
    margin: float = 0.1,
) -> Array:
    """A configuration that puts the marker at a pose (damped Newton on SE(3), restarts).

    Among the solutions found from ``seed`` and random restarts, the one nearest to ``seed``
    (if given) whose joints all keep ``margin`` from their limits and whose wrist keeps away
    from its singularity (|q5| > 0.2) is returned; else the one with the largest margin.

    Raises:
        WbcfError: no solution within the joint limits.
    """
    assert marker.frame is not None
    model = robot.model
    data = model.createData()
    fid = robot.frame_id(marker.frame)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    target = transform_marker_to_world * marker.placement.inverse()
    rng = rng or np.random.default_rng(0)
    starts = [] if seed is None else [np.asarray(seed, dtype=np.float64)]
    starts += [rng.uniform(lo * 0.8, hi * 0.8) for _ in range(attempts)]
    found = []
    for q in starts:
        q, error = _solve_pose(robot, data, fid, np.clip(q, lo, hi), target, 200, clip=True)
        if error < 1e-9:
            found.append(q)
    if not found:
        raise WbcfError("inverse_kinematics: the marker pose is out of reach within the limits")

    def spare(q: Array) -> float:
        return float(np.min(np.minimum(q - lo, hi - q)))

    good = [q for q in found if spare(q) >= margin and abs(q[4]) > 0.2]
    if good:
        if seed is None:
            return max(good, key=spare)
        return min(good, key=lambda q: float(np.linalg.norm(q - starts[0])))
    return max(found, key=spare)


def follow_pose(
    robot: Robot,
    marker: Marker,
    q_from: npt.ArrayLike,
    transform_marker_to_world: pin.SE3,
    *,
    margin: float = 0.1,
    max_step: float = 0.02,
) -> Array:
    """The configuration on ``q_from``'s branch that puts the marker at a pose (continuation).

    The marker is carried from its pose at ``q_from`` to the target along the screw motion
    between them, :math:`T(s) = T_0 \\exp(s \\log(T_0^{-1} T_1))`, in steps of at most
    ``max_step`` (norm of the twist, [m] and [rad]); a Newton iteration on SE(3) from the
    previous configuration solves each step. The joints move continuously, the Jacobian's
    determinant keeps its sign (no singularity is crossed: the shoulder, elbow and wrist stay
    on ``q_from``'s branch) and every joint keeps ``margin`` from its limits all along the
    path, so the result has that margin in the direction of any motion along it. Nothing is
    random: the result depends on ``q_from`` and the pose only.

    Raises:
        WbcfError: a step does not converge, a joint comes within ``margin`` of a limit, or
            the path crosses a singularity (with where along it, ``s`` in [0, 1]).
    """
    assert marker.frame is not None
    model = robot.model
    data = model.createData()
    fid = robot.frame_id(marker.frame)
    lo, hi = robot.limits.q_min, robot.limits.q_max
    names = robot.joint_names
    q = np.asarray(q_from, dtype=np.float64).copy()
    pin.framesForwardKinematics(model, data, q)
    start = data.oMf[fid] * marker.placement
    motion = pin.log6(start.inverse() * transform_marker_to_world).vector
    steps = max(1, math.ceil(float(np.linalg.norm(motion)) / max_step))
    sign = 0.0
    for k in range(steps + 1):
        s = k / steps
        target = start * pin.exp6(s * motion) * marker.placement.inverse()
        q, error = _solve_pose(robot, data, fid, q, target, 50)
        if not error < 1e-9:
            raise WbcfError(f"follow_pose: no convergence at s = {s:.3f} of the path")
        det = float(np.linalg.det(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)))
        if sign == 0.0:
            sign = math.copysign(1.0, det)
        elif det * sign <= 0.0:
            raise WbcfError(f"follow_pose: the path crosses a singularity at s = {s:.3f}")
        spare = np.minimum(q - lo, hi - q)
        i = int(np.argmin(spare))
        if spare[i] < margin:
            raise WbcfError(
                f"follow_pose: {names[i]} comes {spare[i]:.3f} rad from its limits "
                f"[{lo[i]:.3f}, {hi[i]:.3f}] at s = {s:.3f} of the path (margin {margin} rad)"
            )
    return q


@dataclass
class VisionScene:
    """The TX90, its marker and the stereo rig's true placement.

    Attributes:
        description, robot, plant: the robot model and its MuJoCo simulation.
        marker: the marker on the flange.
        rig: the true stereo rig.
        transform_left_to_world: the true pose of the left camera in the world.
    """

    description: Description
    robot: Robot
    plant: MujocoPlant
    marker: Marker
    rig: StereoRig
    transform_left_to_world: pin.SE3

    @classmethod
    def create(cls, transform_left_to_world: pin.SE3, rig: StereoRig | None = None) -> VisionScene:
        description = Description("tx90")
        return cls(
            description=description,
            robot=Robot(description),
            plant=MujocoPlant(description, control_dt=DT, physics_dt=PHYSICS_DT),
            marker=tool_marker(),
            rig=rig or stereo_rig(),
            transform_left_to_world=transform_left_to_world,
        )

    def sensor(
        self,
        noise_px: float = 0.0,
        seed: int | None = 0,
        latency_frames: int = 1,
        obstacles: tuple[Obstacle, ...] = (),
        markers: tuple[Marker, ...] = (),
        occlusion: bool = True,
    ) -> MarkerSensor:
        """The simulated sensor (30 Hz, one frame late), the robot's own geoms occluding."""
        return MarkerSensor(
            self.rig,
            [self.marker, *markers],
            self.transform_left_to_world,
            noise_px=noise_px,
            latency_frames=latency_frames,
            obstacles=obstacles,
            plant=self.plant if occlusion else None,
            seed=seed,
        )

    def marker_pose(self, q: npt.ArrayLike) -> pin.SE3:
        """The marker's true pose in the world at q (maps marker to world)."""
        robot = self.robot
        robot.update(np.asarray(q, dtype=np.float64), np.zeros(robot.nv))
        return self.marker.transform_to_world(robot).copy()

    def pose_in_left(self, transform_marker_to_world: pin.SE3) -> pin.SE3:
        """A world pose seen from the (true) left camera (maps marker to left)."""
        return self.transform_left_to_world.inverse() * transform_marker_to_world

    def left_pixels(self, transform_marker_to_world: pin.SE3) -> Array:
        """True (noise-free) left-image pixels of the marker's corners, shape (4, 2)."""
        T = self.pose_in_left(transform_marker_to_world)
        X = self.marker.corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        return self.rig.left.project(X)


class ServoController(Protocol):
    dt: float

    def set_measurement(self, frame: StereoFrame | None, t: float) -> None: ...

    def step(
        self, q: npt.ArrayLike, v: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> Command: ...


class StackServo:
    """A :class:`wbcf.Controller` whose stack holds visual tasks, fed as :func:`simulate` needs.

    Args:
        controller: the controller (robot, stack, solver).
        tasks: the visual tasks of its stack (each gets every frame).
    """

    def __init__(self, controller: Any, *tasks: Any) -> None:
        if not tasks:
            raise ConfigurationError("StackServo needs at least one visual task")
        self.controller = controller
        self.tasks = tasks
        self.dt = float(controller.dt)

    def set_measurement(self, frame: StereoFrame | None, t: float) -> None:
        for task in self.tasks:
            task.set_measurement(frame, t)

    def step(
        self, q: npt.ArrayLike, v: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> Command:
        command: Command = self.controller.step(q, v, wrench)
        if any(task.holding for task in self.tasks):
            from dataclasses import replace

            command = replace(command, status=replace(command.status, message="holding: not seen"))
        return command


@dataclass
class ServoLog:
    """One closed-loop run, one row per control tick.

    Attributes:
        t: time [s]; q, v: joint state; tau: commanded torque [N·m].
        position: the marker centre in the world [m], (N, 3); rotation: its rotation, (N, 3, 3).
        flange: the flange origin in the world [m], (N, 3).
        pixels: true left-image corner pixels (no noise), (N, 4, 2) [px].
        holding: the controller was holding (not seen), (N,).
        messages: the controller's status messages when they changed, with the tick.
        extra: anything the hooks stored (by name, one value per tick).
    """

    t: Array
    q: Array
    v: Array
    tau: Array
    position: Array
    rotation: Array
    flange: Array
    pixels: Array
    holding: Array
    messages: list[tuple[int, str]] = field(default_factory=list)
    extra: dict[str, list[Any]] = field(default_factory=dict)

    def index(self, t: float) -> int:
        """The first tick at or after time t."""
        return min(int(np.searchsorted(self.t, t - 1e-9)), len(self.t) - 1)


#: Hook ``(tick, t, plant) -> None`` called before the sensor at every tick.
TickHook = Callable[[int, float, MujocoPlant], None]


class _Unstacked:
    """The stack of a controller outside one: no torque limits but the robot's own."""

    constraints: tuple[Any, ...] = ()


class _Servo:
    """A servo controller as the closed loop's fault monitor drives it: its ``dt``, its
    ``step`` and its stack's torque limits (a :class:`StackServo`'s, or none)."""

    def __init__(self, servo: ServoController) -> None:
        self.servo, self.dt = servo, servo.dt
        controller = getattr(servo, "controller", None)
        self.stack = getattr(controller, "stack", _Unstacked())

    def step(
        self, q: npt.ArrayLike, v: npt.ArrayLike, wrench: npt.ArrayLike | None = None
    ) -> Command:
        return self.servo.step(q, v, wrench)


class VisionHooks:
    """The vision scenario as a hook of the closed loop (:class:`wbcf.loop.Hook`): before each
    command ``on_tick``, then the sensor observes the plant (and the world markers of
    ``targets``) and the controller gets the latest frame; after each step ``after_tick`` and
    whether the controller was holding."""

    def __init__(
        self,
        scene: VisionScene,
        controller: ServoController,
        sensor: MarkerSensor,
        targets: Mapping[str, Callable[[float], pin.SE3]] | None,
        on_tick: TickHook | None,
        after_tick: Callable[[int, float, Command], None] | None,
    ) -> None:
        self.scene, self.controller, self.sensor = scene, controller, sensor
        self.targets, self.on_tick, self.after_tick = targets, on_tick, after_tick
        self.holding: list[bool] = []

    def before(self, tick: Any) -> None:
        t, plant, marker = tick.t, self.scene.plant, self.scene.marker
        if self.on_tick is not None:
            self.on_tick(tick.index, t, plant)
        source: Any = plant
        if self.targets:
            source = {marker.name: marker.transform_to_world(plant)}
            source.update({name: pose(t) for name, pose in self.targets.items()})
        self.controller.set_measurement(self.sensor.update(t, source), t)

    def after(self, tick: Any) -> None:
        if self.after_tick is not None:
            self.after_tick(tick.index, tick.t, tick.command)
        self.holding.append(tick.command.status.message.startswith("holding"))


def simulate(
    scene: VisionScene,
    controller: ServoController,
    sensor: MarkerSensor,
    duration: float,
    *,
    q0: npt.ArrayLike,
    targets: Mapping[str, Callable[[float], pin.SE3]] | None = None,
    on_tick: TickHook | None = None,
    after_tick: Callable[[int, float, Command], None] | None = None,
) -> ServoLog:
    """Run the visual loop in MuJoCo: a :class:`wbcf.loop.ClosedLoop` with
    :class:`VisionHooks`.

    Each tick: the joint state is read (through the loop's fault monitor), ``on_tick`` (move
    the rig, change the target, ...), the sensor observes the plant's current state (plus the
    world markers of ``targets`` at their poses at t), the controller gets the latest frame
    and computes the torque, the plant steps, ``after_tick``.

    Args:
        scene: the scene (its plant is reset to q0 at rest).
        controller: a :class:`~wbcf.vision.VisualServoController`, or a controller of a
            stack holding a :class:`~wbcf.tasks.VisualServoTask` (anything with ``dt``,
            ``set_measurement`` and ``step``).
        sensor: the marker sensor.
        duration: simulated time [s].
        q0: initial configuration [rad].
        targets: world markers' poses as functions of time (marker name → t → pose).
        on_tick: hook before the sensor.
        after_tick: hook after the tick ``(tick, t, command)``, t the tick's start (the plant
            is one period on).
    """
    from wbcf.faults import FaultMonitor
    from wbcf.loop import ClosedLoop

    if abs(controller.dt - scene.plant.control_dt) > 1e-12:
        raise ConfigurationError(
            f"controller dt={controller.dt} s differs from the plant's {scene.plant.control_dt} s"
        )
    plant, robot, marker = scene.plant, scene.robot, scene.marker
    plant.reset(np.asarray(q0, dtype=np.float64))
    sensor.reset()
    hooks = VisionHooks(scene, controller, sensor, targets, on_tick, after_tick)
    monitor = FaultMonitor(robot, plant.control_dt)
    loop = ClosedLoop(_Servo(controller), plant, [hooks], monitor=monitor, wrench=False)
    log = loop.run(round(duration / plant.control_dt))
    q = np.asarray(log.q)
    positions, rotations, flanges, pixels = [], [], [], []
    fid = robot.frame_id("flange")
    model, data = robot.model, robot.model.createData()
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        T_f = data.oMf[fid]
        T = T_f * marker.placement
        positions.append(np.array(T.translation))
        rotations.append(np.array(T.rotation))
        flanges.append(np.array(T_f.translation))
        pixels.append(scene.left_pixels(T))
    return ServoLog(
        t=np.asarray(log.t),
        q=q,
        v=np.asarray(log.v),
        tau=np.asarray(log.tau),
        position=np.asarray(positions),
        rotation=np.asarray(rotations),
        flange=np.asarray(flanges),
        pixels=np.asarray(pixels),
        holding=np.asarray(hooks.holding, dtype=bool),
        messages=log.messages,
    )


def path_straightness(points: npt.ArrayLike) -> tuple[float, float]:
    """(max deviation from the chord start→end, path length) of a polyline (N, d).

    The deviation is the largest distance of a point to the segment joining the first and the
    last point; the length sums the steps (same units as the points).
    """
    p = np.asarray(points, dtype=np.float64)
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    a, b = p[0], p[-1]
    d = b - a
    n2 = float(d @ d)
    if n2 == 0.0:
        deviation = float(np.max(np.linalg.norm(p - a, axis=1)))
    else:
        s = np.clip((p - a) @ d / n2, 0.0, 1.0)
        deviation = float(np.max(np.linalg.norm(p - (a + s[:, None] * d), axis=1)))
    return deviation, length


def rotation_angle(R_a: npt.ArrayLike, R_b: npt.ArrayLike) -> float:
    """Angle of the rotation between two rotation matrices [rad]."""
    return float(np.linalg.norm(pin.log3(np.asarray(R_a) @ np.asarray(R_b).T)))


def circle_trajectory(
    omega: float = 0.5, radius: float = 0.2, centre: npt.ArrayLike = (0.3, -0.5, 0.7)
) -> Callable[[float], Array]:
    """§5.6.1's circle, :math:`X_{b_d} = c + [r\\sin\\omega t, r\\cos\\omega t, 0]`, as W_b(t)
    with the orientation of §5.6.2 (3.0, π/4, 2.2).

    The source centres it at (0, −0.8, 0.5) m: its far side is then 1.0 m from the TX90's
    axis, out of reach at that orientation. The default centre here is (0.3, −0.5, 0.7) m,
    where the configuration :data:`CIRCLE_START` follows the whole circle ≥ 0.5 rad from the
    joint limits and ≥ 0.46 rad from the wrist singularity (q5 = 0). The source prints
    ω = 10 rad/s (2 m/s on a 0.2 m circle); the default here is 0.5 rad/s.
    """
    c = np.asarray(centre, dtype=np.float64)

    def W(t: float) -> Array:
        return np.array(
            [
                c[0] + radius * math.sin(omega * t),
                c[1] + radius * math.cos(omega * t),
                c[2],
                3.0,
                math.pi / 4,
                2.2,
            ]
        )

    return W


def tracking_trajectory(omega: float = 0.05) -> Callable[[float], Array]:
    """§5.6.3: :math:`W_{b_d} = [0.1\\sin\\omega t + 0.6, 0.2\\cos\\omega t, 0.5, 3.0, \\pi/4,
    0.8\\sin\\omega t + 2.0]`, ω = 0.05 rad/s."""

    def W(t: float) -> Array:
        s, c = math.sin(omega * t), math.cos(omega * t)
        return np.array([0.1 * s + 0.6, 0.2 * c, 0.5, 3.0, math.pi / 4, 0.8 * s + 2.0])

    return W


#: A start on :func:`circle_trajectory`'s IK branch that stays clear of limits [rad].
CIRCLE_START = np.array([2.49, 0.01, -1.9, -0.15, -0.46, -2.81])
#: §5.6.2: the regulation target, the flange's pose [m, rad].
REGULATION_TARGET = np.array([0.0, -0.7, 0.5, 3.0, math.pi / 4, 2.2])


__all__ = [
    "BASELINE",
    "CAMERA",
    "CIRCLE_START",
    "DT",
    "MARKER_PLACEMENT",
    "MARKER_SIZE",
    "PHYSICS_DT",
    "REGULATION_TARGET",
    "VIRTUAL",
    "ServoController",
    "ServoLog",
    "StackServo",
    "VisionHooks",
    "VisionScene",
    "circle_trajectory",
    "follow_pose",
    "inverse_kinematics",
    "path_straightness",
    "perturbed_rotation",
    "pose_from_euler",
    "rig_facing",
    "rotation_angle",
    "simulate",
    "stereo_rig",
    "tool_marker",
    "tracking_trajectory",
]
