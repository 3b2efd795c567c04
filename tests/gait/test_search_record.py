"""The global search's starts kept in a gait and reused by a second solve of the same problem
(bipedknee.gait.search_record): the same optima and costs, without running the starts."""

import copy

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.exceptions import InvalidInput
from bipedknee.gait import search_record
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import _cost

ROBOTS = ["revolute", "fourbar"]
GLOBAL = dict(search="global", global_starts=6, check_points=41)


@pytest.fixture(scope="module", params=ROBOTS)
def searched(request):
    robot = request.param
    return robot, bk.optimize_gait(robot, 0.9, **GLOBAL)


def _search(gait):
    return gait.metrics["search"]


def test_a_second_solve_takes_the_starts_and_finds_the_same_gait(searched):
    robot, first = searched
    record = _search(first)["global_record"]
    assert record["key"] == search_record.problem_key(
        GaitProblem(bk.load_biped(robot), 0.9, bk.GaitOptions(**GLOBAL))
    )
    assert len(record["starts"]) == 6  # the buildable Sobol points, in their order
    assert all(s["name"].startswith("sobol") for s in record["starts"])
    again = bk.optimize_gait(robot, 0.9, reuse=first, **GLOBAL)
    fresh = bk.optimize_gait(robot, 0.9, **GLOBAL)
    assert _search(again)["reused_global_starts"] == len(record["starts"])
    assert _search(fresh)["reused_global_starts"] == 0
    for key in ("optima_costs", "optima_hits", "distinct_optima", "feasible_starts"):
        assert _search(again)[key] == _search(fresh)[key], key
    assert again.cost == fresh.cost and again.metrics["start"] == fresh.metrics["start"]
    assert again.metrics["parameters"] == fresh.metrics["parameters"]
    # the starts were not run: far fewer evaluations
    assert _search(again)["evaluations"] < 0.5 * _search(fresh)["evaluations"]
    # the record itself is passed on unchanged (a sweep's gait can be reused in turn)
    assert _search(again)["global_record"]["starts"] == record["starts"]


def test_the_local_starts_own_options_do_not_stop_the_reuse(searched):
    robot, first = searched
    again = bk.optimize_gait(robot, 0.9, reuse=first, restarts=2, **GLOBAL)
    assert _search(again)["reused_global_starts"] == len(_search(first)["global_record"]["starts"])


@pytest.mark.parametrize(
    "change", [dict(speed=0.95), dict(global_seed=1), dict(clearance=0.04), dict(search="local")]
)
def test_a_record_of_another_problem_is_ignored(searched, change):
    robot, first = searched
    options = {**GLOBAL, **change}
    speed = options.pop("speed", 0.9)
    other = bk.optimize_gait(robot, speed, reuse=first, **options)
    assert _search(other).get("reused_global_starts", 0) == 0


def test_a_record_is_data_checked_and_re_evaluated(searched):
    robot, first = searched
    problem = GaitProblem(bk.load_biped(robot), 0.9, bk.GaitOptions(**GLOBAL))
    record = _search(first)["global_record"]
    outcomes, draws = search_record.reuse(problem, record)
    assert draws == record["draws"] and len(outcomes) == len(record["starts"])
    # the end points' costs are evaluated, not read
    tampered = copy.deepcopy(record)
    lo, hi = np.array(problem.bounds()).T
    moved = np.clip(np.array(tampered["starts"][0]["parameters"]) * 1.01, lo, hi)
    tampered["starts"][0]["parameters"] = moved.tolist()
    outcomes, _ = search_record.reuse(problem, tampered)
    assert outcomes[0].cost == _cost(problem, moved)
    # malformed records are ignored (the starts then run)
    bad = []
    for mutate in (
        lambda r: r.update(version=2),
        lambda r: r.update(key="0" * 64),
        lambda r: r.update(draws=-1),
        lambda r: r.update(starts=[]),
        lambda r: r.update(starts=r["starts"] * 10),  # more than global_starts
        lambda r: r["starts"][0].update(parameters=[float("nan")] * problem.size),
        lambda r: r["starts"][0].update(parameters=r["starts"][0]["parameters"][:-1]),
        lambda r: r["starts"][0].update(parameters=(hi + 1.0).tolist()),  # outside the box
        lambda r: r["starts"][0].update(converged="yes"),
        lambda r: r["starts"][0].update(name="../../etc"),
        lambda r: r["starts"][1].update(name=r["starts"][0]["name"]),
        lambda r: r["starts"][0].update(status=2**40),
    ):
        broken = copy.deepcopy(record)
        mutate(broken)
        bad.append(search_record.reuse(problem, broken))
    assert bad == [None] * len(bad)
    assert search_record.reuse(problem, "not a record") is None


def test_reuse_must_be_a_gait_or_a_record():
    with pytest.raises(InvalidInput) as info:
        bk.optimize_gait("revolute", 0.9, reuse=42)
    assert info.value.value == 42


def test_the_record_survives_a_gait_file(searched, tmp_path):
    robot, first = searched
    loaded = bk.Gait.load(first.save(tmp_path / "g.json"))
    again = bk.optimize_gait(robot, 0.9, reuse=loaded, **GLOBAL)
    assert _search(again)["reused_global_starts"] == len(_search(first)["global_record"]["starts"])
    assert again.cost == bk.optimize_gait(robot, 0.9, **GLOBAL).cost
