"""The gait families in the study, the design search and the robustness run: what a gait hands
on as a warm start for either family, the claims of free-trajectory gaits, and the claims at
the free-trajectory limit beside the cubic's in the study's report."""

from __future__ import annotations

import json
import math
from functools import cache

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.exceptions import InvalidInput, StudyError
from bipedknee.gait import collocation, free, warm_start
from bipedknee.gait.options import GaitOptions
from bipedknee.study import backing, claims, limit, report
from bipedknee.study.runner import read_table, run_study


@cache
def motion_gait(robot: str = "revolute") -> bk.Gait:
    """A gait of the free family built from the cubic gait's motion at 1.0 m/s without a solve
    (the decision vector of its samples on the default mesh, integrated per interval): a free
    gait's file and record, at the cost of one integration."""
    problem = collocation.FreeGaitProblem(biped(robot), 1.0, GaitOptions(family="free"))
    z = free.initial_guess(problem, gait(robot))
    solution = free.FreeSolution(z, problem.collocated_cost(z), 0.0, 0.0, 0, "", 0, 0.0)
    return free.build_free_gait(problem, solution, gait(robot))


def free_problem(speed: float, intervals: int = 20, robot: str = "revolute"):
    options = GaitOptions(family="free", free_intervals=intervals)
    return collocation.FreeGaitProblem(biped(robot), speed, options)


# ------------------------------------------------------------------------ warm starts
def test_a_virtual_gait_hands_on_its_parameters():
    g = gait("revolute")
    start = warm_start.warm_start(g)
    assert start == list(g.metrics["parameters"].values())
    assert warm_start.warm_parameters(g) == start
    assert warm_start.virtual_part(start) is start  # unchanged for a virtual search


def test_a_free_gait_hands_on_its_mesh_and_its_virtual_start():
    g = motion_gait()
    assert g.family == "free" and g.delta is None
    start = warm_start.warm_start(g)
    assert warm_start.is_free_start(start)
    json.dumps(start)  # JSON-ready (a design row, a process pool)
    mesh = g.metrics["free_trajectory"]["mesh"]
    np.testing.assert_array_equal(start["mesh"]["q"], mesh["q"])
    assert start["period"] == g.period and start["step_length"] == g.step_length
    # the virtual-constraint gait it started from: what a virtual search takes of it
    expected = dict(gait("revolute").metrics["parameters"])
    assert start["parameters"] == expected
    assert warm_start.virtual_part(start) == expected
    assert warm_start.warm_parameters(g) == list(expected.values())


def test_carried_to_its_own_speed_and_mesh_a_free_start_is_its_decision_vector():
    """At the gait's own speed (T = d / v = T') on a mesh of as many intervals, the carried
    mesh is the recorded one at every point."""
    g = motion_gait()
    start = warm_start.free_start(warm_start.warm_start(g))
    p = free_problem(g.speed)
    z = warm_start.carried_mesh(p, start)
    u = p.unpack(z)
    np.testing.assert_allclose(u["period"], g.period, rtol=1e-12)
    np.testing.assert_allclose(u["theta"], start["q"], atol=1e-12)
    np.testing.assert_allclose(u["dtheta"], start["dq"], atol=1e-9)
    np.testing.assert_allclose(u["torque"], start["torque"], atol=1e-9)


def test_carried_to_another_speed_the_step_is_kept_and_the_rates_scale():
    """The step length d and the joint paths in normalised time are kept: T = d / v, the rates
    scale by v / v', the torques are kept, the speed row d / T - v vanishes, and on a finer
    mesh the paths are the Hermite interpolation of the recorded points."""
    g = motion_gait()
    start = warm_start.free_start(warm_start.warm_start(g))
    p = free_problem(1.2)
    u = p.unpack(warm_start.carried_mesh(p, start))
    np.testing.assert_allclose(u["period"], g.step_length / 1.2, rtol=1e-12)
    np.testing.assert_allclose(u["dtheta"], np.asarray(start["dq"]) * 1.2 / g.speed, atol=1e-9)
    np.testing.assert_allclose(u["torque"], start["torque"], atol=1e-9)
    d = p.step_length(warm_start.carried_mesh(p, start))
    np.testing.assert_allclose(d / u["period"], 1.2, rtol=1e-9)
    fine = free_problem(1.2, intervals=40)
    v = fine.unpack(warm_start.carried_mesh(fine, start))
    np.testing.assert_allclose(v["theta"][::2], start["q"], atol=1e-12)  # the old points
    # between them, the motion the record came from (the cubic gait's samples, in normalised
    # time) to the interpolation's error on 40 intervals
    cubic = gait("revolute").samples
    s = fine.mesh.fractions[1::2]
    expected = np.array([np.interp(s, cubic.t / cubic.t[-1], q) for q in cubic.q.T]).T
    assert np.max(np.abs(v["theta"][1::2] - expected)) < 2e-3


