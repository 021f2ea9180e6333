"""Solver properties: strict priority, agreement of the two solvers, each one's own optimum."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

import wbcf
from wbcf.constraints import JointLimits, TorqueLimits
from wbcf.solvers.command import stack_rows
from wbcf.solvers.qp import available_backends
from wbcf.tasks import JointTask, OrientationTask, PoseTask, PositionTask, PostureTask, TaskTerms

from .helpers import random_state, relative_error

DT = 0.002
STATES = 200


def achieved(terms: list, qdd: np.ndarray) -> np.ndarray:
    """What a level achieves: J q̈ + J̇ q̇ over its tasks."""
    return np.concatenate([t.J @ qdd + t.drift for t in terms])


def random_target(
    robot: wbcf.Robot, frame: str, rng: np.random.Generator, reach: float = 0.15
) -> pin.SE3:
    T = robot.transform(frame)
    R = pin.exp3(rng.normal(scale=0.4, size=3)) @ T.rotation
    return pin.SE3(R, T.translation + rng.uniform(-reach, reach, 3))


def conflicting_levels(robot: wbcf.Robot, rng: np.random.Generator) -> list[list]:
    """Three levels that fight: the lower ones pull against the higher ones."""
    if robot.nq == 6:
        level1 = [
            PoseTask("flange", random_target(robot, "flange", rng), axes=("x", "y", "z", "rz"))
        ]
        level2 = [
            PositionTask("wrist_center", random_target(robot, "wrist_center", rng)),
            OrientationTask("flange", random_target(robot, "flange", rng), weight=0.3),
        ]
    else:
        level1 = [
            PositionTask("flange", random_target(robot, "flange", rng)),
            PositionTask("elbow", random_target(robot, "elbow", rng), weight=0.5),
        ]
        level2 = [OrientationTask("flange", random_target(robot, "flange", rng))]
    q_ref = random_state(robot, rng)[0]
    return [level1, level2, [PostureTask(q_ref)]]


# osqp (first-order, 1e-3-accurate by default) cannot meet 1e-6 priority tolerances
BACKENDS = [b for b in available_backends() if b != "osqp"]
SOLVER_NAMES = ["nullspace"] + [f"hqp-{b}" for b in BACKENDS]


def make(name: str) -> wbcf.NullspaceSolver | wbcf.HQPSolver:
    return wbcf.NullspaceSolver() if name == "nullspace" else wbcf.HQPSolver(backend=name[4:])


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
@pytest.mark.parametrize("solver_name", SOLVER_NAMES)
def test_strict_priority(robot_name: str, solver_name: str, rng: np.random.Generator) -> None:
    """What a higher level achieves is the same with and without the levels below it."""
    robot = wbcf.Robot(robot_name)
    states = STATES if solver_name in ("nullspace", "hqp-proxqp") else 40
    worst = 0.0
    for _ in range(states):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        levels = conflicting_levels(robot, rng)
        full = wbcf.Stack(*levels)
        solver_full, solver_cut = make(solver_name), make(solver_name)
        command = solver_full.solve(full, robot, DT)
        assert command.status.ok, command.status.message
        qdd_full = command.qdd
        for depth in (1, 2):
            cut = wbcf.Stack(*levels[:depth])
            qdd_cut = solver_cut.solve(cut, robot, DT).qdd
            for level in levels[:depth]:
                terms = [t.compute(robot) for t in level]
                a_cut = achieved(terms, qdd_cut)
                worst = max(worst, relative_error(achieved(terms, qdd_full), a_cut))
    assert worst < 1e-6, f"a lower level changed a higher one by {worst:.2e} (relative)"


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_solvers_agree_when_every_level_is_achievable(
    robot_name: str, backend: str, rng: np.random.Generator
) -> None:
    robot = wbcf.Robot(robot_name)
    ns, hqp = wbcf.NullspaceSolver(), wbcf.HQPSolver(backend=backend)
    worst, compared = 0.0, 0
    for _ in range(STATES if backend == "proxqp" else 40):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        # 3 + 3 (+ 1 on the 7-DOF arm, or left free) rows: achievable at a regular configuration
        levels = [
            [PositionTask("flange", random_target(robot, "flange", rng))],
            [OrientationTask("flange", random_target(robot, "flange", rng))],
        ]
        if robot.nq == 7 and rng.random() < 0.5:
            levels.append([JointTask({"joint3": float(rng.uniform(-1, 1))})])
        limits, torques = JointLimits(margin=0.0), TorqueLimits()
        stack = wbcf.Stack([limits, torques], *levels)
        # keep states where the levels are well conditioned and no inequality binds
        J = np.vstack([t.compute(robot).J for lv in levels for t in lv])
        if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
            continue
        a, b = ns.solve(stack, robot, DT), hqp.solve(stack, robot, DT)
        lo, hi = limits.acceleration_bounds(q, v, DT)
        inside = np.all(a.qdd > lo + 1e-3) and np.all(a.qdd < hi - 1e-3)
        if a.status.saturated or a.status.locks or not inside:
            continue
        compared += 1
        assert b.status.ok, b.status.message
        worst = max(worst, relative_error(a.tau, b.tau))
    assert compared >= 20, f"only {compared} states without active inequalities"
    assert worst < 1e-6, f"solvers differ by {worst:.2e} (relative)"


def _null_basis(J: np.ndarray) -> np.ndarray:
    return scipy.linalg.null_space(J, rcond=1e-10) if J.size else np.eye(J.shape[1])


@pytest.mark.parametrize("robot_name", ["tx90", "iiwa14"])
def test_each_solver_is_the_optimum_of_its_own_metric(
    robot_name: str, rng: np.random.Generator
) -> None:
    """Partly achievable levels: each level's result is the optimum of the solver's metric.

    Computed independently: an explicit basis Z of what the higher levels leave free, and a
    weighted least-squares problem over it.
    HQP: residual in the weights W, then least ‖τ‖_{M⁻¹}.
    Null space: residual in W D⁻¹ (D = diag J M⁻¹ Jᵀ), then the least M-norm change per level.
    """
    robot = wbcf.Robot(robot_name)
    for _ in range(50):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        levels = conflicting_levels(robot, rng)
        stack = wbcf.Stack(*levels)
        M, M_inv, h = robot.M, robot.M_inv, robot.h
        terms = [[t.compute(robot) for t in lv] for lv in levels]
        for solver in (wbcf.NullspaceSolver(), wbcf.HQPSolver()):
            qdd = solver.solve(stack, robot, DT).qdd
            ns = isinstance(solver, wbcf.NullspaceSolver)
            x = -(M_inv @ h)  # start: free acceleration (τ = 0)
            kept = np.zeros((0, robot.nv))
            for lt in terms:
                J, r, w = stack_rows(lt)
                if ns:
                    w = w / np.sum((J @ M_inv) * J, axis=1)
                Z = _null_basis(kept)
                s = np.sqrt(w)
                # least squares over x + Z u in the level's metric, least M-norm change Z u
                A = (J @ Z) * s[:, None]
                Lm = np.linalg.cholesky(Z.T @ M @ Z)
                u = np.linalg.solve(
                    Lm.T, np.linalg.lstsq(A @ np.linalg.inv(Lm.T), s * (r - J @ x), rcond=1e-9)[0]
                )
                x = x + Z @ u
                residual_expected = np.linalg.norm(s * (J @ x - r))
                residual = np.linalg.norm(s * (J @ qdd - r))
                assert residual <= residual_expected * (1 + 1e-5) + 1e-6 * (
                    1 + np.linalg.norm(s * r)
                )
                kept = np.vstack((kept, J))
            Z = _null_basis(kept)
            if ns:
                np.testing.assert_allclose(
                    qdd, x, rtol=1e-5, atol=1e-5 * max(1.0, np.linalg.norm(x))
                )
            else:
                # least torque in the M⁻¹ metric over what the levels leave free: Zᵀ τ = 0
                tau = M @ qdd + h
                assert np.linalg.norm(Z.T @ tau) <= 1e-6 * max(1.0, np.linalg.norm(tau))


def test_hqp_keeps_acceleration_bounds_and_torque_limits(rng: np.random.Generator) -> None:
    robot = wbcf.Robot("tx90")
    limits, torques = JointLimits(), TorqueLimits(scale=0.3)
    for _ in range(50):
        q, v = random_state(robot, rng, shrink=0.98)
        robot.update(q, v)
        stack = wbcf.Stack(
            [limits, torques],
            PoseTask("flange", random_target(robot, "flange", rng, reach=0.5), kp=2000.0),
        )
        cmd = wbcf.HQPSolver().solve(stack, robot, DT)
        if cmd.status.fallback is not None:
            continue
        lo, hi = limits.acceleration_bounds(q, v, DT)
        assert np.all(cmd.qdd >= lo - 1e-6) and np.all(cmd.qdd <= hi + 1e-6)
        assert np.all(np.abs(cmd.tau) <= torques.tau_max + 1e-6)


def test_joint_limit_bounds_are_never_empty_and_never_violated_next_step(
    rng: np.random.Generator,
) -> None:
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    limits.bind(robot)
    for _ in range(2000):
        q = rng.uniform(limits.q_min - 0.05, limits.q_max + 0.05)
        v = rng.uniform(-1.2, 1.2) * limits.v_max
        lo, hi = limits.acceleration_bounds(q, v, DT)
        assert np.all(lo <= hi)
        inside = (q >= limits.q_min) & (q <= limits.q_max) & (np.abs(v) <= limits.v_max)
        for qdd in (lo, hi):
            v_next = v + qdd * DT
            q_next = q + v * DT + 0.5 * qdd * DT**2
            ok = (
                (q_next <= limits.q_max + 1e-9)
                & (q_next >= limits.q_min - 1e-9)
                & (np.abs(v_next) <= limits.v_max + 1e-9)
            )
            assert np.all(ok[inside])


def test_a_joint_pressed_onto_its_limit_by_the_qp_bounds_settles_without_ringing(
    rng: np.random.Generator,
) -> None:
    """A task pressing a joint onto a limit: q̈ = the upper bound every tick, integrated as
    the plant does (two semi-implicit Euler steps of Δt/2). The joint comes to rest inside
    the limit, its speed reversing at most twice on the way (a bound deadbeat in position
    reverses it every tick: the speed rings at ±|q̇| for ever)."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    limits.bind(robot)
    for _ in range(50):
        q = limits.q_max - rng.uniform(0.0, 0.02, 6)
        v = rng.uniform(-0.3, 0.3, 6)
        speeds = []
        for _ in range(200):
            qdd = limits.acceleration_bounds(q, v, DT)[1]
            for _ in range(2):
                v = v + 0.5 * DT * qdd
                q = q + 0.5 * DT * v
            speeds.append(v)
            assert np.all(q <= limits.q_max + 1e-12)
        speeds = np.asarray(speeds)
        moving = np.abs(speeds) > 1e-4
        reversals = (np.sign(speeds[1:]) != np.sign(speeds[:-1])) & moving[1:] & moving[:-1]
        assert reversals.sum(axis=0).max() <= 2, reversals.sum(axis=0)
        assert np.abs(speeds[-1]).max() < 1e-6
        assert np.all(q >= limits.q_max - 2 * limits.buffer)


