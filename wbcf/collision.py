"""The collision world: distances, witness points and normals between the robot and obstacles.

A :class:`CollisionModel` holds coal geometries for the robot's collision geometry (every
MuJoCo geom of the robot description whose ``contype`` or ``conaffinity`` is nonzero: sphere,
capsule, cylinder, box, ellipsoid, mesh), each attached to the pinocchio BODY frame of its
MuJoCo body at the geom's offset from the body, and for the obstacles (the scene's geoms, or
shapes added at run time, static or moved each tick). :meth:`CollisionModel.update`, once per
control tick after :meth:`wbcf.Robot.update`, places them all at once (a pinocchio
``GeometryModel`` of the robot geoms and the obstacles: ``pin.updateGeometryPlacements``), runs
a broad phase that hands on only the pairs within the influence distance (the exact distances
of the pairs of two primitives in one ``pin.computeDistances``, cheaper than any bound of
them in Python; for a pair with a mesh, bounding spheres of the robot geoms against the
obstacles' bounding boxes and against each other first), computes for each pair it hands on
the signed distance d, the witness points on both geometries and the unit normal n (world frame,
pointing from the obstacle, or the second robot geom, to the robot point), and the distance's
row of the joint space:

.. math::

    \\dot d = J_d \\dot q - n^T v_o, \\qquad
    \\ddot d = J_d \\ddot q + \\text{drift}, \\qquad
    J_d = n^T J_p, \\quad J_p = J_{lin} - [r]_\\times J_{ang}

(J_p: world-aligned Jacobian of the body-fixed point at the witness point, r from the body
frame's origin to it; for two robot geoms, the difference of the two points' Jacobians; v_o:
velocity of the obstacle's point). J_d is exact (the envelope theorem: the witness points'
motion along the surfaces does not change d to first order).

Drift. The body-fixed point's own drift, :math:`n^T \\dot J_p \\dot q = n^T(a_o + \\alpha
\\times r + \\omega \\times (\\omega \\times r))` (:func:`point_acceleration`), is not d̈ at
q̈ = 0: it leaves out the witness points sliding on the surfaces and the normal turning, and
these have either sign (a sphere rolling on a plane has d̈ = 0 where the body-fixed point
reports ω²r; a capsule turning about its witness point while parallel to a face brings its
far end down at once, a kink of d). The drift handed on is instead measured: with the
geometries moved on along q̇ (q̈ = 0) and the obstacles along their own motion for a
look-ahead h (the control period),

.. math::

    \\text{drift} = \\frac{2}{h^2}\\left(d(t + h) - d - \\dot d\\, h\\right)

which is d̈ at q̈ = 0 to O(h) where d is smooth and, at a kink within the next period, the
mean d̈ it causes over that period. What one witness point per pair cannot give is the far
end of a flat feature lying nearly parallel to a face (a cylinder's cap, a box's face): turning
about the witness point brings the far rim down at once, and d has a kink there. The
null-space lock adds rows for such geoms' body-fixed rim points or corners, with their own
point drifts (:class:`wbcf.constraints.DistanceConstraint`, contact-patch rows).

Units and accuracy. Everything is in metres. The distances are coal's (the successor of
hpp-fcl, installed with pinocchio), computed by pinocchio's ``computeDistance(s)`` (a coal
``ComputeDistance`` functor and request per pair of the geometry model), with its GJK and
EPA tolerance set to :data:`GJK_TOLERANCE` (10⁻¹⁰ m): the drift above divides a difference
of two distances by h²/2 (2·10⁻⁶ s² at 2 ms), so a distance error of 10⁻⁸ m is 5·10⁻³ m/s²
of drift. Measured against MuJoCo's closed-form capsule-box distance, 2,355
random poses: 10⁻¹⁵ m (python-fcl in millimetres, which this module used before: 2·10⁻⁷ m).

Penetration. Overlapping convex geometries are measured by EPA: d < 0 is minus the
penetration depth, the witness points are the deepest points of each geometry inside the
other, and n = (p_robot − p_obstacle) / d still points the way the robot point must move to
get out. When the geometries only touch (|d| below :data:`TOUCH_DISTANCE`) or EPA gives no
direction, or for a non-convex mesh (a triangle BVH, whose penetration is detected but not
measured: d is then minus the depth of its deepest triangle contact, or 0), the pair keeps
the normal it had on the last tick it had one, or, failing that, the direction from the
obstacle's centre to the robot geom's centre.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, NamedTuple, TypeAlias

import coal
import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

if TYPE_CHECKING:
    import trimesh  # imported where a mesh is made or checked: it costs ~0.3 s to import

from wbcf.description import Description
from wbcf.errors import ConfigurationError, NotFoundError, ShapeError
from wbcf.robot import Robot

Array = npt.NDArray[np.float64]

#: Tolerance of coal's GJK and EPA [m] (see the module docstring).
GJK_TOLERANCE = 1e-10
#: Below this |d| [m] two geometries are taken as touching: the normal is not measured.
TOUCH_DISTANCE = 1e-7
#: From this many pairs of primitives on, the broad phase skips those its sweep bound rules
#: out (see ``_Scene``); below, measuring them all in one ``pin.computeDistances`` costs less
#: (bench/README.md: 85 vs 112 µs a tick with 18 pairs, 286 vs 125 µs with 378).
SWEEP_PAIRS = 100
#: Half extent [m] of the box standing in for an infinite MuJoCo plane (its top face).
PLANE_EXTENT = 50.0
#: Thickness [m] of that box, below the plane.
PLANE_THICKNESS = 1.0

_ALL_BITS = 0xFFFFFFFF


def _distance_request() -> coal.DistanceRequest:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = GJK_TOLERANCE
    return request


_DISTANCE = _distance_request()
_CONTACTS = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, 16)


class ObstacleNotFound(NotFoundError):
    kind = "obstacle"


class GeomNotFound(NotFoundError):
    kind = "collision geom"


# ---------------------------------------------------------------------------------- shapes
@dataclass(frozen=True)
class Sphere:
    """A sphere centred on its frame's origin. radius [m]."""

    radius: float


@dataclass(frozen=True)
class Capsule:
    """A capsule along its frame's z axis, centred on the origin (MuJoCo's convention).

    radius [m]; half_length: half the length of the cylindrical part [m].
    """

    radius: float
    half_length: float


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along its frame's z axis, centred on the origin. radius, half_length [m]."""

    radius: float
    half_length: float


@dataclass(frozen=True)
class Box:
    """A box centred on its frame's origin, half extents along x, y, z [m] (as in MuJoCo)."""

    half_extents: tuple[float, float, float]


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid centred on its frame's origin, semi-axes along x, y, z [m]."""

    radii: tuple[float, float, float]


Shape: TypeAlias = "Sphere | Capsule | Cylinder | Box | Ellipsoid | trimesh.Trimesh"


def _positive(values: Iterable[float], what: str) -> list[float]:
    out = [float(v) for v in values]
    if not all(math.isfinite(v) and v > 0 for v in out):
        raise ConfigurationError(f"{what}: sizes must be finite and > 0 [m], got {out}")
    return out


def _mesh_geometry(
    vertices: Array, faces: npt.NDArray[np.int64], convex: bool
) -> coal.CollisionGeometry:
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addVertices(np.ascontiguousarray(vertices, dtype=np.float64))
    model.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    model.endModel()
    if convex:
        model.buildConvexRepresentation(False)
        return model.convex
    return model


def collision_geometry(shape: Shape) -> tuple[coal.CollisionGeometry, bool]:
    """The coal geometry of a shape (metres) and whether it is convex.

    A trimesh mesh becomes a ``coal.Convex`` if it is convex (penetration depth measured by
    EPA), else a triangle BVH (penetration detected, not measured).
    """
    geometry, convex = _geometry(shape)
    geometry.computeLocalAABB()
    return geometry, convex


