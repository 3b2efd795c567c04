"""The knee design search: a small run end to end, interrupted and resumed, on local
processes and on a Dask LocalCluster; its best design is a robot whose gaits pass the gait tests."""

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
        loaded = client.run(lambda: "bipedknee.study.design_space" in __import__("sys").modules)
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
    for default in ("(default: 0.6 1.0 1.4)", "default 512 four-bars", "(default: design)"):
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
        proc, lambda: rows.is_dir() and len(list(rows.glob("*.json"))) >= 15, "15 designs", signum
    )
    if signum == signal.SIGINT:
        assert "KeyboardInterrupt" in err and not (out / "design.lock").exists(), err[-2000:]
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


# --------------------------------------------------------------- rows backed by gaits
def _copy(small, tmp_path):
    import shutil

    out, result = small
    copy = tmp_path / "design"
    shutil.copytree(out, copy)
    return copy, result


def _tamper_samples(path: Path) -> str:
    """Scale a gait file's torque samples by 1 %, leaving its cost and margins: only the oracle
    can tell. Returns the new file's SHA-256."""
    import hashlib

    data = json.loads(path.read_text())
    data["samples"]["torque"] = (1.01 * np.array(data["samples"]["torque"])).tolist()
    path.write_text(json.dumps(data))
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_rows_record_their_gaits(small):
    """Every scored design's row names its gait file at each objective speed with its SHA-256;
    the gait is the design's own four-bar and holds the row's C_W and delta."""
    import hashlib

    out, result = small
    space = DesignSpace()
    scored = [r for r in read_design_table(out) if r["status"] == "ok"]
    assert len(scored) >= 2
    for row in scored:
        record = json.loads((out / "rows" / f"{row['id']}.json").read_text())
        assert row["gait_1"] == record["gait_1"] == f"gaits/{row['id']}_v1.000.json"
        path = out / row["gait_1"]
        assert record["gait_sha256"] == {"1": hashlib.sha256(path.read_bytes()).hexdigest()}
        gait = bk.Gait.load(path)
        assert gait.cost == row["cost_1"] and gait.delta == row["delta_1"]
        expected = _geometry(row).xacro_arguments(space.mass_law)
        assert gait.robot == "fourbar"
        assert gait.robot_parameters == pytest.approx(expected, rel=1e-12, abs=1e-15)
    for row in read_design_table(out):
        if row["status"] == "inadmissible":
            assert row["gait_1"] is None


def test_a_tampered_row_is_computed_again_and_is_not_the_best(small, tmp_path, capsys):
    """A row whose objective and ratio say 0.5 (nothing else edited) is found on the rerun of the
    same search (its ratio is not its C_W over the single axis's), computed again with one line
    saying so, and the best design stays the one the search found."""
    out, result = _copy(small, tmp_path)
    worst = max((r for r in result.rows if r["status"] == "ok"), key=lambda r: r["objective"])
    assert worst["id"] != result.best["id"] and worst["objective"] > result.best["objective"]
    path = out / "rows" / f"{worst['id']}.json"
    record = json.loads(path.read_text())
    record["objective"] = record["ratio_1"] = 0.5
    path.write_text(json.dumps(record))
    capsys.readouterr()
    again = design_knee(out=out, workers=1, **SMALL)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if worst["id"] in line]
    assert len(lines) == 1 and "is not its C_W over the single axis's" in lines[0], err
    assert "computed again" in lines[0]
    assert again.computed == 1
    assert again.best["id"] == result.best["id"]
    assert again.best["objective"] == pytest.approx(result.best["objective"], rel=1e-12)
    (fixed,) = [r for r in read_design_table(out) if r["id"] == worst["id"]]
    revolute = next(r for r in read_table(out / "reference") if r["robot"] == "revolute")
    assert fixed["objective"] == pytest.approx(worst["objective"], rel=1e-9)
    assert fixed["ratio_1"] == pytest.approx(fixed["cost_1"] / revolute["cost"], rel=1e-12)
    md = (out / "report.md").read_text()
    assert "50.00 %" not in md
    assert f"{abs(100 * (result.best['objective'] - 1)):.2f} %" in md
    assert read_best_design(out) == result.best_arguments


def test_a_row_whose_cost_is_not_its_gait_s_is_computed_again(small, tmp_path):
    """C_W, ratio and objective edited together (consistent with each other and the reference):
    the row's C_W is not its gait file's, and the design is computed again."""
    out, result = _copy(small, tmp_path)
    best = result.best
    path = out / "rows" / f"{best['id']}.json"
    record = json.loads(path.read_text())
    factor = 0.5 / record["ratio_1"]
    record["cost_1"] *= factor
    record["ratio_1"] = record["objective"] = 0.5
    path.write_text(json.dumps(record))
    again = design_knee(out=out, workers=1, **{**SMALL, "figures": False})
    (note,) = [n for n in again.notes if best["id"] in n]
    assert "cost_1" in note and "not its gait file's" in note
    assert again.computed == 1 and again.best["objective"] == pytest.approx(best["objective"])


