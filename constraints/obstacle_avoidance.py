"""Obstacle avoidance: keep every robot geom at least a safety distance from every obstacle."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from wbcf.collision import CollisionModel, Proximity
from wbcf.constraints.constraint import Array, Constraint, ConstraintTerms, Form
from wbcf.errors import ConfigurationError
from wbcf.robot import Robot
from wbcf.tasks.task import Gains, TaskTerms, pd_reference

#: Default stiffness of the distance damper [1/s²]: ω = √k_p = 10 rad/s (see DistanceConstraint).
DEFAULT_KP = 100.0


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

    Null-space solver: the same rows, as a lock at the top of the constraint's level, but only
    the rows whose reference pushes away (d̈* > 0: the pair approaches faster than the damper
    allows, or is inside d_t), so the lock never pulls a geom toward an obstacle. A pair that
    becomes active there then follows the critically damped law above from
    :math:`\\dot e = -\\tfrac{\\omega}{2} e`, along which d̈* stays > 0: the row stays on while
    the rest of the stack pushes in. The rows are unilateral with sign −1: the limit lies
    toward decreasing d (the null-space solver's convention, as for a joint's lower limit), so
    it releases a row when the command without locks moves the pair apart anyway.

    Limits. One row per pair sees one witness point: a flat feature lying nearly parallel to a
    face (the TX90's flange disk sliding flat along a box face, or onto its base's top) can turn
    about that point and bring its far rim down within a tick. The look-ahead drift of the
    world anticipates it, and the stacked QP, whose rows are inequalities, holds d ≥ d_safe in
    the cases tried; the null-space lock, whose rows are equalities, can then saturate the
    torques and let such a pair through to contact. Capsules and spheres against any shape
    behave.

    Args:
        world: the collision world (shared by the constraints that read it).
        distance: target distance d_safe [m] (may be negative to tolerate a penetration).
        influence_distance: pairs closer than this get a row [m]; the world's broad phase is
            widened to it.
        kp: damper stiffness [1/s²]; kv: damper damping [1/s] (default 2√kp).
        max_speed: saturation of the allowed approach and push-out speed [m/s], or None.
        buffer: the rows aim this far above ``distance`` [m], for the difference between the
            controller's one-tick model and the plant, and for the null-space lock's rows
            switching on and off at the limit (measured: up to 0.3 mm below d_t).
        lock_cosine: null-space lock only: a row whose direction (in the inertia metric,
            J M⁻¹ Jᵀ) is closer than this cosine to a more urgent row's is merged into it, since
            two nearly parallel rows with different references ask for large accelerations.
        potential_gain, potential_alpha, potential_damping: potential-field form only
            (``PotentialFieldSolver``, 7.7-7.9): the repelling force along the normal,
            F = K (e^{α (D − d)} − 1) − B ḋ ≥ 0 for d below the influence distance D, with
            K [N], α [1/m] (default 3 / (D − d_t)) and B [N·s/m].
        name: the constraint's name.
    """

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
        name: str,
    ) -> None:
        super().__init__(name=name)
        if not isinstance(world, CollisionModel):
            raise ConfigurationError(
                f"{name}: expected a wbcf.collision.CollisionModel, got {type(world).__name__}"
            )
        if not math.isfinite(distance):
            raise ConfigurationError(f"{name}: the safety distance must be finite [m]")
        if not buffer >= 0:
            raise ConfigurationError(f"{name}: buffer must be ≥ 0 [m], got {buffer}")
        if not influence_distance > distance + buffer:
            raise ConfigurationError(
                f"{name}: influence_distance ({influence_distance} m) must exceed the safety "
                f"distance + buffer ({distance + buffer} m)"
            )
        self.world = world
        self.distance = float(distance)
        self.buffer = float(buffer)
        self.influence_distance = float(influence_distance)
        self.gains = Gains(kp, kv, max_speed)
        if not 0 < lock_cosine <= 1:
            raise ConfigurationError(f"{name}: lock_cosine must be in (0, 1], got {lock_cosine}")
        self.lock_cosine = float(lock_cosine)
        if not (potential_gain >= 0 and potential_damping >= 0):
            raise ConfigurationError(f"{name}: potential gain and damping must be ≥ 0")
        self.potential_gain = float(potential_gain)
        self.potential_alpha = (
            3.0 / (self.influence_distance - self.target_distance)
            if potential_alpha is None
            else float(potential_alpha)
        )
        self.potential_damping = float(potential_damping)
        world.require_influence(self.influence_distance)

    @property
    def target_distance(self) -> float:
        """d_t = safety distance + buffer [m], the distance the rows hold."""
        return self.distance + self.buffer

    def proximities(self, robot: Robot, dt: float | None = None) -> list[Proximity]:
        """This constraint's pairs within its influence distance, at the robot's state.

        Args:
            robot: the robot, updated for this tick.
            dt: control period [s], the look-ahead of the drift (default: the world's).
        """
        self.world.update(robot, horizon=dt)
        return [p for p in self._candidates() if p.distance < self.influence_distance]

    def _candidates(self) -> Iterable[Proximity]:
        return self.world.obstacle_proximities

    def references(self, rows: Sequence[Proximity]) -> Array:
        """d̈* of each row [m/s²]."""
        target = self.target_distance
        return np.array(
            [
                pd_reference(np.array([target - p.distance]), np.array([p.velocity]), self.gains)[0]
                for p in rows
            ]
        )

    def compute(self, robot: Robot, dt: float, form: Form = "inequalities") -> ConstraintTerms:
        rows = self.proximities(robot, dt)
        if not rows:
            return ConstraintTerms(name=self.name)
        if form == "potentials":  # (7.7-7.9): F = K (e^{α (D − d)} − 1) − B ḋ along n, ≥ 0
            d = np.array([p.distance for p in rows])
            d_dot = np.array([p.velocity for p in rows])
            push = self.potential_gain * np.expm1(
                self.potential_alpha * (self.influence_distance - d)
            )
            F = np.maximum(push - self.potential_damping * d_dot, 0.0)
            return ConstraintTerms(
                name=self.name, potential_J=np.array([p.J for p in rows]), potential_force=F
            )
        acc = self.references(rows)
        if form == "locks":
            return ConstraintTerms(name=self.name, locks=self._lock(robot, rows, acc))
        C = np.array([p.J for p in rows])
        lower = acc - np.array([p.drift for p in rows])
        return ConstraintTerms(name=self.name, C=C, lower=lower, upper=np.full(len(rows), np.inf))

    def _lock(self, robot: Robot, rows: Sequence[Proximity], acc: Array) -> TaskTerms | None:
        """The null-space lock: the rows that push (d̈* > 0), most urgent first.

        The lock's rows are equalities, the damper's are inequalities: so each row asks for
        the larger of what it needs and what the least command of the more urgent rows gives
        it anyway (in the inertia metric, y = Lᵀq̈), and nearly parallel rows do not pull
        against each other. A row parallel to one taken (cos > ``lock_cosine``) is merged into
        it, which then asks for the larger of the two requirements, scaled to its own row.
        """
        push = [int(k) for k in np.argsort(-acc, kind="stable") if acc[k] > 0.0]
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
            name=name or "obstacle_avoidance",
        )
        if obstacles is not None:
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


__all__ = ["DEFAULT_KP", "DistanceConstraint", "ObstacleAvoidance"]
