"""Real-time factor of the applications' regression runs, without video.

Usage::

    python bench/bench_apps.py [--json out.json] [--profile APP:SOLVER:SEED] [--top N]
    python bench/bench_apps.py --floor [--json out.json]
    python bench/bench_apps.py --baseline DIR [--repeat N] [--json out.json]
    python bench/bench_apps.py --jobs N [--json out.json]

Runs every run of the applications' regression tests (tests/reference/apps.json and
welding.json: each app, solver and seed the suite checks against stored metrics), one after
the other in this process, headless and without video, and prints for each: the simulated
time, the closed loop's wall time (``RunResult.timing["simulate_s"]``, what the run's summary
reports as ``wall_time_s``), the same run's CPU time (``time.process_time``: what moves least
with the load of a shared machine), the time to build the runner (load, robot, scene), and the
real-time factors (simulated over wall time, and over CPU time). Last, the whole suite's: all
simulated time over all wall time. Measured, never asserted.

``--profile APP:SOLVER:SEED`` runs that one under cProfile instead and prints the ``--top``
functions by internal time: where a tick's time goes.

``--floor`` measures what any controller of this design pays a tick before it computes
anything: each regression run is run once in closed loop, then its logged torque commands are
replayed open loop on a fresh plant of the same scene (``MujocoPlant.step``: the two physics
steps and the plant's Python) with one pinocchio pass a tick (``Robot.update`` at the plant's
state: what every task reads). The CPU time of that floor, against the closed loop's, says how
much of a tick the controller and the loop take, and what is left of the 400 µs a 2 ms tick
may cost at 5× real time. The replay starts from the same state and, while the graph changes
nothing in the plant between ticks, follows the closed loop's trajectory (its largest
difference in q is printed).

``--jobs N`` runs the suite as the test suite does on a machine of N cores (``pytest -n N``):
the runs in N worker processes at once (each takes the next run when it is free), each in a
fresh process (imports and build included), and prints the suite's real-time factor over the
elapsed wall time, from the first process started to the last one ended, beside each run's
own.

``--baseline DIR`` compares with another version of the code: DIR is a source tree of it (a
``git worktree`` or ``git archive`` of a commit; the same venv, its packages found first on
``PYTHONPATH``). Each run is timed ``--repeat`` times (default 2) in each version, in fresh
processes that take turns (baseline, this one, baseline, ...), so both see the same load; the
table gives each version's medians and the ratio, and the suite's real-time factors (all
simulated time over all wall or CPU time, of the medians).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def regression_runs() -> list[tuple[str, str, int]]:
    """(app, solver, seed) of every stored reference run of the applications."""
    runs = []
    for name in ("apps", "welding"):
        reference = json.loads((ROOT / "tests" / "reference" / f"{name}.json").read_text())
        for app, by_solver in reference["runs"].items():
            for solver, by_seed in by_solver.items():
                runs += [(app, solver, int(seed)) for seed in by_seed]
    return runs


def one(app: str, solver: str, seed: int) -> dict[str, Any]:
    """Build and run one application run; its times."""
    from wbcf import apps
    from wbcf.graph import GraphRunner, load_graph

    start = time.perf_counter()
    runner = GraphRunner(load_graph(apps.path(app)), solver=solver, seed=seed)
    build = time.perf_counter() - start
    cpu = time.process_time()
    result = runner.run()
    cpu = time.process_time() - cpu
    wall = result.timing["simulate_s"]
    return {
        "app": app,
        "solver": solver,
        "seed": seed,
        "outcome": result.outcome,
        "simulated_s": result.duration,
        "ticks": len(result.log.t),
        "wall_s": wall,
        "cpu_s": cpu,
        "build_s": build,
        "real_time_factor": result.duration / wall,
        "cpu_real_time_factor": result.duration / cpu,
    }


RUN_HEADER = (
    f"{'run':<30} {'sim s':>6} {'wall s':>7} {'CPU s':>6} {'build s':>7} {'×RT':>6}"
    f" {'×RT CPU':>8} {'µs/tick':>8}"
)


def _run_line(row: dict[str, Any]) -> str:
    """A row of :func:`one` under ``RUN_HEADER``."""
    name = f"{row['app']} {row['solver']} {row['seed']}"
    return (
        f"{name:<30} {row['simulated_s']:>6.2f} {row['wall_s']:>7.2f} "
        f"{row['cpu_s']:>6.2f} {row['build_s']:>7.2f} {row['real_time_factor']:>6.2f} "
        f"{row['cpu_real_time_factor']:>8.2f} {1e6 * row['cpu_s'] / row['ticks']:>8.0f}"
    )


def floor(app: str, solver: str, seed: int) -> dict[str, Any]:
    """The closed loop's CPU per tick, and the floor's: its logged commands replayed on a fresh
    plant with one pinocchio pass a tick (see the module docstring)."""
    from wbcf import apps
    from wbcf.graph import GraphRunner, load_graph

    graph = load_graph(apps.path(app))
    closed = GraphRunner(graph, solver=solver, seed=seed)
    cpu = time.process_time()
    result = closed.run()
    cpu = time.process_time() - cpu
    ticks = len(result.log.t)
    replay = GraphRunner(graph, solver=solver, seed=seed)
    plant, robot = replay.plant, replay.robot
    plant.reset(graph.q0)
    clock = time.thread_time_ns
    physics = pinocchio = 0
    q_error = 0.0
    for i, tau in enumerate(result.log.tau_applied):
        state = plant.state()
        q_error = max(q_error, float(abs(state.q - result.log.q[i]).max()))
        start = clock()
        robot.update(state.q, state.v)
        middle = clock()
        plant.step(tau)
        physics += clock() - middle
        pinocchio += middle - start
    return {
        "app": app,
        "solver": solver,
        "seed": seed,
        "ticks": ticks,
        "simulated_s": result.duration,
        "tick_us": 1e6 * graph.control_dt,  # a tick's simulated time
        "closed_us": 1e6 * cpu / ticks,
        "plant_us": 1e-3 * physics / ticks,
        "pinocchio_us": 1e-3 * pinocchio / ticks,
        "replay_q_error": q_error,
    }


def floors(json_path: str | None) -> int:
    """:func:`floor` of every regression run: a table, and the suite's."""
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} at the start")
    print(
        f"{'run':<30} {'closed µs/tick':>14} {'plant':>6} {'pinocchio':>9} {'floor':>6} "
        f"{'floor ×RT':>9} {'controller+loop':>15} {'replay Δq':>9}"
    )
    rows = []
    for app, solver, seed in regression_runs():
        row = floor(app, solver, seed)
        rows.append(row)
        base = row["plant_us"] + row["pinocchio_us"]
        print(
            f"{f'{app} {solver} {seed}':<30} {row['closed_us']:>14.0f} {row['plant_us']:>6.0f} "
            f"{row['pinocchio_us']:>9.0f} {base:>6.0f} {row['tick_us'] / base:>9.2f} "
            f"{row['closed_us'] - base:>15.0f} {row['replay_q_error']:>9.1e}",
            flush=True,
        )
    ticks = sum(r["ticks"] for r in rows)
    closed = sum(r["closed_us"] * r["ticks"] for r in rows) / ticks
    plant = sum(r["plant_us"] * r["ticks"] for r in rows) / ticks
    pinocchio = sum(r["pinocchio_us"] * r["ticks"] for r in rows) / ticks
    budget = sum(r["tick_us"] * r["ticks"] for r in rows) / ticks / 5.0  # µs a tick at 5×
    simulated = sum(r["simulated_s"] for r in rows)
    print(
        f"suite: {ticks} ticks, {simulated:.1f} s simulated; per tick closed loop {closed:.0f} µs "
        f"({simulated / (closed * ticks * 1e-6):.2f}× real time in CPU), plant {plant:.0f} µs, "
        f"pinocchio pass {pinocchio:.0f} µs: the floor is {plant + pinocchio:.0f} µs "
        f"({simulated / ((plant + pinocchio) * ticks * 1e-6):.2f}× real time); at 5× the "
        f"controller and the loop would have {budget - plant - pinocchio:.0f} µs a tick"
    )
    return _finish(rows, json_path)