def _geometry(shape: Shape) -> tuple[coal.CollisionGeometry, bool]:
    if isinstance(shape, Sphere):
        (r,) = _positive([shape.radius], "sphere")
        return coal.Sphere(r), True
    if isinstance(shape, Capsule):
        r, h = _positive([shape.radius, shape.half_length], "capsule")
        return coal.Capsule(r, 2 * h), True
    if isinstance(shape, Cylinder):
        r, h = _positive([shape.radius, shape.half_length], "cylinder")
        return coal.Cylinder(r, 2 * h), True
    if isinstance(shape, Box):
        x, y, z = _positive(shape.half_extents, "box")
        return coal.Box(2 * x, 2 * y, 2 * z), True
    if isinstance(shape, Ellipsoid):
        a, b, c = _positive(shape.radii, "ellipsoid")
        return coal.Ellipsoid(a, b, c), True
    import trimesh

    if isinstance(shape, trimesh.Trimesh):
        if len(shape.faces) == 0:
            raise ConfigurationError("mesh obstacle: the mesh has no faces")
        convex = bool(shape.is_convex)
        return _mesh_geometry(shape.vertices, shape.faces, convex), convex
    raise ConfigurationError(
        f"unknown shape {shape!r}; shapes are Sphere, Capsule, Cylinder, Box, Ellipsoid "
        "(wbcf.collision) or a trimesh.Trimesh"
    )


@dataclass(frozen=True)
class _PlaneBox(Box):
    """A box standing in for a plane: its frame is the plane's, the box below it."""


def shape_of_geom(model: mujoco.MjModel, geom: int) -> Shape:
    """The shape of a MuJoCo geom in its own frame (a mesh becomes its convex hull, as in
    MuJoCo's collisions; a plane, a box whose top face is the plane)."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    T = mujoco.mjtGeom
    if kind == T.mjGEOM_SPHERE:
        return Sphere(float(size[0]))
    if kind == T.mjGEOM_CAPSULE:
        return Capsule(float(size[0]), float(size[1]))
    if kind == T.mjGEOM_CYLINDER:
        return Cylinder(float(size[0]), float(size[1]))
    if kind == T.mjGEOM_BOX:
        return Box((float(size[0]), float(size[1]), float(size[2])))
    if kind == T.mjGEOM_ELLIPSOID:
        return Ellipsoid((float(size[0]), float(size[1]), float(size[2])))
    if kind == T.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        vertices = np.array(model.mesh_vert[start : start + count], dtype=np.float64)
        import trimesh

        return trimesh.convex.convex_hull(vertices)
    if kind == T.mjGEOM_PLANE:
        x = float(size[0]) if size[0] > 0 else PLANE_EXTENT
        y = float(size[1]) if size[1] > 0 else PLANE_EXTENT
        return _PlaneBox((x, y, PLANE_THICKNESS / 2))
    raise ConfigurationError(
        f"geom {model.geom(geom).name!r}: type {mujoco.mjtGeom(kind).name} has no collision shape"
    )


def _geom_offset(model: mujoco.MjModel, geom: int) -> pin.SE3:
    """Placement of a geom in its body's frame (maps geom coordinates to body coordinates)."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.geom_quat[geom])
    offset = pin.SE3(R.reshape(3, 3), model.geom_pos[geom].copy())
    if isinstance(shape_of_geom(model, geom), _PlaneBox):
        offset = offset * pin.SE3(np.eye(3), np.array([0.0, 0.0, -PLANE_THICKNESS / 2]))
    return offset


