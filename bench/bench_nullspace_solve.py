"""The null-space solver's own CPU time per control tick: NullspaceSolver.solve minus
Stack.evaluate (the tasks' and constraints' terms), over a whole application run.

Usage (from a worktree's root, which it imports)::

    python bench/bench_nullspace_solve.py APP SEED [--runs N] [--count]

Prints thread-CPU µs per tick of solve, of evaluate and of their difference (median of the
runs' means), and with ``--count`` the C-level calls (numpy and others) the solver's own part
makes per tick, by name (sys.setprofile, slow).
"""

from __future__ import annotations

import argparse
import collections
import os
import statistics
import sys
import time

sys.path.insert(0, os.getcwd())

from wbcf import apps, stack
from wbcf.graph import GraphRunner, load_graph
from wbcf.solvers.nullspace import NullspaceSolver

clock = time.thread_time_ns
#: Ticks not counted by ``--count`` (the first imports SciPy's LAPACK).
WARMUP = 5


def run(app: str, seed: int, count: bool) -> tuple[float, float, int, collections.Counter[str]]:
    """One run: (solve ns, evaluate ns, ticks, calls of the solver's own part by name)."""
    totals = {"solve": 0, "evaluate": 0, "ticks": 0}
    calls: collections.Counter[str] = collections.Counter()
    depth = {"evaluate": 0}
    evaluate, solve = stack.Stack.evaluate, NullspaceSolver.solve

    def profiler(frame, event, arg):  # type: ignore[no-untyped-def]
        if depth["evaluate"]:
            return
        if event == "c_call":
            calls[getattr(arg, "__qualname__", None) or getattr(arg, "__name__", repr(arg))] += 1
        elif event == "call":
            code = frame.f_code
            calls[f"{os.path.basename(code.co_filename)}:{code.co_name}"] += 1

    def timed_evaluate(self, *a, **k):  # type: ignore[no-untyped-def]
        depth["evaluate"] += 1
        t0 = clock()
        try:
            return evaluate(self, *a, **k)
        finally:
            totals["evaluate"] += clock() - t0
            depth["evaluate"] -= 1

    def timed_solve(self, *a, **k):  # type: ignore[no-untyped-def]
        if count and totals["ticks"] >= WARMUP:
            sys.setprofile(profiler)
        t0 = clock()
        try:
            return solve(self, *a, **k)
        finally:
            totals["solve"] += clock() - t0
            totals["ticks"] += 1
            sys.setprofile(None)

    stack.Stack.evaluate = timed_evaluate  # type: ignore[method-assign]
    NullspaceSolver.solve = timed_solve  # type: ignore[method-assign]
    try:
        GraphRunner(load_graph(apps.path(app)), solver="nullspace", seed=seed).run()
    finally:
        stack.Stack.evaluate, NullspaceSolver.solve = evaluate, solve  # type: ignore[method-assign]
    return totals["solve"], totals["evaluate"], totals["ticks"], calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("app")
    parser.add_argument("seed", type=int)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--count", action="store_true")
    args = parser.parse_args()
    if args.count:
        _, _, ticks, calls = run(args.app, args.seed, True)
        n = ticks - WARMUP
        print(f"calls of the solver's own part: {sum(calls.values()) / n:.1f} per tick")
        for name, k in calls.most_common(40):
            print(f"  {k / n:6.2f}  {name}")
        return
    own, ev, whole = [], [], []
    for _ in range(args.runs):
        s, e, ticks, _ = run(args.app, args.seed, False)
        own.append((s - e) / ticks / 1e3)
        ev.append(e / ticks / 1e3)
        whole.append(s / ticks / 1e3)
    print(
        f"{args.app} nullspace {args.seed}: solve {statistics.median(whole):.1f} µs/tick, "
        f"evaluate {statistics.median(ev):.1f}, own {statistics.median(own):.1f} "
        f"(runs: {', '.join(f'{x:.1f}' for x in own)})"
    )


if __name__ == "__main__":
    main()
