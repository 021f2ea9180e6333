"""The README's pictures of the visual applications: a run's plot, and a picture of the run at
a telling moment with each camera's view inset.

    python -m wbcf.apps.vision_gallery --app teach_and_replay --seed 1 --out docs
    python -m wbcf.apps.vision_gallery --app hri_tracking --out docs

runs the application (its file in ``apps/``, unchanged) with a hook that keeps the plant's
state 30 times a second (every joint, the mocap bodies, each rig's true pose), then writes

* ``<app>_run.png``: the visual run's plot (:func:`wbcf.plots.plot_graph_run`: the position and
  rotation errors, measured and true, the visibility over time, the phases);
* ``<app>_frame.png``: the run's state at the moment (``--at``, or the application's own: the
  replay 40 % into the curve over the sphere; the person's hand closest to the robot)
  drawn from a view of the cell, with each stereo camera's image inset in a top corner,
  bordered and labelled: the rig's two images as MuJoCo renders them at that state and pose
  of the rig (the rendered sensor's, :class:`~wbcf.vision.render.RenderedMarkerSensor`), the
  corners OpenCV's ArUco detector finds in them drawn over them.

The saved run (``--work``: ``log/``, ``states.npz``, the teach recording) lets
``--compose-only`` draw the picture again without running.

The picture is drawn in a model of its own (the run's scene and robot, and what the picture
adds, none of it in the run's plant: no figure of a run can change by it): a grey-blue sky
beyond the floor; for teach_and_replay, whose replay cell is the robot alone, the room every
generated cell stands in (``apps/cell.py``: floor, light), seen by the cameras too; the
markers as printed plates, the table and sphere the demonstration was shown on (translucent:
they were there when the person taught, not in the replay, the tool's wrist 10 cm behind its
marker inside them), the tool marker's path so far (red) and the demonstration's ahead (cyan),
all geoms of group :data:`DRAWN` without contacts, which the cameras' renderers do not draw
(their images are the rendered sensor's, its own plates); for hri_tracking, a camera's
``occluder`` when the moment falls in its window, seen by the cameras as by the run's sensor.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from wbcf.loop import Hook
from wbcf.video import compose, inset

Array = npt.NDArray[np.float64]
APPS_DIR = Path(__file__).resolve().parent
#: The picture's size [px] and an inset's scale (the cameras' 640 × 480 images → 288 × 216).
WIDTH, HEIGHT, INSET_SCALE = 960, 640, 0.45
#: Geom group of what only the picture draws (the rigs' renderers show groups 0-2).
DRAWN = 3


@dataclass(frozen=True)
class View:
    """MuJoCo's free camera: the point looked at [m], distance [m], azimuth and elevation
    [deg]."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float


@dataclass
class Saved:
    """A saved run: its summary, the states kept (``Capture``), how it was run
    (``gallery.json``: app, seed, sets) and, for a teach run, its recording."""

    summary: dict[str, Any]
    states: dict[str, Array]
    settings: dict[str, Any]
    recording: Any = None

    def phase_start(self, name: str) -> float:
        return float(next(p["start_s"] for p in self.summary["phases"] if p["name"] == name))


@dataclass(frozen=True)
class GalleryApp:
    """What the gallery does for one application.

    Attributes:
        name: the application (its file ``apps/<name>.yaml``).
        frame: the frame whose path the run's plot draws.
        view: the picture's view of the cell.
        moment: the picture's time [s] in a saved run and what it shows (given the graph and
            a plant of the run's cell).
        dress: adds what the picture draws to the scene's spec (group :data:`DRAWN`, or seen
            by the cameras where the run's sensor saw it too), given the graph, a plant of the
            run's cell, the saved run and the time.
        legend: the picture's caption line.
        seed: the gallery's seed.
    """

    name: str
    frame: str
    view: View
    moment: Callable[[Saved, Any, Any], tuple[float, str]]
    dress: Callable[[Any, Any, Any, Saved, float], None]
    legend: str
    seed: int = 0


def graph_of(app: GalleryApp, sets: list[str] | None = None) -> Any:
    """The application's task graph (``sets``: ``key.path=value`` overrides)."""
    from wbcf.graph import load_graph

    return load_graph(APPS_DIR / f"{app.name}.yaml", sets=sets or [])


