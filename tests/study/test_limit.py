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


def test_the_command_line_takes_the_limit(tmp_path, capsys):
    from bipedknee.cli import build_parser, main

    assert build_parser().parse_args(["study"]).free_limit is None
    assert build_parser().parse_args(["study", "--free-limit"]).free_limit == []
    args = build_parser().parse_args(["study", "--free-limit", "0.8", "1.2", "--limit-design", "d"])
    assert args.free_limit == [0.8, 1.2] and args.limit_design == "d"
    out = tmp_path / "never"
    assert main(["study", "--limit-design", str(tmp_path), "--out", str(out), "--quiet"]) == 2
    assert "limit_design" in capsys.readouterr().err and not out.exists()
