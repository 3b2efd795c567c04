"""The robustness run: variants, the verdict matrix and its paragraph, resume, the command line."""

import base64
import json
import multiprocessing
import re
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from helpers import restore_ctrl_c, signal_when

from bipedknee.cli import main
from bipedknee.exceptions import InvalidInput, StudyError
from bipedknee.gait.result import Gait
from bipedknee.study.claims import evaluate_claims
from bipedknee.study.robustness import (
    BASELINE,
    VARIANTS,
    Variant,
    default_variants,
    design_variant,
    read_matrix,
    run_robustness,
)
from bipedknee.study.verdict_matrix import cw_ratios, verdict_matrix

SPEEDS = (0.6, 0.8, 1.0)


def row(robot, speed, cost, delta, knee=10.0, share=0.5, delta_h=0.01, impulse=20.0):
    """A feasible main-range row with the quantities the claims read."""
    return {
        "robot": robot,
        "speed": speed,
        "status": "ok",
        "feasible": True,
        "probe": False,
        "cost": cost,
        "delta": delta,
        "energy_stance_knee": knee,
        "step_length": 0.4,
        "psi_stance_knee": share / 2,
        "psi_stance_hip": share / 2,
        "delta_h": delta_h,
        "impulse_norm": impulse,
    }


def table(fourbar_costs, revolute_costs=(10.0, 20.0, 40.0), fourbar_delta=0.9):
    """Rows of both robots at SPEEDS: the revolute robot's delta is 0.95 everywhere (the
    four-bar's is given, so stability does not hold when it is lower), the other quantities
    equal (their claims do not hold: ties count against a claim)."""
    rows = []
    for speed, f, r in zip(SPEEDS, fourbar_costs, revolute_costs):
        rows.append(row("fourbar", speed, f, fourbar_delta))
        rows.append(row("revolute", speed, r, 0.95))
    return rows


def constructed_matrix():
    """Three variants with known cost verdicts: holds (four-bar 10 % and 5 % cheaper), partly
    (cheaper at one speed of three), does not hold (dearer everywhere)."""
    tables = {
        "defaults": table((9.0, 19.0, 38.0)),  # -10 %, -5 %, -5 %
        "friction_0.5": table((9.0, 21.0, 44.0)),  # -10 %, +5 %, +10 %
        "clearance_5cm": table((11.0, 22.0, 42.0)),  # +10 %, +10 %, +5 %
    }
    claims = {name: evaluate_claims(rows) for name, rows in tables.items()}
    descriptions = {"friction_0.5": "friction_coefficient=0.5", "clearance_5cm": "clearance=0.05"}
    return verdict_matrix(claims, descriptions), tables


def test_matrix_cells_from_constructed_tables():
    matrix, _ = constructed_matrix()
    assert matrix.variants == ("defaults", "friction_0.5", "clearance_5cm")
    assert matrix.claims[:2] == ("cost", "stability")
    cost = {v: matrix.cells[("cost", v)] for v in matrix.variants}
    assert [c.verdict for c in cost.values()] == ["holds", "partly", "does not hold"]
    # relative differences (four-bar - revolute) / revolute by hand
    assert cost["defaults"].low == pytest.approx(-10.0)
    assert cost["defaults"].high == pytest.approx(-5.0)
    assert cost["defaults"].text == "holds (-10.0 to -5.0 %)"
    assert cost["friction_0.5"].text == "partly (-10.0 to +10.0 %)"
    assert cost["clearance_5cm"].text == "does not hold (+5.0 to +10.0 %)"
    # delta 0.9 against 0.95 everywhere: -5.26 %, the claim (higher delta) does not hold
    stability = matrix.cells[("stability", "friction_0.5")]
    assert stability.verdict == "does not hold"
    assert stability.low == pytest.approx(100 * (0.9 - 0.95) / 0.95)
    assert stability.text == "does not hold (-5.3 %)"
    # shares of 50 % for both robots: the revolute part fails, the four-bar part holds
    share = matrix.cells[("stance_leg_share", "defaults")]
    assert share.verdict == "partly" and share.text == "partly (rev 50.0 %, 4b 50.0 %)"
    # no gaits: the template claim is untested in every variant
    assert {c.verdict for c in matrix.row("template")} == {"untested"}