# ------------------------------------------------------------------------------ capture
class Capture(Hook):
    """Keeps the plant's state every ``period`` [s]: the time, every qpos, the mocap bodies'
    poses, and each camera's true left-camera pose (4 × 4: it changes when a rig is moved);
    and the run's vision runtime (a teach run's recording is cached on it)."""

    def __init__(self, period: float = 1.0 / 30.0) -> None:
        self.period = float(period)
        self.rows: dict[str, list[Array]] = {}
        self.vision: Any = None
        self._plant: Any = None
        self._next = 0.0

    def start(self, loop: Any) -> str | None:
        from wbcf.graph.vision import VisionRuntime

        self._plant = loop.plant
        self.vision = next((h for h in loop.hooks if isinstance(h, VisionRuntime)), None)
        return None

    def frame(self, tick: Any) -> None:
        d = self._plant.data
        if d.time + 1e-9 < self._next:
            return
        self._next += self.period
        row = {"t": np.array(d.time), "qpos": d.qpos, "mocap_pos": d.mocap_pos}
        row["mocap_quat"] = d.mocap_quat
        if self.vision is not None:
            for name, sensor in self.vision.sensors.items():
                row[f"rig/{name}"] = sensor.transform_left_to_world.homogeneous
        for key, value in row.items():
            self.rows.setdefault(key, []).append(np.array(value, dtype=float))

    def arrays(self) -> dict[str, Array]:
        return {key: np.asarray(values) for key, values in self.rows.items()}

    def recording(self) -> Any:
        cache = getattr(self.vision, "teach_recordings", {})
        return next(iter(cache.values()), None)


def run(
    app: GalleryApp,
    seed: int,
    out: Path,
    work: Path,
    sets: list[str] | None = None,
    video: Path | None = None,
    score: bool = True,
) -> Any:
    """Run the application, write its plot, save what the picture needs into ``work`` (the
    run's log, the states kept, the seed and overrides, a teach run's recording); without
    ``score``, the application's metrics are not computed (a run too short for them)."""
    from wbcf.graph.runner import GraphRunner
    from wbcf.loop import save_arrays
    from wbcf.plots import plot_graph_run

    graph = graph_of(app, sets)
    if not score:
        graph.metrics = None
    runner = GraphRunner(graph, seed=seed)
    capture = Capture()
    result = runner.run(video=video, hooks=[capture])
    print(result.outcome, result.reason, json.dumps(result.metrics))
    plot = plot_graph_run(result, runner.robot, out / f"{app.name}_run.png", app.frame)
    _small_png(plot, colours=64)  # a plot's few colours and their antialiasing
    result.save(work / "log")
    settings = {"app": app.name, "seed": seed, "sets": list(sets or [])}
    (work / "gallery.json").write_text(json.dumps(settings, indent=2))
    save_arrays(work / "states.npz", capture.arrays())
    taught = capture.recording()
    if taught is not None:
        taught.save(work / "recording.npz")
    return result


def load(work: Path) -> Saved:
    from wbcf.vision.recording import Recording

    if not (work / "gallery.json").exists():
        raise SystemExit(f"{work}: no saved run (run without --compose-only first)")
    with np.load(work / "states.npz") as data:
        states = {key: data[key] for key in data.files}
    recorded = work / "recording.npz"
    return Saved(
        json.loads((work / "log" / "summary.json").read_text()),
        states,
        json.loads((work / "gallery.json").read_text()),
        Recording.load(recorded) if recorded.exists() else None,
    )


# ------------------------------------------------------------------------------ picture
def _plant(graph: Any, scene: Any) -> Any:
    """A plant of the graph's robot and tool in ``scene`` (a spec)."""
    from wbcf.description import Description
    from wbcf.sim import MujocoPlant

    description = Description(graph.robot, tool=graph.tool, scene=scene)
    return MujocoPlant(description, control_dt=graph.control_dt, physics_dt=graph.physics_dt)


