"""Stereo vision for 6D visual servoing (chapters 4-6): cameras, a simulated marker sensor,
the virtual visual space and its Jacobians, the online rig-rotation estimate, the features
of the classical schemes (IBVS, PBVS, 2½D), the orthogonal-camera models, and the 6DVS
controllers (nominal reference with a second-order sliding surface, adaptive torque law).

The TX90 scene and the chapter 6 comparison are in :mod:`wbcf.vision.scenario` and
:mod:`wbcf.vision.compare` (not imported here). :class:`RenderedMarkerSensor`
(:mod:`wbcf.vision.render`) is the rendered path: MuJoCo images of both cameras and ArUco
detection, delivering the same frames; it needs OpenCV (``pip install "wbcf[render]"``),
imported when a sensor is made.

Frames: the left camera's frame :math:`O_{C_l}` (OpenCV axes: z forward, x right, y down) is
the rig's reference; the robot base is the world. ``R_base_to_left`` is :math:`R_{C_l}^b`.
"""

from wbcf.vision.adaptive import (
    AdaptiveTorqueLaw,
    dynamic_parameters,
    regressor,
    scale_link_parameters,
)
from wbcf.vision.calibration import RigRotationEstimator
from wbcf.vision.camera import PinholeCamera, look_at
from wbcf.vision.control import (
    NominalReference,
    SlidingGains,
    SlidingReference,
    VisualServoController,
    VisualTarget,
)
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
from wbcf.vision.orthogonal import OrthogonalMeasurement, OrthogonalPair, OrthogonalRig
from wbcf.vision.pose import PoseFit, pose_from_pixels, refine_stereo_pose
from wbcf.vision.render import RenderedMarkerSensor
from wbcf.vision.schemes import (
    SCHEMES,
    FeatureScheme,
    HybridFeatures,
    IBVSFeatures,
    PBVSFeatures,
    SixDVSFeatures,
    make_scheme,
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
from wbcf.vision.tracking import FeatureTracker, TrackedFeatures
from wbcf.vision.virtual import ROTATION_LEFT_TO_VIRTUAL, VirtualCamera, VirtualCameraMargins

__all__ = [
    "ROTATION_LEFT_TO_VIRTUAL",
    "SCHEMES",
    "AdaptiveTorqueLaw",
    "BoxObstacle",
    "FeatureScheme",
    "FeatureTracker",
    "HybridFeatures",
    "IBVSFeatures",
    "Marker",
    "MarkerSensor",
    "MarkerView",
    "NominalReference",
    "OrthogonalMeasurement",
    "OrthogonalPair",
    "OrthogonalRig",
    "PBVSFeatures",
    "PinholeCamera",
    "PoseFit",
    "RenderedMarkerSensor",
    "RepresentationSingularity",
    "RigRotationEstimator",
    "RigidFit",
    "SixDVSFeatures",
    "SlidingGains",
    "SlidingReference",
    "SphereObstacle",
    "StereoFrame",
    "StereoRig",
    "TrackedFeatures",
    "VirtualCamera",
    "VirtualCameraMargins",
    "Visibility",
    "VisualServoController",
    "VisualTarget",
    "analytic_jacobian",
    "dynamic_parameters",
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
    "make_scheme",
    "marker_twist_to_camera_twist",
    "pbvs_features",
    "pbvs_jacobian",
    "pixel_interaction_matrix",
    "point_interaction_matrix",
    "pose_from_pixels",
    "refine_stereo_pose",
    "regressor",
    "rotation_zyx",
    "scale_link_parameters",
    "stereo_interaction_matrix",
    "wrap_angle",
]
