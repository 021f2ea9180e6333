"""The null-space solver's CPU time on the random stacks of bench_nullspace_digest.py (locks,
torque saturation, dropped levels: what the applications' runs do not reach), by kind of tick.

Usage (from a worktree's root, which it imports; alternate two roots to compare them)::

    python bench/bench_nullspace2_random.py [--stacks 200] [--seed 7] [--repeats 3]

Each stack and each of its truncations is solved ``--repeats`` times, the fastest kept
(thread CPU, µs); printed: the median and mean per kind (no lock; locks evaluated, none
kept; locks kept; saturated) and the total, for the tx90 and the iiwa14. The stacks' terms
are evaluated outside the timing (a recorded evaluation, as bench_nullspace_replay.py).
"""

from __future__ import annotations

import argparse
import collections
import os
import statistics
import sys
import time
from typing import Any

import numpy as np

sys.path.insert(0, os.getcwd())

import wbcf
from tests.random_stacks import joint_stack, random_stack
from wbcf.constraints.constraint import Locks

clock = time.thread_time_ns


class Recorded:
    """A stack whose evaluation returns the terms evaluated once."""

    def __init__(self, levels: Any) -> None:
        self.levels = levels

    def evaluate(self, robot: Any, dt: float, form: Any) -> Any:
        return self.levels


def kind(levels: Any, status: Any) -> str:
    if status.saturated:
        return "saturated"
    if status.locks:
        return "locks kept"
    if any(c.locks for lt in levels for c in lt.constraints):
        return "locks, none kept"
    return "no lock"


def run(name: str, stacks: int, seed: int, repeats: int) -> dict[str, list[float]]:
    robot = wbcf.Robot(name)
    rng = np.random.default_rng(seed)
    times: dict[str, list[float]] = collections.defaultdict(list)
    solver = wbcf.NullspaceSolver()
    for k in range(stacks):
        stack = random_stack(robot, rng, constraints=True) if k % 3 else joint_stack(robot, rng)
        robot.update(stack.q, stack.v)
        for depth in range(1, len(stack.levels) + 1):
            levels = wbcf.Stack(*stack.levels[:depth]).evaluate(robot, 0.002, Locks)
            recorded = Recorded(levels)
            best = None
            for _ in range(repeats):
                t0 = clock()
                command = solver.solve(recorded, robot, 0.002)  # type: ignore[arg-type]
                spent = clock() - t0
                best = spent if best is None else min(best, spent)
            assert best is not None
            times[kind(levels, command.status)].append(best / 1000)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stacks", type=int, default=200)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for name in ("tx90", "iiwa14"):
        times = run(name, args.stacks, args.seed, args.repeats)
        parts = [
            f"{k} n={len(v)} median {statistics.median(v):6.1f} mean {statistics.fmean(v):6.1f}"
            for k, v in sorted(times.items())
        ]
        total = sum(sum(v) for v in times.values()) / 1000
        print(f"{name:7s} total {total:7.1f} ms | " + " | ".join(parts), flush=True)


if __name__ == "__main__":
    main()
