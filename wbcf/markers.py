"""Printed ArUco markers and pinhole cameras in a MuJoCo scene: what the rendered marker sensor
(:mod:`wbcf.vision.render`) and the video's camera insets (:mod:`wbcf.video`) both draw.

It imports neither the vision package nor the plant, so the video can use it without an
import cycle (the plant writes videos).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, NotFoundError

if TYPE_CHECKING:
    from wbcf.vision.camera import PinholeCamera

Array = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]

#: Maps MuJoCo-camera coordinates (x right, y up, looking along −z) to pinhole-camera
#: coordinates (x right, y down, looking along +z); its own inverse.
ROTATION_MUJOCO_TO_PINHOLE = np.diag([1.0, -1.0, -1.0])
#: Physical size of one sensor pixel given to MuJoCo [m] (only the ratios matter).
PIXEL_PITCH = 1.0e-5
_INSTALL_HINT = 'pip install "wbcf[render]" (or pip install opencv-python-headless)'


def opencv() -> Any:
    """OpenCV, imported on first use, with an error that names the extra if it is missing."""
    try:
        import cv2
    except ImportError as error:
        raise ConfigurationError(
            f"the rendered marker sensor needs OpenCV with cv2.aruco: {_INSTALL_HINT}"
        ) from error
    if not hasattr(cv2, "aruco") or not hasattr(cv2.aruco, "ArucoDetector"):
        raise ConfigurationError(
            f"OpenCV {cv2.__version__} has no cv2.aruco.ArucoDetector (needs >= 4.7): "
            f"{_INSTALL_HINT}"
        )
    return cv2


def aruco_dictionary(name: str) -> Any:
    """A predefined ArUco dictionary by name, e.g. ``"DICT_4X4_50"``.

    Raises:
        NotFoundError: not a predefined dictionary (the message lists them).
    """
    aruco = opencv().aruco
    names = sorted(n for n in dir(aruco) if n.startswith("DICT_"))
    if name not in names:
        raise NotFoundError(name, names, where="cv2.aruco's predefined dictionaries")
    return aruco.getPredefinedDictionary(getattr(aruco, name))


def marker_texture(
    dictionary: str, marker_id: int, cell_px: int = 32, quiet_zone: float = 2.0
) -> Image:
    """The printed image of an ArUco marker with a white quiet zone, RGB, shape (n, n, 3).

    Args:
        dictionary: predefined dictionary name (:func:`aruco_dictionary`).
        marker_id: the marker's id in the dictionary.
        cell_px: texture pixels per code cell (the black border is one cell wide).
        quiet_zone: width of the white margin around the black square [cells].

    Returns:
        The image; row 0 is the marker's top edge (ArUco's first two corners).
    """
    d = aruco_dictionary(dictionary)
    count = int(d.bytesList.shape[0])
    if int(marker_id) != marker_id or not 0 <= marker_id < count:
        raise ConfigurationError(
            f"marker id must be an integer in [0, {count}) for {dictionary}, got {marker_id!r}"
        )
    if int(cell_px) != cell_px or cell_px < 2:
        raise ConfigurationError(f"cell_px must be an integer >= 2, got {cell_px!r}")
    if not (math.isfinite(quiet_zone) and quiet_zone >= 0.5):
        raise ConfigurationError(f"quiet_zone must be >= 0.5 cells, got {quiet_zone!r}")
    cells = int(d.markerSize) + 2
    side = cells * int(cell_px)
    code = opencv().aruco.generateImageMarker(d, int(marker_id), side, borderBits=1)
    pad = round(quiet_zone * cell_px)
    image = np.full((side + 2 * pad, side + 2 * pad), 255, dtype=np.uint8)
    image[pad : pad + side, pad : pad + side] = code
    return np.repeat(image[:, :, None], 3, axis=2)


def mujoco_camera_pose(transform_camera_to_world: pin.SE3) -> tuple[Array, Array]:
    """Position [m] and quaternion (w, x, y, z) of the MuJoCo camera that sees what a pinhole
    camera at this pose sees (pose: maps pinhole-camera coordinates to world coordinates)."""
    R = np.asarray(transform_camera_to_world.rotation) @ ROTATION_MUJOCO_TO_PINHOLE
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    return np.array(transform_camera_to_world.translation, dtype=np.float64), quat


def add_marker_plate(
    spec: mujoco.MjSpec,
    name: str,
    texture: npt.NDArray[np.uint8],
    half: float,
    thickness: float,
    emission: float,
) -> None:
    """A printed marker plate as a mocap body ``name`` of ``spec``: the texture on the +z face
    of a square of half side ``half`` (the marker's xy plane; the texture's rows run along −y,
    its columns along +x: ArUco's corner order = the Marker's) and a plain grey backing, so the
    print is not seen from behind. Neither collides."""
    tex = spec.add_texture(
        name=name,
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=texture.shape[1],
        height=texture.shape[0],
        nchannel=3,
    )
    tex.data = texture.tobytes()
    material = spec.add_material(name=name, emission=emission, specular=0.0, shininess=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    body = spec.worldbody.add_body(name=name, mocap=True)
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, 0.5 * thickness],
        pos=[0.0, 0.0, -0.5 * thickness],
        material=material.name,
        contype=0,
        conaffinity=0,
    )
    rim = half + max(thickness, 0.002)
    body.add_geom(
        name=name + "/backing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[rim, rim, 0.5 * thickness],
        pos=[0.0, 0.0, -1.75 * thickness],
        rgba=[0.35, 0.35, 0.35, 1.0],
        contype=0,
        conaffinity=0,
    )


def set_intrinsics(camera: mujoco.MjsCamera, intrinsics: PinholeCamera) -> None:
    """Give a MuJoCo camera the pinhole's focal lengths, principal point and image size."""
    W, H = int(intrinsics.width), int(intrinsics.height)
    camera.resolution = [W, H]
    camera.sensor_size = [W * PIXEL_PITCH, H * PIXEL_PITCH]
    camera.focal_pixel = [intrinsics.fx, intrinsics.fy]
    camera.principal_pixel = [(W - 1) / 2.0 - intrinsics.cx, (H - 1) / 2.0 - intrinsics.cy]


__all__ = [
    "PIXEL_PITCH",
    "ROTATION_MUJOCO_TO_PINHOLE",
    "add_marker_plate",
    "aruco_dictionary",
    "marker_texture",
    "mujoco_camera_pose",
    "opencv",
    "set_intrinsics",
]
