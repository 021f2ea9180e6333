"""Obstacle avoidance: keep every robot geom at least a safety distance from every obstacle."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.constraints.constraint import (
    Array,
    Constraint,
    Inequalities,
    Lock,
    Locks,
    Potentials,
)
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.task import Gains, TaskTerms

if TYPE_CHECKING:
    from wbcf import collision
    from wbcf.collision import CollisionModel, Proximity, Shape
else:  # imported on first use: wbcf list reads the declaration here, measures nothing
    collision = LazyModule("wbcf.collision", globals())

#: Default stiffness of the distance damper [1/s²]: ω = √k_p = 10 rad/s (see DistanceConstraint).
DEFAULT_KP = 100.0
#: Sample points on each cap rim of a cylinder robot geom (see DistanceConstraint, patch rows).
RIM_POINTS = 4


def _cross(a: Array, b: Array) -> Array:
    """a × b of two 3-vectors (np.cross costs ~10 µs on 3-vectors, this ~1 µs)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _cross_rows(r: Array, b: Array) -> Array:
    """r_k × b for every row r_k of r (m × 3)."""
    x, y, z = r[:, 0], r[:, 1], r[:, 2]
    return np.stack([y * b[2] - z * b[1], z * b[0] - x * b[2], x * b[1] - y * b[0]], axis=1)


def patch_points(shape: Shape) -> Array | None:
    """The body-fixed sample points of a flat robot geom, in its own frame [m], or None.

    A cylinder: :data:`RIM_POINTS` points evenly spaced on each cap's rim; a box: its eight
    corners. Other shapes (spheres, capsules, ellipsoids, meshes) have no flat feature.
    """
    if isinstance(shape, collision.Cylinder):
        angles = 2.0 * np.pi * np.arange(RIM_POINTS) / RIM_POINTS
        ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(RIM_POINTS)], axis=1)
        ring *= shape.radius
        cap = np.array([0.0, 0.0, shape.half_length])
        return np.concatenate([ring - cap, ring + cap])
    if isinstance(shape, collision.Box):
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return signs * np.asarray(shape.half_extents, dtype=float)
    return None