def test_a_tampered_gait_behind_the_best_design_is_not_reported(small, tmp_path, capsys):
    """The best design's gait file with its samples changed and its hash in the row updated (only
    the oracle can tell): the rerun finds it before stating the best, computes the design again
    (one line), and the report's gaits pass the oracle."""
    out, result = _copy(small, tmp_path)
    best = result.best
    gait_path = out / "gaits" / f"{best['id']}_v1.000.json"
    row_path = out / "rows" / f"{best['id']}.json"
    record = json.loads(row_path.read_text())
    record["gait_sha256"]["1"] = _tamper_samples(gait_path)
    row_path.write_text(json.dumps(record))
    tampered = bk.Gait.load(gait_path)
    assert tampered.cost == best["cost_1"]  # the row's numbers are the file's
    check = tampered.check(tampered.load_robot())
    assert not check.ok and "torque" in check.reason
    capsys.readouterr()
    again = design_knee(out=out, workers=1, **SMALL)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if best["id"] in line]
    assert len(lines) == 1 and "fails the oracle's check" in lines[0], err
    assert again.computed == 1 and again.best["id"] == best["id"]
    gait = bk.Gait.load(gait_path)
    assert gait.check(gait.load_robot()).ok
    assert gait.cost == pytest.approx(best["cost_1"], rel=1e-9)
    assert json.loads(row_path.read_text())["gait_sha256"]["1"] != record["gait_sha256"]["1"]
    md = (out / "report.md").read_text()
    assert "not reported" not in md and "passes Gait.check" in md


def test_a_design_whose_gaits_keep_failing_is_not_reported(small, tmp_path, monkeypatch):
    """If the gaits of the best design fail the oracle even when computed again, the design is
    not stated: the next backed design is the best, and the report names the one left out."""
    import bipedknee.study.backing as backing

    out, result = _copy(small, tmp_path)
    bad = result.best["id"]
    real = backing.checked_gait

    def oracle(path, sha256=None):
        gait, reason = real(path, sha256)
        return (
            (gait, "fails the oracle's check (made to fail)")
            if bad in path.name
            else (gait, reason)
        )

    monkeypatch.setattr(backing, "checked_gait", oracle)
    again = design_knee(out=out, workers=1, **SMALL)
    assert again.computed == 1  # computed again once, then left out
    others = [r for r in again.rows if r["status"] == "ok" and r["id"] != bad]
    assert again.best["id"] == min(others, key=lambda r: r["objective"])["id"] != bad
    assert read_best_design(out) == again.best_arguments != result.best_arguments
    assert any(bad in n and "not reported" in n for n in again.notes)
    md = (out / "report.md").read_text()
    assert f"design {bad}: its gait file" in md and "(made to fail)" in md
    top = md.split("The ten best designs")[1].split("Set-up")[0]
    assert bad not in top and again.best["id"] in top


@pytest.mark.parametrize(
    "text",
    [
        "[" * 100000 + "]" * 100000,
        '{"id": ' + "9" * 5000 + "}",
        "\udcff not json",
        '{"digest": null}',
        "",
    ],
)
def test_the_row_reader_raises_only_the_project_s_errors(small, tmp_path, text):
    from bipedknee.study.design import check_row, design_columns

    path = tmp_path / "rows" / "0123456789ab.json"
    path.parent.mkdir()
    path.write_text(text, errors="surrogateescape")
    with pytest.raises(bk.StudyError):
        check_row(path, DesignSpace(), "0" * 16, design_columns((1.0,)))
    out, _ = small
    record = json.loads(next((out / "rows").glob("*.json")).read_text())
    record["cost_1"] = 10**400  # a number no float holds
    path.write_text(json.dumps(record))
    with pytest.raises(bk.StudyError):
        check_row(path, DesignSpace(), record["digest"], design_columns((1.0,)))


