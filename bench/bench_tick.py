"""Wall time of one wbcf control tick, next to Pink and to a bare pinocchio + proxsuite floor.

Usage::

    python bench/bench_tick.py [--ticks N] [--warmup N] [--json out.json]

For the TX90 and the iiwa14, each solver ("nullspace", "hqp") and two stacks

* ``pose+posture``: ``Stack(PoseTask("flange"), PostureTask(q0))``,
* ``limits+pose+posture``: ``Stack([JointLimits(), TorqueLimits()], PoseTask, PostureTask)``,

it times ``Controller.step(q, v)`` (``robot.update`` + task terms + solve) along a closed loop
that integrates the commanded q̈ (q += v dt + ½ q̈ dt², v += q̈ dt) while the flange target
switches every ``SWITCH_TICKS`` ticks between the start pose and a pose about 0.2 m away, so the
state keeps moving and warm starts behave as in a real loop. Two baselines run on the same
robot and targets:

* Pink: velocity-level differential IK (``FrameTask`` + ``PostureTask`` + ``ConfigurationLimit``,
  ``solve_ik(..., solver="proxqp")``); one step = ``configuration.update(q)`` + ``solve_ik``,
  q integrated with the returned velocity.
* floor: one ``pin.computeAllTerms``, the flange Jacobian (LOCAL_WORLD_ALIGNED), the pose error,
  and one persistent, warm-started ``proxsuite.proxqp.dense.QP`` of the size of one HQP level
  (n variables, n box bounds on q̈, n torque rows), updated and solved; its q̈ is integrated.

``--breakdown`` splits instead each wbcf tick of ``limits+pose+posture`` into ``robot.update``
(one pinocchio pass and the checks and copies around it), ``stack.evaluate`` (every task's
and constraint's terms) and the solver's own work (the rest), next to what the pinocchio
calls of ``robot.update`` alone take on the same states (``pin.computeAllTerms`` +
``updateFramePlacements``).

Timings are wall time (``time.perf_counter_ns``) with the garbage collector disabled, or with
``--clock cpu`` the thread's CPU time (``time.thread_time_ns``: the time the tick ran on a
core, without the time other processes had it, for a loaded machine); they are measured,
never asserted.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import proxsuite

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import PoseTask, PostureTask

Array = npt.NDArray[np.float64]
Tick = Callable[[int], tuple[int, bool]]  # tick index -> (elapsed ns, ok)

DT = 0.002  # control period [s]
SWITCH_TICKS = 400  # the flange target alternates every 0.8 s
ROBOTS = ("tx90", "iiwa14")
SOLVERS = ("nullspace", "hqp")
CASES = ("pose+posture", "limits+pose+posture")
FRAME = "flange"
CLOCKS = {"wall": time.perf_counter_ns, "cpu": time.thread_time_ns}
clock = CLOCKS["wall"]  # set by --clock

# Start configurations away from singularities and limits [rad].
Q0: dict[str, Array] = {
    "tx90": np.array([0.1, 0.3, 1.2, 0.1, 0.8, 0.1]),
    "iiwa14": np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]),
}
# Offset of the far target from the start pose, in the world frame: 0.198 m sideways and down
# (well inside the reach: an outward target stretches the arm into its elbow singularity),
# and 0.2 rad about z.
OFFSET = np.array([0.0, 0.15, -0.13])
ROTATION = 0.2


@dataclass
class Scenario:
    """Start state and the two flange targets (placements in the world frame) of one robot."""

    robot: str
    q0: Array
    home: pin.SE3
    away: pin.SE3

    def target(self, tick: int) -> pin.SE3:
        """The flange target at a tick: away first, then alternating every SWITCH_TICKS."""
        return self.away if (tick // SWITCH_TICKS) % 2 == 0 else self.home


def scenario(name: str) -> Scenario:
    robot = wbcf.Robot(name)
    q0 = Q0[name].copy()
    robot.update(q0, np.zeros(robot.nv))
    home = robot.transform(FRAME).copy()
    rotation = pin.utils.rpyToMatrix(0.0, 0.0, ROTATION) @ home.rotation
    away = pin.SE3(rotation, home.translation + OFFSET)
    return Scenario(name, q0, home, away)


@dataclass
class Timing:
    """Samples of one timed loop [ns] and what came out of it."""

    robot: str
    case: str
    solver: str
    samples_ns: npt.NDArray[np.int64]
    ok_fraction: float = 1.0
    final_error_m: float = float("nan")
    stats: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        us = self.samples_ns / 1e3
        self.stats = {
            "median_us": float(np.median(us)),
            "p90_us": float(np.percentile(us, 90)),
            "p10_us": float(np.percentile(us, 10)),
            "p99_us": float(np.percentile(us, 99)),
            "mean_us": float(np.mean(us)),
            "min_us": float(np.min(us)),
            "max_us": float(np.max(us)),
        }

    @property
    def median(self) -> float:
        return self.stats["median_us"]


def timed_loop(tick: Tick, warmup: int, ticks: int) -> tuple[npt.NDArray[np.int64], float]:
    """Run ``warmup + ticks`` ticks of the closed loop; time the last ``ticks``.

    ``tick(i)`` advances the loop by one control period and returns the wall time of the
    controller's own work [ns] (the integration of the plant is not timed) and whether the
    tick was ok.
    """
    samples = np.empty(ticks, dtype=np.int64)
    ok = 0
    gc.collect()
    gc.disable()
    try:
        for i in range(warmup + ticks):
            elapsed, good = tick(i)
            if i >= warmup:
                samples[i - warmup] = elapsed
                ok += bool(good)
    finally:
        gc.enable()
    return samples, ok / ticks


def integrate(q: Array, v: Array, qdd: Array) -> tuple[Array, Array]:
    """One explicit step of the closed loop over the control period."""
    return q + v * DT + 0.5 * DT * DT * qdd, v + qdd * DT


# ---------------------------------------------------------------------------------------- wbcf
def make_controller(sc: Scenario, case: str, solver: str) -> tuple[wbcf.Controller, PoseTask]:
    robot = wbcf.Robot(sc.robot)
    pose = PoseTask(FRAME, sc.target(0))
    posture = PostureTask(sc.q0)
    if case == "pose+posture":
        stack = wbcf.Stack(pose, posture)
    else:
        stack = wbcf.Stack([JointLimits(), TorqueLimits()], pose, posture)
    return wbcf.Controller(robot, stack, solver=solver, dt=DT), pose


def wbcf_tick(sc: Scenario, case: str, solver: str) -> tuple[Tick, Callable[[], float]]:
    """A closed-loop tick of a wbcf controller and a function giving the final pose error [m]."""
    ctrl, pose = make_controller(sc, case, solver)
    state = [sc.q0.copy(), np.zeros(ctrl.robot.nv)]
    step = ctrl.step

    def tick(i: int) -> bool:
        if i % SWITCH_TICKS == 0:
            pose.set_target(sc.target(i))
        q, v = state
        t0 = clock()
        cmd = step(q, v)
        elapsed = clock() - t0
        state[0], state[1] = integrate(q, v, cmd.qdd)
        return elapsed, cmd.status.ok

    def error() -> float:
        return float(np.linalg.norm(ctrl.robot.position(FRAME) - pose.target.translation))

    return tick, error


# ---------------------------------------------------------------------------------------- Pink
def pink_tick(sc: Scenario) -> tuple[Tick, Callable[[], float]]:
    import pink
    from pink.limits import ConfigurationLimit

    model = wbcf.Robot(sc.robot).model
    configuration = pink.Configuration(model, model.createData(), sc.q0)
    gain = 10.0 * DT  # fraction of the error removed per step: time constant 0.1 s, as kp = 100
    frame_task = pink.tasks.FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0, gain=gain)
    posture_task = pink.tasks.PostureTask(cost=1e-3, gain=gain)
    posture_task.set_target(sc.q0)
    tasks = [frame_task, posture_task]
    limits = [ConfigurationLimit(model)]
    state = [sc.q0.copy()]

    def tick(i: int) -> bool:
        if i % SWITCH_TICKS == 0:
            frame_task.set_target(sc.target(i))
        t0 = clock()
        configuration.update(state[0])
        v = pink.solve_ik(configuration, tasks, DT, solver="proxqp", limits=limits)
        elapsed = clock() - t0
        state[0] = configuration.integrate(v, DT)
        return elapsed, True

    def error() -> float:
        configuration.update(state[0])
        current = configuration.get_transform_frame_to_world(FRAME).translation
        return float(np.linalg.norm(current - frame_task.transform_target_to_world.translation))

    return tick, error


# ---------------------------------------------------------------------------------------- floor
def floor_tick(sc: Scenario) -> tuple[Tick, Callable[[], float]]:
    """computeAllTerms + frame Jacobian + pose error + one warm-started dense QP, integrated."""
    robot = wbcf.Robot(sc.robot)
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(FRAME)
    n = model.nv
    kp, kd, w_posture, kp_posture, kd_posture, eps = (
        100.0,
        20.0,
        1e-3,
        10.0,
        2 * np.sqrt(10.0),
        1e-10,
    )
    tau_max, v_max = robot.limits.tau_max, robot.limits.v_max
    eye = np.eye(n)
    qp = proxsuite.proxqp.dense.QP(n, 0, n, True)
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 2000
    qp.settings.verbose = False
    state: list[Any] = [sc.q0.copy(), np.zeros(n), True]  # q, v, not yet initialized
    target_box = [sc.target(0)]
    error6 = np.empty(6)
    solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED

    def tick(i: int) -> bool:
        if i % SWITCH_TICKS == 0:
            target_box[0] = sc.target(i)
        q, v, first = state
        target = target_box[0]
        t0 = clock()
        pin.computeAllTerms(model, data, q, v)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)  # also sets oMf[fid]
        current = data.oMf[fid]
        error6[:3] = target.translation - current.translation
        error6[3:] = pin.log3(target.rotation @ current.rotation.T)
        r = kp * error6 - kd * (J @ v)
        upper = np.triu(data.M)
        M = upper + np.triu(upper, 1).T
        H = J.T @ J + w_posture * eye + eps * M
        g = -(J.T @ r) - w_posture * (kp_posture * (sc.q0 - q) - kd_posture * v)
        h = data.nle
        lb, ub = (-v_max - v) / DT, (v_max - v) / DT
        if first:
            qp.init(H, g, None, None, M, -tau_max - h, tau_max - h, lb, ub)
            qp.solve()
            qp.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            )
            state[2] = False
        else:
            qp.update(H, g, None, None, M, -tau_max - h, tau_max - h, lb, ub)
            qp.solve()
        qdd = np.array(qp.results.x)
        elapsed = clock() - t0
        state[0], state[1] = integrate(q, v, qdd)
        return elapsed, qp.results.info.status == solved

    def error() -> float:
        robot.update(state[0], state[1])
        return float(np.linalg.norm(robot.position(FRAME) - target_box[0].translation))

    return tick, error


# ------------------------------------------------------------------------------------ breakdown
def breakdown(ticks: int, warmup: int) -> list[dict[str, Any]]:
    """Median µs per tick of robot.update, stack.evaluate and the rest of Controller.step."""
    rows = []
    for name in ROBOTS:
        sc = scenario(name)
        for solver in SOLVERS:
            ctrl, pose = make_controller(sc, "limits+pose+posture", solver)
            spent: dict[str, int] = {}

            def timed(method: Callable[..., Any], key: str, spent: dict[str, int] = spent) -> Any:
                def wrapper(*args: Any, **kwargs: Any) -> Any:
                    t0 = clock()
                    out = method(*args, **kwargs)
                    spent[key] = spent.get(key, 0) + clock() - t0
                    return out

                return wrapper

            ctrl.robot.update = timed(ctrl.robot.update, "robot.update")  # type: ignore[method-assign]
            ctrl.stack.evaluate = timed(ctrl.stack.evaluate, "stack.evaluate")  # type: ignore[method-assign]
            samples: dict[str, list[int]] = {"step": [], "robot.update": [], "stack.evaluate": []}
            q, v = sc.q0.copy(), np.zeros(ctrl.robot.nv)
            states = []
            gc.collect()
            gc.disable()
            try:
                for i in range(warmup + ticks):
                    if i % SWITCH_TICKS == 0:
                        pose.set_target(sc.target(i))
                    spent.clear()
                    t0 = clock()
                    cmd = ctrl.step(q, v)
                    elapsed = clock() - t0
                    if i >= warmup:
                        samples["step"].append(elapsed)
                        samples["robot.update"].append(spent.get("robot.update", 0))
                        samples["stack.evaluate"].append(spent.get("stack.evaluate", 0))
                        states.append((q, v))
                    q, v = integrate(q, v, cmd.qdd)
                model = ctrl.robot.model
                data = model.createData()
                kernel = []
                for q, v in states:
                    t0 = clock()
                    pin.computeAllTerms(model, data, q, v)
                    pin.updateFramePlacements(model, data)
                    kernel.append(clock() - t0)
            finally:
                gc.enable()
            step = np.asarray(samples["step"])
            rest = (
                step - np.asarray(samples["robot.update"]) - np.asarray(samples["stack.evaluate"])
            )
            rows.append(
                {
                    "robot": name,
                    "solver": solver,
                    "step_us": float(np.median(step)) / 1e3,
                    "robot_update_us": float(np.median(samples["robot.update"])) / 1e3,
                    "stack_evaluate_us": float(np.median(samples["stack.evaluate"])) / 1e3,
                    "solver_us": float(np.median(rest)) / 1e3,
                    "pinocchio_us": float(np.median(kernel)) / 1e3,
                }
            )
    return rows


# ---------------------------------------------------------------------------------------- report
def machine() -> dict[str, Any]:
    import qpsolvers

    info: dict[str, Any] = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "python": sys.version.split()[0],
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "proxsuite": proxsuite.__version__,
        "qpsolvers": qpsolvers.__version__,
        "wbcf": getattr(wbcf, "__version__", "?"),
    }
    try:
        import pink

        info["pink"] = pink.__version__
    except ImportError:
        info["pink"] = None
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        info["cpu"] = names[0] if names else platform.processor()
    except OSError:
        info["cpu"] = platform.processor()
    if hasattr(os, "getloadavg"):
        info["loadavg_1m"] = os.getloadavg()[0]
    return info


def ratio(a: float, b: float | None) -> float | None:
    return None if b is None or b <= 0 else a / b


def fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def run(ticks: int, warmup: int, with_pink: bool = True) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    baselines: list[dict[str, Any]] = []
    for name in ROBOTS:
        sc = scenario(name)
        base: dict[str, Timing] = {}
        runs: list[tuple[str, str, Callable[[], tuple[Tick, Callable[[], float]]]]] = []
        if with_pink:
            runs.append(("pose+posture+config limits", "pink", lambda sc=sc: pink_tick(sc)))
        runs.append(("pose+posture, 1 QP", "floor", lambda sc=sc: floor_tick(sc)))
        for case in CASES:
            for solver in SOLVERS:
                runs.append((case, solver, lambda sc=sc, c=case, s=solver: wbcf_tick(sc, c, s)))
        for case, solver, make in runs:
            tick, error = make()
            samples, ok = timed_loop(tick, warmup, ticks)
            t = Timing(name, case, solver, samples, ok_fraction=ok, final_error_m=error())
            if solver in ("pink", "floor"):
                base[solver] = t
                baselines.append(summary(t))
            else:
                row = summary(t)
                row["ratio_to_pink"] = ratio(
                    t.median, base["pink"].median if "pink" in base else None
                )
                row["ratio_to_floor"] = ratio(t.median, base["floor"].median)
                rows.append(row)
    return {"results": rows, "baselines": baselines}


def summary(t: Timing) -> dict[str, Any]:
    return {
        "robot": t.robot,
        "case": t.case,
        "solver": t.solver,
        **t.stats,
        "ok_fraction": t.ok_fraction,
        "final_error_m": t.final_error_m,
        "samples_ns": t.samples_ns.tolist(),
    }


def print_report(report: dict[str, Any]) -> None:
    m = report["machine"]
    print(
        f"machine: {m['platform']} | {m['cpu']} | {m['cpu_count']} CPUs "
        f"(affinity {m['cpu_affinity']}) | load(1 min) {fmt(m.get('loadavg_1m'), 2)}"
    )
    print(
        f"python {m['python']}, numpy {m['numpy']}, pinocchio {m['pinocchio']}, "
        f"proxsuite {m['proxsuite']}, qpsolvers {m['qpsolvers']}, pink {m['pink']}"
    )
    s = report["settings"]
    print(
        f"{s['ticks']} timed ticks after {s['warmup']} warm-up ticks, dt = {s['dt']} s, "
        f"target switching every {s['switch_ticks']} ticks, gc disabled while timing, "
        f"clock {s.get('clock', 'wall')}\n"
    )
    header = (
        f"{'robot':<8} {'case':<21} {'solver':<10} {'median µs':>10} {'p90 µs':>9} "
        f"{'×Pink':>7} {'×floor':>7} {'ok %':>6}"
    )
    print(header)
    print("-" * len(header))
    for r in report["results"]:
        print(
            f"{r['robot']:<8} {r['case']:<21} {r['solver']:<10} {r['median_us']:>10.1f} "
            f"{r['p90_us']:>9.1f} {fmt(r['ratio_to_pink'], 2):>7} {fmt(r['ratio_to_floor'], 2):>7} "
            f"{100 * r['ok_fraction']:>6.1f}"
        )
    print("\nbaselines")
    header = f"{'robot':<8} {'baseline':<8} {'what':<28} {'median µs':>10} {'p90 µs':>9}"
    print(header)
    print("-" * len(header))
    for b in report["baselines"]:
        print(
            f"{b['robot']:<8} {b['solver']:<8} {b['case']:<28} {b['median_us']:>10.1f} "
            f"{b['p90_us']:>9.1f}"
        )
    print(
        "\n×Pink / ×floor: median tick / median of that baseline on the same robot (1.0 = as "
        "fast).\nok %: ticks whose status was ok (nullspace: torque not saturated; hqp: every "
        "level solved).\nNote: wall-clock timings on a shared machine are noisy (other "
        "processes, frequency\nscaling, cache state); compare ratios within one run, not "
        "absolute numbers across runs."
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--ticks", type=int, default=2000, help="timed ticks per run (default 2000)"
    )
    parser.add_argument("--warmup", type=int, default=200, help="untimed ticks first (default 200)")
    parser.add_argument("--json", metavar="PATH", help="write every number (and raw samples) here")
    parser.add_argument("--no-pink", action="store_true", help="skip the Pink baseline")
    parser.add_argument(
        "--clock",
        choices=CLOCKS,
        default="wall",
        help="wall: perf_counter (default); cpu: the thread's CPU time (a loaded machine)",
    )
    parser.add_argument(
        "--breakdown", action="store_true", help="limits+pose+posture's tick in its parts"
    )
    args = parser.parse_args(argv)
    global clock
    clock = CLOCKS[args.clock]
    if args.breakdown:
        parts = breakdown(args.ticks, args.warmup)
        print(f"limits+pose+posture, median µs per tick, clock {args.clock}, load(1 min) "
              f"{os.getloadavg()[0]:.2f}")  # fmt: skip
        print(f"{'robot':<8} {'solver':<10} {'step':>7} {'robot.update':>12} "
              f"{'(pinocchio)':>11} {'stack.evaluate':>14} {'solver':>7}")  # fmt: skip
        for r in parts:
            print(f"{r['robot']:<8} {r['solver']:<10} {r['step_us']:>7.1f} "
                  f"{r['robot_update_us']:>12.1f} {r['pinocchio_us']:>11.1f} "
                  f"{r['stack_evaluate_us']:>14.1f} {r['solver_us']:>7.1f}")  # fmt: skip
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"clock": args.clock, "breakdown": parts}, f, indent=1)
        return 0
    if args.ticks < 1 or args.warmup < 0:
        parser.error("--ticks must be ≥ 1 and --warmup ≥ 0")
    with_pink = not args.no_pink
    if with_pink:
        try:
            import pink  # noqa: F401
        except ImportError:
            print("pin-pink is not installed: skipping the Pink baseline (pip install pin-pink)")
            with_pink = False
    started = time.perf_counter()
    report: dict[str, Any] = {
        "machine": machine(),
        "settings": {
            "ticks": args.ticks,
            "warmup": args.warmup,
            "dt": DT,
            "switch_ticks": SWITCH_TICKS,
            "clock": args.clock,
        },
    }
    report.update(run(args.ticks, args.warmup, with_pink))
    report["settings"]["wall_time_s"] = time.perf_counter() - started
    print_report(report)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
