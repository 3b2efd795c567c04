"""Step evaluation (bipedknee.gait.evaluation), batched, against one-by-one evaluation and independent checks."""

import numpy as np
import pytest
from _gaits import biped
from scipy.optimize._numdiff import approx_derivative

import bipedknee as bk
from bipedknee.gait.fast_profile import FastSingleSupport
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import _confirmed, solve_problem
from bipedknee.gait.virtual_constraints import hermite_coefficients, polynomial_path
from bipedknee.gait.zero_dynamics import integrate, integrate_abs, integrate_cumulative

ROBOTS = ["revolute", "fourbar"]


def perturbed(problem: GaitProblem, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p0 = problem.initial_guess()
    scale = np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3])[: problem.size]
    return p0 + scale * rng.standard_normal((count, problem.size))


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_batch_equals_its_steps_one_by_one(robot):
    problem = GaitProblem(biped(robot), 0.9)
    P = perturbed(problem, 5, seed=1)
    batch = problem.evaluate_batch(P)
    alone = GaitProblem(biped(robot), 0.9)  # a fresh cache
    for p, ev in zip(P, batch):
        one = alone.evaluate(p)
        assert ev.ok == one.ok and ev.reason == one.reason
        assert ev.cost == pytest.approx(one.cost, rel=1e-12)
        assert ev.delta == pytest.approx(one.delta, rel=1e-12)
        np.testing.assert_allclose(ev.scaled_inequalities, one.scaled_inequalities, atol=1e-11)
        np.testing.assert_allclose(ev.torques, one.torques, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(ev.profile.q1_force, one.profile.q1_force, atol=1e-10)
        np.testing.assert_allclose(ev.zero_dynamics.t, one.zero_dynamics.t, atol=1e-12)
        for name, margin in one.margins.items():
            np.testing.assert_allclose(ev.margins[name], margin, atol=1e-9, err_msg=name)


def test_a_step_that_cannot_be_built_does_not_spoil_its_batch():
    problem = GaitProblem(biped("fourbar"), 1.0)
    P = perturbed(problem, 3, seed=2)
    bad = P[1].copy()
    names = problem.parameter_names
    bad[names.index("step_length")] = 0.1
    bad[names.index("theta1_end")] = 0.0
    bad[names.index("theta4_end")] = -1.5  # a folded swing leg cannot reach 0.1 m ahead
    P[1] = bad
    evs = problem.evaluate_batch(P)
    assert not evs[1].ok and "step_length" in evs[1].reason
    assert np.all(evs[1].scaled_inequalities < 0)
    fresh = GaitProblem(biped("fourbar"), 1.0)
    for i in (0, 2):
        assert evs[i].cost == pytest.approx(fresh.evaluate(P[i]).cost, rel=1e-12)


def test_a_knee_leaving_its_map_is_isolated_by_the_fallback():
    problem = GaitProblem(biped("fourbar"), 1.0)
    P = perturbed(problem, 3, seed=3)
    # a huge final knee slope drives the stance knee far outside its stops along the step
    P[0, problem.parameter_names.index("slope1_end")] = 15.0
    evs = problem.evaluate_batch(P)
    assert not evs[0].ok and evs[0].reason.startswith("AssemblyError")
    assert evs[1].ok and evs[2].ok
    fresh = GaitProblem(biped("fourbar"), 1.0)
    for p, ev in zip(P, evs):
        one = fresh.evaluate(p)
        assert ev.ok == one.ok and ev.reason == one.reason
        np.testing.assert_allclose(ev.scaled_inequalities, one.scaled_inequalities, atol=1e-11)


@pytest.mark.parametrize("robot", ROBOTS)
def test_finite_differences_match_scipy(robot):
    problem = GaitProblem(biped(robot), 1.0)
    p = problem.initial_guess()
    df, dg, dh = problem._jacobians(p)
    steps = 1e-6 * np.maximum(1.0, np.abs(p))  # the problem's forward steps
    reference = approx_derivative(problem.inequalities, p, method="2-point", abs_step=steps)
    np.testing.assert_allclose(dg, reference, rtol=1e-9, atol=1e-9 * np.abs(reference).max())
    central = approx_derivative(problem.objective, p, method="3-point", rel_step=1e-5)
    np.testing.assert_allclose(df, central, rtol=1e-3, atol=1e-4 * np.abs(central).max())
    assert dh.shape == (1, problem.size)


def test_jacobians_are_contiguous():
    # SciPy 1.17's SLSQP misreads a strided gradient: 100 iterations instead of 4 on a quadratic
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    for j in (
        problem.objective_gradient(p),
        problem.inequality_jacobian(p),
        problem.equality_jacobian(p),
    ):
        assert j.flags.c_contiguous


@pytest.mark.parametrize("robot", ROBOTS)
def test_batched_kinematics_equal_single(robot):
    fast = FastSingleSupport(biped(robot))
    rng = np.random.default_rng(4)
    theta = np.array([-0.3, 0.1, -0.2, -0.1, 0.05]) + 0.1 * rng.standard_normal((4, 5))
    X = fast.configuration(theta)
    M, J1, J2 = fast.impact_calls(X)
    for k in range(4):
        np.testing.assert_allclose(X[k], fast.configuration(theta[k]), atol=1e-14)
        m, j1, j2 = fast.impact_calls(X[k : k + 1])
        np.testing.assert_allclose(M[k], m[0], atol=1e-12)
        np.testing.assert_allclose(J1[k], j1[0], atol=1e-14)
        np.testing.assert_allclose(J2[k], j2[0], atol=1e-14)
        np.testing.assert_allclose(X[k], biped(robot).configuration(theta[k]), atol=1e-9)
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2), atol=1e-12)  # symmetric


