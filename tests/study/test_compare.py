"""The fair verdict: a small comparison of the best four-bar, the best single
axis and a single axis at the four-bar's ICR, end to end, interrupted and resumed, on local
processes and a LocalCluster; every number its gaits'."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import restore_ctrl_c, signal_when

import bipedknee as bk
from bipedknee.model.knee_axis import KneeAxis
from bipedknee.model.knee_geometry import KneeGeometry
from bipedknee.study.claims import evaluate_claims
from bipedknee.study.compare import COMPARED, compare_designs, verdict_text
from bipedknee.study.design import design_knee
from bipedknee.study.runner import read_table

#: What both small searches share: one objective speed, a one-point reference study, 41 check
#: points (the gait options must agree for a fair comparison).
COMMON = dict(
    speeds=(1.0,),
    seed=1,
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
    progress=False,
    check_points=41,
)

#: The small comparison: two speeds, no restarts, no sweeps.
SMALL = dict(speeds=(0.9, 1.0), restarts=0, sweeps=False, progress=False)


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    root = tmp_path_factory.mktemp("compare")
    design_knee(out=root / "fourbar", designs=16, refine=1, refine_evaluations=4, workers=2,
                **COMMON)  # fmt: skip
    design_knee(out=root / "revolute", knee="revolute", designs=8, refine=1, refine_evaluations=3,
                workers=2, **COMMON)  # fmt: skip
    return root


@pytest.fixture(scope="module")
def small(designs):
    out = designs / "verdict"
    return out, compare_designs(designs / "fourbar", designs / "revolute", out=out, workers=2,
                                **SMALL)  # fmt: skip


def _icr_by_hand(geometry: KneeGeometry) -> np.ndarray:
    """The crossing of the two bars' lines at extension (P1-P4 and P2-P3), by a 2 x 2 solve."""
    p1, p2 = geometry.pivot("shin_pivot_d"), geometry.pivot("shin_pivot_b")
    p3, p4 = geometry.pivot("thigh_pivot_b"), geometry.pivot("thigh_pivot_d")
    t = np.linalg.solve(np.column_stack([p4 - p1, p2 - p3]), p2 - p1)
    return p1 + t[0] * (p4 - p1)


def _assert_same_rows(rows, reference) -> None:
    """The same speeds and numbers, to 1e-9 relative (the gaits of another run of the same
    deterministic optimisations)."""
    assert [r["speed"] for r in rows] == [r["speed"] for r in reference]
    for row, ref in zip(rows, reference, strict=True):
        assert row.keys() == ref.keys()
        for key, value in ref.items():
            assert row[key] == pytest.approx(value, rel=1e-9), key


