"""Stereo vision for 6D visual servoing (chapters 4-6): cameras, a simulated marker sensor,
the virtual visual space and its Jacobians, the online rig-rotation estimate, and the features
of the classical schemes (IBVS, PBVS, 2½D).

Frames: the left camera's frame :math:`O_{C_l}` (OpenCV axes: z forward, x right, y down) is
the rig's reference; the robot base is the world. ``R_base_to_left`` is :math:`R_{C_l}^b`.
"""

from wbcf.vision.calibration import RigRotationEstimator
from wbcf.vision.camera import PinholeCamera, look_at
from wbcf.vision.features import (
    hybrid_features,
    hybrid_jacobian,
    ibvs_features,
    ibvs_jacobian,
    jacobian_in_left,
    marker_twist_to_camera_twist,
    pbvs_features,
    pbvs_jacobian,
    pixel_interaction_matrix,
    point_interaction_matrix,
    stereo_interaction_matrix,
)
from wbcf.vision.geometry import (
    RepresentationSingularity,
    RigidFit,
    analytic_jacobian,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_zyx,
    fit_rigid,
    rotation_zyx,
    wrap_angle,
)
from wbcf.vision.sensor import (
    BoxObstacle,
    Marker,
    MarkerSensor,
    MarkerView,
    SphereObstacle,
    StereoFrame,
    Visibility,
)
from wbcf.vision.stereo import StereoRig
from wbcf.vision.virtual import ROTATION_LEFT_TO_VIRTUAL, VirtualCamera, VirtualCameraMargins

__all__ = [
    "ROTATION_LEFT_TO_VIRTUAL",
    "BoxObstacle",
    "Marker",
    "MarkerSensor",
    "MarkerView",
    "PinholeCamera",
    "RepresentationSingularity",
    "RigRotationEstimator",
    "RigidFit",
    "SphereObstacle",
    "StereoFrame",
    "StereoRig",
    "VirtualCamera",
    "VirtualCameraMargins",
    "Visibility",
    "analytic_jacobian",
    "euler_rate_matrix",
    "euler_rate_matrix_inverse",
    "euler_zyx",
    "fit_rigid",
    "hybrid_features",
    "hybrid_jacobian",
    "ibvs_features",
    "ibvs_jacobian",
    "jacobian_in_left",
    "look_at",
    "marker_twist_to_camera_twist",
    "pbvs_features",
    "pbvs_jacobian",
    "pixel_interaction_matrix",
    "point_interaction_matrix",
    "rotation_zyx",
    "stereo_interaction_matrix",
    "wrap_angle",
]
