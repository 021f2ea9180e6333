"""Singularity avoidance (§7.1.2): keep singular joints away from their singular positions, and
the manipulability above a minimum.

The TX90's elbow is singular at q3 = 0 (§3.4.3, §7.1.2), its spherical wrist at q5 = 0, where
z3 ∥ z5 (§3.4.2). Both are joint positions, so the constraint treats them as joint limits
that the joint may approach from either side: a band ``|q_i − q_s| < threshold`` the joint
must not enter, on whichever side of it the joint is. For a robot whose singularities are not
known as joint positions, the manipulability :math:`w = \\sqrt{\\det(J J^T)}` (Yoshikawa) of a
frame's world-aligned Jacobian can be kept above a minimum in the same way, as a 1-D limit on
the scalar w(q) with row ∇wᵀ.

Choice: a **lock**, like :class:`~wbcf.constraints.JointLimits`, and not a gradient term. A
gradient-ascent term on w (a posture-level objective) only biases the redundancy and cannot
give the guarantee "never below the threshold", which is what a safety level promises; the
lock holds at the threshold in the null-space solver and is an inequality that the next
control step cannot violate in the stacked QP.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from wbcf import checks
from wbcf._lazy import LazyModule
from wbcf.constraints.constraint import (
    Array,
    Constraint,
    Inequalities,
    Lock,
    Locks,
    Potentials,
    lock_law,
)
from wbcf.errors import ConfigurationError, ParameterTypeError
from wbcf.graph.schema import Param, declare
from wbcf.robot import Robot
from wbcf.tasks.task import Gains, TaskTerms

if TYPE_CHECKING:
    import pinocchio as pin
else:  # imported on first use: wbcf list reads the declaration here, computes nothing
    pin = LazyModule("pinocchio", globals(), "pin")


#: Joint positions [rad] at which the robots that wbcf ships are singular, by description name.
#: Half-width of the band around a singular joint position (the range task-graph files
#: declare).
THRESHOLD = checks.Range(1e-3, 1.5, "rad")

KNOWN_SINGULARITIES: dict[str, dict[str, float]] = {
    "tx90": {"joint3": 0.0, "joint5": 0.0},  # elbow stretched (§3.4.3), wrist z3 ∥ z5 (§3.4.2)
}


def _cross(a: Array, b: Array) -> Array:
    """a × b over the last axis, broadcasting (np.cross is slow on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def manipulability_gradient(J: Array, p: Array) -> tuple[float, Array]:
    """Manipulability w = √det(J Jᵀ) of a serial chain's frame Jacobian, and its gradient ∇w.

    Args:
        J: the frame's world-aligned Jacobian (6 × n, linear rows first, joints in chain
            order, one degree of freedom each).
        p: the frame's origin in the world frame [m].

    With ξ_i = (v_i, ω_i) the joint twists in world coordinates at the world origin
    (v_i = J_v,i + p × ω_i), ∂ξ_i/∂q_k = [ξ_k, ξ_i] = (ω_k × v_i + v_k × ω_i, ω_k × ω_i) for
    k < i (0 otherwise), ∂p/∂q_k = J_v,k, so that
    ∂J_v,i/∂q_k = ∂v_i/∂q_k − p × ∂ω_i/∂q_k − J_v,k × ω_i, and

    .. math::

        \\frac{\\partial w}{\\partial q_k} = w \\, \\mathrm{tr}\\left(J^+ \\frac{\\partial J}
        {\\partial q_k}\\right), \\qquad J^+ = J^T (J J^T)^{-1}

    Returns (w, ∇w); ∇w is zero where J J^T is singular (w = 0).
    """
    n = J.shape[1]
    JJt = J @ J.T
    det = float(np.linalg.det(JJt))
    if det <= 0.0:
        return 0.0, np.zeros(n)
    w = math.sqrt(det)
    pinv = np.linalg.solve(JJt, J).T  # J⁺ = Jᵀ (J Jᵀ)⁻¹, n × 6
    P, W = J[:3].T, J[3:].T  # columns as rows: (n, 3)
    V = P + _cross(p, W)  # twists at the world origin
    after = np.triu(np.ones((n, n)), 1)[:, :, None]  # [k, i]: joint i after joint k
    dW = after * _cross(W[:, None], W[None, :])  # ∂ω_i/∂q_k at [k, i]
    dV = after * (_cross(W[:, None], V[None, :]) + _cross(V[:, None], W[None, :]))
    dP = dV - _cross(p, dW) - _cross(P[:, None], W[None, :])
    grad = np.einsum("kir,ir->k", dP, pinv[:, :3]) + np.einsum("kir,ir->k", dW, pinv[:, 3:])
    return w, w * grad


def _lower_bound(y: Array, yd: Array, dt: float, a_brake: Array) -> Array:
    """Lower bound on ÿ that keeps y ≥ 0 over the next step and the brake possible after it.

    .. math::

        y + \\dot y \\Delta t + \\tfrac12 \\ddot y \\Delta t^2 \\ge 0, \\qquad
        \\dot y + \\ddot y \\Delta t \\ge -\\sqrt{2 a_{brake} d}

    d: the distance left after the step. Inside already (y < 0), the bound asks for no more
    than ``a_brake`` back out (the start of a run in the band).
    """
    room = y + yd * dt
    lo_p = (-2.0 / (dt * dt)) * room
    lo_b = (-np.sqrt(2.0 * a_brake * np.maximum(room, 0.0)) - yd) / dt
    lower = np.maximum(lo_p, lo_b)
    return np.where(y < 0.0, np.minimum(lower, a_brake), lower)


class SingularityAvoidance(Constraint):
    """Keep joints out of a band around their singular positions, and w above a minimum (§7.1.2).

    Joint guards. A guarded joint i with singular position q_s and ``threshold`` θ must stay
    on its side of the band (q_s − θ, q_s + θ); its side σ = sign(q_i − q_s) is read while the
    joint is outside the band and kept while it is inside (a start in the band is pushed out
    on its side).

    * Null-space solver (as JointLimits, 8.11-8.15): inside the activation zone
      σ(q_i − q_s) < θ + ``margin`` the joint is locked at the top of the constraint's level
      by an attractor to the zone's boundary q_s + σ(θ + margin), a PD law with velocity
      saturation; a joint coming too fast to stop at a_max before the zone is locked before
      it, by the constant deceleration that stops it halfway into the zone (:func:`lock_law`).
      The row is unilateral (−σ), released when the rest of the stack moves the joint away
      from the singularity anyway.
    * Stacked QP: a bound on q̈_i that the next control step cannot violate, with
      y = σ(q_i − q_s) − θ − ``buffer``:

      .. math::

          y + \\dot y \\Delta t + \\tfrac12 \\ddot y \\Delta t^2 \\ge 0, \\qquad
          \\dot y + \\ddot y \\Delta t \\ge -\\sqrt{2 a_{max} d}

      (d: distance left after the step, a_max: braking acceleration), clamped into the
      velocity limit's bound so that it never conflicts with JointLimits.
    * Potential field (7.6, joint space): F_i = σ K (e^{α δ} − 1) − B q̇_i for a depth δ into
      the zone, K = 0.1 τ_max,i [N·m], α = 3 / margin [1/rad], B = 0.05 τ_max,i [N·m·s/rad].

    Manipulability (optional, ``min_manipulability``): w(q) = √det(J Jᵀ) of the world-aligned
    Jacobian of ``manipulability_frame`` is kept ≥ w_min by the same laws on the scalar w with
    the row ∇wᵀ (:func:`manipulability_gradient`) and drift q̇ᵀ∇²w q̇ (by central differences
    of ∇w along q̇): a lock below w_min + ``manipulability_margin``; a row
    ∇wᵀ q̈ ≥ ÿ_min − q̇ᵀ∇²w q̇ with braking acceleration ``manipulability_braking`` (default
    ‖∇w‖ · min a_max / 2); a potential force along ∇w / ‖∇w‖. w mixes m/s and rad/s rows, so
    w_min is robot- and frame-specific: read it off w at a configuration you consider too
    close (w is the product of J's singular values).

    Args:
        joints: ``{joint name: threshold [rad]}``; None guards the robot's known singular
            joints (:data:`KNOWN_SINGULARITIES`: TX90 joint3, joint5) at ``threshold``; an
            empty mapping guards none (manipulability only).
        threshold: the band's half-width for the known joints [rad].
        singular_positions: ``{joint name: q_s [rad]}`` for joints not singular at the known
            position (default: known, else 0).
        min_manipulability: w_min (units of w), or None for no manipulability guard.
        manipulability_frame: frame whose Jacobian defines w (default "flange", else the
            last frame).
        manipulability_margin: width of w's activation zone (default w_min / 2).
        manipulability_braking: braking rate of w for the QP row [w/s²] (default above).
        margin: width of a joint's activation zone beyond its threshold [rad].
        a_max: braking acceleration of the guarded joints [rad/s²] (default per joint:
            0.3 τ_max / M_ii at the configuration the constraint is bound at).
        kp, kd: gains of the lock attractor [1/s², 1/s]; lock_speed: its speed saturation
            [rad/s] (joints only).
        buffer: the QP bounds keep this far outside the thresholds [rad].
        name: name in a stack (default "singularity").
    """

    default_name = "singularity"

    def __init__(
        self,
        joints: Mapping[str, float] | None = None,
        *,
        threshold: float = 0.2,
        singular_positions: Mapping[str, float] | None = None,
        min_manipulability: float | None = None,
        manipulability_frame: str | None = None,
        manipulability_margin: float | None = None,
        manipulability_braking: float | None = None,
        margin: float = 0.1,
        a_max: float | npt.ArrayLike | None = None,
        kp: float = 400.0,
        kd: float | None = None,
        lock_speed: float | None = 1.0,
        buffer: float = 1e-3,
        name: str | None = None,
    ) -> None:
        super().__init__(name=name)
        owner = self.name + ":"
        self.threshold = checks.number(f"{owner} threshold", threshold, THRESHOLD)
        for what, given in (("joints", joints), ("singular_positions", singular_positions)):
            if given is not None and not isinstance(given, Mapping):
                raise ParameterTypeError(
                    f"{owner} {what} must be a mapping {{joint name: angle [rad]}} or None, "
                    f"got {checks.shown(given)}"
                )
        self._given_joints = (
            None
            if joints is None
            else {
                checks.text(f"{owner} joint name", joint): checks.number(
                    f"{owner} threshold of {joint!r}", value, THRESHOLD
                )
                for joint, value in joints.items()
            }
        )
        self._given_positions = {
            checks.text(f"{owner} joint name", joint): checks.number(
                f"{owner} singular position of {joint!r}", value, checks.ANY.with_unit("rad")
            )
            for joint, value in (singular_positions or {}).items()
        }
        self.min_manipulability = checks.optional_number(
            f"{owner} min_manipulability", min_manipulability, checks.POSITIVE
        )
        margin_w = checks.optional_number(
            f"{owner} manipulability_margin", manipulability_margin, checks.POSITIVE
        )
        self.manipulability_braking = checks.optional_number(
            f"{owner} manipulability_braking", manipulability_braking, checks.POSITIVE
        )
        self.manipulability_frame = checks.optional_text(
            f"{owner} manipulability_frame", manipulability_frame
        )
        self.manipulability_margin = (
            None if self.min_manipulability is None else (margin_w or 0.5 * self.min_manipulability)
        )
        self.margin = checks.non_negative(f"{owner} margin", margin, "rad")
        self.buffer = checks.non_negative(f"{owner} buffer", buffer, "rad")
        self._given_a_max = (
            None
            if a_max is None
            else checks.vector(
                f"{owner} a_max",
                a_max,
                bounds=checks.POSITIVE.with_unit("rad/s²"),
                scalar=True,
            )
        )
        speed = checks.POSITIVE.with_unit("rad/s")
        names = ("kp", "kd", "lock_speed")
        self.gains = Gains.checked(owner, kp, kd, lock_speed, names=names, speed=speed)
        self.w_gains = Gains.checked(owner, kp, kd, None, names=names, speed=speed)
        self._bound = False

    # ------------------------------------------------------------------ binding
    def bind(self, robot: Robot) -> None:
        known = KNOWN_SINGULARITIES.get(robot.description.name, {})
        if self._given_joints is None:
            thresholds = dict.fromkeys(known, self.threshold)
        else:
            thresholds = self._given_joints
        if not thresholds and self.min_manipulability is None:
            raise ConfigurationError(
                f"{self.name}: no singular joints known for robot {robot.description.name!r} "
                f"(known: {sorted(KNOWN_SINGULARITIES)}); give joints={{name: threshold}} "
                "and/or min_manipulability"
            )
        names = list(thresholds)
        self.joint_names = names
        self._idx = np.array([robot.joint_index(j) for j in names], dtype=np.intp)
        self._theta = np.array([float(thresholds[j]) for j in names])
        self._q_s = np.array(
            [float(self._given_positions.get(j, known.get(j, 0.0))) for j in names]
        )
        unknown = sorted(set(self._given_positions) - set(names))
        if unknown:
            raise ConfigurationError(
                f"{self.name}: singular_positions for joints not guarded: {unknown}; "
                f"guarded: {names}"
            )
        idx = self._idx
        self._v_max = robot.limits.v_max[idx]
        tau_max = np.where(np.isfinite(robot.limits.tau_max), robot.limits.tau_max, 1e3)
        default_a = 0.3 * tau_max / np.maximum(np.diag(robot.M), 1e-6)
        if self._given_a_max is None:
            a_max = default_a
        else:
            a_max = checks.broadcast(f"{self.name}: a_max", self._given_a_max, robot.nv)
        self._a_all = a_max
        self._a_max = a_max[idx]
        self._tau_max = tau_max[idx]
        self._eye = np.eye(robot.nv)[idx]
        self._side = np.zeros(idx.size)  # 0: not read yet
        self._w_fid: int | None = None
        if self.min_manipulability is not None:
            self._bind_manipulability(robot)
        self._bound = True

    def _bind_manipulability(self, robot: Robot) -> None:
        model = robot.model
        for j in range(2, model.njoints):
            if model.parents[j] != j - 1 or model.joints[j].nv != 1:
                raise ConfigurationError(
                    f"{self.name}: the manipulability guard needs a serial chain of 1-DOF joints"
                )
        frame = self.manipulability_frame
        if frame is None:
            frame = "flange" if model.existFrame("flange") else robot.frame_names[-1]
            self.manipulability_frame = frame
        self._w_fid = robot.frame_id(frame)
        self._w_data = model.createData()

    # ------------------------------------------------------------------ state
    def _sides(self, q: Array) -> tuple[Array, Array]:
        """σ per guarded joint (latched inside the band) and σ(q − q_s)."""
        offset = q[self._idx] - self._q_s
        outside = np.abs(offset) >= self._theta
        fresh = self._side == 0
        self._side = np.where(outside | fresh, np.where(offset >= 0, 1.0, -1.0), self._side)
        return self._side, self._side * offset

    def manipulability(self, robot: Robot) -> tuple[float, Array]:
        """w and ∇w at the robot's state (``manipulability_frame``)."""
        if not self._bound:
            self.bind(robot)
        if self._w_fid is None:
            raise ConfigurationError(f"{self.name}: no manipulability guard (min_manipulability)")
        return manipulability_gradient(robot.jacobian(self._w_fid), robot.position(self._w_fid))

    def _w_drift(self, robot: Robot) -> float:
        """q̇ᵀ ∇²w q̇, by central differences of ∇w along q̇ on the manifold."""
        v = robot.v
        speed = float(np.linalg.norm(v))
        if speed == 0.0:
            return 0.0
        eps = 1e-6 / speed
        model, data, fid = robot.model, self._w_data, self._w_fid
        assert fid is not None
        grads = []
        for sign in (1.0, -1.0):
            q = pin.integrate(model, robot.q, sign * eps * v)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            grads.append(manipulability_gradient(J, data.oMf[fid].translation)[1])
        return float((grads[0] - grads[1]) @ v) / (2.0 * eps)

    # ------------------------------------------------------------------ forms
    def _locks(self, robot: Robot, dt: float) -> TaskTerms | None:
        q, v = robot.q, robot.v
        side, dist = self._sides(q)
        vi = v[self._idx]
        active, ref, error = lock_law(
            dist - self._theta, side * vi, self.margin, self._a_max, self.gains, dt
        )
        rows = np.flatnonzero(active)
        rows_J = [self._eye[k] for k in rows]
        drift = [0.0] * rows.size
        refs = list(side[rows] * ref[rows])
        errors = list(side[rows] * error[rows])
        speeds = list(vi[rows])
        signs = list(-side[rows])
        if self._w_fid is not None:
            assert self.min_manipulability is not None and self.manipulability_margin is not None
            w, grad = self.manipulability(robot)
            wd = float(grad @ v)
            w_active, w_ref, w_error = lock_law(
                np.array([w - self.min_manipulability]),
                np.array([wd]),
                self.manipulability_margin,
                np.array([self._w_braking(grad)]),
                self.w_gains,
                dt,
            )
            if w_active[0] and grad.any():
                rows_J.append(grad)
                drift.append(self._w_drift(robot))
                refs.append(float(w_ref[0]))
                errors.append(float(w_error[0]))
                speeds.append(wd)
                signs.append(-1.0)
        if not rows_J:
            return None
        return TaskTerms(
            name=self.name,
            J=np.array(rows_J),
            drift=np.array(drift),
            acc_ref=np.array(refs, dtype=np.float64),
            error=np.array(errors, dtype=np.float64),
            velocity=np.array(speeds, dtype=np.float64),
            weight=np.ones(len(rows_J)),
            unilateral=np.array(signs, dtype=np.float64),
        )

    def _w_braking(self, grad: Array) -> float:
        """Braking rate of w [w/s²]: given, or ‖∇w‖ · min a_max / 2."""
        if self.manipulability_braking is not None:
            return self.manipulability_braking
        return 0.5 * float(np.linalg.norm(grad)) * float(self._a_all.min())

    def _inequalities(self, robot: Robot, dt: float) -> Inequalities:
        q, v = robot.q, robot.v
        n = robot.nv
        side, dist = self._sides(q)
        vi = v[self._idx]
        yd = side * vi
        lower_y = _lower_bound(dist - self._theta - self.buffer, yd, dt, self._a_max)
        lower_y = np.minimum(lower_y, (self._v_max - yd) / dt)  # within the velocity bound
        acc_lower, acc_upper = np.full(n, -np.inf), np.full(n, np.inf)
        up = side > 0
        acc_lower[self._idx[up]] = lower_y[up]
        acc_upper[self._idx[~up]] = -lower_y[~up]
        C = lower = upper = None
        if self._w_fid is not None:
            assert self.min_manipulability is not None and self.manipulability_margin is not None
            w, grad = self.manipulability(robot)
            wd = float(grad @ v)
            y = w - self.min_manipulability
            braking = self._w_braking(grad)
            near = y < self.manipulability_margin or wd * wd >= braking * max(y, 0.0)
            if near and grad.any() and braking > 0:
                bound = float(
                    _lower_bound(np.array([y]), np.array([wd]), dt, np.array([braking]))[0]
                )
                C = grad[None, :]
                lower = np.array([bound - self._w_drift(robot)])
                upper = np.array([np.inf])
        return Inequalities(
            name=self.name, acc_lower=acc_lower, acc_upper=acc_upper, C=C, lower=lower, upper=upper
        )

    def _potentials(self, robot: Robot) -> Potentials:
        q, v = robot.q, robot.v
        side, dist = self._sides(q)
        depth = self._theta + self.margin - dist
        alpha = 3.0 / max(self.margin, 1e-6)
        inside = depth > 0
        vi = v[self._idx]
        F = np.where(
            inside,
            side * 0.1 * self._tau_max * np.expm1(alpha * np.maximum(depth, 0.0))
            - 0.05 * self._tau_max * vi,
            0.0,
        )
        rows, forces = [self._eye], [F]
        if self._w_fid is not None:
            assert self.min_manipulability is not None and self.manipulability_margin is not None
            w, grad = self.manipulability(robot)
            norm = float(np.linalg.norm(grad))
            w_depth = self.min_manipulability + self.manipulability_margin - w
            if w_depth > 0 and norm > 0:
                direction = grad / norm
                scale = 0.1 * float(np.min(self._tau_max)) if self._idx.size else 10.0
                push = scale * math.expm1(3.0 * w_depth / self.manipulability_margin)
                rows.append(direction[None, :])
                forces.append(np.array([push - scale * 0.5 * float(direction @ v)]))
        return Potentials(name=self.name, J=np.vstack(rows), force=np.concatenate(forces))

    def inequalities(self, robot: Robot, dt: float) -> Inequalities:
        if not self._bound:
            self.bind(robot)
        return self._inequalities(robot, dt)

    def locks(self, robot: Robot, dt: float) -> Locks:
        if not self._bound:
            self.bind(robot)
        lock = self._locks(robot, dt)
        return Locks(name=self.name, locks=() if lock is None else (Lock(lock, "motion"),))

    def potentials(self, robot: Robot, dt: float) -> Potentials:
        if not self._bound:
            self.bind(robot)
        return self._potentials(robot)

    def describe(self) -> str:
        guards = ", ".join(self._given_joints or {}) if self._given_joints is not None else "known"
        w = "" if self.min_manipulability is None else f", w ≥ {self.min_manipulability:g}"
        return f"{type(self).__name__}({self.name!r}, joints={guards}{w})"


declare(
    "constraint",
    "singularity",
    SingularityAvoidance,
    "keep the elbow and wrist out of their singular configurations",
    Param(
        "threshold",
        dimension="angle",
        default=0.2,
        bounds=THRESHOLD,
        doc="band around the elbow and wrist singular joint positions",
    ),
    Param(
        "min_manipulability",
        default=None,
        bounds=checks.POSITIVE,
        doc="a floor on the manipulability (default none)",
    ),
)

__all__ = ["KNOWN_SINGULARITIES", "SingularityAvoidance", "manipulability_gradient"]
