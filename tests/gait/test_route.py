"""The one evaluation route (bipedknee.evaluation): each step reports its own status, and a batch
equals its steps evaluated one by one, whatever the other steps of the batch."""

import numpy as np
import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait import kernels
from bipedknee.gait.kernels.layout import Status
from bipedknee.gait.problem import GaitProblem

ROBOTS = ["revolute", "fourbar"]


def perturbed(problem: GaitProblem, count: int, seed: int, scale: float = 1.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    spread = scale * np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3, 0.3])[: problem.size]
    return problem.initial_guess() + spread * rng.standard_normal((count, problem.size))


def assert_same_steps(batch, alone, rtol=1e-12):
    """The same status and reason; the same values to rounding (the batch's matrix products
    run over more columns)."""
    assert len(batch) == len(alone)
    for a, b in zip(batch, alone):
        assert (a.ok, a.reason) == (b.ok, b.reason)
        np.testing.assert_array_equal(a.parameters, b.parameters)
        for x, y in (
            (a.cost, b.cost),
            (a.scaled_inequalities, b.scaled_inequalities),
            (a.scaled_equalities, b.scaled_equalities),
        ):
            np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol)


def statuses(problem: GaitProblem, P: np.ndarray) -> list[int]:
    """The status of each step after the first two fused kernels."""
    fast = problem.fast
    c = problem.evaluator.constants(problem.options.nodes)
    status, ends, index, X_end, J_end = kernels.lane_start(P, *c.start, np.empty((0, 2)), *c.angles)
    if (status == Status.OK).any():
        kernels.lane_path(status, ends, index, J_end, *fast.impact_calls(X_end), *c.path)
    return status.tolist()


def failing_rows(problem: GaitProblem) -> dict[int, np.ndarray]:
    """A parameter vector for each way a step can stop before its margins."""
    names = problem.parameter_names
    p = problem.initial_guess()
    cases = {}
    bad = p.copy()
    bad[names.index("q5_end")] = np.nan
    cases[Status.NOT_FINITE] = bad
    bad = p.copy()
    bad[names.index("step_length")] = 5.0
    cases[Status.UNREACHABLE] = bad
    bad = p.copy()
    bad[[names.index(n) for n in ("step_length", "theta1_end", "theta4_end")]] = [0.1, -0.05, -0.4]
    cases[Status.Q1_NOT_DECREASING] = bad  # a short step landing on a bent knee
    if problem.biped.is_closed_loop:
        cases[Status.KNEE_MAP_PATH] = problem.initial_guess(variant=4)  # swing knee past its stop
        bad = p.copy()  # outside the knee map, whose range is also the leg-shape interpolant's
        bad[names.index("theta4_end")] = problem.fast.maps[1].upper + 0.05
        cases[Status.LEG_TABLE] = bad
    return cases


