"""Numbers a report prints are backed by gaits that pass the oracle: a study
row whose gait file was changed with its hash updated (so only Gait.check can tell) is not
reported by the study's report nor by the robustness matrix; a row whose numbers are not its
gait file's is not reported either."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from bipedknee.study.backing import backed_rows, backing_reason, checked_gait
from bipedknee.study.claims import evaluate_claims
from bipedknee.study.robustness import VARIANTS, read_matrix, run_robustness
from bipedknee.study.runner import COLUMNS, read_table, run_study

#: Both robots at one speed, no restarts, probes or sweeps, a coarse check grid (a resumed
#: folder computes nothing).
TINY = dict(speeds=(1.0,), restarts=0, sweeps=False, probe=False, progress=False, check_points=41)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A study folder without report (read only: tests work on copies)."""
    out = tmp_path_factory.mktemp("backing") / "study"
    result = run_study(free_limit=False, out=out, workers=1, figures=False, **TINY)
    assert [r["status"] for r in result.rows] == ["ok", "ok"] and all(
        r["feasible"] for r in result.rows
    )
    return out


def _copy(study, destination):
    shutil.copytree(study, destination)
    return destination


def _tamper(folder, robot: str, scale: float = 1.01) -> None:
    """Scale the torque samples of a robot's gait file and record the new file's hash in its row:
    the hash check passes, the cost and every stored margin are unchanged."""
    gait_path = folder / "gaits" / f"{robot}_v1.000.json"
    data = json.loads(gait_path.read_text())
    data["samples"]["torque"] = (scale * np.array(data["samples"]["torque"])).tolist()
    gait_path.write_text(json.dumps(data))
    row_path = folder / "rows" / f"{robot}_v1.000.json"
    row = json.loads(row_path.read_text())
    row["gait_sha256"] = hashlib.sha256(gait_path.read_bytes()).hexdigest()
    row_path.write_text(json.dumps(row))


def _tamper_margin(folder, robot: str) -> None:
    """Raise a stored margin of a robot's gait file (its samples untouched, so the gait still
    fits its robot when a study resumes) and record the new file's hash in its row: only the
    oracle, which recomputes the margins from the samples, can tell."""
    gait_path = folder / "gaits" / f"{robot}_v1.000.json"
    data = json.loads(gait_path.read_text())
    entry = data["metrics"]["constraints"]["clearance"]
    entry["margin"] += 0.01 * entry["scale"]
    gait_path.write_text(json.dumps(data))
    row_path = folder / "rows" / f"{robot}_v1.000.json"
    row = json.loads(row_path.read_text())
    row["gait_sha256"] = hashlib.sha256(gait_path.read_bytes()).hexdigest()
    row_path.write_text(json.dumps(row))


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_backed_rows_leave_out_a_row_whose_gait_fails_the_oracle(study, tmp_path, robot):
    folder = _copy(study, tmp_path / "copy")
    rows = read_table(folder)
    kept, notes = backed_rows(folder, rows)
    assert notes == [] and kept == rows  # an honest folder: every row is reported
    _tamper(folder, robot)
    kept, notes = backed_rows(folder, rows)
    (note,) = notes
    assert note.startswith(f"{robot} at 1 m/s: not reported") and "oracle" in note
    assert "samples torque" in note
    (out,) = [r for r in kept if r["robot"] == robot]
    assert out["status"] == "failed" and out["reason"] in note and not out["feasible"]
    assert all(np.isnan(out[c]) for c in ("cost", "delta", "energy_stance_knee", "psi_swing_hip"))
    other = next(r for r in kept if r["robot"] != robot)
    assert other == next(r for r in rows if r["robot"] != robot)


@pytest.mark.parametrize("column", ["cost", "energy_stance_knee", "delta_h"])
def test_a_row_whose_numbers_are_not_its_gait_s_is_not_reported(study, column):
    """The gait file untouched (its hash is right), the row's number edited."""
    (row,) = [r for r in read_table(study) if r["robot"] == "fourbar"]
    edited = {**row, column: 0.5 * row[column]}
    reason = backing_reason(study, row["gait_file"], edited, robot="fourbar")
    assert f"its {column} {0.5 * row[column]!r} is not its gait file's" in reason
    assert backing_reason(study, row["gait_file"], row, robot="fourbar", speed=1.0) == ""
    assert "a gait at 1 m/s, not 0.9" in backing_reason(study, row["gait_file"], row, speed=0.9)
    assert "its feasible False" in backing_reason(study, row["gait_file"], {"feasible": False})
    assert "not 'revolute'" in backing_reason(study, row["gait_file"], row, robot="revolute")
    assert "not inside" in backing_reason(study, "../elsewhere.json", row)
    sha = hashlib.sha256((study / row["gait_file"]).read_bytes()).hexdigest()
    assert backing_reason(study, row["gait_file"], row, sha256=sha) == ""
    assert "hash differs" in backing_reason(study, row["gait_file"], row, sha256="0" * 64)


