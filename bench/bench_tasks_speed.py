"""CPU time per control tick of the stack's terms (Stack.evaluate) and of the whole tick.

    .venv/bin/python bench/bench_tasks_speed.py [--at TICK] APP SOLVER SEED [APP SOLVER SEED ...]

Run from a worktree's root (it imports the current directory's wbcf first): to compare two
versions, run it from each root in turn, alternating, with the same interpreter. Thread CPU
time (time.thread_time_ns), so that the other processes of a loaded machine count less.

Without --at: a whole run of each app, µs per tick (mean and median over the ticks) of the
tick (ClosedLoop.tick), of Stack.evaluate and of Robot.update. With --at TICK: the run stops
at that tick and Stack.evaluate is timed there, called again and again on the same state
(the fastest of 7 rounds of 500 calls; a task's state, such as a force integral, moves on
between the calls, its cost does not).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import timeit
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from source_tree import call_at, import_from

import_from(os.getcwd())

from wbcf import apps, loop  # noqa: E402
from wbcf.graph import GraphRunner, load_graph  # noqa: E402
from wbcf.stack import Stack  # noqa: E402

clock = time.thread_time_ns


def _runner(app: str, solver: str, seed: int) -> GraphRunner:
    return GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed)


def per_tick(app: str, solver: str, seed: int) -> dict[str, list[float]]:
    """µs of each tick, of its Stack.evaluate calls and of its robot.update, over a run."""
    samples: dict[str, list[float]] = {"tick": [], "evaluate": [], "robot.update": []}
    spent = {"evaluate": 0, "robot.update": 0}
    evaluate, tick = Stack.evaluate, loop.ClosedLoop.tick
    robots: set[int] = set()

    def timed_evaluate(self: Stack, *a: Any, **k: Any) -> Any:
        t0 = clock()
        try:
            return evaluate(self, *a, **k)
        finally:
            spent["evaluate"] += clock() - t0

    def timed_tick(self: loop.ClosedLoop, index: int) -> Any:
        robot = self.controller.robot
        if id(robot) not in robots:  # time this robot's update (once wrapped)
            robots.add(id(robot))
            update = robot.update

            def timed_update(*a: Any, **k: Any) -> Any:
                t0 = clock()
                try:
                    return update(*a, **k)
                finally:
                    spent["robot.update"] += clock() - t0

            robot.update = timed_update  # type: ignore[method-assign]
        spent["evaluate"] = spent["robot.update"] = 0
        t0 = clock()
        try:
            return tick(self, index)
        finally:
            samples["tick"].append((clock() - t0) / 1000)
            samples["evaluate"].append(spent["evaluate"] / 1000)
            samples["robot.update"].append(spent["robot.update"] / 1000)

    Stack.evaluate, loop.ClosedLoop.tick = timed_evaluate, timed_tick  # type: ignore[method-assign]
    try:
        _runner(app, solver, seed).run()
    finally:
        Stack.evaluate, loop.ClosedLoop.tick = evaluate, tick  # type: ignore[method-assign]
    return samples


def at_tick(app: str, solver: str, seed: int, tick: int) -> float:
    """µs of one Stack.evaluate at the state of the given tick of a run (see the module)."""
    found = call_at(Stack, "evaluate", tick, _runner(app, solver, seed).run)
    if found is None:
        raise SystemExit(f"{app}: the run has fewer than {tick} ticks")
    stack, robot, dt, form = found
    rounds = timeit.repeat(
        lambda: stack.evaluate(robot, dt, form), number=500, repeat=7, timer=time.thread_time
    )
    return min(rounds) / 500 * 1e6


def main(argv: list[str]) -> None:
    at = None
    if argv[:1] == ["--at"]:
        at, argv = int(argv[1]), argv[2:]
    if not argv or len(argv) % 3:
        raise SystemExit(__doc__)
    for i in range(0, len(argv), 3):
        app, solver, seed = argv[i], argv[i + 1], int(argv[i + 2])
        run = f"{app}:{solver}:{seed}"
        if at is not None:
            print(f"{run:28s} evaluate at tick {at}: {at_tick(app, solver, seed, at):6.1f} us")
            continue
        s = per_tick(app, solver, seed)
        parts = "  ".join(
            f"{k} {statistics.fmean(v):6.1f} / {statistics.median(v):6.1f}" for k, v in s.items()
        )
        print(f"{run:28s} us per tick, mean / median: {parts}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
