"""The optimiser's fast lane (bipedknee.gait.lane) against the general route of the evaluation."""

import numpy as np
import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait import evaluation, kernels
from bipedknee.gait import lane as fastlane
from bipedknee.gait.problem import GaitProblem

ROBOTS = ["revolute", "fourbar"]


def perturbed(problem: GaitProblem, count: int, seed: int, scale: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    spread = scale * np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3, 0.3])[: problem.size]
    return problem.initial_guess() + spread * rng.standard_normal((count, problem.size))


def assert_same_steps(lane, general):
    assert len(lane) == len(general)
    for a, b in zip(lane, general):
        assert (a.ok, a.reason) == (b.ok, b.reason)
        np.testing.assert_array_equal(a.parameters, b.parameters)
        np.testing.assert_array_equal(a.cost, b.cost)  # bit for bit: the same kernels
        np.testing.assert_array_equal(a.scaled_inequalities, b.scaled_inequalities)
        np.testing.assert_array_equal(a.scaled_equalities, b.scaled_equalities)


def lane_status(problem: GaitProblem, P: np.ndarray) -> int:
    """Status of the lane's first kernel on P, or of its second one when the first is clean."""
    fast = problem.fast
    start, path, *_ = fastlane._constants(problem, problem.options.nodes)
    status, steps, index, X_end, J_end = kernels.lane_start(P, *start)
    if status:
        return status
    return kernels.lane_path(steps, index, J_end, *fast.impact_calls(X_end), *path)[0]


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_lane_equals_the_general_route_on_a_finite_difference_batch(robot):
    problem = GaitProblem(biped(robot), 1.0)
    p = problem.initial_guess()
    P = np.vstack([p, p + np.diag(1e-6 * np.maximum(1.0, np.abs(p))), perturbed(problem, 4, 1)])
    nodes = problem.options.nodes
    lane = fastlane.lane(problem, P, nodes)
    assert lane is not None, "a clean batch takes the lane"
    general = evaluation.scaled_steps(problem, P, nodes)
    assert_same_steps(lane, general)
    assert any(s.ok for s in lane)
    # and the problem's own view (the optimiser's) is the lane's
    assert_same_steps(GaitProblem(biped(robot), 1.0).scaled_batch(P), general)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_lane_reports_the_zero_dynamics_failures_as_the_general_route(robot):
    # wide perturbations: steps without a periodic orbit or violating constraints, which the
    # lane evaluates itself (the zero dynamics fail after its last Pinocchio call)
    problem = GaitProblem(biped(robot), 1.0)
    nodes = problem.options.nodes
    clean = [p for p in perturbed(problem, 60, 2, scale=4.0) if lane_status(problem, p[None]) == 0]
    P = np.array(clean)
    lane = fastlane.lane(problem, P, nodes)
    assert lane is not None
    assert_same_steps(lane, evaluation.scaled_steps(problem, P, nodes))
    reasons = {s.reason.split(" (")[0] for s in lane if not s.ok}
    assert "no periodic orbit" in reasons, reasons


def test_a_knee_outside_its_map_goes_the_general_route():
    problem = GaitProblem(biped("fourbar"), 1.0)
    nodes = problem.options.nodes
    P = problem.initial_guess(variant=4)[None]  # its swing knee passes its stop on the path
    assert lane_status(problem, P) == 4
    steps = fastlane.scaled_steps(problem, P, nodes)
    assert_same_steps(steps, evaluation.scaled_steps(problem, P, nodes))
    assert not steps[0].ok and "outside the interpolated range" in steps[0].reason


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_batch_the_lane_does_not_handle_goes_the_general_route(robot):
    problem = GaitProblem(biped(robot), 1.0)
    names = problem.parameter_names
    nodes = problem.options.nodes
    p = problem.initial_guess()
    cases = {}
    bad = p.copy()
    bad[0] = np.nan
    cases[1] = bad  # not finite
    bad = p.copy()
    bad[names.index("theta1_end")] = problem.fast._leg_table[1] - 0.5
    cases[2] = bad  # outside the leg-shape interpolant
    bad = p.copy()
    bad[names.index("step_length")] = 5.0
    cases[3] = bad  # the legs cannot reach
    bad = p.copy()
    bad[[names.index(n) for n in ("step_length", "theta1_end", "theta4_end")]] = [0.1, -0.05, -0.4]
    cases[6] = bad  # q1 does not decrease: a short step landing on a bent knee
    for code, row in cases.items():
        P = np.vstack([p, row])
        status = lane_status(problem, P)
        assert status == code, (code, kernels.LANE_STATUS.get(status))
        assert fastlane.lane(problem, P, nodes) is None
        steps = fastlane.scaled_steps(problem, P, nodes)
        assert_same_steps(steps, evaluation.scaled_steps(problem, P, nodes))
        assert steps[0].ok == evaluation.scaled_steps(problem, p[None], nodes)[0].ok
        assert not steps[1].ok and steps[1].reason


def test_the_lane_with_a_fixed_step_length():
    # the step length is no parameter then: the lane reads it from the options
    problem = GaitProblem(biped("fourbar"), 0.9, bk.GaitOptions(step_length=0.42))
    assert "step_length" not in problem.parameter_names
    P = perturbed(problem, 3, 5)
    lane = fastlane.lane(problem, P, problem.options.nodes)
    assert lane is not None
    assert_same_steps(lane, evaluation.scaled_steps(problem, P, problem.options.nodes))


def test_a_problem_without_the_fast_path_goes_the_general_route():
    problem = GaitProblem(biped("revolute"), 1.0, fast=False)
    P = problem.initial_guess()[None]
    assert_same_steps(fastlane.scaled_steps(problem, P, 8), evaluation.scaled_steps(problem, P, 8))