def _with_hash(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize(
    ("damage", "reason"),
    [
        ("another design's gait", "is a gait of another robot"),
        ("no hash", "has no recorded hash"),
        ("no gait file", "backed by no gait file"),
        ("a path out", "not its own"),
        ("gait file removed", "is missing"),
        ("gait file changed", "hash differs"),
    ],
)
def test_a_row_s_gait_files_are_checked(small, tmp_path, damage, reason):
    """What the reader of a row checks of its gait files, one damage at a time."""
    from bipedknee.study.design import check_row, design_columns

    out, result = _copy(small, tmp_path)
    best = result.best
    other = next(r for r in result.rows if r["status"] == "ok" and r["id"] != best["id"])
    path = out / "rows" / f"{best['id']}.json"
    record = json.loads(path.read_text())
    gait_path = out / record["gait_1"]
    columns = design_columns((1.0,))
    check_row(path, DesignSpace(), record["digest"], columns, out)  # as written: valid
    if damage == "another design's gait":
        gait_path.write_bytes((out / other["gait_1"]).read_bytes())
        record["gait_sha256"]["1"] = _with_hash(gait_path)
    elif damage == "no hash":
        del record["gait_sha256"]
    elif damage == "no gait file":
        record["gait_1"] = None
    elif damage == "a path out":
        record["gait_1"] = "../table.json"
    elif damage == "gait file removed":
        gait_path.unlink()
    else:
        gait_path.write_text(gait_path.read_text().replace('"cost": ', '"cost":  ', 1))
    path.write_text(json.dumps(record))
    with pytest.raises(bk.StudyError, match=reason):
        check_row(path, DesignSpace(), record["digest"], columns, out)


def test_a_tampered_reference_gait_is_computed_again(small, tmp_path, capsys):
    """The single-axis gait behind every ratio, its samples changed and its hash in the reference
    study's row updated: the rerun finds it before scoring anything, computes that point again
    (one line), and the designs' objectives, recomputed against it, stand."""
    out, result = _copy(small, tmp_path)
    reference = out / "reference"
    row_path = reference / "rows" / "revolute_v1.000.json"
    record = json.loads(row_path.read_text())
    record["gait_sha256"] = _tamper_samples(reference / record["gait_file"])
    row_path.write_text(json.dumps(record))
    capsys.readouterr()
    again = design_knee(out=out, workers=1, **{**SMALL, "figures": False})
    err = capsys.readouterr().err
    # found once, before any design is scored: by the reference study's resume (its samples do
    # not fit the robot's dynamics) or by the search's own check of the reference gaits
    lines = [
        line
        for line in err.splitlines()
        if "reference study's revolute row" in line or "rows/revolute_v1.000.json" in line
    ]
    assert len(lines) == 1, err
    assert "fails the oracle's check" in lines[0] or "dynamics check" in lines[0], err
    assert again.computed == 0 and again.best["id"] == result.best["id"]
    assert again.references["1"] == pytest.approx(result.references["1"], rel=1e-9)
    gait = bk.Gait.load(reference / record["gait_file"])
    assert gait.check(gait.load_robot()).ok


def test_a_row_whose_admissibility_was_edited_is_computed_again(small, tmp_path):
    """A scored design's row made 'inadmissible' (objective removed), and an inadmissible one
    whose failed checks were edited: check_admissible, run again on every design, finds both."""
    out, result = _copy(small, tmp_path)
    hidden = max((r for r in result.rows if r["status"] == "ok"), key=lambda r: r["objective"])
    rejected = next(r for r in result.rows if r["status"] == "inadmissible")
    for row, changes in (
        (hidden, {"status": "inadmissible", "objective": None, "checks": "bar_angle"}),
        (rejected, {"checks": "link_length", "reason": "a link under 1 cm"}),
    ):
        path = out / "rows" / f"{row['id']}.json"
        path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))
    again = design_knee(out=out, workers=1, **{**SMALL, "figures": False})
    for row in (hidden, rejected):
        (note,) = [n for n in again.notes if row["id"] in n]
        assert "is not what check_admissible finds" in note and "computed again" in note
    assert again.computed == 1  # the scored design's gaits; the rejected one needs none
    table = {r["id"]: r for r in read_design_table(out)}
    assert table[hidden["id"]]["status"] == "ok"
    assert table[hidden["id"]]["objective"] == pytest.approx(hidden["objective"], rel=1e-9)
    assert table[rejected["id"]]["checks"] == rejected["checks"]
    assert table[rejected["id"]]["reason"] == rejected["reason"]


@pytest.mark.parametrize("column", ["l_a", "bar_b_mass", "min_bar_angle"])
def test_a_row_s_geometry_numbers_are_its_geometry_s(small, tmp_path, column):
    from bipedknee.study.design import check_row, design_columns

    out, result = _copy(small, tmp_path)
    path = out / "rows" / f"{result.best['id']}.json"
    record = json.loads(path.read_text())
    record[column] *= 1.1
    path.write_text(json.dumps(record))
    with pytest.raises(bk.StudyError, match=f"its {column} .* is not its geometry's"):
        check_row(path, DesignSpace(), record["digest"], design_columns((1.0,)), out)