@pytest.mark.parametrize("robot", ROBOTS)
def test_each_step_reports_its_own_status(robot):
    problem = GaitProblem(biped(robot), 1.0)
    good = perturbed(problem, 3, 1)
    cases = failing_rows(problem)
    P = np.vstack([good[0], *cases.values(), good[1:]])
    expected = [Status.OK, *cases, Status.OK, Status.OK]
    assert statuses(problem, P) == expected
    steps = problem.scaled_batch(P)
    alone = [GaitProblem(biped(robot), 1.0).scaled_batch(p[None])[0] for p in P]
    assert_same_steps(steps, alone)
    assert all(s.ok for s in (steps[0], steps[-2], steps[-1]))
    reasons = {code: s.reason for code, s in zip(expected[1:-2], steps[1:-2])}
    assert "non-finite parameters" in reasons[Status.NOT_FINITE]
    assert "step_length = 5.0 is not valid" in reasons[Status.UNREACHABLE]
    assert reasons[Status.Q1_NOT_DECREASING].startswith("q1 does not decrease")
    for code in (Status.KNEE_MAP_PATH, Status.LEG_TABLE):
        if code in reasons:
            assert "outside the interpolated range" in reasons[code]
    for s in steps[1:-2]:
        assert not s.ok and np.isfinite(s.scaled_inequalities).all()
    # a step that cannot be built violates every margin (-1 scaled), but for q1's decrease
    q1 = steps[1 + list(cases).index(Status.Q1_NOT_DECREASING)].scaled_inequalities
    assert q1[0] < 0 and np.all(q1[1:] == -1.0)
    # and the good steps of the batch are those of a batch without the others
    clean = problem.scaled_batch(np.vstack([good[0], good[1:]]) + 0.0)
    for a, b in zip(clean, [steps[0], steps[-2], steps[-1]]):
        np.testing.assert_allclose(a.scaled_inequalities, b.scaled_inequalities, rtol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_full_evaluations_report_each_step_as_the_optimiser_sees_it(robot):
    problem = GaitProblem(biped(robot), 1.0)
    cases = failing_rows(problem)
    P = np.vstack([problem.initial_guess(), *cases.values()])
    full = problem.evaluate_batch(P)
    scaled = GaitProblem(biped(robot), 1.0).scaled_batch(P)
    for ev, sc in zip(full, scaled):
        assert (ev.ok, ev.reason) == (sc.ok, sc.reason)
        np.testing.assert_allclose(ev.scaled_inequalities, sc.scaled_inequalities, rtol=1e-14)
    assert full[0].ok and full[0].zero_dynamics is not None
    assert all(ev.zero_dynamics is None for ev in full[1:])


def test_wide_perturbations_report_zero_dynamics_failures_per_step():
    # steps without a periodic orbit are evaluated with the others and flagged by the kernels
    problem = GaitProblem(biped("revolute"), 1.0)
    P = perturbed(problem, 40, 2, scale=4.0)
    steps = problem.scaled_batch(P)
    reasons = {s.reason.split(" (")[0] for s in steps if not s.ok}
    assert "no periodic orbit" in reasons, reasons
    alone = [GaitProblem(biped("revolute"), 1.0).scaled_batch(p[None])[0] for p in P]
    assert_same_steps(steps, alone)


def test_a_knee_outside_the_leg_shape_interpolant_uses_the_exact_kinematics():
    # the revolute knee's map has no range: outside the interpolant's the exact kinematics
    # decide whether the legs reach
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    names = problem.parameter_names
    lower = problem.fast.leg_table[1]
    p[names.index("theta1_end")] = lower - 0.5
    assert statuses(problem, p[None]) == [Status.LEG_TABLE]
    step = problem.scaled(p)
    assert not step.ok and "step_length = 0.4 is not valid" in step.reason
    # just outside: the legs reach, and the final configuration puts the swing foot at (d, 0)
    p[names.index("theta1_end")] = lower - 0.02
    assert statuses(problem, p[None]) == [Status.LEG_TABLE]
    ev = problem.evaluate(p)
    assert ev.zero_dynamics is not None, ev.reason
    assert ev.theta_end[0] == lower - 0.02
    foot = problem.biped.swing_foot(ev.theta_end, np.zeros(5), stance=problem.stance)[0]
    np.testing.assert_allclose(foot, [ev.step_length, 0.0], atol=1e-9)


def test_the_route_with_a_fixed_step_length():
    # the step length is no parameter then: the kernels read it from the options
    problem = GaitProblem(biped("fourbar"), 0.9, bk.GaitOptions(step_length=0.42))
    assert "step_length" not in problem.parameter_names
    P = perturbed(problem, 3, 5)
    steps = problem.scaled_batch(P)
    for s, p in zip(steps, P):
        ev = GaitProblem(biped("fourbar"), 0.9, bk.GaitOptions(step_length=0.42)).evaluate(p)
        assert ev.step_length == 0.42 and (ev.ok, ev.reason) == (s.ok, s.reason)
        np.testing.assert_allclose(ev.scaled_inequalities, s.scaled_inequalities, rtol=1e-12)


def test_equal_final_configurations_share_one_impact():
    problem = GaitProblem(biped("fourbar"), 1.0)
    p = problem.initial_guess()
    P = np.vstack([p, p, p + 1e-3, p])
    P[1, problem.parameter_names.index("slope1_end")] += 0.1  # same end configuration
    c = problem.evaluator.constants(problem.options.nodes)
    status, _, index, X, _ = kernels.lane_start(P, *c.start, np.empty((0, 2)), *c.angles)
    assert status.tolist() == [0, 0, 0, 0] and index.tolist() == [0, 0, 1, 0] and len(X) == 2


def test_a_threshold_option_moves_its_margin_by_its_change():
    # each additive threshold shifts its own group's margins by its change, and no other group's
    base = GaitProblem(biped("fourbar"), 1.0)
    p = base.initial_guess()
    ev = base.evaluate(p)
    for option, group, change in (
        ("min_f_q1", "f_positive", 0.05),
        ("min_post_impact_rate", "post_impact_rate", 0.01),
        ("min_liftoff_speed", "rear_foot_liftoff", 0.002),
    ):
        default = getattr(bk.GaitOptions(), option)
        moved = GaitProblem(
            biped("fourbar"), 1.0, bk.GaitOptions(**{option: default + change})
        ).evaluate(p)
        np.testing.assert_allclose(
            moved.margins[group], ev.margins[group] - change, rtol=0, atol=1e-12
        )
        for name in ev.margins:
            if name != group:
                np.testing.assert_array_equal(moved.margins[name], ev.margins[name])