@pytest.mark.parametrize(
    ("part", "value"),
    [("mesh", None), ("t", [0.0, 1.0]), ("q", [[0.0] * 5] * 3), ("period", -1.0)],
)
def test_a_bad_free_start_is_refused_naming_its_part(part, value):
    start = warm_start.warm_start(motion_gait())
    if part in ("t", "q"):
        start["mesh"][part] = value
    else:
        start[part] = value
    with pytest.raises(InvalidInput, match=part):
        warm_start.free_start(start)
    with pytest.raises(InvalidInput, match=part):
        bk.optimize_gait(biped("revolute"), 1.0, x0=start, family="free")


def test_a_virtual_problem_started_from_a_free_gait_takes_its_virtual_start():
    """optimize_gait of the virtual family given a free gait's record starts from the
    parameters it recorded: the gait found is the cubic optimum it started from."""
    g = bk.optimize_gait(
        biped("revolute"), 1.0, x0=warm_start.warm_start(motion_gait()), restarts=0
    )
    assert g.metrics["start"] == "warm"
    np.testing.assert_allclose(g.cost, gait("revolute").cost, rtol=1e-4)


# ------------------------------------------------------------------------ claims and rows
def _rows(delta=None):
    rows = []
    for robot, cost in (("revolute", 30.0), ("fourbar", 31.0)):
        for speed in (0.6, 1.0):
            rows.append({"robot": robot, "speed": speed, "status": "ok", "feasible": True,
                         "probe": False, "cost": cost * speed, "delta": delta,
                         "step_length": 0.4, "delta_h": 0.01, "impulse_norm": 20.0,
                         "energy_stance_knee": 1.0, "psi_stance_knee": 0.3,
                         "psi_stance_hip": 0.2})  # fmt: skip
    return rows


def test_the_stability_claim_is_not_defined_for_free_gaits():
    found = {c.key: c for c in claims.evaluate_claims(_rows(), family="free")}
    assert found["stability"].verdict == "untested"
    assert found["stability"].evidence.startswith("not defined for free gaits")
    assert found["cost"].verdict == "does not hold"  # the other claims as for any gait
    # told by the gaits themselves
    free_gaits = {"revolute": motion_gait(), "fourbar": motion_gait()}
    inferred = {c.key: c for c in claims.evaluate_claims(_rows(), gaits=free_gaits)}
    assert inferred["stability"].evidence == claims.NOT_DEFINED
    virtual = {c.key: c for c in claims.evaluate_claims(_rows())}
    assert virtual["stability"].evidence.startswith("untested: no main-range speed")


def test_a_free_gait_s_missing_delta_backs_its_row():
    """A free gait has no delta (None); its row holds None (NaN once read back): the same
    missing number, not a disagreement."""
    assert backing._close(None, None) and backing._close(math.nan, None)
    assert not backing._close(0.9, None) and not backing._close(None, 0.9)
    numbers = backing.gait_numbers(motion_gait())
    assert numbers["delta"] is None


# ------------------------------------------------------------------------ the limit
def test_the_limit_s_arguments_are_checked_before_anything_is_written(tmp_path):
    assert limit.limit_speeds(None) == limit.limit_speeds([]) == limit.LIMIT_SPEEDS
    assert limit.limit_speeds([1.4, 0.6, 0.6]) == (0.6, 1.4)
    for bad in (["x"], [0.0], [math.inf], list(np.linspace(0.1, 2, 17))):
        with pytest.raises(InvalidInput, match="limit_speeds"):
            run_study(out=tmp_path / "a", limit_speeds=bad, progress=False)
    with pytest.raises(InvalidInput, match="limit_design"):
        run_study(out=tmp_path / "b", limit_design=tmp_path, progress=False)
    with pytest.raises(StudyError, match="best_design.json"):
        run_study(out=tmp_path / "c", limit_speeds=(), limit_design=tmp_path, progress=False)
    assert not any((tmp_path / name).exists() for name in "abc")


