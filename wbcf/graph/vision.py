"""Vision in task graphs: the ``cameras:`` and ``markers:`` sections, the ``visual_servo``
task, the visual conditions, and the stereo sensor as a hook of the closed loop.

A file declares its cameras (a stereo rig: placement, intrinsics, pixel noise, rate, latency,
the analytic or the rendered sensor, occluders and a scripted move of the rig; or the
orthogonal rig of §4.2.3, ``type: orthogonal``: calibrated cameras around the workspace, two
orthogonal ones locating the marker at each frame, see :class:`OrthogonalSpec`) and its
markers (on a robot frame, on a scene body, fixed in the world or carried along a path)::

    cameras:
      rig: {eye: [1.10, 0.31, 0.97], look_at: [0.06, -0.62, 0.53], noise: 0.1}
    markers:
      tool: {size: 8 cm, frame: flange, position: [0, 0.1, -0.03], rpy_deg: [-90, 0, 0]}

A phase's stack then holds ``{type: visual_servo, marker: tool, camera: rig, goal_position:
..., goal_rpy: ...}`` (or ``target: <marker>``), and its transitions may wait on
``visual_error_below``, ``target_lost``, ``target_seen``, ``rig_moved`` and
``rig_estimated``; a task with a ``target`` may feed the target's velocity forward
(``feed_forward``). Everything is checked when the file loads, located (file:line:column,
field): names of markers and cameras (with the valid ones), intrinsics, and that each camera
sees every marker where the run starts (in front of it, inside its image).

At run time :class:`VisionRuntime` is a hook of the one closed loop: before each command it
moves the rig if the file says so, lets the sensor observe the plant (a frame at the camera
rate, delivered late), feeds the online rig-rotation estimate of each camera
(:class:`~wbcf.vision.RigRotationEstimator`: it detects a moved rig) and hands the latest
frame to the phase's visual tasks; after each step it records the visual error, the
Cartesian error and the visibility (``RunResult.vision``, plotted by
:func:`wbcf.plots.plot_graph_run`).

This module imports the vision package only when a run or a task needs it: ``wbcf list`` and
``wbcf validate`` stay light.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from wbcf._lazy import LazyModule
from wbcf.errors import ConfigurationError
from wbcf.graph.model import Condition, Context
from wbcf.graph.schema import (
    DECLARED,
    REQUIRED,
    EntryType,
    Param,
    PathSpec,
    Ref,
    Registry,
    declare,
    parse,
    resolve,
)
from wbcf.graph.source import Path_, Problem, Source, show
from wbcf.tasks.params import WEIGHT

if TYPE_CHECKING:
    from collections.abc import Callable

    import pinocchio as pin

    from wbcf.vision.sensor import Marker, MarkerSensor, StereoFrame
else:  # imported on first use: wbcf list reads the declarations here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")

Array = npt.NDArray[np.float64]

#: The schemes a visual_servo task may use.
SCHEME_NAMES = ("6dvs", "ibvs", "ibvs-left", "pbvs", "2.5d")
#: The sensors a camera may be.
SENSORS = ("analytic", "rendered")
#: The rigs a camera may be: a stereo pair, or calibrated cameras around the workspace (§4.2).
CAMERA_TYPES = ("stereo", "orthogonal")
#: The schemes a visual_servo task may use with an orthogonal rig: those of a located pose.
ORTHOGONAL_SCHEMES = ("6dvs", "pbvs")


def _vector3(name: str, dimension: str = "none", default: Any = REQUIRED, doc: str = "") -> Param:
    """A 3-vector parameter."""
    return Param(name, "vector", dimension, default, size=3, doc=doc)


CAMERA = EntryType(
    "camera",
    "camera",
    (
        Param("type", "text", default="stereo", choices=CAMERA_TYPES),
        _vector3("eye", dimension="length", doc="the left camera's optical centre"),
        _vector3("look_at", dimension="length", doc="a point on its optical axis"),
        _vector3("up", default=[0.0, 0.0, 1.0], doc="the world direction up in the image"),
        Param("width", "int", default=640, low=1, high=10000),
        Param("height", "int", default=480, low=1, high=10000),
        Param("fx", default=800.0, low=0.0, low_open=True, doc="focal length [px]"),
        Param("fy", default=800.0, low=0.0, low_open=True, doc="focal length [px]"),
        Param("cx", default=None, low=0.0, doc="principal point [px] (default: the centre)"),
        Param("cy", default=None, low=0.0, doc="principal point [px] (default: the centre)"),
        Param("baseline", dimension="length", default=0.25, low=0.0, low_open=True),
        Param("noise", default=0.0, low=0.0, high=100.0, doc="pixel noise, std [px]"),
        Param("rate", dimension="rate", default=30.0, low=0.0, low_open=True, high=1000.0),
        Param("latency", "int", default=1, low=0, high=100, doc="whole frames late"),
        Param("sensor", "text", default="analytic", choices=SENSORS),
        Param("occlusion", "bool", default=True, doc="the scene's geoms hide markers"),
        Param("seed", "int", default=0, low=0, doc="of the pixel noise"),
        Param("occluders", "list", default=None, doc="spheres hiding markers for a while"),
        Param("move", "mapping", default=None, doc="the rig moved once during the run"),
        Param("estimate_pairs", "int", default=20, low=3, high=100000, doc="pairs per estimate"),
        Param(
            "estimate_with",
            "text",
            default=None,
            doc="the robot's marker feeding the rotation estimate (default: the only one)",
        ),
    ),
    target=dict,
    doc="a stereo rig",
)
_INTRINSICS = (
    Param("width", "int", default=640, low=1, high=10000),
    Param("height", "int", default=480, low=1, high=10000),
    Param("fx", default=800.0, low=0.0, low_open=True, doc="focal length [px]"),
    Param("fy", default=800.0, low=0.0, low_open=True, doc="focal length [px]"),
    Param("cx", default=None, low=0.0, doc="principal point [px] (default: the centre)"),
    Param("cy", default=None, low=0.0, doc="principal point [px] (default: the centre)"),
)
ORTHOGONAL = EntryType(
    "orthogonal",
    "camera",
    (
        Param("type", "text", choices=("orthogonal",)),
        Param("cameras", "list", doc="2 to 8 cameras: {eye, look_at, up, intrinsics}"),
        _vector3(
            "origin", dimension="length", default=None, doc="of O_v (default: look_ats' mean)"
        ),
        *_INTRINSICS,
        Param(
            "tolerance",
            dimension="angle",
            default=math.radians(1.0),
            low=0.0,
            low_open=True,
            high=math.radians(10.0),
            doc="how far two cameras may be from orthogonal",
        ),
        Param("noise", default=0.0, low=0.0, high=100.0, doc="pixel noise, std [px]"),
        Param("rate", dimension="rate", default=30.0, low=0.0, low_open=True, high=1000.0),
        Param("latency", "int", default=1, low=0, high=100, doc="whole frames late"),
        Param("occlusion", "bool", default=True, doc="the scene's geoms hide markers"),
        Param("seed", "int", default=0, low=0, doc="of the pixel noise"),
        Param("occluders", "list", default=None, doc="spheres hiding markers for a while"),
    ),
    target=dict,
    doc="calibrated cameras around the workspace, two orthogonal ones used at a time (§4.2.3)",
)
ORTHOGONAL_VIEW = EntryType(
    "orthogonal camera",
    "camera",
    (
        _vector3("eye", dimension="length", doc="the camera's optical centre"),
        _vector3("look_at", dimension="length", doc="a point on its optical axis"),
        _vector3("up", default=[0.0, 0.0, 1.0], doc="the world direction up in the image"),
        *(
            Param(
                p.name,
                p.kind,
                default=None,
                low=p.low,
                high=p.high,
                low_open=p.low_open,
                doc=f"{p.doc or p.name} (default: the rig's)",
            )
            for p in _INTRINSICS
        ),
    ),
    target=dict,
    doc="one camera of an orthogonal rig",
)
OCCLUDER = EntryType(
    "occluder",
    "occluder",
    (
        _vector3("center", dimension="length"),
        Param("radius", dimension="length", low=0.0, low_open=True),
        Param("start", dimension="time", default=0.0, low=0.0),
        Param("end", dimension="time", default=math.inf, low=0.0),
    ),
    target=dict,
    doc="an opaque sphere between start and end",
)
MOVE = EntryType(
    "move",
    "move",
    (
        Param("at", dimension="time", low=0.0),
        _vector3("rotate", dimension="angle", doc="rotation vector, world axes"),
        _vector3("translate", dimension="length", default=[0.0, 0.0, 0.0]),
    ),
    target=dict,
    doc="the rig turned about its left camera's centre (and shifted) at a time",
)
MARKER = EntryType(
    "marker",
    "marker",
    (
        Param("size", dimension="length", low=0.0, low_open=True, high=2.0),
        Param("frame", "text", default=None, doc="a robot frame it is fixed to"),
        Param("body", "text", default=None, doc="a scene body it is fixed to"),
        _vector3("position", dimension="length", default=[0.0, 0.0, 0.0]),
        _vector3("rpy", dimension="angle", default=[0.0, 0.0, 0.0]),
        Param("path", "mapping", default=None, doc="carried along a path from its pose"),
    ),
    target=dict,
    doc="a square marker; its pose in its frame, body or the world",
)


def _placement(position: Any, rpy: Any) -> pin.SE3:
    """The pose of a position [m] and roll-pitch-yaw [rad] (either None: zero)."""
    position = [0.0, 0.0, 0.0] if position is None else position
    rpy = [0.0, 0.0, 0.0] if rpy is None else rpy
    return pin.SE3(
        pin.rpy.rpyToMatrix(*np.asarray(rpy, dtype=float)), np.asarray(position, dtype=float)
    )


def _look_at(eye: Array, target: Array, up: Array) -> pin.SE3 | None:
    """The camera's pose (OpenCV axes: z forward, y down), or None if it is undefined."""
    axes = _look_at_axes(eye, target, up)
    return None if axes is None else pin.SE3(axes, eye.copy())


