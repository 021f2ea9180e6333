"""Video off the control path: the loop captures states, a worker process draws them.

:class:`VideoFrames` is a frame hook of the closed loop (:class:`wbcf.loop.Hook`): at each
video period it keeps what a picture of the plant needs — the positions of every joint
(``qpos``) and of the mocap bodies — and how many frames of the video that state stands for
(the same picture repeated when the control period is longer than a frame; the video plays in
simulated real time, :math:`\\lfloor T \\cdot \\text{fps} \\rfloor + 1` frames after a
duration :math:`T`, as :class:`wbcf.sim.VideoRecorder` writes them). A worker process
(``spawn``: nothing of the parent's GL or threads is inherited) holds its own copy of the
model, computes the kinematics of each state, draws it offscreen (``mujoco.Renderer``) and
encodes it (imageio's ffmpeg, H.264) as it comes, while the simulation runs: on a machine with
two cores the simulation no longer waits for the pictures. The file is written under a
temporary name and moved to its place when complete (:func:`wbcf.outputs.atomic`); Ctrl-C in
the run still finishes the frames captured so far (the worker ignores SIGINT).

:attr:`VideoFrames.timing` tells where the time went: ``capture_s`` on the control path,
``render_s`` drawing and encoding in the workers, ``wait_s`` the run waited for them after its
last tick, ``workers`` how many drew (a second one takes half of what is left when the run
ends). The pictures are drawn with a :class:`Look` made for a software rasterizer
(:data:`SOFTWARE`: no shadows, reflections, skybox or multisampling, 14× less CPU a frame than
MuJoCo's own look on llvmpipe).

Insets: for a task graph whose controller reads cameras, each camera's view is drawn into the
top corners of the frames (:func:`compose`, :func:`inset`, also the gallery's,
apps/vision_gallery.py): at each video period the loop also keeps the markers' poses, where
each rig is (moved or not) and the corners its sensor delivered at that tick
(:class:`_InsetSource`), and the worker draws each camera's image from the same state, in a
copy of the plant's model with the markers as printed plates and a camera per view
(:class:`InsetScene`), at the inset's size (:data:`INSET_WIDTH` of the video wide: 192 × 144
of 640 × 480), with the same look. Measured on hri_tracking (two views, 640 × 480, this loaded
2-core machine): the worker 184 ms a frame instead of 135, the capture 3.2 ms a frame instead
of 0.4 (most of it the plant's acceleration stage, which the sensor's next tick needs anyway).
A graph without cameras draws and costs what it did.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco

from wbcf.errors import ConfigurationError, NotFoundError, WbcfError
from wbcf.outputs import atomic

if TYPE_CHECKING:
    from wbcf.loop import ClosedLoop, Tick


class VideoError(WbcfError):
    """The render worker failed (the message has its error)."""


class CameraNotFound(NotFoundError):
    """A camera asked for insets that the graph (or the run) does not have."""

    kind = "camera"


#: Settings of the H.264 encoder (libx264 through imageio's ffmpeg): the ``veryfast`` preset
#: encodes a frame in about a third of the default's time here, the files a little larger.
ENCODER = ("-preset", "veryfast")
#: Lossless H.264 (``-qp 0``): the same image gives the same decoded frame wherever it is in
#: a stream (large files; for tests).
LOSSLESS = ("-preset", "ultrafast", "-qp", "0")


@dataclass(frozen=True)
class Look:
    """How a video's pictures are drawn (what the rasterizer does per frame) and encoded.

    Without a GPU (EGL on Mesa's llvmpipe, or OSMesa) every pixel costs CPU time; the defaults
    (:data:`SOFTWARE`) are the cheapest measured that still show the robot, the tool and the
    workpiece clearly (bench/bench_render.py ``--looks``, the peg-in-hole scene at 640 × 480,
    CPU time per frame on this 2-core machine: MuJoCo's own look 274 ms, no multisampling
    180 ms, no shadows either 30 ms, no reflections either 20 ms): no shadows, no reflection of
    the floor, no skybox, no multisampling. With ``shadows=True`` the map is 1024² (51 ms a
    frame; MuJoCo's is 4096²).

    Attributes:
        shadows: the lights cast shadows (MuJoCo's ``mjRND_SHADOW``).
        shadow_size: the shadow map's side [px] (``visual/quality/shadowsize``).
        reflections: reflective materials mirror the scene (``mjRND_REFLECTION``: one more
            pass of the whole scene per reflecting geom).
        skybox: the skybox texture, if the model has one (``mjRND_SKYBOX``).
        samples: multisampling of the offscreen buffer (``visual/quality/offsamples``; 0: none).
        encoder: ffmpeg's output options for libx264 (:data:`ENCODER`: imageio's quality, CRF
            25; with ``-qp`` or ``-crf`` among them, that quality instead; :data:`LOSSLESS`).
    """

    shadows: bool = False
    shadow_size: int = 1024
    reflections: bool = False
    skybox: bool = False
    samples: int = 0
    encoder: tuple[str, ...] = ENCODER

    def prepare(self, model: mujoco.MjModel, width: int, height: int) -> None:
        """Set what the GL context reads from the model when it is made (its offscreen
        buffer's size and samples, the shadow map's size): ``model`` must be the renderer's
        own copy (the plant's model stays as it is)."""
        visual = model.vis
        visual.global_.offwidth = max(int(visual.global_.offwidth), width)
        visual.global_.offheight = max(int(visual.global_.offheight), height)
        visual.quality.shadowsize = int(self.shadow_size)
        visual.quality.offsamples = int(self.samples)

    def apply(self, scene: mujoco.MjvScene) -> None:
        """Set the rendering flags of a renderer's scene (kept from frame to frame)."""
        flags = scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.reflections)
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = int(self.skybox)

    def renderer(self, model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
        """A ``mujoco.Renderer`` of ``width`` × ``height`` drawing with this look, on a copy of
        ``model`` (its visual settings are changed, nothing else)."""
        import copy

        own = copy.copy(model)
        self.prepare(own, width, height)
        renderer = mujoco.Renderer(own, height, width)
        self.apply(renderer.scene)
        # a first picture, thrown away: a fresh context draws its first one a little apart
        # (the floor's horizon) and slower; the workers draw it while they wait
        data = mujoco.MjData(own)
        mujoco.mj_kinematics(own, data)
        mujoco.mj_camlight(own, data)
        renderer.update_scene(data)
        renderer.render()
        return renderer


#: The look of videos: cheap for a software rasterizer (see :class:`Look`).
SOFTWARE = Look()
#: MuJoCo's own look (4096² shadow map, reflections, skybox, 4× multisampling).
FULL = Look(shadows=True, shadow_size=4096, reflections=True, skybox=True, samples=4)


def camera_id(model: mujoco.MjModel, camera: str | int | None) -> int:
    """A camera of the model by name or id (-1: MuJoCo's free camera, for None).

    Raises:
        NotFoundError: not a camera of the model (the message lists them).
    """
    names = [model.camera(i).name for i in range(model.ncam)]
    if camera is None:
        return -1
    if isinstance(camera, str):
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            raise NotFoundError(camera, names, where="the plant's cameras")
        return int(cam)
    if not -1 <= int(camera) < model.ncam:
        raise NotFoundError(str(camera), names, where="the plant's cameras")
    return int(camera)


# ------------------------------------------------------------------------------ insets
#: Colours (RGB) of the corners found, per marker (any other marker: :data:`OTHER_CORNERS`),
#: and of recorded ones (a demonstration's).
CORNER_COLOURS = {"tool": (230, 40, 40), "hand": (255, 210, 0)}
OTHER_CORNERS = (255, 0, 255)
RECORDED = (0, 230, 255)
#: An inset's frame, each side [px]: a white border of 3 and a dark outline of 1.
INSET_BORDER = 4
#: Space between the insets, and between them and the picture's edges [px].
MARGIN = 10
#: An inset's width in a video, as a fraction of the video's (192 px of 640: two side by side
#: in the top corners leave the middle of the scene free). Smaller when more rows are needed.
INSET_WIDTH = 0.3
#: Near and far clipping of the inset cameras [m] (as the rendered sensor's).
INSET_CLIP = (0.02, 20.0)
#: Prefix of what the inset model adds to the plant's (plates, cameras).
INSET_PREFIX = "wbcf_video/"


def _quad(image: Any, corners: Any, colour: tuple[int, int, int], width: int) -> None:
    """A marker's four corners, joined, a dot on each (nothing if any is not finite)."""
    import cv2
    import numpy as np

    if corners is None or not np.all(np.isfinite(corners)):
        return
    points = np.round(corners).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(image, [points], True, colour, width, cv2.LINE_AA)
    for p in points[:, 0]:
        cv2.circle(image, (int(p[0]), int(p[1])), width + 2, colour, -1, cv2.LINE_AA)


def _label(image: Any, text: str, x: int, y: int, scale: float = 0.5) -> None:
    """White text on a dark box, its top-left corner at (x, y)."""
    import cv2

    font = cv2.FONT_HERSHEY_SIMPLEX
    (w, h), base = cv2.getTextSize(text, font, scale, 1)
    cv2.rectangle(image, (x, y), (x + w + 8, y + h + base + 6), (25, 25, 30), -1)
    cv2.putText(image, text, (x + 4, y + h + 3), font, scale, (255, 255, 255), 1, cv2.LINE_AA)


def inset(
    image: Any,
    found: Mapping[str, Any],
    label: str,
    recorded: Any = None,
    loupe: int = 120,
    scale: float = 0.45,
) -> Any:
    """A camera image scaled by ``scale``, the corners found (by marker, in the image's pixels
    before scaling; :data:`CORNER_COLOURS`) and the recorded ones drawn, labelled, framed by a
    white border and a dark outline (:data:`INSET_BORDER`); in its bottom-right corner a loupe
    (``loupe`` px square, 0: none): the image about the markers found (at full scale, or less
    when they are far apart)."""
    import cv2
    import numpy as np

    picture = np.ascontiguousarray(image.copy())
    if recorded is not None:
        _quad(picture, recorded, RECORDED, 4)
    for name, corners in found.items():
        _quad(picture, corners, CORNER_COLOURS.get(name, OTHER_CORNERS), 2)
    h, w = picture.shape[:2]
    small = picture
    if scale != 1.0:
        small = cv2.resize(
            picture, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA
        )
    seen = [c for c in found.values() if c is not None and np.all(np.isfinite(c))]
    if seen and loupe:  # a square about every marker found, 30 px around them
        points = np.vstack(seen)
        side = int(min(max(np.ptp(points, axis=0).max() + 60, loupe), h, w))
        cu, cv = points.min(axis=0) + 0.5 * np.ptp(points, axis=0)
        x0 = int(np.clip(round(cu) - side // 2, 0, w - side))
        y0 = int(np.clip(round(cv) - side // 2, 0, h - side))
        crop = picture[y0 : y0 + side, x0 : x0 + side]
        zoom = cv2.resize(crop, (loupe, loupe), interpolation=cv2.INTER_AREA)
        zoom = cv2.copyMakeBorder(zoom, 2, 0, 2, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))
        sh, sw = small.shape[:2]
        small[sh - zoom.shape[0] :, sw - zoom.shape[1] :] = zoom
    _label(small, label, 0, 0, 0.42)
    framed = cv2.copyMakeBorder(small, 3, 3, 3, 3, cv2.BORDER_CONSTANT, value=(255, 255, 255))
    outlined = cv2.copyMakeBorder(framed, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=(30, 30, 30))
    return np.asarray(outlined, dtype=np.uint8)


def inset_boxes(
    sizes: Sequence[tuple[int, int]], width: int, height: int
) -> list[tuple[int, int, int, int]]:
    """Where :func:`compose` puts insets of these sizes (width, height) in a picture of
    ``width`` × ``height``: (x, y, width, height) each, the first in the top-left corner, the
    next in the top-right, then down the sides (a row as high as its higher inset),
    :data:`MARGIN` apart and from the edges.

    Raises:
        ValueError: they do not fit.
    """
    boxes = []
    y = MARGIN
    for row in range(0, len(sizes), 2):
        pair = sizes[row : row + 2]
        for right, (w, h) in enumerate(pair):
            x = width - MARGIN - w if right else MARGIN
            if y + h > height or x < 0 or (right and x < MARGIN + pair[0][0]):
                raise ValueError("the insets do not fit the picture")
            boxes.append((x, y, w, h))
        y += max(h for _, h in pair) + MARGIN
    return boxes


def compose(scene: Any, insets: Sequence[Any], caption: Sequence[str] = ()) -> tuple[Any, list]:
    """The scene with the insets in its top corners (see :func:`inset_boxes`) and the
    caption's lines at the bottom left; and each inset's box (x, y, width, height)."""
    import numpy as np

    canvas = np.ascontiguousarray(scene.copy())
    sizes = [(int(p.shape[1]), int(p.shape[0])) for p in insets]
    boxes = inset_boxes(sizes, canvas.shape[1], canvas.shape[0])
    for picture, (x, y, w, h) in zip(insets, boxes, strict=True):
        canvas[y : y + h, x : x + w] = picture
    for i, line in enumerate(reversed(caption)):
        _label(canvas, line, MARGIN, canvas.shape[0] - MARGIN - 22 - 24 * i, 0.5)
    return canvas, boxes


def inset_cameras(vision: Any, asked: bool | Sequence[str] = True) -> list[str]:
    """The cameras whose views a video of a run insets.

    Args:
        vision: the graph's cameras and markers (``graph.vision``, a
            :class:`wbcf.graph.vision.VisionSpec`), or None (no cameras).
        asked: True: every camera of the graph (none if it has none, or without OpenCV,
            which draws the insets: a warning says so); False: none; names: those cameras
            (none given: every camera, and the graph must have one).

    Raises:
        NotFoundError: a name that is not a camera of the graph (the message lists them).
        ConfigurationError: insets asked of a graph without cameras, or without OpenCV.
    """
    cameras = [] if vision is None else list(vision.cameras)
    if asked is False:
        return []
    explicit = asked is not True
    names = cameras if asked is True or not list(asked) else [str(n) for n in asked]
    if explicit and not cameras:
        raise ConfigurationError(
            "insets asked, but the graph has no cameras the controller reads (no 'cameras:' "
            "section): the valid cameras are none; record the video without insets"
        )
    for name in names:
        if name not in cameras:
            raise CameraNotFound(name, cameras, where="the graph's cameras (insets)")
    if names:
        try:
            import cv2  # noqa: F401
        except ImportError:
            hint = 'the insets need OpenCV: pip install "wbcf[render]"'
            if explicit:
                raise ConfigurationError(hint) from None
            import warnings

            warnings.warn(f"{hint}; the video has no insets", stacklevel=2)
            return []
    return list(dict.fromkeys(names))


@dataclass(frozen=True)
class InsetView:
    """One camera image inset in a video.

    Attributes:
        rig: the graph's camera (a stereo rig or an orthogonal one).
        index: the view of the rig (0 left, 1 right; an orthogonal rig's camera k).
        label: what the inset says (``rig: left camera``).
        camera: its camera in :attr:`InsetScene.model`.
        size: the inset image's width and height [px] (the camera's image scaled).
        scale: inset pixels per camera pixel, along u and v.
    """

    rig: str
    index: int
    label: str
    camera: int
    size: tuple[int, int]
    scale: tuple[float, float]


@dataclass(frozen=True)
class InsetScene:
    """What a render worker needs to draw a video's insets.

    Attributes:
        model: the plant's model, the markers added as printed ArUco plates (mocap bodies
            after the plant's, ids 0, 1, ... in the markers' order, as the rendered sensor
            prints them) and a camera for each view (its intrinsics; posed at each frame).
        views: the insets, in the order they are composed.
        markers: the markers' names, in order.
        plates: the plates' mocap indices, in the markers' order.
        boxes: each inset's box in the video's frames (x, y, width, height).
    """

    model: mujoco.MjModel
    views: tuple[InsetView, ...]
    markers: tuple[str, ...]
    plates: tuple[int, ...]
    boxes: tuple[tuple[int, int, int, int], ...]


def _inset_model(plant: Any, markers: Sequence[Any], cameras: Sequence[tuple[str, Any]]) -> Any:
    """The plant's scene with a plate per marker and the cameras (name, PinholeCamera)."""
    from wbcf.markers import (
        add_marker_plate,
        aruco_dictionary,
        marker_texture,
        set_intrinsics,
    )

    spec = plant.description.scene_spec.copy()
    dictionary = "DICT_4X4_50"
    cells = int(aruco_dictionary(dictionary).markerSize) + 2  # code + black border
    quiet, thickness = 2.0, 0.002  # as the rendered sensor's plates
    for i, marker in enumerate(markers):
        half = 0.5 * marker.size * (cells + 2.0 * quiet) / cells
        texture = marker_texture(dictionary, i, 32, quiet)
        add_marker_plate(spec, INSET_PREFIX + marker.name, texture, half, thickness, 0.6)
    for name, pinhole in cameras:
        set_intrinsics(spec.worldbody.add_camera(name=INSET_PREFIX + name), pinhole)
    model = spec.compile()
    if model.nq != plant.model.nq or model.nmocap != plant.model.nmocap + len(markers):
        raise WbcfError("the inset model's state does not match the plant's")
    near, far = INSET_CLIP
    model.vis.map.znear = near / model.stat.extent
    model.vis.map.zfar = far / model.stat.extent
    return model


class _InsetSource:
    """The run's side of the insets: the :class:`InsetScene` of the run's cameras, and at each
    frame what changes — the markers' poses, each view's camera pose (a rig may be moved) and
    the corners the sensor found, in the frame the controller has at that tick (captured
    ``latency`` frames earlier: on a moving marker they trail its plate a little)."""

    def __init__(self, vision: Any, plant: Any, names: Sequence[str], size: tuple[int, int]):
        import numpy as np

        self.vision, self.plant, self.names = vision, plant, list(names)
        views: list[tuple[str, int, str, Any]] = []  # rig, index, label, PinholeCamera
        for name in self.names:
            if name in vision.orthogonal:
                for k, pinhole in enumerate(vision.orthogonal[name].cameras):
                    views.append((name, k, f"{name}: camera {k + 1}", pinhole))
            else:
                rig = vision.rigs[name]
                views.append((name, 0, f"{name}: left camera", rig.left))
                views.append((name, 1, f"{name}: right camera", rig.right))
        markers = list(vision.markers.values())
        model = _inset_model(
            plant, markers, [(f"{rig}/{k}", pinhole) for rig, k, _, pinhole in views]
        )
        width, height = size
        aspect = max(float(p.height) / float(p.width) for *_, p in views)
        rows = math.ceil(len(views) / 2)
        iw = round(INSET_WIDTH * width)
        while iw >= 16 and (
            MARGIN + rows * (round(iw * aspect) + 2 * INSET_BORDER + MARGIN) > height
        ):
            iw -= 2
        if iw < 16:
            raise ConfigurationError(
                f"{len(views)} camera views do not fit as insets in a {width}x{height} video"
            )
        made = []
        for rig_name, k, label, pinhole in views:
            w, h = iw, round(iw * float(pinhole.height) / float(pinhole.width))
            camera = mujoco.mj_name2id(
                model, mujoco.mjtObj.mjOBJ_CAMERA, f"{INSET_PREFIX}{rig_name}/{k}"
            )
            made.append(
                InsetView(
                    rig_name, k, label, int(camera), (w, h), (w / pinhole.width, h / pinhole.height)
                )
            )
        framed = [(w + 2 * INSET_BORDER, h + 2 * INSET_BORDER) for w, h in (v.size for v in made)]
        plates = tuple(int(model.body(INSET_PREFIX + m.name).mocapid[0]) for m in markers)
        self.scene = InsetScene(
            model,
            tuple(made),
            tuple(m.name for m in markers),
            plates,
            tuple(inset_boxes(framed, width, height)),
        )
        self._nan = np.full((len(markers), 4, 2), np.nan)

    def capture(self) -> tuple[Any, ...]:
        """What the insets of the plant's current state need: the plates' positions and
        quaternions, the view cameras' (MuJoCo's camera axes), the corners found in each view
        (views × markers × 4 × 2 [px], NaN where not found)."""
        import numpy as np

        from wbcf.markers import mujoco_camera_pose

        vision, plant, scene = self.vision, self.plant, self.scene
        q = plant.data.qpos[plant.qpos_addresses]
        # the markers' poses as the sensor takes them (a robot frame, a scene body, a path)
        poses = vision.marker_poses(plant.time, q)
        plate_pos = np.array([poses[m].translation for m in scene.markers])
        plate_quat = np.empty((len(scene.markers), 4))
        for i, m in enumerate(scene.markers):
            mujoco.mju_mat2Quat(plate_quat[i], np.ascontiguousarray(poses[m].rotation).ravel())
        cam_pos = np.empty((len(scene.views), 3))
        cam_quat = np.empty((len(scene.views), 4))
        corners = np.full((len(scene.views), len(scene.markers), 4, 2), np.nan)
        for v, view in enumerate(scene.views):
            if view.rig in vision.orthogonal:
                T = vision.orthogonal[view.rig].poses[view.index]
            else:
                T = vision.sensors[view.rig].transform_left_to_world
                if view.index == 1:
                    T = T * vision.rigs[view.rig].transform_left_to_right.inverse()
            cam_pos[v], cam_quat[v] = mujoco_camera_pose(T)
            frame = vision.frames.get(view.rig)
            if frame is None:
                continue
            for j, m in enumerate(scene.markers):
                seen = frame.views.get(m)
                if seen is None:
                    continue
                if view.rig in vision.orthogonal:
                    pixels = seen.pixels[view.index] if view.index < len(seen.pixels) else None
                else:
                    pixels = seen.pixels_left if view.index == 0 else seen.pixels_right
                if pixels is not None:
                    corners[v, j] = pixels
        return plate_pos, plate_quat, cam_pos, cam_quat, corners


class _InsetDrawer:
    """The worker's side: draws the insets of a state into its scene picture."""

    def __init__(self, scene: InsetScene, look: Look) -> None:
        self.scene = scene
        self.model = scene.model
        self.data = mujoco.MjData(self.model)
        self.renderers = {v.size: look.renderer(self.model, *v.size) for v in scene.views}

    def images(self, qpos: Any, mocap_pos: Any, mocap_quat: Any, overlay: Any) -> list[Any]:
        """Each view's camera image at the state (before the insets' drawing)."""
        m, d = self.model, self.data
        plate_pos, plate_quat, cam_pos, cam_quat, _ = overlay
        d.qpos[:] = qpos
        n = len(mocap_pos)
        d.mocap_pos[:n], d.mocap_quat[:n] = mocap_pos, mocap_quat
        plates = list(self.scene.plates)
        d.mocap_pos[plates], d.mocap_quat[plates] = plate_pos, plate_quat
        for view, pos, quat in zip(self.scene.views, cam_pos, cam_quat, strict=True):
            m.cam_pos[view.camera], m.cam_quat[view.camera] = pos, quat
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_camlight(m, d)
        mujoco.mj_tendon(m, d)
        out = []
        for view in self.scene.views:
            renderer = self.renderers[view.size]
            renderer.update_scene(d, camera=view.camera)
            out.append(renderer.render())
        return out

    def draw(self, picture: Any, qpos: Any, mocap_pos: Any, mocap_quat: Any, overlay: Any) -> Any:
        """The scene's picture with each view inset, the corners found drawn on it."""
        corners = overlay[4]
        insets = []
        images = self.images(qpos, mocap_pos, mocap_quat, overlay)
        for v, (view, image) in enumerate(zip(self.scene.views, images, strict=True)):
            sx, sy = view.scale
            found = {  # camera pixels to the inset's (pixel centres at integers)
                name: (corners[v, j] + 0.5) * (sx, sy) - 0.5
                for j, name in enumerate(self.scene.markers)
            }
            insets.append(inset(image, found, view.label, loupe=0, scale=1.0))
        return compose(picture, insets)[0]

    def close(self) -> None:
        for renderer in self.renderers.values():
            renderer.close()


#: The wall time [s] a second worker takes to start drawing (spawn, imports, GL context), as
#: measured here: counted against a split when the second worker is not ready yet (it starts
#: with the run and is ready after that long).
SPAWN_S = 1.5
#: The fewest states worth a second worker.
MIN_SPLIT = 20


class _Orphaned(Exception):
    """The run's process is gone: the worker ends without finishing its file."""


def _next(states: Any) -> Any:
    """The next state of the queue; :class:`_Orphaned` if the run's process died."""
    import queue

    while True:
        try:
            return states.get(timeout=1.0)
        except queue.Empty:
            parent = multiprocessing.parent_process()
            if parent is not None and not parent.is_alive():
                raise _Orphaned from None


def writer(path: str | os.PathLike[str], fps: float, encoder: tuple[str, ...] = ENCODER) -> Any:
    """imageio's H.264 writer of a video file with ffmpeg's output options ``encoder`` (see
    :attr:`Look.encoder`)."""
    import imageio.v2 as imageio

    own_quality = "-qp" in encoder or "-crf" in encoder
    return imageio.get_writer(
        str(path),
        format="FFMPEG",
        fps=fps,
        macro_block_size=2,
        quality=None if own_quality else 5,
        output_params=list(encoder),
    )


def _render(
    model: mujoco.MjModel,
    path: str,
    fps: float,
    size: tuple[int, int],
    camera: int,
    look: Look,
    insets: InsetScene | None,
    states: Any,
    done: Any,
    shared: Any,
) -> None:
    """A worker: draw and encode each state of ``states`` (index, qpos, mocap_pos, mocap_quat,
    repeat, overlay: what the insets need, or None) until None, skipping those at or after
    index ``shared[1]`` (another worker's); ``shared[0]`` counts the states drawn,
    ``shared[2]`` the time drawing them, ``shared[3]`` is 1 once the worker is ready to draw
    (its GL context and encoder made). Then send ``{"frames", "render_s"}`` (or
    ``{"error"}``) on ``done``."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the run's: it finishes the video
    # llvmpipe rasterizes on as many threads as there are cores: one here, so that a worker
    # takes one core and leaves the other to the simulation (after the run, two workers, two
    # cores); read when the GL context is made, below (a value set by the user is kept)
    os.environ.setdefault("LP_NUM_THREADS", "1")
    frames, busy = 0, 0.0
    try:
        width, height = size
        data = mujoco.MjData(model)
        renderer = look.renderer(model, width, height)
        drawer = None if insets is None else _InsetDrawer(insets, look)
        out = writer(path, fps, look.encoder)
        with shared.get_lock():
            shared[3] = 1.0
        try:
            while (state := _next(states)) is not None:
                index, qpos, mocap_pos, mocap_quat, repeat, overlay = state
                with shared.get_lock():
                    if index >= shared[1]:
                        continue
                start = time.perf_counter()
                data.qpos[:] = qpos
                data.mocap_pos[:] = mocap_pos
                data.mocap_quat[:] = mocap_quat
                # what a picture needs (mj_forward also collides and solves: not drawn)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_comPos(model, data)
                mujoco.mj_camlight(model, data)
                mujoco.mj_tendon(model, data)
                renderer.update_scene(data, camera=camera)
                image = renderer.render()
                if drawer is not None:
                    image = drawer.draw(image, qpos, mocap_pos, mocap_quat, overlay)
                for _ in range(repeat):
                    out.append_data(image)
                frames += repeat
                busy += time.perf_counter() - start
                with shared.get_lock():
                    shared[0], shared[2] = index + 1, busy
        finally:
            out.close()
            renderer.close()
            if drawer is not None:
                drawer.close()
    except _Orphaned:
        Path(path).unlink(missing_ok=True)
        return
    except Exception as error:  # the parent raises it as a VideoError
        done.send({"error": f"{type(error).__name__}: {error}", "frames": frames})
        return
    done.send({"frames": frames, "render_s": busy})


def concatenate(parts: list[Path], path: Path) -> None:
    """Join H.264 mp4 files of the same encoder settings into ``path``, without re-encoding
    (ffmpeg's concat demuxer, streams copied)."""
    import subprocess

    import imageio_ffmpeg

    listing = path.with_suffix(".txt")
    listing.write_text("".join(f"file '{p.resolve()}'\n" for p in parts))
    try:
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-v", "error", "-f", "concat"]
        command += ["-safe", "0", "-i", str(listing), "-c", "copy", str(path)]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise VideoError(f"video {path}: joining its parts failed: {done.stderr.strip()}")
    finally:
        listing.unlink(missing_ok=True)


class _Worker:
    """A render worker process, its state queue and its report pipe."""

    def __init__(self, args: tuple[Any, ...], path: Path, shared: Any) -> None:
        context = multiprocessing.get_context("spawn")
        self.path, self.shared = path, shared  # kept: the child reads it after the start
        self.states = context.Queue()
        self.done, done = context.Pipe(duplex=False)
        self.process = context.Process(
            target=_render,
            args=(*args[:1], str(path), *args[1:], self.states, done, shared),
            name="wbcf-video",
            daemon=True,
        )
        self.process.start()
        done.close()

    def report(self) -> dict[str, Any]:
        """Its report, once its states are drawn (None sent), and the process joined."""
        report: dict[str, Any] = {"error": "the render worker ended without a report"}
        try:
            report = self.done.recv()  # EOF if the worker died: its end of the pipe closed
        except EOFError:
            pass
        self.process.join()
        self.states.close()
        self.done.close()
        return report


class VideoFrames:
    """An mp4 of a closed-loop run, drawn in a worker process (see the module docstring): a
    hook of :class:`wbcf.loop.ClosedLoop` (its ``start``, ``frame`` and ``finish``).

    When the run ends before the worker has drawn what was captured (a software rasterizer
    draws slower than the loop simulates), a second worker draws the second half of the rest
    into a second file while the first finishes the first half, and the two files are joined
    (without re-encoding): the core the loop ran on is no longer idle. The second worker starts
    with the run (its spawn, imports and GL context off the end's critical path) and waits; it
    is given states only when that saves time (:data:`MIN_SPLIT` states or more, after
    :data:`SPAWN_S` if it is not ready yet).

    Args:
        path: the file (``.mp4``); its folder is created if needed.
        camera: a camera name or id of the plant's model, or None for MuJoCo's free camera.
        fps: frame rate [1/s].
        width, height: image size [px], even.
        look: how the pictures are drawn (:class:`Look`; default :data:`SOFTWARE`).
        workers: at most this many workers (1: never a second one).
        insets: cameras of the run's graph (see :func:`inset_cameras`) whose views are
            inset in the frames' top corners: each camera's images drawn with the same look
            from the same state (the rig where the sensor has it, the markers as printed
            plates), :data:`INSET_WIDTH` of the video wide, the corners the run's sensor found
            in the frame the controller had at that tick drawn over them, each labelled
            (``rig: left camera``). The loop must have the graph's vision hook
            (:class:`wbcf.graph.vision.VisionRuntime`). Empty: no insets (the pictures and
            their cost as without cameras).

    Attributes:
        frames: frames captured so far (repeats included).
        captured: the states sent to the workers, in order: (index, qpos, mocap_pos,
            mocap_quat, repeat, overlay: what the insets need, or None).
        insets_drawn: the insets' views (:class:`InsetView`) and boxes in the frames
            (x, y, width, height), by label, once the run has started (empty without).
        timing: ``capture_s``, ``render_s`` (both workers' drawing and encoding), ``wait_s``
            [s] (see the module docstring), and ``workers`` (1 or 2), after the run.

    Raises:
        ConfigurationError: bad fps, size or workers, or (at the run's start) no offscreen GL
            backend.
        NotFoundError: ``camera`` is not a camera of the model (at the run's start).
        VideoError: a worker failed (at the run's end).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        camera: str | int | None = None,
        fps: float = 30,
        width: int = 640,
        height: int = 480,
        look: Look | None = None,
        workers: int = 2,
        insets: Sequence[str] = (),
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ConfigurationError(f"fps must be finite and > 0, got {fps!r}")
        for name, value in (("width", width), ("height", height)):
            if int(value) != value or value <= 0 or value % 2:
                raise ConfigurationError(f"{name} must be a positive even integer, got {value!r}")
        if workers not in (1, 2):
            raise ConfigurationError(f"workers must be 1 or 2, got {workers!r}")
        self.path, self.camera, self.fps = Path(path), camera, float(fps)
        self.size = (int(width), int(height))
        self.look = SOFTWARE if look is None else look
        self.workers = workers
        self.insets = [str(name) for name in insets]
        self.insets_drawn: dict[str, tuple[InsetView, tuple[int, int, int, int]]] = {}
        self.frames = 0
        self.timing = {"capture_s": 0.0, "render_s": 0.0, "wait_s": 0.0, "workers": 1.0}
        self._worker: _Worker | None = None
        self._spare: _Worker | None = None  # the second worker, started with the first
        self._args: tuple[Any, ...] = ()
        self._shared: Any = None
        self.captured: list[tuple[Any, ...]] = []
        self._source: _InsetSource | None = None
        self._file: Any = None
        self._plant: Any = None
        self._t0 = 0.0

    def start(self, loop: ClosedLoop) -> str | None:
        """Start the worker and capture the first frame: the state the run starts from."""
        from wbcf.gl import ensure_offscreen_gl

        plant = loop.plant
        camera = camera_id(plant.model, self.camera)
        ensure_offscreen_gl()  # in the parent: the worker inherits MUJOCO_GL; errors come now
        self._source = self._insets(loop) if self.insets else None
        scene = None if self._source is None else self._source.scene
        if scene is not None:
            self.insets_drawn = {
                v.label: (v, box) for v, box in zip(scene.views, scene.boxes, strict=True)
            }
        self._file = atomic(self.path)
        tmp = self._file.__enter__()
        context = multiprocessing.get_context("spawn")
        self._shared = context.Array("d", [0.0, math.inf, 0.0, 0.0])  # see _render
        self._args = (plant.model, self.fps, self.size, camera, self.look, scene)
        self.captured = []
        self._worker = _Worker(self._args, tmp, self._shared)
        if self.workers == 2 and (os.cpu_count() or 1) >= 2:  # ready when the run ends
            own = context.Array("d", [0.0, math.inf, 0.0, 0.0])
            self._spare = _Worker(self._args, tmp.with_name(tmp.stem + ".2.mp4"), own)
        self._plant, self._t0 = plant, plant.time
        self._capture()
        return None

    def _insets(self, loop: ClosedLoop) -> _InsetSource:
        """The insets' source: the loop's vision hook must have every camera asked."""
        import importlib

        # by name: a plain import here closes an import cycle through wbcf.graph in which mypy
        # loses the type of a task's attribute (wbcf/graph/vision.py, has-type)
        VisionRuntime = importlib.import_module("wbcf.graph.vision").VisionRuntime

        vision = next((h for h in loop.hooks if isinstance(h, VisionRuntime)), None)
        cameras = [] if vision is None else list(vision.sensors)
        if vision is None:
            raise ConfigurationError(
                f"insets of {self.insets}: the run has no cameras the controller reads (no "
                "vision hook in the loop); the valid cameras are none"
            )
        for name in self.insets:
            if name not in cameras:
                raise CameraNotFound(name, cameras, where="the run's cameras (insets)")
        return _InsetSource(vision, loop.plant, self.insets, self.size)

    def _capture(self) -> None:
        """Send the plant's state for every frame due since the last one."""
        plant = self._plant
        due = math.floor((plant.time - self._t0) * self.fps + 1e-6) + 1
        if due <= self.frames:
            return
        d, repeat = plant.data, due - self.frames
        overlay = None if self._source is None else self._source.capture()
        state = (len(self.captured), d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy())
        self.captured.append((*state, repeat, overlay))
        assert self._worker is not None
        self._worker.states.put((*state, repeat, overlay))
        self.frames = due

    def frame(self, tick: Tick) -> None:
        start = time.perf_counter()
        self._capture()
        self.timing["capture_s"] += time.perf_counter() - start

    def _split(self, first: _Worker, spare: _Worker) -> bool:
        """Give the spare worker the second part of what is left to draw, if it saves time
        (True); either way the spare's queue is ended."""
        shared, total = self._shared, len(self.captured)
        with spare.shared.get_lock():
            ready = spare.shared[3] > 0
        second = 0
        with shared.get_lock():
            drawn, busy = int(shared[0]), float(shared[2])
            if drawn > 0:  # a rate to go by
                per_state = busy / drawn
                # the first worker draws the first part of the rest, the spare (once ready)
                # the second
                late = 0.0 if ready else SPAWN_S / per_state
                second = int((total - drawn - late) / 2)
                if second >= MIN_SPLIT:
                    shared[1] = float(total - second)
        split = drawn > 0 and second >= MIN_SPLIT
        if split:
            for state in self.captured[total - second :]:
                spare.states.put(state)
        spare.states.put(None)
        return split

    def finish(self, loop: ClosedLoop) -> None:
        """Wait for the workers to draw what was captured, and move the file to its place."""
        if self._worker is None:
            return
        start = time.perf_counter()
        first, self._worker = self._worker, None
        spare, self._spare = self._spare, None
        first.states.put(None)
        split = spare is not None and self._split(first, spare)
        reports = [first.report()] + ([spare.report()] if spare is not None else [])
        self.timing["render_s"] = float(sum(r.get("render_s", 0.0) for r in reports))
        self.timing["workers"] = 2.0 if split else 1.0
        errors = [r["error"] for r in reports if "error" in r]
        second = spare if split else None
        try:
            if not errors and second is not None:
                joined = first.path.with_name(first.path.stem + ".joined.mp4")
                try:
                    concatenate([first.path, second.path], joined)
                    os.replace(joined, first.path)
                except VideoError as error:
                    errors.append(str(error))
                finally:
                    joined.unlink(missing_ok=True)
        finally:
            if spare is not None:
                spare.path.unlink(missing_ok=True)
        self.timing["wait_s"] = time.perf_counter() - start
        if errors:
            failure = VideoError(f"video {self.path}: {'; '.join(errors)}")
            self._file.__exit__(VideoError, failure, None)  # the temporary file is removed
            raise failure
        self._file.__exit__(None, None, None)


__all__ = [
    "CORNER_COLOURS",
    "ENCODER",
    "FULL",
    "INSET_WIDTH",
    "LOSSLESS",
    "SOFTWARE",
    "CameraNotFound",
    "InsetScene",
    "InsetView",
    "Look",
    "VideoError",
    "VideoFrames",
    "camera_id",
    "compose",
    "concatenate",
    "inset",
    "inset_boxes",
    "inset_cameras",
    "writer",
]