def test_small_comparison_end_to_end(small, designs):
    out, result = small
    fourbar = bk.load_biped(
        "fourbar", **json.loads((designs / "fourbar/best_design.json").read_text())
    )
    icr = _icr_by_hand(KneeGeometry.from_biped(fourbar))
    np.testing.assert_allclose(result.icr, icr, rtol=0, atol=1e-9)
    # the rival's axis, read back from its Pinocchio model, sits at that ICR
    rival = bk.load_biped("revolute", **result.arguments["axis_at_icr"])
    np.testing.assert_allclose(KneeAxis.from_biped(rival).point, icr, rtol=0, atol=1e-9)
    assert rival.mass == pytest.approx(66.51, abs=1e-9)  # the search's "keep" law
    best = json.loads((designs / "revolute/best_design.json").read_text())
    assert result.arguments["single_axis"] == best
    assert [r["speed"] for r in result.rows] == [0.9, 1.0]
    tables = {name: read_table(out / name) for name in COMPARED}
    for row in result.rows:
        costs = {}
        for name, (robot, _) in COMPARED.items():
            (point,) = [r for r in tables[name] if abs(r["speed"] - row["speed"]) < 1e-9]
            gait = bk.Gait.load(out / name / point["gait_file"])
            assert gait.robot == robot and gait.check(gait.load_robot()).ok
            assert row[f"cost_{name}"] == pytest.approx(gait.cost, rel=1e-12)
            costs[name] = gait.cost
        assert row["gain_single_axis"] == pytest.approx(
            costs["fourbar"] / costs["single_axis"], rel=1e-12
        )
        assert row["gain_axis_at_icr"] == pytest.approx(
            costs["fourbar"] / costs["axis_at_icr"], rel=1e-12
        )
    claims = evaluate_claims([*tables["single_axis"], *tables["fourbar"]])
    assert [c.verdict for c in claims if c.key != "template"] == [
        c.verdict for c in result.claims if c.key != "template"
    ]
    mean = np.mean([r["gain_axis_at_icr"] for r in result.rows])
    assert f"mean {100 * (mean - 1):+.2f} %" in result.verdict
    md = (out / "report.md").read_text()
    assert "section V claims, best against best" in md and result.verdict.split(".")[0] in md
    for name in ("icr_and_axes", "gain_over_speed"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    assert json.loads((out / "comparison.json").read_text()) == result.rows


def test_a_comparison_interrupted_resumes(small, designs, tmp_path):
    out, reference = small
    part = tmp_path / "part"
    first = compare_designs(designs / "fourbar", designs / "revolute", out=part, workers=1,
                            max_points=3, **SMALL)  # fmt: skip
    assert first.computed == 3 and first.rows == [] and first.report == ()
    resumed = compare_designs(designs / "fourbar", designs / "revolute", out=part, workers=2,
                              **SMALL)  # fmt: skip
    assert resumed.computed == 3  # six points in all, three finished before
    _assert_same_rows(resumed.rows, reference.rows)
    again = compare_designs(designs / "fourbar", designs / "revolute", out=out, workers=1,
                            **SMALL)  # fmt: skip
    assert again.computed == 0 and again.verdict == reference.verdict


@pytest.mark.slow
def test_a_comparison_ended_by_ctrl_c_leaves_no_process_and_resumes(small, designs, tmp_path):
    pytest.importorskip("psutil")
    _, reference = small
    out = tmp_path / "verdict"
    script = (
        "import sys; from bipedknee.study.compare import compare_designs; "
        f"compare_designs(sys.argv[1], sys.argv[2], out=sys.argv[3], workers=2, **{SMALL!r})"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(designs / "fourbar"), str(designs / "revolute"),
         str(out)],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=restore_ctrl_c,
    )  # fmt: skip
    rows = out / "single_axis" / "rows"
    # Ctrl-C once the second study has a point and a pool (its own, or the third study's) runs
    err, _ = signal_when(
        proc, lambda: rows.is_dir() and any(rows.glob("*.json")), "a point of the second study",
        signal.SIGINT,
    )  # fmt: skip
    assert "KeyboardInterrupt" in err, err[-2000:]
    assert not (out / "report.md").exists()
    assert not list(out.glob("*/study.lock"))  # each study released its lock
    resumed = compare_designs(designs / "fourbar", designs / "revolute", out=out, workers=2,
                              **SMALL)  # fmt: skip
    assert resumed.computed <= 3  # the four-bar's two points and one single-axis point were kept
    _assert_same_rows(resumed.rows, reference.rows)