def test_matrix_paragraph_states_what_holds_and_what_flips():
    matrix, _ = constructed_matrix()
    assert matrix.stable() == {
        "stability": "does not hold",
        "stance_knee_energy": "does not hold",
        "stance_leg_share": "partly",
        "delta_h": "does not hold",
        "impulse": "does not hold",
        "template": "untested",
    }
    assert matrix.flips() == {
        "cost": [("friction_0.5", "partly"), ("clearance_5cm", "does not hold")]
    }
    text = matrix.paragraph()
    assert (
        "The same verdict under every variant (3 run): stability, stance_knee_energy, delta_h "
        "and impulse do not hold; stance_leg_share holds partly; template is untested." in text
    )
    assert (
        "cost flips: holds under defaults, but does not hold under clearance_5cm "
        "(clearance=0.05); partly under friction_0.5 (friction_coefficient=0.5) "
        "(2 of 2 other variants)." in text
    )
    assert text.endswith(
        "stability, stance_knee_energy, stance_leg_share, delta_h, impulse and template hold "
        "under none of the 3 variants."
    )
    # one variant: nothing can flip, and the paragraph says so
    alone = verdict_matrix({"defaults": evaluate_claims(table((9.0, 19.0, 38.0)))})
    assert "Only one variant (defaults) was run" in alone.paragraph()
    assert alone.flips() == {}


def test_cw_ratio_over_speed():
    _, tables = constructed_matrix()
    speeds, ratios = cw_ratios(tables["defaults"])
    assert speeds == list(SPEEDS)
    assert ratios == pytest.approx([0.9, 0.95, 0.95])


def test_declared_variants():
    names = [v.name for v in VARIANTS]
    assert names[0] == BASELINE and len(set(names)) == len(names)
    factors = {v.factor for v in VARIANTS}
    assert {"friction", "clearance", "motor template", "landing speed", "search"} <= factors
    for v in VARIANTS:
        assert v.reason, v.name
        assert len(v.options) <= 1, "one factor at a time"
    friction = sorted(v.options["friction_coefficient"] for v in VARIANTS if v.factor == "friction")
    assert friction == [0.5, 1.0]  # and 0.7, the defaults
    # a variant whose option does not exist is skipped with a reason naming it
    future = Variant("future", "x", {"no_such_option": 1}, requires="a later version")
    assert "no_such_option" in future.unavailable() and "a later version" in future.unavailable()
    assert next(v for v in VARIANTS if v.name == "bezier_5").unavailable() is None
    assert next(v for v in VARIANTS if v.name == "friction_0.5").unavailable() is None
    assert default_variants()[-1].unavailable().startswith("a knee design folder")
    with pytest.raises(InvalidInput):
        Variant("../out", "x")
    changes = {v.name: v.changes() for v in VARIANTS}
    assert changes["friction_1.0"] == "friction_coefficient=1.0"
    assert changes["motor_150_10"] == "motor={stall_torque: 150.0, no_load_speed: 10.0}"
    assert changes[BASELINE] == "none (the defaults)"
    with pytest.raises(TypeError):  # a declared variant is read-only
        VARIANTS[1].options["friction_coefficient"] = 0.9


def test_design_variant_reads_the_best_design(tmp_path):
    (tmp_path / "best_design.json").write_text(json.dumps({"beta_c": 2.9}))
    v = design_variant(tmp_path)
    assert v.robot_arguments == {"fourbar": {"beta_c": 2.9}} and v.unavailable() is None
    assert design_variant(tmp_path / "best_design.json").robot_arguments == v.robot_arguments
    empty = design_variant(tmp_path / "nothing")
    assert "best_design.json" in empty.unavailable() and not empty.robot_arguments
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "best_design.json").symlink_to(tmp_path / "best_design.json")
    with pytest.raises(StudyError):  # a design folder's file must lie inside it
        design_variant(tmp_path / "elsewhere")
    (tmp_path / "bad.json").write_text(json.dumps({"beta_c": "x"}))
    with pytest.raises(InvalidInput):
        design_variant(tmp_path / "bad.json")


#: Two variants, two speeds per robot, no restarts or sweeps (a point recomputed from the same
#: warm start is the same to the last bit), a coarse check grid.
TINY = dict(
    speeds=(0.9, 1.0),
    restarts=0,
    sweeps=False,
    progress=False,
    check_points=41,
)
TWO = (VARIANTS[0], next(v for v in VARIANTS if v.name == "clearance_5cm"))


