"""A task's terms as the compiled solvers read them: other dtypes work, wrong shapes are named.

The kernels (wbcf/_hierarchy.pyx, wbcf/_stacked.pyx) read a level's terms as float64 arrays
of the task's shape. A user's task may hand float32 or integer arrays (the numpy forms take
them): the same command comes out. A task whose terms do not have its shape (J not m × n,
ẍ*, J̇q̇ or the weights not m rows) is a bug of that task: the kernels read each term within
its own shape, and the solvers raise a ConfigurationError that names the task, the term and
the shape expected (before, the null-space kernel read past the arrays and said ok; the
numpy forms raised numpy's "shapes not aligned").
"""

from __future__ import annotations

import numpy as np
import pytest

import wbcf
from tests.helpers import TermsStack, task_terms
from wbcf import linalg
from wbcf.constraints.constraint import Inequalities
from wbcf.errors import ConfigurationError
from wbcf.solvers import hqp, nullspace
from wbcf.stack import LevelTerms
from wbcf.tasks.task import TaskTerms

SOLVERS = {"hqp": hqp.HQPSolver, "nullspace": nullspace.NullspaceSolver}


@pytest.fixture
def robot() -> wbcf.Robot:
    robot = wbcf.Robot("tx90")
    rng = np.random.default_rng(2)
    robot.update(rng.uniform(-1.0, 1.0, robot.nv), rng.uniform(-0.5, 0.5, robot.nv))
    return robot


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("dtype", [np.float32, np.int64, np.int32])
def test_other_dtypes_give_the_float64_command(robot: wbcf.Robot, solver: str, dtype: type) -> None:
    """Integer-valued terms (exact in every dtype): the same command as their float64 form,
    to rounding; the status ok."""
    rng = np.random.default_rng(3)
    n = robot.nv
    levels = []
    for k, m in enumerate((3, 2, n)):
        J = rng.integers(-3, 4, size=(m, n))
        r = rng.integers(-5, 6, size=m)
        levels.append((J, r, rng.integers(1, 4, size=m), f"level{k}"))

    def command(as_type: type) -> wbcf.solvers.Command:
        stack = TermsStack(
            *(
                (task_terms(name, J.astype(as_type), r.astype(as_type), weight=w.astype(as_type)),)
                for J, r, w, name in levels
            )
        )
        return SOLVERS[solver]().solve(stack, robot, 0.002)  # type: ignore[arg-type]

    reference, other = command(np.float64), command(dtype)
    assert other.status.ok == reference.status.ok, other.status.message
    scale = max(1.0, float(np.abs(reference.tau).max()))
    assert np.allclose(other.tau, reference.tau, rtol=0.0, atol=1e-9 * scale)
    assert np.allclose(other.qdd, reference.qdd, rtol=0.0, atol=1e-9 * scale)


@pytest.mark.parametrize("built", [True, False], ids=["kernels", "numpy forms"])
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(
    ("term", "message"),
    [
        ("J_columns", r"task 'bad' gave J of shape \(3, 4\); the robot has 6 joints"),
        ("J_vector", r"task 'bad' gave J of shape \(6,\)"),
        ("acc_ref", r"task 'bad' gave acc_ref of shape \(2,\); its J has 3 rows: \(3,\)"),
        ("drift", r"task 'bad' gave drift of shape \(4,\); its J has 3 rows"),
        ("weight", r"task 'bad' gave weight of shape \(1,\); its J has 3 rows"),
        ("force_ref", r"task 'bad' gave force_ref of shape \(2,\); its J has 3 rows"),
    ],
)
def test_terms_of_the_wrong_shape_are_named(
    robot: wbcf.Robot,
    solver: str,
    term: str,
    message: str,
    built: bool,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    if not built:  # as in a source tree that was not built
        monkeypatch.setattr(linalg, "compiled", lambda name: None)
    n = robot.nv
    J, r = np.ones((3, n)), np.ones(3)
    extra: dict[str, np.ndarray] = {}
    if term == "J_columns":
        J = np.ones((3, n - 2))
    elif term == "J_vector":
        J = np.ones(n)
    elif term == "acc_ref":
        r = np.ones(2)
    elif term == "drift":
        extra["drift"] = np.zeros(4)
    elif term == "weight":
        extra["weight"] = np.ones(1)
    else:
        extra["force_selection"], extra["force_ref"] = np.eye(3), np.ones(2)
    good = task_terms("good", np.eye(2, n), np.ones(2))
    bad = TaskTerms(
        name="bad",
        J=J,
        drift=extra.get("drift", np.zeros(3)),
        acc_ref=r,
        error=np.zeros(3),
        velocity=np.zeros(3),
        weight=extra.get("weight", np.ones(3)),
        force_selection=extra.get("force_selection"),
        force_ref=extra.get("force_ref"),
    )
    if not built and term == "weight":
        # the numpy forms broadcast one weight over the rows, NumPy's rule: the command of
        # that weight on every row (the kernels, which read a weight per row, name it)
        command = SOLVERS[solver]().solve(TermsStack((good,), (bad,)), robot, 0.002)  # type: ignore[arg-type]
        every = TaskTerms(**{**bad.__dict__, "weight": np.ones(3)})
        same = SOLVERS[solver]().solve(TermsStack((good,), (every,)), robot, 0.002)  # type: ignore[arg-type]
        assert np.array_equal(command.tau, same.tau)
        return
    with pytest.raises(ConfigurationError, match=message):
        SOLVERS[solver]().solve(TermsStack((good,), (bad,)), robot, 0.002)  # type: ignore[arg-type]


@pytest.mark.parametrize("dtype", [np.float32, np.int64])
@pytest.mark.parametrize("kind", ["rows", "acceleration", "torque"])
def test_a_constraints_bounds_of_other_dtypes_give_the_float64_command(
    robot: wbcf.Robot, dtype: type, kind: str
) -> None:
    """A user's constraint may hand the stacked QP its rows and bounds as float32 or integer
    arrays (the kernel's stacking then leaves them to the numpy form): the command of their
    float64 form, to rounding."""
    n = robot.nv
    task = task_terms("reach", np.eye(3, n), np.array([40.0, -30.0, 20.0]))
    posture = task_terms("posture", np.eye(n), np.zeros(n))

    def command(as_type: type) -> wbcf.solvers.Command:
        if kind == "rows":  # binding: the reach asks 40 along the row's direction
            bounds = {"C": np.eye(1, n), "lower": -np.ones(1) * 5, "upper": np.ones(1) * 5}
        elif kind == "acceleration":
            bounds = {"acc_lower": -np.full(n, 10.0), "acc_upper": np.full(n, 10.0)}
        else:
            bounds = {"tau_lower": -np.full(n, 500.0), "tau_upper": np.full(n, 500.0)}
        c = Inequalities("c", **{k: v.astype(as_type) for k, v in bounds.items()})
        stack = TermsStack(LevelTerms((task,), (c,)), (posture,))
        return hqp.HQPSolver().solve(stack, robot, 0.002)  # type: ignore[arg-type]

    reference, other = command(np.float64), command(dtype)
    assert other.status.ok and reference.status.ok, other.status.message
    scale = max(1.0, float(np.abs(reference.tau).max()))
    assert np.allclose(other.tau, reference.tau, rtol=0.0, atol=1e-7 * scale)
