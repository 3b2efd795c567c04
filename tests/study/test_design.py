"""The knee design search (issue 14): a small run end to end, interrupted and resumed, on local
processes and on a Dask LocalCluster; its best design is a robot whose gaits pass the gait tests."""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_same_design_table, restore_ctrl_c

import bipedknee as bk
from bipedknee.model.knee_admissibility import check_admissible
from bipedknee.model.knee_descriptors import knee_descriptors
from bipedknee.model.knee_geometry import PIVOT_NAMES, KneeGeometry
from bipedknee.study.design import (
    DesignSpace,
    design_id,
    design_knee,
    read_best_design,
    read_design_table,
)
from bipedknee.study.runner import read_table

#: A small search: 16 Sobol points (2 admissible with seed 1), one refinement of 4 designs, one
#: objective speed, a one-point reference study per robot.
SMALL = dict(
    speeds=(1.0,),
    designs=16,
    refine=1,
    refine_evaluations=4,
    seed=1,
    reference_study=dict(speeds=(1.0,), probe=False, restarts=0, sweeps=False),
    progress=False,
)


def _geometry(row) -> KneeGeometry:
    points = [(row[f"{n}_x"], row[f"{n}_z"]) for n in PIVOT_NAMES]
    return KneeGeometry(*points, assembly=row["knee_assembly"])


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("design")
    return out, design_knee(out=out, workers=2, **SMALL)


def test_small_search_end_to_end(small):
    out, result = small
    rows = read_design_table(out)
    explore = [r for r in rows if r["phase"] == "explore"]
    assert len(explore) == 16 and [r["index"] for r in explore] == list(range(16))
    assert (out / "table.csv").read_text().count("\n") == len(rows) + 1
    assert len(rows) == len(result.rows) and len(list((out / "rows").glob("*.json"))) == len(rows)
    space = DesignSpace()
    revolute = next(r for r in read_table(out / "reference") if r["robot"] == "revolute")
    for row in rows:
        geometry = _geometry(row)
        assert design_id(geometry) == row["id"]
        check = check_admissible(geometry)
        if row["status"] == "inadmissible":  # rejected before any gait, with its reasons
            assert not check.admissible and row["reason"] == "; ".join(check.reasons)
            assert row["checks"] == " ".join(check.checks)
            assert row["cost_1"] is None and row["objective"] is None
            continue
        assert check.admissible
        assert row["status"] == "ok", row["reason"]
        # the objective is C_W relative to the single-axis robot at the same speed and options
        assert row["ratio_1"] == pytest.approx(row["cost_1"] / revolute["cost"], rel=1e-12)
        assert row["objective"] == row["ratio_1"]
        descriptors = knee_descriptors(geometry, space.mass_law).as_row()
        for key in ("icr_x", "icr_z", "shortening_deficit_0.6", "hip_inertia_change"):
            assert row[key] == pytest.approx(descriptors[key], rel=1e-12, abs=1e-15)
        masses = space.mass_law.masses(geometry)
        assert row["thigh_mass"] + row["bar_b_mass"] + row["bar_d_mass"] == pytest.approx(8.1)
        assert row["bar_b_mass"] == pytest.approx(masses["bar_b_mass"])
    counts = result.counts
    assert counts["inadmissible"] == sum(
        not check_admissible(_geometry(r)).admissible for r in rows
    )
    assert counts["ok"] >= 2 and sum(counts.values()) == len(rows)
    refined = [r for r in rows if r["phase"] == "refine0"]
    assert 1 <= len(refined) <= 4  # the start itself is the exploration's row
    best = min((r for r in rows if r["status"] == "ok"), key=lambda r: r["objective"])
    assert result.best["id"] == best["id"]
    (family,) = result.families
    assert family["best_objective"] == best["objective"] <= family["start_objective"]


