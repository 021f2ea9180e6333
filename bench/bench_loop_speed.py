"""CPU time of each part of a control tick of an application run, against a baseline tree.

Usage::

    python bench/bench_loop_speed.py APP SOLVER SEED [--baseline DIR] [--repeat N] [--json out.json]

Runs the application's task graph (``wbcf.apps``) with every part of the closed loop's tick
timed by the thread's CPU clock (``time.thread_time_ns``: the time the tick ran on a core,
what moves least with the load of a shared machine): the monitor's sense (guards, wrist wrench,
tool weight, filter), each hook's ``before`` / ``after`` / ``stop``, the command (the
controller's step and, inside it, the solver's), the plant's step, state and forward, the
monitor's observe and the log; it prints each part in µs per tick and how often a tick calls
it. Measured, never asserted.

``--baseline DIR`` compares with another version of the code (a ``git worktree`` or ``git
archive`` of a commit, the same venv): each version runs ``--repeat`` times (default 2) in
fresh processes taking turns (baseline, this one, ...), so both see the same load, and the
table gives each version's medians and their ratio. The baseline's ``wbcf.apps``,
``wbcf.tasks`` and ``wbcf.constraints`` are its own: an editable install maps those packages
to the installed tree whatever ``sys.path`` says, so the child imports them from DIR
(``bench/source_tree.py``).

Measured (2026-12-25, 2 cores shared with other jobs, load 1.3-2.9; main 8a5f5de against
branch loopfast 5366eb2, medians of 3, µs per tick; the solver's, unchanged, moved by ±3 %)::

                         peg_in_hole ns 11   erasing ns 0   seam_welding hqp 1
    sense                     62 -> 50         71 -> 56          60 -> 46
    hooks' after              61 -> 50         78 -> 62          79 -> 51
    hooks' before             36 -> 28         50 -> 50           3 -> 2
    hooks' stop               23 -> 19         31 -> 27          11 -> 11
    monitor.observe           24 -> 21         26 -> 23          26 -> 22
    plant.step (2 mj_step)   191 -> 182       157 -> 140        141 -> 126
    all of the above         437 -> 393       461 -> 405        372 -> 307
    tick                     972 -> 941      1069 -> 1028      1387 -> 1290

Measured (2026-12-25, third session, load 5.5; main 6165ed9 against branch plantfast, medians
of 3, µs per tick; ``--repeat 3``)::

                         peg_in_hole ns 3   seam_welding hqp 1
    plant.step              216 -> 180         139 -> 96
    sense                    59 -> 48           50 -> 35
    plant.state (2x, 3x)     25 -> 17           30 -> 21
    plant.forward (2x, 3x)   17 -> 12           15 -> 9
    monitor.observe          25 -> 8            24 -> 8
    log.append              7.6 -> 6.1         9.7 -> 7.8
    robot.update             44 -> 41           54 -> 46
    tick                    971 -> 898        1187 -> 1051
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from source_tree import Timers, child_row, import_from  # noqa: E402  (beside this file)


def _use_tree(root: Path) -> None:
    """Import wbcf, with its tasks, constraints, apps and models, from ``root``."""
    import_from(str(root))


def measure(app: str, solver: str, seed: int) -> dict[str, Any]:
    """One run: µs of thread CPU time per tick of each part, and calls per tick."""
    from wbcf import apps
    from wbcf import loop as loop_module
    from wbcf.graph import GraphRunner, load_graph

    timers = Timers()
    total, calls, timed = timers.total, timers.calls, timers.timed
    clock = time.thread_time_ns

    wrapped: dict[int, Any] = {}
    runner = GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed)
    tick = loop_module.ClosedLoop.tick

    def timed_tick(self: Any, index: int) -> Any:
        if index == 0:
            plant = self.plant
            for name in ("step", "forward", "state"):
                timed(plant, name, f"plant.{name}")
            timed(self, "_sense", "sense")
            timed(self.log, "append", "log.append")
            timed(self.monitor, "observe", "monitor.observe")
            timed(self.monitor, "command", "monitor.command (controller in it)")
            for hook in self.hooks:
                for name in ("before", "after", "stop"):
                    if loop_module._implements(hook, name):
                        timed(hook, name, f"{type(hook).__name__}.{name}")
        controller = self.controller
        if controller is not None:  # each phase's controller; its solver and robot, once
            for owner, name, label in (
                (controller, "step", "  controller.step"),
                (controller.solver, "solve", "    solver.solve"),
                (controller.robot, "update", "    robot.update"),
            ):
                if id(owner) not in wrapped:
                    wrapped[id(owner)] = owner  # kept alive: its id stays its own
                    timed(owner, name, label)
        start = clock()
        try:
            return tick(self, index)
        finally:
            total["tick"] += clock() - start
            calls["tick"] += 1

    loop_module.ClosedLoop.tick = timed_tick  # type: ignore[method-assign]
    result = runner.run()
    return {"outcome": result.outcome, **timers.per_tick()}


def _child(root: Path, app: str, solver: str, seed: int) -> dict[str, Any]:
    return child_row(str(Path(__file__).resolve()), str(root), app, solver, str(seed))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("app")
    parser.add_argument("solver")
    parser.add_argument("seed", type=int)
    parser.add_argument("--baseline", default=None, metavar="DIR", help="compare with this tree")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each version")
    parser.add_argument("--json", default=None, help="write the medians here")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--root", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        _use_tree(Path(args.root))
        print(json.dumps(measure(args.app, args.solver, args.seed)))
        return 0
    versions = {"after": ROOT}
    if args.baseline:
        versions = {"before": Path(args.baseline).resolve(), "after": ROOT}
    runs: dict[str, list[dict[str, Any]]] = {v: [] for v in versions}
    for _ in range(args.repeat):
        for version, root in versions.items():
            runs[version].append(_child(root, args.app, args.solver, args.seed))
    medians = {
        v: {k: statistics.median(r["us"].get(k, 0.0) for r in rs) for k in rs[0]["us"]}
        for v, rs in runs.items()
    }
    per_tick = runs["after"][0]["per_tick"]
    print(
        f"{args.app} {args.solver} {args.seed}: µs of thread CPU time per tick, medians of "
        f"{args.repeat} (load {os.getloadavg()[0]:.1f})"
    )
    header = "".join(f"{v:>10s}" for v in versions) + ("     ratio" if args.baseline else "")
    print(f"{'part':40s}{header}  calls/tick")
    for key in sorted(medians["after"], key=lambda k: -medians["after"][k]):
        row = "".join(f"{medians[v].get(key, 0.0):10.1f}" for v in versions)
        if args.baseline:
            before = medians["before"].get(key, 0.0)
            row += f"{medians['after'][key] / before:10.2f}" if before else f"{'':10s}"
        print(f"{key:40s}{row}  {per_tick.get(key, 0.0):.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"medians": medians, "runs": runs}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
