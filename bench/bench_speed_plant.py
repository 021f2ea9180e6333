"""CPU time of each per-tick call of the loop around the controller, at one state of a run.

Usage::

    python bench/bench_speed_plant.py APP SOLVER SEED [--tick N] [--baseline DIR] [--repeat N]

Runs the application's task graph (``wbcf.apps``) to tick ``--tick`` (default 500), stops
it there, and times each call the closed loop makes around the controller every tick, at that
state, warm (the same call again and again: best of 5 rounds of 20,000, thread CPU time; in a
run, where the solver runs between two of them, each costs 2-3 times more): the plant's state,
its "state changed" check, the wrist wrench and the tool weight, the monitor's sense, observe
and command checks, the plant's step with the physics left out (its Python alone), the log's
append, ``all_finite`` and ``finite_vector`` on a joint vector. Measured, never asserted.

``--baseline DIR`` times the same calls in another version of the code (a ``git worktree`` or
``git archive``, the same venv), in fresh processes taking turns (baseline, this one, ...,
``--repeat`` times, default 2), and gives each one's medians and their ratio.

Measured (2026-12-25, third session, load 6, main 6165ed9 against branch plantfast d540dce,
medians of 2, µs a call at tick 500)::

                                       peg_in_hole ns 3   seam_welding hqp 1
    plant.state                          4.41 -> 3.38        4.55 -> 3.45
    plant.wrench(gravity_compensated)    8.74 -> 7.31        8.78 -> 7.34
    plant._tool_weight                   4.64 -> 3.58        4.65 -> 3.16
    monitor.sense (wrist filter: peg)   19.48 -> 13.51      11.03 -> 6.85
    monitor.observe                     11.78 -> 3.57       11.54 -> 3.57
    monitor._within_bounds               4.00 -> 1.83        3.87 -> 1.82
    monitor._annotated                   0.86 -> 0.12        0.90 -> 0.14
    log.append                           1.64 -> 1.02        2.09 -> 1.16
    checks.all_finite (6 joints)         2.20 -> 1.03        2.33 -> 1.04
    checks.finite_vector (6 joints)      2.25 -> 1.04        2.35 -> 1.10
    plant.step, physics left out        25.33 -> 12.94      27.68 -> 14.33
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import timeit
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from source_tree import child_row, import_from  # noqa: E402  (beside this file)


def _use_tree(root: Path) -> None:
    """Import wbcf, with its tasks, constraints, apps and models, from ``root``."""
    import_from(str(root))


def _best(function: Any, number: int = 20000) -> float:
    """µs a call: the best of 5 rounds of ``number`` calls, thread CPU time."""
    rounds = timeit.repeat(function, number=number, repeat=5, timer=time.thread_time)
    return min(rounds) / number * 1e6


def measure(app: str, solver: str, seed: int, at: int) -> dict[str, float]:
    """µs a call of each per-tick call, at tick ``at`` of the run."""
    from wbcf import apps, checks
    from wbcf import loop as loop_module
    from wbcf.graph import GraphRunner, load_graph

    class Stop(Exception):
        pass

    taken: dict[str, Any] = {}
    tick = loop_module.ClosedLoop.tick

    def stopping_tick(self: Any, index: int) -> Any:
        out = tick(self, index)
        if index == at:
            taken["loop"], taken["tick"] = self, out
            raise Stop
        return out

    loop_module.ClosedLoop.tick = stopping_tick  # type: ignore[method-assign]
    try:
        GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed).run()
    except Stop:
        pass
    if "loop" not in taken:
        raise SystemExit(f"{app} ended before tick {at}: choose an earlier --tick")
    loop, last = taken["loop"], taken["tick"]
    plant, monitor, command = loop.plant, loop.monitor, last.command
    state = plant.state()
    plant.forward()
    wrench = plant.wrench(gravity_compensated=True)
    tau = command.tau
    applied, clipped = plant.tau_applied, plant.tau_clipped
    log = loop_module.Log(joint_names=list(plant.joint_names))
    out = {
        "plant.state": _best(plant.state),
        "plant._unchanged": _best(plant._unchanged),
        "plant.wrench(gravity_compensated)": _best(lambda: plant.wrench(gravity_compensated=True)),
        "plant._tool_weight": _best(plant._tool_weight),
        "monitor.sense": _best(lambda: monitor.sense(state.t, state.q, state.v, wrench, True)),
        "monitor.observe": _best(
            lambda: monitor.observe(state.t, state.q, state.v, applied, clipped)
        ),
        "monitor._within_bounds": _best(lambda: monitor._within_bounds(command)),
        "monitor._annotated": _best(lambda: monitor._annotated(command)),
        "log.append": _best(
            lambda: log.append(state.t, state.q, state.v, command, applied, wrench)
        ),
        "checks.all_finite (joints)": _best(lambda: checks.all_finite(state.q)),
        "checks.finite_vector (joints)": _best(lambda: checks.finite_vector("q", state.q)),
    }
    plant._physics = lambda nstep: None  # last: the plant's Python alone, no physics
    out["plant.step, physics left out"] = _best(lambda: plant.step(tau))
    return out


def _child(root: Path, app: str, solver: str, seed: int, at: int) -> dict[str, float]:
    script = str(Path(__file__).resolve())
    return child_row(script, str(root), app, solver, str(seed), "--tick", str(at))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("app")
    parser.add_argument("solver")
    parser.add_argument("seed", type=int)
    parser.add_argument("--tick", type=int, default=500, help="the tick whose state is timed")
    parser.add_argument("--baseline", default=None, metavar="DIR", help="compare with this tree")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each version")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--root", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        _use_tree(Path(args.root))
        print(json.dumps(measure(args.app, args.solver, args.seed, args.tick)))
        return 0
    versions = {"after": ROOT}
    if args.baseline:
        versions = {"before": Path(args.baseline).resolve(), "after": ROOT}
    runs: dict[str, list[dict[str, float]]] = {v: [] for v in versions}
    for _ in range(args.repeat):
        for version, root in versions.items():
            runs[version].append(_child(root, args.app, args.solver, args.seed, args.tick))
    medians = {v: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for v, rs in runs.items()}
    print(
        f"{args.app} {args.solver} {args.seed}, tick {args.tick}: µs of thread CPU time a call, "
        f"warm, medians of {args.repeat} (load {os.getloadavg()[0]:.1f})"
    )
    header = "".join(f"{v:>10s}" for v in versions) + ("     ratio" if args.baseline else "")
    print(f"{'call':40s}{header}")
    for key in medians["after"]:
        row = "".join(f"{medians[v][key]:10.2f}" for v in versions)
        if args.baseline:
            row += f"{medians['after'][key] / medians['before'][key]:10.2f}"
        print(f"{key:40s}{row}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
