"""Strict priority of both solvers over random stacks with rank-deficient rows.

Usage::

    python bench/fuzz_solvers.py [--stacks 300] [--seed 0] [--robots tx90 iiwa14]

For each robot and solver (null space, stacked QP with proxqp) it draws ``--stacks`` random
stacks (``tests/random_stacks.py``: 2-4 task levels, optionally below joint and torque limits,
with structurally zero rows, repeated tasks and joint tasks on held joints), solves each and
every truncation of it, and counts the stacks whose status is ok although a higher level's
result changed by more than 1e-6 (relative) or the command is not finite. The test suite runs
a seeded subset of the same check (``tests/test_solver_fuzz.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import wbcf
from tests.random_stacks import (
    check_priority,
    dropped_solvable,
    joint_stack,
    random_stack,
)
from wbcf.solvers import available_backends, solver_class

#: The solvers with a strict priority to check (by their registered names).
SOLVERS = {name: solver_class(name) for name in ("nullspace", "hqp")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stacks", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robots", nargs="+", default=["tx90", "iiwa14"])
    parser.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    parser.add_argument(
        "--fallback",
        action="store_true",
        help="instead: stacks under torque limits, per QP backend, count levels dropped "
        "although the solution above satisfies them",
    )
    args = parser.parse_args()
    if args.fallback:
        fallback(args)
        return
    print("robot   solver     stacks  ok  failed  worst(ok)  max|tau|(ok) N·m  seconds")
    for name in args.robots:
        robot = wbcf.Robot(name)
        for solver in args.solvers:
            rng = np.random.default_rng(args.seed)
            start = time.perf_counter()
            ok = failed = 0
            worst = tau = 0.0
            examples: list[str] = []
            for i in range(args.stacks):
                stack = random_stack(robot, rng)
                check = check_priority(SOLVERS[solver], robot, stack)
                if check.ok:
                    ok += 1
                    worst = max(worst, check.worst)
                    tau = max(tau, check.tau_max)
                if check.failed:
                    failed += 1
                    if len(examples) < 5:
                        examples.append(
                            f"  stack {i}: worst {check.worst:.2e}, max|tau| {check.tau_max:.2e}"
                        )
            seconds = time.perf_counter() - start
            print(
                f"{name:7s} {solver:9s} {args.stacks:6d} {ok:4d} {failed:6d}  "
                f"{worst:9.2e}  {tau:12.1f}  {seconds:7.1f}"
            )
            for line in examples:
                print(line)


def fallback(args: argparse.Namespace) -> None:
    """Stacks under torque limits: random ones (joint and torque limits on top) and three
    JointTasks below TorqueLimits; per backend, how many drop a level they could solve."""
    installed = available_backends()
    # osqp (first-order, 1e-3-accurate by default) is left out, as in the priority tests
    backends = [b for b in ("proxqp", "daqp", "quadprog") if b in installed]
    print("robot   stacks        backend   stacks  dropped  dropped-solvable  seconds")
    for name in args.robots:
        robot = wbcf.Robot(name)
        for kind, make in (("random", "random"), ("3 joints", "joint")):
            for backend in backends:
                rng = np.random.default_rng(args.seed)
                start = time.perf_counter()
                dropped = solvable = 0
                for _ in range(args.stacks):
                    if make == "joint":
                        stack = joint_stack(robot, rng)
                    else:
                        stack = random_stack(robot, rng, constraints=True, torque_limits=True)
                    robot.update(stack.q, stack.v)
                    solver = wbcf.HQPSolver(backend=backend)
                    command = solver.solve(wbcf.Stack(*stack.levels), robot, 0.002)
                    dropped += command.status.fallback is not None
                    solvable += dropped_solvable(command, stack, robot)
                seconds = time.perf_counter() - start
                print(
                    f"{name:7s} {kind:13s} {backend:9s} {args.stacks:6d} {dropped:8d} "
                    f"{solvable:17d}  {seconds:7.1f}"
                )


if __name__ == "__main__":
    main()
