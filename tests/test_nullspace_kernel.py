"""The compiled projection (wbcf/_hierarchy.pyx) against its numpy specification.

``NullspaceSolver.project`` runs the kernel; ``_project_numpy`` is the numpy form it follows
(the fallback where dgesdd does not converge). Both must give the same τ, q̈, dropped group and
reason over random stacks, degenerate ones (structurally zero, duplicated and dependent rows, a
level left no freedom, forces on a dead row), non-finite terms, and a broken priority; and the
kernel's whitening must be the Cholesky factor's inverse that LAPACK gives.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbcf
from tests.helpers import task_terms
from tests.random_stacks import degenerate_tasks, joint_stack, random_stack
from wbcf import linalg
from wbcf.solvers.nullspace import NullspaceSolver, Projection
from wbcf.tasks.task import TaskTerms

#: τ and q̈ of the two forms agree to this, relative to max(1, |their largest entry|): the same
#: SVD (LAPACK's dgesdd) on the same numbers, the products summed in another order.
AGREE = 1e-9


def both(robot: wbcf.Robot, groups: list[list[TaskTerms]]) -> tuple[Projection, Projection]:
    solver = NullspaceSolver()
    return solver.project(robot, groups), solver._project_numpy(robot, groups)


def assert_same(kernel: Projection, numpy_form: Projection, agree: float = AGREE) -> None:
    for name in ("tau", "qdd"):
        a, b = getattr(kernel, name), getattr(numpy_form, name)
        scale = max(1.0, float(np.abs(b).max()))
        assert np.allclose(a, b, rtol=0.0, atol=agree * scale), (name, a, b)
    assert kernel.dropped == numpy_form.dropped
    # the reason names the same level; its printed change is rounding-level either way
    assert kernel.reason.split(" by ")[0] == numpy_form.reason.split(" by ")[0]


def test_the_kernel_is_built() -> None:
    """The installed package has the compiled kernel (pip install builds it): without it the
    solver runs the numpy form, ~3× slower, and the tests below would compare it to itself."""
    assert linalg.kernel() is not None


@pytest.fixture(params=["tx90", "iiwa14"])
def robot(request: pytest.FixtureRequest) -> wbcf.Robot:
    return wbcf.Robot(request.param)


def test_random_stacks_give_the_numpy_forms_command(robot: wbcf.Robot) -> None:
    """Random stacks, random states, with and without joint-limit locks and torque bounds:
    the whole solve (locks, release passes, saturation) as the numpy form gives it."""
    rng = np.random.default_rng(3)
    for trial in range(120):
        stack = random_stack(robot, rng) if trial % 4 else joint_stack(robot, rng)
        robot.update(stack.q, stack.v)
        fast = NullspaceSolver().solve(wbcf.Stack(*stack.levels), robot, 0.002)
        reference = NullspaceSolver()
        reference.project = reference._project_numpy  # type: ignore[method-assign]
        slow = reference.solve(wbcf.Stack(*stack.levels), robot, 0.002)
        assert_same(
            Projection(fast.tau, fast.qdd, fast.status.fallback, fast.status.message),
            Projection(slow.tau, slow.qdd, slow.status.fallback, slow.status.message),
        )
        assert fast.status.message.split(" by ")[0] == slow.status.message.split(" by ")[0]


def test_degenerate_groups(robot: wbcf.Robot) -> None:
    """Zero rows, duplicated rows, a dependent group, more rows than joints, a group after the
    joints are all taken, weights and a force term on a dead row."""
    rng = np.random.default_rng(4)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    for _ in range(60):
        A = rng.normal(size=(3, n))
        zero_row = np.vstack([A[:2], np.zeros((1, n))])  # structurally zero
        duplicated = np.vstack([A, A[:1]])
        dependent = A[:2] + 1e-13 * rng.normal(size=(2, n))  # inside what A took
        tall = rng.normal(size=(n + 3, n))  # more rows than joints: takes every direction
        f = rng.normal(size=3)
        groups = [
            [task_terms("zero_row", zero_row, rng.normal(size=3))],
            [task_terms("dup", duplicated, rng.normal(size=4), weight=rng.uniform(0.1, 10, 4))],
            [task_terms("dependent", dependent, rng.normal(size=2))],
            [
                task_terms(
                    "force",
                    zero_row,
                    rng.normal(size=3),
                    force_selection=np.diag([1.0, 0.0, 1.0]),
                    force_ref=f,
                )
            ],
            [task_terms("tall", tall, rng.normal(size=n + 3))],
            [task_terms("after_full", A, rng.normal(size=3))],
        ]
        order = rng.permutation(len(groups))
        assert_same(*both(robot, [groups[i] for i in order]))


#: Near-singular levels amplify the rounding of J L⁻ᵀ: its small singular vector moves by
#: ~ε σ_max / σ_min, so the two forms agree to less (measured: ≤ 3.6e-7 for σ down to 1e-7).
AGREE_NEAR_SINGULAR = 1e-5


def test_near_singular_levels_are_damped_alike(robot: wbcf.Robot) -> None:
    """A level with a singular value below ``singular_threshold`` (two rows 1e-7 to 1e-3
    apart) is inverted with the adaptive damping in both forms, above a regular level and a
    level with more rows than joints."""
    rng = np.random.default_rng(10)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    damped = 0
    for _ in range(60):
        A = rng.normal(size=(3, n))
        near = np.vstack([A[0], A[0] + 10 ** rng.uniform(-7, -3) * rng.normal(size=n)])
        groups = [
            [task_terms("near", near, rng.normal(size=2))],
            [task_terms("regular", A, rng.normal(size=3))],
            [task_terms("tall", rng.normal(size=(n + 3, n)), rng.normal(size=n + 3))],
        ]
        kernel, numpy_form = both(robot, groups)
        assert_same(kernel, numpy_form, AGREE_NEAR_SINGULAR)
        assert kernel.dropped is None
        # the near-singular row pair is not met exactly: the damping gave some of it up
        damped += not np.allclose(near @ kernel.qdd, groups[0][0].acc_ref, atol=1e-9)
    assert damped >= 50


def test_a_near_singular_level_below_degenerate_ones_keeps_every_priority(
    robot: wbcf.Robot,
) -> None:
    """Duplicated and dependent rows (1e-13 apart) above or below a near-singular level (two
    rows 1e-5 apart, inside what a level above took but for that): every group is kept and
    none changes what a group above achieves, in both forms. The near-singular level's
    singular vector leans into the taken directions by ~ε/σ; without the basis
    re-orthogonalized (``RowSpace._orthogonalized``), a level below found a spurious singular
    value there and 20-25 % of these stacks dropped a level ("it would change what 'dup'
    achieves by" 1e-5 to 5e-2), which one 1e-15 perturbation of the rows flipped."""
    rng = np.random.default_rng(4)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    for _ in range(60):
        order = [[t] for t in degenerate_tasks(rng, n)]
        kernel, numpy_form = both(robot, order)
        assert kernel.dropped is None and numpy_form.dropped is None, (
            [g[0].name for g in order],
            kernel.reason,
            numpy_form.reason,
        )
        assert_same(kernel, numpy_form, AGREE_NEAR_SINGULAR)


def test_strided_and_fortran_inputs(robot: wbcf.Robot) -> None:
    """The kernel reads its tasks' arrays through their strides: views and Fortran order give
    the numbers their contiguous copies give."""
    rng = np.random.default_rng(5)
    n = robot.nv
    big = rng.normal(size=(12, 2 * n))
    J = big[::2, ::2]  # strided view
    Jf = np.asfortranarray(rng.normal(size=(4, n)))
    weight = np.broadcast_to(np.float64(2.0), (6,))  # zero stride
    r = rng.normal(size=12)[::2]
    groups = [
        [task_terms("strided", J, r, weight=weight)],
        [task_terms("fortran", Jf, rng.normal(size=4))],
    ]
    contiguous = [
        [task_terms("strided", J.copy(), r.copy(), weight=np.full(6, 2.0))],
        [task_terms("fortran", np.ascontiguousarray(Jf), groups[1][0].acc_ref.copy())],
    ]
    solver = NullspaceSolver()
    a, b = solver.project(robot, groups), solver.project(robot, contiguous)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.qdd, b.qdd)
    assert_same(a, solver._project_numpy(robot, groups))


