"""The convergence run (bipedknee.study.convergence): C_W against the gait family."""

import json
import math

import pytest

import bipedknee as bk
from bipedknee.exceptions import InvalidInput, StudyError
from bipedknee.study import convergence
from bipedknee.study.convergence import ConvergenceRow, converged_degree, run_convergence

SMALL = dict(robots=("revolute",), speeds=(1.0,), degrees=(3, 4), free=False, workers=1)


def row(speed, family, cost, checked=True):
    degree = None if family == "free" else int(family[6:])
    return ConvergenceRow("r", speed, family, degree, cost, checked, "", 0.0, "")


def test_the_converged_degree_is_the_lowest_within_one_percent_at_every_speed():
    rows = [
        row(0.6, "bezier3", 40.0), row(0.6, "bezier4", 30.5), row(0.6, "bezier5", 30.2),
        row(0.6, "free", 30.0),
        row(1.0, "bezier3", 50.0), row(1.0, "bezier4", 40.3), row(1.0, "bezier5", 40.3),
        row(1.0, "free", 40.0),
    ]  # fmt: skip
    # 1 %: 30.3 at 0.6 m/s (degree 5 first), 40.4 at 1.0 m/s (degree 4 first)
    assert converged_degree(rows, "r", (0.6, 1.0), (3, 4, 5)) == 5
    assert converged_degree(rows, "r", (1.0,), (3, 4, 5)) == 4
    assert converged_degree(rows, "r", (0.6, 1.0), (3, 4)) is None
    # a free gait that fails its check leaves nothing to compare with
    rows[3] = row(0.6, "free", 30.0, checked=False)
    assert converged_degree(rows, "r", (0.6, 1.0), (3, 4, 5)) is None


def test_the_report_says_how_converged_each_free_gait_is(tmp_path):
    """The report's table of the free gaits reads each one's weight, mesh and stop record from
    its gait file; a failed gait, a virtual one and a file without a stop record are handled."""
    from bipedknee.study.convergence_report import _free_convergence

    stop = {"criterion": "max_intervals", "weight": "refused", "mesh_change": 0.00117}
    record = {"torque_rate_weight": 1e-7, "intervals": 80, "stages": [{}] * 7, "stop": stop}
    (tmp_path / "a.json").write_text(json.dumps({"metrics": {"free_trajectory": record}}))
    old = {k: v for k, v in record.items() if k != "stop"}
    (tmp_path / "b.json").write_text(json.dumps({"metrics": {"free_trajectory": old}}))
    rows = [
        ConvergenceRow("r", 1.0, "free", None, 27.0, True, "", 0.0, "a.json"),
        ConvergenceRow("r", 1.4, "free", None, 48.0, True, "", 0.0, "b.json"),
        ConvergenceRow("r", 0.6, "free", None, math.nan, False, "no gait", 0.0, ""),
        ConvergenceRow("r", 1.0, "bezier3", 3, 47.0, True, "", 0.0, "a.json"),
    ]
    assert _free_convergence(tmp_path, rows) == [
        ("r", "1", "1e-07", "80", "max_intervals", "refused", "0.117", "7"),
        ("r", "1.4", "1e-07", "80", "-", "-", "-", "7"),
    ]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("convergence") / "run"
    return out, run_convergence(out=out, **SMALL)


def test_a_small_run_end_to_end(small_run):
    out, result = small_run
    assert [r.family for r in result.rows] == ["bezier3", "bezier4"]
    cubic, quartic = result.rows
    assert cubic.ok and quartic.ok
    assert abs(cubic.cost - 46.97) < 0.05  # the seed reproduction's gait at 1 m/s
    assert quartic.cost <= cubic.cost  # the chain: degree 4 starts from the cubic elevated
    robot = bk.load_biped("revolute")
    for r in result.rows:  # every number is a gait in the folder that passes its check
        gait = bk.Gait.load(out / r.gait_file)
        assert gait.cost == r.cost and gait.virtual_constraints.degree == r.degree
        assert gait.check(robot).ok
    table = json.loads((out / "table.json").read_text())
    assert [t["cost"] for t in table] == [r.cost for r in result.rows]
    report = (out / "report.md").read_text()
    assert f"{cubic.cost:.2f}" in report and f"{quartic.cost:.2f}" in report
    assert "no checked free-trajectory gait" in report
    assert (out / "report.html").is_file()


