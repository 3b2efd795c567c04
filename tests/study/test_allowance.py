"""The allowance curve: both searches at two box heights, each best objective
its folder's best backed design, each single-axis box the fair one of its allowance."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.model.knee_admissibility import AdmissibilityCriteria
from bipedknee.model.knee_axis import fourbar_icr_range
from bipedknee.study.allowance import allowance_curve
from bipedknee.study.design import read_design_table

#: Two heights, tiny budgets, one objective speed, a one-point reference study, 41 check points.
SMALL = dict(
    heights=(0.04, 0.08),
    fourbar_budget=(16, 0, 1),
    revolute_budget=(4, 0, 1),
    icr_designs=256,
    progress=False,
    speeds=(1.0,),
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
    check_points=41,
)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("allowance")
    return out, allowance_curve(out, workers=2, **SMALL)


def test_the_curve_is_each_search_s_best(small):
    out, curve = small
    assert [(r["knee"], r["height"]) for r in curve.rows] == [
        ("fourbar", 0.04), ("revolute", 0.04), ("fourbar", 0.08), ("revolute", 0.08),
    ]  # fmt: skip
    for row in curve.rows:
        table = read_design_table(out / row["folder"])
        ok = [r for r in table if r["status"] == "ok"]
        assert row["scored"] == len(ok) >= 1
        best = min(ok, key=lambda r: r["objective"])
        assert (row["best"], row["objective"]) == (best["id"], best["objective"])
        gait = bk.Gait.load(out / row["folder"] / best["gait_1"])  # its gait passes the oracle
        assert gait.robot == row["knee"] and gait.check(gait.load_robot()).ok
        assert row["width"] == pytest.approx(row["height"] * 0.08 / 0.12, rel=1e-12)
    saved = json.loads((out / "allowance.json").read_text())
    assert saved == curve.rows
    assert (out / "figures" / "allowance.png").stat().st_size > 1000
    assert "allowance curve" in (out / "report.md").read_text()


def test_each_single_axis_box_covers_its_four_bars_centres(small):
    """The single axis's box of a height is the ICR range of that pivot box's four-bars with
    the margin, and it holds the ICR at extension of every scored four-bar of the same height's
    search (the descriptors of its table)."""
    out, curve = small
    for height in (0.04, 0.08):
        (fourbar,) = [r for r in curve.rows if r["knee"] == "fourbar" and r["height"] == height]
        (axis,) = [r for r in curve.rows if r["knee"] == "revolute" and r["height"] == height]
        criteria = AdmissibilityCriteria(box_width=fourbar["width"], box_height=height)
        box = fourbar_icr_range(criteria, designs=256).box
        np.testing.assert_allclose([*axis["x_range"], *axis["z_range"]],
                                   [*box.x_range, *box.z_range], rtol=0, atol=1e-15)  # fmt: skip
        for row in read_design_table(out / fourbar["folder"]):
            if row["status"] == "ok":
                x, z = row["icr_x"], row["icr_z"]
                assert box.x_range[0] <= x <= box.x_range[1]
                assert box.z_range[0] <= z <= box.z_range[1]
        for row in read_design_table(out / axis["folder"]):  # every axis drawn in that box
            assert box.x_range[0] <= row["knee_axis_x"] <= box.x_range[1]
            assert box.z_range[0] <= row["knee_axis_z"] <= box.z_range[1]


def test_a_rerun_computes_nothing(small, capsys):
    out, curve = small
    again = allowance_curve(out, workers=1, **{**SMALL, "figures": False})
    assert again.rows == curve.rows and again.computed == 0 and again.finished
    assert "computed again" not in capsys.readouterr().err


def test_bad_input_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "never"
    for bad, match in (
        ({"heights": (0.08, 0.04)}, "heights"),
        ({"heights": (math.nan,)}, "heights"),
        ({"aspect": 0}, "aspect"),
        ({"fourbar_budget": (16, 0)}, "fourbar_budget"),
        ({"knee": "revolute"}, "knee"),
        ({"max_designs": -1}, "max_designs"),
    ):
        with pytest.raises(bk.InvalidInput, match=match):
            allowance_curve(out, **{**SMALL, **bad})
    assert not out.exists()


def _same_rows(rows, reference) -> None:
    """The same structures, heights, boxes and best designs; objectives to 1e-9 relative (the
    gaits of another run of the same deterministic optimisations)."""
    assert len(rows) == len(reference)
    for row, ref in zip(rows, reference, strict=True):
        assert row.keys() == ref.keys()
        for key, value in ref.items():
            if isinstance(value, float):
                assert row[key] == pytest.approx(value, rel=1e-9, nan_ok=True), key
            else:
                assert row[key] == value, key


def test_an_interrupted_curve_resumes_to_the_same_curve(small, tmp_path):
    out, curve = small
    part = tmp_path / "part"
    total = sum(len(read_design_table(out / r["folder"])) for r in curve.rows)
    ok_designs = curve.computed  # designs with gaits the fixture's run computed
    assert 0 < ok_designs <= total
    first = allowance_curve(part, workers=1, max_designs=3, **{**SMALL, "figures": False})
    assert not first.finished and first.computed == 3 and first.report == ()
    assert not (part / "allowance.json").exists()
    resumed = allowance_curve(part, workers=2, **SMALL)
    assert resumed.finished and resumed.computed == ok_designs - 3
    _same_rows(resumed.rows, curve.rows)
    assert json.loads((part / "allowance.json").read_text()) == resumed.rows
    assert "allowance curve" in (part / "report.md").read_text()


def test_command_line(small, capsys, tmp_path):
    from bipedknee.cli import main

    out, curve = small
    argv = ["allowance", "--out", str(out), "--heights", "0.04", "0.08", "--fourbar-budget",
            "16", "0", "1", "--revolute-budget", "4", "0", "1", "--icr-designs", "256",
            "--speeds", "1.0", "--reference-speeds", "1.0", "--reference-restarts", "0",
            "--no-reference-probe", "--no-reference-sweeps", "--option", "check_points=41",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "(0 designs computed now)" in printed
    by = {(r["knee"], r["height"]): r["objective"] for r in curve.rows}
    for height in (0.04, 0.08):
        line = next(x for x in printed.splitlines() if f"x {100 * height:.3g} cm" in x)
        assert f"best four-bar {100 * (by['fourbar', height] - 1):+.2f} %" in line
        assert f"best single axis {100 * (by['revolute', height] - 1):+.2f} %" in line
    assert main(["allowance", "--out", str(tmp_path / "x"), "--heights", "0.08", "0.04"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "heights" in err
    assert not (tmp_path / "x").exists()
