"""The README's teach-and-replay pictures: a run's plot, and a frame of its video with the
two cameras' views inset (the video code draws no insets: this composes them).

    python -m wbcf.apps.teach_gallery --seed 1 --out docs

writes ``teach_and_replay_run.png`` (the visual run's plot: 6-D visual error, Cartesian
error, visibility, phases), ``teach_and_replay_frame.png`` (the video's frame at ``--at``
seconds of the replay, the left and right images inset as MuJoCo renders them for the rig,
the tool marker's detected corners in red and the recorded demonstration's corners at that
replay time in cyan) and the video ``teach_and_replay.mp4`` beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from wbcf.loop import Hook

APP = Path(__file__).resolve().parent / "teach_and_replay.yaml"


def _dots(image: np.ndarray, pixels: np.ndarray, colour: tuple[int, int, int]) -> None:
    """Draw 9×9 squares at the (finite) pixels, in place."""
    height, width = image.shape[:2]
    for u, v in pixels:
        if not (math.isfinite(u) and math.isfinite(v)):
            continue
        r, c = round(v), round(u)
        image[max(r - 4, 0) : min(r + 5, height), max(c - 4, 0) : min(c + 5, width)] = colour


def main(argv: list[str] | None = None) -> int:
    import imageio.v2 as imageio
    import mujoco

    from wbcf.graph import load_graph
    from wbcf.graph.runner import GraphRunner
    from wbcf.plots import plot_graph_run
    from wbcf.vision.recording import Recording
    from wbcf.vision.render import RenderedMarkerSensor
    from wbcf.vision.sensor import Marker

    parser = argparse.ArgumentParser(prog="python -m wbcf.apps.teach_gallery")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", default="docs")
    parser.add_argument("--at", type=float, default=10.5, help="replay time of the frame [s]")
    parser.add_argument("--compose-only", action="store_true", help="from the saved run")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    graph = load_graph(APP)
    runner = GraphRunner(graph, seed=args.seed)
    video = out / "teach_and_replay.mp4"
    keep = _Keep()
    if not args.compose_only:
        result = runner.run(video=video, hooks=[keep])
        print(result.outcome, result.reason, result.metrics)
        plot_graph_run(result, runner.robot, out / "teach_and_replay_run.png", "flange")
        result.save(out / "teach_and_replay_log")
        taught = keep.recording()
        if taught is not None:
            taught.save(out / "teach_and_replay_recording.npz")
    log = np.load(out / "teach_and_replay_log" / "log.npz")
    summary = json.loads((out / "teach_and_replay_log" / "summary.json").read_text())
    start = next(p["start_s"] for p in summary["phases"] if p["name"] == "replay")
    t = np.asarray(log["t"])
    at = start + args.at
    k = int(np.clip(np.searchsorted(t, at), 0, len(t) - 1))
    frame = np.array(imageio.get_reader(video).get_data(round(at * 30.0)))

    vision = runner.plant  # the plant at the frame's state, for the rig's rendering
    vision.reset(np.asarray(log["q"][k]))
    mujoco.mj_forward(vision.model, vision.data)
    spec = graph.vision.cameras["rig"]
    tool = graph.vision.markers["tool"]
    from wbcf.vision import PinholeCamera
    from wbcf.vision.stereo import StereoRig

    fx, fy, cx, cy, width, height = spec.intrinsics()
    rig = StereoRig.parallel(
        PinholeCamera(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height),
        spec.params["baseline"],
    )
    marker = Marker("tool", tool.size, tool.frame, tool.placement)
    sensor = RenderedMarkerSensor(rig, [marker], spec.transform_left_to_world, vision)
    shot = sensor.capture(float(t[k]), vision)
    assert sensor.images is not None
    recorded = out / "teach_and_replay_recording.npz"
    taught = Recording.load(recorded) if recorded.exists() else None
    insets = []
    for side, image in zip(("left", "right"), sensor.images, strict=True):
        image = np.array(image)
        view = shot["tool"]
        _dots(image, view.pixels_left if side == "left" else view.pixels_right, (255, 0, 0))
        if taught is not None:
            j = int(np.clip(np.searchsorted(taught.t, args.at), 0, len(taught.t) - 1))
            pixels = taught.pixels_left[j] if side == "left" else taught.pixels_right[j]
            _dots(image, pixels, (0, 255, 255))
        insets.append(image[::3, ::3])
    sensor.close()
    h, w = insets[0].shape[:2]
    canvas = frame.copy()
    for i, inset in enumerate(insets):
        x = canvas.shape[1] - (2 - i) * (w + 4)
        canvas[4 : 4 + h, x : x + w] = inset
        canvas[4 + h : 6 + h, x : x + w] = 255
    imageio.imwrite(out / "teach_and_replay_frame.png", canvas)
    print("wrote", out / "teach_and_replay_run.png", out / "teach_and_replay_frame.png", video)
    return 0


class _Keep(Hook):
    """A hook that keeps the run's vision runtime (the recording is cached on it)."""

    def __init__(self) -> None:
        self.vision: Any = None

    def start(self, loop: Any) -> str | None:
        from wbcf.graph.vision import VisionRuntime

        self.vision = next(h for h in loop.hooks if isinstance(h, VisionRuntime))
        return None

    def recording(self) -> Any:
        cache = getattr(self.vision, "teach_recordings", {})
        return next(iter(cache.values()), None)


__all__ = ["main"]


if __name__ == "__main__":
    sys.exit(main())
