"""The null-space solver's own work, replayed: every tick of an application run recorded
(the stack's terms and the robot's dynamics), then NullspaceSolver.solve timed on them alone.

Usage (from a worktree's root, which it imports)::

    python bench/bench_nullspace_replay.py APP SEED [--repeats N]

Prints thread-CPU µs per tick of the solve on the recorded terms (the median over the repeats of
the run's mean, and the fastest repeat, the least disturbed by a loaded machine; the tasks' and
constraints' evaluation and the robot's Cholesky factor are outside it) and a sha256 of every
command (τ, q̈, status, errors): equal digests from two versions of the code = the same
commands, bit for bit, on the same terms.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import sys
import time
from types import SimpleNamespace
from typing import Any

import numpy as np

sys.path.insert(0, os.getcwd())

from wbcf import apps
from wbcf.constraints.constraint import Locks
from wbcf.graph import GraphRunner, load_graph
from wbcf.solvers.nullspace import NullspaceSolver


class Recorded:
    """A stack whose evaluation returns the terms recorded for one tick."""

    def __init__(self, levels: Any) -> None:
        self.levels = levels

    def evaluate(self, robot: Any, dt: float, form: Any) -> Any:
        return self.levels


def record(app: str, seed: int) -> list[tuple[NullspaceSolver, Recorded, SimpleNamespace, float]]:
    """Every tick's (solver, terms, robot's dynamics, dt) of one run."""
    ticks = []
    solve = NullspaceSolver.solve

    def recording(self, stack, robot, dt):  # type: ignore[no-untyped-def]
        levels = stack.evaluate(robot, dt, Locks)
        command = solve(self, Recorded(levels), robot, dt)
        snapshot = SimpleNamespace(
            nv=robot.nv,
            v=robot.v.copy(),
            h=robot.h.copy(),
            M=robot.M.copy(),
            M_inv=robot.M_inv.copy(),
            whitening=robot.whitening.copy(),
        )
        ticks.append((self, Recorded(levels), snapshot, dt))
        return command

    NullspaceSolver.solve = recording  # type: ignore[method-assign]
    try:
        GraphRunner(load_graph(apps.path(app)), solver="nullspace", seed=seed).run()
    finally:
        NullspaceSolver.solve = solve  # type: ignore[method-assign]
    return ticks


def digest(commands: list[Any]) -> str:
    h = hashlib.sha256()
    for c in commands:
        h.update(np.ascontiguousarray(c.tau).tobytes())
        h.update(np.ascontiguousarray(c.qdd).tobytes())
        h.update(repr(c.status).encode())
        h.update(repr(sorted(c.errors.items())).encode())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("app")
    parser.add_argument("seed", type=int)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    ticks = record(args.app, args.seed)
    clock = time.thread_time_ns
    means = []
    for _ in range(args.repeats):
        commands = []
        t0 = clock()
        for solver, stack, robot, dt in ticks:
            commands.append(solver.solve(stack, robot, dt))  # type: ignore[arg-type]
        means.append((clock() - t0) / len(ticks) / 1e3)
    print(
        f"{args.app} nullspace {args.seed}: {len(ticks)} ticks, solve on recorded terms "
        f"{statistics.median(means):.1f} µs/tick, fastest repeat {min(means):.1f} (repeats: "
        f"{', '.join(f'{m:.1f}' for m in means)})"
        f", commands sha {digest(commands)}"
    )


if __name__ == "__main__":
    main()
