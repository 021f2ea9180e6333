"""Joint position and velocity limits."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from wbcf import checks, linalg
from wbcf.bounded import nearest_within_torques
from wbcf.constraints.constraint import (
    Array,
    Constraint,
    Inequalities,
    Lock,
    Locks,
    Potentials,
    Release,
    lock_law,
    lock_zone,
)
from wbcf.constraints.torque_limits import TorqueLimits
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.task import Gains, TaskTerms

# the compiled per-tick bounds and test (wbcf/_limits.pyx, which ``pip install`` builds; it
# imports nothing beyond numpy), or None in a source tree not built: their numpy forms run,
# the specification
_limits = linalg.compiled("_limits")

Mask = npt.NDArray[np.bool_]

#: Width of the activation zone (the range task-graph files declare).
MARGIN = checks.Range(0.0, 1.0, "rad")
#: Share of the torque left after gravity that a joint's braking may count on (the rest is for
#: the coupling between joints and the other tasks).
BRAKE_SHARE = 0.5
#: Braking acceleration counted on where gravity takes all the torque [rad/s²].
A_FLOOR = 0.05
#: The share of a widened bound's hardest stop given up [1], leaving the QP room.
STOP_BACKOFF = 1e-3
#: Share of the damped speed v_a = velocity_activation · v_max from which a joint's speed row
#: is handed to the null-space solver (which keeps it only when the rest of the stack would
#: accelerate the joint faster than the row allows).
SPEED_WATCH = 0.5
#: Default width of the hysteresis band past a zone's boundary, as a share of the margin [1].
HYSTERESIS = 0.2
#: A joint that moved over one tick by more than twice what its speeds allow, plus this
#: [rad], jumped (a reset, a replayed state): the hysteresis forgets what it held.
JUMP = 1e-4
#: The attributes of the kernel's pack rows (``wbcf._limits.PACK_ROWS``) not named as they are.
_PACKED = {
    "tau_limit": "_tau_limit",
    "q_max_in": "_q_max_in",
    "q_min_in": "_q_min_in",
    "mid": "_mid",
    "watch": "_watch",
}


class JointLimits(Constraint):
    """Keep every joint inside its position and velocity limits.

    Null-space solver (8.11-8.15): a joint that enters its activation zone (within ``margin``
    of a limit) is locked by an attractor at the top level, a 1-D task with Jacobian row
    :math:`e_i^T` pulling it back to the zone's boundary with a PD law with velocity
    saturation; a joint coming too fast to stop at ``a_max`` before the zone is locked before
    it, braking (:func:`~wbcf.constraints.constraint.lock_law`). These rows are unilateral
    (release "motion"): the solver releases a row when the rest of the stack would move the
    joint away from its limit anyway.

    Hysteresis: a joint that was inside its zone stays locked until it is ``hysteresis``
    past the zone's boundary (y ≥ margin + hysteresis, y the distance to the limit), unless
    it leaves faster than the attractor moves a joint (min(k_p/k_d · margin, lock_speed):
    then something else moves it away, and the band lets it go). In that
    band its lock is the attractor to the boundary from outside (``lock_law``'s ``hold``): it
    slows the joint leaving the zone and pulls it back to the boundary, the brake kept while
    it approaches. The band's rows whose ÿ* < 0 are inequalities, ÿ ≥ ÿ* (a lock named
    ``<name>:hold``, release "reference"): they never drive a joint toward its limit faster
    than the rest of the stack would. Inside the zone, and before it (braking), the lock is
    the same as without hysteresis. (Without it, a joint held in its zone while a task
    pressed it toward its limit left the zone at the speed the lock gave it, ÿ* being ≥ 0;
    the task slammed it back in with its torque at the bound, and the lock caught it again:
    a ~200 N·m kick every 0.2 s on tests/fault_scenarios.py's ``past_limit``.) What is held
    carries from one tick to the next only: a tick missed (a new phase, a new run) or a jump
    in the state (:data:`JUMP`) starts it afresh (:meth:`_held`).

    Speed: a joint (outside those zones) faster than ``SPEED_WATCH`` of v_a =
    ``velocity_activation`` · v_max gets a speed row (a lock named ``<name>:speed``), the
    inequality s q̈ ≤ (v_a − |q̇|)/Δt below v_a (the next tick cannot pass v_a, as the stacked
    QP's speed bound) and s q̈ ≤ −k_d (|q̇| − v_a) above it (braking back), s = sign q̇;
    release "reference": the solver keeps the row only while the command would accelerate
    the joint past it. (The row used to come on at v_a, as an equality: a joint accelerated
    hard by the tasks passed v_max within 1-2 ticks before it did.)

    Stacked QP: bounds on q̈ that the next control step cannot violate:

    .. math::

        \\frac{-v_{max} - \\dot q}{\\Delta t} \\le \\ddot q
            \\le \\frac{v_{max} - \\dot q}{\\Delta t},
        \\qquad
        q + \\dot q \\Delta t + \\tfrac12 \\ddot q \\Delta t^2 \\in [q_{min}, q_{max}],

    .. math::

        q + 2 \\dot q \\Delta t + 2 \\ddot q \\Delta t^2 \\in [q_{min} + b, q_{max} - b],
        \\qquad
        |\\dot q + \\ddot q \\Delta t| \\le \\sqrt{2 a_{max} d}

    (b = ``buffer``; d: distance to the buffered limit left after the step). The position
    bound holds the limit itself after one step, and the buffered limit after two steps of
    the same q̈. The one-step bound alone is deadbeat in position: where a task presses a
    joint onto its limit, it reverses the joint's speed every tick (the closed loop's
    eigenvalue is −1), and the joint rang there with its torques swinging between their
    bounds (tests/fault_scenarios.py's ``past_limit``, 6 seeds: 6,931 reversals of more than
    50 N·m); over two steps the active bound's eigenvalues are a complex pair of modulus 1/2,
    and the joint settles (6 reversals). The position and braking bounds are clamped into
    the velocity bounds, so the box is never empty, even when a start is on or past a limit.

    Braking (viability, as joint limits written as acceleration bounds must be: a joint at
    speed q̇ needs q̇²/(2a) to stop). The braking acceleration a of both forms is what the
    torques can give at the current state, toward each limit, :meth:`braking`:
    κ (τ_lim ± h_i) / M_ii capped at ``a_max``, with τ_lim the robot's torque limits, or
    those of a TorqueLimits in the same stack (:meth:`bind_stack`). A joint is therefore
    stopped in time whenever its torques can stop it; where they cannot (gravity or an
    external push stronger than the torque limits), the QP's bounds would be infeasible
    together with the torque limits, and they are widened to the hardest stop the torque
    limits allow (:meth:`_reachable`): the QP brakes as hard as it can instead of failing.

    Args:
        q_min, q_max: position limits [rad] (default: the robot's).
        v_max: velocity limits [rad/s] (default: the robot's).
        margin: width of the activation zone [rad] (default: min(0.1, 10 % of the range)).
        a_max: largest braking acceleration counted on [rad/s²] (default per joint:
            0.3 τ_max / M_ii at the neutral configuration); the torques at the current state
            may allow less (:meth:`braking`).
        kp, kd: gains of the lock attractor [1/s², 1/s]; lock_speed: its speed saturation [rad/s].
        velocity_activation: fraction of v_max the null-space solver's speed rows hold a
            joint to (v_a, see above).
        buffer: the two-step position bound keeps this far inside the position limits [rad]:
            the room a joint pressed onto a limit settles in, for the difference between the
            controller's model and the plant's integrator.
        hysteresis: width of the band past the zone's boundary in which a locked joint stays
            locked [rad] (default: ``HYSTERESIS`` of the margin, at most half the room left
            between the zone and mid-range); 0: none.
    """

    default_name = "joint_limits"

    def __init__(
        self,
        *,
        q_min: npt.ArrayLike | None = None,
        q_max: npt.ArrayLike | None = None,
        v_max: npt.ArrayLike | None = None,
        margin: float | npt.ArrayLike | None = None,
        a_max: float | npt.ArrayLike | None = None,
        kp: float = 400.0,
        kd: float | None = None,
        lock_speed: float | None = 1.0,
        velocity_activation: float = 0.9,
        buffer: float = 1e-3,
        hysteresis: float | npt.ArrayLike | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__(name=name)
        given = {
            "q_min": (q_min, checks.ANY.with_unit("rad")),
            "q_max": (q_max, checks.ANY.with_unit("rad")),
            "v_max": (v_max, checks.POSITIVE.with_unit("rad/s")),
            "margin": (margin, MARGIN),
            "a_max": (a_max, checks.POSITIVE.with_unit("rad/s²")),
            "hysteresis": (hysteresis, checks.NON_NEGATIVE.with_unit("rad")),
        }
        self._given = {
            key: None
            if value is None
            else checks.vector(
                f"{self.name}: {key}",
                value,
                bounds=bounds,
                allow_inf=key not in ("margin", "hysteresis"),
                scalar=True,
            )
            for key, (value, bounds) in given.items()
        }
        self.gains = Gains.checked(
            self.name + ":",
            kp,
            kd,
            lock_speed,
            names=("kp", "kd", "lock_speed"),
            speed=checks.POSITIVE.with_unit("rad/s"),
        )
        self.velocity_activation = checks.number(
            f"{self.name}: velocity_activation", velocity_activation, checks.FRACTION
        )
        self.buffer = checks.non_negative(f"{self.name}: buffer", buffer, "rad")
        self._bound = False
        self._robot: Robot | None = None
        self._no_locks: Locks | None = None

    def _vector(self, key: str, default: Array, n: int) -> Array:
        value = self._given[key]
        if value is None:
            return default
        return checks.broadcast(f"{self.name}: {key}", value, n)

    def bind(self, robot: Robot) -> None:
        n, limits = robot.nv, robot.limits
        self.q_min = self._vector("q_min", limits.q_min, n)
        self.q_max = self._vector("q_max", limits.q_max, n)
        self.v_max = self._vector("v_max", limits.v_max, n)
        bad = [robot.joint_names[i] for i in np.flatnonzero(self.q_min >= self.q_max)]
        if bad:
            raise ConfigurationError(
                f"{self.name}: q_min must be below q_max for every joint; not for {bad}"
            )
        span = np.where(np.isfinite(self.q_max - self.q_min), self.q_max - self.q_min, np.inf)
        self.margin = self._vector("margin", np.minimum(0.1, 0.1 * span), n)
        bad = [robot.joint_names[i] for i in np.flatnonzero(2 * self.margin >= span)]
        if bad:
            raise ConfigurationError(
                f"{self.name}: margin must be below half the range of every joint; not for {bad}"
            )
        room = span / 2 - self.margin  # from the zone's boundary to mid-range
        self.hysteresis = self._vector(
            "hysteresis", np.minimum(HYSTERESIS * self.margin, room / 2), n
        )
        bad = [robot.joint_names[i] for i in np.flatnonzero(self.hysteresis >= room)]
        if bad:
            raise ConfigurationError(
                f"{self.name}: margin + hysteresis must be below half the range of every "
                f"joint; not for {bad}"
            )
        tau_max = np.where(np.isfinite(limits.tau_max), limits.tau_max, 1e3)
        M0 = np.diag(robot.M) if robot.tick else np.ones(n)
        self.a_max = self._vector("a_max", 0.3 * tau_max / np.maximum(M0, 1e-6), n)
        if np.any(self.a_max <= 0):
            raise ConfigurationError(f"{self.name}: a_max must be > 0 (the robot's τ_max?)")
        self._robot = robot
        self._tau_limit = tau_max.copy()
        self._torque_linked = False
        self._q_max_in = self.q_max - self.buffer
        self._q_min_in = self.q_min + self.buffer
        self._mid = np.where(
            np.isfinite(self.q_max + self.q_min), (self.q_max + self.q_min) / 2, 0.0
        )
        self._zone_hi = self.q_max - self.margin
        self._zone_lo = self.q_min + self.margin
        self._fast = self.velocity_activation * self.v_max
        self._watch = SPEED_WATCH * self._fast
        self._eye = np.eye(n)
        self._ones = np.ones(n)
        self._release = self.margin + self.hysteresis
        # the fastest the attractor moves a joint out of its zone [rad/s]
        kd = float(self.gains.kd)  # type: ignore[arg-type]
        self._leave = (self.gains.kp / kd) * self.margin
        if self.gains.v_max is not None:
            self._leave = np.minimum(self._leave, self.gains.v_max)
        self._forget()
        self._repack()
        self._bound = True

    def _repack(self) -> None:
        """The constant vectors the compiled kernel reads, as one array (rows
        ``_limits.PACK_ROWS``), or None where it is not built (the numpy forms run)."""
        self._pack: Array | None = None
        if _limits is not None:
            self._pack = np.ascontiguousarray(
                [getattr(self, _PACKED.get(row, row)) for row in _limits.PACK_ROWS],
                dtype=np.float64,
            )

    def _forget(self) -> None:
        """No joint held (see :meth:`_held`)."""
        #: the last tick evaluated: (robot.tick, q, v, joints held, at their upper limit)
        self._last: tuple[int, Array, Array, Mask, Mask] | None = None
        #: the tick whose carried-over holds ``_carried`` are (a second evaluation in a tick)
        self._carried_tick: int | None = None
        self._carried: Mask | None = None

    @property
    def held(self) -> Mask:
        """Which joints the position lock held at the last tick evaluated (the hysteresis'
        state, read only)."""
        n = self._eye.shape[0]
        return np.zeros(n, dtype=bool) if self._last is None else self._last[3].copy()

    def _held(self, q: Array, v: Array, dt: float) -> Mask | None:
        """The joints whose lock carries over from the tick before (None: none): held then,
        at the same limit, still short of the band's end y < margin + hysteresis, and moving
        away from the limit no faster than the attractor moves a joint out of its zone,
        min(k_p/k_d · margin, lock_speed) (a joint leaving faster is moved away by the rest
        of the stack, or by the world: the band is not for it). Only from
        the robot's previous tick (``robot.tick`` one less), and only without a jump: no
        joint moved by more than 2 Δt max(|q̇|, |q̇_prev|) + :data:`JUMP`. A second
        evaluation in the same tick gets the same answer."""
        robot = self._robot
        tick = robot.tick if robot is not None else None
        if tick is None:
            self._last = None
            return None
        if tick == self._carried_tick:
            return self._carried
        carried = None
        last = self._last
        if last is not None and last[0] == tick - 1:
            _, q0, v0, held, upper0 = last
            step = 2.0 * dt * np.maximum(np.abs(v), np.abs(v0)) + JUMP
            if np.count_nonzero(np.abs(q - q0) > step) == 0:
                y = np.where(upper0, self.q_max - q, q - self.q_min)
                away = np.where(upper0, -v, v)  # ẏ
                upper = q - self._mid > 0
                carried = held & (upper == upper0) & (y < self._release) & (away <= self._leave)
                if not carried.any():
                    carried = None
        self._carried_tick, self._carried = tick, carried
        return carried

    def bind_stack(self, constraints: Sequence[Constraint]) -> None:
        """Brake within the torques of the stack's TorqueLimits, and keep the QP bounds
        reachable with them (see the class docstring)."""
        for c in constraints:
            if isinstance(c, TorqueLimits) and c.tau_max is not None:
                self._tau_limit = np.minimum(self._tau_limit, c.tau_max)
                self._torque_linked = True
        self._repack()

    def braking(self) -> tuple[Array, Array]:
        """Deceleration available toward the upper and the lower limit [rad/s²] at the
        robot's current state: :math:`\\kappa (\tau_{lim} \\pm h_i) / M_{ii}` (κ =
        ``BRAKE_SHARE``, the rest of the torque left to the coupling and the other tasks),
        at most ``a_max`` and at least ``A_FLOOR`` (gravity stronger than the torque)."""
        robot = self._robot
        if robot is None or not robot.tick:
            return self.a_max, self.a_max
        m = np.maximum(robot.M.diagonal(), 1e-9)
        # braking q̇ > 0 needs τ < 0
        return self._deceleration(self._tau_limit + robot.h, m), self._deceleration(
            self._tau_limit - robot.h, m
        )

    def _deceleration(self, torque: Array, m: Array) -> Array:
        """κ torque / m within [``A_FLOOR``, ``a_max``]: the deceleration a joint's torque
        left after gravity gives (:meth:`braking`, :meth:`_braking_toward`)."""
        # np.minimum(np.maximum(...)): np.clip's dispatch costs ~5 µs a call here
        return np.minimum(np.maximum(BRAKE_SHARE * torque / m, A_FLOOR), self.a_max)

    def _any_near_or_fast(self, q: Array, v: Array) -> bool:
        """Whether :meth:`_locks` has a row: a joint in (or braking toward) the zone of its
        nearer limit (:func:`lock_zone` at :meth:`braking`), or faster than its speed watch.

        The compiled kernel's loop (``wbcf._limits.near_or_fast``, ~1.5 µs) where it is built,
        else :meth:`_any_near_or_fast_numpy`."""
        pack = self._pack
        if pack is not None and _limits is not None:  # (None: unpickled where not built)
            robot = self._robot
            try:
                if robot is not None and robot.tick:
                    return _limits.near_or_fast(pack, q, v, robot.M, robot.h)
                return _limits.near_or_fast(pack, q, v, None, None)
            except (TypeError, ValueError):  # not float64 vectors of n entries
                pass
        return self._any_near_or_fast_numpy(q, v)

    def _any_near_or_fast_numpy(self, q: Array, v: Array) -> bool:
        """:meth:`_any_near_or_fast` without the kernel (its specification).

        The same test joint by joint in Python floats (the same IEEE operations in the same
        order as the arrays', so the same answer): a few numbers per joint cost less than
        the ~20 NumPy calls of the arrays' form, in the common case where nothing is near.
        """
        robot = self._robot
        h: list[float] | None = None  # None: braking() counts on a_max (no state yet)
        m: list[float] = []
        if robot is not None and robot.tick:
            h, m = robot.h.tolist(), robot.M.diagonal().tolist()
        a_max = self.a_max.tolist()
        tau = self._tau_limit.tolist()
        for i, (qi, vi, mid, q_hi, q_lo, margin, watch) in enumerate(
            zip(
                q.tolist(),
                v.tolist(),
                self._mid.tolist(),
                self.q_max.tolist(),
                self.q_min.tolist(),
                self.margin.tolist(),
                self._watch.tolist(),
                strict=True,
            )
        ):
            if abs(vi) > watch:
                return True
            upper = qi - mid > 0
            y, yd = (q_hi - qi, -1.0 * vi) if upper else (qi - q_lo, 1.0 * vi)
            if y < margin:
                return True
            if yd < 0.0:  # approaching: braking at a_brake must stop it before the zone
                if h is None:
                    a_brake = a_max[i]
                else:  # _braking_toward's numbers
                    torque = tau[i] + (h[i] if upper else -h[i])
                    a_brake = min(max(BRAKE_SHARE * torque / max(m[i], 1e-9), A_FLOOR), a_max[i])
                if y - yd * yd / (2.0 * a_brake) < margin:
                    return True
        return False

    def _braking_toward(self, upper: Mask) -> Array:
        """:meth:`braking` toward each joint's nearer limit (``upper``: the upper one), the
        same numbers to the bit (τ_lim − h_i is τ_lim + (−h_i) in floating point) for half
        the operations: ``np.where(upper, *self.braking())``."""
        robot = self._robot
        if robot is None or not robot.tick:
            return self.a_max
        m = np.maximum(robot.M.diagonal(), 1e-9)
        h = robot.h
        return self._deceleration(self._tau_limit + np.where(upper, h, -h), m)

    def _reachable(self, lower: Array, upper: Array) -> Array | None:
        """A q̈ the torque limits allow that keeps the bounds as far as they can be kept, or
        None when the bounds' point nearest to q̈ = 0 is allowed already (then the bounds are
        feasible together with the torque limits).

        That point is q̈* = clip(0, lower, upper). When τ* = M q̈* + h is outside ±τ_lim, the
        q̈ returned is the one nearest to the bounds that the torques can give, and among
        those the nearest to q̈ = 0 in the inertia metric (the least excess of each joint
        weighted by its effective mass, an exact penalty, in a small QP over τ and slacks on
        the bounds: :func:`~wbcf.bounded.nearest_within_torques`), always feasible
        (τ = 0 gives q̈ = −M⁻¹h). (It was a QP of its own over q̈ with an unweighted excess;
        measured on the fault campaign's weak torques, 6 seeds, the stacked QP passed its
        speed limits by 2.19× at most instead of 4.20×, its position limits by 72 mrad
        instead of 74.) The joints that must brake brake with all
        the torque the coupled arm has for them, and no joint is driven toward a limit to
        free torque for another (clipping τ* joint by joint and mapping back through M⁻¹
        could, a stop accelerating the joint past its limit). It runs only in the ticks
        where the bounds cannot be kept.
        """
        robot = self._robot
        assert robot is not None
        target = np.minimum(np.maximum(0.0, lower), upper)
        tau = robot.M @ target + robot.h
        limit = self._tau_limit
        if (np.abs(tau) <= limit).all():
            return None
        tau, _ = nearest_within_torques(
            robot, self._eye, lower, upper, self._ones, robot.h, (-limit, limit)
        )
        return robot.M_inv.dot(tau - robot.h)  # type: ignore[no-any-return]

    # ------------------------------------------------------------------ QP bounds
    def acceleration_bounds(self, q: Array, v: Array, dt: float) -> tuple[Array, Array]:
        """Bounds on q̈ over one control period dt [s] (see the class docstring), with the
        braking acceleration of the robot's current state (:meth:`braking`)."""
        lower, upper, _ = self._acceleration_bounds(q, v, dt)
        return lower, upper

    def _acceleration_bounds(
        self, q: Array, v: Array, dt: float
    ) -> tuple[Array, Array, Mask | None]:
        """:meth:`acceleration_bounds`, and which joints' bounds were widened (None: none).

        The compiled kernel's loop (``wbcf._limits.bounds``, ~3 µs) where it is built, else
        :meth:`_acceleration_bounds_numpy`: the same numbers to the bit."""
        pack = self._pack
        if pack is not None and _limits is not None:  # (None: unpickled where not built)
            robot = self._robot
            try:
                if robot is not None and robot.tick:
                    lower, upper, excludes = _limits.bounds(pack, q, v, dt, robot.M, robot.h)
                else:
                    lower, upper, excludes = _limits.bounds(pack, q, v, dt, None, None)
            except (TypeError, ValueError):  # not float64 vectors of n entries
                pass
            else:
                if self._torque_linked and excludes:
                    return self._within_torques(lower, upper)
                return lower, upper, None
        return self._acceleration_bounds_numpy(q, v, dt)

    def _acceleration_bounds_numpy(
        self, q: Array, v: Array, dt: float
    ) -> tuple[Array, Array, Mask | None]:
        """:meth:`_acceleration_bounds` without the kernel (its specification)."""
        inv_dt = 1.0 / dt
        a_hi, a_lo = self.braking()
        lo_v = (-self.v_max - v) * inv_dt
        hi_v = (self.v_max - v) * inv_dt
        q_next = q + v * dt
        room_hi = self._q_max_in - q_next  # distance left to each limit after the step
        room_lo = q_next - self._q_min_in
        # the limit itself after one step (hard), the buffered one after two (settling: see
        # the class docstring)
        k1, k2 = 2.0 * inv_dt * inv_dt, 0.5 * inv_dt * inv_dt
        ahead = q + 2.0 * dt * v
        hi_p = np.minimum(k1 * (self.q_max - q_next), k2 * (self._q_max_in - ahead))
        lo_p = np.maximum(k1 * (self.q_min - q_next), k2 * (self._q_min_in - ahead))
        hi_b = (np.sqrt(2.0 * a_hi * np.maximum(room_hi, 0.0)) - v) * inv_dt
        lo_b = (-np.sqrt(2.0 * a_lo * np.maximum(room_lo, 0.0)) - v) * inv_dt
        upper = np.minimum(np.maximum(np.minimum(hi_p, hi_b), lo_v), hi_v)
        lower = np.minimum(np.maximum(np.maximum(lo_p, lo_b), lo_v), hi_v)
        lower = np.minimum(lower, upper)
        if self._torque_linked and np.count_nonzero((lower > 0) | (upper < 0)):
            return self._within_torques(lower, upper)
        return lower, upper, None

    def _within_torques(self, lower: Array, upper: Array) -> tuple[Array, Array, Mask | None]:
        """The bounds, widened where the torques cannot meet them, and which were (None:
        none): the rare path of :meth:`_acceleration_bounds`, when a joint's bounds exclude
        q̈ = 0 (lower > 0 or upper < 0)."""
        # bounds the torques cannot meet would make the whole QP infeasible (and its
        # fallback a mere damped hold): widen them to the hardest stop the torques allow
        stop = self._reachable(lower, upper)
        if stop is None:
            return lower, upper, None
        # beyond a bound by more than the QP's tolerance (1e-9 on its rows)
        tol = 1e-7 * (1.0 + np.abs(stop))
        below, above = stop < lower - tol, stop > upper + tol
        # a hair short of the hardest stop: on it the QP's feasible set would be a single
        # vertex of the torque box (proxqp ran out of iterations on it)
        back = STOP_BACKOFF * (1.0 + np.abs(stop))
        lower = np.where(below, stop - back, lower)
        upper = np.where(above, stop + back, upper)
        return lower, upper, below | above

    # ------------------------------------------------------------------ null-space locks
    def _locks(self, q: Array, v: Array, dt: float) -> tuple[Lock, ...]:
        """The position lock ("motion" release, and "reference" for its rows that only slow
        a joint: see the class docstring) and the speed rows ("reference")."""
        carried = self._held(q, v, dt)
        if carried is None and not self._any_near_or_fast(q, v):
            self._last = None
            return ()  # the common case: every joint far from its limits, and slow enough
        # y ≥ 0: distance to the nearer limit; side: +1 at the lower limit, −1 at the upper
        upper = q - self._mid > 0
        side = np.where(upper, -1.0, 1.0)
        y = np.where(upper, self.q_max - q, q - self.q_min)
        yd = side * v
        a_brake = self._braking_toward(upper)
        near = lock_zone(y, np.minimum(yd, 0.0), self.margin, a_brake)
        speed = np.abs(v)
        fast = speed > self._watch
        locks: list[Lock] = []
        # held: inside the zone, or held before and still in the band past its boundary
        # (there, the attractor of lock_law's ``hold``; inside, the plain lock)
        inside = y < self.margin
        hold = None if carried is None else carried & ~inside
        held = inside if hold is None else inside | hold
        if hold is not None:
            near |= hold
        tick = self._robot.tick if self._robot is not None else None
        self._last = (
            None if tick is None or not held.any() else (tick, q.copy(), v.copy(), held, upper)
        )
        if near.any():  # in (or braking toward) the zone of a limit (8.11-8.15)
            near, ref, error = lock_law(y, yd, self.margin, a_brake, self.gains, dt, hold)
            slows = ref < 0.0  # held rows that only slow the joint: inequalities
            groups: tuple[tuple[Mask, str, Release], ...] = (
                (near & ~slows, self.name, "motion"),
                (near & slows, self.name + ":hold", "reference"),
            )
            for keep, name, release in groups:
                rows = np.flatnonzero(keep)
                if not rows.size:
                    continue
                locks.append(
                    Lock(
                        TaskTerms(
                            name=name,
                            J=self._eye[rows],
                            drift=np.zeros(rows.size),
                            acc_ref=side[rows] * ref[rows],
                            error=side[rows] * error[rows],
                            velocity=v[rows].copy(),
                            weight=np.ones(rows.size),
                            unilateral=-side[rows],
                        ),
                        release,
                    )
                )
        fast &= ~near
        if fast.any():  # the speed limit, as an inequality on s q̈ (class docstring)
            rows = np.flatnonzero(fast)
            sign = np.sign(v[rows])
            kd = float(self.gains.kd)  # type: ignore[arg-type]
            gap = self._fast[rows] - speed[rows]  # > 0 below v_a
            room = np.where(gap > 0, gap / dt, kd * gap)
            locks.append(
                Lock(
                    TaskTerms(
                        name=self.name + ":speed",
                        J=self._eye[rows],
                        drift=np.zeros(rows.size),
                        acc_ref=sign * room,
                        error=np.zeros(rows.size),
                        velocity=v[rows].copy(),
                        weight=np.ones(rows.size),
                        unilateral=sign,
                    ),
                    "reference",
                )
            )
        return tuple(locks)

    def _potential(self, q: Array, v: Array, tau_max: Array) -> tuple[Array, Array]:
        """Repelling joint torques inside the activation zone (7.3-7.5).

        F_i = −s K_i (e^{α δ_i} − 1) − B_i q̇_i for a joint δ_i inside the zone of its limit
        (s = +1 at the upper limit), with K_i = 0.1 τ_max,i [N·m], α = 3 / margin_i [1/rad]
        and B_i = 0.05 τ_max,i [N·m·s/rad]; 0 elsewhere.
        """
        depth_hi = q - self._zone_hi
        depth_lo = self._zone_lo - q
        finite = np.where(np.isfinite(tau_max), tau_max, 100.0)
        alpha = 3.0 / np.maximum(self.margin, 1e-6)
        push = np.where(depth_hi > 0, -np.expm1(alpha * np.maximum(depth_hi, 0.0)), 0.0)
        push += np.where(depth_lo > 0, np.expm1(alpha * np.maximum(depth_lo, 0.0)), 0.0)
        active = (depth_hi > 0) | (depth_lo > 0)
        F = np.where(active, 0.1 * finite * push - 0.05 * finite * v, 0.0)
        return self._eye, F

    def inequalities(self, robot: Robot, dt: float) -> Inequalities:
        """The QP's bounds on q̈ (:meth:`acceleration_bounds`); ``unmet`` names the joints
        whose bounds were widened to what the torques allow."""
        if not self._bound:
            self.bind(robot)
        lower, upper, widened = self._acceleration_bounds(robot.q, robot.v, dt)
        unmet = ""
        if widened is not None and widened.any():
            joints = [robot.joint_names[i] for i in np.flatnonzero(widened)]
            unmet = f"{', '.join(joints)} cannot be kept within their limits by the torques"
        return Inequalities(name=self.name, acc_lower=lower, acc_upper=upper, unmet=unmet)

    def locks(self, robot: Robot, dt: float) -> Locks:
        """The null-space locks of the joints near a limit or too fast (class docstring)."""
        if not self._bound:
            self.bind(robot)
        locks = self._locks(robot.q, robot.v, dt)
        if locks:
            return Locks(name=self.name, locks=locks)
        # the common case, nothing locked: one (frozen) container, ~1 µs a tick less
        empty = self._no_locks
        if empty is None or empty.name != self.name:
            empty = self._no_locks = Locks(name=self.name)
        return empty

    def potentials(self, robot: Robot, dt: float) -> Potentials:
        """Repelling joint torques inside the activation zone (:meth:`_potential`)."""
        if not self._bound:
            self.bind(robot)
        J, F = self._potential(robot.q, robot.v, robot.limits.tau_max)
        return Potentials(name=self.name, J=J, force=F)


declare(
    "constraint",
    "joint_limits",
    JointLimits,
    "joint position and velocity limits",
    Param("margin", dimension="angle", default=None, bounds=MARGIN, doc="activation zone"),
)

__all__ = ["JointLimits"]
