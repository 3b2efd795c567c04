"""The solve as a result object and the global multi-start search, checked against the problem's own evaluation and hand-made cases."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.gait import solve
from bipedknee.gait.options import MAX_GLOBAL_STARTS
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import Solution, StartOutcome, distinct_optima, global_starts


@pytest.fixture(scope="module")
def local_solution(revolute):
    problem = GaitProblem(revolute, 1.0, bk.GaitOptions(restarts=1, restart_tolerance=0.0))
    return problem, solve.solve_problem(problem)


def test_the_solution_records_every_start_and_the_best(local_solution):
    problem, s = local_solution
    assert s.evaluations == problem.evaluations == sum(o.evaluations for o in s.starts)
    assert isinstance(s, Solution) and s.search == "local"
    assert [o.name for o in s.starts] == ["default", "restart1"]  # restart_tolerance 0: both
    best = min(s.starts, key=lambda o: (not o.final, o.cost))
    assert s.start == best.name and np.array_equal(s.parameters, best.parameters)
    assert s.result is best.result and np.array_equal(s.result.x, s.parameters)
    for o in s.starts:
        # each start's record against a fresh evaluation of its end point
        ev = problem.evaluate(o.parameters)
        assert o.cost == pytest.approx(ev.cost, rel=1e-12)
        assert o.violation == pytest.approx(problem.violation(o.parameters), abs=1e-15)
        assert o.feasible == (o.violation <= problem.options.feasibility_tolerance)
        assert o.iterations == int(o.result.nit) > 0
        assert o.evaluations > 0 and o.wall_time > 0
    assert s.feasible
    assert s.wall_time >= sum(o.wall_time for o in s.starts)


def test_the_solution_is_frozen_and_its_parameters_read_only(local_solution):
    _, s = local_solution
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.start = "other"
    with pytest.raises(ValueError):
        s.parameters[0] = 0.0


def test_the_gait_records_its_search(revolute):
    g = bk.optimize_gait(revolute, 1.0)
    search = g.metrics["search"]
    assert search["mode"] == "local" and search["starts"] >= 1
    assert search["distinct_optima"] >= 1
    assert search["optima_costs"][0] == pytest.approx(g.cost, rel=1e-4)  # 16 nodes against 81
    assert g.metrics["start"] == "default"
    again = bk.Gait.from_dict(g.to_dict())  # the record survives the gait file
    assert again.metrics["search"] == search
    line = (
        f"search           local, {search['starts']} starts, {search['distinct_optima']} distinct"
    )
    assert line in g.summary()


def _outcome(cost, parameters, feasible=True):
    p = np.asarray(parameters, dtype=float)
    return StartOutcome(
        name=f"c{cost}",
        start=p,
        parameters=p,
        cost=cost,
        violation=0.0 if feasible else 1.0,
        feasible=feasible,
        final=feasible,
        converged=True,
        status=0,
        iterations=1,
        evaluations=1,
        wall_time=0.0,
    )


def test_distinct_optima_by_hand():
    bounds = [(0.0, 2.0), (-1.0, 1.0)]  # widths 2 and 2
    outcomes = [
        _outcome(10.2, [1.0, 0.5]),
        _outcome(10.0, [0.0, 0.0]),
        _outcome(10.04, [0.1, 0.0]),  # 0.4 % above 10.0: the same optimum
        _outcome(12.0, [2.0, 1.0]),
        _outcome(5.0, [0.0, 0.0], feasible=False),  # cheaper, infeasible: not an optimum
        dataclasses.replace(_outcome(9.0, [0.0, 0.0]), converged=False),  # nor a cut-off run
    ]
    optima = distinct_optima(outcomes, bounds, 0.005)
    assert optima.count == 3
    assert optima.costs == (10.0, 10.2, 12.0) and optima.hits == (2, 1, 1)
    assert optima.cost_spread == pytest.approx(0.2)
    # from (0, 0): (1, 0.5) is (0.5, 0.25) box widths away, (2, 1) is (1, 0.5)
    assert optima.parameter_distance == pytest.approx(math.hypot(1.0, 0.5))
    # a tolerance of 2.5 % merges 10.2 into the first optimum, whose first cost anchors it
    assert distinct_optima(outcomes, bounds, 0.025).hits == (3, 1)
    none = distinct_optima(outcomes[-2:], bounds, 0.005)
    assert none.count == 0 and none.costs == () and math.isnan(none.cost_spread)


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_global_starts_are_the_buildable_points_of_a_seeded_sobol_sequence(robot, request):
    from scipy.stats import qmc

    biped = request.getfixturevalue(robot)
    problem = GaitProblem(biped, 0.6, bk.GaitOptions(search="global", global_starts=16))
    named, drawn = global_starts(problem)
    assert len(named) == 16 and drawn >= 16
    # the same points from SciPy directly: the starts are the first 16 at which a feasibility
    # phase has something to follow (the violations change with the parameters), in order
    lo, hi = np.array(problem.bounds()).T
    raw = qmc.scale(qmc.Sobol(problem.size, scramble=True, seed=0).random(drawn), lo, hi)
    raw = np.clip(raw, lo + 1e-6, hi - 1e-6)

    def violations(step):
        return np.concatenate([np.minimum(step.scaled_inequalities, 0), step.scaled_equalities])

    kept = [int(n.removeprefix("sobol")) for n, _ in named]
    for k in range(kept[-1] + 1):
        _, jacobian = problem.finite_differences(raw[k], violations)
        assert (k in kept) == bool(np.any(jacobian != 0)), k
    for k, (_, point) in zip(kept, named):
        np.testing.assert_array_equal(point, raw[k])
        assert np.all(point > lo) and np.all(point < hi)
    # spread over the whole box: every coordinate's starts cover most of its range
    unit = (np.array([p for _, p in named]) - lo) / (hi - lo)
    assert np.all(unit.max(axis=0) - unit.min(axis=0) > 0.5)
    again, _ = global_starts(problem)
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(named, again))
    other = GaitProblem(biped, 0.6, problem.options.with_changes(global_seed=1))
    assert not np.array_equal(global_starts(other)[0][0][1], named[0][1])


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("search", "everywhere"),
        ("search", 1),
        ("global_starts", 0),
        ("global_starts", MAX_GLOBAL_STARTS + 1),
        ("global_starts", 2.5),
        ("global_seed", -1),
        ("optima_tolerance", -0.1),
        ("optima_tolerance", float("nan")),
    ],
)
def test_search_options_are_checked(name, value):
    with pytest.raises(bk.InvalidInput) as info:
        bk.GaitOptions(**{name: value})
    assert info.value.name == name


def test_bad_solve_inputs(revolute):
    problem = GaitProblem(revolute, 1.0)
    with pytest.raises(bk.InvalidInput) as info:
        solve.solve_problem("revolute")
    assert info.value.name == "problem"
    with pytest.raises(bk.InvalidInput) as info:
        solve.solve_problem(problem, x0=np.ones(3))
    assert info.value.name == "x0"
    with pytest.raises(bk.InvalidInput) as info:
        solve.solve_problem(problem, x0=np.full(problem.size, np.nan))
    assert info.value.name == "x0"
    with pytest.raises(bk.InvalidInput) as info:
        solve.solve_problem(problem, executor="tcp://127.0.0.1:1")
    assert info.value.name == "executor"
    with pytest.raises(bk.InvalidInput) as info:  # optimize_gait: before solving
        bk.optimize_gait(revolute, 1.0, executor=4, search="global")
    assert info.value.name == "executor"


def test_an_executor_gives_the_same_global_search(revolute):
    options = bk.GaitOptions(search="global", global_starts=3)
    here = solve.solve_problem(GaitProblem(revolute, 1.0, options))
    with ThreadPoolExecutor(2) as pool:
        there = solve.solve_problem(GaitProblem(revolute, 1.0, options), executor=pool)
    assert [o.name for o in here.starts] == [o.name for o in there.starts]
    for a, b in zip(here.starts, there.starts):
        assert a.cost == b.cost and a.violation == b.violation
        np.testing.assert_array_equal(a.parameters, b.parameters)
    assert there.start == here.start and there.optima == here.optima
    # the workers' problems start with empty caches: a step cached here is evaluated again there
    assert there.evaluations == pytest.approx(here.evaluations, rel=0.01)


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
@pytest.mark.parametrize("speed", [0.6, 1.4])
def test_the_global_search_is_never_worse_than_the_local_one(robot, speed, request):
    biped = request.getfixturevalue(robot)
    local = bk.optimize_gait(biped, speed)
    glob = bk.optimize_gait(biped, speed, search="global", global_starts=8)
    assert glob.is_feasible()
    assert glob.cost <= local.cost * (1 + 1e-9)
    search = glob.metrics["search"]
    # the local starts, then the 8 Sobol starts
    assert search["mode"] == "global"
    assert search["starts"] == local.metrics["search"]["starts"] + 8
    # every converged feasible start is counted in exactly one optimum, the optima are distinct
    assert sum(search["optima_hits"]) == search["converged_feasible_starts"] >= 1
    assert search["converged_feasible_starts"] <= search["feasible_starts"]
    assert search["distinct_optima"] == len(search["optima_costs"]) <= sum(search["optima_hits"])
    costs = search["optima_costs"]
    assert costs == sorted(costs)
    assert all(b - a > search["optima_tolerance"] * a for a, b in zip(costs, costs[1:]))
    assert search["cost_spread"] == pytest.approx((costs[-1] - costs[0]) / costs[0])
    assert (search["parameter_distance"] > 0) == (len(costs) > 1)
    # the cheapest optimum is the gait (on the optimiser's nodes, before the output grid)
    assert costs[0] == pytest.approx(glob.cost, rel=1e-4)
    if (robot, speed) == ("revolute", 0.6):
        # measured: the local search stops at 27.27 J/m, the first Sobol start of
        # seed 0 reaches 26.43; two distinct optima, 3.2 % apart
        assert local.cost == pytest.approx(27.27, abs=0.01)
        assert glob.cost == pytest.approx(26.43, abs=0.01) and len(costs) >= 2


def test_a_process_pool_and_a_custom_robot_give_the_same_global_search(revolute):
    # the workers rebuild the robot from its record: here the URDF text of a non-built-in robot
    from concurrent.futures import ProcessPoolExecutor

    custom = bk.Biped.from_urdf(revolute.description.urdf, name="mine")
    options = bk.GaitOptions(search="global", global_starts=2)
    here = solve.solve_problem(GaitProblem(custom, 1.0, options))
    with ProcessPoolExecutor(2) as pool:
        there = solve.solve_problem(GaitProblem(custom, 1.0, options), executor=pool)
    assert [(o.name, o.cost, o.violation) for o in there.starts] == [
        (o.name, o.cost, o.violation) for o in here.starts
    ]
    assert there.start == here.start and there.optima == here.optima


@pytest.mark.slow
def test_a_dask_client_gives_the_same_global_search(revolute):
    distributed = pytest.importorskip("distributed")
    options = bk.GaitOptions(search="global", global_starts=2)
    here = solve.solve_problem(GaitProblem(revolute, 1.0, options))
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    with cluster, distributed.Client(cluster) as client:
        there = solve.solve_problem(GaitProblem(revolute, 1.0, options), executor=client)
    assert [(o.name, o.cost) for o in there.starts] == [(o.name, o.cost) for o in here.starts]
    assert there.start == here.start and there.optima == here.optima
