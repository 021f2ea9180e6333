"""A campaign: one task graph run over many seeds, solvers and swept values, and its table.

The seed selects what a scene builds differently from run to run (a peg board's hole offset);
a sweep (``--sweep values.push=5 N,10 N,20 N``) runs every seed again with each value given to
the file as a ``--set``; the graph's metrics score each run. ``wbcf campaign FILE --seeds N``
runs it from the command line, in worker processes (``--jobs``) or on a Ray instance
(``--ray``: a local one, or an existing cluster given its address), prints the table and writes
everything as JSON, CSV and a summary plot.

Every run is a pure function of its :class:`RunSpec` (file, seed, solver, settings), so the same
spec gives the same summary on any executor. Finished runs are streamed to ``runs.jsonl`` in
the campaign's folder as they come back, one line each, so an interrupted campaign loses no
finished run and a resumed one does not run them again.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wbcf.errors import ConfigurationError
from wbcf.graph.loader import load_graph
from wbcf.outputs import OutputError, prepare_folder, write_text

#: The files a campaign writes in its folder.
RUNS_FILE = "runs.jsonl"
OUTPUT_FILES = (RUNS_FILE, "campaign.json", "campaign.csv", "campaign.png")

#: What a run's summary holds that depends on the machine, not on the run: left out when two
#: executors' results are compared.
MACHINE_FIELDS = ("wall_time_s", "real_time_factor")


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: everything its result depends on.

    Attributes:
        file: the task-graph file.
        seed: the scene's seed.
        solver: the solver, or None for the file's.
        sets: the campaign's own ``--set`` overrides (the same for every run).
        setting: this run's swept values, as ``--set`` overrides (``values.push=5 N``).
    """

    file: str
    seed: int
    solver: str | None = None
    sets: tuple[str, ...] = ()
    setting: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        """What names the run among a campaign's (for resuming)."""
        return json.dumps([self.solver or "", self.seed, list(self.setting)])


def run_seed(
    file: str | Path,
    seed: int,
    solver: str | None = None,
    sets: Sequence[str] = (),
) -> dict[str, Any]:
    """One run of a graph file: its summary (outcome, phases, stored values, metrics), the
    solver, the seed, the closed loop's wall time [s] and real-time factor."""
    from wbcf.graph.runner import GraphRunner

    graph = load_graph(file, sets=list(sets))
    runner = GraphRunner(graph, solver=solver, seed=seed)
    result = runner.run()
    summary = result.summary()  # with the loop's wall time and real-time factor
    summary["solver"] = solver or graph.solver
    summary["ticks_not_ok"] = int(len(result.log.ok) - sum(result.log.ok))
    return summary


def run_spec(spec: RunSpec) -> dict[str, Any]:
    """The summary of one campaign run, with its key and settings. A run that raises (a
    configuration the file's checks could not see before it ran) is recorded with the outcome
    "error" and the message, so that one bad setting does not end the campaign."""
    start = time.perf_counter()
    try:
        summary = run_seed(spec.file, spec.seed, spec.solver, spec.sets + spec.setting)
    except KeyboardInterrupt:
        raise
    except Exception as error:  # recorded, reported in the table
        summary = {
            "outcome": "error",
            "reason": f"{type(error).__name__}: {error}",
            "seed": spec.seed,
            "solver": spec.solver or "",
            "duration_s": float("nan"),
            "phases": [],
            "store": {},
            "metrics": {},
            "faults": [],
            "wall_time_s": time.perf_counter() - start,
            "ticks_not_ok": 0,
        }
    summary["key"] = spec.key
    summary["setting"] = list(spec.setting)
    return summary


