"""A planar marker's pose from its corner pixels in one camera (for desired images, Table 6.2).

The four corners of a square marker of known size, seen by a calibrated camera, fix its pose:
a homography (DLT) gives the first guess, :math:`H \\sim K[r_1\\; r_2\\; t]`, and Gauss-Newton
on SE(3) minimizes the reprojection error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ShapeError, WbcfError
from wbcf.vision.camera import PinholeCamera
from wbcf.vision.sensor import Marker
from wbcf.vision.stereo import StereoRig

Array = npt.NDArray[np.float64]


class PoseFit(NamedTuple):
    """A marker pose fitted to pixels.

    Attributes:
        pose: the marker's pose in the camera frame (maps marker to camera coordinates).
        rms: root-mean-square reprojection error [px].
    """

    pose: pin.SE3
    rms: float


def _gauss_newton(
    residual: Callable[[pin.SE3], Array],
    T: pin.SE3,
    iterations: int,
    step_tolerance: float,
) -> pin.SE3:
    """Gauss-Newton on SE(3) (steps on the right, T exp(dx)), the Jacobian of the residual by
    forward differences (ε = 1e-7); stops after ``iterations`` or a step shorter than
    ``step_tolerance``."""
    eps = 1e-7
    for _ in range(iterations):
        r = residual(T)
        J = np.column_stack(
            [(residual(T * pin.exp6(pin.Motion(eps * e))) - r) / eps for e in np.eye(6)]
        )
        dx = -np.linalg.lstsq(J, r, rcond=None)[0]
        T = T * pin.exp6(pin.Motion(dx))
        if np.linalg.norm(dx) < step_tolerance:
            break
    return T


def pose_from_pixels(
    camera: PinholeCamera, marker: Marker, pixels: npt.ArrayLike, iterations: int = 50
) -> PoseFit:
    """The pose of ``marker`` whose corners (in :attr:`Marker.corners` order) project to pixels.

    Args:
        camera: the camera's intrinsics (distortion is removed from the pixels first).
        marker: the marker (its size).
        pixels: the 4 corner pixels, shape (4, 2) [px].
        iterations: Gauss-Newton iterations at most.

    Raises:
        ShapeError: not 4 pixels.
        WbcfError: the fitted marker is not in front of the camera.
    """
    uv = np.asarray(pixels, dtype=np.float64)
    if uv.shape != (4, 2):
        raise ShapeError(f"pixels: expected shape (4, 2), got {uv.shape}")
    uv = camera.undistort_pixels(uv)
    corners = marker.corners
    xy = camera.pixels_to_normalized(uv)
    rows = []
    for (X, Y, _), (x, y) in zip(corners, xy, strict=True):
        rows.append([X, Y, 1.0, 0.0, 0.0, 0.0, -x * X, -x * Y, -x])
        rows.append([0.0, 0.0, 0.0, X, Y, 1.0, -y * X, -y * Y, -y])
    H = np.linalg.svd(np.array(rows))[2][-1].reshape(3, 3)
    if H[2, 2] < 0.0:
        H = -H
    scale = 2.0 / (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1]))
    r1, r2, t = H[:, 0] * scale, H[:, 1] * scale, H[:, 2] * scale
    U, _, Vt = np.linalg.svd(np.column_stack((r1, r2, np.cross(r1, r2))))
    T = pin.SE3(U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt, t)

    def residual(T: pin.SE3) -> Array:
        X = corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        projected = np.column_stack(
            (camera.fx * X[:, 0] / X[:, 2] + camera.cx, camera.fy * X[:, 1] / X[:, 2] + camera.cy)
        )
        return (projected - uv).ravel()

    T = _gauss_newton(residual, T, iterations, step_tolerance=1e-12)
    X = corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
    if np.any(X[:, 2] <= 0.0):
        raise WbcfError("pose_from_pixels: the fitted marker is not in front of the camera")
    return PoseFit(T, float(np.sqrt(np.mean(residual(T) ** 2))))


def refine_stereo_pose(
    rig: StereoRig,
    marker: Marker,
    pixels_left: npt.ArrayLike,
    pixels_right: npt.ArrayLike,
    initial: pin.SE3,
    iterations: int = 10,
) -> PoseFit:
    """Refine a marker pose (left-camera frame) by minimizing its reprojection error in both
    images (Gauss-Newton on SE(3), 16 residuals).

    Triangulating each corner and fitting the square to them (``MarkerView.pose_in_left``)
    spreads each corner's depth error over the orientation; the reprojection error weighs
    the directions as the pixels measure them: with 1 px noise, an 8 cm marker 1 m away has
    its orientation error cut from about 7.7° to 3.5° RMS.

    Args:
        rig: the rig model (pixels are undistorted with it).
        marker: the marker (its corners).
        pixels_left, pixels_right: measured corner pixels, (4, 2) each [px].
        initial: the starting pose (maps marker to left).
        iterations: Gauss-Newton iterations at most.
    """
    uv = np.concatenate(
        (
            rig.left.undistort_pixels(np.asarray(pixels_left, dtype=np.float64)).ravel(),
            rig.right.undistort_pixels(np.asarray(pixels_right, dtype=np.float64)).ravel(),
        )
    )
    corners = marker.corners
    cameras = (rig.left, rig.right)
    T_rl = rig.transform_left_to_right

    def residual(T: pin.SE3) -> Array:
        X = corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        out = []
        for camera, Xc in zip(
            cameras, (X, X @ np.asarray(T_rl.rotation).T + T_rl.translation), strict=True
        ):
            out.append(camera.fx * Xc[:, 0] / Xc[:, 2] + camera.cx)
            out.append(camera.fy * Xc[:, 1] / Xc[:, 2] + camera.cy)
        # order u1 v1 u2 v2 ... per camera, as uv
        left = np.column_stack((out[0], out[1])).ravel()
        right = np.column_stack((out[2], out[3])).ravel()
        return np.concatenate((left, right)) - uv

    T = _gauss_newton(residual, initial, iterations, step_tolerance=1e-10)
    return PoseFit(T, float(np.sqrt(np.mean(residual(T) ** 2))))


__all__ = ["PoseFit", "pose_from_pixels", "refine_stereo_pose"]
