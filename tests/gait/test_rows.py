"""The inequality rows SLSQP is handed (``GaitOptions.row_interval``,
:meth:`GaitProblem.optimizer_rows <bipedknee.gait.problem.GaitProblem.optimizer_rows>` and the
SLSQP route of :mod:`bipedknee.gait.search`): every margin by default; with an interval, the
minima of runs of check points, checked here against the row itself, cut by hand per group and
joint, and the gait they reach against the one every margin gives."""

from __future__ import annotations

import numpy as np
import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait import constraints
from bipedknee.gait.options import MAX_CHECK_POINTS
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.search import solve_problem


def _points(problem: GaitProblem, seed: int = 0) -> list[np.ndarray]:
    """The default guess and two points about it, each strictly inside the box."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(problem.bounds()).T
    p = problem.initial_guess()
    return [p] + [np.clip(p + 0.05 * rng.standard_normal(p.size), lo, hi) for _ in range(2)]


def test_every_margin_is_handed_by_default():
    problem = GaitProblem(biped("revolute"), 1.0)
    assert problem.options.row_interval == 0
    p = problem.initial_guess()
    np.testing.assert_array_equal(problem.optimizer_rows(p), np.arange(problem.layout.inequalities))
    np.testing.assert_array_equal(problem.optimizer_inequalities(p), problem.inequalities(p))
    np.testing.assert_array_equal(
        problem.optimizer_inequality_jacobian(p), problem.inequality_jacobian(p)
    )


@pytest.mark.parametrize("interval", [1, 7, 16, 161])
def test_the_rows_are_the_minima_of_each_curves_runs_of_check_points(interval):
    """Cut by hand: a group of one margin per point is one curve, the joints' groups (4 margins
    per point, point-major) four; every run of ``interval`` points of a curve gives its minimum,
    a boundary group every margin."""
    problem = GaitProblem(biped("fourbar"), 1.0, bk.GaitOptions(row_interval=interval))
    m = problem.options.check_points
    for p in _points(problem):
        row = problem.inequalities(p)
        expected = []
        for name, margins in constraints.layout(problem.options, m).split(row).items():
            if constraints.group(name).kind != "ineq":
                continue
            start = problem.layout.slices()[name].start
            if margins.size in (1, 2):  # the boundary groups
                expected += list(range(start, start + margins.size))
                continue
            width = 4 if margins.size == 4 * m else 1
            assert margins.size in (m, m - 2, 4 * m)
            for j in range(width):
                curve = margins[j::width]
                for first in range(0, curve.size, interval):
                    k = first + int(np.argmin(curve[first : first + interval]))
                    expected.append(start + j + width * k)
        rows = problem.optimizer_rows(p)
        np.testing.assert_array_equal(rows, np.sort(expected))
        handed = problem.optimizer_inequalities(p)
        np.testing.assert_array_equal(handed, row[rows])
        # the rows are satisfied exactly when every margin is: their minimum is the row's
        assert handed.min() == row.min()
        np.testing.assert_array_equal(
            problem.optimizer_inequality_jacobian(p), problem.inequality_jacobian(p)[rows]
        )
    curves = 1 + 1 + 1 + 1 + 4 + 4  # f, q1 rate, friction, clearance, 4 joints, 4 motors
    blocks = 3 * -(-m // interval) + -(-(m - 2) // interval) + 8 * -(-m // interval)
    boundary = 6  # step angle, post-impact rate, 2 impulse cone margins, lift-off, landing
    assert curves == 12 and rows.size == blocks + boundary


def test_the_interval_is_checked():
    for bad in (-1, 2.5, True, MAX_CHECK_POINTS + 1):
        with pytest.raises(bk.InvalidInput) as info:
            bk.GaitOptions(row_interval=bad)
        assert info.value.name == "row_interval"


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_the_minima_reach_the_cubic_optimum_of_every_margin(robot):
    """The cubic gait at 1.0 m/s from the default start, handed the minima of 8 check points
    against every margin: the same C_W within 1e-4 (measured 0.4-1.7e-6), feasible on every
    margin, and the gait it builds passes the oracle. Step length and delta are not pinned
    tighter than 1e-3 (measured 1.9-3.3e-4 and 0.4-0.8e-4): the optimum is flat along them, and
    SLSQP's ftol (``tolerance``) stops the two runs at different points of it."""
    full = GaitProblem(biped(robot), 1.0)
    reduced = GaitProblem(biped(robot), 1.0, bk.GaitOptions(row_interval=8))
    a, b = solve_problem(full), solve_problem(reduced)
    assert a.feasible and b.feasible
    assert reduced.violation(b.parameters) <= reduced.options.feasibility_tolerance
    ea = full.evaluate(a.parameters, nodes=81)
    eb = reduced.evaluate(b.parameters, nodes=81)
    assert eb.cost == pytest.approx(ea.cost, rel=1e-4)
    assert eb.step_length == pytest.approx(ea.step_length, rel=1e-3)
    assert eb.delta == pytest.approx(ea.delta, rel=1e-3)
    gait = bk.optimize_gait(biped(robot), 1.0, row_interval=8)
    assert gait.cost == pytest.approx(ea.cost, rel=1e-4)
    assert gait.check(biped(robot)).ok


def test_a_reduced_run_that_fails_is_run_again_with_every_margin(monkeypatch):
    """A reduced run that ends short of an optimum is replaced by the run with every margin from
    the same start: the route then gives that run's point, bit for bit."""
    from bipedknee.gait import search

    problem = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(row_interval=8))
    x0 = problem.initial_guess()
    calls = []
    real = search._slsqp

    def failing(pr, x, iterations, reduced):
        calls.append(reduced)
        result = real(pr, x, iterations, reduced)
        if reduced:
            result.success, result.status = False, 9
        return result

    monkeypatch.setattr(search, "_slsqp", failing)
    result = search._minimize(problem, x0, "SLSQP", 100)
    assert calls == [True, False]
    full = real(GaitProblem(biped("revolute"), 1.0), x0, 100, reduced=False)
    np.testing.assert_array_equal(result.x, full.x)
