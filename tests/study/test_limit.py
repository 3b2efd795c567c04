"""The claims of free-trajectory gaits and the claims at the free-trajectory limit beside the
cubic's in the study's report (:mod:`bipedknee.study.limit`)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _gaits import motion_gait

from bipedknee.exceptions import InvalidInput, StudyError
from bipedknee.study import backing, claims, limit, report
from bipedknee.study.runner import run_study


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
    # the opt-out takes no limit arguments, and is a bool
    with pytest.raises(InvalidInput, match="limit_design"):
        run_study(out=tmp_path / "b", free_limit=False, limit_design=tmp_path, progress=False)
    with pytest.raises(InvalidInput, match="limit_speeds"):
        run_study(out=tmp_path / "b", free_limit=False, limit_speeds=(1.0,), progress=False)
    with pytest.raises(InvalidInput, match="free_limit"):
        run_study(out=tmp_path / "b", free_limit="no", progress=False)
    with pytest.raises(StudyError, match="best_design.json"):
        run_study(out=tmp_path / "c", limit_design=tmp_path, progress=False)
    assert not any((tmp_path / name).exists() for name in "abc")


def test_the_limit_s_best_design_is_the_shipped_one_or_a_design_folder_s(tmp_path):
    from bipedknee.study.shipped_design import shipped_design

    shipped = shipped_design()
    plan = limit.check_limit(None, None)
    assert plan.speeds == limit.LIMIT_SPEEDS and plan.skipped is None
    assert plan.design.knee == "fourbar" and plan.design.arguments == shipped.arguments
    assert "default design search" in plan.design.source
    # a study without the designed robot has no best-design set
    assert limit.check_limit(None, None, robots=("revolute",)).design is None
    # a design folder's best design, its knee from its design.json
    (tmp_path / "best_design.json").write_text('{"thigh_pivot_b_x": 0.01}')
    folder = limit.check_limit((1.0,), tmp_path).design
    assert (folder.knee, dict(folder.arguments)) == ("fourbar", {"thigh_pivot_b_x": 0.01})
    (tmp_path / "design.json").write_text('{"config": {"space": {"knee": "revolute"}}}')
    assert limit.check_limit((1.0,), tmp_path).design.knee == "revolute"
    # one folder per design: another design, another folder; the same design, the same one
    assert folder.key != plan.design.key and folder.key.startswith("design_")
    again = limit.LimitDesign("fourbar", {"thigh_pivot_b_x": 0.01}, "elsewhere")
    assert again.key == folder.key and len(folder.key) == len("design_") + 12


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
    # (the template claim is untested: no gaits given; no verdict to compare)
    assert "1 of the 5 verdicts tested on free gaits changes at the limit (cost)" in text
    assert "changes: does not hold to holds" in text
    assert "not defined for free gaits" in text
    # C_W of both families: 18 / 12 - 1 = +50 %, 1 - 12 / 18 = 33.3 %
    assert "| revolute | 0.60 | 18.00 | 12.00 | +50.0 % | 33.3 % |" in text
    assert text.index("At the free-trajectory limit") < text.index("## Figures")


def test_a_claim_untested_at_the_limit_does_not_change(tmp_path):
    """No free gait of the four-bar (its gait failed): every claim is untested at the limit,
    which is no verdict to compare with the cubic's."""
    cubic = claims.evaluate_claims(_rows(delta=0.9))
    failed = [dict(r, status="failed", feasible=False) if r["robot"] == "fourbar" else r
              for r in _rows()]  # fmt: skip
    at_limit = claims.evaluate_claims(failed, family="free")
    assert {c.verdict for c in at_limit} == {"untested"}
    s = limit.LimitSet("reconstruction", (0.6, 1.0), tuple(cubic), tuple(at_limit), "limit/free")
    assert s.changed() == []
    md, _ = report.write_report(tmp_path, _rows(0.9), {}, {}, cubic, {}, limit=[s])
    text = md.read_text()
    assert "none of the 0 verdicts tested on free gaits changes at the limit" in text
    assert text.count("| untested on free gaits |") == 6


def test_the_limit_of_a_free_study_or_of_a_folder_without_one_is_nothing(tmp_path):
    assert limit.limit_sets(tmp_path, _rows(), {}) == []
    (tmp_path / limit.LIMIT_FOLDER).mkdir()
    assert limit.limit_sets(tmp_path, _rows(), {"family": "free"}) == []
    assert limit.limit_sets(tmp_path, _rows(), {}) == []  # no study inside


def test_the_command_line_takes_the_limit(tmp_path, capsys):
    from bipedknee.cli import build_parser, main

    args = build_parser().parse_args(["study"])
    assert args.free_limit is None and args.limit_design is None and not args.no_free_limit
    assert build_parser().parse_args(["study", "--free-limit"]).free_limit == []
    args = build_parser().parse_args(["study", "--free-limit", "0.8", "1.2", "--limit-design", "d"])
    assert args.free_limit == [0.8, 1.2] and args.limit_design == "d"
    assert build_parser().parse_args(["study", "--no-free-limit"]).no_free_limit
    out = tmp_path / "never"
    assert main(["study", "--limit-design", str(tmp_path), "--out", str(out), "--quiet"]) == 2
    assert "best_design.json" in capsys.readouterr().err and not out.exists()
    no = ["study", "--no-free-limit", "--free-limit", "1.0", "--out", str(out), "--quiet"]
    assert main(no) == 2
    assert "limit_speeds" in capsys.readouterr().err and not out.exists()