def test_infeasible_level_falls_back_to_the_levels_above() -> None:
    robot = wbcf.Robot("tx90")
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    T = robot.transform("flange")
    # level 2 has torque bounds that gravity alone violates: it cannot be solved
    stack = wbcf.Stack(
        PositionTask("flange", T.translation), [TorqueLimits(tau_max=1e-3), PostureTask(q)]
    )
    cmd = wbcf.HQPSolver().solve(stack, robot, DT)
    assert cmd.status.fallback == 2 and not cmd.status.ok
    assert not cmd.status.levels[-1].solved
    assert "level 2" in cmd.status.message
    t = stack["position:flange"].compute(robot)
    np.testing.assert_allclose(t.J @ cmd.qdd + t.drift, t.acc_ref, atol=1e-6)


def test_every_installed_backend_solves_a_stack(rng: np.random.Generator) -> None:
    """osqp too: a first-order method, so compared at its own (looser) accuracy."""
    robot = wbcf.Robot("iiwa14")
    for _ in range(5):
        q, v = random_state(robot, rng)
        robot.update(q, v)
        levels = [
            [PositionTask("flange", random_target(robot, "flange", rng))],
            [OrientationTask("flange", random_target(robot, "flange", rng))],
            [PostureTask(q)],
        ]
        stack = wbcf.Stack(*levels)
        reference = wbcf.HQPSolver().solve(stack, robot, DT)
        for backend in available_backends():
            cmd = wbcf.HQPSolver(backend=backend).solve(stack, robot, DT)
            assert cmd.status.ok, (backend, cmd.status.message)
            tolerance = 1e-2 if backend == "osqp" else 1e-5
            assert relative_error(cmd.tau, reference.tau) < tolerance, backend