def _look_at_axes(eye: Array, target: Array, up: Array) -> Array | None:
    """The rotation of :func:`_look_at` (columns x, y, z), or None if it is undefined."""
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        return None
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        return None
    x = x / np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


class _Pose(NamedTuple):
    """A rotation and a translation, for the checks at load (which import no pinocchio)."""

    rotation: Array
    translation: Array

    def __mul__(self, other: Any) -> _Pose:  # type: ignore[override]
        R, p = self.rotation, self.translation
        return _Pose(R @ other.rotation, R @ other.translation + p)

    @staticmethod
    def of(position: Any, rpy: Any) -> _Pose:
        """:func:`_placement` (pinocchio's ``rpyToMatrix``: R = Rz(yaw) Ry(pitch) Rx(roll))."""
        r, p, y = [0.0, 0.0, 0.0] if rpy is None else np.asarray(rpy, dtype=float)
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        R = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
        return _Pose(R, np.zeros(3) if position is None else np.asarray(position, dtype=float))


@dataclass
class CameraSpec:
    """A stereo rig as the file gives it (SI units)."""

    name: str
    params: dict[str, Any]
    occluders: list[dict[str, Any]] = field(default_factory=list)
    move: dict[str, Any] | None = None
    #: "stereo" or "orthogonal" (:class:`OrthogonalSpec`)
    kind = "stereo"

    @property
    def transform_left_to_world(self) -> pin.SE3:
        p = self.params
        pose = _look_at(*(np.asarray(p[k], dtype=float) for k in ("eye", "look_at", "up")))
        assert pose is not None
        return pose

    def intrinsics(self) -> tuple[float, float, float, float, int, int]:
        p = self.params
        width, height = int(p["width"]), int(p["height"])
        cx = (width - 1) / 2 if p["cx"] is None else p["cx"]
        cy = (height - 1) / 2 if p["cy"] is None else p["cy"]
        return p["fx"], p["fy"], cx, cy, width, height

    def project(self, points_world: Array, transform_left_to_world: pin.SE3) -> list[Array]:
        """Pixels (N, 2) and depths (N,) of world points in the left and right cameras."""
        fx, fy, cx, cy, _, _ = self.intrinsics()
        out = []
        T = transform_left_to_world  # a pin.SE3 or a _Pose
        R, p = np.asarray(T.rotation), np.asarray(T.translation)
        for shift in (0.0, self.params["baseline"]):
            X = (points_world - p) @ R - np.array([shift, 0.0, 0.0])
            z = X[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                uv = np.column_stack((fx * X[:, 0] / z + cx, fy * X[:, 1] / z + cy))
            out.extend([uv, z])
        return out

    def sees(self, corners_world: Array) -> str | None:
        """Why the rig does not see these corners in both images (None if it does)."""
        _, _, _, _, width, height = self.intrinsics()
        p = self.params
        eye = np.asarray(p["eye"], dtype=float)
        axes = _look_at_axes(eye, *(np.asarray(p[k], dtype=float) for k in ("look_at", "up")))
        assert axes is not None
        uv_l, z_l, uv_r, z_r = self.project(corners_world, _Pose(axes, eye))
        for side, uv, z in (("left", uv_l, z_l), ("right", uv_r, z_r)):
            why = _unseen(uv, z, width, height, f"the {side} camera", f"the {side} image")
            if why is not None:
                return why
        return None


def _unseen(uv: Array, z: Array, width: int, height: int, camera: str, image: str) -> str | None:
    """Why points at pixels ``uv`` and depths ``z`` are not all seen in an image (None if
    they are): behind the camera (within 1 cm of its centre), or outside the image."""
    if np.any(z <= 0.01):
        return f"behind {camera} (depth {float(np.min(z)):.3f} m)"
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < width - 0.5) & (uv[:, 1] >= -0.5)
    inside &= uv[:, 1] < height - 0.5
    if not inside.all():
        k = int(np.argmin(inside))
        return (
            f"outside {image} ({width}x{height} px): a corner at "
            f"({uv[k, 0]:.0f}, {uv[k, 1]:.0f}) px"
        )
    return None


#: The axes of camera one and camera two in O_v that the composite model assumes (as
#: :func:`wbcf.vision.orthogonal.orthogonal_frame`, which this mirrors without importing the
#: vision package: ``wbcf validate`` stays light).
_AXES1 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_AXES2 = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _orthogonal_frame(R1: Array, R2: Array) -> tuple[Array, float]:
    """R_v^w of camera one and camera two (4.27-4.28), and how far they are from the
    orthogonal configuration [rad]."""
    U, _, Vt = np.linalg.svd(np.vstack((R1[:, 0], R2[:, 0], R2[:, 1])))
    R_vw = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt

    def angle(R: Array) -> float:
        return float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))

    return R_vw, max(angle(R_vw @ R1 @ _AXES1.T), angle(R_vw @ R2 @ _AXES2.T))


