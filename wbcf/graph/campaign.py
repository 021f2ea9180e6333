"""A campaign: one task graph run over many seeds (and solvers), and its summary table.

The seed selects what a scene builds differently from run to run (a peg board's hole offset);
the graph's metrics score each run. ``wbcf campaign FILE --seeds N`` runs it from the command
line, prints the table and writes everything as JSON.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from wbcf.graph.loader import load_graph
from wbcf.graph.runner import GraphRunner


def run_seed(
    file: str | Path, seed: int, solver: str | None = None, sets: Sequence[str] = ()
) -> dict[str, Any]:
    """One run of a graph file: its summary (outcome, phases, stored values, metrics), the
    solver, the seed and the wall time [s]."""
    graph = load_graph(file, sets=list(sets))
    runner = GraphRunner(graph, solver=solver, seed=seed)
    wall = time.perf_counter()
    result = runner.run()
    summary = result.summary()
    summary["solver"] = solver or graph.solver
    summary["wall_time_s"] = time.perf_counter() - wall
    summary["ticks_not_ok"] = int(len(result.log.ok) - sum(result.log.ok))
    return summary


def _run(args: tuple[str, int, str | None, tuple[str, ...]]) -> dict[str, Any]:
    return run_seed(*args)


def run_campaign(
    file: str | Path,
    seeds: Iterable[int],
    solvers: Sequence[str | None] = (None,),
    sets: Sequence[str] = (),
    jobs: int = 1,
    on_run: Callable[[dict[str, Any], int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Every (solver, seed) run of a graph file, in ``jobs`` processes; ``on_run(summary,
    done, total)`` is called as each finishes. The runs come back ordered by solver and seed."""
    load_graph(file, sets=list(sets))  # every problem of the file before anything runs
    work = [(str(file), seed, solver, tuple(sets)) for solver in solvers for seed in seeds]
    runs: list[dict[str, Any]] = []
    if jobs <= 1:
        for item in work:
            runs.append(_run(item))
            if on_run is not None:
                on_run(runs[-1], len(runs), len(work))
    else:
        with ProcessPoolExecutor(jobs) as pool:
            futures = [pool.submit(_run, item) for item in work]
            for future in as_completed(futures):
                runs.append(future.result())
                if on_run is not None:
                    on_run(runs[-1], len(runs), len(work))
    return sorted(runs, key=lambda r: (str(r["solver"]), int(r["seed"])))


def _stats(values: Sequence[float]) -> dict[str, float]:
    finite = np.asarray([v for v in values if isinstance(v, int | float) and math.isfinite(v)])
    if not finite.size:
        return {"n": 0}
    return {
        "n": int(finite.size),
        "min": float(finite.min()),
        "median": float(np.median(finite)),
        "mean": float(finite.mean()),
        "max": float(finite.max()),
    }


def summarize(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per solver: runs, successes (outcome), passed (the metrics' criteria), the
    statistics of the duration, of the time in each phase and of every numeric metric."""
    rows = []
    for solver in sorted({str(r["solver"]) for r in runs}):
        group = [r for r in runs if str(r["solver"]) == solver]
        phase_names = list(dict.fromkeys(p["name"] for r in group for p in r["phases"]))
        metric_names = list(
            dict.fromkeys(
                k
                for r in group
                for k, v in r["metrics"].items()
                if isinstance(v, int | float) and not isinstance(v, bool)
            )
        )
        rows.append(
            {
                "solver": solver,
                "runs": len(group),
                "successes": sum(r["outcome"] == "success" for r in group),
                "passed": sum(
                    bool(r["metrics"].get("passed", r["outcome"] == "success")) for r in group
                ),
                "failed_seeds": [r["seed"] for r in group if r["outcome"] != "success"],
                "duration_s": _stats([r["duration_s"] for r in group]),
                "wall_time_s": _stats([r["wall_time_s"] for r in group]),
                "phase_time_s": {
                    name: _stats(
                        [
                            sum(p["end_s"] - p["start_s"] for p in r["phases"] if p["name"] == name)
                            for r in group
                        ]
                    )
                    for name in phase_names
                },
                "metrics": {
                    name: _stats([r["metrics"].get(name) for r in group]) for name in metric_names
                },
            }
        )
    return rows


def format_runs(runs: Sequence[dict[str, Any]]) -> str:
    """One line per run."""
    lines = []
    for r in runs:
        metrics = " ".join(
            f"{k} {v:.4g}"
            for k, v in r["metrics"].items()
            if isinstance(v, int | float) and not isinstance(v, bool)
        )
        passed = r["metrics"].get("passed")
        mark = "" if passed is None else (" passed" if passed else " NOT passed")
        lines.append(
            f"{r['solver']:>9} seed {r['seed']:>3} {r['outcome']:>7}{mark} "
            f"{r['duration_s']:7.2f} s (wall {r['wall_time_s']:5.1f} s) {metrics}"
        )
    return "\n".join(lines)


def format_summary(rows: Sequence[dict[str, Any]]) -> str:
    """The campaign's table: per solver, successes and median / max of each measurement."""
    lines = []
    for row in rows:
        lines.append(
            f"solver {row['solver']}: {row['successes']}/{row['runs']} succeeded, "
            f"{row['passed']}/{row['runs']} passed"
            + (f" (failed seeds {row['failed_seeds']})" if row["failed_seeds"] else "")
        )
        lines.append(f"  {'':<28} {'min':>11} {'median':>11} {'mean':>11} {'max':>11}")

        def line(label: str, s: dict[str, float]) -> str:
            if not s.get("n"):
                return f"  {label:<28} {'—':>11}"
            return (
                f"  {label:<28} {s['min']:>11.4g} {s['median']:>11.4g} {s['mean']:>11.4g} "
                f"{s['max']:>11.4g}"
            )

        lines.append(line("duration [s]", row["duration_s"]))
        for name, s in row["phase_time_s"].items():
            lines.append(line(f"time in {name} [s]", s))
        for name, s in row["metrics"].items():
            lines.append(line(name, s))
        lines.append(line("wall time [s]", row["wall_time_s"]))
    return "\n".join(lines)


__all__ = ["format_runs", "format_summary", "run_campaign", "run_seed", "summarize"]