def test_hermite_coefficients_solve_the_boundary_conditions():
    rng = np.random.default_rng(5)
    q0, q1 = rng.uniform(0.2, 0.4, 6), rng.uniform(-0.4, -0.2, 6)
    values = [rng.normal(size=(6, 4)) for _ in range(4)]
    a = hermite_coefficients(q0, q1, *values)
    th0, d0, _ = polynomial_path(a, q0[:, None])
    th1, d1, _ = polynomial_path(a, q1[:, None])
    np.testing.assert_allclose(th0[:, 0, :4], values[0], atol=1e-11)
    np.testing.assert_allclose(d0[:, 0, :4], values[1], atol=1e-10)
    np.testing.assert_allclose(th1[:, 0, :4], values[2], atol=1e-11)
    np.testing.assert_allclose(d1[:, 0, :4], values[3], atol=1e-10)


def test_integrals_of_a_batch_equal_the_integrals_of_its_steps():
    rng = np.random.default_rng(6)
    q1s, q1e = np.array([0.3, 0.2, 0.35]), np.array([-0.2, -0.3, -0.1])
    s = np.cos(np.pi * np.arange(16) / 15)
    q = q1e[:, None] + 0.5 * (s + 1.0) * (q1s - q1e)[:, None]
    values = np.sin(3 * q[..., None] + rng.normal(size=(3, 1, 4)))
    abs_batch = integrate_abs(values, q1s, q1e)
    cum_batch = integrate_cumulative(values[..., 0], q1s, q1e)
    whole_batch = integrate(values[..., 0], q1s, q1e)
    for b in range(3):
        np.testing.assert_allclose(abs_batch[b], integrate_abs(values[b], q1s[b], q1e[b]))
        np.testing.assert_allclose(
            cum_batch[b], integrate_cumulative(values[b, :, 0], q1s[b], q1e[b])
        )
        assert whole_batch[b] == pytest.approx(integrate(values[b, :, 0], q1s[b], q1e[b]))


def test_restarts_stop_once_two_starts_agree(monkeypatch):
    import bipedknee.gait.search as search

    calls = []
    original = search._minimize

    def counting(problem, x0, method, iterations):
        calls.append(x0)
        return original(problem, x0, method, iterations)

    monkeypatch.setattr(search, "_minimize", counting)
    b = biped("revolute")
    solve_problem(GaitProblem(b, 1.0, bk.GaitOptions(restarts=3, restart_tolerance=0.5)))
    assert len(calls) == 2  # default and restart1 agree within 50 %
    calls.clear()
    solve_problem(GaitProblem(b, 1.0, bk.GaitOptions(restarts=3, restart_tolerance=0.0)))
    assert len(calls) == 4  # every restart


def test_confirmed():
    assert _confirmed([10.0, 10.04], 0.005)
    assert not _confirmed([10.0, 10.06], 0.005)
    assert not _confirmed([10.0], 0.5)
    assert _confirmed([12.0, 10.0, 10.01], 0.005)


@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_profile_matches_the_newton_reference(robot):
    # the fast path (knee maps, base at rest, batched RNEA) against the Newton-based reduction
    from bipedknee.gait.profile import path_profile

    b = biped(robot)
    problem = GaitProblem(b, 1.0)
    rng = np.random.default_rng(7)
    ys = np.array([-0.3, 0.1, -0.2, -0.4, 0.1]) + 0.1 * rng.standard_normal((6, 5))
    dys, ddys = rng.standard_normal((6, 5)), rng.standard_normal((6, 5))
    fast = problem.fast.profile(ys, dys, ddys)
    ref = path_profile(problem.reduction, ys, dys, ddys, problem.swing_foot_frame)
    for name in ("q1_force", "q2_force", "gravity", "torque_map", "actuated_slope", "com"):
        a, r = getattr(fast, name), getattr(ref, name)
        np.testing.assert_allclose(a, r, atol=1e-8 * (np.abs(r).max() + 1), err_msg=name)
    # x and com also check positions by the rotation about the stance foot (FastSingleSupport)
    for name in ("com1", "com2", "swing_foot", "x"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), atol=1e-8, err_msg=name)


def test_a_read_only_parameter_array_compiles_no_second_kernel_version():
    """A gait's parameters are read-only arrays; handed as they are, the kernels would compile a
    second version of themselves for that array type (about 2 s on a first run)."""
    from bipedknee.gait import kernels

    problem = GaitProblem(biped("revolute"), 1.0)
    P = perturbed(problem, 3, seed=2)
    writable = problem.evaluate_batch(P)
    before = {name: len(getattr(kernels, name).signatures) for name in ("lane_start", "lane_path")}
    P.flags.writeable = False
    read_only = GaitProblem(biped("revolute"), 1.0).evaluate_batch(P)  # a fresh cache
    after = {name: len(getattr(kernels, name).signatures) for name in before}
    assert after == before
    for a, b in zip(writable, read_only):
        assert a.cost == b.cost and a.ok == b.ok
