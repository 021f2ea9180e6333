"""Random priority stacks for the solver property tests, degenerate rows included.

Shared by ``tests/test_solver_fuzz.py`` (a seeded subset) and ``bench/fuzz_solvers.py`` (the
full runs). Every stack has 2-4 task levels, optionally below a level of constraints, and its
tasks are drawn so that rank-deficient rows are common:

* frames whose Jacobian has structurally zero rows in the chosen axes (zero up to rounding,
  ~1e-17, not exactly): on the iiwa14 the elbow's (and link3's) local z, which moves on a
  sphere about the shoulder; on the TX90 link3's orientation about link1's x axis; exactly
  zero rows too (joint2's position, link1's pose),
* the same task repeated, at a lower level or twice in one level,
* joint tasks on joints that a higher level holds (a joint task above, or a joint-limit lock
  of a joint at its limit moving toward it) and that pull them beyond,
* ordinary frame, joint and posture tasks that conflict with the levels above.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import qpsolvers

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.tasks import JointTask, OrientationTask, PoseTask, PositionTask, PostureTask
from wbcf.tasks.task import TaskTerms

from .helpers import random_state, relative_error, task_terms

Array = np.ndarray
Entry = wbcf.tasks.Task | wbcf.constraints.Constraint

#: (kind, frame, axes_frame) of frame tasks with structurally zero rows, by robot (its nv)
DEGENERATE_FRAMES: dict[int, list[tuple[str, str, str]]] = {
    7: [  # iiwa14
        ("position", "elbow", "local"),
        ("position", "link3", "local"),
        ("pose", "elbow", "local"),
        ("position", "joint2", "world"),
        ("pose", "link1", "world"),
    ],
    6: [  # tx90
        ("orientation", "link3", "link1"),
        ("pose", "link3", "link1"),
        ("position", "joint2", "world"),
        ("pose", "link1", "world"),
    ],
}
REGULAR_FRAMES = ["flange", "wrist_center"]


@dataclass
class RandomStack:
    """A random stack: its levels (highest first) and the state it is solved at."""

    levels: list[list[Entry]]
    q: Array
    v: Array
    constrained: bool  # the first level holds constraints


def _target(robot: wbcf.Robot, frame: str, rng: np.random.Generator) -> pin.SE3:
    T = robot.transform(frame)
    R = pin.exp3(rng.normal(scale=0.4, size=3)) @ T.rotation
    return pin.SE3(R, T.translation + rng.uniform(-0.15, 0.15, 3))


def _frame_task(
    kind: str, frame: str, axes_frame: str, target: pin.SE3, name: str
) -> PositionTask | OrientationTask | PoseTask:
    cls = {"position": PositionTask, "orientation": OrientationTask, "pose": PoseTask}[kind]
    return cls(frame, target, axes_frame=axes_frame, name=name)  # type: ignore[no-any-return]


def random_stack(
    robot: wbcf.Robot,
    rng: np.random.Generator,
    *,
    constraints: bool | None = None,
    torque_limits: bool | None = None,
) -> RandomStack:
    """A random stack at a random state of ``robot`` (updated to that state).

    Args:
        constraints: put JointLimits (and maybe TorqueLimits) on top; None: at random.
        torque_limits: include TorqueLimits in the constraint level; None: at random.
    """
    q, v = random_state(robot, rng)
    names = iter(f"t{i}" for i in range(100))
    if constraints is None:
        constraints = bool(rng.random() < 0.5)
    levels: list[list[Entry]] = []
    locked: list[int] = []
    if constraints:
        limits = JointLimits()
        limits.bind(robot)
        top: list[Entry] = [limits]
        if torque_limits or (torque_limits is None and rng.random() < 0.5):
            top.append(TorqueLimits(scale=float(rng.uniform(0.3, 1.0))))
        # one or two joints at a limit, moving toward it: locked (null space), bounded (QP)
        for j in rng.choice(robot.nv, size=int(rng.integers(1, 3)), replace=False):
            side = 1.0 if rng.random() < 0.5 else -1.0
            limit = limits.q_max[j] if side > 0 else limits.q_min[j]
            q[j] = limit - side * float(rng.uniform(0.0, 0.02))
            v[j] = side * float(rng.uniform(0.05, 0.3))
            locked.append(int(j))
        levels.append(top)
    robot.update(q, v)
    degenerate = DEGENERATE_FRAMES[robot.nv]
    made: list[Callable[[], Entry]] = []  # factories of the tasks so far, for repeats
    for _ in range(int(rng.integers(2, 5))):
        level: list[Entry] = []
        for _ in range(int(rng.integers(1, 3))):
            choice = rng.random()
            if choice < 0.3:
                kind, frame, axes_frame = degenerate[int(rng.integers(len(degenerate)))]
                target = _target(robot, frame, rng)

                def factory(k=kind, f=frame, a=axes_frame, t=target) -> Entry:
                    return _frame_task(k, f, a, t, next(names))
            elif choice < 0.45 and made:  # a task of a level above (or this one), repeated
                factory = made[int(rng.integers(len(made)))]
            elif choice < 0.65:
                pool = locked + list(range(robot.nv))
                joints = sorted({int(pool[int(rng.integers(len(pool)))]) for _ in range(2)})
                targets = {
                    robot.joint_names[j]: float(q[j] + rng.uniform(-0.5, 0.5)) for j in joints
                }

                def factory(t=targets) -> Entry:
                    return JointTask(t, name=next(names))
            elif choice < 0.8:
                q_ref = random_state(robot, rng)[0]

                def factory(t=q_ref) -> Entry:
                    return PostureTask(t, name=next(names))
            else:
                kind = ("position", "orientation", "pose")[int(rng.integers(3))]
                frame = REGULAR_FRAMES[int(rng.integers(2))]
                target = _target(robot, frame, rng)

                def factory(k=kind, f=frame, t=target) -> Entry:
                    return _frame_task(k, f, "world", t, next(names))

            made.append(factory)
            level.append(factory())
        levels.append(level)
    return RandomStack(levels, q, v, constraints)


def joint_stack(robot: wbcf.Robot, rng: np.random.Generator) -> RandomStack:
    """Torque limits (10-50 % of the robot's) above three stiff JointTasks on 1-3 random joints
    each, at a random state (updated): every level is feasible (torque bounds alone always
    are), and the torque rows bind at many rows at once."""
    q, v = random_state(robot, rng)
    robot.update(q, v)
    levels: list[list[Entry]] = [[TorqueLimits(scale=float(rng.uniform(0.1, 0.5)))]]
    for k in range(3):
        joints = rng.choice(robot.nv, size=int(rng.integers(1, 4)), replace=False)
        targets = {robot.joint_names[j]: float(q[j] + rng.uniform(-1, 1)) for j in joints}
        kp = float(rng.uniform(100, 2000))
        levels.append([JointTask(targets, kp=kp, name=f"joints{k}")])
    return RandomStack(levels, q, v, True)


def feasible(robot: wbcf.Robot, levels: list[list[Entry]], dt: float = 0.002) -> bool:
    """Whether some q̈ meets every inequality of the given levels (checked independently of
    the solvers: one quadprog QP over the raw constraint terms, min ‖q̈‖²)."""
    n = robot.nv
    G, h = [], []
    for level in levels:
        for e in level:
            if not isinstance(e, wbcf.constraints.Constraint):
                continue
            c = e.inequalities(robot, dt)  # type: ignore[attr-defined]
            rows = []
            if c.acc_lower is not None:
                rows.append((np.eye(n), c.acc_lower, np.full(n, np.inf)))
            if c.acc_upper is not None:
                rows.append((np.eye(n), np.full(n, -np.inf), c.acc_upper))
            if c.C is not None:
                rows.append((c.C, c.lower, c.upper))
            if c.tau_lower is not None:
                rows.append((robot.M, c.tau_lower - robot.h, c.tau_upper - robot.h))
            for C, lo, hi in rows:
                G += [C[np.isfinite(hi)], -C[np.isfinite(lo)]]
                h += [hi[np.isfinite(hi)], -lo[np.isfinite(lo)]]
    if not G:
        return True
    x = qpsolvers.solve_qp(
        np.eye(n), np.zeros(n), np.vstack(G), np.concatenate(h), solver="quadprog"
    )
    return x is not None


def dropped_solvable(command: wbcf.Command, stack: RandomStack, robot: wbcf.Robot) -> bool:
    """Whether the command dropped a level although the inequalities of it and the levels
    above can be met (:func:`feasible`): a level that did not need dropping."""
    k = command.status.fallback
    if k is None:
        return False
    return feasible(robot, stack.levels[:k])


def achieved(robot: wbcf.Robot, level: list[Entry], qdd: Array) -> Array:
    """What a level's tasks achieve, J q̈ + J̇ q̇ (empty for a level of constraints)."""
    rows = [
        t.J @ qdd + t.drift
        for e in level
        if isinstance(e, wbcf.tasks.Task)
        for t in [e.compute(robot)]
    ]
    return np.concatenate(rows) if rows else np.zeros(0)


@dataclass
class PriorityCheck:
    """One stack's strict-priority check: full stack against every truncation."""

    ok: bool  # the full stack's status
    worst: float  # largest relative change of a higher level by the levels below it
    tau_max: float  # largest |τ| of the full stack's command [N·m]
    finite: bool
    message: str

    @property
    def failed(self) -> bool:
        """A wrong result claimed right: status ok with a non-finite command or a broken
        priority (relative change above 1e-6)."""
        return self.ok and (not self.finite or self.worst > 1e-6)


def check_priority(
    make_solver: Callable[[], wbcf.NullspaceSolver | wbcf.HQPSolver],
    robot: wbcf.Robot,
    stack: RandomStack,
    dt: float = 0.002,
) -> PriorityCheck:
    """Solve the stack and each of its truncations; compare what the kept levels achieve.

    Only truncations whose own status is ok are compared (the reference must be right)."""
    robot.update(stack.q, stack.v)
    full = make_solver().solve(wbcf.Stack(*stack.levels), robot, dt)
    worst = 0.0
    for depth in range(1, len(stack.levels)):
        cut = make_solver().solve(wbcf.Stack(*stack.levels[:depth]), robot, dt)
        if not cut.status.ok:
            continue
        for level in stack.levels[:depth]:
            a_cut = achieved(robot, level, cut.qdd)
            if a_cut.size:
                a_full = achieved(robot, level, full.qdd)
                worst = max(worst, relative_error(a_full, a_cut))
    return PriorityCheck(
        ok=full.status.ok,
        worst=worst,
        tau_max=float(np.abs(full.tau).max()),
        finite=bool(np.isfinite(full.tau).all() and np.isfinite(full.qdd).all()),
        message=full.status.message,
    )


def degenerate_tasks(rng: np.random.Generator, n: int) -> list[TaskTerms]:
    """Six tasks' terms in a random order, degenerate together: rows A (3 × n), A with a
    structurally zero row, A with a duplicated row (weighted), two rows dependent on A's
    (1e-13 apart), a near-singular pair (A's first row and one 1e-5 from it), more rows than
    joints, and A itself. A near-singular level's SVD direction leans into what the levels
    above took by ~ε/σ (tests/test_nullspace_kernel.py, tests/test_hqp_priority.py)."""
    A = rng.normal(size=(3, n))
    near = np.vstack([A[0], A[0] + 1e-5 * rng.normal(size=n)])
    tasks = [
        task_terms("zero_row", np.vstack([A[:2], np.zeros((1, n))]), rng.normal(size=3)),
        task_terms(
            "dup", np.vstack([A, A[:1]]), rng.normal(size=4), weight=rng.uniform(0.1, 10, 4)
        ),
        task_terms("dependent", A[:2] + 1e-13 * rng.normal(size=(2, n)), rng.normal(size=2)),
        task_terms("near_singular", near, rng.normal(size=2)),
        task_terms("tall", rng.normal(size=(n + 3, n)), rng.normal(size=n + 3)),
        task_terms("after_full", A, rng.normal(size=3)),
    ]
    return [tasks[i] for i in rng.permutation(len(tasks))]


__all__ = [
    "DEGENERATE_FRAMES",
    "PriorityCheck",
    "RandomStack",
    "achieved",
    "check_priority",
    "degenerate_tasks",
    "dropped_solvable",
    "feasible",
    "joint_stack",
    "random_stack",
]
