"""Online estimate of the stereo rig's rotation to the robot base, and a moved-rig detector.

The rig is uncalibrated with respect to the robot (§4.3.3, §5.4.1): while the robot moves, the
marker on its flange gives pairs of the same point seen two ways, :math:`a_i = X_{C_l}`
(triangulated, left camera frame) and :math:`b_i = X_b` (forward kinematics, base frame), with
:math:`b_i = R_b^{C_l} a_i + t_b^{C_l}` (4.38-4.39). The SVD fit (4.40-4.43) gives
:math:`R_b^{C_l}` and its transpose :math:`R_{C_l}^b`, which :math:`J_v` and :math:`J_\\omega`
need. When the rig is moved by hand (§7.3.2.3) the visual and kinematic positions stop
agreeing; after a few consecutive disagreeing pairs the estimate restarts from them.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError
from wbcf.vision.geometry import RigidFit, rotation_from_covariance

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class RigRotationEstimator:
    """Incremental SVD estimate of the rig's placement in the base frame (4.40-4.43).

    Pairs are accumulated with running means and co-moments (Welford), so each :meth:`add`
    costs one 3×3 SVD whatever the number of pairs. An estimate exists once ``min_pairs``
    pairs have been accepted and they are spread in at least two directions (a set of points
    on a line leaves the rotation about it undetermined).

    Once an estimate exists, every new pair is checked against it: the residual
    :math:`r = \\|b - (\\hat R a + \\hat t)\\|` above
    :math:`\\max(\\text{threshold}, \\text{sigma\\_factor} \\cdot \\text{rms})` counts as a
    disagreement (rms: the fit's own residual, which holds the triangulation noise). After
    ``patience`` consecutive disagreements the rig is taken as moved: the estimate restarts
    from those pairs, and the previous one is kept, flagged :attr:`stale`, until the new one is
    ready. Disagreeing pairs are never mixed into the current estimate.

    Args:
        min_pairs: pairs needed for an estimate (≥ 3).
        min_spread: smallest acceptable second principal standard deviation of the visual
            points [m] (they must not lie on a line).
        threshold: smallest residual that counts as a disagreement [m].
        sigma_factor: disagreement when the residual exceeds this many times the fit's rms.
        patience: consecutive disagreements that mean the rig was moved (≥ 1).
        min_spacing: a pair is skipped if its kinematic point is closer than this to the last
            accepted one [m] (a robot at rest would otherwise pile up identical pairs).
    """

    def __init__(
        self,
        min_pairs: int = 20,
        min_spread: float = 0.05,
        threshold: float = 0.05,
        sigma_factor: float = 5.0,
        patience: int = 5,
        min_spacing: float = 0.01,
    ) -> None:
        if int(min_pairs) < 3:
            raise ConfigurationError(f"min_pairs must be >= 3, got {min_pairs!r}")
        if int(patience) < 1:
            raise ConfigurationError(f"patience must be >= 1, got {patience!r}")
        for name, value in (
            ("min_spread [m]", min_spread),
            ("threshold [m]", threshold),
            ("sigma_factor", sigma_factor),
            ("min_spacing [m]", min_spacing),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(f"{name} must be finite and >= 0, got {value!r}")
        self.min_pairs = int(min_pairs)
        self.min_spread = float(min_spread)
        self.threshold = float(threshold)
        self.sigma_factor = float(sigma_factor)
        self.patience = int(patience)
        self.min_spacing = float(min_spacing)
        self.restarts = 0
        self._estimate: RigidFit | None = None
        self._stale = False
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget every pair and the estimate."""
        self._clear()
        self._estimate = None
        self._stale = False

    def _clear(self) -> None:
        self._n = 0
        self._mean_a = np.zeros(3)
        self._mean_b = np.zeros(3)
        self._C_ab = np.zeros((3, 3))
        self._C_aa = np.zeros((3, 3))
        self._C_bb = np.zeros((3, 3))
        self._last_b: Array | None = None
        self._pending: list[tuple[Array, Array]] = []

    @property
    def n_pairs(self) -> int:
        """Pairs accepted since the last (re)start."""
        return self._n

    @property
    def ready(self) -> bool:
        """Whether an estimate from the rig's current placement exists."""
        return self._estimate is not None and not self._stale

    @property
    def stale(self) -> bool:
        """Whether the rig was moved and the estimate still comes from its previous placement."""
        return self._stale

    @property
    def estimate(self) -> RigidFit | None:
        """The latest fit, :math:`b \\approx R a + t` (R = :math:`R_b^{C_l}`), or None."""
        return self._estimate

    @property
    def R_base_to_left(self) -> Array | None:
        """:math:`\\hat R_{C_l}^b` (maps base coordinates to left-camera coordinates), or None."""
        return None if self._estimate is None else self._estimate.R.T.copy()

    @property
    def transform_base_to_left(self) -> pin.SE3 | None:
        """The estimated transform from base coordinates to left-camera coordinates, or None."""
        if self._estimate is None:
            return None
        return pin.SE3(self._estimate.R, self._estimate.t).inverse()

    def residual(self, point_left: npt.ArrayLike, point_base: npt.ArrayLike) -> float:
        """Visual/kinematic disagreement :math:`\\|b - (\\hat R a + \\hat t)\\|` [m].

        Infinite while there is no estimate.
        """
        if self._estimate is None:
            return math.inf
        a = np.asarray(point_left, dtype=np.float64)
        b = np.asarray(point_base, dtype=np.float64)
        R, t = self._estimate.R, self._estimate.t
        return float(np.linalg.norm(b - (R @ a + t)))

    # ------------------------------------------------------------------ update
    def add(self, point_left: npt.ArrayLike, point_base: npt.ArrayLike) -> bool:
        """Feed one pair: the marker centre triangulated and from forward kinematics.

        Args:
            point_left: :math:`a = X_{C_l}`, in the left camera frame [m]; a pair with a
                non-finite value (the marker not seen) is ignored.
            point_base: :math:`b = X_b`, the same point in the base frame [m].

        Returns:
            True if this pair completed the detection of a moved rig (the estimate restarted).
        """
        a = np.asarray(point_left, dtype=np.float64).reshape(3)
        b = np.asarray(point_base, dtype=np.float64).reshape(3)
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            return False
        if self.ready:
            limit = max(self.threshold, self.sigma_factor * self._estimate.rms)  # type: ignore[union-attr]
            residual = self.residual(a, b)
            if residual > limit:
                self._pending.append((a, b))
                if len(self._pending) < self.patience:
                    return False
                pending = self._pending
                logger.info(
                    "stereo rig moved: %d consecutive pairs disagree with the estimate "
                    "(last residual %.3f m > %.3f m); restarting the rotation estimate",
                    len(pending),
                    residual,
                    limit,
                )
                self._clear()
                self._stale = True
                self.restarts += 1
                for pa, pb in pending:
                    self._accumulate(pa, pb)
                self._refit()
                return True
            self._pending.clear()
        if self._last_b is not None and np.linalg.norm(b - self._last_b) < self.min_spacing:
            return False
        self._accumulate(a, b)
        self._refit()
        return False

    def _accumulate(self, a: Array, b: Array) -> None:
        self._n += 1
        da = a - self._mean_a
        db = b - self._mean_b
        self._mean_a = self._mean_a + da / self._n
        self._mean_b = self._mean_b + db / self._n
        # C_n = C_{n-1} + (x_n − x̄_{n-1})(y_n − ȳ_n)ᵀ
        self._C_ab += np.outer(da, b - self._mean_b)
        self._C_aa += np.outer(da, a - self._mean_a)
        self._C_bb += np.outer(db, b - self._mean_b)
        self._last_b = b

    def spread(self) -> Array:
        """Principal standard deviations of the accepted visual points, descending [m]."""
        if self._n == 0:
            return np.zeros(3)
        eigenvalues = np.linalg.eigvalsh(0.5 * (self._C_aa + self._C_aa.T) / self._n)
        return np.sqrt(np.clip(eigenvalues[::-1], 0.0, None))

    def _refit(self) -> None:
        if self._n < self.min_pairs or self.spread()[1] < self.min_spread:
            return
        R = rotation_from_covariance(self._C_ab)
        t = self._mean_b - R @ self._mean_a
        squared = np.trace(self._C_bb) + np.trace(self._C_aa) - 2.0 * np.trace(R @ self._C_ab)
        self._estimate = RigidFit(R=R, t=t, rms=math.sqrt(max(squared, 0.0) / self._n), n=self._n)
        self._stale = False


__all__ = ["RigRotationEstimator"]