@pytest.mark.slow
def test_dask_local_cluster(small, designs, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, reference = small
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = compare_designs(designs / "fourbar", designs / "revolute", out=tmp_path,
                                 scheduler=client, **SMALL)  # fmt: skip
        assert client.status == "running"
    assert result.computed == 6
    _assert_same_rows(result.rows, reference.rows)


def test_bad_input_is_refused(designs, tmp_path):
    fourbar, revolute = designs / "fourbar", designs / "revolute"
    with pytest.raises(bk.InvalidInput, match="revolute search"):
        compare_designs(fourbar, fourbar, out=tmp_path / "a", **SMALL)
    with pytest.raises(bk.InvalidInput, match="fourbar search"):
        compare_designs(revolute, revolute, out=tmp_path / "a", **SMALL)
    with pytest.raises(bk.StudyError, match="not a design folder"):
        compare_designs(tmp_path, revolute, out=tmp_path / "a", **SMALL)
    other = tmp_path / "other"  # a single-axis search at other gait options
    shutil.copytree(revolute, other, ignore=shutil.ignore_patterns("reference", "best_study*"))
    record = json.loads((other / "design.json").read_text())
    record["config"]["options"] = {}
    (other / "design.json").write_text(json.dumps(record))
    with pytest.raises(bk.InvalidInput, match="gait options"):
        compare_designs(fourbar, other, out=tmp_path / "a", **SMALL)
    (revolute_copy := tmp_path / "unfinished").mkdir()
    shutil.copy(revolute / "design.json", revolute_copy / "design.json")
    with pytest.raises(bk.StudyError, match="has not finished"):
        compare_designs(fourbar, revolute_copy, out=tmp_path / "a", **SMALL)
    assert not (tmp_path / "a").exists()


def test_another_pair_of_designs_is_refused_in_the_same_folder(small, designs, tmp_path):
    out, _ = small
    other = tmp_path / "other"
    shutil.copytree(designs / "revolute", other)
    best = json.loads((other / "best_design.json").read_text())
    best["knee_axis_z"] -= 0.01
    (other / "best_design.json").write_text(json.dumps(best))
    with pytest.raises(bk.StudyError, match="other designs"):
        compare_designs(designs / "fourbar", other, out=out, **SMALL)


def test_the_verdict_in_words():
    """Constructed gains: below 1 at every speed, the linkage saves beyond its position; above,
    the single axis at the ICR beats it; mixed, counted."""

    def table(best, rival):
        return [
            {"speed": 0.5 + 0.1 * k, "gain_single_axis": b, "gain_axis_at_icr": r}
            for k, (b, r) in enumerate(zip(best, rival, strict=True))
        ]

    axis = {"knee_axis_x": 0.01, "knee_axis_z": -0.05}
    text = verdict_text(table([0.95, 0.97], [0.9, 0.92]), (0.0, -0.04), axis)
    assert "beats the best single axis at every speed" in text
    assert "saves energy beyond where its knee sits" in text and "mean -9.00 %" in text
    text = verdict_text(table([1.05, 1.1], [1.02, 1.03]), (0.0, -0.04), axis)
    assert "adds nothing beyond where the knee sits" in text and "+2.00 to +3.00 %" in text
    text = verdict_text(table([0.9, 1.0002, 1.1], [0.9, 1.0, 1.1]), (0.0, -0.04), axis)
    assert "at 1 of 3 speeds and loses at 1" in text and "saves energy at 1 of 3" in text
    assert "no verdict" in verdict_text([], (0.0, 0.0), axis)


def test_command_line(small, designs, tmp_path, capsys):
    from bipedknee.cli import main

    out, reference = small
    argv = ["compare", "--fourbar", str(designs / "fourbar"), "--revolute",
            str(designs / "revolute"), "--out", str(out), "--speed-min", "0.9", "--speed-max",
            "1.0", "--restarts", "0", "--no-sweeps", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "0 points now" in printed and reference.verdict in " ".join(printed.split())
    assert main([*argv[:3], "--revolute", argv[2], "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "revolute search" in err


# ------------------------------------------------------------------ other gait families
@pytest.fixture(scope="module")
def degree4(tmp_path_factory):
    """Both searches at Bezier degree 4 (tiny budgets, the same for both) and their comparison
    at the one objective speed."""
    root = tmp_path_factory.mktemp("compare4")
    common = {**COMMON, "bezier_degree": 4}
    design_knee(out=root / "fourbar", designs=16, refine=0, workers=2, **common)
    design_knee(out=root / "revolute", knee="revolute", designs=4, refine=0, workers=2, **common)
    out = root / "verdict"
    result = compare_designs(root / "fourbar", root / "revolute", out=out, workers=2,
                             **{**SMALL, "speeds": (1.0,)})  # fmt: skip
    return root, result


def test_a_comparison_at_another_family_end_to_end(degree4):
    root, result = degree4
    assert result.searched_options == result.options
    assert result.options["bezier_degree"] == 4 and len(result.rows) == 1
    (row,) = result.rows
    for name, (robot, _) in COMPARED.items():
        (point,) = read_table(root / "verdict" / name)
        gait = bk.Gait.load(root / "verdict" / name / point["gait_file"])
        assert gait.robot == robot and gait.options["bezier_degree"] == 4
        assert gait.check(gait.load_robot()).ok
        assert row[f"cost_{name}"] == pytest.approx(gait.cost, rel=1e-12)
    md = (root / "verdict" / "report.md").read_text()
    assert "Designs searched and gaits compared at the same gait options: Bezier degree 4" in md
    manifest = json.loads((root / "verdict" / "compare.json").read_text())
    assert manifest["searched_options"] == manifest["options"] == result.options


def test_designs_re_evaluated_in_another_family_beside_the_others(small, designs, degree4,
                                                                  tmp_path):  # fmt: skip
    """The cubic designs' gaits computed at degree 4: a degree-4 gait of the same robot, never
    costlier than its cubic (the cubic is a degree-4 Bezier curve, eq. 11, and the chain starts
    from it); the report states both families and sets the three comparisons side by side."""
    cubic_out, cubic = small
    root, _ = degree4
    out = tmp_path / "again"
    result = compare_designs(designs / "fourbar", designs / "revolute", out=out, workers=2,
                             options={"bezier_degree": 4}, beside=[cubic_out, root / "verdict"],
                             **{**SMALL, "speeds": (1.0,)})  # fmt: skip
    assert result.searched_options == {"check_points": 41}  # the cubic searches' options
    assert result.options["bezier_degree"] == 4
    assert result.arguments == cubic.arguments  # the same three robots
    (row,) = result.rows
    (at_cubic,) = [r for r in cubic.rows if r["speed"] == 1.0]
    for name in COMPARED:
        assert row[f"cost_{name}"] <= at_cubic[f"cost_{name}"] * (1 + 1e-9)
        (point,) = read_table(out / name)
        assert bk.Gait.load(out / name / point["gait_file"]).options["bezier_degree"] == 4
    md = (out / "report.md").read_text()
    assert "Designs searched at the seed's cubic; their gaits re-evaluated at Bezier degree 4" in md
    assert "The designs were not searched at Bezier degree 4" in md
    assert "Across gait families" in md
    families = result.families
    assert [a.label for a in families.answers] == [
        "Bezier degree 4; designs searched at the seed's cubic",
        "the seed's cubic",
        "Bezier degree 4",
    ]
    assert families.speeds == (1.0,)
    mean = np.mean([r["gain_single_axis"] for r in cubic.rows])
    assert f"mean {100 * (mean - 1):+.2f} %" in families.text
    assert families.text in " ".join(md.split())


def test_re_evaluation_options_are_checked(designs, small, tmp_path):
    fourbar, revolute = designs / "fourbar", designs / "revolute"
    with pytest.raises(bk.InvalidInput, match="bezier_degree"):
        compare_designs(fourbar, revolute, out=tmp_path / "a", options={"bezier_degree": 12},
                        **SMALL)  # fmt: skip
    with pytest.raises(bk.UnknownParameter):
        compare_designs(fourbar, revolute, out=tmp_path / "a", options={"degree": 4}, **SMALL)
    with pytest.raises(bk.StudyError, match="not a finished comparison"):
        compare_designs(fourbar, revolute, out=tmp_path / "a", beside=[tmp_path], **SMALL)
    with pytest.raises(bk.InvalidInput, match="beside"):
        compare_designs(fourbar, revolute, out=tmp_path / "a", beside=str(tmp_path), **SMALL)
    assert not (tmp_path / "a").exists()
    out, _ = small  # a folder of cubic gaits refuses gaits at another family
    with pytest.raises(bk.StudyError, match="other options"):
        compare_designs(fourbar, revolute, out=out, options={"bezier_degree": 4}, **SMALL)


#: The free family on one IPOPT solve of the default 20 intervals: the comparison's plumbing at
#: another family is under test here, not the free gait's convergence (tests/gait/test_free.py).
FREE_ONE_SOLVE = {"family": "free", "free_refine": False, "free_weight_continuation": False}


@pytest.mark.slow
def test_the_designs_at_the_free_trajectory_beside_the_cubic(small, designs, tmp_path):
    """The limit: the cubic designs' free-trajectory gaits (the default 20 intervals: on 8 the
    single axes' integrated motions miss the clearance by 0.5-1.3 % of its margin), each a
    free gait that passes the oracle and needs less energy than the robot's cubic gait it starts
    from (the cubic is one trajectory of the free family); the report states both families."""
    pytest.importorskip("cyipopt")
    cubic_out, cubic = small
    out = tmp_path / "free"
    result = compare_designs(designs / "fourbar", designs / "revolute", out=out, workers=2,
                             options=FREE_ONE_SOLVE,
                             beside=[cubic_out], **SMALL)  # fmt: skip
    assert [r["speed"] for r in result.rows] == [0.9, 1.0], result.notes  # 2nd: no x0
    for row in result.rows:
        (at_cubic,) = [r for r in cubic.rows if r["speed"] == row["speed"]]
        for name, (robot, _) in COMPARED.items():
            (point,) = [p for p in read_table(out / name) if p["speed"] == row["speed"]]
            gait = bk.Gait.load(out / name / point["gait_file"])
            assert gait.robot == robot and gait.options["family"] == "free"
            assert gait.check(gait.load_robot()).ok
            assert row[f"cost_{name}"] == pytest.approx(gait.cost, rel=1e-12)
            assert gait.cost < at_cubic[f"cost_{name}"]
            assert row[f"delta_{name}"] is None  # no Poincare map of a free gait
    md = " ".join((out / "report.md").read_text().split())
    assert "Designs searched at the seed's cubic; their gaits re-evaluated at free trajectory" in md
    assert "20 intervals" in md and "Across gait families" in md
    assert [a.label.split(" (")[0] for a in result.families.answers] == [
        "free trajectory",
        "the seed's cubic",
    ]
