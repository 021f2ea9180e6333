"""The adaptive torque law of 6D visual servoing (5.51-5.53, 5.63-5.64) and its robot regressor.

The rigid-body dynamics are linear in the links' inertial parameters (5.52): with a nominal
joint velocity :math:`\\dot q_r` and acceleration :math:`\\ddot q_r`,

.. math::

    M(q)\\ddot q_r + C(q, \\dot q)\\dot q_r + g(q) = Y(q, \\dot q, \\dot q_r, \\ddot q_r)\\,\\Theta,

:math:`\\Theta` the ten parameters of every link stacked (pinocchio's
``Inertia.toDynamicParameters()``: :math:`m, m c_x, m c_y, m c_z, I_{xx}, I_{xy}, I_{yy},
I_{xz}, I_{yz}, I_{zz}`, inertia about the joint frame's origin). pinocchio's
``computeJointTorqueRegressor(q, v, a)`` gives the regressor of the inverse dynamics
:math:`\\mathrm{rnea}(q, v, a) = M a + C(q, v) v + g`, i.e. with the *same* velocity twice.
The Coriolis term with two velocities follows from it exactly: with Christoffel symbols
:math:`c_{ijk} = c_{ikj}` the map :math:`b(v, w) = C(q, v) w` is bilinear and symmetric, and
:math:`b(u, u) = \\mathrm{rnea}(q, u, 0) - g(q)`, so by polarization

.. math::

    Y(q, \\dot q, \\dot q_r, \\ddot q_r) = Y(q, 0, \\ddot q_r)
        + \\tfrac14\\left[Y(q, \\dot q + \\dot q_r, 0) - Y(q, \\dot q - \\dot q_r, 0)\\right].

That C is the Christoffel one, for which :math:`\\dot M - 2C` is skew-symmetric: the property
the passivity proof (5.67-5.70) rests on.

The law (5.63-5.64), with :math:`\\hat S_q = \\dot q - \\hat{\\dot q}_r`:

.. math::

    \\tau = -K_d \\hat S_q + \\hat Y_r \\hat\\Theta, \\qquad
    \\dot{\\hat\\Theta} = -\\Gamma \\hat Y_r^T \\hat S_q.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError
from wbcf.robot import Robot, as_vector

Array = npt.NDArray[np.float64]

#: Inertial parameters per link (pinocchio's order).
PARAMETERS_PER_LINK = 10


def dynamic_parameters(model: pin.Model) -> Array:
    """:math:`\\Theta`: every link's 10 inertial parameters stacked, joints 1..n, shape (10 n,)."""
    return np.concatenate(
        [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    )


def scale_link_parameters(theta: npt.ArrayLike, scale: float | npt.ArrayLike) -> Array:
    """Inertial parameters with each link's mass scaled, its CoM and radii of gyration kept.

    All ten parameters of link i are multiplied by ``scale[i]``: the link is as if made of a
    denser (or lighter) material, a physically consistent model error.

    Args:
        theta: stacked parameters, shape (10 n,).
        scale: one factor, or one per link (n,).
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim != 1 or theta.size % PARAMETERS_PER_LINK:
        raise ShapeError(f"parameters: expected shape (10 n,), got {theta.shape}")
    n = theta.size // PARAMETERS_PER_LINK
    factors = np.broadcast_to(np.asarray(scale, dtype=np.float64), (n,))
    return (theta.reshape(n, PARAMETERS_PER_LINK) * factors[:, None]).ravel()


def regressor(
    model: pin.Model,
    data: pin.Data,
    q: npt.ArrayLike,
    v: npt.ArrayLike,
    v_r: npt.ArrayLike,
    a_r: npt.ArrayLike,
) -> Array:
    """:math:`Y(q, \\dot q, \\dot q_r, \\ddot q_r)` (5.52), shape (nv, 10 n).

    :math:`Y\\Theta = M(q)\\ddot q_r + C(q, \\dot q)\\dot q_r + g(q)` with the Christoffel
    Coriolis matrix, by polarization of pinocchio's joint-torque regressor (module docstring).
    With :math:`\\dot q_r = \\dot q` it is pinocchio's ``rnea(q, q̇, q̈_r)``.

    Args:
        model, data: a pinocchio model and a data of it (overwritten).
        q: joint positions [rad]; v: joint velocities [rad/s].
        v_r: nominal reference velocity [rad/s]; a_r: nominal reference acceleration [rad/s²].
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    v_r = np.asarray(v_r, dtype=np.float64)
    a_r = np.asarray(a_r, dtype=np.float64)
    zero = np.zeros(model.nv)
    Y = pin.computeJointTorqueRegressor(model, data, q, zero, a_r).copy()
    if np.any(v) and np.any(v_r):
        plus = pin.computeJointTorqueRegressor(model, data, q, v + v_r, zero).copy()
        minus = pin.computeJointTorqueRegressor(model, data, q, v - v_r, zero)
        Y += 0.25 * (plus - minus)
    return Y


class AdaptiveTorqueLaw:
    """The adaptive torque law (5.63-5.64) with an online estimate of the robot's parameters.

    Args:
        robot: the controller's robot model (its kinematics; its inertial parameters are the
            default initial estimate).
        theta0: initial estimate :math:`\\hat\\Theta(0)`, shape (10 n,) (default: the model's).
        Kd: :math:`K_d`, joint damping [N·m·s/rad]: a scalar, one per joint, or a matrix
            (symmetric positive definite). Default: 30 /s times the diagonal of M at the
            neutral configuration, so that every joint gets the same bandwidth.
        gamma: adaptation gain :math:`\\Gamma`: a scalar γ gives
            :math:`\\Gamma = \\gamma\\,\\mathrm{diag}(|\\hat\\Theta(0)| + \\epsilon_i)`
            (:math:`\\epsilon_i` 1 % of the largest parameter of its link), so that every
            parameter adapts at a rate proportional to its size; or one gain per parameter;
            0 disables adaptation.
        theta_bounds: optional (lower, upper) bounds the estimate is clipped to after each step.

    Raises:
        ConfigurationError: a non-positive damping or a negative adaptation gain.
    """

    def __init__(
        self,
        robot: Robot,
        theta0: npt.ArrayLike | None = None,
        *,
        Kd: float | npt.ArrayLike | None = None,
        gamma: float | npt.ArrayLike = 0.0,
        theta_bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    ) -> None:
        self.model: pin.Model = robot.model
        self.data: pin.Data = self.model.createData()
        self.nv = int(self.model.nv)
        nominal = dynamic_parameters(self.model)
        self.theta_hat: Array = (
            nominal.copy() if theta0 is None else as_vector(theta0, nominal.size, "theta0").copy()
        )
        self.theta0 = self.theta_hat.copy()
        if Kd is None:
            M0 = pin.crba(self.model, self.data, pin.neutral(self.model))
            Kd = 30.0 * np.diag(M0).copy()
        K = np.asarray(Kd, dtype=np.float64)
        if K.ndim < 2:
            K = np.diag(np.broadcast_to(K, (self.nv,)))
        if K.shape != (self.nv, self.nv):
            raise ShapeError(f"Kd: expected a scalar, ({self.nv},) or ({self.nv}, {self.nv})")
        if not np.allclose(K, K.T) or np.linalg.eigvalsh(K).min() <= 0.0:
            raise ConfigurationError("Kd must be symmetric positive definite [N·m·s/rad]")
        self.Kd = K
        g = np.asarray(gamma, dtype=np.float64)
        if g.ndim == 0:
            if not (math.isfinite(float(g)) and g >= 0.0):
                raise ConfigurationError(f"gamma must be finite and >= 0, got {gamma!r}")
            links = np.abs(self.theta0).reshape(-1, PARAMETERS_PER_LINK)
            floor = 0.01 * links.max(axis=1, keepdims=True) + 1e-6
            g = float(g) * (links + floor).ravel()
        g = np.broadcast_to(g, self.theta_hat.shape).astype(np.float64)
        if np.any(g < 0.0) or not np.isfinite(g).all():
            raise ConfigurationError("gamma must be finite and >= 0 per parameter")
        self.gamma: Array = g
        self.bounds = (
            None
            if theta_bounds is None
            else tuple(
                np.broadcast_to(np.asarray(b, float), self.theta_hat.shape) for b in theta_bounds
            )
        )
        self.last_regressor: Array | None = None

    def torque(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        v_r: npt.ArrayLike,
        a_r: npt.ArrayLike,
        dt: float,
        adapt: bool = True,
    ) -> Array:
        """:math:`\\tau = -K_d \\hat S_q + \\hat Y_r \\hat\\Theta` (5.63), then (5.64) over dt.

        The estimate is advanced by one explicit Euler step of (5.64) after the torque is
        computed (the torque uses :math:`\\hat\\Theta` at the start of the tick).

        Args:
            q, v: joint state [rad, rad/s].
            v_r, a_r: nominal reference :math:`\\hat{\\dot q}_r` [rad/s] and its derivative
                [rad/s²] (5.61).
            dt: control period [s].
            adapt: advance the estimate (False holds it, e.g. while the target is not seen).
        """
        q = np.asarray(q, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        S = v - np.asarray(v_r, dtype=np.float64)
        Y = regressor(self.model, self.data, q, v, v_r, a_r)
        self.last_regressor = Y
        tau = -self.Kd @ S + Y @ self.theta_hat
        if adapt and np.any(self.gamma):
            self.theta_hat = self.theta_hat - dt * self.gamma * (Y.T @ S)
            if self.bounds is not None:
                self.theta_hat = np.clip(self.theta_hat, self.bounds[0], self.bounds[1])
        return tau

    def reset(self, theta0: npt.ArrayLike | None = None) -> None:
        """Restart the estimate from ``theta0`` (default: the initial estimate)."""
        self.theta_hat = (
            self.theta0.copy() if theta0 is None else as_vector(theta0, self.theta0.size, "theta0")
        )


__all__ = [
    "PARAMETERS_PER_LINK",
    "AdaptiveTorqueLaw",
    "dynamic_parameters",
    "regressor",
    "scale_link_parameters",
]