class DistanceConstraint(Constraint):
    """Keep distances d of a :class:`~wbcf.collision.CollisionModel` above a target distance.

    The common machinery of :class:`ObstacleAvoidance` and
    :class:`~wbcf.constraints.SelfCollisionAvoidance`. Every pair closer than the influence
    distance gives one row along its normal n (8.18-8.23 with :math:`R S_n R^T` reduced to its
    one nonzero row): :math:`J_d = n^T J_p`, :math:`\\dot d = J_d \\dot q`,
    :math:`\\ddot d = J_d \\ddot q + \\text{drift}` (the world's look-ahead drift), and the damper
    reference

    .. math::

        \\ddot d^* = -k_v\\left(\\dot d - \\nu\\,\\frac{k_p}{k_v}(d_t - d)\\right),
        \\qquad d_t = d_{safe} + \\text{buffer}

    (the PD law with velocity saturation of 8.16-8.17 on the potential
    :math:`\\lVert d - d_t \\rVert^2` of 8.18; ν saturates the approach or push-out speed at
    ``max_speed``).

    Stacked QP: the velocity damper :math:`\\ddot d \\ge \\ddot d^*` for every pair within the
    influence distance, as rows ``lower ≤ C q̈`` with C = J_d, lower = d̈* − drift, upper = +inf.
    Without saturation, a pair obeying it follows at worst the critically damped
    :math:`\\ddot e = -k_v \\dot e - k_p e` (e = d − d_t, k_v = 2√k_p = 2ω), whose solution
    :math:`e(t) = (e_0 + (\\dot e_0 + \\omega e_0) t)\\, e^{-\\omega t}` never crosses zero when
    :math:`\\dot e_0 \\ge -\\omega e_0`: a pair entering the influence zone
    (e_0 = d_i − d_t) at an approach speed up to ω (d_i − d_t) never gets closer than d_t.
    Defaults: k_p = 100 /s², k_v = 20 /s (ω = 10 rad/s: 1.3 m/s for d_i − d_t = 0.13 m; the
    discretization at a 2 ms period, ω Δt = 0.02, is covered by the 2 mm buffer).

    Null-space solver: the same rows, as a lock at the top of the constraint's level, each
    row taken when its reference pushes away (d̈* > 0: the pair approaches faster than the
    damper allows) or the pair is inside d_t. The rows are unilateral with sign −1 (the limit
    lies toward decreasing d, the null-space solver's convention, as for a joint's lower limit)
    and released by the damper's rule (``Lock.release = "reference"``): the solver
    keeps a row only while the command without locks falls short of its reference,
    J q̈ + drift < d̈*, so a row acts as the QP's inequality d̈ ≥ d̈* and never pulls a geom
    toward an obstacle. A pair that becomes active outside d_t then follows the critically
    damped law above from :math:`\\dot e = -\\tfrac{\\omega}{2} e`; inside d_t its row stays a
    candidate whatever the sign of d̈*, so the rest of the stack cannot push it in while it
    moves out.

    Flat robot geoms (cylinders, boxes): contact-patch rows. One witness point per pair cannot
    hold a flat cap lying nearly parallel to a face (the TX90's flange disk on a box face):
    the cap turns about that point, its far rim comes down, and within a tick the closest
    point jumps across the cap. The pair's measured look-ahead drift is then the kink of d,
    not an acceleration of the witness point, and the single row asked for ~100 m/s²
    (torques saturated, the disk through to contact, −1.4 mm). So for the lock each such pair
    also gets a row for every body-fixed sample point of the geom (:func:`patch_points`: four
    points on each cap's rim, a box's corners) against the pair's separating plane, and each
    of its rows, the witness point's included, uses its own point's drift
    (:meth:`_patch_rows`). A cylinder's rows (rim points and witness point) follow the
    cylinder as a set, not its body (:meth:`_rim_rows`): with body-fixed rim points the lock
    met a row by spinning the flange about its own axis (joint 6 at 49 rad/s in a
    position-only reach past a box edge), which moves no part of the disk. The stacked QP
    keeps one row per pair: as an inequality with the look-ahead drift it holds d ≥ d_safe in
    the cases tried (patch rows would cost it ~30 % of its tick there).

    Args:
        world: the collision world (shared by the constraints that read it).
        distance: target distance d_safe [m] (may be negative to tolerate a penetration).
        influence_distance: pairs closer than this get a row [m]; the world's broad phase is
            widened to it.
        kp: damper stiffness [1/s²]; kv: damper damping [1/s] (default 2√kp).
        max_speed: saturation of the allowed approach and push-out speed [m/s], or None.
        buffer: the rows aim this far above ``distance`` [m], for the difference between the
            controller's one-tick model and the plant, and for the null-space lock's rows
            switching on and off at the limit (measured: up to 1.5 mm below d_t, a flat
            flange sliding on a box face).
        lock_cosine: null-space lock only: a row whose direction (in the inertia metric,
            J M⁻¹ Jᵀ) is closer than this cosine to a more urgent row's is merged into it, since
            two nearly parallel rows with different references ask for large accelerations.
        potential_gain, potential_alpha, potential_damping: potential-field form only
            (``PotentialFieldSolver``, 7.7-7.9): the repelling force along the normal,
            F = K (e^{α (D − d)} − 1) − B ḋ ≥ 0 for d below the influence distance D, with
            K [N], α [1/m] (default 3 / (D − d_t)) and B [N·s/m].
        name: the constraint's name.
    """

    #: Ranges of the target distance and the influence distance [m] (those of task-graph files,
    #: except that a negative distance, tolerating a penetration, is allowed).
    DISTANCE = checks.Range(None, 1.0, "m")
    INFLUENCE = checks.Range(1e-3, 2.0, "m")
    #: The target distance's name in messages (the subclass's parameter).
    distance_name = "distance"

    def __init__(
        self,
        world: CollisionModel,
        *,
        distance: float,
        influence_distance: float,
        kp: float = DEFAULT_KP,
        kv: float | None = None,
        max_speed: float | None = None,
        buffer: float = 2e-3,
        lock_cosine: float = 0.999,
        potential_gain: float = 20.0,
        potential_alpha: float | None = None,
        potential_damping: float = 40.0,
        name: str | None = None,
    ) -> None:
        super().__init__(name=name)
        name = self.name
        self.world = checks.instance(
            f"{name}: world", world, collision.CollisionModel, "a wbcf.collision.CollisionModel"
        )
        self.distance = checks.number(f"{name}: {self.distance_name}", distance, self.DISTANCE)
        self.buffer = checks.non_negative(f"{name}: buffer", buffer, "m")
        self.influence_distance = checks.number(
            f"{name}: influence_distance", influence_distance, self.INFLUENCE
        )
        if not self.influence_distance > self.distance + self.buffer:
            raise ConfigurationError(
                f"{name}: influence_distance ({influence_distance} m) must exceed the safety "
                f"distance + buffer ({self.distance + self.buffer} m)"
            )
        self.gains = Gains.checked(name + ":", kp, kv, max_speed, names=("kp", "kv", "max_speed"))
        self.lock_cosine = checks.number(f"{name}: lock_cosine", lock_cosine, checks.FRACTION)
        self.potential_gain = checks.non_negative(f"{name}: potential_gain", potential_gain, "N")
        self.potential_damping = checks.non_negative(
            f"{name}: potential_damping", potential_damping, "N·s/m"
        )
        alpha = checks.optional_number(
            f"{name}: potential_alpha", potential_alpha, checks.POSITIVE.with_unit("1/m")
        )
        self.potential_alpha = (
            3.0 / (self.influence_distance - self.target_distance) if alpha is None else alpha
        )
        self._patches: dict[str, Array | None] = {}
        world.require_influence(self.influence_distance)

    @property
    def target_distance(self) -> float:
        """d_t = safety distance + buffer [m], the distance the rows hold."""
        return self.distance + self.buffer

    def proximities(
        self, robot: Robot, dt: float | None = None, patches: bool = False
    ) -> list[Proximity]:
        """This constraint's pairs within its influence distance, at the robot's state.

        Args:
            robot: the robot, updated for this tick.
            dt: control period [s], the look-ahead of the drift (default: the world's).
            patches: also the contact-patch rows of flat robot geoms against obstacles
                (:meth:`_patch_rows`; the null-space lock's rows), each pair's own row first.
        """
        self.world.update(robot, horizon=dt)
        rows = [p for p in self._candidates() if p.distance < self.influence_distance]
        if not patches or not any(
            p.kind == "obstacle" and self._patch(p.a) is not None for p in rows
        ):
            return rows
        out: list[Proximity] = []
        for p in rows:
            out.extend(self._patch_rows(robot, p) if p.kind == "obstacle" else (p,))
        return out

    def _patch(self, geom: str) -> Array | None:
        """The sample points of a robot geom (its frame), None when it has no flat feature."""
        if geom not in self._patches:
            self._patches[geom] = patch_points(self.world.geom(geom).shape)
        return self._patches[geom]

    def _patch_rows(self, robot: Robot, p: Proximity) -> list[Proximity]:
        """A robot-obstacle row, and for a flat robot geom the rows of its contact patch.

        The patch: the geom's body-fixed sample points x_k (:func:`patch_points`) against the
        separating plane of the pair (through the obstacle's witness point p_b, normal n):
        s_k = nᵀ(x_k − p_b) ≤ dist(x_k, obstacle) for a convex obstacle, so holding s_k ≥ d_t
        holds the points. Each row is its point's own: J = nᵀ J_p(x_k), ṡ, and the drift
        nᵀ(J̇_p q̇) − nᵀ a_o(x_k) with the plane fixed to the obstacle (the terms of an
        obstacle's rotation acting on the relative velocity are left out). The pair's own row
        gets the same point drift in place of the measured look-ahead, which at a switch of
        the closest feature (the witness jumping across a cap) is the kink of the pair's
        distance, not an acceleration of its witness point (see :class:`DistanceConstraint`).
        A cylinder's points move with it as a set, without its spin about its own axis
        (:meth:`_rim_rows`).
        """
        local = self._patch(p.a)
        if local is None:
            return [p]
        g = self.world.geom(p.a)
        obstacle = self.world.obstacles[p.b]
        n = p.normal
        R, t = g.pose.rotation, g.pose.translation
        points = local @ R.T + t
        s = (points - p.point_b) @ n
        near = s < self.influence_distance
        points = np.vstack([p.point_a, points[near]])  # the witness point first
        s = np.concatenate([[p.distance], s[near]])
        fid = g.frame_id
        r = points - robot.data.oMf[fid].translation
        J6 = robot.jacobian(fid)
        acc = robot.drift(fid)
        w = J6[3:] @ robot.v
        if isinstance(self.world.geom(p.a).shape, collision.Cylinder):
            rc = t - robot.data.oMf[fid].translation
            J, drift = self._rim_rows(rc, R[:, 2], points - t, n, J6, acc, w)
        else:
            J = (n @ J6[:3])[None, :] + _cross_rows(r, n) @ J6[3:]  # nᵀ J_lin + (r × n)ᵀ J_ang
            # nᵀ(a + α × r + ω × (ω × r)) of every point, nᵀ(α × r) = (r × n)ᵀ α
            drift = float(n @ acc[:3]) + _cross_rows(r, n) @ acc[3:] + float(n @ w) * (r @ w)
            drift -= float(w @ w) * (r @ n)
        velocity = J @ robot.v
        if obstacle.moves:  # minus the obstacle-fixed point's velocity and acceleration
            ro = points - obstacle.pose.translation
            vo, wo = obstacle.velocity[:3], obstacle.velocity[3:]
            ao, alpha = obstacle.acceleration[:3], obstacle.acceleration[3:]
            velocity -= float(n @ vo) + _cross_rows(ro, n) @ wo
            drift -= float(n @ ao) + _cross_rows(ro, n) @ alpha + float(n @ wo) * (ro @ wo)
            drift += float(wo @ wo) * (ro @ n)
        # the lock takes a row inside d_t or pushing (d̈* > 0, which needs ṡ < 0 outside d_t)
        lockable = np.flatnonzero((s < self.target_distance) | (velocity < 0.0))
        rows = [
            collision.Proximity(
                kind=p.kind,
                a=p.a,
                b=p.b,
                distance=p.distance,
                point_a=p.point_a,
                point_b=p.point_b,
                normal=n,
                J=J[0],
                drift=float(drift[0]),
                velocity=p.velocity,
                penetrating=p.penetrating,
            )
        ]
        for k in lockable[lockable > 0]:
            rows.append(
                collision.Proximity(
                    kind=p.kind,
                    a=p.a,
                    b=p.b,
                    distance=float(s[k]),
                    point_a=points[k],
                    point_b=p.point_b,
                    normal=n,
                    J=J[k],
                    drift=float(drift[k]),
                    velocity=float(velocity[k]),
                    penetrating=bool(s[k] <= 0.0),
                )
            )
        return rows

    @staticmethod
    def _rim_rows(
        rc: Array,
        axis: Array,
        rho: Array,
        n: Array,
        J6: Array,
        acc: Array,
        w: Array,
    ) -> tuple[Array, Array]:
        """Rows and drifts of points on a cylinder (centre c = o + rc, axis a, points c + ρ_k)
        that move with the cylinder as a set, not with its body: a spin about its own axis
        maps the cylinder onto itself and changes no distance, so the points turn with
        ω' = ω − (ωᵀa) a about the centre (ω̇' = P α − (ωᵀa)(ω × a), P = I − a aᵀ).

        Body-fixed rim points would let the lock meet a row by spinning the cylinder about
        its axis (the cheapest direction in the inertia metric when it is the last joint's
        flange), which moves the sample along the rim and does not move the rim.
        """
        P = np.eye(3) - np.outer(axis, axis)
        J_ang = J6[3:]
        centre = (n @ J6[:3]) + _cross(rc, n) @ J_ang  # nᵀ J of the centre
        J = centre[None, :] + _cross_rows(rho, n) @ (P @ J_ang)
        alpha = acc[3:]
        spin = float(w @ axis)
        wp = w - spin * axis
        dwp = P @ alpha - spin * _cross(w, axis)
        a_c = float(n @ acc[:3]) + float(_cross(rc, n) @ alpha)
        a_c += float(n @ w) * float(rc @ w) - float(w @ w) * float(rc @ n)
        drift = a_c + _cross_rows(rho, n) @ dwp + float(n @ wp) * (rho @ wp)
        drift -= float(wp @ wp) * (rho @ n)
        return J, drift

    def _candidates(self) -> Iterable[Proximity]:
        return self.world.obstacle_proximities

    def references(self, rows: Sequence[Proximity]) -> Array:
        """d̈* of each row [m/s²]."""
        # pd_reference of each 1-row error, for all rows at once (the same arithmetic per row)
        kd = float(self.gains.kd)  # type: ignore[arg-type]
        error = self.target_distance - np.array([p.distance for p in rows])
        v_des = (self.gains.kp / kd) * error
        v_max = self.gains.v_max
        if v_max is not None:
            speed = np.abs(v_des)
            fast = speed > v_max
            if fast.any():
                v_des[fast] = v_des[fast] * (v_max / speed[fast])
        return -kd * (np.array([p.velocity for p in rows]) - v_des)  # type: ignore[no-any-return]

    def inequalities(self, robot: Robot, dt: float) -> Inequalities:
        """The damper rows d̈ ≥ d̈*, one per pair (see the class docstring)."""
        rows = self.proximities(robot, dt)
        if not rows:
            return Inequalities(name=self.name)
        C = np.array([p.J for p in rows])
        lower = self.references(rows) - np.array([p.drift for p in rows])
        return Inequalities(name=self.name, C=C, lower=lower, upper=np.full(len(rows), np.inf))

    def locks(self, robot: Robot, dt: float) -> Locks:
        """The null-space lock, contact-patch rows included (see the class docstring)."""
        rows = self.proximities(robot, dt, patches=True)
        if not rows:
            return Locks(name=self.name)
        lock = self._lock(robot, rows, self.references(rows))
        return Locks(name=self.name, locks=() if lock is None else (Lock(lock, "reference"),))

    def potentials(self, robot: Robot, dt: float) -> Potentials:
        """(7.7-7.9): F = K (e^{α (D − d)} − 1) − B ḋ ≥ 0 along each pair's normal."""
        rows = self.proximities(robot, dt)
        if not rows:
            return Potentials(name=self.name)
        d = np.array([p.distance for p in rows])
        d_dot = np.array([p.velocity for p in rows])
        push = self.potential_gain * np.expm1(self.potential_alpha * (self.influence_distance - d))
        F = np.maximum(push - self.potential_damping * d_dot, 0.0)
        return Potentials(name=self.name, J=np.array([p.J for p in rows]), force=F)

    def _lock(self, robot: Robot, rows: Sequence[Proximity], acc: Array) -> TaskTerms | None:
        """The null-space lock: the rows that push (d̈* > 0) or lie inside d_t, most urgent
        first (the solver then releases those the rest of the stack meets anyway).

        The lock's rows are equalities, the damper's are inequalities: so each row asks for
        the larger of what it needs and what the least command of the more urgent rows gives
        it anyway (in the inertia metric, y = Lᵀq̈), and nearly parallel rows do not pull
        against each other. A row parallel to one taken (cos > ``lock_cosine``) is merged into
        it, which then asks for the larger of the two requirements, scaled to its own row.
        """
        target = self.target_distance
        push = [
            int(k)
            for k in np.argsort(-acc, kind="stable")
            if acc[k] > 0.0 or rows[k].distance < target
        ]
        if not push:
            return None
        J = np.array([rows[k].J for k in push])
        drift = np.array([rows[k].drift for k in push])
        need = acc[push] - drift  # what J q̈ must reach
        W = J @ robot.whitening  # J L⁻ᵀ: rows in the M⁻¹ metric
        norms = np.sqrt(np.einsum("ij,ij->i", W, W))
        taken: list[int] = []
        for i in range(len(push)):
            if norms[i] <= 1e-12:
                continue  # the joints cannot move this point along its normal
            duplicate = False
            for j in taken:
                cosine = float(W[i] @ W[j]) / (norms[i] * norms[j])
                if cosine > self.lock_cosine:
                    need[j] = max(need[j], need[i] * norms[j] / norms[i])
                    duplicate = True
                    break
            if duplicate:
                continue
            if taken:  # what the more urgent rows' least command gives this row already
                y = np.linalg.lstsq(W[taken], need[taken], rcond=None)[0]
                need[i] = max(need[i], float(W[i] @ y))
            taken.append(i)
        if not taken:
            return None
        chosen = [rows[push[i]] for i in taken]
        return TaskTerms(
            name=self.name,
            J=J[taken],
            drift=drift[taken],
            acc_ref=need[taken] + drift[taken],
            error=np.array([self.target_distance - p.distance for p in chosen]),
            velocity=np.array([p.velocity for p in chosen]),
            weight=np.ones(len(taken)),
            unilateral=np.full(len(taken), -1.0),
        )

    def describe(self) -> str:
        return (
            f"{type(self).__name__}({self.name!r}, d≥{self.distance:g} m, "
            f"influence {self.influence_distance:g} m)"
        )


