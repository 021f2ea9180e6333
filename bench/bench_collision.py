"""Wall time of a control tick with collision avoidance, the box-edge scene, before and after.

Usage::

    python bench/bench_collision.py [--before REV] [--repeats N] [--json out.json]

The scene and stack of tests/test_avoidance.py's reach past a box edge: the TX90 with the probe
tool in ``models/scenes/box_edge.xml``, ``Stack([JointLimits(), TorqueLimits(),
ObstacleAvoidance(world)], PoseTask("tool/tip", behind the box), PostureTask(q0))``, for each
solver ("nullspace", "hqp"). The loop is closed on the controller's own model (q̈ integrated
as in bench_tick.py) for the 3.5 s of the reach (1,750 ticks: the tip goes round the box edge,
with up to ~4 pairs within the influence distance), timed tick by tick, ``Controller.step``
whole and the collision world's part (``CollisionModel.update``: placement, broad phase,
distances, look-ahead, rows) on its own.

``--before REV`` (default: the branch's base, 152c275) times the same loop on the code of that
git revision too, in a subprocess that imports wbcf from ``git archive REV`` laid out as the
package, in the same run; ``--before none`` times this tree only. Each configuration runs
``--repeats`` times (default 3, alternating before and after) and the medians and p90s are
over all the ticks of its repeats.

``--backends`` compares instead the three distance libraries at hand on the same pairs: the
states of one reach (every 10th tick), every robot-geom-obstacle pair the world checks, each
measured by coal (pinocchio's ``computeDistance`` on the world's geometry model, as the tick
does), python-fcl (the world's backend before, in millimetres) and ``mujoco.mj_geomDistance``
on the compiled plant: the time per pair (placements set in place, ``mj_kinematics`` once per
state counted apart) and the largest difference to coal's distance over the pairs within the
influence distance; "coal" is the world's whole narrow phase of a pair (witness points
included), "coal functor" the ``pin.computeDistance`` call alone.

``--phases`` splits the collision world's update into its steps on the same states (every 5th
tick of one reach, each step's minimum over 5 replays): placing the geoms, the broad phase
(with the narrow phase of the pairs it hands on), the look-ahead and the rows.

``--clock cpu`` times the thread's CPU time (``time.thread_time_ns``) instead of the wall
time, for a machine shared with other jobs.
Timings are measured, never asserted.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

DT = 0.002
DURATION = 3.5
SOLVERS = ("nullspace", "hqp")
START = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
GOAL = np.array([0.5, 0.55, 0.5])  # behind the box, 0.65 m from the start
ROOT = Path(__file__).resolve().parent.parent
#: Where each subpackage lives in the source tree (pyproject.toml's package-dir).
LAYOUT = {"wbcf": "wbcf", "tasks": "wbcf/tasks", "constraints": "wbcf/constraints",
          "apps": "wbcf/apps", "models": "wbcf/models"}  # fmt: skip
CLOCKS = {"wall": time.perf_counter_ns, "cpu": time.thread_time_ns}
clock = CLOCKS[os.environ.get("WBCF_BENCH_CLOCK", "wall")]  # --clock, passed to the children


def loop(solver: str) -> dict[str, Any]:
    """Time one closed-loop reach past the box edge: ticks and collision parts [ns]."""
    import pinocchio as pin

    import wbcf
    from wbcf.collision import CollisionModel
    from wbcf.constraints import JointLimits, ObstacleAvoidance, TorqueLimits
    from wbcf.tasks import PoseTask, PostureTask

    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    robot.update(START, np.zeros(6))
    tip = robot.transform("tool/tip")
    target = pin.SE3(tip.rotation, GOAL.copy())
    world = CollisionModel.from_description(description, self_collision=False)
    avoidance = ObstacleAvoidance(world)

    def controller(*safety: Any) -> wbcf.Controller:
        stack = wbcf.Stack(
            [JointLimits(), TorqueLimits(), *safety],
            PoseTask("tool/tip", target, kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0),
            PostureTask(START, kp=10.0),
        )
        return wbcf.Controller(wbcf.Robot(description), stack, solver, dt=DT)

    spent = [0, 0]  # world.update, the constraint's form (world.update included) [ns]

    def timed(method: Any, slot: int) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            out = method(*args, **kwargs)
            spent[slot] += clock() - t0
            return out

        return wrapper

    world.update = timed(world.update, 0)  # type: ignore[method-assign]
    avoidance.inequalities = timed(avoidance.inequalities, 1)  # type: ignore[method-assign]
    avoidance.locks = timed(avoidance.locks, 1)  # type: ignore[method-assign]
    with_it, without = controller(avoidance), controller()
    ticks = round(DURATION / DT)
    total = np.empty(ticks, dtype=np.int64)
    collision = np.empty(ticks, dtype=np.int64)
    constraint = np.empty(ticks, dtype=np.int64)
    bare = np.empty(ticks, dtype=np.int64)
    pairs = np.empty(ticks, dtype=np.int64)
    q, v = START.copy(), np.zeros(6)
    closest, ok = np.inf, 0
    gc.collect()
    gc.disable()
    try:
        for k in range(ticks):
            spent[0] = spent[1] = 0
            t0 = clock()
            cmd = with_it.step(q, v)
            total[k] = clock() - t0
            collision[k], constraint[k] = spent
            t0 = clock()  # the same state without the constraint
            without.step(q, v)
            bare[k] = clock() - t0
            pairs[k] = len(world.obstacle_proximities)
            closest = min(closest, *(p.distance for p in world.obstacle_proximities), np.inf)
            ok += bool(cmd.status.ok)
            q, v = q + v * DT + 0.5 * DT * DT * cmd.qdd, v + cmd.qdd * DT
    finally:
        gc.enable()
    robot.update(q, v)
    return {
        "solver": solver,
        "tick_ns": total.tolist(),
        "collision_ns": collision.tolist(),
        "constraint_ns": constraint.tolist(),
        "bare_ns": bare.tolist(),
        "pairs": pairs.tolist(),
        "min_distance_m": float(closest),
        "final_error_m": float(np.linalg.norm(robot.position("tool/tip") - GOAL)),
        "ok_fraction": ok / ticks,
    }


def backends() -> dict[str, Any]:
    """Time and compare coal, python-fcl and mj_geomDistance on the reach's pairs."""
    import fcl
    import mujoco
    import pinocchio as pin

    import wbcf
    from wbcf.collision import Box, Capsule, CollisionModel, Cylinder, Sphere

    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    states = [s for k, s in enumerate(loop_states()) if k % 10 == 0]
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, self_collision=False)
    plant = description.compile_plant()
    data = mujoco.MjData(plant)
    pairs = [
        (i, name)
        for name, o in world.obstacles.items()
        for i, g in enumerate(world.robot_geoms)
        if world._checks(g, o)
    ]
    mm = 1000.0

    def fcl_geometry(shape: Any) -> Any:
        if isinstance(shape, Sphere):
            return fcl.Sphere(mm * shape.radius)
        if isinstance(shape, Capsule):
            return fcl.Capsule(mm * shape.radius, 2 * mm * shape.half_length)
        if isinstance(shape, Cylinder):
            return fcl.Cylinder(mm * shape.radius, 2 * mm * shape.half_length)
        assert isinstance(shape, Box)
        return fcl.Box(*(2 * mm * np.asarray(shape.half_extents)))

    fcl_robot = {i: fcl.CollisionObject(fcl_geometry(world.robot_geoms[i].shape)) for i, _ in pairs}
    fcl_obstacle = {}
    for name, o in world.obstacles.items():
        fcl_obstacle[name] = fcl.CollisionObject(
            fcl_geometry(o.shape), fcl.Transform(o.pose.rotation, mm * o.pose.translation)
        )
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    mj_geom = {i: plant.geom(world.robot_geoms[i].name).id for i, _ in pairs}
    mj_obstacle = {name: plant.geom(name).id for name in world.obstacles}
    fromto = np.zeros(6)
    spent = dict.fromkeys(("coal", "coal functor", "python-fcl", "mj_geomDistance"), 0)
    spent["mj_kinematics"] = 0
    worst = {"python-fcl": 0.0, "mj_geomDistance": 0.0}
    near = 0
    for q, v in states:
        robot.update(q, v)
        world.place(robot)
        scene = world._scene
        ids = [scene.pairs[("obstacle", i, name)] for i, name in pairs]
        t0 = clock()
        ours = [
            world._pair(("obstacle", i, name), k, scene.data).distance
            for (i, name), k in zip(pairs, ids, strict=True)
        ]
        t1 = clock()
        for k in ids:  # the call alone: pinocchio's placements, its functor and request
            pin.computeDistance(scene.geometry, scene.data, k)
        t1b = clock()
        theirs = []
        for i, name in pairs:
            pose = world.robot_geoms[i].pose
            obj = fcl_robot[i]
            obj.setRotation(pose.rotation)
            obj.setTranslation(mm * pose.translation)
            theirs.append(fcl.distance(obj, fcl_obstacle[name], request, fcl.DistanceResult()) / mm)
        t2 = clock()
        data.qpos[:] = q
        mujoco.mj_kinematics(plant, data)
        t3 = clock()
        mj = [
            mujoco.mj_geomDistance(plant, data, mj_geom[i], mj_obstacle[name], 1.0, fromto)
            for i, name in pairs
        ]
        t4 = clock()
        spent["coal"] += t1 - t0
        spent["coal functor"] += t1b - t1
        spent["python-fcl"] += t2 - t1b
        spent["mj_kinematics"] += t3 - t2
        spent["mj_geomDistance"] += t4 - t3
        for d, d_fcl, d_mj in zip(ours, theirs, mj, strict=True):
            if d < world.influence_distance:
                near += 1
                worst["python-fcl"] = max(worst["python-fcl"], abs(d_fcl - d))
                worst["mj_geomDistance"] = max(worst["mj_geomDistance"], abs(d_mj - d))
    calls = len(states) * len(pairs)
    return {
        "states": len(states),
        "pairs_per_state": len(pairs),
        "pairs_within_influence": near,
        "us_per_pair": {k: spent[k] / calls / 1e3 for k in spent if k != "mj_kinematics"},
        "mj_kinematics_us_per_state": spent["mj_kinematics"] / len(states) / 1e3,
        "max_difference_to_coal_m": worst,
    }


