"""The null-space controller's parts at one state of an application run, timed again and again:
a comparison of two versions of the code that a loaded machine disturbs less than whole runs.

    .venv/bin/python bench/bench_tasks2_fixed.py APP SEED TICK [APP SEED TICK ...]

Run from a worktree's root (it imports the current directory's tree: tasks, constraints and
apps included); to compare two versions run it from each root in turn, alternating, with the
same interpreter. The run (null-space solver) stops at tick TICK; then, at that state, each
part is called 300 times in 9 rounds and the fastest round kept (thread CPU, µs a call):
``robot.update`` (same q, q̇, wrench), ``evaluate`` (Stack.evaluate: the tasks' and
constraints' terms), ``solve-evaluate`` (NullspaceSolver.solve on those terms, recorded) and
``update+solve`` (a tick's controller: update, then solve with its evaluation). A task's
state (a force integral) moves on between calls; its cost does not.
"""

from __future__ import annotations

import os
import sys
import time
import timeit
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from source_tree import call_at, import_from

import_from(os.getcwd())

from wbcf import apps  # noqa: E402
from wbcf.constraints.constraint import Locks  # noqa: E402
from wbcf.graph import GraphRunner, load_graph  # noqa: E402
from wbcf.solvers.nullspace import NullspaceSolver  # noqa: E402


class _Recorded:
    """A stack whose evaluation returns terms evaluated once."""

    def __init__(self, levels: Any) -> None:
        self.levels = levels

    def evaluate(self, robot: Any, dt: float, form: Any) -> Any:
        return self.levels


def _state_at(app: str, seed: int, tick: int) -> dict[str, Any]:
    """The solver, stack, robot and dt of the run's tick ``tick`` (1 = first)."""
    runner = GraphRunner(load_graph(apps.path(app)), solver="nullspace", seed=seed)
    found = call_at(NullspaceSolver, "solve", tick, runner.run)
    if found is None:
        raise SystemExit(f"{app}: the run has fewer than {tick} ticks")
    return dict(zip(("solver", "stack", "robot", "dt"), found, strict=True))


def measure(app: str, seed: int, tick: int) -> dict[str, float]:
    state = _state_at(app, seed, tick)
    solver, stack, robot, dt = state["solver"], state["stack"], state["robot"], state["dt"]
    q, v = robot.q.copy(), robot.v.copy()
    wrench = None if robot.wrench is None else robot.wrench.copy()
    recorded = _Recorded(stack.evaluate(robot, dt, Locks))

    def controller() -> None:
        robot.update(q, v, wrench)
        solver.solve(stack, robot, dt)

    parts = {
        "robot.update": lambda: robot.update(q, v, wrench),
        "evaluate": lambda: stack.evaluate(robot, dt, Locks),
        "solve-evaluate": lambda: solver.solve(recorded, robot, dt),
        "update+solve": controller,
    }
    return {
        name: min(timeit.repeat(call, number=300, repeat=9, timer=time.thread_time)) / 300 * 1e6
        for name, call in parts.items()
    }


def main(argv: list[str]) -> None:
    if not argv or len(argv) % 3:
        raise SystemExit(__doc__)
    for i in range(0, len(argv), 3):
        app, seed, tick = argv[i], int(argv[i + 1]), int(argv[i + 2])
        found = measure(app, seed, tick)
        print(
            f"{app}:nullspace:{seed} at tick {tick}, us a call: "
            + " | ".join(f"{k} {v:6.1f}" for k, v in found.items()),
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:])
