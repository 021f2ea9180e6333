"""Where the time of one control tick goes: cProfile over ``Controller.step``.

Usage::

    python bench/profile_tick.py [--robot tx90] [--case limits+pose+posture] [--ticks N] [--top 25]

Runs the closed loop of ``bench_tick.py`` (same start state, targets and integration) for the
null-space and the stacked-QP solver, profiles only ``Controller.step`` (the plant integration
is outside the profiler), and prints the top functions by own time (tottime) in µs per tick,
with calls per tick and cumulative time per tick. cProfile adds its own overhead to every
Python call, so the per-tick totals are larger than ``bench_tick.py``'s wall times; read the
shares, not the absolute numbers.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_tick import CASES, ROBOTS, SOLVERS, SWITCH_TICKS, integrate, make_controller, scenario


def profile(robot: str, case: str, solver: str, ticks: int, warmup: int) -> pstats.Stats:
    """Profile ``ticks`` closed-loop ticks of one controller after ``warmup`` unprofiled ones."""
    sc = scenario(robot)
    ctrl, pose = make_controller(sc, case, solver)
    q, v = sc.q0.copy(), np.zeros(ctrl.robot.nv)
    profiler = cProfile.Profile()
    for i in range(warmup + ticks):
        if i % SWITCH_TICKS == 0:
            pose.set_target(sc.target(i))
        if i >= warmup:
            profiler.enable()
        cmd = ctrl.step(q, v)
        if i >= warmup:
            profiler.disable()
        q, v = integrate(q, v, cmd.qdd)
    return pstats.Stats(profiler)


def where(key: tuple[str, int, str]) -> str:
    filename, line, name = key
    if filename == "~":  # built-in (C) function
        return name
    parts = filename.replace(os.sep, "/").split("/")
    short = "/".join(parts[-2:]) if "site-packages" not in parts else parts[-1]
    return f"{short}:{line}({name})"


def print_top(stats: pstats.Stats, ticks: int, top: int) -> None:
    raw = stats.stats  # type: ignore[attr-defined]
    total = sum(tt for (_, _, tt, _, _) in raw.values())
    print(f"profiled total: {1e6 * total / ticks:.1f} µs per tick (with cProfile overhead)")
    header = f"{'tottime µs/tick':>15} {'share':>6} {'cumtime µs/tick':>15} {'calls/tick':>10}"
    print(header + "  function")
    rows = sorted(raw.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    for key, (_, nc, tt, ct, _) in rows:
        print(
            f"{1e6 * tt / ticks:>15.1f} {100 * tt / total:>5.1f}% {1e6 * ct / ticks:>15.1f} "
            f"{nc / ticks:>10.1f}  {where(key)}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", choices=ROBOTS, default="tx90")
    parser.add_argument("--case", choices=CASES, default="limits+pose+posture")
    parser.add_argument("--solver", choices=SOLVERS, action="append", help="default: both")
    parser.add_argument("--ticks", type=int, default=2000, help="profiled ticks (default 2000)")
    parser.add_argument("--warmup", type=int, default=200, help="unprofiled ticks first")
    parser.add_argument("--top", type=int, default=25, help="functions to list (default 25)")
    args = parser.parse_args(argv)
    for solver in args.solver or SOLVERS:
        stats = profile(args.robot, args.case, solver, args.ticks, args.warmup)
        print(f"\n=== {args.robot} | {args.case} | {solver} | {args.ticks} ticks ===")
        print_top(stats, args.ticks, args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