def _scene_spec(graph: Any, seed: int) -> Any:
    """The run's scene as a spec (the room alone if the application has no scene)."""
    import mujoco

    from wbcf.apps.cell import FLOOR_ASSETS, ROOM

    xml = graph.scene_for(seed)
    if xml is None:
        xml = f"<mujoco><asset>\n{FLOOR_ASSETS}\n</asset><worldbody>\n{ROOM}\n</worldbody></mujoco>"
    spec = mujoco.MjSpec.from_string(xml)
    if not any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        spec.add_texture(  # a wall's grey-blue beyond the floor, not the void's black
            name="gallery/sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
            rgb1=[0.55, 0.6, 0.68],
            rgb2=[0.2, 0.22, 0.26],
            width=256,
            height=256,
        )
    return spec


def _pose(
    plant: Any, states: dict[str, Array], k: int, plates: dict[int, Any] | None = None
) -> None:
    """The plant at the k-th state kept, and the drawn marker plates (``plates``: marker by
    mocap index) where their frames put them."""
    import mujoco

    d = plant.data
    d.qpos[:] = states["qpos"][k]
    d.qvel[:] = 0.0
    n = states["mocap_pos"].shape[1] if "mocap_pos" in states else 0
    d.mocap_pos[:n] = states["mocap_pos"][k]
    d.mocap_quat[:n] = states["mocap_quat"][k]
    mujoco.mj_forward(plant.model, d)
    if plates:
        for index, marker in plates.items():
            T = marker.transform_to_world(plant)
            d.mocap_pos[index] = T.translation
            mujoco.mju_mat2Quat(d.mocap_quat[index], np.ascontiguousarray(T.rotation).ravel())
        mujoco.mj_forward(plant.model, d)


def _markers(graph: Any) -> list[Any]:
    from wbcf.vision import Marker

    return [
        Marker(name, m.size, m.frame or m.body, m.placement)
        for name, m in graph.vision.markers.items()
    ]


def _add_plates(spec: Any, graph: Any) -> None:
    """The graph's markers as printed plates (mocap bodies ``gallery/<marker>``, drawn only),
    the ids the rendered sensor gives them (0, 1, ... in the file's order)."""
    import mujoco

    from wbcf.markers import aruco_dictionary, marker_texture

    cells = int(aruco_dictionary("DICT_4X4_50").markerSize) + 2
    for i, marker in enumerate(_markers(graph)):
        texture = marker_texture("DICT_4X4_50", i, 16, 2.0)
        tex = spec.add_texture(
            name=f"gallery/{marker.name}",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=texture.shape[1],
            height=texture.shape[0],
            nchannel=3,
        )
        tex.data = texture.tobytes()
        material = spec.add_material(name=f"gallery/{marker.name}", emission=0.4)
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        body = spec.worldbody.add_body(name=f"gallery/{marker.name}", mocap=True)
        half = 0.5 * marker.size * (cells + 4.0) / cells
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half, half, 0.001],
            pos=[0.0, 0.0, -0.001],
            material=material.name,
            group=DRAWN,
            contype=0,
            conaffinity=0,
        )


def _plates(plant: Any, graph: Any) -> dict[int, Any]:
    """The drawn plates' mocap index → marker."""
    m = plant.model
    return {int(m.body(f"gallery/{marker.name}").mocapid[0]): marker for marker in _markers(graph)}


def _add(body: Any, rgba: tuple[float, ...], group: int = DRAWN, **geom: Any) -> None:
    body.add_geom(rgba=list(rgba), group=group, contype=0, conaffinity=0, **geom)


def _polyline(body: Any, points: Array, radius: float, rgba: tuple[float, ...]) -> None:
    """A path drawn as capsules between successive points (at least 3 mm apart)."""
    import mujoco

    kept = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - kept[-1]) >= 3e-3:
            kept.append(p)
    for a, b in itertools.pairwise(kept):
        _add(body, rgba, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0, 0], fromto=[*a, *b])


