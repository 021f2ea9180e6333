"""A pinhole camera with intrinsics and optional radial-tangential distortion.

Camera frame (OpenCV's): origin at the optical centre, z along the optical axis (forward),
x to the right of the image, y down. A point :math:`X_c = [X, Y, Z]` in that frame has the
normalized coordinates :math:`(x, y) = (X/Z, Y/Z)`; with distortion (Brown-Conrady, OpenCV's
``k1, k2, p1, p2, k3``)

.. math::

    r^2 = x^2 + y^2, \\quad
    x_d = x (1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + 2 p_1 x y + p_2 (r^2 + 2 x^2),

    y_d = y (1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + p_1 (r^2 + 2 y^2) + 2 p_2 x y,

and the pixel is :math:`u = f_x x_d + c_x`, :math:`v = f_y y_d + c_y` (2.7, 6.5). Pixel
centres are at integer coordinates: the image covers :math:`[-0.5, W - 0.5] \\times
[-0.5, H - 0.5]`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, ShapeError

Array = npt.NDArray[np.float64]

#: Iterations of Newton's method that invert the distortion (converges in 3-5 for real lenses).
UNDISTORT_ITERATIONS = 20


def as_points(points: npt.ArrayLike, dim: int, what: str) -> tuple[Array, bool]:
    """Points as an (N, dim) float array, and whether a single point (dim,) was given."""
    array = np.asarray(points, dtype=np.float64)
    single = array.ndim == 1
    array = np.atleast_2d(array)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ShapeError(f"{what}: expected shape ({dim},) or (N, {dim}), got {np.shape(points)}")
    return array, single


def _positive(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
    return value


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of a pinhole camera.

    Args:
        fx: focal length along the image's u axis [px].
        fy: focal length along the image's v axis [px].
        cx: principal point, u coordinate [px].
        cy: principal point, v coordinate [px].
        width: image width [px].
        height: image height [px].
        distortion: ``(k1, k2, p1, p2, k3)`` radial-tangential coefficients (OpenCV order),
            all zero for an ideal pinhole.

    Raises:
        ConfigurationError: a non-positive focal length or image size, or a distortion that is
            not five finite numbers.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int = 640
    height: int = 480
    distortion: tuple[float, float, float, float, float] = field(default=(0.0,) * 5)

    def __post_init__(self) -> None:
        _positive(self.fx, "fx [px]")
        _positive(self.fy, "fy [px]")
        _positive(self.width, "width [px]")
        _positive(self.height, "height [px]")
        for name in ("cx", "cy"):
            if not math.isfinite(float(getattr(self, name))):
                raise ConfigurationError(f"{name} must be finite, got {getattr(self, name)!r}")
        coefficients = tuple(float(c) for c in self.distortion)
        if len(coefficients) != 5 or not all(math.isfinite(c) for c in coefficients):
            raise ConfigurationError(
                f"distortion must be 5 finite numbers (k1, k2, p1, p2, k3), got {self.distortion!r}"
            )
        object.__setattr__(self, "distortion", coefficients)

    # ------------------------------------------------------------------ matrices
    @property
    def K(self) -> Array:
        """The intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def distorted(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return any(c != 0.0 for c in self.distortion)

    def projection_matrix(self, transform_left_to_camera: pin.SE3 | None = None) -> Array:
        """The 3×4 pixel projection matrix :math:`P = K [R \\; t]` (5.9).

        Args:
            transform_left_to_camera: maps the reference (left-camera) coordinates to this
                camera's coordinates; identity if omitted (:math:`P_{C_l} = K [I \\; 0]`).
        """
        if transform_left_to_camera is None:
            Rt = np.hstack((np.eye(3), np.zeros((3, 1))))
        else:
            Rt = np.hstack(
                (transform_left_to_camera.rotation, transform_left_to_camera.translation[:, None])
            )
        return self.K @ Rt

    # ------------------------------------------------------------------ distortion
    def distort(self, xy: npt.ArrayLike) -> Array:
        """Distorted normalized coordinates of ideal normalized coordinates, shape (N, 2)."""
        xy, single = as_points(xy, 2, "normalized coordinates")
        if not self.distorted:
            out = xy.copy()
        else:
            k1, k2, p1, p2, k3 = self.distortion
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            out = np.column_stack(
                (
                    x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                    y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
                )
            )
        return out[0] if single else out

    def undistort(self, xy_distorted: npt.ArrayLike) -> Array:
        """Ideal normalized coordinates of distorted ones (Newton's method), shape (N, 2)."""
        xd, single = as_points(xy_distorted, 2, "distorted normalized coordinates")
        if not self.distorted:
            return xd[0].copy() if single else xd.copy()
        k1, k2, p1, p2, k3 = self.distortion
        xy = xd.copy()
        for _ in range(UNDISTORT_ITERATIONS):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r²
            fx = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd[:, 0]
            fy = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - xd[:, 1]
            a = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
            b = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y  # ∂x_d/∂y = ∂y_d/∂x
            d = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
            det = a * d - b * b
            step = np.column_stack(((d * fx - b * fy) / det, (a * fy - b * fx) / det))
            xy = xy - step
            if np.nanmax(np.abs(step), initial=0.0) < 1e-15:
                break
        return xy[0] if single else xy

    # ------------------------------------------------------------------ projection
    def normalized_to_pixels(self, xy: npt.ArrayLike) -> Array:
        """Pixels of ideal normalized coordinates (distortion applied), shape (N, 2)."""
        xy, single = as_points(xy, 2, "normalized coordinates")
        xd = self.distort(xy)
        uv = np.column_stack((self.fx * xd[:, 0] + self.cx, self.fy * xd[:, 1] + self.cy))
        return uv[0] if single else uv

    def pixels_to_normalized(self, uv: npt.ArrayLike) -> Array:
        """Ideal (undistorted) normalized coordinates of pixels, shape (N, 2)."""
        uv, single = as_points(uv, 2, "pixels")
        xd = np.column_stack(((uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy))
        xy = self.undistort(xd)
        return xy[0] if single else xy

    def undistort_pixels(self, uv: npt.ArrayLike) -> Array:
        """The pixels an ideal pinhole with the same K would have seen, shape (N, 2)."""
        uv, single = as_points(uv, 2, "pixels")
        if not self.distorted:
            return uv[0].copy() if single else uv.copy()
        xy = self.pixels_to_normalized(uv)
        out = np.column_stack((self.fx * xy[:, 0] + self.cx, self.fy * xy[:, 1] + self.cy))
        return out[0] if single else out

    def project(self, points_camera: npt.ArrayLike) -> Array:
        """Pixels of points given in this camera's frame [m], shape (N, 2).

        Points at or behind the optical centre (Z <= 0) give meaningless (or infinite)
        pixels; test :math:`Z > 0` first (the marker sensor does).
        """
        X, single = as_points(points_camera, 3, "points in the camera frame")
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = X[:, :2] / X[:, 2:3]
        uv = self.normalized_to_pixels(xy)
        return uv[0] if single else uv

    def in_image(self, uv: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Whether pixels fall inside the image ([-0.5, W-0.5) × [-0.5, H-0.5)), shape (N,).

        A single pixel (2,) gives shape (1,).
        """
        uv, _single = as_points(uv, 2, "pixels")
        inside = (
            (uv[:, 0] >= -0.5)
            & (uv[:, 0] < self.width - 0.5)
            & (uv[:, 1] >= -0.5)
            & (uv[:, 1] < self.height - 0.5)
        )
        return inside


def look_at(
    eye: npt.ArrayLike, target: npt.ArrayLike, up: npt.ArrayLike = (0.0, 0.0, 1.0)
) -> pin.SE3:
    """The pose of a camera at ``eye`` looking at ``target`` (maps camera to world coordinates).

    The optical axis z points from ``eye`` to ``target``, the image's v axis (y, down) points
    as much as possible against ``up``.

    Args:
        eye: optical centre in the world [m].
        target: a point on the optical axis [m].
        up: the world direction that appears up in the image.

    Raises:
        ConfigurationError: ``eye`` and ``target`` coincide, or the view direction is parallel
            to ``up``.
    """
    eye_, target_, up_ = (np.asarray(a, dtype=np.float64).reshape(3) for a in (eye, target, up))
    z = target_ - eye_
    if np.linalg.norm(z) < 1e-12:
        raise ConfigurationError("look_at: eye and target coincide")
    z = z / np.linalg.norm(z)
    x = np.cross(z, up_)
    if np.linalg.norm(x) < 1e-9:
        raise ConfigurationError("look_at: the view direction is parallel to up")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return pin.SE3(np.column_stack((x, y, z)), eye_)


__all__ = ["PinholeCamera", "as_points", "look_at"]