def test_the_study_report_does_not_state_a_result_of_a_gait_that_fails(study, tmp_path, capsys):
    """The rerun of the same study over a folder whose four-bar gait file has a stored margin
    that is not its samples' (hash updated; the samples fit the robot, so the resume keeps the
    row): nothing is computed, the report says the point is not reported and why, and no claim
    rests on it (the only common speed is gone: the comparisons are untested)."""
    honest = {c.key: c.verdict for c in evaluate_claims(read_table(study))}
    assert honest["cost"] != "untested"
    folder = _copy(study, tmp_path / "copy")
    _tamper_margin(folder, "fourbar")
    capsys.readouterr()
    result = run_study(free_limit=False, out=folder, workers=1, **TINY)
    assert result.computed == 0
    err = capsys.readouterr().err
    assert "fourbar at 1 m/s: not reported" in err and "oracle" in err
    md = (folder / "report.md").read_text()
    assert "Not reported as results (1" in md and "constraint clearance" in md
    claims = md.split("## Claims of the seed")[1].split("## Figures")[0]
    assert claims.count("| untested |") == 7  # every claim: cost, ..., template
    results = md.split("## Results")[1]
    fourbar = next(line for line in results.splitlines() if line.startswith("| fourbar"))
    assert "failed: not reported" in fourbar and fourbar.split(" | ").count("-") == 10
    # the same folder, honest: the report states the results, with the count of gaits checked
    clean = _copy(study, tmp_path / "clean")
    run_study(free_limit=False, out=clean, workers=1, **TINY)
    md = (clean / "report.md").read_text()
    assert "comes from a gait that passes Gait.check (2 gait files" in md
    assert "Not reported" not in md


def test_a_gait_whose_samples_were_changed_is_computed_again_on_resume(study, tmp_path):
    """Torques scaled by 1 % (hash updated): the resume's fit check (the robot's dynamics)
    finds it and computes the point again; the report then states the new, checked gait."""
    folder = _copy(study, tmp_path / "copy")
    _tamper(folder, "fourbar")
    result = run_study(free_limit=False, out=folder, workers=1, **TINY)
    assert result.computed == 1
    md = (folder / "report.md").read_text()
    assert "Not reported" not in md and "passes Gait.check (2 gait files" in md


def test_the_robustness_matrix_does_not_rest_on_a_gait_that_fails(study, tmp_path, capsys):
    """A variant's study folder (here the defaults', resumed from a copy) with a tampered gait:
    its cells lose that point (untested at the one speed) and the report says why."""
    out = tmp_path / "robustness"
    (out / "variants").mkdir(parents=True)
    variant = _copy(study, out / "variants" / VARIANTS[0].name)
    honest = run_robustness(out, variants=VARIANTS[:1], workers=1, **TINY)
    assert honest.computed == 0
    cells = read_matrix(out)["cells"]
    assert cells["cost"]["defaults"]["verdict"] != "untested"
    assert "passes Gait.check (2 gait files" in (out / "report.md").read_text()
    _tamper_margin(variant, "revolute")
    capsys.readouterr()
    again = run_robustness(out, variants=VARIANTS[:1], workers=1, **TINY)
    assert again.computed == 0
    assert "variant defaults: revolute at 1 m/s: not reported" in capsys.readouterr().err
    cells = read_matrix(out)["cells"]
    assert all(cells[claim]["defaults"]["verdict"] == "untested" for claim in cells)
    md = (out / "report.md").read_text()
    assert "Not reported as results (1" in md and "defaults: revolute at 1 m/s" in md


def test_a_check_is_remembered_by_the_file_s_hash(study, tmp_path):
    """The oracle runs once per file content in a process; a changed file is checked again."""
    folder = _copy(study, tmp_path / "copy")
    path = folder / "gaits" / "revolute_v1.000.json"
    gait, reason = checked_gait(path)
    assert reason == "" and gait.robot == "revolute"
    assert checked_gait(path)[1] == ""
    _tamper(folder, "revolute", scale=1.5)
    assert "oracle" in checked_gait(path)[1]
    assert "hash differs" in checked_gait(path, "0" * 64)[1]
    path.write_text("{")
    assert "is not a gait" in checked_gait(path)[1]
    assert set(COLUMNS) >= {"cost", "delta", "gait_file"}


def test_checks_on_the_threads_of_an_executor_agree_with_one_thread(study, tmp_path):
    """check_ahead on four threads at once (each thread its own robot: a Biped's Pinocchio data
    is scratch space) gives the verdicts of the checks in this thread, for honest and tampered
    gaits of both robots."""
    from concurrent.futures import ThreadPoolExecutor

    from bipedknee.study import backing

    folders = [_copy(study, tmp_path / f"copy{k}") for k in range(4)]
    _tamper(folders[1], "fourbar")
    _tamper(folders[2], "revolute", scale=0.999)
    paths = [f / "gaits" / f"{r}_v1.000.json" for f in folders for r in ("revolute", "fourbar")]
    backing._remembered.clear()
    with ThreadPoolExecutor(4) as pool:
        assert backing.check_ahead(pool, paths * 3) == len(paths)  # each content once
    ahead = [checked_gait(p)[1] for p in paths]
    backing._remembered.clear()
    alone = [checked_gait(p)[1] for p in paths]
    assert ahead == alone
    assert [bool(r) for r in alone] == [False, False, False, True, True, False, False, False]


def test_a_delta_that_is_none_agrees_with_none_and_nan_only():
    """A free gait has no delta (None in its file, None or NaN in its row): such a row is backed;
    None against a number is not."""
    from bipedknee.study.backing import _close

    assert _close(None, None) and _close(None, float("nan")) and _close(float("nan"), None)
    assert not _close(None, 0.93) and not _close(0.93, None)
    assert _close(0.93, 0.93) and not _close(0.93, 0.94)
