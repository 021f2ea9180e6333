"""CPU time of the task graph's per-tick hooks (GraphPhases.before / after / stop and what
they call), against a baseline tree.

Usage::

    python bench/bench_hooks_speed.py [APP:SOLVER:SEED ...] [--baseline DIR] [--repeat N]

Runs each application's task graph with the graph hook's ``before``, ``after`` and ``stop``
timed by the thread's CPU clock (``time.thread_time_ns``), and inside them the paths'
``drive``, the metrics' ``record``, the gripper's reading, the transitions' conditions
(``Condition.check`` of the phase's transitions) and the phase starts (``_enter``, whose
stack and controller are built on a transition); µs per tick of the whole run. A timed
part's clock readings (``thread_time_ns``, ~1 µs each on a VM) count in its caller's time:
``--hooks-only`` times the three hooks alone, for their own figures. Measured, never asserted.

``--baseline DIR`` compares with another version of the code (a ``git worktree`` of a commit,
the same venv): each version runs ``--repeat`` times (default 2) in fresh processes taking
turns (baseline, this one, ...), and the table gives the medians and their ratio. The child
imports DIR's wbcf, tasks, constraints and apps (``bench/source_tree.py``).

Measured (2026-12-25, 2 cores shared with other jobs, load 2.2-3.4; main 6165ed9 against
branch hooksfast 28ef5c9; ``bench_loop_speed.py --repeat 3``, which times the hooks alone,
medians, µs of thread CPU per tick; the welding recorder's third ``plant.state()`` is gone)::

                         peg_in_hole ns 3   erasing ns 0   seam_welding hqp 1
    GraphPhases.after       56.7 -> 43.8     72.3 -> 64.9      58.7 -> 31.3
    GraphPhases.before      29.5 -> 26.5     60.5 -> 57.7       2.7 -> 2.4
    GraphPhases.stop        22.7 -> 15.9     31.1 -> 21.6      11.6 -> 9.3
    plant.state (2-3 calls) 26.5 -> 23.2     27.7 -> 28.5      32.1 -> 23.4

In the loop a numpy or pybind call costs 2-6 µs of thread CPU (its code and data are out of
the caches after the solver and MuJoCo), 3-5 times what a warm ``timeit`` loop says: the first
applied force of a tick ~17 µs (the frame's transform 6, its rotation 2, the slice 1, the
product 3, the negation 2, the read-only flag 2), warm 3.8 µs. What the hooks save is the
calls they no longer make.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from source_tree import Timers, child_row, import_from  # noqa: E402  (beside this file)

RUNS = ("peg_in_hole:nullspace:3", "erasing:nullspace:0", "seam_welding:hqp:1")


def measure(app: str, solver: str, seed: int, parts: bool = True) -> dict[str, Any]:
    """One run: µs of thread CPU time per tick of each hook and part, and calls per tick."""
    from wbcf import apps
    from wbcf import loop as loop_module
    from wbcf.graph import GraphRunner, load_graph
    from wbcf.graph import runner as runner_module

    timers = Timers()
    timed = timers.timed

    graph_runner = GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed)
    for name in ("before", "after", "stop", "_enter"):
        timed(runner_module.GraphPhases, name, f"GraphPhases.{name}")
    if parts:
        _time_parts(graph_runner, timed)
    timed(loop_module.ClosedLoop, "tick", "tick")
    result = graph_runner.run()
    return {"outcome": result.outcome, **timers.per_tick()}


def _time_parts(graph_runner: Any, timed: Any) -> None:
    """Time the parts of the hooks: the paths' drive, the gripper's reading, the metrics'
    record, the transitions' conditions."""
    from wbcf.graph import model
    from wbcf.graph import runner as runner_module

    timed(model.ActivePath, "drive", "  ActivePath.drive")
    timed(runner_module, "read_gripper", "  read_gripper")
    if graph_runner.graph.metrics is not None:
        kind = type(graph_runner.graph.metrics())
        timed(kind, "record", f"  {kind.__name__}.record")
    conditions = {
        type(tr.condition)
        for phase in graph_runner.graph.phases.values()
        for tr in phase.transitions
    }
    for kind in conditions:  # the transitions' own (a wrapped one's inner check in it)
        timed(kind, "check", f"  {kind.__name__}.check")


def _child(root: Path, spec: str, parts: bool) -> dict[str, Any]:
    extra = [] if parts else ["--hooks-only"]
    return child_row(str(Path(__file__).resolve()), str(root), spec, *extra)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", default=list(RUNS), help="APP:SOLVER:SEED")
    parser.add_argument("--baseline", default=None, metavar="DIR", help="compare with this tree")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each version")
    parser.add_argument("--json", default=None, help="write every run here")
    parser.add_argument("--hooks-only", action="store_true", help="time the hooks alone")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--root", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        import_from(str(Path(args.root)))
        app, solver, seed = args.runs[0].split(":")
        print(json.dumps(measure(app, solver, int(seed), parts=not args.hooks_only)))
        return 0
    versions = {"after": ROOT}
    if args.baseline:
        versions = {"before": Path(args.baseline).resolve(), "after": ROOT}
    everything: dict[str, Any] = {}
    for spec in args.runs:
        runs: dict[str, list[dict[str, Any]]] = {v: [] for v in versions}
        for _ in range(args.repeat):
            for version, root in versions.items():
                runs[version].append(_child(root, spec, not args.hooks_only))
        everything[spec] = runs
        keys = sorted({k for rs in runs.values() for r in rs for k in r["us"]})
        medians = {
            v: {k: statistics.median(r["us"].get(k, 0.0) for r in rs) for k in keys}
            for v, rs in runs.items()
        }
        per_tick = runs["after"][0]["per_tick"]
        print(
            f"{spec}: µs of thread CPU time per tick, medians of {args.repeat} "
            f"(load {os.getloadavg()[0]:.1f}; outcomes "
            f"{sorted({r['outcome'] for rs in runs.values() for r in rs})})"
        )
        header = "".join(f"{v:>10s}" for v in versions) + ("     ratio" if args.baseline else "")
        print(f"{'part':34s}{header}  calls/tick")
        for key in sorted(keys, key=lambda k: -medians["after"][k]):
            row = "".join(f"{medians[v][key]:10.1f}" for v in versions)
            if args.baseline:
                before = medians["before"][key]
                row += f"{medians['after'][key] / before:10.2f}" if before else f"{'':10s}"
            print(f"{key:34s}{row}  {per_tick.get(key, 0.0):.2f}")
        print(flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(everything, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
