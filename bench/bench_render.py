"""Wall time of rendering: the rendered marker sensor's frame, and the README's main command.

Usage::

    MUJOCO_GL=egl python bench/bench_render.py [--frames N] [--json out.json]
    MUJOCO_GL=egl python bench/bench_render.py --main 3 [--wbcf A --wbcf B] [--json out.json]

``--main N`` runs the README's main command (``wbcf run peg_in_hole --out … --video …``) N
times, each a fresh process in a fresh temporary folder, niced (``--nice``, default 10, the same
before and after), and prints the median and 90th percentile of its wall time (process start to
exit), of its CPU time (the command's, its render workers' and ffmpeg's: what moves least with
the load of a shared machine), the breakdown the command prints (its ``time:`` line: simulate,
render, waited after, plot) and the load average before each run. ``--wbcf PATH`` (repeated)
times several installs, taking turns run by run: a before/after in the same session.

``--looks`` times one video frame of the peg-in-hole scene (its ``closeup`` camera, the states
of a short run of the app) drawn with each :class:`wbcf.video.Look` and size of :data:`LOOKS`:
drawing (``update_scene`` + ``render``: wall time, and CPU time of the process, llvmpipe's
threads included, medians and 90th percentiles over ``--frames`` frames) and H.264 encoding
(:func:`wbcf.video.writer`; ffmpeg's CPU time per frame, a child process); ``--png FOLDER``
writes one frame of each, to look at. CPU time is what two cores shared with other jobs
divide: it moves less with the load than wall time does.

Without ``--main`` or ``--looks``:

On the §5.6.2 regulation scene (TX90, the tool marker, the stereo rig 1.4 m away), it times
over ``--frames`` robot states along a straight joint-space path:

* ``render``: both images drawn offscreen (``RenderedMarkerSensor.render``),
* ``detect``: ArUco detection in both images (``RenderedMarkerSensor.detect``),
* ``capture``: a whole rendered frame (render + detect + the frame's bookkeeping),
* ``analytic``: the analytic sensor's ``capture`` (projection, occlusion, noise) — the baseline.

Timings are wall time (``time.perf_counter_ns``), medians and 90th percentiles, measured and
never asserted; the first frame (GL context warm-up) is left out.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import regulation_scene

from wbcf.sim import ensure_offscreen_gl
from wbcf.vision.render import RenderedMarkerSensor


def _ms(start: int) -> float:
    return (time.perf_counter_ns() - start) / 1e6


#: The README's main command after the install (the output folder is the bench's).
MAIN = ("run", "peg_in_hole", "--out", "{out}", "--video", "{out}/peg_in_hole.mp4")
#: The breakdown ``wbcf run`` prints last: ``time: simulate 7.8 s, render 43.4 s (…; 36.8 s
#: waited after), plot 0.6 s``.
TIME_LINE = re.compile(r"^time: .*$", re.MULTILINE)


def _seconds(line: str) -> dict[str, float]:
    """The figures of a ``time:`` line, by name (simulate, render, waited, plot)."""
    found: dict[str, float] = {}
    for name, pattern in (
        ("simulate", r"simulate ([\d.]+) s"),
        ("render", r"render ([\d.]+) s"),
        ("waited", r"([\d.]+) s waited"),
        ("plot", r"plot ([\d.]+) s"),
    ):
        match = re.search(pattern, line)
        if match:
            found[name] = float(match[1])
    return found


def _stats(values: list[float]) -> dict[str, float]:
    return {
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "min": min(values),
        "max": max(values),
    }


def _once(wbcf: str, nice: int) -> tuple[dict[str, float], str]:
    """One run of the main command in a fresh folder: its figures and its ``time:`` line."""
    with tempfile.TemporaryDirectory(prefix="wbcf-bench-main-") as folder:
        out = str(Path(folder) / "peg")
        argv = ["nice", "-n", str(nice), wbcf, *(a.format(out=out) for a in MAIN)]
        load = os.getloadavg()[0]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(argv, capture_output=True, text=True, cwd=folder)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr}")
        size = Path(out, "peg_in_hole.mp4").stat().st_size
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    match = TIME_LINE.search(done.stdout)
    line = match[0] if match else "(no time: line)"
    return {"wall": wall, "cpu": cpu, "load": load, "mp4_bytes": size, **_seconds(line)}, line


def main_command(installs: list[str], runs: int, nice: int, json_path: str | None) -> int:
    """Time the README's main command ``runs`` times with each install, the installs taking
    turns (a change of the machine's load falls on all of them; see the module docstring)."""
    rows: dict[str, list[dict[str, float]]] = {w: [] for w in installs}
    for k in range(runs):
        for wbcf in installs:
            row, line = _once(wbcf, nice)
            rows[wbcf].append(row)
            print(
                f"run {k + 1}/{runs} {wbcf}: {row['wall']:6.1f} s wall, {row['cpu']:6.1f} s CPU "
                f"(load {row['load']:.2f} before)  {line}",
                flush=True,
            )
    summaries = {}
    for wbcf, done in rows.items():
        names = ["wall", "cpu", "load"]
        names += [n for n in ("simulate", "render", "waited", "plot") if n in done[0]]
        summaries[wbcf] = summary = {n: _stats([r[n] for r in done]) for n in names}
        print(
            f"\n{wbcf} {' '.join(MAIN[:2])} … --video, {runs} runs, nice {nice}, "
            f"{os.cpu_count()} CPUs"
        )
        print(f"{'[s]':<10} {'median':>8} {'p90':>8} {'min':>8} {'max':>8}")
        for name, s in summary.items():
            print(
                f"{name:<10} {s['median']:>8.1f} {s['p90']:>8.1f} {s['min']:>8.1f} {s['max']:>8.1f}"
            )
    if json_path:
        Path(json_path).write_text(
            json.dumps({"nice": nice, "runs": rows, "summary": summaries}, indent=1)
        )
    return 0


#: The looks and sizes ``--looks`` times: MuJoCo's own look (what videos were drawn with
#: before), each saving alone, and the combinations considered for videos.
LOOKS: dict[str, tuple[dict[str, Any], int, int]] = {
    "MuJoCo's own 640x480": ({}, 640, 480),
    "no MSAA 640x480": ({"shadow_size": 4096, "reflections": True, "skybox": True}, 640, 480),
    "no MSAA, no shadows 640x480": ({"shadows": False, "reflections": True}, 640, 480),
    "shadow map 1024 640x480": ({"shadow_size": 1024}, 640, 480),
    "shadow map 1024 480x360": ({"shadow_size": 1024}, 480, 360),
    "no shadows 640x480": ({"shadows": False}, 640, 480),
    "no shadows 480x360": ({"shadows": False}, 480, 360),
    "no shadows 320x240": ({"shadows": False}, 320, 240),
}


def looks(frames: int, png: str | None, json_path: str | None) -> int:
    """Time a video frame drawn with each look of :data:`LOOKS` (see the module docstring)."""
    import copy

    import imageio.v2 as imageio
    import mujoco

    from wbcf import apps
    from wbcf.faults import FaultMonitor
    from wbcf.graph.loader import load_graph
    from wbcf.graph.runner import GraphPhases, GraphRunner
    from wbcf.loop import ClosedLoop, Hook, Tick
    from wbcf.video import FULL, Look, camera_id, writer

    backend = ensure_offscreen_gl()
    runner = GraphRunner(load_graph(apps.path("peg_in_hole")), seed=3)
    plant = runner.plant
    states: list[np.ndarray] = []

    class Keep(Hook):
        def frame(self, tick: Tick) -> None:
            if len(states) < frames and tick.index % 10 == 0:
                states.append(plant.data.qpos.copy())

    # the first phases of the app (its loop, without the graph's stop): the peg down to the board
    plant.reset(runner.graph.q0)
    monitor = FaultMonitor(runner.robot, plant.control_dt)
    ClosedLoop(None, plant, [GraphPhases(runner, None), Keep()], monitor=monitor).run(frames * 10)
    camera = camera_id(plant.model, "closeup")
    data = mujoco.MjData(plant.model)
    rows: dict[str, dict[str, Any]] = {}
    print(f"video frame, peg_in_hole closeup, {len(states)} frames, MUJOCO_GL={backend}")
    print(f"{'look':<30} {'draw ms':>8} {'p90':>7} {'CPU ms':>7} {'p90':>7} {'encode CPU ms':>14}")
    for name, (settings, width, height) in LOOKS.items():
        look = FULL if not settings else Look(**settings)
        renderer = look.renderer(plant.model, width, height)
        out = writer(Path(tempfile.gettempdir()) / "wbcf-bench-look.mp4", 30)
        draw, cpu = [], []
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        for k, q in enumerate([states[0], *states]):  # the first: GL warm-up, not timed
            data.qpos[:] = q
            mujoco.mj_forward(plant.model, data)
            start, start_cpu = time.perf_counter_ns(), time.process_time_ns()
            renderer.update_scene(data, camera=camera)
            image = renderer.render()
            if k:
                draw.append(_ms(start))
                cpu.append((time.process_time_ns() - start_cpu) / 1e6)
            out.append_data(image)
        out.close()  # ffmpeg waited for: its CPU time is the children's
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        encode = (after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime) * 1e3
        encode /= len(states) + 1
        if png:
            Path(png).mkdir(parents=True, exist_ok=True)
            imageio.imwrite(Path(png) / (name.replace(" ", "_").replace(",", "") + ".png"), image)
        renderer.close()
        rows[name] = {
            "width": width,
            "height": height,
            "look": copy.copy(settings),
            "draw_ms": _stats(draw),
            "draw_cpu_ms": _stats(cpu),
            "encode_cpu_ms": encode,
        }
        d, c = rows[name]["draw_ms"], rows[name]["draw_cpu_ms"]
        print(
            f"{name:<30} {d['median']:>8.1f} {d['p90']:>7.1f} {c['median']:>7.1f} "
            f"{c['p90']:>7.1f} {encode:>14.1f}"
        )
    if json_path:
        Path(json_path).write_text(json.dumps({"backend": backend, "looks": rows}, indent=1))
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--json", default=None)
    parser.add_argument("--main", type=int, default=0, metavar="N", help="time the main command")
    parser.add_argument(
        "--wbcf",
        action="append",
        help="with --main: the install's wbcf (repeat: they take turns); default the venv's",
    )
    parser.add_argument("--nice", type=int, default=10)
    parser.add_argument("--looks", action="store_true", help="time a video frame per look")
    parser.add_argument("--png", default=None, help="with --looks: a frame of each, here")
    args = parser.parse_args()
    if args.looks:
        return looks(args.frames, args.png, args.json)
    if args.main:
        installs = args.wbcf or [str(Path(sys.executable).with_name("wbcf"))]
        return main_command(installs, args.main, args.nice, args.json)
    backend = ensure_offscreen_gl()
    scene, _, q0, q_goal = regulation_scene()
    analytic = scene.sensor()
    rows: dict[str, list[float]] = {"render": [], "detect": [], "capture": [], "analytic": []}
    with RenderedMarkerSensor(
        scene.rig, [scene.marker], scene.transform_left_to_world, scene.plant
    ) as sensor:
        sensor.render()  # GL warm-up
        for k, s in enumerate(np.linspace(0.0, 1.0, args.frames)):
            scene.plant.reset(q0 + s * (q_goal - q0))
            start = time.perf_counter_ns()
            left, right = sensor.render()
            rows["render"].append(_ms(start))
            start = time.perf_counter_ns()
            sensor.detect(left)
            sensor.detect(right)
            rows["detect"].append(_ms(start))
            start = time.perf_counter_ns()
            sensor.capture(float(k), scene.plant)
            rows["capture"].append(_ms(start))
            start = time.perf_counter_ns()
            analytic.capture(float(k), scene.plant)
            rows["analytic"].append(_ms(start))
    print(
        f"rendered marker sensor, {args.frames} frames, MUJOCO_GL={backend}, {os.cpu_count()} CPUs"
    )
    print(f"{'step':<10} {'median ms':>10} {'p90 ms':>8} {'× analytic':>11}")
    base = float(np.median(rows["analytic"]))
    summary = {}
    for name, values in rows.items():
        median, p90 = float(np.median(values)), float(np.percentile(values, 90))
        summary[name] = {"median_ms": median, "p90_ms": p90}
        print(f"{name:<10} {median:>10.3f} {p90:>8.3f} {median / base:>11.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"backend": backend, "steps": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
