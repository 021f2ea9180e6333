"""The insets of ``wbcf run --video`` (wbcf/video.py): a visual-servoing run's video shows what
its stereo rig sees.

One short run of tests/graphs/vision/schemes.yaml (a stereo rig, turned 3° half-way, the
tool's marker on the flange, the analytic sensor) records two lossless videos of the same
states: with the rig's insets and without. The insets are checked against the rig's images as
the rendered sensor (wbcf.vision.render, its own model of plates and cameras) draws that state
from where the rig was turned to, and against where ArUco finds the marker in them; outside
the insets and without them, the frames are the scene as the video draws it without cameras
(to a level: H.264 of YUV 4:2:0). A graph without cameras
(tests/graphs/press.yaml) gets no insets and the same frames as before; the flags' errors name
the valid cameras.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from .helpers import video_frames

pytest.importorskip("cv2")  # the insets are drawn with OpenCV (dev extra)

GRAPHS = Path(__file__).resolve().parent / "graphs"
#: The simulated time of each run [s] (a 30 fps video: 1 + 30 × T frames).
DURATION = 0.5
#: The stereo rig is turned half-way (its insets show it where the sensor has it).
MOVE = "{at: 0.25 s, rotate: [0, 0, 3 deg]}"


def _look():
    from wbcf.video import LOSSLESS, SOFTWARE

    return dataclasses.replace(SOFTWARE, encoder=LOSSLESS)


def _recorded(graph_file: str, tmp: Path, insets: dict[str, list[str]], sets=()):
    """One run of the graph, a lossless video per entry of ``insets`` (its cameras)."""
    from wbcf.graph import load_graph
    from wbcf.graph.runner import GraphRunner
    from wbcf.video import VideoFrames

    graph = load_graph(GRAPHS / graph_file, sets=[f"max_duration={DURATION} s", *sets])
    runner = GraphRunner(graph)
    videos = {
        name: VideoFrames(tmp / f"{name}.mp4", look=_look(), workers=1, insets=cameras)
        for name, cameras in insets.items()
    }
    runner.run(hooks=list(videos.values()))
    return graph, runner, videos


@pytest.fixture(scope="module")
def stereo(gl, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("insets")
    graph, runner, videos = _recorded(
        "vision/schemes.yaml", tmp, {"on": ["rig"], "off": []}, [f"cameras.rig.move={MOVE}"]
    )
    return graph, runner, videos, video_frames(tmp / "on.mp4"), video_frames(tmp / "off.mp4")


def _scenes(plant, states, tmp: Path, size=(640, 480)) -> np.ndarray:
    """The plant's model at captured states, drawn here as the video draws a frame without
    cameras (free camera, the same look), encoded the same way (lossless H.264 of YUV 4:2:0:
    an image gives the same decoded frame wherever it is in a stream) and decoded."""
    import mujoco

    from wbcf.video import writer

    model, look = plant.model, _look()
    data = mujoco.MjData(model)
    renderer = look.renderer(model, *size)
    out = writer(tmp / "reference.mp4", 30, look.encoder)
    try:
        for state in states:
            data.qpos[:], data.mocap_pos[:], data.mocap_quat[:] = state[1], state[2], state[3]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=-1)
            out.append_data(renderer.render())
    finally:
        out.close()
        renderer.close()
    return video_frames(tmp / "reference.mp4")


def test_the_frames_hold_the_rigs_two_views_where_the_boxes_say(stereo):
    _, runner, videos, on, off = stereo
    on_video = videos["on"]
    assert on.shape == off.shape == (1 + round(30 * DURATION), 480, 640, 3)
    assert list(on_video.insets_drawn) == ["rig: left camera", "rig: right camera"]
    (left, (xl, yl, wl, hl)), (right, (xr, yr, wr, hr)) = on_video.insets_drawn.values()
    assert (left.index, right.index) == (0, 1)
    # 30 % of the video's width: 192 × 144 images of the 640 × 480 cameras, framed (4 px)
    assert left.size == right.size == (192, 144) and left.scale == (0.3, 0.3)
    assert (wl, hl) == (wr, hr) == (200, 152)
    assert (xl, yl) == (10, 10) and (xr, yr) == (640 - 10 - 200, 10)  # the top corners
    inside = np.zeros(on.shape[1:3], bool)
    for x, y, w, h in ((xl, yl, wl, hl), (xr, yr, wr, hr)):
        inside[y : y + h, x : x + w] = True
        box = on[:, y : y + h, x : x + w].astype(int)
        assert np.all(box[:, 4:-4, 1:3] >= 250)  # the white border
        assert np.all(box[:, 0, :] <= 40)  # the dark outline
        # not the scene's pixels there
        assert np.abs(box - off[:, y : y + h, x : x + w]).mean() > 20
    # elsewhere the frame is the frame without insets, pixel for pixel (lossless videos)
    assert np.array_equal(on[:, ~inside], off[:, ~inside])
    # and without insets, the scene as the video draws it without cameras
    states = videos["off"].captured
    assert all(s[5] is None for s in states) and all(s[5] is not None for s in on_video.captured)
    ends = [0, len(states) - 1]
    drawn = _scenes(runner.plant, [states[k] for k in ends], videos["off"].path.parent)
    assert np.abs(off[ends].astype(int) - drawn).max() <= 1
    assert np.abs(off[-1].astype(int) - off[0]).max() > 50  # the arm moved


def test_an_inset_is_the_rigs_image_of_that_state_with_the_corners_found(stereo):
    """The inset's image against the rendered sensor's of the same state (its own model:
    plates, cameras at 640 × 480, MuJoCo's look) with the rig where the move put it, scaled
    down to the inset; the corners drawn (red: the tool's marker) against where ArUco finds
    the marker in the sensor's image."""
    import cv2
    import mujoco
    import pinocchio as pin

    from wbcf.graph.runner import GraphRunner
    from wbcf.vision import Marker, PinholeCamera
    from wbcf.vision.render import RenderedMarkerSensor
    from wbcf.vision.stereo import StereoRig

    graph, _, videos, on, off = stereo
    spec = graph.vision.cameras["rig"]
    fx, fy, cx, cy, width, height = spec.intrinsics()
    rig = StereoRig.parallel(
        PinholeCamera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height),
        spec.params["baseline"],
    )
    markers = [
        Marker(name, m.size, m.frame or m.body, m.placement)
        for name, m in graph.vision.markers.items()
    ]
    plant = GraphRunner(graph).plant  # a plant of its own
    captured = videos["on"].captured
    k = len(captured) - 1  # the end: the arm moved, the sensor's frames delivered
    _, qpos, mocap_pos, mocap_quat, _, overlay = captured[k]
    plant.data.qpos[:], plant.data.mocap_pos[:], plant.data.mocap_quat[:] = (
        qpos,
        mocap_pos,
        mocap_quat,
    )
    mujoco.mj_forward(plant.model, plant.data)
    declared = pin.SE3(spec.transform_left_to_world)
    moved = pin.SE3(  # turned about its left camera's centre
        pin.exp3(np.asarray(spec.move["rotate"])) @ declared.rotation, declared.translation
    )
    with RenderedMarkerSensor(rig, markers, moved, plant) as s:
        images = s.render(plant)
        found = [s.detect(image) for image in images]
    with RenderedMarkerSensor(rig, markers, declared, plant) as s:
        unmoved = s.render(plant)
    corners = overlay[4]  # views × markers × 4 × 2: what the controller had at that tick
    for v, ((view, (x, y, w, h)), image, before) in enumerate(
        zip(videos["on"].insets_drawn.values(), images, unmoved, strict=True)
    ):
        expected = cv2.resize(image, view.size, interpolation=cv2.INTER_AREA).astype(int)
        got = on[k, y + 4 : y + h - 4, x + 4 : x + w - 4].astype(int)
        scene = off[k, y + 4 : y + h - 4, x + 4 : x + w - 4].astype(int)
        keep = np.ones(got.shape[:2], bool)
        keep[:22, :] = False  # the label
        sensor_corners = found[v]["tool"]
        assert sensor_corners is not None  # ArUco finds the marker in both images
        inset_corners = (sensor_corners + 0.5) * view.scale - 0.5
        lo = np.floor(inset_corners.min(axis=0)).astype(int) - 6
        hi = np.ceil(inset_corners.max(axis=0)).astype(int) + 6
        keep[lo[1] : hi[1], lo[0] : hi[0]] = False  # the corners drawn over the marker
        difference = np.abs(got - expected).max(axis=2)[keep]
        # measured: 0.4 and 1.1 levels on average, 0.05 and 0.15 % of the pixels off by more
        # than 30 (edges: drawn at the inset's size, not scaled down, and no multisampling)
        assert np.mean(difference) < 3 and np.mean(difference > 30) < 0.01
        # the scene's pixels there are not the camera's (8 and 28 % off by more than 30)
        other = np.abs(scene - expected).max(axis=2)[keep]
        assert np.mean(other > 30) > 0.04
        # nor the view of the rig where the file put it (turned 3°: 11 and 26 % off)
        before = cv2.resize(before, view.size, interpolation=cv2.INTER_AREA).astype(int)
        assert np.mean(np.abs(got - before).max(axis=2)[keep] > 30) > 0.02
        # the corners the sensor delivered, drawn red, where ArUco finds the marker now (one
        # frame of latency: within 2 inset px) and red dots on them in the frame
        drawn = (corners[v, 0] + 0.5) * view.scale - 0.5
        assert np.all(np.isfinite(drawn))
        assert np.max(np.abs(drawn - inset_corners)) < 2.0
        for u, w_ in np.round(drawn).astype(int):
            r, g, b = on[k, y + 4 + w_, x + 4 + u].astype(int)
            assert r > 180 and g < 110 and b < 110, (r, g, b)


def test_a_graph_without_cameras_gets_the_same_frames_as_before(gl, tmp_path):
    from wbcf.video import inset_cameras

    assert inset_cameras(None, True) == []  # what the runner asks for by default
    graph, runner, videos = _recorded("press.yaml", tmp_path, {"plain": []})
    assert graph.vision is None and inset_cameras(graph.vision, True) == []
    frames = video_frames(tmp_path / "plain.mp4")
    video = videos["plain"]
    assert video.insets_drawn == {} and all(s[5] is None for s in video.captured)
    assert len(frames) == len(video.captured) == 1 + round(30 * DURATION)
    ends = [0, len(frames) - 1]
    drawn = _scenes(runner.plant, [video.captured[k] for k in ends], tmp_path)
    assert np.abs(frames[ends].astype(int) - drawn).max() <= 1
    assert np.abs(frames[-1].astype(int) - frames[0]).max() > 50  # the arm moved


def test_the_flags_errors_name_the_valid_cameras(capsys, tmp_path):
    from wbcf.cli import main
    from wbcf.errors import ConfigurationError
    from wbcf.graph import load_graph
    from wbcf.video import CameraNotFound, inset_cameras

    vision = load_graph(GRAPHS / "vision" / "schemes.yaml").vision
    assert inset_cameras(vision, True) == inset_cameras(vision, []) == ["rig"]
    assert inset_cameras(vision, False) == []
    with pytest.raises(CameraNotFound, match=r"camera 'rog' not found.*'rig'"):
        inset_cameras(vision, ["rog"])
    with pytest.raises(ConfigurationError, match=r"no cameras.*valid cameras are none"):
        inset_cameras(None, [])
    out = tmp_path / "run"
    argv = ["run", str(GRAPHS / "vision" / "schemes.yaml"), "--out", str(out)]
    assert main([*argv, "--video", str(tmp_path / "v.mp4"), "--insets", "rog"]) == 2
    assert "camera 'rog' not found in the graph's cameras (insets); cameras are: 'rig'" in (
        capsys.readouterr().err
    )
    assert main([*argv, "--no-insets"]) == 2
    assert "--no-insets is about the video: give --video" in capsys.readouterr().err
    press = ["run", str(GRAPHS / "press.yaml"), "--out", str(out), "--video", "p.mp4"]
    assert main([*press, "--insets", "all"]) == 2
    assert "the graph has no cameras" in capsys.readouterr().err
    # the cameras are one value: a file named after them is the graph's, not a camera
    schemes = str(GRAPHS / "vision" / "schemes.yaml")
    video = ["--video", str(tmp_path / "v.mp4"), "--out", str(out)]
    assert main(["run", "--insets", "rig,rog", schemes, *video]) == 2
    assert "camera 'rog' not found" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a value is needed
        main(["run", schemes, *video, "--insets"])
    assert "--insets: expected one argument" in capsys.readouterr().err
    assert not out.exists()  # refused before the run
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "--no-insets" in capsys.readouterr().out
