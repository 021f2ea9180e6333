"""The stacked QP's own work per tick, this tree's against another tree's, on the same inputs.

Usage::

    python bench/bench_hqp_speed.py [APP:SEED ...] --base /path/to/other/tree [--reps 2]

For each application run (default ``seam_welding:1 peg_in_hole:12``, with the hqp solver) it
runs the closed loop once with this tree, recording what ``HQPSolver.solve`` receives at every
tick (the levels' terms of ``stack.evaluate``, M, h, q̇). It then replays those inputs through
two solvers, this tree's ``wbcf/solvers/hqp.py`` and the other tree's (its ``hqp.py`` and
``qp.py`` loaded under other names; the rest of wbcf is this tree's), alternating which goes
first at every tick, so both see the same load. Each keeps its own state (proxsuite's warm
starts) over the sequence. It prints the thread CPU time of ``solve`` (the stack's evaluation
excluded: it returns the recorded terms) in µs per tick, mean and median, the ratio of the
means, the largest difference of q̈ and τ between the two at any tick (0 when the two give
bit-identical commands), how many ticks differ in a bit of q̈ or τ (the sign of a zero
included), and how many in their status. Measured, never asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import types
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from wbcf import apps
from wbcf.graph import GraphRunner, load_graph
from wbcf.solvers import hqp


class _Recorded:
    """A stack whose evaluation returns the terms recorded for one tick."""

    def __init__(self, levels: list[Any]) -> None:
        self.levels = levels

    def evaluate(self, robot: Any, dt: float, form: Any) -> list[Any]:
        return self.levels


Ticks = list[tuple[_Recorded, types.SimpleNamespace, float]]


def record(app: str, seed: int) -> tuple[Ticks, dict[str, Any]]:
    """The HQP's inputs at every tick of one closed-loop run with this tree, and the
    solver's options."""
    ticks: Ticks = []
    options: dict[str, Any] = {}
    solve = hqp.HQPSolver.solve

    def recording(self: hqp.HQPSolver, stack: Any, robot: Any, dt: float) -> Any:
        levels = stack.evaluate(robot, dt, hqp.Inequalities)
        state = types.SimpleNamespace(
            M=robot.M.copy(),
            h=robot.h.copy(),
            v=robot.v.copy(),
            M_inv=robot.M_inv.copy(),
            nv=robot.nv,
        )
        ticks.append((_Recorded(levels), state, dt))
        options.update(
            backend=self.backend, regularization=self.regularization, tolerance=self.tolerance
        )
        return solve(self, _Recorded(levels), robot, dt)  # type: ignore[arg-type]

    hqp.HQPSolver.solve = recording  # type: ignore[method-assign]
    try:
        GraphRunner(load_graph(apps.path(app)), solver="hqp", seed=seed).run()
    finally:
        hqp.HQPSolver.solve = solve  # type: ignore[method-assign]
    return ticks, options


def load_other(tree: str) -> types.ModuleType:
    """The other tree's hqp module, with its own qp module (under other names)."""
    modules = {}
    for name, replace in (
        ("qp", ()),
        ("hqp", (("from wbcf.solvers.qp import", "from _base_qp import"),)),
    ):
        path = os.path.join(tree, "wbcf", "solvers", f"{name}.py")
        with open(path, encoding="utf-8") as f:
            source = f.read()
        for a, b in replace:
            source = source.replace(a, b)
        module = types.ModuleType(f"_base_{name}")
        module.__file__ = path
        sys.modules[module.__name__] = module
        exec(compile(source, path, "exec"), module.__dict__)
        modules[name] = module
    return modules["hqp"]


def compare(ticks: Ticks, options: dict[str, Any], base: types.ModuleType, reps: int) -> None:
    """Replay the ticks through both solvers, alternating; print the figures."""
    clock = time.thread_time_ns
    for rep in range(reps):
        this, other = hqp.HQPSolver(**options), base.HQPSolver(**options)
        times: dict[int, list[int]] = {id(this): [], id(other): []}
        dqdd = dtau = 0.0
        other_bits = other_status = 0
        for i, (stack, robot, dt) in enumerate(ticks):
            commands = {}
            for solver in (this, other) if i % 2 else (other, this):
                t0 = clock()
                commands[id(solver)] = solver.solve(stack, robot, dt)
                times[id(solver)].append(clock() - t0)
            a, b = commands[id(this)], commands[id(other)]
            dqdd = max(dqdd, float(np.abs(a.qdd - b.qdd).max()))
            dtau = max(dtau, float(np.abs(a.tau - b.tau).max()))
            other_bits += a.qdd.tobytes() != b.qdd.tobytes() or a.tau.tobytes() != b.tau.tobytes()
            other_status += a.status != b.status
        t_this, t_other = times[id(this)], times[id(other)]
        print(
            f"  rep {rep}: base {sum(t_other) / len(t_other) / 1e3:7.1f} µs/tick "
            f"(median {statistics.median(t_other) / 1e3:6.1f}), this "
            f"{sum(t_this) / len(t_this) / 1e3:7.1f} "
            f"(median {statistics.median(t_this) / 1e3:6.1f}), "
            f"ratio {sum(t_this) / sum(t_other):.3f}; max |Δq̈| {dqdd:.3g} rad/s², "
            f"max |Δτ| {dtau:.3g} N·m; ticks with other bits {other_bits}, other status "
            f"{other_status}; load {os.getloadavg()[0]:.2f}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="*", default=["seam_welding:1", "peg_in_hole:12"])
    parser.add_argument("--base", required=True, help="the other tree (its wbcf/solvers/)")
    parser.add_argument("--reps", type=int, default=2, help="replays per run (default 2)")
    args = parser.parse_args(argv)
    base = load_other(args.base)
    for run in args.runs:
        app, seed = run.split(":")
        ticks, options = record(app, int(seed))
        print(f"{app} hqp {seed}: {len(ticks)} ticks, {options}", flush=True)
        compare(ticks, options, base, args.reps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
