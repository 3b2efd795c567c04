"""Compiled kernels (bipedknee.gait.kernels) against their NumPy references and physical checks."""

import numpy as np
import pytest
from _gaits import biped
from numpy.polynomial import chebyshev as cheb

import bipedknee as bk
from bipedknee.gait import constraints, kernels
from bipedknee.gait.evaluation import ScaledStep
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.virtual_constraints import hermite_coefficients, polynomial_path
from bipedknee.gait.zero_dynamics import (
    chebyshev_nodes,
    integrate,
    integrate_abs,
    q1_grid,
    zero_dynamics,
)
from bipedknee.model.impact import impact

ROBOTS = ["revolute", "fourbar"]


def perturbed(problem: GaitProblem, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3])[: problem.size]
    return problem.initial_guess() + scale * rng.standard_normal((count, problem.size))


def final_configurations(problem: GaitProblem, count: int, seed: int):
    """Step lengths and knees of perturbed parameter vectors, and their final configurations."""
    d, knees, q5, _ = problem.unpack_many(perturbed(problem, count, seed))
    return d, knees, problem.final_configurations(d, knees, q5)


def test_hermite_path_equals_the_numpy_virtual_constraints():
    rng = np.random.default_rng(3)
    nb, n = 4, 11
    q1s, q1e = 0.3 + 0.05 * rng.standard_normal(nb), -0.2 + 0.05 * rng.standard_normal(nb)
    y0, m0, y1, m1 = rng.standard_normal((4, nb, 4))
    coef, q1, th, d1, d2 = kernels.hermite_path(q1s, q1e, y0, m0, y1, m1, chebyshev_nodes(n))
    ref = hermite_coefficients(q1s, q1e, y0, m0, y1, m1)
    np.testing.assert_allclose(coef, ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(q1, q1_grid(q1s[:, None], q1e[:, None], n), atol=1e-15)
    for a, r in zip((th, d1, d2), polynomial_path(ref, q1)):
        np.testing.assert_allclose(a, r, rtol=1e-12, atol=1e-12)
    # and the boundary conditions themselves
    np.testing.assert_allclose(th[:, 0, :4], y0, atol=1e-12)
    np.testing.assert_allclose(d1[:, -1, :4], m1, atol=1e-11)


@pytest.mark.parametrize("degree", [4, 5, 6])
def test_bezier_offsets_give_the_numpy_bezier_path(degree):
    from bipedknee.gait.evaluation import interior_basis
    from bipedknee.gait.virtual_constraints import bezier_control_points, bezier_path

    rng = np.random.default_rng(degree)
    nb, n = 3, 13
    q1s, q1e = 0.3 + 0.05 * rng.standard_normal(nb), -0.2 + 0.05 * rng.standard_normal(nb)
    y0, m0, y1, m1 = rng.standard_normal((4, nb, 4))
    offsets = rng.standard_normal((nb, 4, degree - 3))
    _, q1, th, d1, d2 = kernels.hermite_path(q1s, q1e, y0, m0, y1, m1, chebyshev_nodes(n))
    kernels.bezier_offsets(q1s, q1e, offsets, interior_basis(degree, n), th, d1, d2)
    for b in range(nb):
        points = bezier_control_points(q1s[b], q1e[b], y0[b], m0[b], y1[b], m1[b], offsets[b])
        for a, r in zip((th[b], d1[b], d2[b]), bezier_path(points, q1s[b], q1e[b], q1[b])):
            np.testing.assert_allclose(a, r, rtol=1e-12, atol=1e-11)
    assert interior_basis(3, n).shape == (3, n, 0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_angles_compose_the_knee_maps(robot):
    # X = Theta A_y + sum k(theta) A_k, J = dX/dTheta, drift = k'' theta'^2 A_k, from the NumPy
    # knee maps, and J against a central difference of X
    fast = GaitProblem(biped(robot), 1.0).fast
    rng = np.random.default_rng(4)
    ys = np.array([-0.4, 0.1, -0.2, -0.3, 0.1]) + 0.05 * rng.standard_normal((5, 5))
    dys, ddys = rng.standard_normal((5, 5)), rng.standard_normal((5, 5))
    X, J, DX, DDX = fast._angles(ys, dys, ddys)
    X_ref = ys @ fast._A_y
    J_ref = np.repeat(fast._A_y.T[None], len(ys), axis=0)
    drift = np.zeros_like(X_ref)
    for knee_map, col, A in fast._nonlinear:
        v, k1, k2 = knee_map.evaluate(ys[:, col])
        X_ref += v @ A
        J_ref[:, :, col] += k1 @ A
        drift += (k2 * dys[:, col, None] ** 2) @ A
    np.testing.assert_allclose(X, X_ref, atol=1e-13)
    np.testing.assert_allclose(J, J_ref, atol=1e-12)
    np.testing.assert_allclose(DX, np.einsum("nij,nj->ni", J_ref, dys), atol=1e-12)
    np.testing.assert_allclose(DDX, np.einsum("nij,nj->ni", J_ref, ddys) + drift, atol=1e-11)
    h = 1e-6
    for j in range(5):
        e = np.zeros(5)
        e[j] = h
        fd = (fast._angles(ys + e)[0] - fast._angles(ys - e)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, atol=1e-7, err_msg=f"column {j}")


def test_angles_report_a_knee_outside_its_map():
    fast = GaitProblem(biped("fourbar"), 1.0).fast
    ys = np.array([[-0.3, 0.0, 0.0, -0.3, 0.1], [-3.0, 0.0, 0.0, -0.3, 0.1]])
    with pytest.raises(Exception, match="outside the interpolated range"):
        fast._angles(ys)


@pytest.mark.parametrize("n, k", [(2, 5), (4, 1), (7, 2)])
def test_solve_equals_numpy_and_flags_singular_matrices(n, k):
    rng = np.random.default_rng(5)
    for _ in range(20):
        A, B = rng.standard_normal((n, n)), rng.standard_normal((n, k))
        X = B.copy()
        assert kernels.solve_in_place(A.copy(), X)
        np.testing.assert_allclose(X, np.linalg.solve(A, B), rtol=1e-9, atol=1e-11)
    A = rng.standard_normal((n, n))
    A[n // 2] = 0.0
    assert not kernels.solve_in_place(A, np.ones((n, k)))


def test_chebyshev_series_equals_numpy_and_flags_points_outside():
    rng = np.random.default_rng(12)
    coefficients = rng.standard_normal((9, 3))
    x = rng.uniform(-0.5, 2.0, 7)
    values, bad = kernels.chebyshev_series(x, coefficients, -0.5, 2.0)
    s = (2.0 * x - 1.5) / 2.5
    np.testing.assert_allclose(values, cheb.chebval(s, coefficients).T, rtol=1e-13, atol=1e-13)
    assert not bad.any()
    _, bad = kernels.chebyshev_series(np.array([0.0, 2.1, np.nan, -0.5]), coefficients, -0.5, 2.0)
    assert bad.tolist() == [False, True, True, False]


@pytest.mark.parametrize("robot", ROBOTS)
def test_leg_shape_interpolant_equals_the_kinematics(robot):
    # inside the knee map's range the interpolant; outside, the exact kinematics (no error)
    fast = GaitProblem(biped(robot), 1.0).fast
    _, lower, upper = fast._leg_table
    knees = np.random.default_rng(13).uniform(lower, upper, 30)
    theta = np.zeros((30, 5))
    theta[:, 0] = knees
    np.testing.assert_allclose(fast.leg_hips(knees), fast.hip_position(theta), atol=1e-13)
    if robot == "revolute":  # the four-bar's knee map ends at its range too
        theta[:2, 0] = knees[:2] = [lower - 0.1, upper + 0.1]
        np.testing.assert_allclose(fast.leg_hips(knees), fast.hip_position(theta), atol=1e-15)


@pytest.mark.parametrize("robot", ROBOTS)
def test_impact_operators_equal_the_newton_impact(robot):
    # the compiled operators (explicit kinematics, X_e of the tree) against bipedknee.impact.impact
    # (the Newton reduction and the free-base model) applied to each unit pre-impact velocity
    problem = GaitProblem(biped(robot), 1.0)
    _, _, (theta, reach, _) = final_configurations(problem, 3, seed=6)
    assert reach.all()
    operators = problem.fast.impact_operators(theta)
    for th, op in zip(theta, operators):
        for j, e in enumerate(np.eye(5)):
            res = impact(problem.biped, th, e, stance=problem.stance)
            landing = problem.biped.swing_foot(th, e, stance=problem.stance)[1]
            ref = np.concatenate(
                [
                    res.impulse,
                    res.dtheta_plus,
                    res.hip_velocity_plus,
                    res.rear_foot_velocity,
                    landing,
                ]
            )
            np.testing.assert_allclose(op[:, j], ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_inverse_geometry_puts_the_swing_foot_on_the_ground_at_d(robot):
    problem = GaitProblem(biped(robot), 1.0)
    d, knees, (theta, reach, (lower, upper)) = final_configurations(problem, 4, seed=8)
    assert reach.all() and np.all(lower < d) and np.all(d < upper)
    np.testing.assert_allclose(theta[:, [0, 3]], knees, atol=0)
    for th, dist in zip(theta, d):
        foot = problem.biped.swing_foot(th, np.zeros(5), stance=problem.stance)[0]
        np.testing.assert_allclose(foot, [dist, 0.0], atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_step_margins_equal_the_numpy_zero_dynamics_torques_and_integrals(robot):
    b = biped(robot)
    problem = GaitProblem(b, 1.0)
    for ev in problem.evaluate_batch(perturbed(problem, 3, seed=9)):
        assert ev.zero_dynamics is not None, ev.reason
        prof, zd = ev.profile, ev.zero_dynamics
        ref = zero_dynamics(prof, zd.q1, zd.delta, b.mass, b.gravity)
        for name in ("phi", "sigma_squared", "dq1", "ddq1", "t"):
            np.testing.assert_allclose(
                getattr(zd, name), getattr(ref, name), rtol=1e-11, atol=1e-11, err_msg=name
            )
        assert zd.sigma_minus_squared == pytest.approx(ref.sigma_minus_squared, rel=1e-11)
        if not ev.ok:  # the torques below use the orbit's rates, which exist on feasible steps
            continue
        # torques from the actuated rows of the dynamics along the orbit
        dq1, ddq1 = zd.dq1, zd.ddq1
        Q = prof.q1_force * ddq1[:, None] + prof.q2_force * dq1[:, None] ** 2 + prof.gravity
        tq = np.linalg.solve(prof.torque_map[:, :4, :], Q[:, :4, None])[..., 0]
        np.testing.assert_allclose(ev.torques, tq, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(
            ev.energies, integrate_abs(tq * prof.actuated_slope, zd.q1[0], zd.q1[-1]), rtol=1e-9
        )
        period = integrate(1.0 / np.abs(dq1), zd.q1[0], zd.q1[-1])
        assert ev.period == pytest.approx(period, rel=1e-12)
        assert ev.cost == pytest.approx(ev.energies.sum() / ev.step_length, rel=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_scaled_view_equals_the_full_evaluation(robot):
    problem = GaitProblem(biped(robot), 0.9)
    P = perturbed(problem, 6, seed=10)
    names = problem.parameter_names
    P[2, names.index("step_length")] = 5.0  # out of reach
    P[4, 0] = np.nan
    full = problem.evaluate_batch(P)
    scaled = GaitProblem(biped(robot), 0.9).scaled_batch(P)
    for ev, sc in zip(full, scaled):
        assert isinstance(sc, ScaledStep)
        assert (sc.ok, sc.reason) == (ev.ok, ev.reason)
        np.testing.assert_allclose(sc.cost, ev.cost, rtol=1e-14)
        np.testing.assert_array_equal(sc.scaled_inequalities, ev.scaled_inequalities)
        np.testing.assert_array_equal(sc.scaled_equalities, ev.scaled_equalities)
    assert not scaled[2].ok and "step_length" in scaled[2].reason
    assert not scaled[4].ok and "non-finite" in scaled[4].reason
    # the margins in the order of the problem's constraint groups, scaled by their scales
    ev = full[0]
    sizes = constraints.sizes(problem.options, problem.options.check_points)
    for name in problem.specs:
        assert ev.margins[name].size == sizes[name]
    ineq = np.concatenate(
        [ev.margins[n] / s.scale for n, s in problem.specs.items() if s.kind == "ineq"]
    )
    np.testing.assert_allclose(ev.scaled_inequalities, ineq, rtol=1e-15)


def test_boundary_applies_the_impact_and_the_leg_exchange():
    from bipedknee.model.biped import LEG_EXCHANGE

    rng = np.random.default_rng(13)
    theta_end, slope_end = rng.standard_normal((3, 5)), rng.standard_normal((3, 4))
    operators = rng.standard_normal((2, 13, 5))
    index = np.array([1, -1, 0])
    impact, theta_start, w, slope_start = kernels.boundary(
        theta_end, slope_end, operators, index, LEG_EXCHANGE
    )
    np.testing.assert_allclose(theta_start, theta_end @ LEG_EXCHANGE.T, atol=1e-15)
    for b in (0, 2):
        dtheta = -np.append(slope_end[b], 1.0)  # dq1- = -1 rad/s
        np.testing.assert_allclose(impact[b], operators[index[b]] @ dtheta, atol=1e-14)
        np.testing.assert_allclose(w[b], LEG_EXCHANGE @ impact[b, 2:7], atol=1e-14)
        np.testing.assert_allclose(slope_start[b], w[b, :4] / w[b, 4], rtol=1e-14)
    assert np.isnan(impact[1]).all() and np.isnan(w[1]).all()  # no operator: no impact


def test_scaled_reads_the_cache_and_names_bad_step_lengths():
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    first = problem.scaled(p)
    count = problem.evaluations
    assert problem.scaled(p.tolist()) is first and problem.evaluations == count
    q = p.copy()
    q[problem.parameter_names.index("step_length")] = 5.0
    bad = problem.scaled(q)
    assert not bad.ok and "step_length = 5.0 is not valid" in bad.reason
    assert np.all(bad.scaled_inequalities == -1.0)


def test_the_kernels_layout_is_the_registry_s():
    from bipedknee.gait.kernels.layout import MARGIN_GROUPS, SETTINGS, Dense, Group, Setting

    assert MARGIN_GROUPS == constraints.NAMES
    assert [g.name.lower() for g in Group] == list(constraints.NAMES)
    assert SETTINGS == constraints.SETTINGS
    assert [s.name.lower() for s in Setting] == list(constraints.SETTINGS)
    start = 0
    for name, width in constraints.PATH_QUANTITIES.items():
        assert Dense[name.upper()] == start, name
        start += width
    assert Dense.WIDTH == start
    problem = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(min_f_q1=0.2, max_delta=0.9))
    settings = problem.evaluator.constants(problem.options.nodes).margins[1]
    assert settings[Setting.MIN_F_Q1] == 0.2 and settings[Setting.MAX_DELTA] == 0.9
    assert settings[Setting.SPEED] == 1.0 and settings[Setting.CLEARANCE] == 0.03


def test_the_cache_key_covers_the_registry(monkeypatch):
    """The kernels read the registry's guards and enumerations as compile-time constants: a
    change of either is a new key (a new folder of compiled kernels)."""
    from bipedknee.gait.kernels import _jit

    key = _jit.source_key()
    try:
        _jit.source_key.cache_clear()
        monkeypatch.setitem(constraints.GUARDS, "F_FLOOR", 2e-3)
        assert _jit.source_key() != key
        monkeypatch.undo()
        _jit.source_key.cache_clear()
        assert _jit.source_key() == key
    finally:
        _jit.source_key.cache_clear()
        assert _jit.source_key() == key
