"""The single-axis knee's design search: a small run end to end, interrupted and
resumed, on local processes and on a Dask LocalCluster; its best design is a loadable robot whose
gaits pass the same checks as the default robots' gaits; ``study --revolute-args`` takes it."""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_same_design_table, restore_ctrl_c, signal_when

import bipedknee as bk
from bipedknee.model.knee_axis import (
    DEFAULT_AXIS_BOX,
    LENGTH_SCALED,
    SEED_SHIN,
    SEED_THIGH,
    AxisBox,
    KneeAxis,
    check_admissible,
)
from bipedknee.study.axis_design import AxisDesignSpace, axis_id
from bipedknee.study.design import DesignSpace, design_knee, read_best_design, read_design_table
from bipedknee.study.runner import read_table

#: A small search: 8 Sobol points of the default box, one refinement of 3 designs, one
#: objective speed, a one-point reference study per robot, 41 check points per gait.
SMALL = dict(
    knee="revolute",
    speeds=(1.0,),
    designs=8,
    refine=1,
    refine_evaluations=3,
    seed=1,
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
    progress=False,
    check_points=41,
)


def _axis(row) -> KneeAxis:
    return KneeAxis(row["knee_axis_x"], row["knee_axis_z"])


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("axis_design")
    return out, design_knee(out=out, workers=2, **SMALL)


def test_small_search_end_to_end(small):
    out, result = small
    rows = read_design_table(out)
    explore = [r for r in rows if r["phase"] == "explore"]
    assert len(explore) == 8 and [r["index"] for r in explore] == list(range(8))
    assert len(rows) == len(result.rows) and len(list((out / "rows").glob("*.json"))) == len(rows)
    (revolute,) = [r for r in read_table(out / "reference") if r["robot"] == "revolute"]
    for row in rows:
        axis = _axis(row)
        assert axis_id(axis) == row["id"]
        check = check_admissible(axis)
        assert row["status"] != "inadmissible" or not check.admissible
        # the straight leg keeps 0.998 m whatever the axis; the default law keeps the masses
        assert row["thigh_length"] == pytest.approx(0.497 - axis.z, abs=1e-15)
        assert row["thigh_length"] + row["shin_length"] == pytest.approx(0.998, abs=1e-15)
        assert (row["thigh_mass"], row["shin_mass"]) == (8.1, 3.48)
        if row["status"] != "ok":
            assert row["objective"] is None and row["reason"]
            continue
        assert check.admissible
        # the objective is C_W relative to the default single axis at the same speed
        assert row["ratio_1"] == pytest.approx(row["cost_1"] / revolute["cost"], rel=1e-12)
        assert row["objective"] == row["ratio_1"]
    # the Sobol points are those of scipy's sequence mapped to the default box
    from scipy.stats import qmc

    u = qmc.Sobol(2, scramble=True, seed=1).random(8)
    (x0, x1), (z0, z1) = DEFAULT_AXIS_BOX.x_range, DEFAULT_AXIS_BOX.z_range
    np.testing.assert_allclose(
        [[r["knee_axis_x"], r["knee_axis_z"]] for r in explore],
        np.column_stack([x0 + u[:, 0] * (x1 - x0), z0 + u[:, 1] * (z1 - z0)]),
        rtol=0,
        atol=1e-15,
    )
    assert result.counts.get("ok", 0) >= 2
    best = min((r for r in rows if r["status"] == "ok"), key=lambda r: r["objective"])
    assert result.best["id"] == best["id"]
    (family,) = result.families
    assert family["best_objective"] == best["objective"] <= family["start_objective"]
    refined = [r for r in rows if r["phase"] == "refine0"]
    assert 1 <= len(refined) <= 3


