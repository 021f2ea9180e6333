"""A calibrated stereo pair: projection into both cameras and triangulation (5.9-5.11).

The rig's reference frame is the left camera's (:math:`O_{C_l}`); the right camera is placed
by the transform that maps left-camera coordinates to right-camera coordinates,
:math:`X_{C_r} = R_r^l X_{C_l} + t_r^l`. The projection matrices are (5.9)

.. math::

    P_{C_l} = K_l [I \\; 0], \\qquad P_{C_r} = K_r [R_r^l \\; t_r^l].

The intrinsics and this transform are what a stereo calibration gives once, off-line; the
rig's pose in the world is *not* part of it (the controller does not know it, §5.4.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError
from wbcf.vision.camera import PinholeCamera, as_points

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class StereoRig:
    """Two pinhole cameras rigidly mounted together.

    Args:
        left: intrinsics of the left (reference) camera.
        right: intrinsics of the right camera.
        transform_left_to_right: maps left-camera coordinates to right-camera coordinates
            (:math:`R_r^l, t_r^l` of 5.9).

    Raises:
        ConfigurationError: the two optical centres coincide (no baseline).
    """

    left: PinholeCamera
    right: PinholeCamera
    transform_left_to_right: pin.SE3

    def __post_init__(self) -> None:
        if not isinstance(self.transform_left_to_right, pin.SE3):
            raise ConfigurationError(
                "transform_left_to_right must be a pinocchio.SE3 (left-camera coordinates to "
                f"right-camera coordinates), got {type(self.transform_left_to_right).__name__}"
            )
        if self.baseline < 1e-6:
            raise ConfigurationError(
                f"the optical centres of the two cameras coincide (baseline {self.baseline:.3g} m)"
            )

    @classmethod
    def parallel(
        cls, camera: PinholeCamera, baseline: float, right: PinholeCamera | None = None
    ) -> StereoRig:
        """A rectified rig: same orientation, right camera ``baseline`` along the left x axis.

        Args:
            camera: intrinsics of the left camera (and of the right one if ``right`` is None).
            baseline: distance between the optical centres [m], > 0.
            right: intrinsics of the right camera, if they differ.
        """
        b = float(baseline)
        if not (math.isfinite(b) and b > 0.0):
            raise ConfigurationError(f"baseline must be finite and > 0 m, got {baseline!r}")
        # X_r = X_l - [b, 0, 0]: the right centre sits at +b on the left camera's x axis
        return cls(camera, right or camera, pin.SE3(np.eye(3), np.array([-b, 0.0, 0.0])))

    # ------------------------------------------------------------------ geometry
    @property
    def baseline(self) -> float:
        """Distance between the two optical centres [m]."""
        T = self.transform_left_to_right
        return float(np.linalg.norm(T.rotation.T @ T.translation))

    @property
    def transform_right_to_left(self) -> pin.SE3:
        """Maps right-camera coordinates to left-camera coordinates."""
        return self.transform_left_to_right.inverse()

    @property
    def P_left(self) -> Array:
        """3×4 pixel projection matrix of the left camera, :math:`K_l [I \\; 0]` (5.9)."""
        return self.left.projection_matrix()

    @property
    def P_right(self) -> Array:
        """3×4 pixel projection matrix of the right camera, :math:`K_r [R_r^l \\; t_r^l]`."""
        return self.right.projection_matrix(self.transform_left_to_right)

    def left_to_right(self, points_left: npt.ArrayLike) -> Array:
        """Right-camera coordinates of points given in the left camera frame [m]."""
        X, single = as_points(points_left, 3, "points in the left camera frame")
        T = self.transform_left_to_right
        out = X @ T.rotation.T + T.translation
        return out[0] if single else out

    def project(self, points_left: npt.ArrayLike) -> tuple[Array, Array]:
        """Pixels of points (left-camera frame [m]) in the left and in the right image.

        Returns:
            ``(uv_left, uv_right)``, each of shape (N, 2) (or (2,) for one point).
        """
        X, single = as_points(points_left, 3, "points in the left camera frame")
        uv_left = self.left.project(X)
        uv_right = self.right.project(self.left_to_right(X))
        return (uv_left[0], uv_right[0]) if single else (uv_left, uv_right)

    # ------------------------------------------------------------------ triangulation
    def triangulation_matrix(self, uv_left: npt.ArrayLike, uv_right: npt.ArrayLike) -> Array:
        """The matrices A of (5.10-5.11), :math:`A [X_{C_l}; 1] = 0`, shape (N, 4, 4).

        Rows: :math:`u_l p^l_3 - p^l_1`, :math:`v_l p^l_3 - p^l_2`, :math:`u_r p^r_3 - p^r_1`,
        :math:`v_r p^r_3 - p^r_2` with :math:`p_i` the i-th row of P; the fourth row's last entry
        is :math:`v_r p^r_{34} - p^r_{24}` (the source prints :math:`p^r_{14}`, a typo).
        The pixels must be undistorted (ideal pinhole pixels, see
        :meth:`PinholeCamera.undistort_pixels`).
        """
        ul, _ = as_points(uv_left, 2, "left pixels")
        ur, _ = as_points(uv_right, 2, "right pixels")
        if ul.shape != ur.shape:
            raise ShapeError(f"left pixels {ul.shape} and right pixels {ur.shape} differ in shape")
        Pl, Pr = self.P_left, self.P_right
        A = np.empty((ul.shape[0], 4, 4))
        A[:, 0] = ul[:, :1] * Pl[2] - Pl[0]
        A[:, 1] = ul[:, 1:] * Pl[2] - Pl[1]
        A[:, 2] = ur[:, :1] * Pr[2] - Pr[0]
        A[:, 3] = ur[:, 1:] * Pr[2] - Pr[1]
        return A

    def triangulate(self, uv_left: npt.ArrayLike, uv_right: npt.ArrayLike) -> Array:
        """Points in the left camera frame [m] from their pixels in both images (5.10-5.11).

        Distortion is removed first; :math:`[X_{C_l}; 1]` is the right singular vector of A
        with the smallest singular value (the least-squares solution of the homogeneous
        system), dehomogenized. A pair with a NaN pixel (a corner not seen) gives NaN.

        Args:
            uv_left: pixels in the left image, shape (N, 2) or (2,).
            uv_right: pixels of the same points in the right image.

        Returns:
            Points in the left-camera frame, shape (N, 3) (or (3,)).
        """
        ul, single = as_points(uv_left, 2, "left pixels")
        ur, _ = as_points(uv_right, 2, "right pixels")
        if ul.shape != ur.shape:
            raise ShapeError(f"left pixels {ul.shape} and right pixels {ur.shape} differ in shape")
        out = np.full((ul.shape[0], 3), np.nan)
        ok = np.isfinite(ul).all(axis=1) & np.isfinite(ur).all(axis=1)
        if ok.any():
            A = self.triangulation_matrix(
                self.left.undistort_pixels(ul[ok]), self.right.undistort_pixels(ur[ok])
            )
            _, _, Vt = np.linalg.svd(A)
            h = Vt[:, -1, :]
            with np.errstate(divide="ignore", invalid="ignore"):
                X = h[:, :3] / h[:, 3:]
            X[np.abs(h[:, 3]) < 1e-12] = np.nan  # a point at infinity (parallel rays)
            out[ok] = X
        return out[0] if single else out


__all__ = ["StereoRig"]