def test_objective_is_the_cheapest_warm_started_gait(small):
    """Each gait is an optimisation from the reference gaits: solving the best design again
    from the start that won gives the row's C_W; from the others, no lower one."""
    out, result = small
    best = result.best
    robot = bk.load_biped("fourbar", **read_best_design(out))
    starts = {}
    for row in read_table(out / "reference"):
        gait = bk.Gait.load(out / "reference" / row["gait_file"])
        starts["single-axis" if row["robot"] == "revolute" else "reconstruction"] = gait
    costs = {}
    for label, gait in starts.items():
        x0 = np.array(list(gait.metrics["parameters"].values()))
        costs[label] = bk.optimize_gait(robot, 1.0, x0=x0).cost
    if best["start_1"] in costs:
        assert costs[best["start_1"]] == pytest.approx(best["cost_1"], rel=1e-9)
    assert best["cost_1"] <= min(costs.values()) * (1 + 1e-9)


def test_best_design_is_a_loadable_robot(small):
    out, result = small
    arguments = json.loads((out / "best_design.json").read_text())
    assert arguments == read_best_design(out) == result.best_arguments
    robot = bk.load_biped("fourbar", **arguments)
    assert robot.mass == pytest.approx(66.51, abs=1e-9)  # the mass law keeps the total
    geometry = KneeGeometry.from_biped(robot)
    np.testing.assert_allclose(
        [geometry.pivot(n) for n in PIVOT_NAMES],
        [_geometry(result.best).pivot(n) for n in PIVOT_NAMES],
        atol=1e-12,
    )


