"""The ``wbcf`` command line.

Building the parser imports nothing heavy: each command imports what it uses (pinocchio,
MuJoCo, trimesh, matplotlib, the vision package) in its function, so that ``wbcf --help``,
``wbcf list`` and ``wbcf validate`` start fast (``bench/bench_startup.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wbcf.errors import ConfigurationError, WbcfError

if TYPE_CHECKING:
    from wbcf.graph.model import TaskGraph


def _demo(args: argparse.Namespace) -> int:
    import numpy as np
    import pinocchio as pin

    import wbcf
    from wbcf.constraints import JointLimits, TorqueLimits
    from wbcf.faults import RunInterrupted
    from wbcf.loop import jsonable, run
    from wbcf.outputs import prepare_folder, write_text
    from wbcf.plots import plot_run
    from wbcf.tasks import PoseTask, PostureTask

    start = {
        "tx90": np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0]),
        "iiwa14": np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]),
    }
    if args.robot not in start:
        raise wbcf.ModelNotFound(args.robot, start, where="demo robots")
    description = wbcf.Description(args.robot, scene="floor")
    robot = wbcf.Robot(description)
    plant = wbcf.MujocoPlant(description, control_dt=args.dt, physics_dt=min(0.001, args.dt))
    q0 = start[args.robot]
    plant.reset(q0)
    robot.update(q0, np.zeros(robot.nv))
    home = robot.transform("flange").copy()
    # four corners of a 0.2 m square in a vertical plane, the tool tilted at each corner
    corners = [
        np.array(c) for c in ([0, 0.1, 0.1], [0, -0.1, 0.1], [0, -0.1, -0.1], [0, 0.1, -0.1])
    ]
    tilts = [np.array(r) for r in ([0.2, 0, 0], [0, 0.2, 0], [-0.2, 0, 0], [0, -0.2, 0])]
    waypoints = [
        pin.SE3(pin.exp3(tilt) @ home.rotation, home.translation + c)
        for c, tilt in zip(corners, tilts, strict=True)
    ]
    pose = PoseTask("flange", waypoints[0], kp=100.0, max_linear_speed=0.4, max_angular_speed=1.0)
    stack = wbcf.Stack([JointLimits(), TorqueLimits()], pose, PostureTask(q0, kp=10.0))
    controller = wbcf.Controller(robot, stack, args.solver, dt=args.dt)
    hold = args.duration / len(waypoints)

    def on_tick(k: int, t: float, ctrl: wbcf.Controller) -> None:
        pose.set_target(waypoints[min(int(t / hold), len(waypoints) - 1)])

    out = prepare_folder(args.out, DEMO_FILES, overwrite=args.overwrite)
    print(f"wbcf demo: {args.robot}, solver {args.solver}, {args.duration:g} s, dt {args.dt:g} s")
    print(stack)
    hooks: list[Any] = []  # a VideoFrames: a hook by its methods
    if args.video:
        from wbcf.video import VideoFrames

        hooks.append(VideoFrames(out / "demo.mp4", camera="overview"))  # drawn in a worker
    simulating = time.perf_counter()
    try:
        log = run(
            controller, plant, args.duration, on_tick=on_tick, progress=not args.quiet, hooks=hooks
        )
    except RunInterrupted as interrupt:
        log = interrupt.partial
    wall = time.perf_counter() - simulating
    if not log.t:
        print(f"demo {log.outcome} before its first tick; nothing to write", file=sys.stderr)
        return EXIT_INTERRUPTED if log.outcome == "interrupted" else 1
    log_path = log.save(out / "log.npz")
    plotting = time.perf_counter()
    plot_path = plot_run(
        log, robot, out / "demo.png", title=f"wbcf demo: {args.robot}, {args.solver}"
    )
    plot_s = time.perf_counter() - plotting
    final = {name: values[-1] for name, values in log.errors.items()}
    robot.update(log.q[-1], np.zeros(robot.nv))
    reached = robot.transform("flange")
    position_error = float(np.linalg.norm(reached.translation - waypoints[-1].translation))
    angle_error = float(np.linalg.norm(pin.log3(waypoints[-1].rotation.T @ reached.rotation)))
    summary = {
        "robot": args.robot,
        "solver": args.solver,
        "outcome": log.outcome,
        "duration_s": log.t[-1],
        "final_errors": final,
        "final_position_error_m": position_error,
        "final_orientation_error_rad": angle_error,
        "ticks": len(log.t),
        "ticks_not_ok": int(len(log.ok) - sum(log.ok)),
        "max_torque_ratio": float(np.max(np.abs(np.asarray(log.tau)) / robot.limits.tau_max)),
        "files": [str(log_path), str(plot_path)] + ([str(out / "demo.mp4")] if args.video else []),
        "faults": log.faults,
    }
    write_text(out / "summary.json", json.dumps(jsonable(summary), indent=2))
    print(
        f"last waypoint: position error {position_error * 1e3:.3f} mm, "
        f"orientation error {angle_error * 1e3:.3f} mrad"
    )
    for fault in log.faults:
        print(f"  fault: {fault['detail']} ({fault['start']:.3f} s, {fault['ticks']} ticks)")
    print(f"{log.outcome} after {log.t[-1]:.2f} s; wrote " + ", ".join(summary["files"]))
    timing = {"simulate_s": wall}
    if hooks:
        video = hooks[0].timing
        timing = {**video, "simulate_s": wall - video["wait_s"]}
    print(_time_line(log.t[-1], timing, plot_s))
    if log.outcome == "interrupted":
        return EXIT_INTERRUPTED
    return 0 if log.outcome == "completed" else 1


def _time_line(simulated: float, timing: dict[str, float], plot_s: float) -> str:
    """Where a run's wall time went: ``time: simulate 7.8 s (2.8× real time), render 20.4 s
    (a worker while simulating, 2 after; 9.1 s waited after), plot 0.6 s`` (render: with a
    video, see :class:`wbcf.video.VideoFrames`)."""
    wall = timing.get("simulate_s", 0.0)
    speed = f" ({simulated / wall:.1f}× real time)" if wall > 0 else ""
    render = ""
    if "render_s" in timing:
        after = ", 2 after" if timing.get("workers", 1) > 1 else ""
        render = (
            f", render {timing['render_s']:.1f} s (a worker while simulating{after}; "
            f"{timing['wait_s']:.1f} s waited after)"
        )
    return f"time: simulate {wall:.1f} s{speed}{render}, plot {plot_s:.1f} s"


_KINDS = {
    "task": "tasks",
    "constraint": "constraints",
    "path": "paths",
    "condition": "conditions",
    "scene": "scene builders",
    "metrics": "metrics",
}


def _list(args: argparse.Namespace) -> int:
    import wbcf.constraints
    import wbcf.tasks
    from wbcf import apps, models
    from wbcf.graph.types import REGISTRY
    from wbcf.solvers import SOLVERS

    what = args.what
    if what == "frames":
        return _list_frames(args)
    if what in (None, "models"):
        print("robots:       ", ", ".join(models.available("robot")))
        print("tools:        ", ", ".join(models.available("tool")))
        print("scenes:       ", ", ".join(models.available("scene")))
        print("apps:         ", ", ".join(apps.available()), " (wbcf run <app>)")
        print("solvers:      ", ", ".join(SOLVERS))
        print("QP backends:  ", ", ".join(installed_qp_backends()))
        tasks = [n for n in wbcf.tasks.__all__ if n.endswith("Task") and n not in ("Task",)]
        constraints = [n for n in wbcf.constraints.__all__ if not n.startswith("Constraint")]
        print("Python tasks: ", ", ".join(t for t in tasks if t != "FrameTask"))
        print("Python constraints:", ", ".join(constraints))
    if what in (None, "apps"):
        from wbcf.graph.source import load

        print("\napplications (wbcf run <app>; tune with --set values.<name>=<value>):")
        for name in apps.available():
            file = apps.path(name)
            first = next(
                (line.lstrip("# ").strip() for line in file.read_text().splitlines() if line),
                "",
            )
            data = load(file).data
            print(f"  {name} — {first}")
            print(f"      robot {data.get('robot')}, tool {data.get('tool')}, file {file}")
            for key, value in (data.get("values") or {}).items():
                shown = f"[{', '.join(map(str, value))}]" if isinstance(value, list) else value
                print(f"      {key}: {shown}")
    for kind, title in _KINDS.items():
        if what not in (None, kind, title):
            continue
        print(f"\n{title} of task-graph files:")
        for name in REGISTRY.names(kind):
            entry = REGISTRY.get(kind, name)
            assert entry is not None
            print(f"  {name} — {entry.doc}")
            for param in entry.params:
                doc = f"  ({param.doc})" if param.doc else ""
                print(f"      {param.describe()}{doc}")
        if kind == "condition":
            print("  not — the opposite of a condition: {not: {<condition>: {...}, dwell: <time>}}")
    return 0


#: The module each QP backend of qpsolvers is (its name in qpsolvers → the module to import).
QP_BACKEND_MODULES = {
    "clarabel": "clarabel",
    "copt": "coptpy",
    "cvxopt": "cvxopt",
    "daqp": "daqp",
    "ecos": "ecos",
    "gurobi": "gurobipy",
    "highs": "highspy",
    "hpipm": "hpipm_python",
    "jaxopt_osqp": "jaxopt",
    "kvxopt": "kvxopt",
    "mosek": "mosek",
    "osqp": "osqp",
    "piqp": "piqp",
    "proxqp": "proxsuite",
    "pyqpmad": "pyqpmad",
    "qpalm": "qpalm",
    "qpax": "qpax",
    "qpoases": "qpoases",
    "qpswift": "qpSWIFT",
    "qtqp": "qtqp",
    "quadprog": "quadprog",
    "scs": "scs",
    "sip": "sip_python",
}


def installed_qp_backends() -> list[str]:
    """The QP backends installed, found without importing them (``wbcf list``; importing
    qpsolvers imports every backend and scipy, ~0.45 s). tests/test_startup.py checks that
    they are ``qpsolvers.available_solvers``."""
    from importlib.util import find_spec

    return sorted(name for name, module in QP_BACKEND_MODULES.items() if find_spec(module))


def _list_frames(args: argparse.Namespace) -> int:
    from wbcf.description import Description

    if args.robot is None:
        raise WbcfError("wbcf list frames ROBOT: name a robot (a shipped name or a file)")
    description = Description(
        args.robot, tool=args.tool, scene=args.scene, tool_frame=args.tool_frame
    )
    print(
        f"frames of robot {description.name!r} (positions [m] in the world frame at the "
        "file's reference configuration):"
    )
    for frame in description.frames():
        x, y, z = frame.position
        print(f"  {frame.name:<28} {frame.kind:<12} ({x:+.4f}, {y:+.4f}, {z:+.4f})")
    limits = description.limits
    print("joints (range [rad or m], velocity limit, torque limit):")
    for i, name in enumerate(description.joint_names):
        print(
            f"  {name:<28} [{limits.q_min[i]:+.4g}, {limits.q_max[i]:+.4g}]  "
            f"v_max {limits.v_max[i]:.4g}  tau_max {limits.tau_max[i]:.4g}"
        )
    if args.scene is not None:
        print(f"scene {args.scene!r}: geoms and sites (position [m], MuJoCo size [m]):")
        for geom in description.scene_geoms():
            x, y, z = geom.position
            size = ", ".join(f"{v:.4g}" for v in geom.size)
            print(
                f"  {geom.name:<28} {geom.kind} {geom.shape:<9} on {geom.body:<16} "
                f"({x:+.4f}, {y:+.4f}, {z:+.4f})  size ({size})"
            )
    return 0


def _file(name: str) -> str:
    """A task-graph file, or the file of an application given by name."""
    from wbcf import apps

    if Path(name).suffix or Path(name).exists() or name not in apps.available():
        return name
    return str(apps.path(name))


def _load(args: argparse.Namespace) -> TaskGraph:
    from wbcf.graph.loader import load_graph

    return load_graph(_file(args.file), sets=getattr(args, "set", None) or [])


#: The files ``wbcf run`` writes in its folder (``--overwrite`` replaces them).
RUN_FILES = ("log.npz", "summary.json", "run.png")
#: The files ``wbcf demo`` writes in its folder.
DEMO_FILES = ("log.npz", "summary.json", "demo.png", "demo.mp4")
#: Exit status of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130


def _run(args: argparse.Namespace) -> int:
    import numpy as np

    from wbcf.faults import RunInterrupted
    from wbcf.graph.runner import GraphRunner
    from wbcf.loop import ClosedLoop, Hook
    from wbcf.outputs import check_file, prepare_folder
    from wbcf.plots import plot_graph_run

    graph = _load(args)
    insets: bool | list[str] = not args.no_insets
    if args.video:
        check_file(args.video, "--video")
        if args.insets is not None:  # checked now, before the run
            from wbcf.video import inset_cameras

            names = [] if args.insets == "all" else [n for n in args.insets.split(",") if n]
            insets = inset_cameras(graph.vision, names)
    elif args.insets is not None or args.no_insets:
        flag = "--no-insets" if args.no_insets else "--insets"
        raise ConfigurationError(f"{flag} is about the video: give --video FILE.mp4 too")
    runner = GraphRunner(graph, solver=args.solver, seed=args.seed)
    out = prepare_folder(args.out, RUN_FILES, overwrite=args.overwrite)

    class Started(Hook):
        """A hook of the loop saying, just before the first tick, that the run has started."""

        def start(self, loop: ClosedLoop) -> None:
            print(
                f"{graph.name}: running (at most {graph.max_duration:g} s simulated; Ctrl-C "
                "stops the run and saves what was simulated)",
                file=sys.stderr,
                flush=True,
            )

    try:
        result = runner.run(
            progress=not args.quiet,
            video=args.video,
            render=args.viewer,
            hooks=[Started()],
            insets=insets,
        )
    except RunInterrupted as interrupt:
        result = interrupt.partial
    files = result.save(out)
    frame = args.frame or next(
        (f for f in ("tool/tip", "flange") if f in runner.robot.frame_names), "flange"
    )
    plotting = time.perf_counter()
    files.append(plot_graph_run(result, runner.robot, out / "run.png", frame))
    plot_s = time.perf_counter() - plotting
    print(f"{graph.name}: {result.outcome} after {result.duration:.2f} s ({result.reason})")
    for visit in result.visits:
        print(f"  {visit.name:<16} {visit.start:8.3f} → {visit.end:8.3f} s  {visit.exit}")
    for key, value in result.store.items():
        if key not in graph.values:
            print(f"  stored {key} = {np.round(value, 6)}")
    for key, value in result.metrics.items():
        print(f"  {key} = {value:.6g}" if isinstance(value, float) else f"  {key} = {value}")
    for fault in result.faults:
        print(f"  fault: {fault['detail']} ({fault['start']:.3f} s, {fault['ticks']} ticks)")
    print("wrote " + ", ".join(str(f) for f in files) + (f", {args.video}" if args.video else ""))
    print(_time_line(result.duration, result.timing, plot_s))
    if result.outcome == "interrupted":
        return EXIT_INTERRUPTED
    return 0 if result.outcome == "success" else 1


def _campaign(args: argparse.Namespace) -> int:
    from wbcf.graph.campaign import (
        RunStore,
        format_runs,
        format_summary,
        plot_campaign,
        run_campaign,
        runs_csv,
        summarize,
    )
    from wbcf.outputs import check_file, write_text

    file = _file(args.file)
    if args.json:
        check_file(args.json, "--json")
    if args.resume and not args.out:
        raise ConfigurationError("--resume: give the campaign's folder with --out")
    seeds = range(args.first, args.first + args.seeds)
    solvers = args.solver or [None]
    header = {"file": str(Path(file).resolve()), "sets": args.set or []}
    store = RunStore(args.out, header, args.resume, args.overwrite) if args.out else None
    if store is not None and store.runs and not args.quiet:
        print(f"resuming {args.out}: {len(store.runs)} runs finished before", file=sys.stderr)
    start = time.perf_counter()

    def report(run: dict, done: int, total: int) -> None:
        if not args.quiet:
            elapsed = time.perf_counter() - start
            setting = f" [{', '.join(run['setting'])}]" if run["setting"] else ""
            print(
                f"[{done}/{total} {elapsed:6.0f} s] {run['solver']} seed {run['seed']}"
                f"{setting}: {run['outcome']} after {run['duration_s']:.2f} s",
                file=sys.stderr,
                flush=True,
            )

    try:
        runs = run_campaign(
            file,
            seeds,
            solvers,
            args.set or [],
            jobs=args.jobs,
            on_run=report,
            sweeps=args.sweep or [],
            ray=args.ray,
            store=store,
        )
    except KeyboardInterrupt:
        kept = f"; the finished runs are in {store.path} (--resume goes on)" if store else ""
        print(f"interrupted{kept}", file=sys.stderr)
        return EXIT_INTERRUPTED
    rows = summarize(runs)
    if args.verbose:
        print(format_runs(runs))
    print(format_summary(rows))
    document = json.dumps({"file": file, "summary": rows, "runs": runs}, indent=1, default=str)
    if args.json:
        write_text(args.json, document)
        print(f"wrote {args.json}")
    if args.out:
        out = Path(args.out)
        write_text(out / "campaign.json", document)
        write_text(out / "campaign.csv", runs_csv(runs))
        plot_campaign(runs, out / "campaign.png")
        print(f"wrote {out}/campaign.json, campaign.csv, campaign.png ({len(runs)} runs)")
    return 0 if all(r["passed"] == r["runs"] for r in rows) else 1


def _validate(args: argparse.Namespace) -> int:
    graph = _load(args)
    count = sum(len(p.transitions) for p in graph.phases.values())
    print(
        f"{args.file}: ok — {len(graph.phases)} phases, {count} transitions, start {graph.start!r}"
    )
    return 0


def _graph(args: argparse.Namespace) -> int:
    from wbcf.graph.export import to_dot, to_mermaid

    graph = _load(args)
    print(to_dot(graph) if args.format == "dot" else to_mermaid(graph))
    return 0


def _vs_compare(args: argparse.Namespace) -> int:
    from wbcf.vision import compare

    return compare.run_from_args(args)


def _configure_vs_compare(parser: argparse.ArgumentParser) -> object:
    from wbcf.vision import compare

    return compare.configure_parser(parser)


class _LazyParser(argparse.ArgumentParser):
    """A subcommand's parser whose options are added when it is first used (to parse or to
    print its help): ``configure`` may import what ``wbcf --help`` should not pay for."""

    def __init__(
        self,
        *args: Any,
        configure: Callable[[argparse.ArgumentParser], object] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        self._configure = configure

    def _configured(self) -> None:
        configure, self._configure = self._configure, None
        if configure is not None:
            configure(self)

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        self._configured()
        return super().parse_known_args(args, namespace)

    def format_usage(self) -> str:
        self._configured()
        return super().format_usage()

    def format_help(self) -> str:
        self._configured()
        return super().format_help()


_OVERWRITE_HELP = (
    "use an --out folder that already holds files: the files a run writes there are removed "
    "before the run starts, any other file is kept"
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wbcf", description="Prioritized whole-body control of robot manipulators."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_LazyParser)
    demo = sub.add_parser(
        "demo", help="run a closed-loop demo in MuJoCo (headless) and write its plot"
    )
    demo.add_argument("--robot", default="tx90", help="tx90 or iiwa14 (default tx90)")
    demo.add_argument("--solver", default="nullspace", choices=["nullspace", "hqp", "potential"])
    demo.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    demo.add_argument("--dt", type=float, default=0.002, help="control period [s]")
    demo.add_argument(
        "--out",
        default="out/demo",
        help="output folder (log.npz, demo.png, summary.json); it must be empty or new, "
        "unless --overwrite",
    )
    demo.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    demo.add_argument(
        "--video", action="store_true", help="also record demo.mp4 offscreen (needs EGL or OSMesa)"
    )
    demo.add_argument(
        "--quiet", action="store_true", help="no progress bar (drawn only on a terminal)"
    )
    demo.set_defaults(func=_demo)
    lister = sub.add_parser(
        "list",
        help="show the robots, tools, scenes, apps, solvers, and the task-graph types with "
        "their parameters",
    )
    lister.add_argument(
        "what",
        nargs="?",
        choices=["models", "apps", *_KINDS, "frames"],
        help="only this part (default all); 'frames ROBOT' lists a robot's frames and joints "
        "(and with --scene the scene's geoms)",
    )
    lister.add_argument("robot", nargs="?", help="for 'frames': a robot name or file")
    lister.add_argument("--tool", default=None, help="for 'frames': attach this tool")
    lister.add_argument("--scene", default=None, help="for 'frames': place it in this scene")
    lister.add_argument(
        "--tool-frame", default=None, help="for 'frames': the body or site the tool attaches at"
    )
    lister.set_defaults(func=_list)
    runner = sub.add_parser("run", help="run a task-graph file (or an app by name) in MuJoCo")
    runner.add_argument("file", help="a task-graph file or an app's name (wbcf list)")
    runner.add_argument("--seed", type=int, default=0, help="seed of a per-seed scene")
    runner.add_argument("--solver", choices=["nullspace", "hqp", "potential"], default=None)
    runner.add_argument(
        "--set", action="append", metavar="KEY.PATH=VALUE", help="override a value of the file"
    )
    runner.add_argument("--viewer", action="store_true", help="MuJoCo's viewer (needs a display)")
    runner.add_argument("--video", default=None, help="record an mp4 offscreen")
    shown = runner.add_mutually_exclusive_group()
    shown.add_argument(
        "--insets",
        metavar="CAMERAS",
        default=None,
        help="with --video: inset these cameras' views (comma-separated names, or 'all') in "
        "the top corners, the markers the sensor found drawn on them (default: every camera "
        "the controller reads, if the graph has cameras; --insets all: every one, an error "
        "if it has none)",
    )
    shown.add_argument(
        "--no-insets",
        action="store_true",
        help="with --video: the scene alone, without the cameras' views",
    )
    runner.add_argument(
        "--out",
        default="out/run",
        help="folder for log.npz, summary.json, run.png; it must be empty or new, unless "
        "--overwrite (checked before the run; Ctrl-C saves what was simulated, outcome "
        "'interrupted')",
    )
    runner.add_argument("--overwrite", action="store_true", help=_OVERWRITE_HELP)
    runner.add_argument("--frame", default=None, help="frame whose path is plotted (tool/tip)")
    runner.add_argument(
        "--quiet", action="store_true", help="no progress bar (drawn only on a terminal)"
    )
    runner.set_defaults(func=_run)
    campaign = sub.add_parser(
        "campaign", help="run a task graph over many seeds and print its summary table"
    )
    campaign.add_argument("file", help="a task-graph file or an app's name")
    campaign.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    campaign.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    campaign.add_argument(
        "--solver",
        nargs="+",
        choices=["nullspace", "hqp", "potential"],
        default=None,
        help="one or more solvers (default the file's)",
    )
    campaign.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    campaign.add_argument(
        "--sweep",
        action="append",
        metavar="KEY.PATH=V1,V2,...",
        help="run every seed again with each value (repeat for a grid), e.g. "
        "--sweep 'values.push=5 N,10 N'",
    )
    campaign.add_argument(
        "--jobs", type=int, default=2, help="worker processes, or a local Ray's CPUs (default 2)"
    )
    campaign.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: a local instance, or the cluster at ADDRESS (needs wbcf[ray])",
    )
    campaign.add_argument(
        "--out",
        default=None,
        help="folder for the runs as they finish (runs.jsonl), campaign.json/.csv and a plot",
    )
    campaign.add_argument(
        "--resume",
        action="store_true",
        help="go on with the campaign in --out: finished runs are not run again",
    )
    campaign.add_argument(
        "--overwrite", action="store_true", help="replace an earlier campaign in --out"
    )
    campaign.add_argument("--json", default=None, help="write the runs and the summary here")
    campaign.add_argument("--verbose", action="store_true", help="one line per run")
    campaign.add_argument("--quiet", action="store_true", help="no line per finished run")
    campaign.set_defaults(func=_campaign)
    validator = sub.add_parser("validate", help="check a task-graph file without running it")
    validator.add_argument("file")
    validator.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    validator.set_defaults(func=_validate)
    grapher = sub.add_parser("graph", help="export a task graph as Mermaid or DOT")
    grapher.add_argument("file")
    grapher.add_argument("--format", choices=["mermaid", "dot"], default="mermaid")
    grapher.set_defaults(func=_graph)
    vs = sub.add_parser(
        "vs-compare",
        help="chapter 6: IBVS, PBVS, 2½D and 6DVS on tests 1-5 (Table 6.3)",
        configure=_configure_vs_compare,  # its options name the vision package's tests
    )
    vs.set_defaults(func=_vs_compare)
    return parser


#: Exit status when the reader of the output went away (128 + SIGPIPE, as a shell reports it).
EXIT_CLOSED_PIPE = 141


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status.

    0: done (a run: success), 1: a run that failed, 2: an error (one line, no traceback),
    130: Ctrl-C (a run saves what was simulated first), 141: the output pipe was closed
    (``wbcf list | head``): the rest of the output is dropped quietly.
    """
    args = build_parser().parse_args(argv)
    if argv is None and args.func in (_list, _validate, _graph) and "mujoco" not in sys.modules:
        # the script, one command a process, which reads robots and draws nothing: MuJoCo's
        # OpenGL off spares loading GLFW (a probe subprocess, ~0.1 s here; bench_startup.py)
        os.environ["MUJOCO_GL"] = "disable"
    try:
        return int(args.func(args))
    except WbcfError as error:
        print(f"wbcf: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("wbcf: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader is gone: send what is still buffered nowhere, so that the interpreter's
        # last flush at exit does not fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_CLOSED_PIPE


__all__ = ["build_parser", "main"]
if __name__ == "__main__":
    raise SystemExit(main())
