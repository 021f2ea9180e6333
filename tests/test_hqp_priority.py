"""The stacked QP keeps what every level achieved, on degenerate stacks too.

The null-space solver checks its priorities and drops a level that breaks one; the stacked QP
does not check: it keeps them by construction, each level solved over q̈ = q̈* + Z u with Z a
basis of what the levels above leave free. That basis comes out of SVDs, whose flat
directions are accurate to ~ε ‖A‖ / σ_r: on stacks that mix duplicated and dependent rows
(1e-13 apart) with a near-singular level (1e-5), the ones where the null-space basis leaned
into the taken directions (tests/test_nullspace_kernel.py), a lower level could change what a
higher one achieved while the status says ok. Measured: it does not, beyond ~1e-11.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from wbcf.solvers import hqp
from wbcf.stack import LevelTerms
from wbcf.tasks.task import TaskTerms

#: A level's J q̈ after the levels below, against its own solution's, relative to
#: max(1, ‖J q̈‖): the null-space solver's PRIORITY_TOLERANCE is 1e-6; measured ≤ 1.1e-11.
KEPT = 1e-9


class _Recording(hqp.HQPSolver):
    """The stacked QP, keeping each level's solution (``_solve`` of a level k ≥ 0)."""

    def __init__(self) -> None:
        super().__init__()
        self.solutions: dict[int, np.ndarray] = {}

    def _solve(self, key, H, g, Z, qdd, ineq, flat=None):  # type: ignore[no-untyped-def]
        x, note = super()._solve(key, H, g, Z, qdd, ineq, flat)
        if key >= 0 and x is not None:
            self.solutions[key] = x
        return x, note


class _Levels:
    """A stack whose evaluation returns these levels' terms (one task a level)."""

    def __init__(self, tasks: list[TaskTerms]) -> None:
        self.levels = [LevelTerms((t,), ()) for t in tasks]

    def evaluate(self, robot: wbcf.Robot, dt: float, form: object) -> list[LevelTerms]:
        return self.levels  # type: ignore[return-value]


def _terms(name: str, J: np.ndarray, r: np.ndarray, weight: np.ndarray | None = None) -> TaskTerms:
    m = J.shape[0]
    zeros = np.zeros(m)
    return TaskTerms(
        name=name,
        J=J,
        drift=zeros,
        acc_ref=r,
        error=zeros,
        velocity=zeros,
        weight=np.ones(m) if weight is None else weight,
    )


@pytest.mark.parametrize("name", ["tx90", "iiwa14"])
def test_degenerate_stacks_keep_every_level(name: str) -> None:
    robot = wbcf.Robot(name)
    rng = np.random.default_rng(4)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    worst = 0.0
    for _ in range(60):
        A = rng.normal(size=(3, n))
        near = np.vstack([A[0], A[0] + 1e-5 * rng.normal(size=n)])
        tasks = [
            _terms("zero_row", np.vstack([A[:2], np.zeros((1, n))]), rng.normal(size=3)),
            _terms("dup", np.vstack([A, A[:1]]), rng.normal(size=4), rng.uniform(0.1, 10, 4)),
            _terms("dependent", A[:2] + 1e-13 * rng.normal(size=(2, n)), rng.normal(size=2)),
            _terms("near_singular", near, rng.normal(size=2)),
            _terms("tall", rng.normal(size=(n + 3, n)), rng.normal(size=n + 3)),
            _terms("after_full", A, rng.normal(size=3)),
        ]
        tasks = [tasks[i] for i in rng.permutation(len(tasks))]
        solver = _Recording()
        command = solver.solve(_Levels(tasks), robot, 0.002)  # type: ignore[arg-type]
        assert command.status.ok, command.status.message
        assert solver.solutions, "no level was solved"
        for k, own in solver.solutions.items():
            J = tasks[k].J
            achieved = J.dot(own)
            change = float(np.linalg.norm(J.dot(command.qdd) - achieved))
            worst = max(worst, change / max(1.0, float(np.linalg.norm(achieved))))
    assert worst <= KEPT, worst