class ObstacleAvoidance(DistanceConstraint):
    """Keep every moving robot geom at least ``safety_distance`` from every obstacle.

    A repulsion row along the distance normal for each robot-obstacle pair closer than the
    influence distance (8.18-8.21); see :class:`DistanceConstraint` for the damper, its gains
    and what each solver reads. Obstacles moved with
    :meth:`~wbcf.collision.CollisionModel.set_obstacle_pose` enter ḋ and d̈ through the
    velocity and acceleration given there.

    Args:
        world: the collision world.
        safety_distance: d_safe [m].
        influence_distance: [m].
        obstacles: names of the obstacles to avoid (default: every obstacle of the world).
        kp, kv, max_speed, buffer, lock_cosine, potential_gain, potential_alpha,
        potential_damping, name: see :class:`DistanceConstraint`.
    """

    distance_name = "safety_distance"
    default_name = "obstacle_avoidance"

    def __init__(
        self,
        world: CollisionModel,
        safety_distance: float = 0.02,
        influence_distance: float = 0.15,
        *,
        obstacles: Sequence[str] | None = None,
        kp: float = DEFAULT_KP,
        kv: float | None = None,
        max_speed: float | None = None,
        buffer: float = 2e-3,
        lock_cosine: float = 0.999,
        potential_gain: float = 20.0,
        potential_alpha: float | None = None,
        potential_damping: float = 40.0,
        name: str | None = None,
    ) -> None:
        super().__init__(
            world,
            distance=safety_distance,
            influence_distance=influence_distance,
            kp=kp,
            kv=kv,
            max_speed=max_speed,
            buffer=buffer,
            lock_cosine=lock_cosine,
            potential_gain=potential_gain,
            potential_alpha=potential_alpha,
            potential_damping=potential_damping,
            name=name,
        )
        if obstacles is not None:
            obstacles = checks.names(f"{self.name}: obstacles (None for all)", obstacles)
            for obstacle in obstacles:
                world.obstacle(obstacle)  # raises ObstacleNotFound listing them
        self.obstacles = None if obstacles is None else frozenset(obstacles)

    @property
    def safety_distance(self) -> float:
        return self.distance

    def _candidates(self) -> Iterable[Proximity]:
        if self.obstacles is None:
            return self.world.obstacle_proximities
        return (p for p in self.world.obstacle_proximities if p.b in self.obstacles)


def _scene_world(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    return {"world": ctx.world(obstacles=True)}


declare(
    "constraint",
    "obstacle_avoidance",
    ObstacleAvoidance,
    "keep the robot and tool this far from the scene's geoms (coal distances)",
    # a file's safety distance is ≥ 0: the Python API also takes a tolerated penetration
    Param("safety_distance", dimension="length", default=0.02, low=0.0, high=1.0),
    Param(
        "influence_distance",
        dimension="length",
        default=0.15,
        bounds=ObstacleAvoidance.INFLUENCE,
    ),
    Param(
        "obstacles",
        "names",
        default=None,
        doc="the scene's geoms to avoid (default: all of them)",
    ),
    context=_scene_world,
)

__all__ = ["DEFAULT_KP", "DistanceConstraint", "ObstacleAvoidance"]
