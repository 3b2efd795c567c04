"""A study's resume keeps a row only if its gait belongs to the study's robot.

A row whose gait file is another robot's passes the SHA-256 check when its hash was updated with
it; :meth:`Gait.check_fit` (the recorded description, and the samples against the oracle's step
on the study's robot) finds it, and the point is computed again with one line saying so.
"""

import hashlib
import json
import shutil

import pytest
from helpers import assert_same_table

import bipedknee as bk
from bipedknee.study.runner import read_table, run_study

#: Both robots at one speed, no probes, restarts or sweeps: a recomputed point is the same.
SMALL = dict(
    robots=("revolute", "fourbar"),
    speeds=(1.0,),
    workers=1,
    probe=False,
    restarts=0,
    sweeps=False,
    progress=False,
)

COMPARED = ("status", "cost", "delta", "step_length", "impulse_norm", "max_violation")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted study (read only: tests work on copies)."""
    out = tmp_path_factory.mktemp("reference") / "study"
    result = run_study(free_limit=False, out=out, figures=False, **SMALL)
    assert all(r["status"] == "ok" for r in result.rows), result.rows
    return out


@pytest.fixture
def copy(reference, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    return out


def _swap_in_the_four_bar_gait(out, record_as_revolute: bool) -> str:
    """The revolute row's gait file replaced by the four-bar's (recorded as the four-bar's, or
    renamed to the revolute robot), the row's cost and hash updated: a row the hash believes."""
    rows = {r: out / "rows" / f"{r}_v1.000.json" for r in ("revolute", "fourbar")}
    revolute, fourbar = (json.loads(rows[r].read_text()) for r in ("revolute", "fourbar"))
    data = json.loads((out / fourbar["gait_file"]).read_text())
    if record_as_revolute:
        data["robot"] = "revolute"
    target = out / revolute["gait_file"]
    target.write_text(json.dumps(data))
    revolute["gait_sha256"] = hashlib.sha256(target.read_bytes()).hexdigest()
    revolute["cost"] = fourbar["cost"]
    rows["revolute"].write_text(json.dumps(revolute))
    return revolute["gait_file"]


@pytest.mark.parametrize("record_as_revolute, check", [(False, "description"), (True, "dynamics")])
def test_a_row_whose_gait_is_the_other_robots_is_recomputed(
    copy, reference, capsys, record_as_revolute, check
):
    gait_file = _swap_in_the_four_bar_gait(copy, record_as_revolute)
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    err = capsys.readouterr().err
    assert (
        f"rows/revolute_v1.000.json: gait file {gait_file} does not fit the study's revolute "
        f"robot ({check} check); the point is computed again"
    ) in err
    assert result.computed == 1
    assert_same_table(copy, reference, COMPARED, rtol=1e-9)
    (row,) = [r for r in read_table(copy) if r["robot"] == "revolute"]
    gait = bk.Gait.load(copy / row["gait_file"])
    assert gait.robot == "revolute" and gait.check_fit(bk.load_biped("revolute"))


def test_an_undisturbed_folder_resumes_without_recomputing(copy, capsys):
    result = run_study(free_limit=False, out=copy, figures=False, **SMALL)
    assert result.computed == 0 and "computed again" not in capsys.readouterr().err