def test_the_report_shows_the_verdicts_at_the_limit_beside_the_cubic_s(tmp_path):
    cubic = claims.evaluate_claims(_rows(delta=0.9))
    cheaper = [dict(r, cost=r["cost"] * (0.9 if r["robot"] == "fourbar" else 1.0)) for r in _rows()]
    at_limit = claims.evaluate_claims(cheaper, family="free")
    s = limit.LimitSet(
        "reconstruction", (0.6, 1.0), tuple(cubic), tuple(at_limit), "limit/free", (), 4,
        costs={"revolute": {0.6: (18.0, 12.0)}},
    )  # fmt: skip
    assert s.changed() == ["cost"]  # delta is not defined at the limit: no verdict to change
    md, _ = report.write_report(tmp_path, _rows(0.9), {}, {}, cubic, {}, limit=[s])
    text = md.read_text()
    assert "## At the free-trajectory limit" in text
    assert "1 of the 6 verdicts defined for free gaits changes at the limit (cost)" in text
    assert "changes: does not hold to holds" in text
    assert "not defined for free gaits" in text
    # C_W of both families: 18 / 12 - 1 = +50 %, 1 - 12 / 18 = 33.3 %
    assert "| revolute | 0.60 | 18.00 | 12.00 | +50.0 % | 33.3 % |" in text
    assert text.index("At the free-trajectory limit") < text.index("## Figures")


def test_the_limit_of_a_free_study_or_of_a_folder_without_one_is_nothing(tmp_path):
    assert limit.limit_sets(tmp_path, _rows(), {}) == []
    (tmp_path / limit.LIMIT_FOLDER).mkdir()
    assert limit.limit_sets(tmp_path, _rows(), {"family": "free"}) == []
    assert limit.limit_sets(tmp_path, _rows(), {}) == []  # no study inside


# ------------------------------------------------------------------------ end to end
@pytest.mark.slow
def test_a_study_of_free_gaits_end_to_end(tmp_path):
    """Two speeds of the free family: the second point starts from the first's free gait too
    (both starts recorded), each free gait costs at most the virtual-constraint gait it started
    from, the table holds no delta, the report says delta is not defined and every row is
    backed by the oracle; a rerun computes nothing."""
    out = tmp_path / "free"
    kwargs = dict(robots=("revolute",), speeds=(1.0, 1.1), out=out, workers=1, probe=False,
                  sweeps=False, progress=False, family="free")  # fmt: skip
    result = run_study(**kwargs)
    assert [r["status"] for r in result.rows] == ["ok", "ok"], [r["reason"] for r in result.rows]
    gaits = {r["speed"]: bk.Gait.load(out / r["gait_file"]) for r in result.rows}
    for g in gaits.values():
        assert g.family == "free" and g.delta is None
        assert g.check(biped("revolute")).ok
        assert g.cost <= g.metrics["free_trajectory"]["warm_start_cost"] * (1 + 1e-9)
    # the chain walks up from 1.0 m/s: 1.1 m/s starts from 1.0's free gait too
    assert set(gaits[1.0].metrics["free_trajectory"]["start_costs"]) == {warm_start.VIRTUAL_START}
    assert set(gaits[1.1].metrics["free_trajectory"]["start_costs"]) == {
        warm_start.VIRTUAL_START,
        warm_start.NEIGHBOUR_START,
    }
    assert gaits[1.1].metrics["start"] in (warm_start.VIRTUAL_START, warm_start.NEIGHBOUR_START)
    table = read_table(out)
    assert all(r["delta"] is None for r in table)
    text = (out / "report.md").read_text()
    assert "not defined for free gaits" in text and "Not reported" not in text
    again = run_study(**kwargs)
    assert again.computed == 0


@pytest.mark.slow
def test_a_study_at_bezier_degree_8_end_to_end(tmp_path):
    """Degree 8 along its chain at two speeds: every gait of degree 8 passes its check, its
    chain's costs do not rise with the degree, and the study's chain warm-starts its second
    point from the first's degree-8 gait."""
    out = tmp_path / "b8"
    result = run_study(robots=("revolute",), speeds=(1.0, 1.1), out=out, workers=1,
                       probe=False, sweeps=False, progress=False, bezier_degree=8)  # fmt: skip
    assert [r["status"] for r in result.rows] == ["ok", "ok"], [r["reason"] for r in result.rows]
    for r in result.rows:
        g = bk.Gait.load(out / r["gait_file"])
        if r["speed"] == 1.1:  # the chain's second point: from 1.0 m/s's degree-8 gait too
            assert "warm" in g.metrics["search"]["start_costs"]
        assert g.virtual_constraints.degree == 8 and g.check(biped("revolute")).ok
        chain = g.metrics["chain"]
        assert [c["degree"] for c in chain] == [3, 4, 5, 6, 7]
        costs = [c["cost"] for c in chain] + [g.cost]
        assert all(b <= a * (1 + 1e-9) for a, b in zip(costs, costs[1:]))


