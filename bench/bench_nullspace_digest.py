"""A digest of the null-space solver's commands over random stacks: do two versions of the
code command the same, bit for bit, where the applications' runs do not reach (locks, torque
saturation, dropped levels)?

Usage (from a worktree's root, which it imports)::

    python bench/bench_nullspace_digest.py [--stacks 400] [--seed 7]

For each robot it draws ``--stacks`` random stacks (``tests/random_stacks.py``: two in three
below joint and torque limits, one in three a joint stack), solves each and every truncation
of it, and prints a sha256 of every command (τ, q̈, status, errors) with how many had active
locks, were saturated or dropped a level; then the same with ``NEGLIGIBLE_ROW`` = 0 (the
elbow's rounding noise becomes a unit row, and levels are dropped).
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import os
import sys

import numpy as np

sys.path.insert(0, os.getcwd())

import wbcf
import wbcf.linalg
from tests.random_stacks import joint_stack, random_stack


def digest(name: str, stacks: int, seed: int) -> tuple[str, dict[str, int]]:
    robot = wbcf.Robot(name)
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    counts: collections.Counter[str] = collections.Counter()
    for k in range(stacks):
        stack = random_stack(robot, rng, constraints=True) if k % 3 else joint_stack(robot, rng)
        robot.update(stack.q, stack.v)
        for depth in range(1, len(stack.levels) + 1):
            command = wbcf.NullspaceSolver().solve(wbcf.Stack(*stack.levels[:depth]), robot, 0.002)
            h.update(command.tau.tobytes())
            h.update(command.qdd.tobytes())
            h.update(repr(command.status).encode())
            h.update(repr(command.errors).encode())
            status = command.status
            counts["commands"] += 1
            counts["locks"] += bool(status.locks)
            counts["saturated"] += status.saturated
            counts["dropped"] += status.fallback is not None
    return h.hexdigest()[:16], dict(counts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stacks", type=int, default=400)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    negligible = wbcf.linalg.NEGLIGIBLE_ROW
    for rule in (negligible, 0.0):
        wbcf.linalg.NEGLIGIBLE_ROW = rule
        for name in ("tx90", "iiwa14"):
            sha, counts = digest(name, args.stacks, args.seed)
            print(f"{name:7s} NEGLIGIBLE_ROW={rule:g}: sha {sha} {counts}", flush=True)
    wbcf.linalg.NEGLIGIBLE_ROW = negligible


if __name__ == "__main__":
    main()