@pytest.mark.parametrize("where", ["J", "acc_ref", "drift", "force_ref"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_terms_drop_their_group_and_hold_the_rest(where: str, value: float) -> None:
    """A NaN or inf in the second group's terms drops it (and the third): the first is kept,
    what it leaves free holds, and the reason names the task — as the numpy form says."""
    robot = wbcf.Robot("tx90")
    rng = np.random.default_rng(6)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n))
    bad = {
        "J": rng.normal(size=(2, n)),
        "acc_ref": rng.normal(size=2),
        "drift": rng.normal(size=2),
        "force_ref": rng.normal(size=2),
    }
    bad[where][-1] = value
    second = task_terms(
        "second",
        bad["J"],
        bad["acc_ref"],
        drift=bad["drift"],
        force_selection=np.eye(2),
        force_ref=bad["force_ref"],
    )
    groups = [
        [task_terms("first", rng.normal(size=(2, n)), rng.normal(size=2))],
        [second],
        [task_terms("third", rng.normal(size=(2, n)), rng.normal(size=2))],
    ]
    kernel, numpy_form = both(robot, groups)
    assert_same(kernel, numpy_form)
    assert kernel.dropped == 1
    assert kernel.reason == "non-finite terms in ['second']"
    assert np.isfinite(kernel.tau).all()
    # what "first" leaves free holds: q̈ = −k q̇ in those directions (the hold's step)
    first = groups[0][0]
    assert np.allclose(first.J @ kernel.qdd, first.acc_ref, atol=1e-8)