def as_pose(pose: pin.SE3 | npt.ArrayLike | None, what: str) -> pin.SE3:
    """A pin.SE3 from an SE3, a 4×4 homogeneous matrix, a position (3,) or None (identity)."""
    if pose is None:
        return pin.SE3.Identity()
    if isinstance(pose, pin.SE3):
        return pose.copy()
    array = np.asarray(pose, dtype=np.float64)
    if array.shape == (3,):
        if not np.all(np.isfinite(array)):
            raise ShapeError(f"{what}: non-finite position")
        return pin.SE3(np.eye(3), array.copy())
    if array.shape != (4, 4) or not np.all(np.isfinite(array)):
        raise ShapeError(
            f"{what}: expected a pin.SE3, a finite 4×4 matrix or a position (3,), got {pose!r}"
        )
    R = array[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ConfigurationError(f"{what}: the 3×3 block is not a rotation matrix")
    return pin.SE3(R.copy(), array[:3, 3].copy())


def _transform(T: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(T.rotation, T.translation)


def _set_pose(transform: coal.Transform3s, T: pin.SE3) -> None:
    """Set a coal transform to T in place (~0.2 µs)."""
    transform.setRotation(T.rotation)
    transform.setTranslation(T.translation)


def _bound(geometry: coal.CollisionGeometry) -> tuple[Array, Array]:
    """Centre and half extents of a geometry's local bounding box (its own frame) [m]."""
    box = geometry.aabb_local
    lo, hi = np.array(box.min_), np.array(box.max_)
    return (lo + hi) / 2, (hi - lo) / 2


# ---------------------------------------------------------------------------------- records
@dataclass
class RobotGeom:
    """A collision geom of the robot, attached to a pinocchio BODY frame.

    Attributes:
        name: MuJoCo geom name (``"<body>/geom<k>"`` for an unnamed geom).
        body: MuJoCo (= pinocchio BODY frame) name of its body.
        frame_id: pinocchio frame id of that body.
        offset: placement of the geom in the body frame (geom to body).
        shape: its shape in the geom frame.
        weld: MuJoCo ``body_weldid`` of its body (0: welded to the world, never moves).
        contype, conaffinity: MuJoCo's contact bitmasks.
        pose: its placement in the world at the last :meth:`CollisionModel.place` (a copy).
        transform: the same as a coal transform (a new one).
    """

    name: str
    body: str
    frame_id: int
    offset: pin.SE3
    shape: Shape
    weld: int
    contype: int
    conaffinity: int
    geometry: coal.CollisionGeometry = field(repr=False)
    convex: bool = True
    #: a live view of its placement in the world's pinocchio GeometryData (set by the world)
    _placement: pin.SE3 | None = field(default=None, repr=False, compare=False)

    @property
    def moves(self) -> bool:
        return self.weld != 0

    @property
    def pose(self) -> pin.SE3:
        return pin.SE3.Identity() if self._placement is None else pin.SE3(self._placement)

    @property
    def transform(self) -> coal.Transform3s:
        return _transform(self.pose)


@dataclass
class Obstacle:
    """An obstacle: a shape at a pose, with the velocity and acceleration of its frame.

    Attributes:
        name: unique name.
        shape: its shape in its own frame.
        pose: placement of its frame in the world (maps obstacle coordinates to world).
        velocity: [v; ω] of its frame, world frame: linear velocity of the origin [m/s],
            angular velocity [rad/s].
        acceleration: [a; α] likewise [m/s²; rad/s²] (classical).
    """

    name: str
    shape: Shape
    pose: pin.SE3
    velocity: Array
    acceleration: Array
    geometry: coal.CollisionGeometry = field(repr=False)
    transform: coal.Transform3s = field(repr=False)
    convex: bool = True
    contype: int = _ALL_BITS
    conaffinity: int = _ALL_BITS
    bound: tuple[Array, Array] = field(default=(np.zeros(3), np.zeros(3)), repr=False)

    @property
    def moves(self) -> bool:
        # on lists: numpy's .any() costs ~1 µs a call on a 6-vector, this a fifth of it
        return any(self.velocity.tolist()) or any(self.acceleration.tolist())

    def point_velocity(self, point: Array) -> Array:
        """Velocity of the obstacle-fixed point at ``point`` (world) [m/s]."""
        return self.velocity[:3] + _cross(self.velocity[3:], point - self.pose.translation)

    def pose_after(self, h: float) -> pin.SE3:
        """Placement after h [s] at the current velocity and acceleration."""
        v, w = self.velocity[:3], self.velocity[3:]
        a, alpha = self.acceleration[:3], self.acceleration[3:]
        R = pin.exp3(w * h + 0.5 * h * h * alpha) @ self.pose.rotation
        return pin.SE3(R, self.pose.translation + v * h + 0.5 * h * h * a)


class Proximity(NamedTuple):
    """One pair within the influence distance, for one tick (world frame, metres).

    Immutable, a named tuple rather than a frozen dataclass: a frozen dataclass's
    ``__init__`` sets its 11 fields through ``object.__setattr__``, ~15× the time of a
    tuple's, and the world makes one per pair per tick (the constraints two more per patch).

    Attributes:
        kind: "obstacle" (robot geom a vs obstacle b) or "self" (robot geoms a and b).
        a, b: names of the robot geom and of the obstacle (or second robot geom).
        distance: signed distance d [m]; < 0: minus the penetration depth.
        point_a, point_b: witness points on a and on b [m].
        normal: unit vector from b to a along which d grows.
        J: row of d̈ in q̈, nᵀ(J_pa − J_pb), shape (nv,).
        drift: d̈ at q̈ = 0 [m/s²] (see :class:`CollisionModel`).
        velocity: ḋ = nᵀ(v_pa − v_pb) [m/s].
        penetrating: the geometries overlap (d ≤ 0).
    """

    kind: Literal["obstacle", "self"]
    a: str
    b: str
    distance: float
    point_a: Array
    point_b: Array
    normal: Array
    J: Array
    drift: float
    velocity: float
    penetrating: bool

    @property
    def pair(self) -> tuple[str, str]:
        return (self.a, self.b)

    @property
    def label(self) -> str:
        """``a–b``, for logs."""
        return f"{self.a}–{self.b}"


class _Raw(NamedTuple):
    """A measured pair, before its rows are computed.

    normal: None when the pair is apart (d > :data:`TOUCH_DISTANCE`: the rows take
    (p_a − p_b) / d) or has no measured normal (touching, a mesh: the pair's last one);
    pair: its index in the scene's collision pairs, -1 for a pair the world does not check.
    """

    distance: float
    point_a: Array
    point_b: Array
    normal: Array | None
    pair: int


#: (kind, robot geom index, obstacle name or robot geom index)
_Key = tuple[str, int, int | str]


@dataclass
class _Candidates:
    """The robot-obstacle pairs a world checks, as arrays for its broad phase (one row each):
    the robot geom, the obstacle's name, pose and local bounding box, the geom's bounding
    radius. Made again when obstacles were added or removed (the world's layout); a moved
    obstacle's rows are set in place (:meth:`move`)."""

    layout: int
    geoms: npt.NDArray[np.int64]
    index: list[int]  # geoms, as a list
    names: list[str]
    rows: dict[str, slice]  # obstacle: its rows (contiguous)
    origin: Array
    rotation: Array
    middle: Array
    half: Array
    radius: Array

    @classmethod
    def of(cls, world: CollisionModel) -> _Candidates:
        geoms: list[int] = []
        names: list[str] = []
        rows: dict[str, slice] = {}
        for name, o in world.obstacles.items():
            start = len(geoms)
            geoms += [i for i, g in enumerate(world.robot_geoms) if world._checks(g, o)]
            names += [name] * (len(geoms) - start)
            rows[name] = slice(start, len(geoms))
        obstacles = [world.obstacles[name] for name in names]
        index = np.array(geoms, dtype=np.int64)
        return cls(
            layout=world._layout,
            geoms=index,
            index=geoms,
            names=names,
            rows=rows,
            origin=np.array([o.pose.translation for o in obstacles]).reshape(-1, 3),
            rotation=np.array([o.pose.rotation for o in obstacles]).reshape(-1, 3, 3),
            middle=np.array([o.bound[0] for o in obstacles]).reshape(-1, 3),
            half=np.array([o.bound[1] for o in obstacles]).reshape(-1, 3),
            radius=world._radius[index],
        )

    def move(self, name: str, pose: pin.SE3) -> None:
        """An obstacle's new pose, in its rows."""
        rows = self.rows[name]
        self.origin[rows] = pose.translation
        self.rotation[rows] = pose.rotation


@dataclass
class _Scene:
    """The world as pinocchio geometry, for one layout of obstacles and one robot model.

    A ``pin.GeometryModel`` of the robot geoms (ids 0…n−1, each on its frame's parent joint at
    the frame's placement times the geom's offset) and the obstacles (ids n…, on the universe
    joint at their poses), whose collision pairs are the broad phase's candidates (pair k:
    row k of :class:`_Candidates`) and then the self pairs, sorted. Two ``GeometryData``: one
    at the robot's state (``pin.updateGeometryPlacements``: every placement in one call), one
    at the look-ahead's, each with a coal distance functor and request per pair
    (``pin.computeDistance``).

    A pair of two primitives (sphere, capsule, cylinder, box, ellipsoid) is "direct": with
    :data:`SWEEP_PAIRS` of them or more, it is measured exactly unless its last exact
    distance, less how far its geoms can have moved since, is still beyond the influence
    distance (see ``sweep``); with fewer, or failing such a bound (a joint other than hinge or
    slide, a slide without limits), all of them in one ``pin.computeDistances`` a tick (the
    others are inactive there). A pair with a mesh is
    bounded first by bounding volumes (:meth:`CollisionModel._broad_phase`).

    The sweep bound: a point of a geom moves by at most Σ_j |Δq_j| L_j between two
    configurations (along the straight path in q), L_j an upper bound of its distance from
    joint j's axis (a hinge: the lengths of the joint placements from j down to the geom, plus
    the geom's reach about its frame; a slide: 1, and its travel counts in the lengths above
    it); a distance moves by at most its two geoms' motion. ``anchor_q``, ``anchor_d``: the
    configuration and the distance of each direct pair's last exact measure (−∞: none yet,
    or its obstacle moved since).
    """

    model: pin.Model
    layout: int
    geometry: pin.GeometryModel
    data: pin.GeometryData
    ahead: pin.GeometryData
    kinematics: pin.Data  # the look-ahead's
    ids: dict[str, int]  # obstacle: its geometry id
    pairs: dict[_Key, int]  # pair: its collision pair index
    keys: list[_Key]  # collision pair index: its pair
    labels: list[tuple[Literal["obstacle", "self"], str, str]]  # its kind and names
    poses: list[pin.SE3]  # live views of data.oMg
    results: list[coal.DistanceResult]  # live views of data.distanceResults
    first_self: int  # index of the first self pair
    direct: list[int]  # the pairs of two primitives
    bounded: npt.NDArray[np.bool_]  # per pair: it has a mesh (bounded first)
    centred: list[int]  # the moving robot geoms of bounded pairs (their centres placed)
    masks: Array  # per robot geom: 1 on the velocity indices of the joints moving its frame
    sweep: Array | None  # per direct pair: Σ of its geoms' L_j (None: no bound, all measured)
    anchor_q: Array  # per direct pair: q at its last exact distance
    anchor_d: Array  # per direct pair: that distance [m] (−∞: to be measured)
    direct_rows: dict[str, list[int]]  # obstacle: its rows in direct

    @classmethod
    def of(cls, world: CollisionModel, model: pin.Model, candidates: _Candidates) -> _Scene:
        geometry = pin.GeometryModel()
        masks = np.zeros((len(world.robot_geoms), model.nv))
        for k, g in enumerate(world.robot_geoms):
            frame = model.frames[g.frame_id]
            placement = frame.placement * g.offset
            geometry.addGeometryObject(
                pin.GeometryObject(
                    f"robot/{g.name}", frame.parentJoint, g.frame_id, placement, g.geometry
                )
            )
            for joint in model.supports[frame.parentJoint]:
                if joint > 0:
                    start = model.joints[joint].idx_v
                    masks[k, start : start + model.joints[joint].nv] = 1.0
        ids = {}
        for name, o in world.obstacles.items():
            ids[name] = geometry.addGeometryObject(
                pin.GeometryObject(f"obstacle/{name}", 0, 0, o.pose, o.geometry)
            )
        keys: list[_Key] = []
        primitive: list[bool] = []
        for i, name in zip(candidates.index, candidates.names, strict=True):
            keys.append(("obstacle", i, name))
            primitive.append(_primitive(world.robot_geoms[i].shape, world.obstacles[name].shape))
            geometry.addCollisionPair(pin.CollisionPair(i, ids[name]))
        first_self = len(keys)
        for i, j in sorted(world.self_pairs):
            keys.append(("self", i, j))
            primitive.append(_primitive(world.robot_geoms[i].shape, world.robot_geoms[j].shape))
            geometry.addCollisionPair(pin.CollisionPair(i, j))
        direct = [k for k, is_direct in enumerate(primitive) if is_direct]
        lengths = _sweep_lengths(world, model) if len(direct) >= SWEEP_PAIRS else None
        sweep = None
        if lengths is not None:
            sweep = np.array([lengths[list(_geoms_of(keys[k]))].sum(axis=0) for k in direct])
            sweep = sweep.reshape(len(direct), model.nv)
        data, ahead = geometry.createData(), geometry.createData()
        for k, direct_pair in enumerate(primitive):
            data.distanceRequests[k] = _DISTANCE
            ahead.distanceRequests[k] = _DISTANCE
            if not direct_pair:
                data.deactivateCollisionPair(k)
        return cls(
            model=model,
            layout=candidates.layout,
            geometry=geometry,
            data=data,
            ahead=ahead,
            kinematics=model.createData(),
            ids=ids,
            pairs={key: k for k, key in enumerate(keys)},
            keys=keys,
            labels=[
                ("obstacle", world.robot_geoms[i].name, b)
                if isinstance(b, str)
                else ("self", world.robot_geoms[i].name, world.robot_geoms[b].name)
                for _, i, b in keys
            ],
            poses=list(data.oMg),
            results=list(data.distanceResults),
            first_self=first_self,
            direct=direct,
            bounded=~np.array(primitive, dtype=bool),
            sweep=sweep,
            anchor_q=np.zeros((len(direct), model.nv)),
            anchor_d=np.full(len(direct), -np.inf),
            direct_rows={
                name: [r for r, k in enumerate(direct) if keys[k][2] == name] for name in ids
            },
            centred=sorted(
                {i for k, key in enumerate(keys) if not primitive[k] for i in _geoms_of(key)}
                & set(world._moving_index)
            ),
            masks=masks,
        )


_HINGES = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_SLIDES = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def _sweep_lengths(world: CollisionModel, model: pin.Model) -> Array | None:
    """Per robot geom and joint, L_j: how far a point of the geom moves at most per unit of
    q_j (see :class:`_Scene`); None when a joint is neither a hinge nor a slide with limits."""
    travel = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind in _SLIDES:
            i = model.joints[j].idx_q
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not (math.isfinite(lo) and math.isfinite(hi)):
                return None
            travel[j] = max(abs(lo), abs(hi))
        elif kind not in _HINGES:
            return None
    lengths = np.zeros((len(world.robot_geoms), model.nv))
    for k, g in enumerate(world.robot_geoms):
        frame = model.frames[g.frame_id]
        local = frame.placement * g.offset
        reach = float(np.linalg.norm(local.act(world._centre_local[k]))) + world._radius[k]
        j = frame.parentJoint
        while j > 0:
            hinge = model.joints[j].shortname() in _HINGES
            lengths[k, model.joints[j].idx_v] = reach if hinge else 1.0
            reach += float(np.linalg.norm(model.jointPlacements[j].translation)) + travel[j]
            j = model.parents[j]
    return lengths


def _geoms_of(key: _Key) -> list[int]:
    """The robot geoms of a pair."""
    return [key[1]] if isinstance(key[2], str) else [key[1], key[2]]


def _primitive(*shapes: Shape) -> bool:
    """Whether all the shapes are primitives (not meshes)."""
    return all(isinstance(s, Sphere | Capsule | Cylinder | Box | Ellipsoid) for s in shapes)


def _cross(a: Array, b: Array) -> Array:
    """a × b of two 3-vectors (np.cross costs ~10 µs on 3-vectors, this ~1 µs)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


# ---------------------------------------------------------------------------------- world
class CollisionModel:
    """The robot's collision geometry and its obstacles, measured once per tick with coal.

    Usually built with :meth:`from_description`. Constraints call :meth:`update` themselves
    (it does nothing when the robot and the obstacles have not changed since the last call), so
    in a control loop nothing else is needed; an obstacle moved with :meth:`set_obstacle_pose`
    is measured again at the next :meth:`update`.

    Args:
        robot_geoms: the robot's collision geoms.
        self_pairs: index pairs into ``robot_geoms`` checked for self-collision.
        influence_distance: pairs farther apart than this are not handed on [m]; constraints
            may raise it (:meth:`require_influence`).

    Attributes:
        obstacle_proximities: the robot-obstacle rows of the last :meth:`update`, sorted.
        self_proximities: the self-collision rows of the last :meth:`update`, sorted.
        horizon: default look-ahead of the drift [s].
    """

    def __init__(
        self,
        robot_geoms: Sequence[RobotGeom],
        self_pairs: Iterable[tuple[int, int]],
        influence_distance: float = 0.15,
    ) -> None:
        if not influence_distance > 0:
            raise ConfigurationError(
                f"influence_distance must be > 0 [m], got {influence_distance}"
            )
        self.robot_geoms: list[RobotGeom] = list(robot_geoms)
        self.self_pairs: frozenset[tuple[int, int]] = frozenset(
            (min(i, j), max(i, j)) for i, j in self_pairs if i != j
        )
        self.influence_distance = float(influence_distance)
        self.horizon = 2e-3
        self.obstacles: dict[str, Obstacle] = {}
        self.obstacle_proximities: tuple[Proximity, ...] = ()
        self.self_proximities: tuple[Proximity, ...] = ()
        self._geom_index = {g.name: i for i, g in enumerate(self.robot_geoms)}
        self._moving_index = [k for k, g in enumerate(self.robot_geoms) if g.moves]
        # the world as pinocchio geometry (made at the first placement and when obstacles
        # are added or removed), and the robot it was last placed for
        self._scene: _Scene | None = None
        self._robot: Robot | None = None
        # broad phase: each robot geom's bounding sphere (its local box's centre, radius) ...
        bounds = [_bound(g.geometry) for g in self.robot_geoms]
        self._centre_local = np.array([c for c, _ in bounds]).reshape(-1, 3)
        self._radius = np.array([float(np.linalg.norm(h)) for _, h in bounds])
        self._centre = np.zeros((len(self.robot_geoms), 3))  # world, at the last placement
        self._offcentre = {k for k, (c, _) in enumerate(bounds) if np.any(c != 0.0)}
        # ... against each obstacle's box, and against each other for the self pairs
        pairs = sorted(self.self_pairs)
        self._self_i = np.array([i for i, _ in pairs], dtype=np.int64)
        self._self_j = np.array([j for _, j in pairs], dtype=np.int64)
        # the robot-obstacle pairs checked, with their obstacles' boxes (made when needed)
        self._candidates: _Candidates | None = None
        # functors of the pairs the world does not check (distance() of any pair)
        self._functors: dict[_Key, coal.ComputeDistance] = {}
        self._stamp: tuple[int, int, int, float] | None = None
        self._version = 0  # bumped when an obstacle is added, removed or moved
        self._layout = 0  # bumped when an obstacle is added or removed
        self._normals: dict[_Key, Array] = {}
        self._result = coal.DistanceResult()  # reused (its witness points come out as copies)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_description(
        cls,
        description: Description,
        *,
        influence_distance: float = 0.15,
        allowed: Iterable[tuple[str, str]] = (),
        scene_obstacles: bool = True,
        self_collision: bool = True,
    ) -> CollisionModel:
        """The collision world of a robot description (and, optionally, of its scene).

        Robot geoms: every geom of ``description.robot_model`` (robot + tool) with a nonzero
        ``contype`` or ``conaffinity``, attached to the pinocchio BODY frame of its body.
        Self-collision pairs follow MuJoCo's own contact filter: compatible bitmasks, not on
        the same rigid group of bodies nor on a parent-child pair of them (``body_weldid``),
        not excluded by a ``<contact><exclude>`` of the model, and not in ``allowed``.

        Args:
            description: the robot description.
            influence_distance: see the class [m].
            allowed: pairs (geom or body name, geom or body name) never checked for
                self-collision.
            self_collision: check self-collision pairs (False: none, a world for obstacles
                only, which :class:`~wbcf.constraints.SelfCollisionAvoidance` refuses).
            scene_obstacles: make every collision geom of the scene (not of the robot) a
                static obstacle named after the geom (a mocap body's geoms can then be moved
                with :meth:`set_obstacle_pose`); a plane becomes a box whose top face is the
                plane (:data:`PLANE_EXTENT`).
        """
        m = description.robot_model
        pin_model = description.pin_model
        geoms: list[RobotGeom] = []
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0) or b == 0:
                continue  # visual only, or scenery of the robot file's world body
            body = m.body(b).name
            if not pin_model.existFrame(body, pin.FrameType.BODY):
                raise ConfigurationError(
                    f"geom {m.geom(g).name!r}: body {body!r} is not a frame of pinocchio's model"
                )
            shape = shape_of_geom(m, g)
            geometry, convex = collision_geometry(shape)
            geoms.append(
                RobotGeom(
                    name=m.geom(g).name or f"{body}/geom{g}",
                    body=body,
                    frame_id=int(pin_model.getFrameId(body, pin.FrameType.BODY)),
                    offset=_geom_offset(m, g),
                    shape=shape,
                    weld=int(m.body_weldid[b]),
                    contype=int(m.geom_contype[g]),
                    conaffinity=int(m.geom_conaffinity[g]),
                    geometry=geometry,
                    convex=convex,
                )
            )
        pairs = _self_pairs(m, geoms, allowed) if self_collision else []
        world = cls(geoms, pairs, influence_distance)
        if scene_obstacles:
            world._add_scene(description)
        return world

    def _add_scene(self, description: Description) -> None:
        plant = description.compile_plant()
        data = mujoco.MjData(plant)
        mujoco.mj_kinematics(plant, data)
        robot = description.robot_model
        robot_bodies = {robot.body(i).name for i in range(1, robot.nbody)}
        for g in range(plant.ngeom):
            if plant.geom_contype[g] == 0 and plant.geom_conaffinity[g] == 0:
                continue
            body = plant.body(int(plant.geom_bodyid[g])).name
            if body in robot_bodies:
                continue
            shape = shape_of_geom(plant, g)
            pose = pin.SE3(data.geom_xmat[g].reshape(3, 3).copy(), data.geom_xpos[g].copy())
            if isinstance(shape, _PlaneBox):
                pose = pose * pin.SE3(np.eye(3), np.array([0.0, 0.0, -PLANE_THICKNESS / 2]))
            obstacle = self.add_obstacle(
                plant.geom(g).name or f"{body or 'world'}/geom{g}", shape, pose
            )
            obstacle.contype = int(plant.geom_contype[g])
            obstacle.conaffinity = int(plant.geom_conaffinity[g])

    # ------------------------------------------------------------------ obstacles
    def add_obstacle(
        self,
        name: str,
        shape: Shape,
        pose: pin.SE3 | npt.ArrayLike | None = None,
        velocity: npt.ArrayLike | None = None,
    ) -> Obstacle:
        """Add an obstacle.

        Args:
            name: unique name.
            shape: a :class:`Sphere`, :class:`Capsule`, :class:`Cylinder`, :class:`Box`,
                :class:`Ellipsoid` or a ``trimesh.Trimesh`` (vertices in the obstacle frame
                [m]; a non-convex mesh's penetration is detected but not measured).
            pose: placement of the obstacle frame in the world (pin.SE3, 4×4, or a position).
            velocity: [v; ω] of the obstacle frame in the world [m/s; rad/s] (default 0).
        """
        if not isinstance(name, str) or not name:
            raise ConfigurationError(f"obstacle name must be a non-empty string, got {name!r}")
        if name in self.obstacles:
            raise ConfigurationError(f"obstacle {name!r} exists already; use set_obstacle_pose")
        geometry, convex = collision_geometry(shape)
        T = as_pose(pose, f"obstacle {name!r}: pose")
        obstacle = Obstacle(
            name=name,
            shape=shape,
            pose=T,
            velocity=_twist(velocity, f"obstacle {name!r}: velocity"),
            acceleration=np.zeros(6),
            geometry=geometry,
            transform=_transform(T),
            convex=convex,
            bound=_bound(geometry),
        )
        self.obstacles[name] = obstacle
        self._version += 1
        self._layout += 1
        return obstacle

    def remove_obstacle(self, name: str) -> None:
        """Remove an obstacle by name."""
        self.obstacle(name)
        del self.obstacles[name]
        self._normals = {k: v for k, v in self._normals.items() if k[2] != name}
        self._functors = {k: v for k, v in self._functors.items() if k[2] != name}
        self._version += 1
        self._layout += 1

    def obstacle(self, name: str) -> Obstacle:
        """An obstacle by name; raises ObstacleNotFound listing them."""
        try:
            return self.obstacles[name]
        except KeyError:
            raise ObstacleNotFound(name, self.obstacles, where="collision world") from None

    def set_obstacle_pose(
        self,
        name: str,
        pose: pin.SE3 | npt.ArrayLike,
        velocity: npt.ArrayLike | None = None,
        acceleration: npt.ArrayLike | None = None,
    ) -> None:
        """Move an obstacle (before this tick's :meth:`update`).

        Args:
            name: the obstacle.
            pose: placement of its frame in the world (pin.SE3, 4×4, or a position (3,)).
            velocity: [v; ω] of its frame in the world [m/s; rad/s], or v alone (3,); the
                constraints read it in ḋ and d̈ (default 0: a static obstacle that was moved).
            acceleration: [a; α] of its frame [m/s²; rad/s²], or a alone (default 0).
        """
        obstacle = self.obstacle(name)
        obstacle.pose = as_pose(pose, f"obstacle {name!r}: pose")
        obstacle.velocity = _twist(velocity, f"obstacle {name!r}: velocity")
        obstacle.acceleration = _twist(acceleration, f"obstacle {name!r}: acceleration")
        _set_pose(obstacle.transform, obstacle.pose)
        if self._candidates is not None and self._candidates.layout == self._layout:
            self._candidates.move(name, obstacle.pose)
        scene = self._scene
        if scene is not None and scene.layout == self._layout:
            gid = scene.ids[name]
            scene.geometry.geometryObjects[gid].placement = obstacle.pose
            scene.data.oMg[gid] = obstacle.pose  # distance() sees it before the next place
            scene.anchor_d[scene.direct_rows[name]] = -np.inf  # its pairs measured again
        self._version += 1

    def require_influence(self, distance: float) -> None:
        """Make the broad phase hand on every pair closer than ``distance`` [m] too."""
        if not distance > 0:
            raise ConfigurationError(f"influence distance must be > 0 [m], got {distance}")
        if distance > self.influence_distance:
            self.influence_distance = float(distance)
            self._stamp = None

    # ------------------------------------------------------------------ names
    @property
    def geom_names(self) -> list[str]:
        """Names of the robot's collision geoms."""
        return [g.name for g in self.robot_geoms]

    def geom(self, name: str) -> RobotGeom:
        """A robot collision geom by name; raises GeomNotFound listing them."""
        index = self._geom_index.get(name)
        if index is None:
            raise GeomNotFound(name, self.geom_names, where="collision world")
        return self.robot_geoms[index]

    @property
    def self_pair_names(self) -> list[tuple[str, str]]:
        """The robot geom pairs checked for self-collision, by name."""
        return sorted(
            (self.robot_geoms[i].name, self.robot_geoms[j].name) for i, j in self.self_pairs
        )

    # ------------------------------------------------------------------ per tick
    def place(self, robot: Robot) -> None:
        """Put the robot geoms at the robot's current configuration (after robot.update).

        One ``pin.updateGeometryPlacements`` from the robot's joint placements; the broad
        phase's bounding-sphere centres of the moving geoms of pairs with a mesh read from it.
        """
        scene = self._scene
        if scene is None or scene.layout != self._layout or scene.model is not robot.model:
            scene = self._make_scene(robot.model)
        pin.updateGeometryPlacements(robot.model, robot.data, scene.geometry, scene.data)
        self._robot = robot
        if scene.centred:
            poses, centre, local = scene.poses, self._centre, self._centre_local
            for k in scene.centred:  # (a mesh's bounding box need not be centred on its frame)
                centre[k] = poses[k].act(local[k]) if k in self._offcentre else poses[k].translation

    def _make_scene(self, model: pin.Model) -> _Scene:
        """The pinocchio geometry of the world's present layout (and the broad phase's
        candidates), the welded geoms' bounding centres placed once."""
        candidates = self._candidates
        if candidates is None or candidates.layout != self._layout:
            candidates = self._candidates = _Candidates.of(self)
        scene = self._scene = _Scene.of(self, model, candidates)
        for k, g in enumerate(self.robot_geoms):
            g._placement = scene.poses[k]
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        pin.updateGeometryPlacements(model, data, scene.geometry, scene.data)
        for k, g in enumerate(self.robot_geoms):
            if not g.moves:
                self._centre[k] = scene.poses[k].act(self._centre_local[k])
        return scene

    def update(self, robot: Robot, horizon: float | None = None, force: bool = False) -> None:
        """Measure every pair within the influence distance at the robot's current state.

        Call after ``robot.update`` (the constraints do it); does nothing when neither the
        robot nor the obstacles changed since the last call, unless ``force``.
        Fills :attr:`obstacle_proximities` and :attr:`self_proximities`.

        Args:
            robot: the robot, updated for this tick.
            horizon: look-ahead h of the drift [s] (default :attr:`horizon`); the constraints
                pass their control period.
            force: measure even if nothing changed.
        """
        h = self.horizon if horizon is None else float(horizon)
        if not h > 0:
            raise ConfigurationError(f"horizon must be > 0 [s], got {h}")
        stamp = (id(robot), robot.tick, self._version, h)
        if stamp == self._stamp and not force:
            return
        self.place(robot)
        found = self._broad_phase()
        ahead = self._look_ahead(robot, found, h)
        rows = self._rows(robot, found, ahead, h)
        rows.sort(key=lambda p: (p.a, p.b))
        self.obstacle_proximities = tuple(p for p in rows if p.kind == "obstacle")
        self.self_proximities = tuple(p for p in rows if p.kind == "self")
        self._stamp = stamp

    def _broad_phase(self) -> dict[_Key, _Raw]:
        """Every geom pair within the influence distance (after :meth:`place`).

        The pairs of two primitives: their exact distances, all in one
        ``pin.computeDistances``. A pair with a mesh is measured only when a lower bound of its
        distance is below the influence distance: the distance from the robot geom's bounding
        sphere to the obstacle's bounding box (both from the local bounding boxes of their
        geometries), or between the two bounding spheres of a self pair.
        """
        found: dict[_Key, _Raw] = {}
        limit = self.influence_distance
        scene, pairs = self._scene, self._candidates
        assert scene is not None and pairs is not None and pairs.layout == scene.layout
        data, keys = scene.data, scene.keys
        if scene.direct and scene.sweep is not None:
            # the pairs whose last distance, less their geoms' motion since, is not beyond
            assert self._robot is not None  # set by place
            q = self._robot.q
            anchor_q, anchor_d, direct = scene.anchor_q, scene.anchor_d, scene.direct
            moved = (np.abs(anchor_q - q) * scene.sweep).sum(axis=1)
            stale = np.flatnonzero(anchor_d - moved < limit).tolist()
            geometry = scene.geometry
            for r in stale:
                k = direct[r]
                result = pin.computeDistance(geometry, data, k)
                anchor_d[r] = result.min_distance
                self._record(found, keys, k, result, limit, data)
            anchor_q[stale] = q
        elif scene.direct:
            pin.computeDistances(scene.geometry, data)
            results = scene.results
            for k in scene.direct:
                self._record(found, keys, k, results[k], limit, data)
        if len(scene.direct) == len(keys):
            return found
        centre, radius = self._centre, self._radius
        near = []
        if pairs.geoms.shape[0]:
            local = np.einsum("pi,pij->pj", centre[pairs.geoms] - pairs.origin, pairs.rotation)
            outside = np.maximum(np.abs(local - pairs.middle) - pairs.half, 0.0)
            bound = np.sqrt((outside * outside).sum(axis=1)) - pairs.radius
            near += np.flatnonzero((bound < limit) & scene.bounded[: scene.first_self]).tolist()
        if self._self_i.shape[0]:
            gap = centre[self._self_i] - centre[self._self_j]
            bound = np.sqrt((gap * gap).sum(axis=1)) - radius[self._self_i] - radius[self._self_j]
            mask = (bound < limit) & scene.bounded[scene.first_self :]
            near += (np.flatnonzero(mask) + scene.first_self).tolist()
        for k in near:
            raw = self._pair(keys[k], k, data)
            if raw.distance < limit:
                found[keys[k]] = raw
        return found

    @staticmethod
    def _checks(g: RobotGeom, o: Obstacle) -> bool:
        """Whether the world checks robot geom g against obstacle o (it moves, and their
        contact bitmasks match)."""
        return g.moves and bool(g.contype & o.conaffinity or o.contype & g.conaffinity)

    def _geometries(self, key: _Key) -> tuple[coal.CollisionGeometry, coal.CollisionGeometry, bool]:
        """The geometries of a pair (robot geom first) and whether both are convex."""
        a = self.robot_geoms[key[1]]
        other = key[2]
        b = self.obstacles[other] if isinstance(other, str) else self.robot_geoms[other]
        return a.geometry, b.geometry, a.convex and b.convex

    def _transforms(
        self, key: _Key, data: pin.GeometryData
    ) -> tuple[coal.Transform3s, coal.Transform3s]:
        """coal transforms of a pair's geometries at the placements of ``data``."""
        scene = self._scene
        assert scene is not None
        other = key[2]
        oMg = data.oMg
        Ta, Tb = oMg[key[1]], oMg[scene.ids[other] if isinstance(other, str) else other]
        return _transform(Ta), _transform(Tb)

    def _record(
        self,
        found: dict[_Key, _Raw],
        keys: Sequence[_Key],
        k: int,
        result: pin.DistanceResult,
        limit: float,
        data: pin.GeometryData,
    ) -> None:
        """Keep pair k's distance ``result`` if it is within ``limit``: apart, with coal's
        witness points (the normal from them); touching or penetrating, measured again by
        :meth:`_pair` (the normal from the contact)."""
        d = result.min_distance
        if d >= limit:
            return
        if d > TOUCH_DISTANCE:
            found[keys[k]] = _Raw(d, result.getNearestPoint1(), result.getNearestPoint2(), None, k)
            return
        raw = self._pair(keys[k], k, data)
        if raw.distance < limit:
            found[keys[k]] = raw

    def _pair(self, key: _Key, pair: int, data: pin.GeometryData) -> _Raw:
        """Distance, witness points and normal of a pair (its collision pair index, -1 if the
        world does not check it) at the placements of ``data``.

        Apart (d > :data:`TOUCH_DISTANCE`): GJK's distance and witness points, n = (p_a −
        p_b) / d. Overlapping convex geometries: EPA's depth (d < 0) and deepest points.
        Touching, or EPA without a direction, or a non-convex mesh: no normal (and for the
        mesh, minus the depth of its deepest triangle contact).
        """
        result = self._distance(key, pair, data)
        d = result.min_distance
        pa, pb = result.getNearestPoint1(), result.getNearestPoint2()
        if d > TOUCH_DISTANCE:
            return _Raw(d, pa, pb, None, pair)
        ga, gb, convex = self._geometries(key)
        # EPA can fail on a deep overlap (a depth of ~1e308): then as for a mesh, below
        failed = not d >= -self._reach(key)
        if convex and not failed:
            gap = pa - pb
            if d < -TOUCH_DISTANCE and float(gap @ gap) > (0.5 * d) ** 2:
                return _Raw(d, pa, pb, gap / d, pair)
            return _Raw(min(d, 0.0), pa, pb, None, pair)
        ta, tb = self._transforms(key, data)
        contacts = coal.CollisionResult()  # a contact point, no direction
        coal.collide(ga, ta, gb, tb, _CONTACTS, contacts)
        reach = self._reach(key)
        found = [c for c in contacts.getContacts() if abs(c.penetration_depth) <= reach]
        if found:
            deepest = max(found, key=lambda c: abs(c.penetration_depth))
            point, d = np.array(deepest.pos), -abs(float(deepest.penetration_depth))
        else:
            point, d = np.array(ta.getTranslation()), 0.0
        return _Raw(min(d, 0.0), point, point.copy(), None, pair)

    def _distance(self, key: _Key, pair: int, data: pin.GeometryData) -> coal.DistanceResult:
        """coal's distance of a pair at the placements of ``data``: ``pin.computeDistance``
        for a pair the world checks, else a functor of its own."""
        scene = self._scene
        assert scene is not None
        if pair >= 0:
            return pin.computeDistance(scene.geometry, data, pair)
        functor = self._functors.get(key)
        if functor is None:
            ga, gb, _ = self._geometries(key)
            functor = self._functors[key] = coal.ComputeDistance(ga, gb)
        result = self._result
        result.clear()  # the functor keeps a smaller distance of a result it was given
        functor(*self._transforms(key, data), _DISTANCE, result)
        return result

    def _reach(self, key: _Key) -> float:
        """An upper bound of a pair's penetration depth [m]: the sum of the radii of the
        spheres about their bounding boxes' centres."""
        other = key[2]
        if isinstance(other, str):
            r_b = float(np.linalg.norm(self.obstacles[other].bound[1]))
        else:
            r_b = float(self._radius[other])
        return float(self._radius[key[1]]) + r_b

    def _fallback_normal(self, key: _Key) -> Array:
        """The last normal of the pair, else from b's centre to a's."""
        kept = self._normals.get(key)
        if kept is not None:
            return kept
        a = self.robot_geoms[key[1]].pose.translation
        other = key[2]
        b = (
            self.obstacles[other].pose.translation
            if isinstance(other, str)
            else self.robot_geoms[other].pose.translation
        )
        direction = a - b
        norm = float(np.linalg.norm(direction))
        return direction / norm if norm > 0 else np.array([0.0, 0.0, 1.0])

    def _look_ahead(self, robot: Robot, found: dict[_Key, _Raw], h: float) -> list[float]:
        """Distance of each pair found at q + q̇ h (q̈ = 0), obstacles moved by their motion
        [m], in the order of ``found``.

        Measured on the scene's second GeometryData, so that the placed geoms stay where the
        robot is.
        """
        if not found:
            return []
        scene = self._scene
        assert scene is not None
        model, geometry, ahead = robot.model, scene.geometry, scene.ahead
        q = pin.integrate(model, robot.q, robot.v * h)
        pin.updateGeometryPlacements(model, scene.kinematics, geometry, ahead, q)
        moved = set()
        for key in found:
            name = key[2]
            if isinstance(name, str) and name not in moved:
                moved.add(name)
                o = self.obstacles[name]
                if o.moves:
                    ahead.oMg[scene.ids[name]] = o.pose_after(h)
        out = []
        for key, raw in found.items():
            d = pin.computeDistance(geometry, ahead, raw.pair).min_distance
            # apart: GJK's distance is _pair's
            out.append(d if d > TOUCH_DISTANCE else self._pair(key, raw.pair, ahead).distance)
        return out

    def _rows(
        self, robot: Robot, found: dict[_Key, _Raw], ahead: list[float], h: float
    ) -> list[Proximity]:
        """The rows of the measured pairs: J = nᵀ(J_pa − J_pb), ḋ, and the look-ahead drift.

        A body-fixed point p (world) of a frame moves at v_p = J_lin q̇ + J_ang q̇ × p with
        J_lin, J_ang the joint Jacobians in pinocchio's WORLD convention (``data.J``, which
        ``Robot.update`` computes) over the joints that move the frame; so nᵀ J_p = (n, p ×
        n)ᵀ J masked to those joints. Each pair's (n, p × n) in Python floats (numpy's ufuncs
        cost ~1 µs a call on 3-vectors), then one product of the stacked rows with J.
        """
        if not found:
            return []
        scene = self._scene
        assert scene is not None
        labels = scene.labels
        weights, index = [], []
        pairs_self = False
        for key, raw in found.items():
            ax, ay, az = raw.point_a.tolist()
            n = raw.normal
            if n is None and raw.distance > TOUCH_DISTANCE:
                bx, by, bz = raw.point_b.tolist()
                d = raw.distance
                nx, ny, nz = (ax - bx) / d, (ay - by) / d, (az - bz) / d
            else:
                nx, ny, nz = (n if n is not None else self._fallback_normal(key)).tolist()
            scale = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz)
            nx, ny, nz = nx * scale, ny * scale, nz * scale
            weights.append((nx, ny, nz, ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx))
            index.append(key[1])
            pairs_self = pairs_self or key[0] == "self"
        W = np.array(weights)
        J = (W @ robot.data.J) * scene.masks.take(index, axis=0)
        normal = W[:, :3]
        if pairs_self:
            for k, key in enumerate(found):
                if key[0] == "self":
                    b = self.robot_geoms[int(key[2])]
                    J[k] -= point_jacobian(robot, b.frame_id, found[key].point_b, normal[k])
        velocity = (J @ robot.v).tolist()
        moving: dict[str, bool] = {}
        rows = []
        two_over_h2 = 2.0 / (h * h)
        for k, (key, raw) in enumerate(found.items()):
            kind, name_a, name_b = labels[raw.pair]
            rate = velocity[k]
            if kind == "obstacle":
                moves = moving.get(name_b)
                if moves is None:
                    moves = moving[name_b] = self.obstacles[name_b].moves
                if moves:
                    vx, vy, vz = self.obstacles[name_b].point_velocity(raw.point_b).tolist()
                    nx, ny, nz = weights[k][:3]
                    rate -= nx * vx + ny * vy + nz * vz
            n_k = self._normals[key] = normal[k]
            d = raw.distance
            drift = two_over_h2 * (ahead[k] - d - rate * h)
            rows.append(
                Proximity(
                    kind,
                    name_a,
                    name_b,
                    d,
                    raw.point_a,
                    raw.point_b,
                    n_k,
                    J[k],
                    drift,
                    rate,
                    d <= 0.0,
                )
            )
        return rows

    # ------------------------------------------------------------------ queries
    def measure(self, robot: Robot) -> dict[tuple[str, str], float]:
        """Distance [m] of every pair within the influence distance at the robot's state, by
        (robot geom, obstacle or robot geom) name: the broad phase alone, without the rows
        (for monitoring; it leaves :attr:`obstacle_proximities` as they were)."""
        self.place(robot)
        self._stamp = None
        out = {}
        for (_, i, other), raw in self._broad_phase().items():
            b = other if isinstance(other, str) else self.robot_geoms[other].name
            out[(self.robot_geoms[i].name, b)] = raw.distance
        return out

    def distance(self, a: str, b: str) -> tuple[float, Array, Array]:
        """Signed distance [m] and witness points (world) between robot geom ``a`` and an
        obstacle or robot geom ``b``, at the last placement (:meth:`place` or :meth:`update`),
        whatever the influence distance and the pair filters."""
        i = self._geom_index.get(a)
        if i is None:
            raise GeomNotFound(a, self.geom_names, where="collision world")
        if b in self.obstacles:
            key: _Key = ("obstacle", i, b)
        elif b in self._geom_index:
            key = ("self", i, self._geom_index[b])
        else:
            raise ObstacleNotFound(b, [*self.obstacles, *self.geom_names], where="collision world")
        scene = self._scene
        if scene is None:
            raise ConfigurationError(
                "collision world: no placement yet; call place(robot) or update(robot) first"
            )
        if scene.layout != self._layout:  # obstacles added or removed since the placement
            assert self._robot is not None
            self.place(self._robot)
            scene = self._scene
            assert scene is not None
        raw = self._pair(key, scene.pairs.get(key, -1), scene.data)
        return raw.distance, raw.point_a, raw.point_b

    def min_obstacle_distance(self, robot: Robot) -> float:
        """Smallest robot-obstacle distance within the influence distance [m] (inf if none)."""
        self.update(robot)
        return min((p.distance for p in self.obstacle_proximities), default=math.inf)

    def min_self_distance(self, robot: Robot) -> float:
        """Smallest self-collision distance within the influence distance [m] (inf if none)."""
        self.update(robot)
        return min((p.distance for p in self.self_proximities), default=math.inf)

    def __repr__(self) -> str:
        return (
            f"CollisionModel({len(self.robot_geoms)} robot geoms, {len(self.self_pairs)} "
            f"self pairs, obstacles={list(self.obstacles)}, "
            f"influence_distance={self.influence_distance})"
        )


# ---------------------------------------------------------------------------------- helpers
def point_jacobian(robot: Robot, frame_id: int, point: Array, n: Array) -> Array:
    """nᵀ J_p: the row along n of the world-aligned Jacobian of the point at ``point`` (world)
    fixed to frame ``frame_id``: J_p = J_lin − [r]× J_ang, r from the frame origin to it."""
    r = point - robot.data.oMf[frame_id].translation
    return np.concatenate((n, _cross(r, n))) @ robot.jacobian(frame_id)


def point_acceleration(robot: Robot, frame_id: int, point: Array) -> Array:
    """J̇_p q̇: classical acceleration at q̈ = 0 of the point at ``point`` fixed to frame
    ``frame_id`` [m/s²]: a_o + α × r + ω × (ω × r), with a_o, α the frame's classical drift."""
    r = point - robot.data.oMf[frame_id].translation
    acc = robot.drift(frame_id)
    w = robot.frame_velocity(frame_id)[3:]
    return acc[:3] + _cross(acc[3:], r) + _cross(w, _cross(w, r))


def _twist(value: npt.ArrayLike | None, what: str) -> Array:
    if value is None:
        return np.zeros(6)
    array = np.asarray(value, dtype=np.float64).ravel()
    if array.shape == (3,):
        array = np.concatenate([array, np.zeros(3)])
    if array.shape != (6,) or not np.all(np.isfinite(array)):
        raise ShapeError(f"{what}: expected 3 or 6 finite numbers, got {value!r}")
    return array


def _self_pairs(
    m: mujoco.MjModel, geoms: Sequence[RobotGeom], allowed: Iterable[tuple[str, str]]
) -> list[tuple[int, int]]:
    """Robot geom pairs MuJoCo would collide, minus the allowed ones (indices into geoms)."""
    names = {g.name for g in geoms} | {g.body for g in geoms}
    pairs_allowed: list[tuple[str, str]] = []
    for pair in allowed:
        if isinstance(pair, str) or len(pair) != 2 or not set(pair) <= names:
            raise ConfigurationError(
                f"allowed pair {pair!r}: expected two geom or body names among {sorted(names)}"
            )
        pairs_allowed.append((str(pair[0]), str(pair[1])))
    signatures = [(int(s) >> 16, int(s) & 0xFFFF) for s in np.asarray(m.exclude_signature).ravel()]
    excluded = {(min(a, b), max(a, b)) for a, b in signatures}
    body_id = {m.body(i).name: i for i in range(m.nbody)}

    def parent_weld(weld: int) -> int:
        return int(m.body_weldid[m.body_parentid[weld]]) if weld else -1

    pairs = []
    for i, gi in enumerate(geoms):
        for j in range(i + 1, len(geoms)):
            gj = geoms[j]
            if not (gi.contype & gj.conaffinity or gj.contype & gi.conaffinity):
                continue
            if (
                gi.weld == gj.weld
                or parent_weld(gi.weld) == gj.weld
                or parent_weld(gj.weld) == gi.weld
            ):
                continue  # one rigid group, or parent and child: MuJoCo's filter
            bi, bj = body_id[gi.body], body_id[gj.body]
            if (min(bi, bj), max(bi, bj)) in excluded:
                continue
            keys_i, keys_j = {gi.name, gi.body}, {gj.name, gj.body}
            if any(
                (x in keys_i and y in keys_j) or (y in keys_i and x in keys_j)
                for x, y in pairs_allowed
            ):
                continue
            pairs.append((i, j))
    return pairs


__all__ = [
    "GJK_TOLERANCE",
    "PLANE_EXTENT",
    "TOUCH_DISTANCE",
    "Box",
    "Capsule",
    "CollisionModel",
    "Cylinder",
    "Ellipsoid",
    "GeomNotFound",
    "Obstacle",
    "ObstacleNotFound",
    "Proximity",
    "RobotGeom",
    "Shape",
    "Sphere",
    "as_pose",
    "collision_geometry",
    "point_acceleration",
    "point_jacobian",
    "shape_of_geom",
]
