"""Start-up time of the command line: each command run N times as a fresh subprocess.

Prints, per command, the median and the 90th percentile of the wall time [s] (process start
to exit, output discarded), the median and 90th percentile CPU time [s] of the process (user +
system, its own children included: less sensitive than the wall time to other jobs on a shared
machine), and the heavy modules the command imported (one extra run with ``-X importtime``,
not timed). ``--only TEXT`` measures the commands whose name contains TEXT.
Nothing is asserted: speed is measured here, never in a test.

    python bench/bench_startup.py                    # 10 runs of each command
    python bench/bench_startup.py --base integ       # and a git revision's, in the same run
    python bench/bench_startup.py --runs 20 --json out.json
    python bench/bench_startup.py --wbcf /other/venv/bin/wbcf   # another install

``--base REV`` installs that revision of this repository (``pip install --no-deps --target``
into a temporary folder, ~15 s) and runs every command of both, alternating run by run, with
the same interpreter and the same installed dependencies: only wbcf's own code differs.

The processes run as a user's do: bytecode is written and read (``PYTHONDONTWRITEBYTECODE``
is removed from their environment, and one untimed run of each command writes it first), so
that the figures do not include compiling wbcf's sources on every start.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wbcf._lazy import HEAVY_MODULES

#: Where the commands run: not a checkout, so that ``python -c 'import wbcf'`` imports the
#: install measured and not a ``wbcf`` folder in the current directory.
CWD = tempfile.gettempdir()
#: Modules a command that does not simulate, plot or see should not need (reported, not timed).
HEAVY = HEAVY_MODULES
#: What ``wbcf validate`` cannot do without: MuJoCo (with numpy), which reads and compiles the
#: app's robot and tool and computes the frames, Jacobians and gravity it checks, and yaml.
VALIDATE_FLOOR = "import os; os.environ['MUJOCO_GL'] = 'disable'; import mujoco, yaml"
#: What it imported until 152c275 as well: pinocchio (and coal, which pinocchio imports).
PINOCCHIO_FLOOR = VALIDATE_FLOOR + "; import pinocchio"
#: Reading the robot as the controller does: MuJoCo composes it, pinocchio builds its model.
READ_ROBOT = "from wbcf.description import Description; Description('tx90', tool='eraser')"


def commands(wbcf: str, python: str) -> dict[str, list[str]]:
    from wbcf import apps

    # each application by name: the apps/<name>.yaml of the install measured
    validate = {f"wbcf validate {name}": [wbcf, "validate", name] for name in apps.available()}
    return {
        "wbcf --help": [wbcf, "--help"],
        "wbcf run --help": [wbcf, "run", "--help"],
        "wbcf list": [wbcf, "list"],
        **validate,
        "python -c 'import wbcf'": [python, "-c", "import wbcf"],
        "floor: python -c pass": [python, "-c", "pass"],
        "floor: numpy": [python, "-c", "import numpy"],
        "floor of validate: MuJoCo, yaml": [python, "-c", VALIDATE_FLOOR],
        "floor of 152c275's: + pinocchio": [python, "-c", PINOCCHIO_FLOOR],
        "read tx90 + eraser with pinocchio": [python, "-c", READ_ROBOT],
    }


def environment(site: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    if site is not None:  # the base revision's wbcf first on the path
        env["PYTHONPATH"] = os.pathsep.join(filter(None, (site, env.get("PYTHONPATH"))))
    return env


def timed(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU time [s] of one run (the CPU of the waited-for child and its children)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=CWD, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr!r}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def imported(argv: list[str], env: dict[str, str]) -> list[str]:
    """The heavy modules imported by one run, read from ``-X importtime``."""
    done = subprocess.run(
        argv, capture_output=True, text=True, cwd=CWD, env={**env, "PYTHONPROFILEIMPORTTIME": "1"}
    )
    names = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if "|" in line}
    # a package imported inside a function may have no line of its own, but its submodules do
    names |= {name.rsplit(".", k)[0] for name in names for k in range(1, name.count(".") + 1)}
    return [m for m in HEAVY if m in names]


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


PIP_INSTALL = (sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation")


def install_revision(revision: str, folder: Path) -> str:
    """The site folder of ``revision`` of this repository, installed without dependencies."""
    repo = Path(__file__).resolve().parents[1]
    source = folder / "src"
    source.mkdir()
    archive = subprocess.run(
        ["git", "-C", str(repo), "archive", revision], capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(source)], input=archive.stdout, check=True)
    site = folder / "site"
    subprocess.run(
        [*PIP_INSTALL, "--target", str(site), str(source)],
        check=True,
    )
    return str(site)


def summary(samples: list[tuple[float, float]]) -> dict[str, float]:
    walls, cpus = [w for w, _ in samples], [c for _, c in samples]
    return {
        "median_s": statistics.median(walls),
        "p90_s": percentile(walls, 0.9),
        "cpu_median_s": statistics.median(cpus),
        "cpu_p90_s": percentile(cpus, 0.9),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs per command (default 10)")
    parser.add_argument("--wbcf", default=None, help="the wbcf script (default: on PATH)")
    parser.add_argument("--base", default=None, help="a git revision to measure alongside")
    parser.add_argument("--json", default=None, help="write every time [s] here")
    parser.add_argument("--only", default=None, help="only the commands containing this text")
    args = parser.parse_args()
    wbcf = args.wbcf or shutil.which("wbcf") or str(Path(sys.executable).with_name("wbcf"))
    wbcf = str(Path(wbcf).absolute())  # the commands run in another folder
    python = str(Path(wbcf).with_name("python"))
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as folder:
        variants = {"this": environment(None)}
        if args.base is not None:
            variants = {"base": environment(install_revision(args.base, Path(folder))), **variants}
        load = os.getloadavg()[0]
        print(f"{args.runs} runs each, {wbcf}, {os.cpu_count()} cores, load {load:.1f}")
        if args.base is not None:
            print(f"base: {args.base}; wall median and p90 [s], CPU median and p90 [s]")
        header = "  ".join(f"{v + ' wall':>10} {'p90':>6} {'cpu':>6} {'p90':>6}" for v in variants)
        print(f"{'command':<36} {header}  heavy modules imported ({list(variants)[-1]})")
        results: dict[str, dict] = {}
        for name, argv in commands(wbcf, python).items():
            if args.only is not None and args.only not in name:
                continue
            for env in variants.values():
                timed(argv, env)  # writes the bytecode; not counted
            samples: dict[str, list[tuple[float, float]]] = {v: [] for v in variants}
            for _ in range(args.runs):  # alternating: a load change hits both alike
                for variant, env in variants.items():
                    samples[variant].append(timed(argv, env))
            row = {
                v: {**summary(s), "times_s": [w for w, _ in s], "cpu_s": [c for _, c in s]}
                for v, s in samples.items()
            }
            heavy = {v: imported(argv, env) for v, env in variants.items()}
            results[name] = {"runs": row, "heavy": heavy}
            cells = "  ".join(
                f"{r['median_s']:>10.3f} {r['p90_s']:>6.3f} {r['cpu_median_s']:>6.3f} "
                f"{r['cpu_p90_s']:>6.3f}"
                for r in row.values()
            )
            print(f"{name:<36} {cells}  {', '.join(heavy['this']) or '-'}", flush=True)
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    if args.json:
        Path(args.json).write_text(
            json.dumps({"wbcf": wbcf, "base": args.base, "results": results}, indent=1)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