def render_view(plant: Any, view: View, supersample: int = 2) -> npt.NDArray[np.uint8]:
    """The plant at its state from ``view``, group :data:`DRAWN` shown, with shadows and
    multisampling (no reflections), drawn ``supersample`` times larger and scaled down (the
    sun's shadow map, 4096² over the cell, leaves a speckle on the floor that this averages
    to the shadow it is)."""
    import cv2
    import mujoco

    from wbcf.sim import ensure_offscreen_gl

    ensure_offscreen_gl()
    model = plant.model
    width, height = WIDTH * supersample, HEIGHT * supersample
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    model.vis.quality.shadowsize = 4096
    model.vis.map.shadowclip = 0.6  # the sun's shadow box about the cell (MuJoCo's 1 × the
    # extent leaves acne on the far floor)
    model.vis.quality.offsamples = 4
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = view.lookat
    camera.distance, camera.azimuth, camera.elevation = view.distance, view.azimuth, view.elevation
    option = mujoco.MjvOption()
    option.geomgroup[DRAWN] = 1
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(plant.data, camera=camera, scene_option=option)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0  # its ghosts, its cost
        image = renderer.render()
    return cv2.resize(image, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)  # type: ignore[no-any-return]


def camera_views(
    graph: Any, plant: Any, rigs: dict[str, Array]
) -> dict[str, tuple[list[npt.NDArray[np.uint8]], list[dict[str, Array | None]]]]:
    """Each camera's (left, right) images at the plant's state and the rig's pose, and the
    marker corners ArUco finds in each."""
    import pinocchio as pin

    from wbcf.vision import PinholeCamera
    from wbcf.vision.render import RenderedMarkerSensor
    from wbcf.vision.stereo import StereoRig

    markers = _markers(graph)
    views = {}
    for name, spec in graph.vision.cameras.items():
        fx, fy, cx, cy, width, height = spec.intrinsics()
        rig = StereoRig.parallel(
            PinholeCamera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height),
            spec.params["baseline"],
        )
        pose = pin.SE3(rigs[name])
        with RenderedMarkerSensor(rig, markers, pose, plant) as sensor:
            images = [np.array(image) for image in sensor.render(plant)]
            views[name] = (images, [sensor.detect(image) for image in images])
    return views


@dataclass
class Picture:
    """What :func:`picture` drew: the file, the state's time [s], the scene's rendering, each
    inset's box in the picture (x, y, width, height) by label, and the corners ArUco found
    in each camera image (by label, then marker)."""

    path: Path
    t: float
    scene: npt.NDArray[np.uint8]
    boxes: dict[str, tuple[int, int, int, int]]
    found: dict[str, dict[str, Array | None]]


def picture(app: GalleryApp, out: Path, work: Path, at: float | None = None) -> Picture:
    """Write ``<app>_frame.png`` from the run saved in ``work``."""
    import imageio.v2 as imageio

    saved = load(work)
    if saved.settings["app"] != app.name:
        raise SystemExit(f"{work} holds a run of {saved.settings['app']}, not {app.name}")
    seed = int(saved.settings["seed"])
    graph = graph_of(app, saved.settings["sets"])
    plain = _plant(graph, _scene_spec(graph, seed))
    t, note = app.moment(saved, graph, plain) if at is None else (float(at), "")
    times = saved.states["t"]
    k = int(np.argmin(np.abs(times - t)))
    spec = _scene_spec(graph, seed)
    app.dress(spec, graph, plain, saved, float(times[k]))
    _add_plates(spec, graph)
    plant = _plant(graph, spec)
    _pose(plant, saved.states, k, _plates(plant, graph))
    scene = render_view(plant, app.view)
    rigs = {name: saved.states[f"rig/{name}"][k] for name in graph.vision.cameras}
    insets, found = [], {}
    for camera, (images, detected) in camera_views(graph, plant, rigs).items():
        for side, image, corners in zip(("left", "right"), images, detected, strict=True):
            label = f"{camera}: {side} camera"
            recorded = _recorded(saved, side, float(times[k]))
            insets.append(inset(image, corners, label, recorded, scale=INSET_SCALE))
            found[label] = corners
    path = out / f"{app.name}_frame.png"
    caption = [f"{app.name}, t = {times[k]:.2f} s{note}", app.legend]
    canvas, boxes = compose(scene, insets, caption)
    imageio.imwrite(path, canvas)
    _small_png(path)
    return Picture(path, float(times[k]), scene, dict(zip(found, boxes, strict=True)), found)