@pytest.mark.slow
def test_a_design_search_of_free_gaits_end_to_end(tmp_path):
    """A small design search in the free family: the reference study's free gaits start each
    design's (as the virtual-constraint gaits they started from), every scored design's gait is
    a free gait that passes its check, and a rerun resumes every row (delta is None)."""
    from bipedknee.study.design import design_knee, read_design_table

    small = dict(speeds=(1.0,), designs=16, refine=0, seed=1, study=False, progress=False,
                 reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
                 workers=1, family="free")  # fmt: skip
    result = design_knee(out=tmp_path, **small)
    assert result.best is not None
    scored = [r for r in read_design_table(tmp_path) if r["status"] == "ok"]
    assert scored
    for r in scored:
        g = bk.Gait.load(tmp_path / r["gait_1"])
        assert g.family == "free" and g.delta is None and g.check(g.load_robot()).ok
        assert r["start_1"] in ("reconstruction", "single-axis")
    again = design_knee(out=tmp_path, **small)
    assert again.computed == 0


@pytest.mark.slow
def test_a_robustness_run_of_free_gaits_end_to_end(tmp_path):
    """The baseline variant in the free family at one speed: the matrix holds the claims of
    free gaits, the stability cell untested (delta is not defined), the others decided."""
    from bipedknee.study.robustness import default_variants, run_robustness

    baseline = default_variants()[0]
    result = run_robustness(out=tmp_path, variants=(baseline,), speeds=(1.0,), workers=1,
                            sweeps=False, progress=False, family="free")  # fmt: skip
    cells = result.matrix.cells
    assert cells[("stability", baseline.name)].verdict == "untested"
    assert cells[("cost", baseline.name)].verdict in ("holds", "does not hold")
    text = (tmp_path / "report.md").read_text()
    assert "stability" in text


@pytest.mark.slow
def test_the_default_study_s_report_with_the_limit(tmp_path):
    """A one-speed study with the limit at that speed: the report's limit section holds each
    claim's two verdicts and the C_W of both families, read from the limit's own study
    (``limit/free``), whose gaits pass their check and cost less than the study's cubic."""
    result = run_study(robots=("revolute", "fourbar"), speeds=(1.0,), out=tmp_path, workers=1,
                       probe=False, sweeps=False, progress=False, limit_speeds=(1.0,))  # fmt: skip
    cubic = {r["robot"]: r["cost"] for r in result.rows}
    free_rows = read_table(tmp_path / "limit" / "free")
    assert {r["robot"] for r in free_rows if r["status"] == "ok"} == {"revolute", "fourbar"}
    for r in free_rows:
        assert r["cost"] <= cubic[r["robot"]] and r["delta"] is None
        assert (
            bk.Gait.load(tmp_path / "limit" / "free" / r["gait_file"]).check(biped(r["robot"])).ok
        )
    text = (tmp_path / "report.md").read_text()
    assert "## At the free-trajectory limit" in text and "The reconstruction:" in text
    for r in free_rows:
        saved = 100 * (1 - r["cost"] / cubic[r["robot"]])
        assert f"| {r['robot']} | 1.00 | {cubic[r['robot']]:.2f} | {r['cost']:.2f} |" in text
        assert f"{saved:.1f} % |" in text
    [s] = limit.limit_sets(tmp_path, result.rows, {})
    assert s.speeds == (1.0,) and s.checked == 2 and not s.unbacked


def test_the_command_line_takes_the_limit(tmp_path, capsys):
    from bipedknee.cli import build_parser, main

    assert build_parser().parse_args(["study"]).free_limit is None
    assert build_parser().parse_args(["study", "--free-limit"]).free_limit == []
    args = build_parser().parse_args(["study", "--free-limit", "0.8", "1.2", "--limit-design", "d"])
    assert args.free_limit == [0.8, 1.2] and args.limit_design == "d"
    out = tmp_path / "never"
    assert main(["study", "--limit-design", str(tmp_path), "--out", str(out), "--quiet"]) == 2
    assert "limit_design" in capsys.readouterr().err and not out.exists()