def test_a_broken_priority_drops_the_same_level(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the negligible-row rule a structurally zero row becomes a unit row of rounding
    noise, whose step changes what the level above achieves: both forms drop that level and
    name the level above."""
    monkeypatch.setattr(linalg, "NEGLIGIBLE_ROW", 0.0)
    robot = wbcf.Robot("tx90")
    rng = np.random.default_rng(7)
    n = robot.nv
    robot.update(pin.neutral(robot.model) + rng.uniform(-0.5, 0.5, n), np.zeros(n))
    A = rng.normal(size=(3, n))
    noise = 1e-17 * rng.normal(size=(1, n))  # a row of rounding noise
    groups = [
        [task_terms("top", A, rng.normal(size=3))],
        [task_terms("noise", noise, np.array([1.0]))],
    ]
    kernel, numpy_form = both(robot, groups)
    assert_same(kernel, numpy_form)
    assert kernel.dropped == 1
    assert kernel.reason.startswith("it would change what 'top', above it, achieves by ")


def test_a_dgesdd_failure_falls_back_to_the_numpy_form(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where LAPACK's dgesdd does not converge the kernel says so, and project gives the numpy
    form's result (whose SVD falls back to numpy's other algorithm)."""
    robot = wbcf.Robot("tx90")
    rng = np.random.default_rng(8)
    robot.update(pin.neutral(robot.model), np.zeros(robot.nv))
    groups = [[task_terms("task", rng.normal(size=(3, robot.nv)), rng.normal(size=3))]]
    kernel = linalg.kernel()
    assert kernel is not None
    real = kernel.hierarchy

    def failing(*args: object) -> tuple[object, ...]:
        tau, qdd, _, _, _, _ = real(*args)  # type: ignore[arg-type]
        return np.full_like(tau, 1e300), qdd, -1, kernel.Why.SVD_FAILED, -1, 0.0

    monkeypatch.setattr(kernel, "hierarchy", failing)
    result = NullspaceSolver().project(robot, groups)
    expected = NullspaceSolver()._project_numpy(robot, groups)
    assert np.array_equal(result.tau, expected.tau) and result.dropped is None


def test_whitening_is_lapacks_inverse_cholesky_factor() -> None:
    """L⁻ᵀ with M = L Lᵀ: the kernel's loops against LAPACK's dpotrf and dtrtri, over random
    and ill-conditioned SPD matrices; a matrix that is not positive definite (or NaN) raises."""
    kernel = linalg.kernel()
    assert kernel is not None
    rng = np.random.default_rng(9)
    for _ in range(300):
        n = int(rng.integers(1, 10))
        A = rng.normal(size=(n, n))
        M = A @ A.T + 10.0 ** rng.uniform(-6, 1) * np.eye(n)
        got = kernel.whitening(M)
        expected = linalg.inverse_lower(linalg.cholesky_lower(M)).T
        condition = np.linalg.cond(M)
        assert np.allclose(got, expected, rtol=0, atol=1e-14 * condition * np.abs(expected).max())
        assert np.allclose(got.T @ M @ got, np.eye(n), atol=1e-12 * condition)
    for bad in (np.diag([1.0, -1.0]), np.diag([1.0, 0.0]), np.array([[np.nan, 0], [0, 1.0]])):
        with pytest.raises(np.linalg.LinAlgError):
            kernel.whitening(bad)