def test_a_rerun_resumes_and_a_changed_gait_is_computed_again(small_run):
    out, first = small_run
    again = run_convergence(out=out, **SMALL)
    assert again.computed == 0 and again.rows == first.rows
    path = out / first.rows[1].gait_file
    path.write_text(path.read_text().replace('"cost": ', '"cost": 1', 1))
    repaired = run_convergence(out=out, **SMALL)
    assert repaired.computed == 1
    assert [r.cost for r in repaired.rows] == [r.cost for r in first.rows]


def test_a_resumed_gait_that_fails_its_check_is_computed_again(small_run, tmp_path):
    """A stored margin edited and the row's hash updated: only the oracle can tell, and the
    resume puts every gait it keeps through it."""
    import hashlib
    import shutil

    out, first = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    gait_path = copy / first.rows[0].gait_file
    data = json.loads(gait_path.read_text())
    entry = data["metrics"]["constraints"]["clearance"]
    entry["margin"] += 0.01 * entry["scale"]
    gait_path.write_text(json.dumps(data))
    (row_path,) = (copy / "rows").glob("*.json")
    record = json.loads(row_path.read_text())
    record["gaits"][0]["gait_sha256"] = hashlib.sha256(gait_path.read_bytes()).hexdigest()
    row_path.write_text(json.dumps(record))
    again = run_convergence(out=copy, **SMALL)
    assert again.computed == 1
    assert [r.cost for r in again.rows] == [r.cost for r in first.rows]
    assert bk.Gait.load(copy / first.rows[0].gait_file).check(bk.load_biped("revolute")).ok


def test_a_run_with_other_options_is_refused(small_run):
    out, _ = small_run
    with pytest.raises(StudyError):
        run_convergence(out=out, clearance=0.04, **SMALL)


@pytest.mark.parametrize(
    "changes",
    [
        dict(degrees=(3, 9)),
        dict(degrees=()),
        dict(speeds=(-1.0,)),
        dict(speeds=(math.nan,)),
        dict(robots=("nobody",)),
        dict(bezier_degree=5),
        dict(family="free"),
        dict(speeds=tuple(0.1 * k for k in range(1, 70))),
    ],
)
def test_bad_input_is_refused_before_anything_is_written(tmp_path, changes):
    arguments = {**SMALL, **changes}
    with pytest.raises(InvalidInput):
        run_convergence(out=tmp_path / "never", **arguments)
    assert not (tmp_path / "never").exists()


def test_the_defaults_are_the_cli_s():
    from bipedknee.cli import build_parser

    args = build_parser().parse_args(["convergence"])
    assert tuple(args.robots) == convergence.DEFAULT_ROBOTS
    assert tuple(args.speeds) == convergence.DEFAULT_SPEEDS == (0.6, 1.0, 1.4)
    assert tuple(args.degrees) == convergence.DEFAULT_DEGREES == (3, 4, 5, 6, 7, 8)
    assert args.out == convergence.DEFAULT_OUT and not args.no_free


@pytest.mark.slow
def test_the_free_limit_is_found_checked_and_compared(tmp_path):
    """One point with the free-trajectory gait (started from the highest degree's gait): it
    passes its own check, and the report compares every degree with it."""
    out = tmp_path / "free"
    result = run_convergence(out=out, **{**SMALL, "free": True})
    families = {r.family: r for r in result.rows}
    assert set(families) == {"bezier3", "bezier4", "free"}
    free = families["free"]
    assert free.ok and free.degree is None
    gait = bk.Gait.load(out / free.gait_file)
    assert gait.family == "free" and gait.delta is None  # eq. (29) is the zero dynamics'
    assert gait.check(bk.load_biped("revolute")).ok
    # the free problem holds the cubic's gait as a feasible point: far below the cubic
    assert free.cost < 0.8 * families["bezier3"].cost
    gap = result.gap("revolute", 1.0, "bezier4")
    assert gap == pytest.approx(families["bezier4"].cost / free.cost - 1, rel=1e-12)
    report = (out / "report.md").read_text()
    assert "bezier4 - free" in report and f"{100 * gap:+.2f}" in report
    stop = gait.metrics["free_trajectory"]["stop"]
    assert "How converged each free-trajectory gait is" in report
    assert stop["criterion"].replace("_", "\\_") in report  # Markdown escapes the underscore
    expected = 4 if gap <= convergence.CONVERGED else None
    assert result.converged_degree == {"revolute": expected}