def test_objective_is_the_cheapest_warm_started_gait(small):
    """The best axis's gait is an optimisation from the reference gaits: solving it again from
    the start that won gives the row's C_W, and no start gives a lower one."""
    out, result = small
    best = result.best
    robot = bk.load_biped("revolute", **read_best_design(out))
    costs = {}
    for row in read_table(out / "reference"):
        gait = bk.Gait.load(out / "reference" / row["gait_file"])
        x0 = np.array(list(gait.metrics["parameters"].values()))
        label = "single-axis" if row["robot"] == "revolute" else "reconstruction"
        costs[label] = bk.optimize_gait(robot, 1.0, x0=x0, check_points=41).cost
    if best["phase"] != "explore":  # a refinement's design also starts from its family's gait
        (family,) = result.families
        start = json.loads((out / "rows" / f"{family['start']}.json").read_text())
        x0 = np.array(start["parameters"]["1"])
        costs["family"] = bk.optimize_gait(robot, 1.0, x0=x0, check_points=41).cost
    assert costs[best["start_1"]] == pytest.approx(best["cost_1"], rel=1e-9)
    assert best["cost_1"] <= min(costs.values()) * (1 + 1e-9)


def test_best_design_is_a_loadable_robot(small):
    out, result = small
    arguments = json.loads((out / "best_design.json").read_text())
    assert arguments == read_best_design(out) == result.best_arguments
    assert set(arguments) == {"knee_axis_x", "knee_axis_z"}  # the "keep" law adds nothing
    robot = bk.load_biped("revolute", **arguments)
    assert robot.mass == pytest.approx(66.51, abs=1e-9)
    axis = KneeAxis.from_biped(robot)  # read back from the Pinocchio model
    np.testing.assert_allclose(axis.point, _axis(result.best).point, rtol=0, atol=1e-12)
    assert check_admissible(axis).admissible


