"""Wall time of one frame of the rendered marker sensor, next to the analytic one.

Usage::

    MUJOCO_GL=egl python bench/bench_render.py [--frames N] [--json out.json]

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
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import regulation_scene

from wbcf.sim import ensure_offscreen_gl
from wbcf.vision.render import RenderedMarkerSensor


def _ms(start: int) -> float:
    return (time.perf_counter_ns() - start) / 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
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