def _gait_tests():
    path = Path(__file__).parents[1] / "gait" / "test_optimize.py"
    spec = importlib.util.spec_from_file_location("_design_gait_tests", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_best_design_gaits_pass_the_gait_checks(small):
    """The best design's gait from its full study passes the same checks as the default robots'
    gaits (tests/gait/test_optimize.py), and the simulation measures delta^2."""
    out, result = small
    folder = out / f"best_study_{result.best['id']}"
    (row,) = read_table(folder)
    assert row["status"] == "ok" and row["feasible"]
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
    assert gait.check(robot).ok  # every margin recomputed by the plain oracle


def test_report_states_the_answer(small):
    out, result = small
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    best = result.best
    assert f"{abs(100 * (best['objective'] - 1)):.2f} %" in md
    assert "section V claims" in md and "Families" in md and "predicts the energy" in md
    assert "| 1 | " in md.split("gaits, checked")[1] and "| ok |" in md.split("gaits, checked")[1]
    assert html.count("data:image/png;base64,") == 4  # the four figures, embedded
    for name in ("objective_vs_descriptors", "leg_shortening", "best_linkage", "cw_over_speed"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000


def test_a_complete_folder_is_not_computed_again(small):
    out, result = small
    again = design_knee(out=out, workers=1, **{**SMALL, "figures": False})
    assert again.computed == 0 and again.best["id"] == result.best["id"]
    assert again.best_arguments == result.best_arguments
    with pytest.raises(bk.StudyError, match="other parameters"):
        design_knee(out=out, workers=1, **{**SMALL, "designs": 8})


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
        assert client.status == "running"  # the caller's client, not closed
        loaded = client.run(lambda: "bipedknee.study.design" in __import__("sys").modules)
        assert any(loaded.values())  # the designs ran on the cluster's workers
    explore = [r for r in reference.rows if r["phase"] == "explore"]
    got = read_design_table(tmp_path)
    assert [r["id"] for r in got] == [r["id"] for r in explore]
    for row, ref in zip(got, explore, strict=True):
        assert row["status"] == ref["status"]
        if ref["status"] == "ok":
            assert row["objective"] == pytest.approx(ref["objective"], rel=1e-9)


def test_bad_input_is_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "never"
    for bad, match in (
        ({"speeds": ()}, "speeds"),
        ({"speeds": (1.0, 0.5)}, "increasing"),
        ({"designs": 0}, "designs"),
        ({"refine": -1}, "refine"),
        ({"scheduler": 42}, "Executor"),
        ({"space": "box"}, "DesignSpace"),
        ({"reference_study": {"nodes": 3}}, "reference_study"),
        ({"clearance": -1.0}, "clearance"),
    ):
        with pytest.raises(bk.BipedKneeError, match=match):
            design_knee(out=out, **{**SMALL, **bad})
    assert not out.exists()


def test_a_design_folder_is_data(tmp_path):
    """Reading a folder reads its own files only; a best_design.json that is not an object of
    numbers is refused."""
    (tmp_path / "best_design.json").write_text('{"l_e": "__import__(\'os\')"}')
    with pytest.raises(bk.StudyError, match="not an object of xacro arguments"):
        read_best_design(tmp_path)
    outside = tmp_path / "elsewhere.json"
    outside.write_text("[]")
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "table.json").symlink_to(outside)
    with pytest.raises(bk.InvalidInput):
        read_design_table(folder)


def test_command_line(tmp_path, capsys):
    from bipedknee.cli import main

    assert main(["design", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for default in ("(default: 0.6 1.0 1.4)", "(default: 512)", "(default: design)"):
        assert default in text
    assert main(["design", "--designs", "0", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "designs" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL])
def test_a_search_ended_part_way_leaves_no_process_and_resumes(small, tmp_path, signum):
    """Ctrl-C (or SIGKILL) during the search: the workers end with it, the lock is released (or
    taken over), and a rerun completes the same table."""
    psutil = pytest.importorskip("psutil")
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
    deadline = time.monotonic() + 180
    rows = out / "rows"
    while not (rows.is_dir() and len(list(rows.glob("*.json"))) >= 15) and proc.poll() is None:
        assert time.monotonic() < deadline, "no design finished"
        time.sleep(0.02)
    assert proc.poll() is None, "the search ended before it was interrupted"
    family = [psutil.Process(proc.pid), *psutil.Process(proc.pid).children(recursive=True)]
    assert len(family) >= 3, "the workers had not started"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    deadline = time.monotonic() + 10
    while [p for p in family if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]:
        assert time.monotonic() < deadline, "a worker outlived the search"
        time.sleep(0.05)
    if signum == signal.SIGINT:
        assert "KeyboardInterrupt" in err and not (out / "design.lock").exists()
    assert not (out / "report.md").exists()
    # a row truncated by a crash and a foreign one are computed again, with a line each
    statuses = {p: json.loads(p.read_text())["status"] for p in rows.glob("*.json")}
    assert "ok" in statuses.values()  # at least one design with gaits was finished
    bad = next(p for p, status in statuses.items() if status == "inadmissible")
    bad.write_text(bad.read_text()[:50])
    (rows / "0123456789ab.json").write_text(json.dumps({"id": "0123456789ab"}))
    resumed = design_knee(out=out, workers=2, **SMALL)
    assert any("0123456789ab" in note for note in resumed.notes)
    assert any(bad.name in note for note in resumed.notes)
    # the designs finished before the signal are not computed again
    assert resumed.computed < len([r for r in resumed.rows if r["status"] == "ok"])
    assert_same_design_table(read_design_table(out), read_design_table(small_out))


def test_rank_correlations_of_constructed_rows():
    """Objective increasing with the ICR height and decreasing with the ICR path: rho = +1 and
    -1; a descriptor missing on some rows is ranked over the others; inadmissible rows are out."""
    from bipedknee.study.design_report import DESCRIPTORS, rank_correlations

    rows = []
    for k in range(6):
        row = {c: 0.01 * ((7 * k) % 6) for c, _, _ in DESCRIPTORS}  # a permutation of 0..5
        row.update(status="ok", objective=0.9 + 0.01 * k, icr_z=-0.05 + 0.01 * k)
        row["icr_path_length"] = 0.2 - 0.03 * k if k != 2 else None
        rows.append(row)
    rows.append({**rows[0], "status": "inadmissible", "objective": None, "icr_z": 9.0})
    rho = dict(rank_correlations(rows))
    labels = {c: label for c, label, _ in DESCRIPTORS}
    assert rho[labels["icr_z"]] == pytest.approx(1.0)
    assert rho[labels["icr_path_length"]] == pytest.approx(-1.0)
    assert rho[labels["icr_x"]] == pytest.approx(1.0)  # (7k mod 6) = k: the same order