def _gait_tests():
    path = Path(__file__).parents[1] / "gait" / "test_optimize.py"
    spec = importlib.util.spec_from_file_location("_axis_design_gait_tests", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_best_design_gaits_pass_the_gait_checks(small):
    """The best axis's gait from its full study passes the same checks as the default robots'
    gaits (tests/gait/test_optimize.py), the oracle, and the simulation measures delta^2."""
    out, result = small
    folder = out / f"best_study_{result.best['id']}"
    (row,) = read_table(folder)
    assert row["robot"] == "revolute" and row["status"] == "ok" and row["feasible"]
    gait = bk.Gait.load(folder / row["gait_file"])
    assert gait.robot_parameters == pytest.approx(result.best_arguments)
    robot = gait.load_robot()
    pair = (robot, gait)
    checks = _gait_tests()
    for name in (
        "test_gait_is_feasible_and_at_the_requested_speed",
        "test_unactuated_force_vanishes",
        "test_polynomials_meet_boundary_values_and_slopes",
        "test_impact_and_leg_exchange_return_to_the_start",
        "test_sigma_and_f_along_the_step",
        "test_cost_matches_an_independent_quadrature",
        "test_actuated_velocity_is_power_consistent",
        "test_constraints_hold_on_the_samples",
        "test_delta_h_and_impulse_metrics",
    ):
        getattr(checks, name)(pair)
    sim = bk.simulate(gait, steps=10, perturbation=0.05)
    assert abs(sim.multiplier - gait.delta**2) < 0.05
    assert gait.check(robot).ok


def test_report_states_the_answer(small):
    out, result = small
    md = (out / "report.md").read_text()
    best = result.best
    assert f"{abs(100 * (best['objective'] - 1)):.2f} %" in md
    assert f"{1000 * best['knee_axis_z']:+.1f} mm above K\\_s" in md
    assert "| ok |" in md.split("gaits, checked")[1]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2
    for name in ("objective_over_box", "cw_over_speed"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000


def test_a_complete_folder_is_not_computed_again(small):
    out, result = small
    again = design_knee(out=out, workers=1, **{**SMALL, "figures": False})
    assert again.computed == 0 and again.best["id"] == result.best["id"]
    with pytest.raises(bk.StudyError, match="other parameters"):
        design_knee(out=out, workers=1, **{**SMALL, "designs": 4})
    with pytest.raises(bk.StudyError, match="other parameters"):  # a four-bar search elsewhere
        design_knee(out=out, workers=1, **{**SMALL, "knee": "fourbar"})


def test_a_tampered_row_is_computed_again(small, tmp_path):
    """A row whose C_W was edited (and its ratio and objective with it) is not believed: its
    gait file's C_W differs, the design is computed again and the best is the true one."""
    import shutil

    out, result = small
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    path = copy / "rows" / f"{result.best['id']}.json"
    record = json.loads(path.read_text())
    record["cost_1"] *= 0.5
    record["ratio_1"] *= 0.5
    record["objective"] *= 0.5
    path.write_text(json.dumps(record))
    again = design_knee(out=copy, workers=1, **{**SMALL, "figures": False, "study": False})
    assert any(path.name in note and "gait file" in note for note in again.notes)
    assert again.computed == 1
    assert again.best["objective"] == pytest.approx(result.best["objective"], rel=1e-9)


def test_bad_input_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "never"
    for bad, match in (
        ({"knee": "hinge"}, "knee"),
        ({"space": DesignSpace()}, "AxisDesignSpace"),
        ({"knee": "fourbar", "space": AxisDesignSpace()}, "DesignSpace"),
        ({"designs": 0}, "designs"),
        ({"speeds": ()}, "speeds"),
    ):
        with pytest.raises(bk.BipedKneeError, match=match):
            design_knee(out=out, **{**SMALL, **bad})
    assert not out.exists()
    with pytest.raises(bk.InvalidInput, match="box"):
        AxisDesignSpace(box=(0.0, 1.0))
    with pytest.raises(bk.InvalidInput, match="z_range"):
        AxisBox((-0.1, 0.1), (0.1, -0.1))


def test_the_length_law_space():
    """Masses of the alternative law in a row: each segment stretched at its linear density,
    k m (hand calculation), and the xacro arguments that carry them."""
    space = AxisDesignSpace(mass_law=LENGTH_SCALED)
    axis = KneeAxis(0.02, -0.05)
    row, admissible = space.design_row(axis, "explore", 0)
    assert admissible and row["id"] == axis_id(axis)
    assert row["thigh_mass"] == pytest.approx(8.1 * (0.497 + 0.05) / 0.497, rel=1e-12)
    assert row["shin_mass"] == pytest.approx(3.48 * (0.501 - 0.05) / 0.501, rel=1e-12)
    arguments = space.xacro_arguments(axis)
    assert arguments["knee_axis_z"] == -0.05 and arguments["thigh_mass"] == row["thigh_mass"]
    robot = bk.load_biped("revolute", **arguments)
    total = 66.51 + 2 * (row["thigh_mass"] - SEED_THIGH.mass + row["shin_mass"] - SEED_SHIN.mass)
    assert robot.mass == pytest.approx(total, rel=1e-12)
    assert space.to_dict()["mass_law"] == "length" != AxisDesignSpace().to_dict()["mass_law"]
    # an axis outside the box is recorded with its reason, never walked
    row, admissible = space.design_row(KneeAxis(0.0, -0.3), "explore", 1)
    assert not admissible and row["status"] == "inadmissible" and "box" in row["checks"]


def test_command_line(small, tmp_path, capsys):
    from bipedknee.cli import main

    assert main(["design", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--knee {fourbar,revolute}" in text and "32 single axes" in text
    for argv in (
        ["design", "--knee", "revolute", "--designs", "0"],
        ["design", "--knee", "revolute", "--box", "0.1", "-0.1", "0", "0.1"],
        ["design", "--box", "-0.1", "0.1", "-0.1", "0.1"],  # a four-bar search has no axis box
    ):
        assert main([*argv, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
    assert not (tmp_path / "x").exists()
    # the best design's file drives a study of the single axis
    out, result = small
    study = tmp_path / "study"
    argv = ["study", "--robots", "revolute", "--speed-min", "1.0", "--speed-max", "1.0",
            "--no-probe", "--no-sweeps", "--no-free-limit", "--restarts", "0", "--quiet", "--out",
            str(study),
            "--revolute-args", str(out / "best_design.json"), "--option", "check_points=41",
            ]  # fmt: skip
    assert main(argv) == 0
    (row,) = read_table(study)
    gait = bk.Gait.load(study / row["gait_file"])
    assert gait.robot_parameters == pytest.approx(result.best_arguments)
    (same,) = read_table(out / f"best_study_{result.best['id']}")  # the same study settings
    assert row["cost"] == pytest.approx(same["cost"], rel=1e-9)
    bad = tmp_path / "bad.json"
    bad.write_text('{"knee_axis_z": "down"}')
    assert main([*argv[:-4], "--revolute-args", str(bad)]) == 2
    assert "--revolute-args" in capsys.readouterr().err


@pytest.mark.slow
def test_dask_local_cluster(small, tmp_path):
    distributed = pytest.importorskip("distributed")
    _, reference = small
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        design_knee(out=tmp_path, scheduler=client, **{**SMALL, "refine": 0})
        assert client.status == "running"
        loaded = client.run(lambda: "bipedknee.study.axis_design" in __import__("sys").modules)
        assert any(loaded.values())  # the designs ran on the cluster's workers
    explore = [r for r in reference.rows if r["phase"] == "explore"]
    got = read_design_table(tmp_path)
    assert [r["id"] for r in got] == [r["id"] for r in explore]
    for row, ref in zip(got, explore, strict=True):
        assert row["status"] == ref["status"]
        if ref["status"] == "ok":
            assert row["objective"] == pytest.approx(ref["objective"], rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL])
def test_a_search_ended_part_way_leaves_no_process_and_resumes(small, tmp_path, signum):
    """A signal during the search: the workers end with it, and a rerun completes the same
    table without computing the finished designs again."""
    pytest.importorskip("psutil")
    small_out, _ = small
    out = tmp_path / "design"
    script = (
        "import sys; from bipedknee.study.design import design_knee; "
        f"design_knee(out=sys.argv[1], workers=2, **{SMALL!r})"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(out)],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=restore_ctrl_c,
    )
    rows = out / "rows"
    err, _ = signal_when(
        proc, lambda: rows.is_dir() and len(list(rows.glob("*.json"))) >= 3, "3 designs", signum
    )
    if signum == signal.SIGINT:
        assert "KeyboardInterrupt" in err and not (out / "design.lock").exists(), err[-2000:]
    assert not (out / "report.md").exists() and not (out / "best_design.json").exists()
    finished = len(list(rows.glob("*.json")))
    resumed = design_knee(out=out, workers=2, **SMALL)
    assert resumed.computed <= len(resumed.rows) - finished + 1  # finished ones kept
    assert_same_design_table(read_design_table(out), read_design_table(small_out))
    assert read_best_design(out) == read_best_design(small_out)


def test_the_worker_gives_a_robot_that_cannot_be_built_its_reason_and_no_gait():
    """An axis 0.6 m below the knee point leaves a shin of 0.501 - 0.6 = -0.099 m (the seed's
    shin, 0.501 m): the worker's result says why, holds no gait and no descriptor, and its
    time; an axis that builds but has no warm start at a speed holds that speed's reason."""
    from bipedknee.study.axis_design import evaluate_axis

    out = evaluate_axis(0.0, -0.6, "keep", [1.0], {}, [[("test", [0.0])]])
    assert (out["descriptors"], out["speeds"]) == ({}, {})
    assert out["reason"].startswith("InvalidInput: ") and "shin -0.099 m" in out["reason"]
    assert out["wall_time"] >= 0.0
    out = evaluate_axis(0.0, 0.0, "keep", [1.0], {}, [[]])
    assert (out["reason"], out["speeds"]) == ("", {"1": {"reason": "no start"}})
