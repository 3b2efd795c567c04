"""The gait problem (:mod:`bipedknee.gait.problem`): its parameters and bounds, the initial guess by
hand, the inverse geometric model against forward kinematics, the scaled objective, the
finite-difference gradients against central differences, and its input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait import constraints
from bipedknee.gait.problem import BEZIER_OFFSET_BOUND, PARAMETER_NAMES, GaitProblem


def test_a_problem_refuses_a_robot_name_and_a_bad_speed():
    with pytest.raises(bk.InvalidInput) as info:
        GaitProblem("revolute", 1.0)
    assert info.value.name == "robot"
    for speed in (0.0, -1.0, float("nan")):
        with pytest.raises(bk.InvalidInput) as info:
            GaitProblem(biped("revolute"), speed)
        assert info.value.name == "speed"


def test_bad_parameter_vectors():
    problem = GaitProblem(biped("revolute"), 1.0)
    with pytest.raises(bk.InvalidInput) as info:
        problem.evaluate_batch(np.zeros((2, problem.size - 1)))
    assert info.value.name == "parameters"
    p = problem.initial_guess()
    q = p.copy()
    q[3] = np.nan
    evs = problem.evaluate_batch(np.vstack([p, q]))
    assert evs[0].ok and not evs[1].ok and "non-finite parameters" in evs[1].reason
    assert np.all(np.isfinite(evs[1].scaled_inequalities))
    alone = problem.evaluate(np.full(problem.size, np.inf))
    assert not alone.ok and "non-finite parameters" in alone.reason


def test_the_parameters_of_the_cubic_a_fixed_step_and_a_bezier_degree():
    """8 parameters for the cubic; 7 with the step length fixed; 4 (M - 3) offsets more for a
    Bezier degree M, each bounded by BEZIER_OFFSET_BOUND."""
    cubic = GaitProblem(biped("revolute"), 1.0)
    assert cubic.parameter_names == PARAMETER_NAMES and cubic.size == 8
    fixed = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(step_length=0.4))
    assert fixed.parameter_names == PARAMETER_NAMES[1:]
    bezier = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(bezier_degree=5))
    assert bezier.size == 8 + 4 * 2
    assert bezier.parameter_names[8:] == tuple(f"alpha{j}_{k}" for j in range(1, 5) for k in (2, 3))
    bounds = dict(zip(bezier.parameter_names, bezier.bounds()))
    assert bounds["alpha3_2"] == (-BEZIER_OFFSET_BOUND, BEZIER_OFFSET_BOUND)
    limits = biped("revolute").joint_limits()
    assert bounds["theta1_end"] == (limits.lower[0], limits.upper[0])
    np.testing.assert_array_equal(bezier.offsets(bezier.initial_guess()), np.zeros((4, 2)))


def test_the_initial_guess_by_hand():
    """At 1 m/s: d = 0.3 + 0.1 v = 0.4 m, q5 = -0.02 - 0.12 v = -0.14 rad; the restarts are
    deterministic perturbations inside the bounds."""
    problem = GaitProblem(biped("revolute"), 1.0)
    guess = dict(zip(problem.parameter_names, problem.initial_guess()))
    assert guess["step_length"] == pytest.approx(0.4)
    assert guess["q5_end"] == pytest.approx(-0.14)
    assert guess["slope4_end"] == -6.4
    fast = GaitProblem(biped("revolute"), 2.0)
    assert dict(zip(fast.parameter_names, fast.initial_guess()))["step_length"] == 0.45  # clip
    first, again = problem.initial_guess(1), problem.initial_guess(1)
    np.testing.assert_array_equal(first, again)
    assert np.max(np.abs(first - problem.initial_guess())) > 1e-3
    lo, hi = np.array(problem.bounds()).T
    for variant in range(6):
        p = problem.initial_guess(variant)
        assert np.all(p > lo) and np.all(p < hi)


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_the_inverse_geometric_model_puts_the_swing_foot_at_the_step(robot):
    """Forward kinematics of the final configuration: the swing foot at (d, 0), the knees and
    the trunk angle as asked (q5 from the vertical, positive backward)."""
    b = biped(robot)
    problem = GaitProblem(b, 1.0)
    d, knees, q5 = 0.43, np.array([-0.25, -0.1]), -0.12
    theta = problem.final_configuration(d, knees, q5)
    points = b.points(theta)
    np.testing.assert_allclose(points["right_foot"], [d, 0.0], atol=1e-12)
    np.testing.assert_allclose(points["left_foot"], [0.0, 0.0], atol=1e-12)
    assert (theta[0], theta[3]) == pytest.approx(tuple(knees), abs=1e-12)
    trunk = points["trunk_top"] - points["hip"]
    assert -math.atan2(trunk[0], trunk[1]) == pytest.approx(q5, abs=1e-12)
    with pytest.raises(bk.InvalidInput) as info:
        problem.final_configuration(2.5, knees, q5)  # longer than both legs
    assert info.value.name == "step_length" and "m" in str(info.value)


def test_the_objective_is_c_w_over_one_percent_of_the_weight():
    b = biped("revolute")
    problem = GaitProblem(b, 1.0)
    assert problem.cost_scale == pytest.approx(0.01 * 66.51 * 9.81, rel=1e-12)
    p = problem.initial_guess()
    step = problem.evaluate(p)
    assert step.ok
    assert problem.objective(p) == pytest.approx(step.cost / problem.cost_scale, rel=1e-12)
    assert problem.violation(p) == constraints.max_violation(
        problem.inequalities(p), problem.equalities(p)
    )


def test_the_gradient_agrees_with_central_differences():
    """The forward differences of the optimiser (relative steps of 1e-6) against central
    differences of 1e-4, on the objective and the speed equality."""
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    gradient = problem.objective_gradient(p)
    jacobian = problem.equality_jacobian(p)
    assert gradient.shape == (problem.size,) and jacobian.shape[1] == problem.size
    for i in range(problem.size):
        h = 1e-4 * max(1.0, abs(p[i]))
        e = np.zeros(problem.size)
        e[i] = h
        central = (problem.objective(p + e) - problem.objective(p - e)) / (2 * h)
        assert gradient[i] == pytest.approx(central, rel=2e-3, abs=2e-3), problem.parameter_names[i]
        eq = (problem.equalities(p + e) - problem.equalities(p - e)) / (2 * h)
        np.testing.assert_allclose(jacobian[:, i], eq, rtol=2e-3, atol=2e-3)


def test_the_specs_are_the_groups_of_the_options():
    problem = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(max_delta=0.9))
    names = [g.name for g in constraints.groups_of(problem.options)]
    assert list(problem.specs) == names
    assert problem.specs["speed"].kind == "eq"
    assert all(s.scale > 0 for s in problem.specs.values())
    summary = problem.describe()
    assert summary["parameters"] == list(problem.parameter_names)
    assert set(summary["constraints"]) == set(names)


def test_evaluations_are_cached_by_parameters_and_nodes():
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    first = problem.evaluate(p)
    assert problem.evaluate(p) is first and problem.evaluations == 1
    finer = problem.evaluate(p, nodes=24)
    assert finer is not first and problem.evaluations == 2
    assert finer.cost == pytest.approx(first.cost, rel=1e-3)