def _finish(rows: list[dict[str, Any]], json_path: str | None) -> int:
    """The load at the end, the rows to ``json_path`` if given; the exit code."""
    print(f"load {os.getloadavg()[0]:.2f} at the end")
    if json_path:
        Path(json_path).write_text(json.dumps({"runs": rows}, indent=1))
    return 0


def _in_process(code: Path, app: str, solver: str, seed: int) -> dict[str, Any]:
    """One run in a fresh process whose ``wbcf`` (and apps, tasks, constraints) is ``code``."""
    env = dict(os.environ, PYTHONPATH=str(code))
    argv = [sys.executable, str(Path(__file__).resolve()), "--one", f"{app}:{solver}:{seed}"]
    out = subprocess.run(argv, env=env, cwd=code, capture_output=True, text=True, check=False)
    if out.returncode:
        raise RuntimeError(f"{code}: {app} {solver} {seed} failed:\n{out.stderr[-2000:]}")
    row: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return row


def in_parallel(jobs: int, json_path: str | None) -> int:
    """Every regression run, ``jobs`` fresh processes at a time, in the order of the tests'
    references (as a free worker takes the next): the suite's elapsed wall time, everything
    included."""
    from concurrent.futures import ThreadPoolExecutor

    runs = regression_runs()
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} at the start, {jobs} jobs")
    start = time.perf_counter()
    with ThreadPoolExecutor(jobs) as pool:  # each thread waits on its own process
        futures = [pool.submit(_in_process, ROOT, *run) for run in runs]
        rows = [f.result() for f in futures]
    elapsed = time.perf_counter() - start
    print(RUN_HEADER)
    for row in rows:
        print(_run_line(row))
    simulated = sum(r["simulated_s"] for r in rows)
    cpu = sum(r["cpu_s"] for r in rows)
    print(
        f"suite on {jobs} processes: {simulated:.2f} s simulated in {elapsed:.2f} s elapsed "
        f"(imports and builds included): {simulated / elapsed:.2f}× real time; "
        f"one process at a time would take its {cpu:.2f} s of loop CPU "
        f"({simulated / cpu:.2f}× real time)"
    )
    return _finish(rows, json_path)


