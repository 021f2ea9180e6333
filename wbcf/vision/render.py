"""The rendered path of the marker sensor: MuJoCo images of both cameras, ArUco detection.

:class:`RenderedMarkerSensor` is a :class:`~wbcf.vision.sensor.MarkerSensor` whose corner
pixels come from images instead of from the analytic projection. At each frame it

1. poses a render-only copy of the plant's model: the robot at the observed state, one thin
   plate per :class:`~wbcf.vision.sensor.Marker` carrying an ArUco texture (OpenCV's
   ``generateImageMarker`` with a white quiet zone; the black square's side is the marker's
   ``size``), and two cameras placed and shaped like the :class:`~wbcf.vision.StereoRig`;
2. renders both images offscreen (``mujoco.Renderer``, EGL or OSMesa through
   :func:`wbcf.sim.ensure_offscreen_gl`);
3. detects the markers with ``cv2.aruco.ArucoDetector`` (sub-pixel corner refinement) and
   maps the detected ids to the markers, corner for corner.

The frames it delivers are the same :class:`~wbcf.vision.sensor.StereoFrame` objects, at the
same rate and latency, so every controller takes them unchanged. A marker that is not
detected in an image, or detected more than once, is reported as not seen there: NaN pixels,
never a guess. The reason given (:class:`~wbcf.vision.sensor.Visibility`) is the geometric one
when the analytic model knows it (behind the camera, seen from behind, out of the image) and
``OCCLUDED`` otherwise, which here means "not detected" (hidden, too small, too oblique).

Camera axes. The pinhole camera (:mod:`wbcf.vision.camera`) looks along +z with x to the right
and y down; a MuJoCo camera looks along −z with x to the right and y up. The MuJoCo camera's
axes in the world are therefore :math:`R_w^{mj} = R_w^{C} \\, \\mathrm{diag}(1, -1, -1)`
(:data:`wbcf.markers.ROTATION_MUJOCO_TO_PINHOLE`). The intrinsics go to MuJoCo's camera model
(``resolution``, ``sensorsize``, ``focalpixel``, ``principalpixel``): MuJoCo (4.0) places the
principal point at :math:`c = (W - 1)/2 - p_x`, :math:`(H - 1)/2 - p_y` for an offset
``principalpixel`` = :math:`p` (pixel centres at integers, as in :mod:`wbcf.vision.camera`);
tests/test_vs_rendered.py checks it on rendered spheres.

The physics model is not changed: the plates and cameras live in the render copy only, and the
plates are mocap bodies posed at each marker's true pose (as the analytic sensor computes it).

Needs OpenCV: ``pip install "wbcf[render]"`` (``opencv-python-headless``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import TracebackType

import mujoco
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from wbcf.errors import ConfigurationError, NotFoundError, WbcfError
from wbcf.markers import (
    add_marker_plate,
    aruco_dictionary,
    marker_texture,
    mujoco_camera_pose,
    opencv,
    set_intrinsics,
)
from wbcf.robot import Robot
from wbcf.sim import MujocoPlant, ensure_offscreen_gl
from wbcf.vision.sensor import (
    Marker,
    MarkerSensor,
    MarkerView,
    PoseSource,
    StereoFrame,
    Visibility,
)
from wbcf.vision.stereo import StereoRig

Array = npt.NDArray[np.float64]
Image = npt.NDArray[np.uint8]

#: Prefix of every element the sensor adds to its render model.
PREFIX = "wbcf_render/"
#: Corner refinement methods of cv2.aruco, by name.
CORNER_REFINEMENTS = ("none", "subpix", "contour", "apriltag")


def _pose_to_mocap(T: pin.SE3) -> tuple[Array, Array]:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T.rotation).ravel())
    return np.array(T.translation, dtype=np.float64), quat


# ---------------------------------------------------------------------------------- sensor
class RenderedMarkerSensor(MarkerSensor):
    """Stereo observation of ArUco markers in rendered MuJoCo images.

    Frame timing (``rate``, ``latency_frames``, :meth:`update`, :meth:`reset`,
    :meth:`move_rig`) is that of :class:`~wbcf.vision.sensor.MarkerSensor`; only
    :meth:`capture` differs: it renders and detects (see the module's docstring).

    Args:
        rig: the stereo rig (intrinsics and left-to-right transform); no lens distortion
            (MuJoCo renders ideal pinholes).
        markers: the markers to observe (unique names); each is drawn as an ArUco plate whose
            black square has the marker's side.
        transform_left_to_world: the true pose of the left camera in the world (maps
            left-camera coordinates to world coordinates).
        plant: the simulated plant; its model (scene, robot, tool) is what is rendered, at the
            state of the pose source given to :meth:`capture` (its current state by default).
        rate: frame rate [Hz].
        latency_frames: whole frames between capture and delivery (≥ 0).
        marker_ids: ArUco id of each marker, by name; 0, 1, 2, ... in the given order if
            omitted.
        dictionary: predefined ArUco dictionary (:func:`aruco_dictionary`).
        cell_px: texture pixels per code cell.
        quiet_zone: white margin around each marker's black square [cells].
        plate_thickness: thickness of the printed plate [m]; its printed face is the marker's
            xy plane, the plate lies behind it (−z), with a plain backing that hides the
            print from behind.
        corner_refinement: cv2.aruco corner refinement, one of :data:`CORNER_REFINEMENTS`.
        refine_window: half-size of the sub-pixel refinement window [px] (``cv2.cornerSubPix``
            over (2w + 1)² pixels), fixed (OpenCV's scaling by the module size is switched
            off). It must stay within the black border on one side and the quiet zone on the
            other: 2 px keeps the corners within 0.4 px of the truth for markers of 25-60 px
            (see tests/test_vs_rendered.py); larger windows reach the code cells and bias them.
        emission: the print's emission (0-1), its brightness without light; each camera's
            headlight adds to it.
        clip: near and far clipping distances of the cameras [m].

    Attributes:
        model: the render model (the plant's model with the plates and the two cameras).
        marker_ids: ArUco id of each marker, by name.
        images: the last pair of rendered images (left, right), RGB, or None.

    Raises:
        ConfigurationError: OpenCV (with cv2.aruco) is missing, a camera has distortion,
            bad ids or parameters, or no offscreen OpenGL backend.
    """

    def __init__(
        self,
        rig: StereoRig,
        markers: Sequence[Marker],
        transform_left_to_world: pin.SE3,
        plant: MujocoPlant,
        *,
        rate: float = 30.0,
        latency_frames: int = 1,
        marker_ids: Mapping[str, int] | None = None,
        dictionary: str = "DICT_4X4_50",
        cell_px: int = 32,
        quiet_zone: float = 2.0,
        plate_thickness: float = 0.002,
        corner_refinement: str = "subpix",
        refine_window: int = 2,
        emission: float = 0.6,
        clip: tuple[float, float] = (0.02, 20.0),
    ) -> None:
        cv2 = opencv()
        if not isinstance(plant, MujocoPlant):
            raise ConfigurationError(
                f"plant must be a wbcf.MujocoPlant, got {type(plant).__name__}"
            )
        for side, camera in (("left", rig.left), ("right", rig.right)):
            if camera.distorted:
                raise ConfigurationError(
                    f"the {side} camera has lens distortion {camera.distortion}: MuJoCo renders "
                    "ideal pinholes; use an undistorted rig"
                )
        if corner_refinement not in CORNER_REFINEMENTS:
            raise NotFoundError(corner_refinement, CORNER_REFINEMENTS, "the corner refinements")
        if int(refine_window) != refine_window or refine_window < 1:
            raise ConfigurationError(
                f"refine_window must be an integer >= 1 px, got {refine_window!r}"
            )
        if not (math.isfinite(plate_thickness) and plate_thickness > 0.0):
            raise ConfigurationError(f"plate_thickness must be > 0 m, got {plate_thickness!r}")
        if not 0.0 <= emission <= 1.0:
            raise ConfigurationError(f"emission must be in [0, 1], got {emission!r}")
        near, far = (float(c) for c in clip)
        if not 0.0 < near < far:
            raise ConfigurationError(f"clip must be 0 < near < far [m], got {clip!r}")
        # The analytic sensor of the base class gives the frame timing and, for markers that
        # are not detected, the geometric reason (without a view-angle limit of its own).
        super().__init__(
            rig,
            markers,
            transform_left_to_world,
            rate=rate,
            latency_frames=latency_frames,
            plant=plant,
            max_view_angle=math.pi / 2,
        )
        self.plant: MujocoPlant = plant
        names = list(self.markers)
        self.marker_ids: dict[str, int] = (
            {name: i for i, name in enumerate(names)}
            if marker_ids is None
            else {str(k): int(v) for k, v in marker_ids.items()}
        )
        if set(self.marker_ids) != set(names):
            raise ConfigurationError(
                f"marker_ids must give an id to each marker {names}, got {sorted(self.marker_ids)}"
            )
        if len(set(self.marker_ids.values())) != len(names):
            raise ConfigurationError(f"marker ids must be unique, got {self.marker_ids}")
        self.dictionary = dictionary
        self._textures = {
            name: marker_texture(dictionary, self.marker_ids[name], cell_px, quiet_zone)
            for name in names
        }
        cells = int(aruco_dictionary(dictionary).markerSize) + 2  # code + black border
        self._plate_scale = (cells + 2.0 * quiet_zone) / cells
        self._name_of_id = {i: name for name, i in self.marker_ids.items()}
        self.model = self._build_model(float(plate_thickness), float(emission))
        self.model.vis.map.znear = near / self.model.stat.extent
        self.model.vis.map.zfar = far / self.model.stat.extent
        self._data = mujoco.MjData(self.model)
        self._camera_ids = tuple(
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, PREFIX + side)
            for side in ("left", "right")
        )
        self._mocap_ids = {
            name: int(
                self.model.body_mocapid[
                    mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, PREFIX + name)
                ]
            )
            for name in names
        }
        parameters = cv2.aruco.DetectorParameters()
        parameters.cornerRefinementMethod = getattr(
            cv2.aruco, f"CORNER_REFINE_{corner_refinement.upper()}"
        )
        parameters.cornerRefinementWinSize = int(refine_window)
        if hasattr(parameters, "relativeCornerRefinmentWinSize"):  # (sic), OpenCV >= 4.8:
            parameters.relativeCornerRefinmentWinSize = 1.0e3  # min(win, this × module) = win
        self._detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), parameters)
        ensure_offscreen_gl()
        visual = self.model.vis.global_
        cameras = (rig.left, rig.right)
        visual.offwidth = max(int(visual.offwidth), *(int(c.width) for c in cameras))
        visual.offheight = max(int(visual.offheight), *(int(c.height) for c in cameras))
        self._renderers = tuple(
            mujoco.Renderer(self.model, int(c.height), int(c.width)) for c in cameras
        )
        self.images: tuple[Image, Image] | None = None
        self._closed = False

    # ------------------------------------------------------------------ render model
    def _build_model(self, thickness: float, emission: float) -> mujoco.MjModel:
        """The plant's model with the marker plates (mocap bodies) and the two cameras."""
        plant_model = self.plant.model
        spec = self.plant.description.scene_spec.copy()
        for name, marker in self.markers.items():
            half = 0.5 * marker.size * self._plate_scale
            add_marker_plate(spec, PREFIX + name, self._textures[name], half, thickness, emission)
        T_world_left = self._transform_left_to_world
        T_world_right = T_world_left * self.rig.transform_left_to_right.inverse()
        for side, intrinsics, T in (
            ("left", self.rig.left, T_world_left),
            ("right", self.rig.right, T_world_right),
        ):
            pos, quat = mujoco_camera_pose(T)
            camera = spec.worldbody.add_camera(name=PREFIX + side, pos=pos, quat=quat)
            set_intrinsics(camera, intrinsics)
        model = spec.compile()
        if model.nq != plant_model.nq or model.nmocap != plant_model.nmocap + len(self.markers):
            raise WbcfError(
                "the render model's state does not match the plant's (was the plant's model "
                "compiled from plant.description.scene_spec?)"
            )
        return model

    def _place_cameras(self) -> None:
        T_world_left = self._transform_left_to_world
        T_world_right = T_world_left * self.rig.transform_left_to_right.inverse()
        for cam, T in zip(self._camera_ids, (T_world_left, T_world_right), strict=True):
            self.model.cam_pos[cam], self.model.cam_quat[cam] = mujoco_camera_pose(T)

    def _pose_scene(self, source: PoseSource) -> None:
        """Set the render data to the observed state: robot joints and marker plates."""
        d = self._data
        plant = source if isinstance(source, MujocoPlant) else self.plant
        if plant.model.nq != self.model.nq:
            raise ConfigurationError("the plant given as pose source is not the sensor's plant")
        d.qpos[:] = plant.data.qpos
        n = plant.model.nmocap
        d.mocap_pos[:n], d.mocap_quat[:n] = plant.data.mocap_pos, plant.data.mocap_quat
        if isinstance(source, Robot):
            d.qpos[self.plant.qpos_addresses] = source.q
        where = self.plant if source is None else source
        for name, marker in self.markers.items():
            k = self._mocap_ids[name]
            d.mocap_pos[k], d.mocap_quat[k] = _pose_to_mocap(marker.transform_to_world(where))
        self._place_cameras()
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)

    # ------------------------------------------------------------------ observation
    def render(self, source: PoseSource = None) -> tuple[Image, Image]:
        """Render both cameras at the observed state (see :meth:`capture` for ``source``).

        Returns:
            The (left, right) images, RGB, shape (height, width, 3), row 0 at the top.
        """
        if self._closed:
            raise WbcfError("RenderedMarkerSensor: render after close()")
        self._pose_scene(source)
        images = []
        for renderer, cam in zip(self._renderers, self._camera_ids, strict=True):
            renderer.update_scene(self._data, camera=cam)
            images.append(renderer.render().copy())
        self.images = (images[0], images[1])
        return self.images

    def detect(self, image: Image) -> dict[str, Array | None]:
        """Marker corners in one image [px], by marker name, shape (4, 2), Marker order.

        A marker not found, or found more than once, maps to None; ids of no marker of this
        sensor are ignored.
        """
        cv2 = opencv()
        gray = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        found: dict[str, list[Array]] = {name: [] for name in self.markers}
        if ids is not None:
            for c, i in zip(corners, np.asarray(ids).ravel(), strict=True):
                name = self._name_of_id.get(int(i))
                if name is not None:
                    found[name].append(np.asarray(c, dtype=np.float64).reshape(4, 2))
        return {name: hits[0] if len(hits) == 1 else None for name, hits in found.items()}

    def capture(self, t: float, source: PoseSource = None) -> StereoFrame:
        """Render and detect one image pair now (no latency, no frame timing).

        Args:
            t: simulated time, stamped on the frame [s].
            source: the state to observe: the plant (or None: the sensor's plant at its
                current state), a :class:`wbcf.Robot` (its ``q`` poses the rendered robot), or
                a mapping from marker names to world poses (as for
                :meth:`MarkerSensor.capture`; the robot is then drawn at the plant's state).
        """
        where = self.plant if source is None else source
        truth = super().capture(t, where)
        left, right = self.render(source)
        detected = (self.detect(left), self.detect(right))
        views = {}
        for name, marker in self.markers.items():
            model_view = truth[name]
            out = []
            for found, geometric in zip(
                detected,
                (model_view.visibility_left, model_view.visibility_right),
                strict=True,
            ):
                corners = found[name]
                if corners is not None:
                    out.append((corners, np.full(4, int(Visibility.SEEN))))
                else:
                    reason = np.where(
                        geometric == Visibility.SEEN, int(Visibility.OCCLUDED), geometric
                    )
                    out.append((np.full((4, 2), np.nan), reason))
            views[name] = MarkerView(
                marker=marker,
                rig=self.rig,
                pixels_left=out[0][0],
                pixels_right=out[1][0],
                visibility_left=out[0][1],
                visibility_right=out[1][1],
            )
        return StereoFrame(
            index=truth.index,
            t_capture=truth.t_capture,
            t_available=truth.t_available,
            views=views,
        )

    # ------------------------------------------------------------------ resources
    def close(self) -> None:
        """Free the GL contexts (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for renderer in self._renderers:
            renderer.close()

    def __enter__(self) -> RenderedMarkerSensor:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


__all__ = [
    "CORNER_REFINEMENTS",
    "PREFIX",
    "RenderedMarkerSensor",
]