@dataclass
class OrthogonalSpec(CameraSpec):
    """An orthogonal rig as the file gives it (SI units): its cameras (each with its
    placement and intrinsics resolved) and the ordered pairs (camera one, camera two) in the
    orthogonal configuration."""

    views: list[dict[str, Any]] = field(default_factory=list)
    pairs: list[tuple[int, int]] = field(default_factory=list)
    kind = "orthogonal"

    def rotation(self, k: int) -> Array:
        v = self.views[k]
        R = _look_at_axes(*(np.asarray(v[key], dtype=float) for key in ("eye", "look_at", "up")))
        assert R is not None
        return R

    @property
    def transform_left_to_world(self) -> pin.SE3:
        """The reference camera's (the first's) pose: the frame the located poses are in."""
        return pin.SE3(self.rotation(0), np.asarray(self.views[0]["eye"], dtype=float))

    @property
    def origin(self) -> Array:
        """The origin of O_v in the world [m]."""
        if self.params["origin"] is not None:
            return np.asarray(self.params["origin"], dtype=float)
        return np.mean([np.asarray(v["look_at"], dtype=float) for v in self.views], axis=0)

    def intrinsics(self, k: int = 0) -> tuple[float, float, float, float, int, int]:
        v = self.views[k]
        width, height = int(v["width"]), int(v["height"])
        cx = (width - 1) / 2 if v["cx"] is None else v["cx"]
        cy = (height - 1) / 2 if v["cy"] is None else v["cy"]
        return v["fx"], v["fy"], cx, cy, width, height

    def view_sees(self, k: int, corners_world: Array) -> str | None:
        """Why camera k does not see these points in its image (None if it does)."""
        fx, fy, cx, cy, width, height = self.intrinsics(k)
        R, eye = self.rotation(k), np.asarray(self.views[k]["eye"], dtype=float)
        X = (corners_world - eye) @ R
        z = X[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack((fx * X[:, 0] / z + cx, fy * X[:, 1] / z + cy))
        return _unseen(uv, z, width, height, "it", "its image")

    def sees(self, corners_world: Array) -> str | None:
        """Why no orthogonal pair sees these corners (None if one does)."""
        why = [self.view_sees(k, corners_world) for k in range(len(self.views))]
        if any(why[i] is None and why[j] is None for i, j in self.pairs):
            return None
        cameras = "; ".join(
            f"camera {k}: {'sees them' if w is None else w}" for k, w in enumerate(why)
        )
        return f"no orthogonal pair sees all four corners ({cameras})"


@dataclass
class MarkerSpec:
    """A marker as the file gives it (SI units)."""

    name: str
    size: float
    frame: str | None
    body: str | None
    #: its position [m] and roll-pitch-yaw [rad] in its frame, body or the world
    position: Any
    rpy: Any
    path: PathSpec | None = None

    @property
    def placement(self) -> pin.SE3:
        """Its pose in its frame, body or the world."""
        return _placement(self.position, self.rpy)

    def corners(self, pose: pin.SE3 | _Pose) -> Array:
        h = 0.5 * self.size
        local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
        return local @ np.asarray(pose.rotation).T + np.asarray(pose.translation)


@dataclass
class VisionSpec:
    """The cameras and markers of a task graph; :meth:`runtime` makes what a run needs."""

    cameras: dict[str, CameraSpec]
    markers: dict[str, MarkerSpec]
    #: names of the file's cameras and markers that have a problem (not checked further)
    invalid: set[str] = field(default_factory=set)

    def runtime(self, runner: Any, ctx: Context) -> VisionRuntime:
        """The hook of a run of ``runner`` (a GraphRunner); it becomes ``ctx.vision``."""
        return VisionRuntime(self, runner, ctx)


# ------------------------------------------------------------------------- loading, checking
def parse_sections(
    data: dict[str, Any],
    source: Source,
    problems: list[Problem],
    frames: list[str] | None,
    values: dict[str, Any] | None = None,
    note: Callable[[Any], None] | None = None,
    registry: Registry | None = None,
) -> VisionSpec | None:
    """The ``cameras:`` and ``markers:`` of a file (None if it has neither), problems
    recorded with their locations.

    Cameras and markers are made before the run, so a ``${name}`` in them reads a constant of
    the graph's ``values:`` (``--set`` included), like a scene's or the metrics'; ``note``
    (the loader's) is given every reference, which the loader checks against the parameter it
    gives and refuses if it names a value stored during a run. A carried marker's path type is
    one of ``registry``'s (the loader's: the applications' too; the declared ones if None)."""
    read = _Constants(values or {}, note)
    paths = registry
    if paths is None:
        paths = Registry()
        for entry in DECLARED:
            paths.add(entry)
    cameras_raw, markers_raw = data.get("cameras"), data.get("markers")
    if cameras_raw is None and markers_raw is None:
        return None
    cameras: dict[str, CameraSpec] = {}
    markers: dict[str, MarkerSpec] = {}
    for key, raw, kind in (("cameras", cameras_raw, "camera"), ("markers", markers_raw, "marker")):
        if raw is None:
            other = "markers" if kind == "camera" else "cameras"
            problems.append(source.problem((other,), f"a file with {other}: needs {key}: too"))
            continue
        if not isinstance(raw, dict) or not raw:
            problems.append(source.problem((key,), f"{key}: is a mapping name: {{...}}"))
            continue
        for name, entry in raw.items():
            path: Path_ = (key, name)
            if not isinstance(name, str) or not name.isidentifier():
                problems.append(source.problem(path, f"{show(name)} is not a name"))
                continue
            if not isinstance(entry, dict):
                problems.append(source.problem(path, f"a {kind} is a mapping of its parameters"))
                continue
            if kind == "camera":
                camera = _camera(name, entry, path, source, problems, read)
                if camera is not None:
                    cameras[name] = camera
            else:
                marker = _marker(name, entry, path, source, problems, frames, read, paths)
                if marker is not None:
                    markers[name] = marker
    sections = [data.get(key) for key in ("cameras", "markers")]
    invalid = {
        name
        for section in sections
        if isinstance(section, dict)
        for name in section
        if name not in cameras and name not in markers
    }
    return VisionSpec(cameras, markers, invalid)


class _Constants:
    """Reads the ``${name}`` references of a camera's or marker's parameters from the graph's
    constants; :attr:`unresolved` if one names none (the loader reports it)."""

    def __init__(self, values: dict[str, Any], note: Callable[[Any], None] | None) -> None:
        self.values = values
        self.note = note
        self.unresolved = False

    def __call__(self, params: dict[str, Any]) -> dict[str, Any]:
        return {key: self._read(value) for key, value in params.items()}

    def _read(self, value: Any) -> Any:
        refs = [value] if isinstance(value, Ref) else []
        if isinstance(value, list):
            refs = [v for v in value if isinstance(v, Ref)]
        if not refs:
            return value
        if self.note is not None:
            self.note(value)
        try:
            if any(ref.name not in self.values for ref in refs):
                raise ConfigurationError("not a constant")
            return resolve(value, self.values)
        except ConfigurationError:  # reported, located, by the loader's check of the refs
            self.unresolved = True
            return value


def _camera(
    name: str,
    raw: dict[str, Any],
    path: Path_,
    source: Source,
    problems: list[Problem],
    read: _Constants,
) -> CameraSpec | None:
    if raw.get("type") == "orthogonal":
        return _orthogonal(name, raw, path, source, problems, read)
    before = len(problems)
    params = read(parse(CAMERA, raw, path, source, problems, skip=()))
    occluders = _occluders(params, path, source, problems, read)
    move = None
    if params.get("move") is not None:
        move = read(parse(MOVE, params["move"], (*path, "move"), source, problems, skip=()))
    if len(problems) > before or read.unresolved:
        return None
    eye, look_at, up = (np.asarray(params[k], dtype=float) for k in ("eye", "look_at", "up"))
    if _look_at_axes(eye, look_at, up) is None:
        problems.append(
            source.problem(
                (*path, "look_at"), "eye and look_at coincide, or the view is parallel to up"
            )
        )
        return None
    return CameraSpec(name, params, occluders, move)


def _occluders(
    params: dict[str, Any], path: Path_, source: Source, problems: list[Problem], read: _Constants
) -> list[dict[str, Any]]:
    occluders = []
    for i, item in enumerate(params.get("occluders") or []):
        where = (*path, "occluders", i)
        if not isinstance(item, dict):
            problems.append(source.problem(where, "an occluder is {center, radius, start, end}"))
            continue
        occluders.append(read(parse(OCCLUDER, item, where, source, problems, skip=())))
    return occluders


def _orthogonal(
    name: str,
    raw: dict[str, Any],
    path: Path_,
    source: Source,
    problems: list[Problem],
    read: _Constants,
) -> OrthogonalSpec | None:
    """An orthogonal rig: each camera parsed and placed, every camera in an orthogonal pair
    (within ``tolerance``), the origin of O_v in front of both cameras of each pair."""
    before = len(problems)
    params = read(parse(ORTHOGONAL, raw, path, source, problems, skip=()))
    occluders = _occluders(params, path, source, problems, read)
    items = params.get("cameras")
    views: list[dict[str, Any]] = []
    if isinstance(items, list) and not 2 <= len(items) <= 8:
        problems.append(
            source.problem(
                (*path, "cameras"), f"an orthogonal rig has 2 to 8 cameras, got {len(items)}"
            )
        )
    for k, item in enumerate(items if isinstance(items, list) else []):
        where: Path_ = (*path, "cameras", k)
        if not isinstance(item, dict):
            problems.append(source.problem(where, "a camera is {eye, look_at, up, fx, ...}"))
            continue
        view = read(parse(ORTHOGONAL_VIEW, item, where, source, problems, skip=()))
        if any(view.get(key) is None for key in ("eye", "look_at", "up")):
            continue
        for key in ("width", "height", "fx", "fy", "cx", "cy"):
            if view.get(key) is None:
                view[key] = params.get(key)
        views.append(view)
    if len(problems) > before or read.unresolved:
        return None
    for k, view in enumerate(views):
        axes = (np.asarray(view[key], dtype=float) for key in ("eye", "look_at", "up"))
        if _look_at_axes(*axes) is None:
            problems.append(
                source.problem(
                    (*path, "cameras", k, "look_at"),
                    "eye and look_at coincide, or the view is parallel to up",
                )
            )
    if len(problems) > before:
        return None
    spec = OrthogonalSpec(name, params, occluders, None, views)
    rotations = [spec.rotation(k) for k in range(len(views))]
    tolerance = params["tolerance"]
    errors = {
        (i, j): _orthogonal_frame(rotations[i], rotations[j])
        for i in range(len(views))
        for j in range(len(views))
        if i != j
    }
    spec.pairs = [pair for pair, (_, error) in errors.items() if error <= tolerance]
    for k in range(len(views)):
        off = {j: min(errors[(k, j)][1], errors[(j, k)][1]) for j in range(len(views)) if j != k}
        if min(off.values()) > tolerance:
            listed = ", ".join(f"{math.degrees(e):.2f}° from camera {j}" for j, e in off.items())
            problems.append(
                source.problem(
                    (*path, "cameras", k),
                    f"camera {k} of {name!r} is orthogonal to no other (tolerance "
                    f"{math.degrees(tolerance):.2f}°): {listed}; two orthogonal cameras have "
                    "perpendicular optical axes and parallel image v axes (up)",
                )
            )
    origin = spec.origin
    for i, j in spec.pairs:
        R_vw = errors[(i, j)][0]
        lam1 = float((R_vw @ (np.asarray(views[i]["eye"]) - origin))[1])
        lam2 = float(-(R_vw @ (np.asarray(views[j]["eye"]) - origin))[0])
        if lam1 <= 0.0 or lam2 <= 0.0:
            problems.append(
                source.problem(
                    (*path, "origin"),
                    f"the origin of O_v {np.round(origin, 4).tolist()} is not in front of "
                    f"cameras {i} and {j} (λ1 = {lam1:.3f} m, λ2 = {lam2:.3f} m): put it "
                    "inside the workspace the cameras look at",
                )
            )
            break
    return None if len(problems) > before else spec


def _marker(
    name: str,
    raw: dict[str, Any],
    path: Path_,
    source: Source,
    problems: list[Problem],
    frames: list[str] | None,
    read: _Constants,
    registry: Registry,
) -> MarkerSpec | None:
    before = len(problems)
    params = read(parse(MARKER, raw, path, source, problems, skip=()))
    if params.get("frame") is not None and params.get("body") is not None:
        problems.append(source.problem((*path, "body"), "a marker has a frame or a body, not both"))
    frame = params.get("frame")
    if frames is not None and isinstance(frame, str) and frame not in frames:
        problems.append(
            source.problem(
                (*path, "frame"), f"frame {show(frame)} not in the robot; frames: {frames}"
            )
        )
    spec = None
    raw_path = params.get("path")
    if raw_path is not None:
        if frame is not None or params.get("body") is not None:
            problems.append(
                source.problem((*path, "path"), "only a marker in the world is carried on a path")
            )
        elif not isinstance(raw_path, dict) or "type" not in raw_path:
            problems.append(
                source.problem(
                    (*path, "path"), f"a path is {{type: ...}}; paths: {registry.names('path')}"
                )
            )
        else:
            entry = registry.get("path", str(raw_path["type"]))
            if entry is None:
                problems.append(
                    source.problem(
                        (*path, "path", "type"),
                        f"unknown path {show(raw_path['type'])}; paths: {registry.names('path')}",
                    )
                )
            else:
                path_params = read(parse(entry, raw_path, (*path, "path"), source, problems))
                spec = PathSpec(entry, path_params)
    if len(problems) > before or read.unresolved:
        return None
    return MarkerSpec(
        name,
        params["size"],
        frame,
        params["body"],
        params["position"],
        params["rpy"],
        spec,
    )


def _marker_pose_at(
    marker: MarkerSpec, frame_pose: Callable[[str], tuple[Array, Array]]
) -> _Pose | None:
    """Where a marker is at q0 (a robot marker: ``frame_pose`` gives its frame's rotation and
    position) or at the start (a world one); None for a scene body's (known only with the
    scene)."""
    if marker.body is not None:
        return None
    placement = _Pose.of(marker.position, marker.rpy)
    if marker.frame is None:
        return placement
    return _Pose(*frame_pose(marker.frame)) * placement


def check_graph(
    spec: VisionSpec | None,
    phases: dict[str, Any],
    source: Source,
    problems: list[Problem],
    frame_pose: Callable[[str], tuple[Array, Array]] | None,
) -> None:
    """What the vision entries of the phases name (markers, cameras, visual tasks) exists, and
    each camera sees the markers where the run starts (the robot's at q0, the goals).

    Args:
        phases: by phase name, its levels as the loader holds them and its conditions
            (name, parameters, path).
        frame_pose: a robot frame's rotation and position at q0 (None: no robot, or a q0 of
            another size: the visibility is not checked).
    """
    cameras = {} if spec is None else spec.cameras
    markers = {} if spec is None else spec.markers
    invalid = set() if spec is None else spec.invalid
    seen: list[tuple[str, Path_, _Pose]] = []  # marker, where, pose to see
    for phase, (levels, conditions) in phases.items():
        visual: list[str] = []
        for i, level in enumerate(levels):
            for j, (entry, params, item_name) in enumerate(level):
                if entry.kind != "task" or not _VISUAL_PARAMS <= {p.name for p in entry.params}:
                    continue  # a visual task: visual_servo, or an application's (marker, camera)
                where: Path_ = ("phases", phase, "stack", i) + ((j,) if len(level) > 1 else ())
                visual.append(item_name or entry.default_name(params, {}))
                _check_task(params, where, cameras, markers, invalid, source, problems)
                marker = markers.get(params.get("marker") or "")
                goal_given = [params.get(k) for k in ("goal_position", "goal_rpy")]
                stored = any(isinstance(v, list | Ref) for v in goal_given)  # ${ref}: run time
                if marker is not None and goal_given[0] is not None and not stored:
                    goal = _Pose.of(params["goal_position"], params.get("goal_rpy"))
                    pose = goal * _Pose.of(marker.position, marker.rpy)
                    seen.append((marker.name, (*where, "goal_position"), pose))
        for name, params, where in conditions:
            if name in ("visual_error_below", "target_lost", "target_seen"):
                task = params.get("task")
                if isinstance(task, str) and task not in visual:
                    problems.append(
                        source.problem(
                            (*where, "task"),
                            f"no visual_servo task {show(task)} in this phase's stack; its "
                            f"visual tasks: {visual}",
                        )
                    )
            if name in ("rig_moved", "rig_estimated"):
                camera = params.get("camera")
                if isinstance(camera, str) and camera not in cameras and camera not in invalid:
                    problems.append(
                        source.problem(
                            (*where, "camera"),
                            f"no camera {show(camera)}; cameras: {sorted(cameras)}",
                        )
                    )
                elif isinstance(camera, str) and camera in cameras:
                    _check_estimated(cameras[camera], (*where, "camera"), source, problems)
    for name, camera in cameras.items():
        chosen = camera.params.get("estimate_with")
        if chosen is not None and (chosen not in markers or markers[chosen].frame is None):
            on_robot = sorted(m for m, s in markers.items() if s.frame is not None)
            problems.append(
                source.problem(
                    ("cameras", name, "estimate_with"),
                    f"no marker {show(chosen)} on the robot; the robot's markers: {on_robot}",
                )
            )
    if frame_pose is None:
        return
    for marker in markers.values():
        start = _marker_pose_at(marker, frame_pose)
        if start is not None:
            seen.insert(0, (marker.name, ("markers", marker.name), start))
    for name, camera in cameras.items():
        for marker_name, where, pose in seen:
            why = camera.sees(markers[marker_name].corners(pose))
            if why is not None:
                at = "at q0" if where[:1] == ("markers",) else "at the goal"
                problems.append(
                    source.problem(
                        ("cameras", name),
                        f"camera {name!r} cannot see marker {marker_name!r} {at} "
                        f"({source.where(where)}): {why}",
                    )
                )
    _check_views(cameras, markers, seen, source, problems)


def _check_views(
    cameras: dict[str, CameraSpec],
    markers: dict[str, MarkerSpec],
    seen: list[tuple[str, Path_, pin.SE3]],
    source: Source,
    problems: list[Problem],
) -> None:
    """Each camera of an orthogonal rig sees a marker somewhere the run starts or a task
    aims (in front of it, inside its image): a camera looking away is refused."""
    for name, camera in cameras.items():
        if not isinstance(camera, OrthogonalSpec) or not seen:
            continue
        for k in range(len(camera.views)):
            why = []
            for marker_name, where, pose in seen:
                reason = camera.view_sees(k, markers[marker_name].corners(pose))
                if reason is None:
                    break
                at = "at q0" if where[:1] == ("markers",) else "at the goal"
                text = f"marker {marker_name!r} {at} ({source.where(where)}): {reason}"
                if text not in why:  # a goal several phases give
                    why.append(text)
            else:
                problems.append(
                    source.problem(
                        ("cameras", name, "cameras", k),
                        f"camera {k} of {name!r} cannot see the workspace: " + "; ".join(why),
                    )
                )


def _check_estimated(
    camera: CameraSpec, where: Path_, source: Source, problems: list[Problem]
) -> None:
    if camera.kind == "orthogonal":
        problems.append(
            source.problem(
                where,
                f"camera {camera.name!r} is an orthogonal rig, calibrated in the world: it has "
                "no online rotation estimate (rig_moved, rig_estimated and rotation: estimated "
                "are a stereo rig's)",
            )
        )


_VISUAL_PARAMS = {"marker", "camera"}


def _check_task(
    params: dict[str, Any],
    where: Path_,
    cameras: dict[str, CameraSpec],
    markers: dict[str, MarkerSpec],
    invalid: set[str],
    source: Source,
    problems: list[Problem],
) -> None:
    marker, camera, target = params.get("marker"), params.get("camera"), params.get("target")
    on_robot = sorted(m for m, s in markers.items() if s.frame is not None)
    if isinstance(marker, str) and marker not in on_robot and marker not in invalid:
        why = "is not on a robot frame" if marker in markers else "does not exist"
        problems.append(
            source.problem(
                (*where, "marker"),
                f"marker {show(marker)} {why}; the robot's markers: {on_robot}",
            )
        )
    if isinstance(camera, str) and camera not in cameras and camera not in invalid:
        problems.append(
            source.problem(
                (*where, "camera"), f"no camera {show(camera)}; cameras: {sorted(cameras)}"
            )
        )
    rig = cameras.get(camera) if isinstance(camera, str) else None
    if rig is not None and rig.kind == "orthogonal":
        scheme = params.get("scheme", "6dvs")
        if isinstance(scheme, str) and scheme not in ORTHOGONAL_SCHEMES:
            problems.append(
                source.problem(
                    (*where, "scheme"),
                    f"scheme {show(scheme)} needs a stereo rig's pixels; an orthogonal rig "
                    f"locates the marker's pose: its schemes are {list(ORTHOGONAL_SCHEMES)}",
                )
            )
        if params.get("rotation") == "estimated":
            _check_estimated(rig, (*where, "rotation"), source, problems)
    if (
        isinstance(target, str)
        and target not in invalid
        and (target not in markers or target == marker)
    ):
        others = sorted(m for m in markers if m != marker)
        problems.append(
            source.problem(
                (*where, "target"), f"no target marker {show(target)}; other markers: {others}"
            )
        )
    if params.get("feed_forward") is not None and target is None:
        problems.append(
            source.problem(
                (*where, "feed_forward"), "feed_forward follows a target marker: give target"
            )
        )
    goal = params.get("goal_position") is not None
    if "goal_position" in params and goal == (target is not None):
        problems.append(
            source.problem(where, "a visual_servo task has a goal_position or a target, one")
        )


# ------------------------------------------------------------------------- the task
def visual_servo_task(
    marker: str,
    camera: str,
    scheme: str = "6dvs",
    goal_position: Any = None,
    goal_rpy: Any = None,
    target: str | None = None,
    offset_position: Any = None,
    offset_rpy: Any = None,
    kp: float = 1.0,
    k1: float = 0.5,
    kv: float = 10.0,
    hold_kd: float = 10.0,
    rotation: str = "known",
    rotation_error: float = 0.0,
    smoothing: float = 0.0,
    weight: float = 1.0,
    name: str | None = None,
    feed_forward: float | None = None,
    vision: VisionRuntime | None = None,
) -> Any:
    """A :class:`~wbcf.tasks.VisualServoTask` of a task graph: the robot's ``marker`` seen by
    ``camera``, driven to a goal (the pose of the marker's frame in the world, as W_b of
    §5.6: the desired features are those the rig would see there) or to the pose
    ``offset`` in a ``target`` marker's frame (the desired features come from the frames).

    Args:
        kp, k1, kv, hold_kd: the gains (:class:`~wbcf.vision.SlidingGains`).
        rotation: "known": :math:`\\hat R_{C_l}^b` is the rotation of the rig where the file
            puts it (times a relative error ``rotation_error``, §5.6.1), kept if the rig is
            moved; "estimated": the camera's online estimate once it has one (from that
            guess before), re-estimated when the rig is moved. The goal's features are those
            the rig sees there from where the file puts it.
        feed_forward: with a ``target``: feed the target's feature velocity forward, as
            estimated from the frames (the change of its features between the last two frames
            it was seen in, filtered with this time constant [s]; the target's features
            carried to now by it, so the frame's latency is made up too); None: not fed (the
            task lags a moving target by v / kp).
        vision: the run's :class:`VisionRuntime` (``ctx.vision``).
    """
    numbers = {
        "kp": kp,
        "k1": k1,
        "kv": kv,
        "hold_kd": hold_kd,
        "rotation_error": rotation_error,
        "smoothing": smoothing,
        "weight": weight,
    }
    for key, value in numbers.items():  # refuse what a file refuses
        numbers[key] = VISUAL_SERVO.param(key).check("visual_servo", value)
    feed_forward = VISUAL_SERVO.param("feed_forward").check_optional("visual_servo", feed_forward)
    if feed_forward is not None and target is None:
        raise ConfigurationError("visual_servo feed_forward follows a target marker: give target")
    if vision is None:
        raise ConfigurationError("a visual_servo task needs the graph's cameras and markers")
    return vision.make_task(
        marker=marker,
        camera=camera,
        scheme=scheme,
        goal=None if goal_position is None else _placement(goal_position, goal_rpy),
        target=target,
        offset=None
        if offset_position is None and offset_rpy is None
        else _placement(offset_position, offset_rpy),
        gains=(numbers["kp"], numbers["k1"], numbers["kv"], numbers["hold_kd"]),
        rotation=rotation,
        rotation_error=numbers["rotation_error"],
        smoothing=numbers["smoothing"],
        weight=numbers["weight"],
        name=name,
        task_type=None if feed_forward is None else _feed_forward_task(feed_forward),
    )


def _feed_forward_task(tau: float) -> Any:
    """A :class:`~wbcf.tasks.VisualServoTask` type whose target marker's feature velocity is
    estimated from the frames and fed forward (see :func:`visual_servo_task`)."""
    from wbcf.tasks import VisualServoTask
    from wbcf.tasks.task import Kinematics
    from wbcf.vision import VisualTarget

    class FeedForwardVisualServoTask(VisualServoTask):
        """Follows a moving target marker with its estimated feature velocity fed forward."""

        time_constant = tau

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._last: tuple[float, Array] | None = None  # capture time, target features
            self.target_rate: Array | None = None  # the estimate [feature units / s]

        def kinematics(self, robot: Any) -> Kinematics:
            k = super().kinematics(robot)
            state, aim, tracker = self.state, self._aim, self.tracker
            if state is None or aim is None or not state.target_seen:
                self._last, self.target_rate = None, None  # restart once seen again
                return k
            scheme = tracker.scheme
            t_capture = tracker._target_seen_at
            if self._last is None:
                self._last, self.target_rate = (t_capture, aim.features), np.zeros(scheme.dim)
            elif t_capture > self._last[0]:
                dt = t_capture - self._last[0]
                rate = scheme.difference(aim.features, self._last[1]) / dt
                a = 1.0 if self.time_constant == 0.0 else 1.0 - math.exp(-dt / self.time_constant)
                assert self.target_rate is not None
                self.target_rate = self.target_rate + a * (rate - self.target_rate)
                self._last = (t_capture, aim.features)
            assert self.target_rate is not None
            features = aim.features + self.target_rate * (tracker.time - t_capture)
            self._aim = VisualTarget(features, self.target_rate.copy())
            error = scheme.difference(features, state.s)
            return Kinematics(k.J, k.drift, error, velocity=k.velocity)

    return FeedForwardVisualServoTask


VISUAL_SERVO = declare(
    "task",
    "visual_servo",
    "wbcf.graph.vision:visual_servo_task",  # by name: files built in tests need cameras
    "a marker on the robot driven by what a rig sees (6DVS, IBVS, PBVS, 2.5D)",
    Param("marker", "text", doc="a marker on a robot frame (markers:)"),
    Param("camera", "text", doc="the rig that sees it (cameras:)"),
    Param("scheme", "text", default="6dvs", choices=("6dvs", "ibvs", "ibvs-left", "pbvs", "2.5d")),
    Param(
        "goal_position",
        "vector",
        "length",
        default=None,
        size=3,
        doc="goal of the marker's frame, world (or target)",
    ),
    Param("goal_rpy", "vector", "angle", default=None, size=3, doc="its roll-pitch-yaw"),
    Param("target", "text", default=None, doc="a marker whose pose gives the goal"),
    Param("offset_position", "vector", "length", default=None, size=3, doc="in target's frame"),
    Param("offset_rpy", "vector", "angle", default=None, size=3, doc="in target's frame"),
    Param("kp", dimension="rate", default=1.0, low=0.0, low_open=True, high=1e3),
    Param("k1", dimension="rate", default=0.5, low=0.0, high=1e3),
    Param("kv", dimension="rate", default=10.0, low=0.0, low_open=True, high=1e4),
    Param(
        "hold_kd",
        dimension="rate",
        default=10.0,
        low=0.0,
        low_open=True,
        high=1e3,
        doc="damping to rest while not seen",
    ),
    Param("rotation", "text", default="known", choices=("known", "estimated")),
    Param(
        "rotation_error",
        default=0.0,
        low=0.0,
        high=1.6,
        doc="relative error of the rig rotation guess",
    ),
    Param("smoothing", dimension="time", default=0.0, low=0.0, high=10.0),
    WEIGHT,
    Param(
        "feed_forward",
        dimension="time",
        default=None,
        low=0.0,
        high=10.0,
        doc="feed a target's velocity forward, estimated with this filter (default: not)",
    ),
    context=lambda ctx, kwargs: {"vision": getattr(ctx, "vision", None)},
    naming="visual_servo:{marker}",
)


# ------------------------------------------------------------------------- conditions
def _visual_task(ctx: Context, name: str) -> Any:
    task = ctx.tasks.get(name)
    if task is None or not hasattr(task, "tracker"):
        raise ConfigurationError(f"no visual task {name!r} in phase {ctx.phase!r}")
    return task


class VisualErrorBelow(Condition):
    """The visual task's marker is seen within ``position`` [m] and ``rotation`` [rad] of
    its desired pose (as the rig measures both), for ``dwell`` [s]."""

    def __init__(
        self, task: str, position: float, rotation: float = math.pi, dwell: float = 0.0
    ) -> None:
        super().__init__(dwell)
        self.task, self.position, self.rotation = task, position, rotation
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        task = _visual_task(ctx, self.task)
        error = task.pose_error()
        if error is None or task.holding:
            return False
        return bool(
            np.linalg.norm(error[:3]) < self.position and np.linalg.norm(error[3:]) < self.rotation
        )

    def describe(self) -> str:
        return (
            f"visual error of {self.task} < {self.position * 1e3:g} mm, {self.rotation:g} rad "
            f"for {self.dwell:g} s"
        )


class TargetLost(Condition):
    """The visual task does not see its marker or its target (it holds), for ``dwell`` [s]."""

    def __init__(self, task: str, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.task = task
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        state = _visual_task(ctx, self.task).state
        return state is None or not state.seen

    def describe(self) -> str:
        return f"{self.task} lost its target for {self.dwell:g} s"


class TargetSeen(TargetLost):
    """The visual task sees its marker and its target, for ``dwell`` [s]."""

    def holds(self, ctx: Context) -> bool:
        return not super().holds(ctx)

    def describe(self) -> str:
        return f"{self.task} sees its target for {self.dwell:g} s"


class RigMoved(Condition):
    """The camera's online rotation estimate says the rig was moved (its estimate is from the
    rig's previous placement) for ``dwell`` [s]."""

    def __init__(self, camera: str, dwell: float = 0.0) -> None:
        super().__init__(dwell)
        self.camera = camera
        self._check_numbers()

    def holds(self, ctx: Context) -> bool:
        return bool(ctx.vision.estimator(self.camera).stale)

    def describe(self) -> str:
        return f"rig {self.camera} moved for {self.dwell:g} s"


class RigEstimated(RigMoved):
    """The camera's online rotation estimate is from the rig's current placement, for
    ``dwell`` [s]."""

    def holds(self, ctx: Context) -> bool:
        return bool(ctx.vision.estimator(self.camera).ready)

    def describe(self) -> str:
        return f"rig {self.camera} estimated for {self.dwell:g} s"


_DWELL = Param("dwell", dimension="time", default=0.0, low=0.0, high=3600.0)
_TASK = Param("task", "text", doc="a visual_servo task of the phase")
_CAMERA = Param("camera", "text", doc="a camera of cameras:")
VisualErrorBelow.declared = declare(
    "condition",
    "visual_error_below",
    VisualErrorBelow,
    "a visual task's marker measured near its desired pose",
    _TASK,
    Param("position", dimension="length", low=0.0),
    Param("rotation", dimension="angle", default=math.pi, low=0.0),
    _DWELL,
)
TargetLost.declared = declare(
    "condition", "target_lost", TargetLost, "a visual task sees no marker or target", _TASK, _DWELL
)
TargetSeen.declared = declare(
    "condition", "target_seen", TargetSeen, "a visual task sees marker and target", _TASK, _DWELL
)
RigMoved.declared = declare(
    "condition",
    "rig_moved",
    RigMoved,
    "a camera's rotation estimate says it moved",
    _CAMERA,
    _DWELL,
)
RigEstimated.declared = declare(
    "condition",
    "rig_estimated",
    RigEstimated,
    "a camera's rotation estimate is of its current placement",
    _CAMERA,
    _DWELL,
)


# ------------------------------------------------------------------------- at run time
class VisionRuntime:
    """The cameras and markers of a run, as a hook of the closed loop (see the module
    docstring).

    Attributes:
        sensors: a :class:`~wbcf.vision.MarkerSensor` per camera (a
            :class:`~wbcf.vision.RenderedMarkerSensor` for a rendered one).
        markers: the :class:`~wbcf.vision.Marker` of each marker.
        estimators: the online rotation estimate of each camera.
        frames: the latest frame of each camera.
        signals: what :meth:`after` recorded, one list per signal (see :meth:`arrays`).
    """

    def __init__(self, spec: VisionSpec, runner: Any, ctx: Context) -> None:
        from wbcf.vision import Marker, MarkerSensor, PinholeCamera, RigRotationEstimator
        from wbcf.vision.sensor import SphereObstacle
        from wbcf.vision.stereo import StereoRig

        self.spec, self.ctx, self.plant = spec, ctx, runner.plant
        self.seed = int(getattr(runner, "seed", 0))  # the run's (a demonstration per seed)
        self.model = runner.robot.model
        self._data = self.model.createData()
        ctx.vision = self
        self.markers: dict[str, Marker] = {
            name: Marker(name, m.size, m.frame or m.body, m.placement)
            for name, m in spec.markers.items()
        }
        self._paths: dict[str, Any] = {
            name: m.path.build(ctx) for name, m in spec.markers.items() if m.path is not None
        }
        self.rigs: dict[str, StereoRig] = {}
        self.sensors: dict[str, MarkerSensor] = {}
        self.estimators: dict[str, RigRotationEstimator] = {}
        self.frames: dict[str, StereoFrame | None] = {}
        self._estimate_with: dict[str, str | None] = {}
        self._occluders: dict[str, list[tuple[float, float, Any]]] = {}
        on_robot = [n for n, m in spec.markers.items() if m.frame is not None]
        self.orthogonal: dict[str, Any] = {}  # the OrthogonalRig of each orthogonal camera
        for name, camera in spec.cameras.items():
            p = camera.params
            self._occluders[name] = [
                (
                    o["start"],
                    o["end"],
                    SphereObstacle(center=np.asarray(o["center"]), radius=o["radius"]),
                )
                for o in camera.occluders
            ]
            self.estimators[name] = RigRotationEstimator(min_pairs=p.get("estimate_pairs", 20))
            self.frames[name] = None
            if isinstance(camera, OrthogonalSpec):
                self._orthogonal_sensor(name, camera)
                self._estimate_with[name] = None  # calibrated: never fed
                continue
            fx, fy, cx, cy, width, height = camera.intrinsics()
            rig = StereoRig.parallel(
                PinholeCamera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height),
                p["baseline"],
            )
            self.rigs[name] = rig
            pose = camera.transform_left_to_world
            markers = list(self.markers.values())
            sensor: MarkerSensor
            if p["sensor"] == "rendered":
                from wbcf.vision.render import RenderedMarkerSensor

                sensor = RenderedMarkerSensor(
                    rig, markers, pose, self.plant, rate=p["rate"], latency_frames=p["latency"]
                )
            else:
                sensor = MarkerSensor(
                    rig,
                    markers,
                    pose,
                    noise_px=p["noise"],
                    rate=p["rate"],
                    latency_frames=p["latency"],
                    plant=self.plant if p["occlusion"] else None,
                    seed=p["seed"],
                )
            self.sensors[name] = sensor
            self._estimate_with[name] = p["estimate_with"] or (
                on_robot[0] if len(on_robot) == 1 else None
            )
        self._moved: set[str] = set()
        self._history: deque[tuple[float, dict[str, pin.SE3]]] = deque()
        self._processed: dict[str, Any] = {}
        self.tasks: dict[str, Any] = {}  # every visual task made, by name, with its camera
        self.signals: dict[str, list[Any]] = {}
        self._ticks = 0

    def _orthogonal_sensor(self, name: str, camera: OrthogonalSpec) -> None:
        """The rig and sensor of an orthogonal camera (its first camera the reference)."""
        from wbcf.vision import PinholeCamera
        from wbcf.vision.orthogonal import OrthogonalRig, OrthogonalSensor

        p = camera.params
        cameras, poses = [], []
        for k, view in enumerate(camera.views):
            fx, fy, cx, cy, width, height = camera.intrinsics(k)
            cameras.append(PinholeCamera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height))
            poses.append(pin.SE3(camera.rotation(k), np.asarray(view["eye"], dtype=float)))
        rig = OrthogonalRig(cameras, poses, origin=camera.origin, tolerance=p["tolerance"])
        self.orthogonal[name] = rig
        self.sensors[name] = OrthogonalSensor(  # type: ignore[assignment]
            rig,
            list(self.markers.values()),
            noise_px=p["noise"],
            rate=p["rate"],
            latency_frames=p["latency"],
            plant=self.plant if p["occlusion"] else None,
            seed=p["seed"],
        )

    # ------------------------------------------------------------------ tasks
    def estimator(self, camera: str) -> Any:
        if camera not in self.estimators:
            raise ConfigurationError(f"no camera {camera!r}; cameras: {sorted(self.estimators)}")
        return self.estimators[camera]

    def make_task(
        self,
        *,
        marker: str,
        camera: str,
        scheme: str,
        goal: pin.SE3 | None,
        target: str | None,
        offset: pin.SE3 | None,
        gains: tuple[float, float, float, float],
        rotation: str,
        rotation_error: float,
        smoothing: float,
        weight: float,
        name: str | None,
        task_type: Any = None,
    ) -> Any:
        """A visual task of the run (see :func:`visual_servo_task`); ``task_type``: a
        subclass of :class:`~wbcf.tasks.VisualServoTask` to make (an application's)."""
        from wbcf.tasks import VisualServoTask
        from wbcf.vision import FeatureTracker, SlidingGains, make_scheme
        from wbcf.vision.scenario import VIRTUAL, perturbed_rotation

        if camera not in self.sensors:
            raise ConfigurationError(f"no camera {camera!r}; cameras: {sorted(self.sensors)}")
        robot_marker = self.markers[marker]
        orthogonal = camera in self.orthogonal
        if orthogonal:
            if scheme not in ORTHOGONAL_SCHEMES:
                raise ConfigurationError(
                    f"scheme {scheme!r} needs a stereo rig's pixels; the orthogonal rig "
                    f"{camera!r} locates the marker's pose: its schemes are "
                    f"{list(ORTHOGONAL_SCHEMES)}"
                )
            if rotation == "estimated":
                raise ConfigurationError(
                    f"camera {camera!r} is an orthogonal rig, calibrated in the world: it has "
                    "no online rotation estimate (rotation: known)"
                )
            from wbcf.vision.stereo import StereoRig

            # the schemes' stereo model is not read: an orthogonal view gives its located pose
            rig = StereoRig.parallel(self.orthogonal[camera].cameras[0], 1.0)
        else:
            rig = self.rigs[camera]
        # the rig where the file put it: what the controller knows of it (the goal's
        # features, the rotation's guess), whether or not it was moved since
        declared = self.spec.cameras[camera].transform_left_to_world
        guess = np.asarray(declared.rotation).T
        if rotation_error > 0.0:
            guess = perturbed_rotation(guess, rotation_error)
        tracker = FeatureTracker(
            make_scheme(scheme, rig, robot_marker, virtual=VIRTUAL),
            robot_marker,
            R_base_to_left=guess,
            estimator=self.estimators[camera] if rotation == "estimated" else None,
            feed_estimator=False,
            target=target,
            target_offset=offset,
            smoothing=smoothing,
            refine=not orthogonal,  # a located pose has no stereo reprojection to refine
        )
        kp, k1, kv, hold_kd = gains
        task = (task_type or VisualServoTask)(
            tracker,
            gains=SlidingGains(kp=kp, k1=k1, kv=kv, hold_kd=hold_kd),
            weight=weight,
            name=name,
        )
        task.camera = camera
        if goal is not None:
            task.set_target_pose(declared.inverse() * goal * robot_marker.placement)
        self.tasks[task.name] = task
        return task

    # ------------------------------------------------------------------ hook
    def marker_poses(self, t: float, q: Array) -> dict[str, pin.SE3]:
        """Every marker's placement in the world at time t [s] and joint positions q: on a
        frame of the robot (forward kinematics at q), on a body of the scene (the plant's), on
        a path (its offset at t), or fixed. What the sensors see this tick, and what a video's
        insets draw (:mod:`wbcf.video`)."""
        model, data = self.model, self._data
        pin.framesForwardKinematics(model, data, q)
        poses = {}
        for name, marker in self.markers.items():
            spec = self.spec.markers[name]
            if spec.frame is not None:
                poses[name] = data.oMf[model.getFrameId(spec.frame)] * marker.placement
            elif spec.body is not None:
                poses[name] = marker.transform_to_world(self.plant)
            elif name in self._paths:
                offset = self._paths[name].sample(t)[0]
                poses[name] = pin.SE3(
                    marker.placement.rotation, marker.placement.translation + offset
                )
            else:
                poses[name] = marker.placement
        return poses

    def before(self, tick: Any) -> None:
        t, q = tick.t, np.asarray(tick.reading.q, dtype=float)
        poses = self.marker_poses(t, q)
        self._history.append((t, {n: p.copy() for n, p in poses.items()}))
        while self._history and self._history[0][0] < t - 1.0:
            self._history.popleft()
        for name, sensor in self.sensors.items():
            move = self.spec.cameras[name].move
            if move is not None and name not in self._moved and t >= move["at"] - 1e-12:
                self._moved.add(name)
                T = sensor.transform_left_to_world
                R = pin.exp3(np.asarray(move["rotate"], dtype=float)) @ np.asarray(T.rotation)
                sensor.move_rig(pin.SE3(R, T.translation + np.asarray(move["translate"])))
            sensor.obstacles = tuple(
                o for start, end, o in self._occluders[name] if start <= t < end
            )
            frame = sensor.update(t, poses)
            self.frames[name] = frame
            if name in self.orthogonal:
                continue  # calibrated: no rotation estimate to feed
            if frame is not None and self._processed.get(name) is not frame:
                self._processed[name] = frame
                self._feed(name, frame)
        for task in self.ctx.tasks.values():
            camera = getattr(task, "camera", None)
            if camera in self.frames and hasattr(task, "set_measurement"):
                task.set_measurement(self.frames[camera], t)

    def _feed(self, camera: str, frame: StereoFrame) -> None:
        """The camera's rotation estimate gets the marker centre, triangulated and from the
        kinematics at the capture (4.38-4.39)."""
        from wbcf.vision.pose import refine_stereo_pose

        name = self._estimate_with[camera]
        view = None if name is None else frame.views.get(name)
        if name is None or view is None or not view.complete:
            return
        rig = self.rigs[camera]
        pose = view.pose_in_left(rig)
        if pose is None:
            return
        pose = refine_stereo_pose(rig, view.marker, view.pixels_left, view.pixels_right, pose).pose
        _, at_capture = min(self._history, key=lambda e: abs(e[0] - frame.t_capture))
        self.estimators[camera].add(pose.translation, at_capture[name].translation)

    def after(self, tick: Any) -> None:
        """Record each visual task of the phase: its measured pose error (left camera frame,
        [m] and rad), its true Cartesian error (world frame), whether it saw its marker and
        target and whether it held; NaN where a task was not in the stack."""
        k = self._ticks
        self._ticks += 1
        q = np.asarray(tick.before.q, dtype=float)
        for name, task in self.ctx.tasks.items():
            if getattr(task, "camera", None) not in self.sensors:
                continue
            state = task.state
            visual = task.pose_error()
            desired = task.desired_pose_left()
            cartesian = np.full(6, np.nan)
            if desired is not None:
                truth = self.sensors[task.camera].transform_left_to_world * desired
                now = self.marker_poses(tick.t, q)[task.tracker.marker.name]
                cartesian = np.concatenate(
                    (
                        np.asarray(now.translation - truth.translation),
                        pin.log3(np.asarray(now.rotation) @ np.asarray(truth.rotation).T),
                    )
                )
            estimator = self.estimators[task.camera]
            R_true = np.asarray(self.sensors[task.camera].transform_left_to_world.rotation).T
            R_used = task.tracker.R_base_to_left
            rows = {
                "visual_error": np.full(6, np.nan) if visual is None else visual,
                "cartesian_error": cartesian,
                "marker_seen": float(state is not None and state.marker_seen),
                "target_seen": float(state is not None and state.target_seen is not False),
                "holding": float(task.holding),
                "rotation_error": float(np.linalg.norm(pin.log3(R_used @ R_true.T))),
                "rig_stale": float(estimator.stale),
            }
            if task.camera in self.orthogonal:  # the pair that located the marker
                frame = self.frames[task.camera]
                view = None if frame is None else frame.views.get(task.tracker.marker.name)
                pair = getattr(view, "pair", None)
                rows["pair"] = np.full(2, np.nan) if pair is None else np.asarray(pair, float)
            for key, value in rows.items():
                values = self.signals.setdefault(f"{name}/{key}", [])
                blank = np.full_like(np.atleast_1d(np.asarray(value, dtype=float)), np.nan)
                values.extend([blank] * (k - len(values)))
                values.append(np.atleast_1d(np.asarray(value, dtype=float)))
        for values in self.signals.values():
            if len(values) == k:
                values.append(np.full_like(values[-1], np.nan))

    def finish(self, loop: Any) -> None:
        for sensor in self.sensors.values():
            close = getattr(sensor, "close", None)
            if close is not None:
                close()

    def arrays(self) -> dict[str, Array]:
        """The recorded signals, ``<task>/<signal>``, one row per tick: visual_error (6: the
        measured position error [m], then the rotation error [rad], left camera frame),
        cartesian_error (6, world frame, the truth), marker_seen, target_seen, holding,
        rotation_error (of the rotation the task used [rad]), rig_stale; for a task on an
        orthogonal rig, pair (2: the cameras that located its marker, NaN without a pair)."""
        out = {}
        for key, values in self.signals.items():
            a = np.asarray(values, dtype=float)
            out[key] = a[:, 0] if a.shape[1] == 1 else a
        return out


def visual_tasks(result: Any) -> list[str]:
    """The visual tasks a run's vision signals are recorded for."""
    return sorted({key.split("/", 1)[0] for key in getattr(result, "vision", {})})


__all__ = [
    "CAMERA",
    "MARKER",
    "VISUAL_SERVO",
    "CameraSpec",
    "MarkerSpec",
    "RigEstimated",
    "RigMoved",
    "TargetLost",
    "TargetSeen",
    "VisionRuntime",
    "VisionSpec",
    "VisualErrorBelow",
    "check_graph",
    "parse_sections",
    "visual_servo_task",
    "visual_tasks",
]