def compare(baseline: Path, repeat: int, json_path: str | None) -> int:
    """Every regression run in the baseline and in this tree, taking turns: medians."""
    codes = {"before": baseline.resolve(), "after": ROOT}
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} at the start")
    print(f"before: {codes['before']}, after: {codes['after']}, {repeat} runs each, taking turns")
    head = f"{'run':<28} {'sim s':>6}"
    for name in codes:
        head += f" {name + ' wall':>11} {'CPU':>6} {'µs/tick':>7}"
    print(head + f" {'CPU ratio':>9}")
    rows: list[dict[str, Any]] = []
    for app, solver, seed in regression_runs():
        samples: dict[str, list[dict[str, Any]]] = {name: [] for name in codes}
        for _ in range(repeat):
            for name, code in codes.items():
                samples[name].append(_in_process(code, app, solver, seed))
        row: dict[str, Any] = {"app": app, "solver": solver, "seed": seed, "samples": samples}
        line = f"{f'{app} {solver} {seed}':<28} {samples['after'][0]['simulated_s']:>6.2f}"
        for name in codes:
            ticks = samples[name][0]["ticks"]
            wall = statistics.median(r["wall_s"] for r in samples[name])
            cpu = statistics.median(r["cpu_s"] for r in samples[name])
            row[name] = {
                "wall_s": wall,
                "cpu_s": cpu,
                "simulated_s": samples[name][0]["simulated_s"],
            }
            line += f" {wall:>11.2f} {cpu:>6.2f} {1e6 * cpu / ticks:>7.0f}"
        ratio = row["before"]["cpu_s"] / row["after"]["cpu_s"]
        print(line + f" {ratio:>9.2f}", flush=True)
        rows.append(row)
    for name in codes:
        simulated = sum(r[name]["simulated_s"] for r in rows)
        wall = sum(r[name]["wall_s"] for r in rows)
        cpu = sum(r[name]["cpu_s"] for r in rows)
        print(
            f"suite {name}: {simulated:.2f} s simulated, wall {wall:.2f} s "
            f"({simulated / wall:.2f}× real time), CPU {cpu:.2f} s "
            f"({simulated / cpu:.2f}× real time)"
        )
    return _finish(rows, json_path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None)
    parser.add_argument("--profile", default=None, metavar="APP:SOLVER:SEED")
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument("--baseline", default=None, metavar="DIR", help="compare with this tree")
    parser.add_argument("--repeat", type=int, default=2, help="with --baseline: runs of each")
    parser.add_argument("--floor", action="store_true", help="the plant + pinocchio floor")
    parser.add_argument("--jobs", type=int, default=None, help="the suite on N processes")
    parser.add_argument("--one", default=None, metavar="APP:SOLVER:SEED", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:  # a child of --baseline: one run, its row as the last line
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from source_tree import import_from

        import_from(os.getcwd())  # the tree's tasks, constraints and apps too
        app, solver, seed = args.one.split(":")
        print(json.dumps(one(app, solver, int(seed))))
        return 0
    if args.floor:
        return floors(args.json)
    if args.jobs:
        return in_parallel(args.jobs, args.json)
    if args.baseline:
        return compare(Path(args.baseline), args.repeat, args.json)
    if args.profile:
        app, solver, seed = args.profile.split(":")
        profile = cProfile.Profile()
        profile.enable()
        row = one(app, solver, int(seed))
        profile.disable()
        print(json.dumps(row, indent=1))
        pstats.Stats(profile).sort_stats("tottime").print_stats(args.top)
        return 0
    rows = []
    print(f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} at the start")
    print(RUN_HEADER)
    for app, solver, seed in regression_runs():
        row = one(app, solver, seed)
        rows.append(row)
        print(_run_line(row), flush=True)
    simulated = sum(r["simulated_s"] for r in rows)
    wall = sum(r["wall_s"] for r in rows)
    cpu = sum(r["cpu_s"] for r in rows)
    build = sum(r["build_s"] for r in rows)
    print(
        f"{'suite':<30} {simulated:>6.2f} {wall:>7.2f} {cpu:>6.2f} {build:>7.2f} "
        f"{simulated / wall:>6.2f} {simulated / cpu:>8.2f}"
    )
    return _finish(rows, args.json)


if __name__ == "__main__":
    sys.exit(main())
