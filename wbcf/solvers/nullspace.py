"""Dynamically consistent null-space projection: the whole-body control framework (§8.2)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from wbcf import checks, linalg
from wbcf.constraints.constraint import Lock, Locks, Release
from wbcf.linalg import RowSpace, damped_inverse, whitened_rows
from wbcf.robot import Robot
from wbcf.solvers.command import (
    PRIORITY_TOLERANCE,
    Array,
    Command,
    SolveStatus,
    check_terms,
    damped_hold,
    hold_acceleration,
    level_statuses,
    nonfinite_entries,
    stack_rows,
    task_errors,
    torque_bounds,
    unit_rows,
    unmet_constraints,
)
from wbcf.stack import LevelTerms, Stack
from wbcf.tasks.task import TaskTerms

#: Rows of a lock the solver keeps: a mask, or None for every row (see ``_needed``).
Keep = npt.NDArray[np.bool_] | None
#: A lock of a stack's evaluation: (level, 1 = highest; constraint; lock) indices.
LockKey = tuple[int, int, int]
#: Most passes of the command over the released lock rows it needs (see ``solve``).
RELEASE_PASSES = 3

#: Range of the relative threshold of the rank-revealing inverse.
RCOND = checks.Range(0.0, 1.0, low_open=True, high_open=True)


#: Why a group was dropped whose step would make q̈ non-finite.
NONFINITE_RESULT = "its result is not finite"


def _nonfinite_terms(group: Sequence[TaskTerms]) -> str:
    """Why a group whose terms are not finite was dropped: the tasks that hold NaN or inf."""
    bad = [t.name for t in group if nonfinite_entries(LevelTerms((t,), ()))]
    return f"non-finite terms in {bad}"


def _changes(name: str, change: float) -> str:
    """Why a group was dropped whose step changes what group ``name``, above it, achieves."""
    return f"it would change what {name!r}, above it, achieves by {change:.2e}"


def _any(mask: npt.NDArray[np.bool_]) -> bool:
    """mask.any(): np.count_nonzero counts without a ufunc reduction (~2 µs less, measured)."""
    return bool(np.count_nonzero(mask))


class Projection(NamedTuple):
    """The result of the projection hierarchy over groups of task terms.

    Attributes:
        tau: joint torques [N·m]; qdd: the joint accelerations they produce [rad/s²].
        dropped: index of the first group left out (it and the ones below), or None.
        reason: why it was left out.
    """

    tau: Array
    qdd: Array
    dropped: int | None = None
    reason: str = ""


class NullspaceSolver:
    """Prioritized torque control by dynamically consistent null-space projection (8.4-8.9).

    For levels i = 1..n with :math:`N_{p(1)} = I`:

    .. math::

        J_{p(i)} = J_i N_{p(i)}, \\quad
        \\Lambda_{p(i)} = (J_{p(i)} M^{-1} J_{p(i)}^T)^{-1}, \\quad
        \\bar J_{p(i)} = M^{-1} J_{p(i)}^T \\Lambda_{p(i)}

        F_{p(i)} = \\Omega_f f^*_i + \\Lambda_{p(i)} \\{\\Omega_m \\ddot x^*_i - \\dot J_i \\dot q
                   + J_i M^{-1}(h - \\textstyle\\sum_{j<i} J_{p(j)}^T F_{p(j)})\\}

        N_{p(i+1)} = N_{p(i)} - \\bar J_{p(i)} J_{p(i)}, \\qquad
        \\tau = \\textstyle\\sum_i J_{p(i)}^T F_{p(i)}

    Metric (**inertia-weighted**). Each level changes the joint acceleration by the Δ that
    minimizes its task-space residual :math:`\\lVert J_{p(i)} \\Delta - e_i \\rVert^2_{W D^{-1}}`
    (e_i: the level's acceleration error left by the levels above; W: the rows' weights;
    D = diag(J_i M⁻¹ J_iᵀ): each row also weighted by its effective mass, which makes the
    metric independent of the rows' units), and among those the smallest change in the
    inertia norm :math:`\\lVert \\Delta \\rVert_M^2 = \\Delta^T M \\Delta`. Without any task the
    robot accelerates freely (τ = 0, Gauss's principle), so a stack whose levels leave
    directions free should end with a posture level.

    Where :math:`J_{p(i)}` loses rank (a higher level took directions away, or a singularity),
    singular values of the row-scaled, whitened :math:`J_{p(i)}` below ``rcond`` · √max w
    count as zero (rank-revealing); those below ``singular_threshold`` · √max w are inverted
    with adaptive damping, σ / (σ² + μ²(σ)), μ rising to ``damping`` · √max w at σ = 0
    (:func:`~wbcf.linalg.singular_damping`), so a target out of reach does not ask for
    unbounded accelerations, while well-conditioned levels are inverted exactly. The projector
    :math:`N_{p(i+1)}` takes away every direction of nonzero σ, damped or not, so lower levels
    never act in the directions of higher ones. A row whose M⁻¹-weighted norm is negligible
    (:data:`~wbcf.linalg.NEGLIGIBLE_ROW` of the largest) is zero up to rounding — a
    structurally zero row, like the radial row of a point moving on a sphere — and drops out
    of its level instead of being scaled up into a unit row of noise.

    Status: each level's step is checked against what the levels above achieve (J q̈ + J̇ q̇,
    to ``PRIORITY_TOLERANCE`` relative); a level that would change it, or whose terms are not
    finite, is dropped with every level below it (``status.fallback``), and what the levels
    kept leave free holds against gravity with damping, q̈ = −k q̇.

    Constraints: the solver reads their :class:`~wbcf.constraints.Locks`; their active rows
    form a level just above the tasks of their own level. Unilateral rows are released when
    the stack without locks would move the joint away from the limit (joint limits,
    singularity guards) or, for distance dampers and speed rows, would meet the row's
    reference anyway (:attr:`~wbcf.constraints.Lock.release`). The release is checked again
    on the command found (with the locks kept, saturated if it must be): a released row that
    command would need is taken back and the command found again (at most
    ``RELEASE_PASSES`` times; measured, a lock on joint 4 at a wrist singularity drove joint
    6, whose speed row had been released for the lock-free command, to 1.8× its speed
    limit). Torque
    bounds cannot be imposed by a projection: a command outside them is scaled toward the
    top-level locks alone (what they leave free held with damping), which keeps the locks and
    as much of the tasks as fits (:meth:`_saturate`). Where the locks themselves need more
    torque than the bounds allow, τ is clipped and the status says that they cannot be held;
    ``status.saturated`` says when either happened.

    Args:
        rcond: relative singular-value threshold of the rank-revealing inverse.
        damping: largest damping μ of the inverse, reached at σ = 0.
        singular_threshold: singular value below which the inverse is damped.
    """

    name = "nullspace"

    def __init__(
        self, rcond: float = 1e-10, damping: float = 1e-3, singular_threshold: float = 1e-3
    ) -> None:
        self.rcond = checks.number("NullspaceSolver rcond", rcond, RCOND)
        self.damping = checks.number("NullspaceSolver damping", damping, checks.NON_NEGATIVE)
        self.singular_threshold = checks.number(
            "NullspaceSolver singular_threshold", singular_threshold, checks.NON_NEGATIVE
        )

    def hierarchy(self, robot: Robot, groups: Sequence[Sequence[TaskTerms]]) -> tuple[Array, Array]:
        """τ and q̈ of the projection hierarchy over ordered groups of task terms.

        Computed in inertia-whitened coordinates y = Lᵀ q̈ (M = L Lᵀ), where the dynamically
        consistent quantities become orthogonal ones: with J̃ = J L⁻ᵀ and P the orthogonal
        projector onto what the levels above left free,
        :math:`J_{p(i)} M^{-1} J_{p(i)}^T = \\tilde J_i P \\tilde J_i^T`,
        :math:`M^{-1} J_{p(i)}^T = L^{-T} P \\tilde J_i^T` and
        :math:`N_{p(i)} = L^{-T} P L^T`. The SVD of :math:`\\tilde J_i P` gives Λ_p(i) and the
        new directions of P at machine precision, so lower levels stay out of higher ones even
        near singularities. The command is :math:`\\tau = \\sum_i J_{p(i)}^T F_{p(i)} =
        M \\ddot q + h`.

        A group that cannot be applied (see :meth:`project`) is dropped with the ones below it,
        and what they leave free holds against gravity with damping.
        """
        result = self.project(robot, groups)
        return result.tau, result.qdd

    def project(self, robot: Robot, groups: Sequence[Sequence[TaskTerms]]) -> Projection:
        """:meth:`hierarchy`, with an account of the groups it had to drop.

        A group is dropped, with every group below it, when its terms are not finite, or when
        applying it would change what a group above achieves (J q̈ + J̇ q̇) by more than
        ``PRIORITY_TOLERANCE`` · max(1, ‖J q̈ + J̇ q̇‖) — the check that strict priority held, at
        the cost of one product per group above. The directions the kept groups leave free
        then take the safe fallback, q̈ = −k q̇ (gravity compensated, joints damped).
        """
        kernel = linalg.kernel()
        if kernel is None:  # a source tree that was not built
            try:
                return self._project_numpy(robot, groups)
            except ValueError:  # numpy's "not aligned": which term of which task
                check_terms([t for group in groups for t in group], robot.nv)
                raise
        try:
            tau, qdd, dropped, why, above, change = kernel.hierarchy(
                robot.whitening,
                robot.h,
                robot.M,
                groups if isinstance(groups, list) else list(groups),
                hold_acceleration(robot),
                self.rcond,
                self.singular_threshold,
                self.damping,
                linalg.NEGLIGIBLE_ROW * linalg.NEGLIGIBLE_ROW,  # read now: tests change it
                PRIORITY_TOLERANCE,
            )
        except (TypeError, ValueError):  # terms of the wrong shape, or not float64
            check_terms([t for group in groups for t in group], robot.nv)
            return self._project_numpy(robot, groups)  # (it takes any real dtype)
        if why == kernel.Why.KEPT:
            return Projection(tau, qdd)
        if why == kernel.Why.SVD_FAILED:  # dgesdd did not converge: numpy's SVD as a fallback
            return self._project_numpy(robot, groups)
        if why == kernel.Why.NONFINITE_TERMS:
            return Projection(tau, qdd, dropped, _nonfinite_terms(groups[dropped]))
        if why == kernel.Why.NONFINITE_RESULT:
            return Projection(tau, qdd, dropped, NONFINITE_RESULT)
        return Projection(tau, qdd, dropped, _changes(groups[above][0].name, change))

    def _project_numpy(self, robot: Robot, groups: Sequence[Sequence[TaskTerms]]) -> Projection:
        """:meth:`project` in numpy: the specification the compiled kernel follows, and its
        fallback where LAPACK's dgesdd does not converge.

        A group is dropped, with every group below it, when its terms are not finite, or when
        applying it would change what a group above achieves (J q̈ + J̇ q̇) by more than
        ``PRIORITY_TOLERANCE`` · max(1, ‖J q̈ + J̇ q̇‖) — the check that strict priority held, at
        the cost of one product per group above. The directions the kept groups leave free
        then take the safe fallback, q̈ = −k q̇ (gravity compensated, joints damped).
        """
        # (x.dot(y) below: the BLAS call of x @ y, bit for bit, without the ufunc machinery
        # around it, ~1 µs less per product on these small arrays)
        Lit = robot.whitening  # L⁻ᵀ: q̈ = L⁻ᵀ y
        qdd = -Lit.dot(Lit.T.dot(robot.h))  # free acceleration: τ = 0, M⁻¹ = L⁻ᵀ L⁻¹
        taken = RowSpace(robot.nv)  # directions (in y) taken by the levels above
        reference = float((Lit * Lit).sum(axis=1).max())  # D of a unit joint row: diag M⁻¹
        achieved: list[tuple[str, Array, Array]] = []  # (name, J, J q̈) of the groups applied
        dropped: int | None = None
        reason = ""
        for i, group in enumerate(groups):
            J, r, w = stack_rows(group)
            force = None
            for t in group:
                if t.force_selection is not None:
                    force = self._force(group)
                    break
            if not math.isfinite(float(J.sum()) + float(r.sum())) or (
                force is not None and not math.isfinite(float(force.sum()))
            ):
                dropped, reason = i, _nonfinite_terms(group)
                break
            if taken.full:  # the levels above left no freedom (the rest is checked still)
                continue
            basis = taken.basis  # restored if the group is dropped
            step = self._step(Lit, taken, reference, J, r, w, qdd, force)
            if step is not None:
                stepped = qdd + step
                broken = self._broken(achieved, stepped)
                if broken is not None:
                    taken.basis = basis
                    dropped, reason = i, broken
                    break
                qdd = stepped
            achieved.append((group[0].name, J, J.dot(qdd)))
        if dropped is not None and not taken.full:
            # what the kept groups leave free: hold against gravity, damped
            eye, _, ones = unit_rows(robot.nv)
            hold = hold_acceleration(robot)
            step = self._step(Lit, taken, reference, eye, hold, ones, qdd, None)
            if step is not None:
                stepped = qdd + step
                if self._broken(achieved, stepped) is None:
                    qdd = stepped
        return Projection(robot.M.dot(qdd) + robot.h, qdd, dropped, reason)

    def _step(
        self,
        Lit: Array,
        taken: RowSpace,
        reference: float,
        J: Array,
        r: Array,
        w: Array,
        qdd: Array,
        force: Array | None,
    ) -> Array | None:
        """Δq̈ of one group, J q̈ → r in its metric within what ``taken`` leaves free (whose
        basis the group's new directions join); None when it adds no direction."""
        # c J L⁻ᵀ, c = √(w / D), D = diag(J M⁻¹ Jᵀ): the metric of the level's residual
        Jt, c, _ = whitened_rows(J, w, Lit, reference)
        scale = math.sqrt(float(w.max()))
        e = c * (r - J.dot(qdd))  # F_p = Λ_p (ẍ* − J̇q̇ + J M⁻¹(h − Σ τ_j)), scaled rows
        Jp = taken.project(Jt) if force is not None else None  # J̃ P, for the force term
        U, S, Vt = taken.take(Jt, self.rcond * scale)  # SVD of J̃ P
        if not S.shape[0]:
            return None
        gains = damped_inverse(S, self.singular_threshold * scale, self.damping * scale)
        dy = Vt.T.dot(gains * U.T.dot(e))
        if force is not None and Jp is not None:  # Ω_f f*: Δq̈ = M⁻¹ J_pᵀ Ω_f f*
            # Jp.T @ (force / c) on the rows that carry a direction (c > 0)
            dy = dy + Jp.T.dot(np.divide(force, c, out=np.zeros(force.shape[0]), where=c > 0))
        return Lit.dot(dy)  # type: ignore[no-any-return]

    @staticmethod
    def _broken(achieved: Sequence[tuple[str, Array, Array]], qdd: Array) -> str | None:
        """Why q̈ breaks the priority of the groups applied so far, or None if it keeps it."""
        if not math.isfinite(float(qdd.sum())):
            return NONFINITE_RESULT
        for name, J, a in achieved:
            d = J.dot(qdd) - a
            change = math.sqrt(float(d.dot(d)))
            if not change <= PRIORITY_TOLERANCE * max(1.0, math.sqrt(float(a.dot(a)))):
                return _changes(name, change)
        return None

    @staticmethod
    def _force(group: Sequence[TaskTerms]) -> Array:
        """Force term Ω_f f* of a level's rows (8.9), 0 on the rows without one.

        The motion right-hand side of a force-controlled row is the task's own ẍ* − J̇q̇
        (``stack_rows``): a reference of 0 gives the Ω_m ẍ* of (8.9); ContactForceTask puts a
        damping there (see its docstring).
        """
        force = [
            np.zeros(t.dim)
            if t.force_selection is None or t.force_ref is None
            else t.force_selection.dot(t.force_ref)
            for t in group
        ]
        return force[0] if len(force) == 1 else np.concatenate(force)

    @staticmethod
    def _needed(lock: TaskTerms, qdd: Array, release: Release) -> npt.NDArray[np.bool_] | None:
        """Which rows of a lock the command q̈ needs (None: every row, a bilateral lock).
        "motion": the unilateral rows q̈ pushes toward their limit (or that move toward it);
        "reference": those whose reference q̈ falls short of (see
        :class:`~wbcf.constraints.Lock`)."""
        if lock.unilateral is None:
            return None
        free = lock.J.dot(qdd) + lock.drift
        if release == "reference":
            return lock.unilateral * (free - lock.acc_ref) > 0  # type: ignore[no-any-return]
        return (lock.unilateral * free > 0) | (lock.unilateral * lock.velocity > 0)  # type: ignore[no-any-return]

    @staticmethod
    def _rows(lock: TaskTerms, keep: npt.NDArray[np.bool_] | None) -> TaskTerms | None:
        """The lock with the rows ``keep`` (None: all of them), or None when none is kept."""
        if keep is None:
            return lock
        kept = np.count_nonzero(keep)  # keep.all() / keep.any() in one count (see _any)
        if kept == keep.shape[0]:
            return lock
        if not kept:
            return None
        assert lock.unilateral is not None
        return TaskTerms(
            name=lock.name,
            J=lock.J[keep],
            drift=lock.drift[keep],
            acc_ref=lock.acc_ref[keep],
            error=lock.error[keep],
            velocity=lock.velocity[keep],
            weight=lock.weight[keep],
            unilateral=lock.unilateral[keep],
        )

    def _released(self, lock: TaskTerms, qdd_free: Array, release: Release) -> TaskTerms | None:
        """Keep the unilateral rows the lock-free command would need (:meth:`_needed`)."""
        return self._rows(lock, self._needed(lock, qdd_free, release))

    def _groups(
        self, levels: Sequence[LevelTerms[Locks]], keeps: dict[LockKey, Keep]
    ) -> tuple[list[Sequence[TaskTerms]], list[int], list[str], int]:
        """The groups of the projection: each level's kept lock rows (``keeps``, by (level,
        constraint, lock) index), then its tasks; with the stack level of each group (1 = highest),
        the names of the active locks and how many lock groups come before the first task."""
        groups: list[Sequence[TaskTerms]] = []
        owners: list[int] = []
        active: list[str] = []
        top = 0
        for index, lt in enumerate(levels, 1):
            level_locks = []
            for j, c in enumerate(lt.constraints):
                for k, lock in enumerate(c.locks):
                    kept = self._rows(lock.terms, keeps[index, j, k])
                    if kept is not None:
                        level_locks.append(kept)
                        active.append(f"{kept.name}[{kept.dim}]")
            if level_locks:
                groups.append(level_locks)
                owners.append(index)
                top += len(groups) == top + 1
            if lt.tasks:
                groups.append(lt.tasks)
                owners.append(index)
        return groups, owners, active, top

    def _saturate(
        self,
        robot: Robot,
        lock_groups: Sequence[Sequence[TaskTerms]],
        tau: Array,
        bounds: tuple[Array, Array],
    ) -> tuple[Array, bool]:
        """τ within its bounds, keeping the lock groups above every task where the torques
        allow it; and whether they do.

        τ₀: those locks alone, what they leave free held by the damped hold q̈ = −k q̇
        (:func:`~wbcf.solvers.command.damped_hold`). τ and τ₀ both give the locked rows their
        reference, and so does every τ₀ + s (τ − τ₀) (q̈ is affine in τ): the largest
        s ∈ [0, 1] within the bounds keeps the locks and as much of the tasks as fits. A τ₀
        outside the bounds means that the torques cannot hold the locks (False): scaling toward
        it would give up the tasks for locks it does not keep, so τ is clipped instead (as
        before this scaling, measured on tests/test_avoidance.py's position-only reach past a
        box edge: scaling toward a clipped τ₀ went to 9.1 mm of the 20 mm safety distance,
        clipping keeps 22.0 mm).
        """
        lower, upper = bounds
        if lock_groups:
            eye, zeros, ones = unit_rows(robot.nv)
            hold = TaskTerms(
                name="hold",
                J=eye,
                drift=zeros,
                acc_ref=hold_acceleration(robot),
                error=zeros,
                velocity=robot.v,
                weight=ones,
            )
            tau0 = self.project(robot, [*lock_groups, [hold]]).tau
        else:
            tau0 = damped_hold(robot)[0]
        held = np.count_nonzero((tau0 >= lower) & (tau0 <= upper)) == tau0.shape[0]
        if not held:  # no command within the bounds keeps the locks: keep what fits of all
            return np.minimum(np.maximum(tau, lower), upper), False
        tau0 = np.minimum(np.maximum(tau0, lower), upper)
        step = tau - tau0
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(
                step > 0, (upper - tau0) / step, np.where(step < 0, (lower - tau0) / step, 1.0)
            )
        s = min(max(float(room.min()), 0.0), 1.0)
        return np.minimum(np.maximum(tau0 + s * step, lower), upper), held

    def solve(self, stack: Stack, robot: Robot, dt: float) -> Command:
        """The command for the robot's current state (after ``robot.update``).

        Args:
            stack: the hierarchy.
            robot: the robot, updated for this tick.
            dt: control period [s] (read by constraints).
        """
        levels = stack.evaluate(robot, dt, Locks)
        locks: dict[LockKey, Lock] = {
            (index, j, k): lock
            for index, lt in enumerate(levels, 1)
            for j, c in enumerate(lt.constraints)
            for k, lock in enumerate(c.locks)
        }
        keeps: dict[LockKey, Keep] = {}
        free: Projection | None = None  # the projection of the tasks alone
        if locks:
            free = self.project(robot, [lt.tasks for lt in levels if lt.tasks])
            keeps = {
                key: self._needed(lock.terms, free.qdd, lock.release) for key, lock in locks.items()
            }
        groups, owners, active, top = self._groups(levels, keeps)
        bounds = torque_bounds(levels, robot.nv)
        for attempt in range(RELEASE_PASSES + 1):
            # no lock row kept: the groups are the tasks' alone, projected already
            found = free if free is not None and not active else self.project(robot, groups)
            tau, qdd, dropped, reason = found
            saturated, held = False, True
            if bounds is not None and _any((tau < bounds[0]) | (tau > bounds[1])):
                saturated = True
                tau, held = self._saturate(robot, groups[:top], tau, bounds)
                qdd = robot.M_inv.dot(tau - robot.h)
            if not locks or attempt == RELEASE_PASSES:
                break
            # rows released for the lock-free command that the command found needs
            more = False
            for key, lock in locks.items():
                need = self._needed(lock.terms, qdd, lock.release)
                keep = keeps[key]
                if need is not None and keep is not None and _any(need & ~keep):
                    keeps[key] = keep | need
                    more = True
            if not more:
                break
            groups, owners, active, top = self._groups(levels, keeps)
        fallback = None if dropped is None else owners[dropped]
        message = "torque saturated" if saturated else "ok"
        if not held:
            names = sorted({g.name for group in groups[:top] for g in group})
            message += f" beyond what the locks of {names} need: they cannot be held"
        if fallback is not None:
            message = (
                f"level {fallback} dropped ({reason}); the levels above kept, the rest holds "
                "against gravity with damping" + (f", {message}" if saturated else "")
            )
        unmet = unmet_constraints(levels)
        if unmet:
            message = f"{message}; {unmet}"
        status = SolveStatus(
            ok=not saturated and fallback is None and not unmet,
            levels=level_statuses(levels, fallback, reason),
            saturated=saturated,
            fallback=fallback,
            locks=tuple(active),
            message=message,
        )
        return Command(tau, qdd, status, task_errors(levels), tuple(levels))


__all__ = ["NullspaceSolver"]
