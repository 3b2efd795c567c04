"""Return sweeps of the study, on a fake solver with two families of gaits."""

import json

import pytest
from _gaits import gait

import bipedknee.study.runner as study
from bipedknee.gait.result import Gait
from bipedknee.study import rows
from bipedknee.study.runner import read_table, run_study

SPEEDS = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def family_cost(family: str, speed: float) -> float:
    """Family B is cheaper up to 0.6 m/s, family A above."""
    return (
        10 * speed if family == "A" else 10 * speed - 1 if speed <= 0.6 + 1e-9 else 10 * speed + 1
    )


def fake_solver(calls):
    template = gait("revolute").to_dict()

    def solve_point(robot, speed, options, restarts, x0, arguments=None, reuse=None):
        # the chains (restarts > 0) find family A, except at 0.4 m/s; a sweep (restarts = 0,
        # warm start only) stays in the family of its warm start, marked in the first parameter
        if restarts == 0:
            family = "B" if x0[0] == 1.0 else "A"
        else:
            family = "B" if speed == 0.4 else "A"
        calls.append((speed, restarts, family))
        data = json.loads(json.dumps(template))
        data["speed"], data["cost"] = speed, family_cost(family, speed)
        names = list(data["metrics"]["parameters"])
        data["metrics"]["parameters"][names[0]] = 1.0 if family == "B" else 0.0
        g = Gait.from_dict(data)
        return {
            "row": rows.gait_row(g, robot, speed, 0.0),
            "gait": g.to_dict(),
            "parameters": list(g.metrics["parameters"].values()),
        }

    return solve_point


@pytest.fixture
def fake(monkeypatch):
    calls = []
    monkeypatch.setattr(study, "solve_point", fake_solver(calls))
    # the fake's gaits are one gait relabelled (speed and cost edited), which the resume's fit
    # check rightly finds not to be the robot's gaits at those speeds: these tests are about
    # the sweeps' bookkeeping, so the check is left out
    monkeypatch.setattr(rows, "check_fit", lambda out, row, arguments: None)
    return calls


def run(out, **kwargs):
    return run_study(
        free_limit=False,
        robots=("revolute",),
        speeds=SPEEDS,
        out=out,
        workers=1,
        probe=False,
        progress=False,
        figures=False,
        **kwargs,
    )


def test_sweeps_carry_a_cheaper_family_and_stop_where_it_is_no_longer_cheaper(tmp_path, fake):
    result = run(tmp_path)
    rows = {r["speed"]: r for r in read_table(tmp_path)}
    expected = {0.4: "B", 0.5: "B", 0.6: "B", 0.7: "A", 0.8: "A", 0.9: "A"}
    for speed, family in expected.items():
        assert rows[speed]["cost"] == pytest.approx(family_cost(family, speed))
        g = Gait.load(tmp_path / rows[speed]["gait_file"])  # the row points to its gait
        assert g.cost == pytest.approx(rows[speed]["cost"])
    files = sorted(p.name for p in (tmp_path / "gaits").iterdir())
    assert files == sorted(r["gait_file"].split("/")[1] for r in rows.values())  # no stale files
    assert rows[0.5]["start"] == "sweep up from 0.4 m/s"
    assert rows[0.6]["start"] == "sweep up from 0.5 m/s"
    # up from 0.4 (B): 0.5 and 0.6 improved, B is worse at 0.7, so 0.8 and 0.9 start from A;
    # down from 0.9 (A): every point starts from the best gait above it
    sweep_calls = [(s, f) for s, r, f in fake if r == 0]
    up = [(0.5, "B"), (0.6, "B"), (0.7, "B"), (0.8, "A"), (0.9, "A")]
    down = [(0.8, "A"), (0.7, "A"), (0.6, "A"), (0.5, "B"), (0.4, "B")]
    assert sweep_calls == up + down
    assert result.revisited == 10 and result.computed == len(SPEEDS)
    state = json.loads((tmp_path / "sweeps.json").read_text())
    assert all(s["finished"] for s in state.values())


def test_a_rerun_resumes_finished_sweeps_without_solving(tmp_path, fake):
    run(tmp_path)
    table = read_table(tmp_path)
    fake.clear()
    again = run(tmp_path)
    assert fake == [] and again.revisited == 0 and again.computed == 0
    assert read_table(tmp_path) == table


def test_interrupted_sweeps_resume_to_the_same_table(tmp_path, fake):
    reference = tmp_path / "ref"
    run(reference)
    out = tmp_path / "cut"
    run(out, sweeps=False)  # the chains only
    assert not (out / "sweeps.json").exists()
    run(out)  # the sweeps of the existing chains
    assert read_table(out) == read_table(reference)


def test_no_sweeps(tmp_path, fake):
    result = run(tmp_path, sweeps=False)
    assert result.revisited == 0
    assert all(r == 2 for _, r, _ in fake)


@pytest.mark.slow
def test_sweeps_of_a_global_search_reuse_its_starts_to_the_same_table(tmp_path, monkeypatch):
    """A sweep re-solving a point of a global search takes where the point's global starts
    ended from its gait (bipedknee.gait.search_record) instead of running them again: the
    table is the one of a study that runs them."""
    small = dict(
        robots=("revolute", "fourbar"),
        speeds=(0.9, 1.0),
        workers=2,
        probe=False,
        restarts=0,
        progress=False,
        search="global",
        global_starts=4,
        check_points=41,
    )
    handed = []
    real = study.global_record
    monkeypatch.setattr(
        study, "global_record", lambda out, row: handed.append(real(out, row)) or handed[-1]
    )
    run_study(free_limit=False, out=tmp_path / "reused", **small)
    # every sweep re-solve (one per robot and direction here) was handed its point's starts
    assert len(handed) == 4 and all(r and len(r["starts"]) == 4 for r in handed)
    monkeypatch.setattr(study, "global_record", lambda out, row: None)
    run_study(free_limit=False, out=tmp_path / "run", **small)
    reused, run = read_table(tmp_path / "reused"), read_table(tmp_path / "run")
    assert len(reused) == len(run) == 4
    for a, b in zip(reused, run):
        for column in ("robot", "speed", "status", "cost", "delta", "step_length", "start"):
            assert a[column] == b[column], column
    sweeps = json.loads((tmp_path / "reused" / "sweeps.json").read_text())
    assert sweeps  # the sweeps ran
    solved = [Gait.load(p) for p in (tmp_path / "reused" / "gaits").glob("*.json")]
    assert all(g.metrics["search"]["global_record"]["starts"] for g in solved)