def test_hybrid_force_term_is_applied_through_the_projected_jacobian() -> None:
    """(8.9) with Ω_f = I on a level: the level adds J_pᵀ f* on top of holding ẍ = 0."""
    robot = wbcf.Robot("tx90")
    q = np.array([0.1, 0.5, 1.1, 0.2, 0.6, -0.2])
    robot.update(q, np.zeros(6))
    position = PositionTask("flange", robot.position("flange"))
    terms = position.compute(robot)
    f_star = np.array([0.0, 0.0, -10.0])
    forced = TaskTerms(
        name="press",
        J=terms.J,
        drift=terms.drift,
        acc_ref=terms.acc_ref,
        error=terms.error,
        velocity=terms.velocity,
        weight=terms.weight,
        force_selection=np.eye(3),
        force_ref=f_star,
    )
    tau, qdd = wbcf.NullspaceSolver().hierarchy(robot, [[forced]])
    tau_hold, qdd_hold = wbcf.NullspaceSolver().hierarchy(robot, [[terms]])
    # at rest on target ẍ* = 0: holding costs the same torque; the force adds Jᵀ f*
    np.testing.assert_allclose(tau - tau_hold, terms.J.T @ f_star, atol=1e-9)
    # and accelerates the task as the force alone would: J M⁻¹ Jᵀ f*
    np.testing.assert_allclose(
        terms.J @ (qdd - qdd_hold), terms.J @ robot.M_inv @ terms.J.T @ f_star, atol=1e-9
    )


