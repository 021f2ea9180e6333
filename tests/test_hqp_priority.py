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
from tests.helpers import TermsStack
from tests.random_stacks import degenerate_tasks
from wbcf.solvers import hqp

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


@pytest.mark.parametrize("name", ["tx90", "iiwa14"])
def test_degenerate_stacks_keep_every_level(name: str) -> None:
    robot = wbcf.Robot(name)
    rng = np.random.default_rng(4)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    worst = 0.0
    for _ in range(60):
        tasks = degenerate_tasks(rng, n)
        solver = _Recording()
        command = solver.solve(TermsStack(*[(t,) for t in tasks]), robot, 0.002)  # type: ignore[arg-type]
        assert command.status.ok, command.status.message
        assert solver.solutions, "no level was solved"
        for k, own in solver.solutions.items():
            J = tasks[k].J
            achieved = J.dot(own)
            change = float(np.linalg.norm(J.dot(command.qdd) - achieved))
            worst = max(worst, change / max(1.0, float(np.linalg.norm(achieved))))
    assert worst <= KEPT, worst
