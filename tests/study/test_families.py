"""The gait families end to end in the study, the design search and the robustness run
(``family="free"``, ``bezier_degree=8``)."""

from __future__ import annotations

import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait import warm_start
from bipedknee.study import limit
from bipedknee.study.runner import read_table, run_study

#: The free family on one IPOPT solve of the default 20 intervals: these tests hold the study's,
#: the design search's and the robustness run's plumbing of a family, not the free gait's
#: convergence (its continuation and refinement are held by tests/gait/test_free.py).
ONE_SOLVE = {"free_refine": False, "free_weight_continuation": False}


# ------------------------------------------------------------------------ end to end
@pytest.mark.slow
def test_a_study_of_free_gaits_end_to_end(tmp_path):
    """Two speeds of the free family: the second point starts from the first's free gait too
    (both starts recorded), each free gait costs at most the virtual-constraint gait it started
    from, the table holds no delta, the report says delta is not defined and every row is
    backed by the oracle; a rerun computes nothing."""
    out = tmp_path / "free"
    kwargs = dict(robots=("revolute",), speeds=(1.0, 1.1), out=out, workers=1, probe=False,
                  sweeps=False, progress=False, family="free", **ONE_SOLVE)  # fmt: skip
    result = run_study(free_limit=False, **kwargs)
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
    again = run_study(free_limit=False, **kwargs)
    assert again.computed == 0


@pytest.mark.slow
def test_a_study_at_bezier_degree_8_end_to_end(tmp_path):
    """Degree 8 along its chain at two speeds: every gait of degree 8 passes its check, its
    chain's costs do not rise with the degree, and the study's chain warm-starts its second
    point from the first's degree-8 gait."""
    out = tmp_path / "b8"
    result = run_study(free_limit=False, robots=("revolute",), speeds=(1.0, 1.1), out=out, workers=1,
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
                 workers=1, family="free", **ONE_SOLVE)  # fmt: skip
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
                            sweeps=False, progress=False, family="free", **ONE_SOLVE)  # fmt: skip
    cells = result.matrix.cells
    assert cells[("stability", baseline.name)].verdict == "untested"
    assert cells[("cost", baseline.name)].verdict in ("holds", "does not hold")
    text = (tmp_path / "report.md").read_text()
    assert "stability" in text


@pytest.mark.slow
def test_the_default_study_s_report_with_the_limit(tmp_path):
    """A one-speed study with the limit at that speed: the report's limit section holds each
    claim's two verdicts and the C_W of both families, read from the limit's own study
    (``limit/free``), whose gaits pass their check and cost less than the study's cubic; the
    shipped best design's set beside it (tests/study/test_limit.py holds that set)."""
    result = run_study(robots=("revolute", "fourbar"), speeds=(1.0,), out=tmp_path, workers=1,
                       probe=False, sweeps=False, progress=False, limit_speeds=(1.0,),
                       **ONE_SOLVE)  # fmt: skip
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
    s, best = limit.limit_sets(tmp_path, result.rows, ONE_SOLVE)
    assert s.speeds == (1.0,) and s.checked == 2 and not s.unbacked
    assert best.name == "best design" and best.costs["revolute"] == s.costs["revolute"]