def test_potential_field_composition_adds_constraint_forces_to_the_task_torque() -> None:
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    limits.bind(robot)
    q = np.array([0.0, 0.4, 1.2, 0.0, limits.q_max[4] - 0.02, 0.0])  # joint 5 inside its zone
    v = np.zeros(6)
    robot.update(q, v)
    target = random_target(robot, "flange", np.random.default_rng(3))
    tasks = [PoseTask("flange", target), PostureTask(q)]
    free = wbcf.PotentialFieldSolver().solve(wbcf.Stack(*tasks), robot, DT)
    ns = wbcf.NullspaceSolver().solve(wbcf.Stack(*tasks), robot, DT)
    np.testing.assert_allclose(free.tau, ns.tau, rtol=1e-12)  # no constraint: the task torque
    pushed = wbcf.PotentialFieldSolver().solve(wbcf.Stack(limits, *tasks), robot, DT)
    extra = pushed.tau - free.tau
    assert extra[4] < 0.0  # pushes joint 5 back from its upper limit
    np.testing.assert_allclose(np.delete(extra, 4), 0.0, atol=1e-12)


def test_one_registry_of_solver_names_for_the_controller_and_the_task_graphs() -> None:
    from wbcf.controller import make_solver
    from wbcf.errors import SolverNotFound
    from wbcf.graph.loader import SOLVER_NAMES
    from wbcf.solvers import SOLVERS, solver_class

    assert tuple(SOLVERS) == SOLVER_NAMES == ("nullspace", "hqp", "potential")
    for name in SOLVERS:
        solver = make_solver(name)
        assert isinstance(solver, solver_class(name)) and solver.name == name
    with pytest.raises(SolverNotFound) as error:
        make_solver("qp")
    assert all(name in str(error.value) for name in SOLVERS)
    robot = wbcf.Robot("tx90")
    stack = wbcf.Stack(PostureTask(np.zeros(6)))
    with pytest.raises(SolverNotFound, match="nullspace"):
        wbcf.Controller(robot, stack, "null-space")