# ------------------------------------------------------------------------------------ sweeps
def _split_values(text: str) -> list[str]:
    """``a,b,[1, 2]`` → ``["a", "b", "[1, 2]"]``: commas inside brackets or quotes stay."""
    items: list[str] = []
    current: list[str] = []
    depth, quote = 0, ""
    for char in text:
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{(":
            depth += 1
        elif char in "]})":
            depth -= 1
        elif char == "," and depth == 0:
            items.append("".join(current).strip())
            current = []
            continue
        current.append(char)
    items.append("".join(current).strip())
    return items


def parse_sweep(text: str) -> tuple[str, list[str]]:
    """``values.push=5 N,10 N`` → ``("values.push", ["5 N", "10 N"])``.

    Raises:
        ConfigurationError: no ``=``, an empty key or an empty value.
    """
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigurationError(
            f"--sweep {text!r}: expected KEY.PATH=VALUE,VALUE,... (e.g. values.push=5 N,10 N)"
        )
    items = _split_values(values)
    if any(not item for item in items):
        raise ConfigurationError(
            f"--sweep {text!r}: an empty value (two commas, or a trailing one)"
        )
    return key, items


def settings(sweeps: Sequence[str]) -> list[tuple[str, ...]]:
    """Every combination of the swept values, each as ``--set`` overrides; ``[()]`` without a
    sweep.

    Raises:
        ConfigurationError: a sweep that does not parse, or a key swept twice.
    """
    parsed = [parse_sweep(s) for s in sweeps]
    keys = [k for k, _ in parsed]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ConfigurationError(f"--sweep: {', '.join(twice)} swept twice; give one list each")
    return [
        tuple(f"{k}={v}" for k, v in zip(keys, combo, strict=True))
        for combo in itertools.product(*(values for _, values in parsed))
    ]


def plan(
    file: str | Path,
    seeds: Iterable[int],
    solvers: Sequence[str | None] = (None,),
    sets: Sequence[str] = (),
    sweeps: Sequence[str] = (),
) -> list[RunSpec]:
    """Every run of a campaign, each setting checked as ``wbcf validate`` does before anything
    runs (a bad swept value is reported with its place, not after an hour of runs)."""
    combos = settings(sweeps)
    for setting in combos:
        load_graph(file, sets=[*sets, *setting])
    seeds = list(seeds)
    return [
        RunSpec(str(file), seed, solver, tuple(sets), setting)
        for setting in combos
        for solver in solvers
        for seed in seeds
    ]


# --------------------------------------------------------------------------------- executors
def _ignore_interrupt() -> None:
    """Worker processes leave Ctrl-C to the campaign, which ends them."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_local(specs: Sequence[RunSpec], jobs: int = 1) -> Iterator[dict[str, Any]]:
    """The runs' summaries as they finish, in this process (``jobs`` ≤ 1) or in ``jobs``
    worker processes; Ctrl-C ends the workers at once."""
    if jobs <= 1 or len(specs) <= 1:
        for spec in specs:
            yield run_spec(spec)
        return
    pool = multiprocessing.get_context("fork").Pool(min(jobs, len(specs)), _ignore_interrupt)
    try:
        yield from pool.imap_unordered(run_spec, specs)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def run_ray(
    specs: Sequence[RunSpec], address: str | None = None, jobs: int | None = None
) -> Iterator[dict[str, Any]]:
    """The runs' summaries as they finish on Ray: a local instance with ``jobs`` CPUs when
    ``address`` is None, else the cluster at ``address`` ("auto", "host:6379" or
    "ray://host:10001"), whose nodes need wbcf installed and the graph files at the same
    paths. An instance this call started is shut down at the end; Ctrl-C cancels the runs
    not finished."""
    try:
        import ray
    except ImportError:
        raise ConfigurationError(
            "--ray needs Ray, an optional extra: pip install 'wbcf[ray]'; or run with --jobs"
        ) from None
    started = not ray.is_initialized()
    if started:
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": "ERROR",
        }
        if address is None:
            options["num_cpus"] = jobs or os.cpu_count() or 1
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as error:
            raise ConfigurationError(f"--ray {address}: cannot connect ({error})") from None
    remote = ray.remote(num_cpus=1, max_retries=0)(run_spec)
    pending = [remote.remote(spec) for spec in specs]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


# ------------------------------------------------------------------------------------ store
class RunStore:
    """``runs.jsonl`` in a campaign's folder: its first line names the campaign (file and
    ``--set``s), then one line per finished run, appended and flushed as each comes back.

    Args:
        folder: the campaign's folder.
        header: what the campaign is (file, sets); a resumed folder must hold the same.
        resume: keep the runs the folder already holds (they are not run again).
        overwrite: replace an earlier campaign's files.

    Raises:
        OutputError: a folder that cannot be used, one that holds another campaign, or an
            earlier campaign's files without ``resume`` or ``overwrite``.
    """

    def __init__(
        self, folder: str | Path, header: dict[str, Any], resume: bool, overwrite: bool
    ) -> None:
        self.folder = Path(folder)
        self.path = self.folder / RUNS_FILE
        self.runs: dict[str, dict[str, Any]] = {}
        if resume and self.path.is_file():
            self.runs = self._read(header)
        else:
            prepare_folder(self.folder, OUTPUT_FILES, overwrite=overwrite)
            self.path.write_text(json.dumps({"campaign": header}) + "\n")

    def _read(self, header: dict[str, Any]) -> dict[str, dict[str, Any]]:
        lines = self.path.read_text().splitlines()
        try:
            held = json.loads(lines[0])["campaign"] if lines else None
        except (json.JSONDecodeError, KeyError, TypeError):
            held = None
        if held != header:
            raise OutputError(
                f"--resume {self.folder}: it holds another campaign ({held}); this one is "
                f"{header}. Choose another folder, or --overwrite to start over"
            )
        runs = {}
        for line in lines[1:]:
            try:
                run = json.loads(line)
            except json.JSONDecodeError:  # the last line of a campaign killed mid-write
                continue
            runs[run["key"]] = run
        # rewrite without a torn line, so that the next appends start on a line of their own
        text = "".join(json.dumps(r) + "\n" for r in runs.values())
        write_text(self.path, lines[0] + "\n" + text)
        return runs

    def add(self, run: dict[str, Any]) -> None:
        self.runs[run["key"]] = run
        with self.path.open("a") as stream:
            stream.write(json.dumps(run, default=str) + "\n")
            stream.flush()
            os.fsync(stream.fileno())


def run_campaign(
    file: str | Path,
    seeds: Iterable[int],
    solvers: Sequence[str | None] = (None,),
    sets: Sequence[str] = (),
    jobs: int = 1,
    on_run: Callable[[dict[str, Any], int, int], None] | None = None,
    *,
    sweeps: Sequence[str] = (),
    ray: str | bool | None = None,
    store: RunStore | None = None,
) -> list[dict[str, Any]]:
    """Every (setting, solver, seed) run of a graph file; ``on_run(summary, done, total)`` is
    called as each finishes. The runs come back ordered by setting, solver and seed.

    Args:
        jobs: worker processes (or, with a local Ray instance, its CPUs).
        sweeps: ``KEY.PATH=VALUE,VALUE,...``: every seed runs again with each value.
        ray: run on Ray: True (or "local") for a local instance, else a cluster's address.
        store: where finished runs are streamed; the runs it already holds are not redone.

    Raises:
        KeyboardInterrupt: Ctrl-C; the runs finished by then are in ``store``.
    """
    specs = plan(file, seeds, solvers, sets, sweeps)
    order = {spec.key: i for i, spec in enumerate(specs)}
    done: dict[str, dict[str, Any]] = {}
    if store is not None:
        done = {k: r for k, r in store.runs.items() if k in order}
    todo = [spec for spec in specs if spec.key not in done]
    if not todo:
        results: Iterator[dict[str, Any]] = iter(())
    elif ray:
        address = None if ray is True or ray == "local" else str(ray)
        results = run_ray(todo, address, jobs)
    else:
        results = run_local(todo, jobs)
    for run in results:
        done[run["key"]] = run
        if store is not None:
            store.add(run)
        if on_run is not None:
            on_run(run, len(done), len(specs))
    return sorted(done.values(), key=lambda r: order[r["key"]])


# ------------------------------------------------------------------------------------ table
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


def _numeric(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _groups(runs: Sequence[dict[str, Any]]) -> dict[tuple[str, tuple[str, ...]], list[dict]]:
    """The runs by (solver, setting), in the order they come."""
    groups: dict[tuple[str, tuple[str, ...]], list[dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((str(r["solver"]), tuple(r.get("setting", ()))), []).append(r)
    return groups


def summarize(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per setting and solver: runs, successes (outcome), passed (the metrics'
    criteria), the statistics of the duration, of the time in each phase and of every
    numeric metric."""
    rows = []
    for (solver, setting), group in _groups(runs).items():
        phase_names = list(dict.fromkeys(p["name"] for r in group for p in r["phases"]))
        metric_names = list(
            dict.fromkeys(k for r in group for k, v in r["metrics"].items() if _numeric(v))
        )
        rows.append(
            {
                "solver": solver,
                "setting": list(setting),
                "runs": len(group),
                "successes": sum(r["outcome"] == "success" for r in group),
                "passed": sum(
                    bool(r["metrics"].get("passed", r["outcome"] == "success")) for r in group
                ),
                "failed_seeds": [r["seed"] for r in group if r["outcome"] != "success"],
                "duration_s": _stats([r["duration_s"] for r in group]),
                "wall_time_s": _stats([r["wall_time_s"] for r in group]),
                "real_time_factor": _stats([_real_time_factor(r) for r in group]),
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


def _real_time_factor(run: dict[str, Any]) -> float:
    """A run's simulated over wall time (NaN for a run that raised or was stored without it)."""
    value = run.get("real_time_factor")
    if value is not None:
        return float(value)
    duration, wall = run.get("duration_s", math.nan), run.get("wall_time_s", 0.0)
    return duration / wall if wall and math.isfinite(duration) else math.nan


def format_runs(runs: Sequence[dict[str, Any]]) -> str:
    """One line per run."""
    lines = []
    for r in runs:
        metrics = " ".join(f"{k} {v:.4g}" for k, v in r["metrics"].items() if _numeric(v))
        passed = r["metrics"].get("passed")
        mark = "" if passed is None else (" passed" if passed else " NOT passed")
        setting = f" [{', '.join(r['setting'])}]" if r.get("setting") else ""
        reason = f" {r['reason']}" if r["outcome"] == "error" else ""
        lines.append(
            f"{r['solver']:>9} seed {r['seed']:>3}{setting} {r['outcome']:>7}{mark} "
            f"{r['duration_s']:7.2f} s (wall {r['wall_time_s']:5.1f} s, "
            f"{_real_time_factor(r):.3g}× real time) {metrics}{reason}"
        )
    return "\n".join(lines)


def format_summary(rows: Sequence[dict[str, Any]]) -> str:
    """The campaign's table: per setting and solver, successes and the statistics of each
    measurement."""
    lines = []
    for row in rows:
        setting = f", {', '.join(row['setting'])}" if row.get("setting") else ""
        lines.append(
            f"solver {row['solver']}{setting}: {row['successes']}/{row['runs']} succeeded, "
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
        if "real_time_factor" in row:  # not in a table written before it was
            lines.append(line("real-time factor", row["real_time_factor"]))
    return "\n".join(lines)


def runs_csv(runs: Sequence[dict[str, Any]]) -> str:
    """One row per run: solver, seed, each swept key's value, outcome, passed, duration, wall
    time and every numeric metric (empty where a run has none)."""
    keys = list(dict.fromkeys(s.partition("=")[0] for r in runs for s in r.get("setting", ())))
    metrics = list(dict.fromkeys(k for r in runs for k, v in r["metrics"].items() if _numeric(v)))
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    columns = ["solver", "seed", *keys, "outcome", "passed", "duration_s", "wall_time_s"]
    writer.writerow([*columns, "real_time_factor", *metrics])
    for r in runs:
        swept = dict(s.partition("=")[::2] for s in r.get("setting", ()))
        passed = r["metrics"].get("passed", r["outcome"] == "success")
        writer.writerow(
            [r["solver"], r["seed"], *(swept.get(k, "") for k in keys), r["outcome"], passed]
            + [f"{r['duration_s']:.6g}", f"{r['wall_time_s']:.3f}", f"{_real_time_factor(r):.4g}"]
            + [f"{r['metrics'][k]:.6g}" if _numeric(r["metrics"].get(k)) else "" for k in metrics]
        )
    return out.getvalue()


def _leading_number(text: str) -> float | None:
    """The number a swept value starts with (``[-5 N]`` → -5), or None."""
    try:
        return float(text.strip("[]() ").split()[0].rstrip(","))
    except (ValueError, IndexError):
        return None


def plot_campaign(runs: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Every numeric metric (and the duration) against the swept setting, one line per
    solver: the median, and the range over the seeds as a band. Without a sweep, against the
    seed. A single numeric sweep is drawn on a numeric axis; anything else by label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wbcf.outputs import atomic

    names = dict.fromkeys(k for r in runs for k, v in r["metrics"].items() if _numeric(v))
    metrics = ["duration_s", *list(names)[:8]]
    settings_ = list(dict.fromkeys(tuple(r.get("setting", ())) for r in runs))
    swept = settings_ != [()]
    keys = list(dict.fromkeys(item.partition("=")[0] for s in settings_ for item in s))
    # one swept key: its values label the axis, the key names it
    labels = [", ".join(i.partition("=")[2] if len(keys) == 1 else i for i in s) for s in settings_]
    numbers = [_leading_number(s[0].partition("=")[2]) if len(s) == 1 else None for s in settings_]
    numeric = swept and all(n is not None for n in numbers)
    solvers = list(dict.fromkeys(str(r["solver"]) for r in runs))
    cols = min(3, len(metrics))
    rows_ = math.ceil(len(metrics) / cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(4.2 * cols, 3.0 * rows_), squeeze=False)
    for ax, name in zip(axes.flat, metrics, strict=False):
        for solver in solvers:
            group = [r for r in runs if str(r["solver"]) == solver]

            def value(r: dict[str, Any], name: str = name) -> float:
                v = r["duration_s"] if name == "duration_s" else r["metrics"].get(name)
                return float(v) if _numeric(v) else float("nan")

            if swept:
                x = np.asarray(numbers if numeric else range(len(settings_)), dtype=float)
                per = [
                    np.asarray([value(r) for r in group if tuple(r.get("setting", ())) == s])
                    for s in settings_
                ]
                per = [p[np.isfinite(p)] for p in per]
                med = np.asarray([np.median(p) if p.size else np.nan for p in per])
                low = np.asarray([p.min() if p.size else np.nan for p in per])
                high = np.asarray([p.max() if p.size else np.nan for p in per])
                ax.plot(x, med, "o-", label=solver)
                ax.fill_between(x, low, high, alpha=0.2)
            else:
                ax.plot([r["seed"] for r in group], [value(r) for r in group], "o", label=solver)
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)
        if swept and not numeric:
            ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=7)
        if swept and len(keys) == 1:
            ax.set_xlabel(keys[0], fontsize=8)
        elif not swept:
            ax.set_xlabel("seed", fontsize=8)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.tight_layout()
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return Path(path)


def comparable(run: dict[str, Any]) -> dict[str, Any]:
    """A run's summary without what depends on the machine (its wall time): equal for the
    same spec on any executor."""
    return {k: v for k, v in run.items() if k not in MACHINE_FIELDS}


__all__ = [
    "OUTPUT_FILES",
    "RunSpec",
    "RunStore",
    "comparable",
    "format_runs",
    "format_summary",
    "parse_sweep",
    "plan",
    "plot_campaign",
    "run_campaign",
    "run_local",
    "run_ray",
    "run_seed",
    "run_spec",
    "runs_csv",
    "settings",
    "summarize",
]