def _recorded(saved: Saved, side: str, t: float) -> Array | None:
    """The recorded demonstration's corners at the replay time of t (a teach run)."""
    if saved.recording is None:
        return None
    taught = saved.recording
    tau = t - saved.phase_start("replay") + float(taught.t[0])
    j = int(np.clip(np.searchsorted(taught.t, tau), 0, len(taught.t) - 1))
    return np.asarray(taught.pixels_left[j] if side == "left" else taught.pixels_right[j])


def _small_png(path: Path, colours: int = 256, limit: int = 200_000) -> None:
    """Re-save a PNG larger than ``limit`` [bytes] with an adaptive palette of ``colours``
    (if that makes it smaller)."""
    from PIL import Image

    before = path.stat().st_size
    if before <= limit:
        return
    with Image.open(path) as image:
        rgb = image.convert("RGB")
    quantized = rgb.quantize(
        colors=colours, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
    )
    trial = path.with_suffix(".tmp.png")
    quantized.save(trial, optimize=True)
    if trial.stat().st_size < before:
        trial.replace(path)
    else:
        trial.unlink()


# ------------------------------------------------------------------------------ the apps
def _teach_moment(saved: Saved, graph: Any, plant: Any) -> tuple[float, str]:
    """In the replay, 40 % into the curve over the sphere (the plate lies tilted on it)."""
    taught = saved.recording
    if taught is None:
        raise SystemExit("the saved teach run has no recording.npz")
    curve = taught.truth_t[taught.segment == "curve"]
    tau = curve[0] + 0.4 * (curve[-1] - curve[0]) - float(taught.t[0])
    return saved.phase_start("replay") + tau, f" (replay {tau:.1f} s, over the sphere)"


def _teach_dress(spec: Any, graph: Any, plant: Any, saved: Saved, t: float) -> None:
    """The teaching props (translucent), the tool marker's replayed path to t (red) and the
    demonstration's after (cyan: the two lie within a millimetre where both are drawn)."""
    import mujoco

    from wbcf.vision.recording import table_and_sphere

    taught = saved.recording
    props = table_and_sphere(0).props  # the file's table and sphere are table_and_sphere's
    table, sphere = (next(p for p in props if p.kind == kind) for kind in ("box", "sphere"))
    on_table = taught.truth_position[np.char.startswith(taught.segment, "line")]
    top = table.center[2] + table.size[2]
    over = taught.truth_position[taught.segment == "curve"]
    radius = np.linalg.norm(over - sphere.center, axis=1)
    if (
        np.max(np.abs(on_table[:, 2] - top)) > 2e-3
        or np.max(np.abs(radius - sphere.size[0])) > 3e-3
    ):
        raise SystemExit("the recording's path is not on table_and_sphere's table and sphere")
    world = spec.worldbody
    _add(
        world,
        (0.62, 0.45, 0.30, 0.45),
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=table.center,
        size=table.size,
    )
    for x in (-1, 1):
        for y in (-1, 1):
            foot = table.center + np.array(
                [x * (table.size[0] - 0.03), y * (table.size[1] - 0.03), 0]
            )
            _add(
                world,
                (0.45, 0.32, 0.2, 0.45),
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.02, 0.5 * (foot[2] - table.size[2]), 0],
                pos=[foot[0], foot[1], 0.5 * (foot[2] - table.size[2])],
            )
    _add(
        world,
        (0.85, 0.85, 0.9, 0.4),
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=sphere.center,
        size=[sphere.size[0], 0, 0],
    )
    tau = t - saved.phase_start("replay") + float(taught.t[0])
    ahead = taught.truth_position[taught.truth_t >= tau]
    tool = _marker_positions(graph, plant, saved, "tool", t, since=saved.phase_start("replay"))
    # not under the tool's plate (the paths run through its centre): 0.9 of its half side
    clear = 0.9 * 0.5 * graph.vision.markers["tool"].size * 10.0 / 6.0
    for path, rgba in ((ahead, (0.0, 0.85, 1.0, 1.0)), (tool, (0.9, 0.1, 0.1, 1.0))):
        if len(tool) and len(path):
            path = path[np.linalg.norm(path - tool[-1], axis=1) > clear]
        if len(path) > 1:
            _polyline(world, path, 0.003, rgba)


