"""The knee study: end to end, resume, bad input, Dask."""

import hashlib
import json

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.study.runner import read_table, run_study, speed_range


def snapshot(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


#: The small study of these tests: both robots, three speeds, no probe, no restarts.
SMALL = dict(
    robots=("revolute", "fourbar"),
    speeds=(0.9, 1.0, 1.1),
    workers=2,
    probe=False,
    restarts=0,
    progress=False,
)


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return out, run_study(free_limit=False, out=out, **SMALL)


def test_small_study_end_to_end(small_study):
    out, result = small_study
    rows = read_table(out)
    assert len(rows) == 6 and {r["robot"] for r in rows} == {"revolute", "fourbar"}
    assert (out / "table.csv").read_text().count("\n") == 7
    for row in rows:
        if row["status"] != "ok":
            assert row["reason"]
            continue
        gait = bk.Gait.load(out / row["gait_file"])
        assert gait.robot == row["robot"]
        assert gait.speed == pytest.approx(row["speed"], abs=1e-4)
        assert gait.cost == row["cost"] and gait.delta == row["delta"]
        assert gait.delta_h == row["delta_h"]
        assert gait.psi["stance_knee"] == row["psi_stance_knee"]
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) >= 5
    assert result.feasible_range["revolute"] is not None


def test_small_study_writes_figures_and_report(small_study):
    out, result = small_study
    assert result.report, "report not written"
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for name in ("fig04_cost", "fig05_delta", "fig09_knee_torque_velocity", "fig11_impulse"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
        assert (out / "figures" / f"{name}.svg").is_file()
    assert "data:image/png;base64," in html
    for claim in ("cost", "stability", "impulse"):
        assert claim in md.lower()


def test_interrupt_and_resume_gives_the_same_table(tmp_path, small_study):
    out_ref, _ = small_study
    out = tmp_path / "resumed"
    kwargs = dict(out=out, **SMALL)
    first = run_study(free_limit=False, max_points=2, **kwargs)
    assert first.computed == 2 and len(read_table(out)) == 2
    second = run_study(free_limit=False, **kwargs)
    assert second.computed == 4
    ref = {(r["robot"], r["speed"]): r for r in read_table(out_ref)}
    got = {(r["robot"], r["speed"]): r for r in read_table(out)}
    assert ref.keys() == got.keys()
    for key, row in ref.items():
        for col in ("status", "cost", "delta", "step_length", "impulse_norm", "delta_h"):
            a, b = row[col], got[key][col]
            if isinstance(a, float):
                np.testing.assert_allclose(b, a, rtol=1e-9)
            else:
                assert a == b
    third = run_study(free_limit=False, **kwargs)
    assert third.computed == 0  # everything resumed


def test_bad_input_writes_nothing_and_keeps_results(tmp_path, small_study):
    out, _ = small_study
    before = snapshot(out)
    with pytest.raises(bk.InvalidInput):
        run_study(free_limit=False, speeds=(), out=out, progress=False)
    with pytest.raises(bk.InvalidInput):
        run_study(free_limit=False, speeds=(1.0, 0.8), out=out, progress=False)
    with pytest.raises(bk.InvalidInput):
        run_study(free_limit=False, speeds=(-0.5, 1.0), out=out, progress=False)
    with pytest.raises(bk.RobotNotFound) as info:
        run_study(free_limit=False, robots=("kangaroo",), out=out, progress=False)
    assert "fourbar" in info.value.valid
    with pytest.raises(bk.UnknownParameter):
        run_study(free_limit=False, speeds=(1.0,), out=out, progress=False, frictoin=0.5)
    with pytest.raises(bk.StudyError):  # the folder holds a study with other options
        run_study(
            free_limit=False,
            robots=("revolute",),
            speeds=(1.0,),
            out=out,
            progress=False,
            probe=False,
            restarts=0,
            clearance=0.05,
        )
    assert snapshot(out) == before
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(bk.StudyError):
        run_study(free_limit=False, speeds=(1.0,), out=blocker / "results", progress=False)
    with pytest.raises(bk.StudyError):
        run_study(free_limit=False, speeds=(1.0,), out=blocker, progress=False)
    assert blocker.read_text() == "not a folder"


@pytest.mark.parametrize(
    "args", [(1.4, 0.4, 0.1), (0.4, 1.4, 0.0), (0.0, 1.0, 0.1), (0.4, float("nan"), 0.1)]
)
def test_speed_range_rejects_bad_ranges(args):
    with pytest.raises(bk.InvalidInput):
        speed_range(*args)


def test_speed_range_default():
    speeds = speed_range()
    assert len(speeds) == 11 and speeds[0] == 0.4 and speeds[-1] == 1.4


def test_study_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        result = run_study(
            free_limit=False,
            robots=("revolute",),
            speeds=(0.9, 1.0),
            out=tmp_path,
            probe=False,
            restarts=0,
            progress=False,
            figures=False,
            scheduler=cluster.scheduler_address,
        )
    rows = read_table(tmp_path)
    assert [r["speed"] for r in rows] == [0.9, 1.0]
    assert all(r["status"] == "ok" for r in rows)
    assert result.computed == 2
    manifest = json.loads((tmp_path / "study.json").read_text())
    assert manifest["format"] == "bipedknee-study/1"


def test_each_worker_thread_has_its_own_robot():
    # a Biped holds Pinocchio data: threads of one process must not share it
    import threading

    from bipedknee.study.worker import study_biped

    mine = study_biped("revolute")
    assert study_biped("revolute") is mine
    other = []
    thread = threading.Thread(target=lambda: other.append(study_biped("revolute")))
    thread.start()
    thread.join()
    assert other[0] is not mine and other[0].model is not mine.model


def test_robot_arguments_build_the_robot_of_every_point(tmp_path):
    """``robot_arguments`` (``study --fourbar-args``): the points are those of the robot built
    with the arguments, the gait files record them, and a folder holds one set."""
    from bipedknee.cli import main
    from bipedknee.model.knee_geometry import KneeGeometry

    arguments = KneeGeometry.open_variant().xacro_arguments()
    tiny = dict(robots=("fourbar",), speeds=(1.0,), probe=False, restarts=0, sweeps=False)
    run_study(
        free_limit=False,
        out=tmp_path,
        workers=1,
        progress=False,
        robot_arguments={"fourbar": arguments},
        **tiny,
    )
    (row,) = read_table(tmp_path)
    gait = bk.Gait.load(tmp_path / row["gait_file"])
    assert gait.robot == "fourbar"
    assert gait.robot_parameters == pytest.approx(arguments)
    direct = bk.optimize_gait(bk.load_biped("fourbar", **arguments), 1.0)
    assert row["cost"] == pytest.approx(direct.cost, rel=1e-9)
    default = bk.optimize_gait(bk.load_biped("fourbar"), 1.0)
    assert abs(row["cost"] / default.cost - 1) > 1e-3  # another knee, another gait
    with pytest.raises(bk.StudyError, match="robot arguments"):
        run_study(free_limit=False, out=tmp_path, workers=1, progress=False, **tiny)
    with pytest.raises(bk.InvalidInput, match="a robot of the study"):
        run_study(free_limit=False, out=tmp_path / "x", robot_arguments={"revolute": {}}, **tiny)
    assert not (tmp_path / "x").exists()
    # the command line reads the arguments from a JSON file (a design's best_design.json)
    path = tmp_path / "best.json"
    path.write_text(json.dumps(arguments))
    out = tmp_path / "cli"
    code = main(
        ["study", "--robots", "fourbar", "--speed-min", "1.0", "--speed-max", "1.0",
         "--restarts", "0", "--no-probe", "--no-sweeps", "--no-free-limit", "--workers", "1",
         "--quiet",
         "--fourbar-args", str(path), "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    assert read_table(out)[0]["cost"] == pytest.approx(row["cost"], rel=1e-12)
    path.write_text("[1, 2]")
    assert main(["study", "--fourbar-args", str(path), "--out", str(tmp_path / "y")]) == 2