class _QPOnly(wbcf.constraints.Constraint):
    """A constraint with one form: the stacked QP's."""

    def inequalities(self, robot: wbcf.Robot, dt: float) -> wbcf.constraints.Inequalities:
        return wbcf.constraints.Inequalities(name=self.name, acc_upper=np.full(robot.nv, 50.0))


def test_a_solver_reads_only_its_form_and_names_the_forms_a_constraint_lacks() -> None:
    robot = wbcf.Robot("tx90")
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    robot.update(q, np.zeros(6))
    assert _QPOnly.forms() == ("inequalities",)
    assert JointLimits.forms() == ("inequalities", "locks", "potentials")
    stack = wbcf.Stack(_QPOnly(), PostureTask(q + 0.5, kp=400.0))
    qdd = wbcf.HQPSolver().solve(stack, robot, DT).qdd
    assert qdd.max() <= 50.0 + 1e-6 and qdd.max() > 49.0  # the bound binds
    for solver in (wbcf.NullspaceSolver(), wbcf.PotentialFieldSolver()):
        with pytest.raises(wbcf.errors.ConfigurationError, match="forms: inequalities"):
            solver.solve(stack, robot, DT)


def test_joint_limit_speed_rows_keep_the_next_tick_below_the_damped_speed() -> None:
    """A joint at 60 % of v_a: a speed row that lets it reach v_a in one tick at most (the
    null-space solver keeps it only when the command would go past); at 110 %: braking."""
    robot = wbcf.Robot("tx90")
    limits = JointLimits()
    q = np.array([0.0, 0.4, 1.2, 0.0, 0.8, 0.0])
    v = np.zeros(6)
    robot.update(q, v)
    assert limits.locks(robot, DT).locks == ()
    v_a = limits.velocity_activation * robot.limits.v_max
    v[0], v[3] = 0.6 * v_a[0], -1.1 * v_a[3]
    robot.update(q, v)
    (speed,) = limits.locks(robot, DT).locks
    assert speed.release == "reference" and speed.terms.name == "joint_limits:speed"
    np.testing.assert_array_equal(speed.terms.J, np.eye(6)[[0, 3]])
    np.testing.assert_array_equal(speed.terms.unilateral, [1.0, -1.0])
    ref = speed.terms.acc_ref
    assert v[0] + ref[0] * DT == pytest.approx(v_a[0])  # one tick to v_a, no further
    assert ref[1] > 0.0  # joint 4, too fast downward: braked back up
    # at 98 % of v_a, a task that drives joint 1 on at 154 rad/s²: held at v_a by its row
    v[0], v[3] = 0.98 * v_a[0], 0.0
    robot.update(q, v)
    stack = wbcf.Stack(limits, JointTask({"joint1": 3.0}, kp=400.0, v_max=10.0), PostureTask(q))
    command = wbcf.NullspaceSolver().solve(stack, robot, DT)
    assert any(name.startswith("joint_limits:speed") for name in command.status.locks)
    assert v[0] + command.qdd[0] * DT <= v_a[0] * (1 + 1e-9)