#: A study of one robot at one speed, cubic, no restarts: a few seconds (its limit off or
#: skipped, no free gait).
ONE_POINT = ["--robots", "revolute", "--speed-min", "1.0", "--speed-max", "1.0", "--no-probe",
             "--no-sweeps", "--restarts", "0", "--workers", "1", "--quiet"]  # fmt: skip


def test_the_opt_out_leaves_the_limit_out(tmp_path):
    from bipedknee.cli import main

    out = tmp_path / "cubic"
    assert main(["study", *ONE_POINT, "--no-free-limit", "--out", str(out)]) == 0
    assert not (out / limit.LIMIT_FOLDER).exists()
    text = (out / "report.md").read_text()
    assert "free-trajectory limit" not in text and "## Figures" in text


def test_without_cyipopt_the_default_study_skips_the_limit_and_says_so(
    tmp_path, monkeypatch, capsys
):
    """The free extra missing (its import fails): the default study runs the cubic study, says
    on stderr, in its report and in its notes that the limit was skipped and how to install it;
    a limit asked for (its speeds given) fails before anything is written."""
    import sys

    from bipedknee.cli import main

    monkeypatch.setitem(sys.modules, "cyipopt", None)  # import cyipopt: ImportError
    asked = tmp_path / "asked"
    with pytest.raises(ImportError, match=r"bipedknee\[free\]"):
        run_study(out=asked, limit_speeds=(1.0,), progress=False)
    assert main(["study", *ONE_POINT, "--free-limit", "1.0", "--out", str(asked)]) == 2
    assert "cyipopt" in capsys.readouterr().err and not asked.exists()
    out = tmp_path / "default"
    result = run_study(robots=("revolute",), speeds=(1.0,), out=out, workers=1, probe=False,
                       sweeps=False, restarts=0, progress=False)  # fmt: skip
    assert [r["status"] for r in result.rows] == ["ok"]
    err = capsys.readouterr().err
    assert "free-trajectory limit were skipped: cyipopt is not installed" in err
    assert limit.FREE_EXTRA in err
    assert any(n.startswith("free-trajectory limit skipped: cyipopt") for n in result.notes)
    assert not (out / limit.LIMIT_FOLDER).exists()
    text = (out / "report.md").read_text()
    section = text[text.index("## At the free-trajectory limit") : text.index("## Figures")]
    assert "skipped: cyipopt is not installed" in section
    assert 'pip install "bipedknee\\[free\\]"' in section  # (Markdown-escaped)
    assert "The reconstruction" not in section


# ------------------------------------------------------------------------ end to end
#: The free gaits made cheap: one IPOPT solve on 12 intervals (the free gait's continuation and
#: refinement are held by tests/gait/test_free.py); these tests hold the limit's plumbing.
CHEAP_FREE = [
    "--option",
    "free_refine=false",
    "free_weight_continuation=false",
    "free_intervals=12",
]

#: Both robots at 1.0 m/s, no restarts, on two workers (the two robots' free gaits at once).
BOTH_AT_ONE = ["--speed-min", "1.0", "--speed-max", "1.0", "--no-probe", "--no-sweeps",
               "--restarts", "0", "--workers", "2", "--quiet", *CHEAP_FREE]  # fmt: skip


@pytest.fixture(scope="module")
def default_study(tmp_path_factory):
    """``bipedknee study`` with no limit option (its default limit), at 1.0 m/s only: the
    default's speeds made one (LIMIT_SPEEDS), everything else the default's path."""
    from bipedknee.cli import main

    out = tmp_path_factory.mktemp("default") / "study"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(limit, "LIMIT_SPEEDS", (1.0,))
        assert main(["study", *BOTH_AT_ONE, "--out", str(out)]) == 0
    return out


def _free_costs(folder):
    from bipedknee.study.runner import read_table

    return {r["robot"]: r["cost"] for r in read_table(folder) if r["status"] == "ok"}