def phases() -> dict[str, Any]:
    """The collision world's update step by step on the reach's states [µs, median and p90]."""
    import wbcf
    from wbcf.collision import CollisionModel

    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    states = loop_states()[::5]
    robot = wbcf.Robot(description)
    world = CollisionModel.from_description(description, self_collision=False)
    steps = ("place", "broad phase", "look-ahead", "rows", "update")
    best = {k: np.full(len(states), np.inf) for k in steps}
    found_pairs = np.zeros(len(states))
    for _ in range(5):
        for s, (q, v) in enumerate(states):
            robot.update(q, v)
            t0 = clock()
            world.place(robot)
            t1 = clock()
            found = world._broad_phase()
            t2 = clock()
            ahead = world._look_ahead(robot, found, DT)
            t3 = clock()
            world._rows(robot, found, ahead, DT)
            t4 = clock()
            world.update(robot, DT, force=True)
            t5 = clock()
            for k, t in zip(steps, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
                best[k][s] = min(best[k][s], t)
            found_pairs[s] = len(found)
    return {
        "states": len(states),
        "pairs": float(found_pairs.mean()),
        "candidates": int(world._candidates.geoms.shape[0]) if world._candidates else 0,
        "steps_us": {k: stats(best[k].tolist()) for k in steps},
    }


def loop_states() -> list[tuple[Any, Any]]:
    """The (q, v) of every tick of one null-space reach (closed on the controller's model)."""
    import pinocchio as pin

    import wbcf
    from wbcf.collision import CollisionModel
    from wbcf.constraints import JointLimits, ObstacleAvoidance, TorqueLimits
    from wbcf.tasks import PoseTask, PostureTask

    description = wbcf.Description("tx90", tool="probe", scene="box_edge")
    robot = wbcf.Robot(description)
    robot.update(START, np.zeros(6))
    target = pin.SE3(robot.transform("tool/tip").rotation, GOAL.copy())
    world = CollisionModel.from_description(description, self_collision=False)
    stack = wbcf.Stack(
        [JointLimits(), TorqueLimits(), ObstacleAvoidance(world)],
        PoseTask("tool/tip", target, kp=100.0, max_linear_speed=0.5, max_angular_speed=1.0),
        PostureTask(START, kp=10.0),
    )
    controller = wbcf.Controller(wbcf.Robot(description), stack, "nullspace", dt=DT)
    q, v = START.copy(), np.zeros(6)
    states = []
    for _ in range(round(DURATION / DT)):
        states.append((q.copy(), v.copy()))
        qdd = controller.step(q, v).qdd
        q, v = q + v * DT + 0.5 * DT * DT * qdd, v + qdd * DT
    return states


def unpack(rev: str, into: Path) -> Path:
    """The wbcf package of a git revision, laid out as installed (wbcf/, wbcf/tasks, ...)."""
    archive = into / "src.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev, *LAYOUT], stdout=f, check=True)
    src = into / "src"
    with tarfile.open(archive) as tar:
        tar.extractall(src, filter="data")
    site = into / "site"
    for part, place in LAYOUT.items():
        shutil.copytree(src / part, site / place, dirs_exist_ok=True)
    return site


def child(site: Path | None, solver: str) -> dict[str, Any]:
    """Run :func:`loop` in a fresh interpreter (importing wbcf from ``site`` if given)."""
    env = dict(os.environ)
    if site is not None:
        env["PYTHONPATH"] = str(site)
    out = subprocess.run(
        [sys.executable, __file__, "--child", solver],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=tempfile.gettempdir(),  # so that `import wbcf` does not find this tree by cwd
    )
    result: dict[str, Any] = json.loads(out.stdout.splitlines()[-1])
    return result


def stats(ns: list[int]) -> tuple[float, float]:
    us = np.asarray(ns) / 1e3
    return float(np.median(us)), float(np.percentile(us, 90))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="152c275", help="git revision, or 'none'")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--solver", choices=SOLVERS, action="append", help="default: both")
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--child", choices=SOLVERS, help=argparse.SUPPRESS)
    parser.add_argument(
        "--backends", action="store_true", help="compare coal, python-fcl, mj_geomDistance"
    )
    parser.add_argument("--phases", action="store_true", help="the world's update step by step")
    parser.add_argument(
        "--clock",
        choices=CLOCKS,
        default="wall",
        help="wall: perf_counter (default); cpu: the thread's CPU time (a loaded machine)",
    )
    args = parser.parse_args(argv)
    os.environ["WBCF_BENCH_CLOCK"] = args.clock  # for the children
    global clock
    clock = CLOCKS[args.clock]
    if args.child:
        print(json.dumps(loop(args.child)))
        return 0
    if args.phases:
        found = phases()
        print(
            f"box-edge reach: {found['states']} states, {found['candidates']} candidate pairs, "
            f"{found['pairs']:.2f} within the influence distance, clock {args.clock}"
        )
        for name, (median, p90) in found["steps_us"].items():
            print(f"  {name:<12} median {median:7.1f} µs  p90 {p90:7.1f} µs")
        if args.json:
            Path(args.json).write_text(json.dumps(found, indent=1))
        return 0
    if args.backends:
        found = backends()
        print(f"box-edge reach: {found['states']} states × {found['pairs_per_state']} pairs "
              f"({found['pairs_within_influence']} within the influence distance), clock "
              f"{args.clock}")  # fmt: skip
        for name, us in found["us_per_pair"].items():
            worst = found["max_difference_to_coal_m"].get(name)
            agree = "" if worst is None else f", max |d - d_coal| {worst:.2e} m"
            print(f"  {name:<16} {us:6.2f} µs per pair{agree}")
        print(f"  (mj_kinematics  {found['mj_kinematics_us_per_state']:6.2f} µs per state)")
        if args.json:
            Path(args.json).write_text(json.dumps(found, indent=1))
        return 0
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    start_load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        versions: dict[str, Path | None] = {"after": None}
        if args.before != "none":
            versions = {"before": unpack(args.before, Path(tmp)), **versions}
        for _ in range(args.repeats):
            for solver in args.solver or SOLVERS:
                for version, site in versions.items():
                    runs.setdefault((version, solver), []).append(child(site, solver))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"box-edge reach, TX90 + probe, {round(DURATION / DT)} ticks × {args.repeats} repeats, "
          f"before = {args.before}, clock {args.clock}, "
          f"load(1 min) {start_load:.2f} at the start, {load:.2f} at the end")  # fmt: skip
    header = (
        f"{'solver':<10} {'code':<7} {'tick med µs':>11} {'tick p90 µs':>11} "
        f"{'coll med µs':>11} {'coll p90 µs':>11} {'cstr med µs':>11} {'bare med µs':>11} "
        f"{'near pairs':>10} {'min d mm':>9} {'end err mm':>10} {'ok %':>6}"
    )
    print(header)
    print("-" * len(header))
    report = []
    for (version, solver), results in runs.items():
        tick = [x for r in results for x in r["tick_ns"]]
        coll = [x for r in results for x in r["collision_ns"]]
        cstr = [x for r in results for x in r["constraint_ns"]]
        bare = [x for r in results for x in r["bare_ns"]]
        pairs = [x for r in results for x in r["pairs"]]
        (tm, tp), (cm, cp), (km, kp), (bm, bp) = stats(tick), stats(coll), stats(cstr), stats(bare)
        row = {
            "solver": solver,
            "code": version,
            "tick_median_us": tm,
            "tick_p90_us": tp,
            "collision_median_us": cm,
            "collision_p90_us": cp,
            "constraint_median_us": km,
            "constraint_p90_us": kp,
            "bare_median_us": bm,
            "bare_p90_us": bp,
            "mean_pairs": float(np.mean(pairs)),
            "min_distance_m": min(r["min_distance_m"] for r in results),
            "final_error_m": max(r["final_error_m"] for r in results),
            "ok_fraction": min(r["ok_fraction"] for r in results),
        }
        report.append(row)
        print(
            f"{solver:<10} {version:<7} {tm:>11.1f} {tp:>11.1f} {cm:>11.1f} {cp:>11.1f} "
            f"{km:>11.1f} {bm:>11.1f} "
            f"{row['mean_pairs']:>10.2f} {1e3 * row['min_distance_m']:>9.2f} "
            f"{1e3 * row['final_error_m']:>10.2f} {100 * row['ok_fraction']:>6.1f}"
        )
    if args.json:
        out = {"before": args.before, "clock": args.clock, "load_1m": [start_load, load],
               "rows": report}  # fmt: skip
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
