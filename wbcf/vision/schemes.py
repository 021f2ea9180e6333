"""The four visual-servoing feature sets of chapter 6 behind one interface (Table 6.1).

Every scheme maps the marker's pose in the left camera frame, :math:`T_{C_l}^{m}`, to its
feature vector s, and gives the Jacobian of s with respect to the marker's twist
:math:`\\xi = [v_c; \\omega]` in the left camera's axes, :math:`v_c` the velocity of the marker
centre (the marker frame's origin, the centre of its four corners):

=========  ======  ==============================================================
scheme     dim     features s
=========  ======  ==============================================================
``6dvs``   6       :math:`W_s = [x_s, y_s, z_s, \\alpha_s, \\beta_s, \\gamma_s]` (5.20, 5.32)
``ibvs``   16      the 4 corners' ideal pinhole pixels, left then right (§6.2)
``pbvs``   6       :math:`[X, Y, Z, \\alpha, \\beta, \\gamma]` of the marker, left camera (6.9)
``2.5d``   6       :math:`[x, y, \\log Z, \\alpha, \\beta, \\gamma]` of a reference point (6.14)
=========  ======  ==============================================================

With the rotation from the base to the left camera, :math:`\\xi = \\mathrm{blockdiag}(R_{C_l}^b,
R_{C_l}^b) J_{marker}(q)\\,\\dot q`, so every scheme's joint-space Jacobian is
:math:`J = L(T)\\,\\mathrm{blockdiag}(\\hat R_{C_l}^b, \\hat R_{C_l}^b)\\,J_{marker}(q)`. For 6DVS
this is (5.48) exactly: :math:`J_{img} J_a = \\mathrm{blockdiag}(f\\beta J_o R_v^{C_l}
R_{C_l}^b, T(\\theta_s)^{-1} R_v^{C_l} R_{C_l}^b)\\, J` since :math:`J_\\omega T(\\theta_b)^{-1}
= T(\\theta_s)^{-1} R_v^{C_l} R_{C_l}^b` (5.44, 5.49): the base-frame Euler angles cancel.

The 2½D reference point is, as in Malis' scheme, one of the image points (corner 0 by
default), whose (x, y) are read directly in the left image. A pure rotation of the marker
about its centre then moves that point, and the translation rows react: this is the coupling
of test 5 (§6.2.5). With the marker centre as reference point the 2½D Jacobian in this twist
convention is block diagonal and the coupling disappears (``reference_corner=None``).
"""

from __future__ import annotations

import abc

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, NotFoundError, ShapeError
from wbcf.vision.camera import PinholeCamera
from wbcf.vision.features import hybrid_jacobian, ibvs_jacobian, pbvs_features, pbvs_jacobian
from wbcf.vision.geometry import euler_rate_matrix_inverse, euler_zyx, skew, wrap_angle
from wbcf.vision.sensor import Marker, MarkerView
from wbcf.vision.stereo import StereoRig
from wbcf.vision.virtual import ROTATION_LEFT_TO_VIRTUAL, VirtualCamera

Array = npt.NDArray[np.float64]


def _pinhole(camera: PinholeCamera, points_camera: Array) -> Array:
    """Ideal (undistorted) pixels of points in a camera frame, shape (N, 2)."""
    xy = points_camera[:, :2] / points_camera[:, 2:3]
    return np.column_stack((camera.fx * xy[:, 0] + camera.cx, camera.fy * xy[:, 1] + camera.cy))


class FeatureScheme(abc.ABC):
    """A visual feature set: features of a marker pose, of a measurement, and their Jacobian.

    Args:
        rig: the controller's model of the stereo rig (intrinsics may be wrong, test 4).
        marker: the marker on the robot (its corner geometry).

    Attributes:
        name: the scheme's short name.
        dim: number of features.
        angle_rows: indices of rows that are angles (wrapped in differences).
        units: unit of each row, for reports.
    """

    name = ""
    dim = 6
    angle_rows: tuple[int, ...] = ()
    units: tuple[str, ...] = ()

    def __init__(self, rig: StereoRig, marker: Marker) -> None:
        if not isinstance(rig, StereoRig):
            raise ConfigurationError(f"rig must be a StereoRig, got {type(rig).__name__}")
        self.rig = rig
        self.marker = marker

    @abc.abstractmethod
    def from_pose(self, transform_marker_to_left: pin.SE3) -> Array:
        """Features of a marker pose given in the left camera frame (the controller's model)."""

    @abc.abstractmethod
    def jacobian(self, transform_marker_to_left: pin.SE3) -> Array:
        """ṡ per marker twist :math:`[v_c; \\omega]` (left-camera axes, at the centre): (dim, 6)."""

    def from_view(self, view: MarkerView, pose: pin.SE3 | None = None) -> Array | None:
        """Measured features of one stereo view (None if a corner is not seen).

        Default: the features of the measured pose: ``pose`` if given (e.g. refined), else
        the pose fitted to the triangulated corners with this scheme's rig model.
        """
        if not view.complete:
            return None
        if pose is None:
            pose = view.pose_in_left(self.rig)
        return None if pose is None else self.from_pose(pose)

    def difference(self, a: npt.ArrayLike, b: npt.ArrayLike) -> Array:
        """a ⊖ b: the difference of two feature vectors, angle rows wrapped to (−π, π]."""
        d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
        if self.angle_rows:
            rows = list(self.angle_rows)
            d[rows] = wrap_angle(d[rows])
        return d

    def describe(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {self.dim} features)"

    def __repr__(self) -> str:
        return self.describe()