#: The same on the command line.
TINY_CLI = ["robustness", "--variants", "clearance_5cm", "--speed-min", "0.9", "--speed-max"]
TINY_CLI += ["1.0", "--restarts", "0", "--no-sweeps", "--option", "check_points=41", "--quiet"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted tiny robustness run (read only)."""
    result = run_robustness(
        tmp_path_factory.mktemp("robust") / "ref", variants=TWO, workers=2, **TINY
    )
    assert result.computed == 8 and result.skipped == {}
    assert not multiprocessing.active_children()  # no worker outlives the run
    return result


def test_interrupted_run_resumes_to_the_same_matrix(reference, tmp_path):
    out = tmp_path / "interrupted"
    first = run_robustness(out, variants=TWO, workers=2, max_points=5, **TINY)
    assert first.computed == 5 and first.matrix is None
    assert not (out / "matrix.json").exists()
    assert not multiprocessing.active_children()
    second = run_robustness(out, variants=TWO, workers=2, **TINY)
    assert second.computed == 3  # only the points the first run did not finish
    assert read_matrix(out) == read_matrix(reference.out)
    assert second.matrix.to_dict() == reference.matrix.to_dict()
    # the clearance changes the gaits (each variant is its own study)
    costs = {name: [r["cost"] for r in study.rows] for name, study in second.studies.items()}
    assert costs["defaults"] != costs["clearance_5cm"]
    assert (out / "variants" / "clearance_5cm" / "table.csv").is_file()
    manifest = json.loads((out / "robustness.json").read_text())
    assert [v["name"] for v in manifest["variants"]] == ["defaults", "clearance_5cm"]
    with pytest.raises(StudyError, match="other options"):  # the folder's shared options
        run_robustness(out, variants=TWO, workers=1, **{**TINY, "check_points": 51})
    renamed = (TWO[0], Variant("clearance_5cm", "clearance", {"clearance": 0.04}))
    with pytest.raises(StudyError, match="variant clearance_5cm of this folder changes"):
        run_robustness(out, variants=renamed, workers=1, **TINY)
    assert read_matrix(out) == read_matrix(reference.out)  # the refused runs changed nothing
    with pytest.raises(InvalidInput, match="speeds"):
        run_robustness(tmp_path / "bad", variants=TWO, **{**TINY, "speeds": (1.0, 0.9)})
    assert not (tmp_path / "bad").exists()


def test_command_line_end_to_end(tmp_path, capsys):
    out = tmp_path / "robust"
    args = ["robustness", "--out", str(out), "--variants", "friction_1.0", "design_best"]
    args += ["--speed-min", "0.9", "--speed-max", "1.0", "--restarts", "0", "--no-sweeps"]
    args += ["--quiet", "--workers", "1", "--option", "check_points=41"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "skipped design_best: " in printed  # no knee design folder here
    matrix = read_matrix(out)
    assert matrix["variants"] == ["defaults", "friction_1.0"]
    assert matrix["cells"]["cost"]["defaults"]["verdict"] in ("holds", "partly", "does not hold")
    md = (out / "report.md").read_text()
    first_table = md[md.index("| Claim |") :].split("\n\n")[0]
    assert first_table.splitlines()[0] == "| Claim | defaults | friction\\_1.0 |"
    assert len(first_table.splitlines()) == 2 + 7  # header, rule, the seven claims
    assert md.index("| Claim |") < md.index("figures/cw_ratio.png") < md.index("flips")
    page = (out / "report.html").read_text()
    png = re.search(r'src="data:image/png;base64,([^"]+)"', page).group(1)
    assert base64.b64decode(png)[:8] == b"\x89PNG\r\n\x1a\n"
    assert "design_best" in page and "skipped" in page
    cells = re.findall(r'<td class="verdict-([a-z-]+)">([a-z ]+)', page)
    assert len(cells) == 2 * 7 and all(c.replace("-", " ") == v.strip() for c, v in cells)
    # errors are one line with exit code 2
    assert main(["robustness", "--out", str(out), "--variants", "nope", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]
    assert main(["robustness", "--out", str(out), "--exclude", "defaults", "--quiet"]) == 2
    assert "baseline" in capsys.readouterr().err
    assert main(["robustness", "--list"]) == 0
    assert "clearance_5cm" in capsys.readouterr().out


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_every_process_and_the_run_resumes(reference, tmp_path, signum):
    pytest.importorskip("psutil")
    out = tmp_path / "robust"
    command = [sys.executable, "-m", "bipedknee", *TINY_CLI, "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=restore_ctrl_c,
    )
    rows = out / "variants" / "defaults" / "rows"
    err, _ = signal_when(
        proc, lambda: rows.is_dir() and any(rows.glob("*.json")), "a point", signum
    )
    word = "interrupted" if signum == signal.SIGINT else "terminated"
    assert err.splitlines()[-1] == f"bipedknee: {word}; rerun the same command to resume", err
    assert proc.returncode == 128 + signum
    assert not (out / "robustness.lock").exists() and not (out / "matrix.json").exists()
    assert main([*TINY_CLI, "--out", str(out), "--workers", "2"]) == 0
    assert read_matrix(out) == read_matrix(reference.out)


def test_the_design_variant_runs_its_four_bar(tmp_path):
    (tmp_path / "design").mkdir()
    (tmp_path / "design" / "best_design.json").write_text(json.dumps({"beta_c": 2.9}))
    variants = (VARIANTS[0], design_variant(tmp_path / "design"))
    result = run_robustness(tmp_path / "robust", variants=variants, workers=2, **TINY)
    assert result.matrix.variants == ("defaults", "design_best")
    assert variants[1].changes() == "fourbar: beta_c=2.9" == variants[1].changes(short=True)
    many = Variant("x", "y", robot_arguments={"fourbar": dict.fromkeys("abcd", 1.0)})
    assert many.changes(short=True) == "another fourbar robot (4 xacro arguments)"
    study = result.studies["design_best"]
    four = next(r for r in study.rows if r["robot"] == "fourbar")
    assert Gait.load(study.out / four["gait_file"]).robot_parameters == {"beta_c": 2.9}
    base = next(r for r in result.studies["defaults"].rows if r["robot"] == "fourbar")
    assert four["cost"] != base["cost"]  # another four-bar was solved
    revolute = [
        [r["cost"] for r in result.studies[v].rows if r["robot"] == "revolute"]
        for v in ("defaults", "design_best")
    ]
    assert revolute[0] == revolute[1]  # the single-axis robot is the same in both


def test_on_a_caller_executor_and_a_dask_client(reference, tmp_path):
    with ThreadPoolExecutor(2) as pool:
        result = run_robustness(tmp_path / "threads", variants=TWO, scheduler=pool, **TINY)
        assert pool.submit(lambda: 42).result() == 42  # the caller's pool is not shut down
    assert result.matrix.to_dict() == reference.matrix.to_dict()
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = run_robustness(tmp_path / "dask", variants=TWO, scheduler=client, **TINY)
        assert client.status == "running"
    assert result.matrix.to_dict() == reference.matrix.to_dict()


def test_one_progress_bar_across_the_variants(reference, tmp_path, monkeypatch):
    import io

    from tqdm import tqdm

    from bipedknee.study import progress

    made = []

    class Bar(tqdm):
        def __init__(self, *args, **kwargs):
            self.descriptions = []
            super().__init__(*args, file=io.StringIO(), mininterval=0, **kwargs)
            self.shown = not self.disable  # close() disables a bar
            made.append(self)

        def set_description(self, desc=None, refresh=True):
            self.descriptions.append(desc)
            super().set_description(desc, refresh)

    monkeypatch.setattr(progress, "progress_bar", Bar)
    # sweeps on: each variant's total is 2 robots x 2 speeds + 2 sweeps x 1 point per robot
    options = {**TINY, "progress": True, "sweeps": True}
    run_robustness(tmp_path / "fresh", variants=TWO, workers=1, **options)
    shown = [b for b in made if b.shown]
    assert len(shown) == 1  # one bar; the studies' own are disabled
    bar = shown[0]
    assert bar.total == 2 * (4 + 4) and bar.n == bar.total
    assert bar.descriptions == ["robustness 1/2: defaults", "robustness 2/2: clearance_5cm"]
    made.clear()
    run_robustness(tmp_path / "fresh", variants=TWO, workers=1, **options)  # all resumed
    shown = [b for b in made if b.shown]
    assert len(shown) == 1 and shown[0].n == shown[0].total == 16