def _marker_positions(
    graph: Any, plant: Any, saved: Saved, marker: str, t: float, since: float
) -> Array:
    """The world position of a marker of the graph at the states kept in [since, t]."""
    seen = next(m for m in _markers(graph) if m.name == marker)
    times = saved.states["t"]
    points = []
    for k in np.flatnonzero((times >= since) & (times <= t + 1e-9)):
        _pose(plant, saved.states, int(k))
        points.append(np.asarray(seen.transform_to_world(plant).translation))
    return np.asarray(points)


def _hri_moment(saved: Saved, graph: Any, plant: Any) -> tuple[float, str]:
    """When the person's hand is closest to the robot (MuJoCo's geom distance, hand sphere
    to the robot's geoms)."""
    import mujoco

    m = plant.model
    root = m.body_rootid[m.jnt_bodyid[plant.joint_ids[0]]]
    robot = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == root]
    hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "hand")
    fromto = np.zeros(6)
    best, when = math.inf, 0.0
    for k, t in enumerate(saved.states["t"]):
        _pose(plant, saved.states, k)
        d = min(mujoco.mj_geomDistance(m, plant.data, hand, g, 0.5, fromto) for g in robot)
        if d < best:
            best, when = d, float(t)
    print(f"the hand closest to the robot at t = {when:.2f} s: {1e3 * best:.1f} mm")
    return when, f" (the hand {1e3 * best:.0f} mm from the robot)"


def _hri_dress(spec: Any, graph: Any, plant: Any, saved: Saved, t: float) -> None:
    """A camera occluder active at t, seen by the cameras (as the run's sensor saw it)."""
    import mujoco

    for camera in graph.vision.cameras.values():
        for o in camera.occluders:
            if o["start"] <= t <= o["end"]:
                _add(
                    spec.worldbody,
                    (0.3, 0.3, 0.33, 1.0),
                    group=0,
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    pos=o["center"],
                    size=[o["radius"], 0, 0],
                )


APPS = {
    "teach_and_replay": GalleryApp(
        "teach_and_replay",
        frame="flange",
        view=View((0.6, -0.05, 0.45), 1.4, 160.0, -40.0),
        moment=_teach_moment,
        dress=_teach_dress,
        legend="red: the tool marker's path so far, its corners as ArUco finds them; "
        "cyan: the demonstration's recorded corners (and its path ahead)",
        seed=1,
    ),
    "hri_tracking": GalleryApp(
        "hri_tracking",
        frame="flange",
        view=View((0.7, -0.2, 0.8), 2.0, 235.0, -22.0),
        moment=_hri_moment,
        dress=_hri_dress,
        legend="corners ArUco finds: red the tool's marker, yellow the hand's",
    ),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wbcf.apps.vision_gallery")
    parser.add_argument("--app", required=True, choices=sorted(APPS))
    parser.add_argument("--seed", type=int, default=None, help="default: the gallery's")
    parser.add_argument("--out", default="docs", help="where the two PNGs go")
    parser.add_argument("--work", default=None, help="the saved run (default out/gallery/APP)")
    parser.add_argument("--at", type=float, default=None, help="the picture's time [s]")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a value of the file (as wbcf run --set)",
    )
    parser.add_argument("--video", default=None, help="also record the run's mp4 here")
    parser.add_argument("--compose-only", action="store_true", help="from the saved run")
    args = parser.parse_args(argv)
    app = APPS[args.app]
    seed = app.seed if args.seed is None else args.seed
    out = Path(args.out)
    work = Path(args.work) if args.work else Path("out") / "gallery" / app.name
    out.mkdir(parents=True, exist_ok=True)
    work.mkdir(parents=True, exist_ok=True)
    if not args.compose_only:
        run(app, seed, out, work, args.set, Path(args.video) if args.video else None)
    drawn = picture(app, out, work, args.at)
    print("wrote", drawn.path, "" if args.compose_only else out / f"{app.name}_run.png")
    return 0


__all__ = [
    "APPS",
    "Capture",
    "GalleryApp",
    "Picture",
    "View",
    "compose",
    "graph_of",
    "inset",
    "main",
    "picture",
    "run",
]


if __name__ == "__main__":
    sys.exit(main())