class SixDVSFeatures(FeatureScheme):
    """6DVS: :math:`W_s = [X_s; \\theta_s]` in the virtual visual space (5.20, 5.32).

    .. math::

        \\dot W_s = \\mathrm{blockdiag}(f\\beta J_o(X_v) R_v^{C_l},\\;
                    T(\\theta_s)^{-1} R_v^{C_l})\\, \\xi.

    Args:
        rig, marker: see :class:`FeatureScheme`.
        virtual: the virtual orthogonal cameras.
    """

    name = "6dvs"
    angle_rows = (3, 4, 5)
    units = ("px", "px", "px", "rad", "rad", "rad")

    def __init__(self, rig: StereoRig, marker: Marker, virtual: VirtualCamera) -> None:
        super().__init__(rig, marker)
        if not isinstance(virtual, VirtualCamera):
            raise ConfigurationError(
                f"virtual must be a VirtualCamera, got {type(virtual).__name__}"
            )
        self.virtual = virtual

    def from_pose(self, transform_marker_to_left: pin.SE3) -> Array:
        T = transform_marker_to_left
        return self.virtual.features(T.translation, T.rotation)

    def jacobian(self, transform_marker_to_left: pin.SE3) -> Array:
        T = transform_marker_to_left
        X_v = self.virtual.to_virtual(np.asarray(T.translation))
        theta_s = self.virtual.visual_orientation(T.rotation)
        L = np.zeros((6, 6))
        L[:3, :3] = self.virtual.J_alpha(X_v) @ ROTATION_LEFT_TO_VIRTUAL
        L[3:, 3:] = euler_rate_matrix_inverse(theta_s) @ ROTATION_LEFT_TO_VIRTUAL
        return L


class IBVSFeatures(FeatureScheme):
    """Stereo IBVS: the 4 corners' pixels in both cameras, shape (16,) (§6.2).

    Measured features are the measured pixels, undistorted with the rig model; the
    interaction matrix uses the depths of the corners from triangulation (the pose fitted
    to them), as §6.2 does.
    """

    name = "ibvs"
    dim = 16
    units: tuple[str, ...] = ("px",) * 16

    def __init__(self, rig: StereoRig, marker: Marker, stereo: bool = True) -> None:
        super().__init__(rig, marker)
        self.stereo = bool(stereo)
        if not self.stereo:
            self.dim = 8
            self.units = ("px",) * 8

    def from_pose(self, transform_marker_to_left: pin.SE3) -> Array:
        T = transform_marker_to_left
        X = self.marker.corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        left = _pinhole(self.rig.left, X).ravel()
        if not self.stereo:
            return left
        right = _pinhole(self.rig.right, self.rig.left_to_right(X))
        return np.concatenate((left, right.ravel()))

    def from_view(self, view: MarkerView, pose: pin.SE3 | None = None) -> Array | None:
        if not view.complete:
            return None
        left = self.rig.left.undistort_pixels(view.pixels_left).ravel()
        if not self.stereo:
            return left
        right = self.rig.right.undistort_pixels(view.pixels_right)
        return np.concatenate((left, right.ravel()))

    def jacobian(self, transform_marker_to_left: pin.SE3) -> Array:
        T = transform_marker_to_left
        X = self.marker.corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        L = ibvs_jacobian(self.rig, X, np.asarray(T.translation))
        return L if self.stereo else L[:8]


class PBVSFeatures(FeatureScheme):
    """PBVS: :math:`[X, Y, Z, \\alpha, \\beta, \\gamma]` of the marker in the left camera (6.9),
    :math:`J_p = \\mathrm{blockdiag}(I, T(\\theta)^{-1})` (6.11, 6.13)."""

    name = "pbvs"
    angle_rows = (3, 4, 5)
    units = ("m", "m", "m", "rad", "rad", "rad")

    def from_pose(self, transform_marker_to_left: pin.SE3) -> Array:
        return pbvs_features(transform_marker_to_left)

    def jacobian(self, transform_marker_to_left: pin.SE3) -> Array:
        return pbvs_jacobian(euler_zyx(transform_marker_to_left.rotation))