@pytest.mark.slow
def test_the_default_study_reports_the_limit_of_the_robots_and_of_the_shipped_design(
    default_study,
):
    """The default study's report holds both sets at the limit: the reconstruction (both
    robots' free gaits in limit/free) and the shipped best four-bar (its four-bar alone in
    limit/design_KEY/, beside the reconstruction's single axis), each with its cubic and free
    verdicts and C_W; every free gait passes its check on its own robot and costs at most the
    virtual-constraint gait it started from."""
    import bipedknee as bk
    from bipedknee.study.runner import read_table
    from bipedknee.study.shipped_design import shipped_design

    out = default_study
    shipped = shipped_design()
    record = limit.read_limit_design(out)
    assert record.knee == "fourbar" and record.arguments == shipped.arguments
    design = out / limit.LIMIT_FOLDER / record.key
    free = {"reconstruction": out / "limit" / "free", "best design": design / "free"}
    robots = {"reconstruction": {"revolute", "fourbar"}, "best design": {"fourbar"}}
    for name, folder in free.items():
        rows = read_table(folder)
        assert {r["robot"] for r in rows} == robots[name]  # the design's single axis: reused
        for r in rows:
            assert r["status"] == "ok", r["reason"]
            gait = bk.Gait.load(folder / r["gait_file"])
            assert gait.family == "free" and gait.delta is None
            arguments = dict(shipped.arguments) if name == "best design" else {}
            assert gait.check(bk.load_biped(r["robot"], **arguments)).ok
            recorded = dict(gait.robot_parameters)
            assert {k: recorded.get(k) for k in arguments} == arguments  # the design's robot
            start = gait.metrics["free_trajectory"]["warm_start_cost"]
            assert gait.cost <= start * (1 + 1e-9)
    [cubic_design] = read_table(design / "cubic")
    assert cubic_design["robot"] == "fourbar" and cubic_design["status"] == "ok"
    cubic = {r["robot"]: r["cost"] for r in read_table(out)}
    text = (out / "report.md").read_text()
    section = text[text.index("## At the free-trajectory limit") : text.index("## Figures")]
    assert "The reconstruction:" in section
    assert "The best design (the best fourbar of the default design search" in section
    assert section.count("| Claim | Verdict, cubic | Verdict, free |") == 2
    own, best = _free_costs(free["reconstruction"]), _free_costs(free["best design"])
    rows = {  # robot, cubic C_W, free C_W of each set's table of costs
        f"| revolute | 1.00 | {cubic['revolute']:.2f} | {own['revolute']:.2f} |": 2,
        f"| fourbar | 1.00 | {cubic['fourbar']:.2f} | {own['fourbar']:.2f} |": 1,
        f"| fourbar | 1.00 | {cubic_design['cost']:.2f} | {best['fourbar']:.2f} |": 1,
    }
    for row, times in rows.items():
        assert section.count(row) == times, row
    sets = limit.limit_sets(out, read_table(out), {"free_refine": False,
                            "free_weight_continuation": False, "free_intervals": 12})  # fmt: skip
    assert [s.name for s in sets] == ["reconstruction", "best design"]
    assert sets[1].costs["revolute"] == sets[0].costs["revolute"]
    assert sets[1].design == record and sets[1].checked == 2


@pytest.mark.slow
def test_a_design_folder_replaces_the_shipped_design(default_study, tmp_path):
    """``--limit-design FOLDER`` end to end over the default study's folder: a tiny design
    folder of a single-axis search (its design.json says so) whose best design is the
    reconstruction's own single axis (no arguments). Its set is then the reconstruction again,
    its single axis computed in its own folder: the same C_W, cubic and free, and the
    reconstruction's four-bar beside it; the shipped design's gaits stay in their folder, and the
    report shows the folder's design."""
    import shutil

    from bipedknee.cli import main
    from bipedknee.study.runner import read_table

    out = tmp_path / "study"
    shutil.copytree(default_study, out)
    folder = tmp_path / "design"
    folder.mkdir()
    (folder / "best_design.json").write_text("{}")
    (folder / "design.json").write_text('{"config": {"space": {"knee": "revolute"}}}')
    shipped = limit.read_limit_design(out)
    argv = ["study", *BOTH_AT_ONE, "--free-limit", "1.0", "--limit-design", str(folder)]
    assert main([*argv, "--out", str(out)]) == 0
    record = limit.read_limit_design(out)
    assert (record.knee, record.arguments) == ("revolute", {}) and str(folder) in record.source
    assert record.key != shipped.key and (out / "limit" / shipped.key / "free").is_dir()
    mine = out / "limit" / record.key
    own = _free_costs(out / "limit" / "free")
    assert set(_free_costs(mine / "free")) == {"revolute"}  # the four-bar: the reconstruction's
    # the same robot under the same options in another folder: the same optimum (to IPOPT's
    # arithmetic, not bit for bit)
    np.testing.assert_allclose(_free_costs(mine / "free")["revolute"], own["revolute"], rtol=1e-6)
    [cubic] = read_table(mine / "cubic")
    main_cubic = {r["robot"]: r["cost"] for r in read_table(out)}
    np.testing.assert_allclose(cubic["cost"], main_cubic["revolute"], rtol=1e-6)
    options = {"free_refine": False, "free_weight_continuation": False, "free_intervals": 12}
    sets = {s.name: s for s in limit.limit_sets(out, read_table(out), options)}
    assert sets["best design"].costs["fourbar"] == sets["reconstruction"].costs["fourbar"]
    text = (out / "report.md").read_text().replace("\\_", "_")
    assert f"The best design (the best design of {folder}" in text
    assert "shipped as" not in text