class HybridFeatures(FeatureScheme):
    """2½D: :math:`[x, y, \\log Z, \\alpha, \\beta, \\gamma]` (6.14) of a reference point P.

    (x, y): normalized left-image coordinates of P, read from its measured pixel; Z: its
    triangulated depth; θ: ZYX Euler angles of the marker's rotation in the left camera.

    Args:
        rig, marker: see :class:`FeatureScheme`.
        reference_corner: index (0-3) of the corner used as P (Malis' image reference point),
            or None for the marker centre.
    """

    name = "2.5d"
    angle_rows = (3, 4, 5)
    units = ("1", "1", "1", "rad", "rad", "rad")

    def __init__(self, rig: StereoRig, marker: Marker, reference_corner: int | None = 0) -> None:
        super().__init__(rig, marker)
        if reference_corner is not None and reference_corner not in range(4):
            raise ConfigurationError(
                f"reference_corner must be 0, 1, 2, 3 or None (centre), got {reference_corner!r}"
            )
        self.reference_corner = reference_corner
        self._offset = (
            np.zeros(3) if reference_corner is None else marker.corners[reference_corner].copy()
        )

    def reference_point(self, transform_marker_to_left: pin.SE3) -> Array:
        """P in the left camera frame [m]."""
        T = transform_marker_to_left
        return np.asarray(T.rotation) @ self._offset + np.asarray(T.translation)

    def from_pose(self, transform_marker_to_left: pin.SE3) -> Array:
        X, Y, Z = self.reference_point(transform_marker_to_left)
        if not Z > 0.0:
            raise ShapeError(f"2½D features need P in front of the camera (Z = {Z:.4g} m)")
        return np.array([X / Z, Y / Z, np.log(Z), *euler_zyx(transform_marker_to_left.rotation)])

    def from_view(self, view: MarkerView, pose: pin.SE3 | None = None) -> Array | None:
        if not view.complete:
            return None
        if pose is None:
            pose = view.pose_in_left(self.rig)
        if pose is None:
            return None
        if self.reference_corner is None:
            return self.from_pose(pose)
        k = self.reference_corner
        xy = self.rig.left.pixels_to_normalized(view.pixels_left[k])
        P = self.rig.triangulate(view.pixels_left[k], view.pixels_right[k])
        return np.array([xy[0], xy[1], np.log(P[2]), *euler_zyx(pose.rotation)])

    def jacobian(self, transform_marker_to_left: pin.SE3) -> Array:
        T = transform_marker_to_left
        P = self.reference_point(T)
        to_P = np.eye(6)  # v_P = v_c + ω × (P − c)
        to_P[:3, 3:] = -skew(P - np.asarray(T.translation))
        return hybrid_jacobian(P, euler_zyx(T.rotation)) @ to_P


SCHEMES: dict[str, type[FeatureScheme]] = {
    "6dvs": SixDVSFeatures,
    "ibvs": IBVSFeatures,
    "ibvs-left": IBVSFeatures,
    "pbvs": PBVSFeatures,
    "2.5d": HybridFeatures,
}


def make_scheme(
    name: str,
    rig: StereoRig,
    marker: Marker,
    *,
    virtual: VirtualCamera | None = None,
    reference_corner: int | None = 0,
) -> FeatureScheme:
    """A scheme by name; raises NotFoundError listing them.

    "6dvs", "ibvs" (stereo, 16 rows), "ibvs-left" (the left camera only, 8 rows: the
    textbook IBVS), "pbvs", "2.5d".

    Args:
        name: the scheme.
        rig: the controller's rig model.
        marker: the robot's marker.
        virtual: the virtual cameras (6DVS only; required there).
        reference_corner: the 2½D reference point (see :class:`HybridFeatures`).
    """
    if name not in SCHEMES:
        raise NotFoundError(name, SCHEMES, where="visual-servoing schemes")
    if name == "6dvs":
        if virtual is None:
            raise ConfigurationError("the 6dvs scheme needs the virtual cameras (virtual=...)")
        return SixDVSFeatures(rig, marker, virtual)
    if name == "2.5d":
        return HybridFeatures(rig, marker, reference_corner)
    if name == "ibvs-left":
        return IBVSFeatures(rig, marker, stereo=False)
    return SCHEMES[name](rig, marker)


__all__ = [
    "SCHEMES",
    "FeatureScheme",
    "HybridFeatures",
    "IBVSFeatures",
    "PBVSFeatures",
    "SixDVSFeatures",
    "make_scheme",
]
