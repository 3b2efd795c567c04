"""Tests of bipedknee.study.report: the claims are computed from the rows, the report is escaped and
self-contained."""

from __future__ import annotations

import base64
import html
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from bipedknee.gait.options import MotorTemplate
from bipedknee.study.claims import Claim, evaluate_claims, template_utilisation
from bipedknee.study.report import write_report

KEYS = ["cost", "stability", "stance_knee_energy", "stance_leg_share", "delta_h", "impulse"]
SPEEDS = [0.4, 0.6, 0.8, 1.0, 1.2]


def make_row(robot: str, speed: float, **changes) -> dict:
    """A feasible main-range row with plausible numbers."""
    row = {
        "robot": robot,
        "speed": speed,
        "status": "ok",
        "reason": "",
        "probe": False,
        "start": "warm",
        "feasible": True,
        "cost": 40.0 + 10.0 * speed,
        "delta": 0.9,
        "step_length": 0.5,
        "period": 0.5 / speed,
        "psi_stance_knee": 0.2,
        "psi_stance_hip": 0.4,
        "psi_swing_hip": 0.3,
        "psi_swing_knee": 0.1,
        "energy_stance_knee": 3.0,
        "energy_stance_hip": 6.0,
        "energy_swing_hip": 5.0,
        "energy_swing_knee": 2.0,
        "delta_h": 0.02,
        "impulse_norm": 10.0,
        "max_torque": 80.0,
        "max_violation": 0.0,
        "wall_time": 1.5,
        "gait_file": f"gaits/{robot}_{speed:.2f}.json",
    }
    row.update(changes)
    return row


def fourbar_changes(better: bool) -> dict:
    """Four-bar values that make every row claim true (better) or false (worse)."""
    sign = -1.0 if better else 1.0
    return {
        "cost_offset": sign * 2.0,
        "delta": 0.9 - sign * 0.01,
        "energy_stance_knee": 3.0 + sign * 0.5,
        "delta_h": 0.02 + sign * 0.002,
        "impulse_norm": 10.0 + sign * 1.0,
        "psi_stance_knee": 0.15 if better else 0.25,
        "psi_stance_hip": 0.35 if better else 0.45,
    }


def make_table(better: bool = True, speeds=SPEEDS) -> list[dict]:
    """Rows of both robots; the revolute stance leg takes 70 % (better) or 50 % of the energy."""
    rows = []
    fb = fourbar_changes(better)
    offset = fb.pop("cost_offset")
    for v in speeds:
        rows.append(
            make_row(
                "revolute",
                v,
                psi_stance_knee=0.3 if better else 0.2,
                psi_stance_hip=0.4 if better else 0.3,
            )
        )
        rows.append(make_row("fourbar", v, cost=40.0 + 10.0 * v + offset, **fb))
    return rows


def by_key(claims: list[Claim]) -> dict[str, Claim]:
    return {c.key: c for c in claims}


def find(rows, robot, speed):
    return next(r for r in rows if r["robot"] == robot and r["speed"] == speed)


# ---------------------------------------------------------------------------- verdicts
def test_claims_in_order_with_valid_verdicts():
    claims = evaluate_claims(make_table())
    assert [c.key for c in claims] == [*KEYS, "template"]
    for c in claims:
        assert c.verdict in ("holds", "does not hold", "partly", "untested")
        assert c.statement and c.evidence
        assert "(Fig" in c.statement


def test_four_bar_better_everywhere_holds():
    claims = by_key(evaluate_claims(make_table(better=True)))
    for key in KEYS:
        assert claims[key].verdict == "holds", (key, claims[key].evidence)
    assert claims["cost"].values["n_common"] == len(SPEEDS)
    assert f"{len(SPEEDS)} of {len(SPEEDS)}" in claims["cost"].evidence
    assert claims["template"].verdict == "untested"  # no gaits given


def test_four_bar_worse_everywhere_does_not_hold():
    claims = by_key(evaluate_claims(make_table(better=False)))
    for key in KEYS:
        assert claims[key].verdict == "does not hold", (key, claims[key].evidence)
    assert f"0 of {len(SPEEDS)}" in claims["impulse"].evidence


def test_mixed_table_is_partly():
    rows = make_table(better=True, speeds=SPEEDS[:2]) + make_table(better=False, speeds=SPEEDS[2:])
    claims = by_key(evaluate_claims(rows))
    for key in KEYS:
        assert claims[key].verdict == "partly", (key, claims[key].evidence)
    assert claims["cost"].values["exceptions"] == SPEEDS[2:]
    assert "not lower at 0.8, 1, 1.2 m/s" in claims["cost"].evidence


def test_changing_one_number_flips_a_verdict():
    rows = make_table(better=True)
    assert by_key(evaluate_claims(rows))["cost"].verdict == "holds"
    revolute = find(rows, "revolute", 1.0)
    find(rows, "fourbar", 1.0)["cost"] = revolute["cost"] + 0.1
    claims = by_key(evaluate_claims(rows))
    assert claims["cost"].verdict == "partly"
    assert claims["cost"].values["n_holds"] == len(SPEEDS) - 1
    assert claims["cost"].values["exceptions"] == [1.0]
    assert claims["stability"].verdict == "holds"  # the other claims are untouched
    # a tie counts against the claim
    find(rows, "fourbar", 1.0)["cost"] = revolute["cost"]
    assert by_key(evaluate_claims(rows))["cost"].values["n_holds"] == len(SPEEDS) - 1


def test_relative_difference_in_evidence():
    rows = [make_row("revolute", 1.0, cost=50.0), make_row("fourbar", 1.0, cost=45.0)]
    claim = evaluate_claims(rows)[0]
    assert claim.values["relative_difference_percent"] == [pytest.approx(-10.0)]
    assert "-10.0 %" in claim.evidence
    assert "1 of 1" in claim.evidence


def test_failed_probe_and_infeasible_rows_are_ignored():
    rows = make_table(better=True)
    nan = float("nan")
    rows += [
        # probes where the four-bar is worse
        make_row("revolute", 1.6, probe=True),
        make_row("fourbar", 1.6, probe=True, cost=1e3, delta=0.1, impulse_norm=1e3),
        # a failure and an infeasible gait at a common main speed
        make_row("fourbar", 1.4, status="failed", reason="no gait", feasible=False, cost=nan),
        make_row("revolute", 1.4),
        make_row("fourbar", 1.8, feasible=False, cost=1e3),
        make_row("revolute", 1.8),
    ]
    claims = by_key(evaluate_claims(rows))
    for key in KEYS:
        assert claims[key].verdict == "holds", (key, claims[key].evidence)
        assert claims[key].values["n_common"] == len(SPEEDS)
    assert 1.6 not in claims["cost"].values["speeds"]


def test_none_numbers_from_table_json_are_missing():
    rows = make_table(better=True)
    find(rows, "fourbar", 0.4)["impulse_norm"] = None
    claims = by_key(evaluate_claims(rows))
    assert claims["impulse"].values["n_common"] == len(SPEEDS) - 1
    assert claims["impulse"].verdict == "holds"
    assert claims["cost"].values["n_common"] == len(SPEEDS)


def test_speeds_matched_after_rounding():
    rows = [
        make_row("revolute", 0.7000000001, cost=50.0),
        make_row("fourbar", 0.7, cost=45.0),
        make_row("fourbar", 0.71, cost=45.0),
    ]
    claim = evaluate_claims(rows)[0]
    assert claim.values["speeds"] == [0.7]


def test_repeated_point_uses_lowest_cost():
    rows = [
        make_row("revolute", 1.0, cost=50.0),
        make_row("fourbar", 1.0, cost=55.0),
        make_row("fourbar", 1.0, cost=45.0),
    ]
    assert evaluate_claims(rows)[0].verdict == "holds"


@pytest.mark.parametrize(
    "rows",
    [
        [],
        [make_row("revolute", 0.5), make_row("fourbar", 0.6)],
        [make_row("revolute", 0.5), make_row("revolute", 0.6)],
        [make_row("revolute", 0.5), make_row("fourbar", 0.5, status="failed", feasible=False)],
    ],
)
def test_no_common_speed_is_untested(rows):
    claims = evaluate_claims(rows)
    assert len(claims) == 7
    for c in claims:
        assert c.verdict == "untested"
        assert "untested" in c.evidence
    assert "no main-range speed where both robots" in claims[0].evidence


@pytest.mark.parametrize(
    ("revolute_share", "fourbar_share", "verdict"),
    [
        (0.7, 0.5, "holds"),
        (0.5, 0.7, "does not hold"),
        (0.7, 0.7, "partly"),  # the revolute part holds, the four-bar part does not
        (0.5, 0.5, "partly"),  # the four-bar part holds, the revolute part does not
        (0.6, 0.6, "does not hold"),  # 60 % exactly is neither above nor below
    ],
)
def test_stance_leg_share_both_parts(revolute_share, fourbar_share, verdict):
    rows = []
    for v in SPEEDS:
        rows.append(
            make_row("revolute", v, psi_stance_knee=0.2, psi_stance_hip=revolute_share - 0.2)
        )
        rows.append(make_row("fourbar", v, psi_stance_knee=0.1, psi_stance_hip=fourbar_share - 0.1))
    claim = by_key(evaluate_claims(rows))["stance_leg_share"]
    assert claim.verdict == verdict
    assert f"{100 * revolute_share:.1f} %" in claim.evidence
    assert f"{100 * fourbar_share:.1f} %" in claim.evidence


def test_stance_leg_share_partly_when_one_speed_fails():
    rows = []
    for v in SPEEDS:
        rows.append(make_row("revolute", v, psi_stance_knee=0.3, psi_stance_hip=0.4))
        rows.append(make_row("fourbar", v, psi_stance_knee=0.1, psi_stance_hip=0.4))
    find(rows, "revolute", 0.8)["psi_stance_hip"] = 0.2
    claim = by_key(evaluate_claims(rows))["stance_leg_share"]
    assert claim.verdict == "partly"
    assert claim.values["n_revolute_above"] == len(SPEEDS) - 1
    assert claim.values["n_fourbar_below"] == len(SPEEDS)


def test_stance_knee_energy_reports_per_metre():
    rows = [
        make_row("revolute", 1.0, energy_stance_knee=3.0, step_length=0.5),
        make_row("fourbar", 1.0, energy_stance_knee=2.5, step_length=0.4),  # 6.25 J/m > 6 J/m
    ]
    claim = by_key(evaluate_claims(rows))["stance_knee_energy"]
    assert claim.verdict == "holds"
    assert claim.values["n_holds_per_metre"] == 0
    assert "per metre walked (energy / step length): lower at 0 of 1" in claim.evidence


# ---------------------------------------------------------------------------- template
def fake_gait(peak_torque: float, velocity: float, motor=None, speed: float = 1.0):
    """A gait stand-in whose stance knee peaks at peak_torque [N m] at velocity [rad/s]."""
    n = 11
    torque = np.zeros((n, 4))
    w = np.zeros((n, 4))
    torque[:, 0] = peak_torque * np.sin(np.linspace(0.0, np.pi, n))
    w[:, 0] = velocity
    torque[:, 1:] = 500.0  # other actuators are ignored
    motor = {"stall_torque": 250.0, "no_load_speed": 15.0} if motor is None else motor
    return SimpleNamespace(
        samples=SimpleNamespace(torque=torque, actuated_velocity=w),
        options={"motor": motor},
        speed=speed,
    )


def test_template_utilisation_definition():
    use = template_utilisation(fake_gait(50.0, -5.0))
    assert use["u"] == pytest.approx(50.0 / (250.0 * (1.0 - 5.0 / 15.0)))
    assert use["peak_torque"] == pytest.approx(50.0)
    assert use["peak_velocity"] == pytest.approx(5.0)
    other = template_utilisation(fake_gait(50.0, 5.0, motor=MotorTemplate(100.0, 10.0)))
    assert other["u"] == pytest.approx(1.0)
    assert math.isinf(template_utilisation(fake_gait(1.0, 20.0))["u"])


@pytest.mark.parametrize(
    ("fourbar", "revolute", "verdict"),
    [
        ((50.0, 0.0), (100.0, 0.0), "holds"),  # u 0.2 < 0.5 and < 0.4
        ((50.0, 0.0), (25.0, 0.0), "partly"),  # small but above the revolute's
        ((200.0, 0.0), (240.0, 0.0), "partly"),  # below the revolute's but above 0.5
        ((200.0, 0.0), (100.0, 0.0), "does not hold"),
    ],
)
def test_template_claim(fourbar, revolute, verdict):
    gaits = {"fourbar": fake_gait(*fourbar), "revolute": fake_gait(*revolute)}
    claim = evaluate_claims([], gaits=gaits)[-1]
    assert claim.key == "template"
    assert claim.verdict == verdict
    assert claim.values["fourbar"]["u"] == pytest.approx(fourbar[0] / 250.0)
    assert f"u_fourbar = {fourbar[0] / 250.0:.3f}" in claim.evidence
    assert "Gamma_1" in claim.statement  # the definition is stated


def test_template_untested_without_a_gait():
    claim = evaluate_claims([], gaits={"fourbar": fake_gait(50.0, 0.0)})[-1]
    assert claim.verdict == "untested"
    assert "revolute" in claim.evidence


def test_template_utilisation_of_a_real_gait():
    from _gaits import gait

    use = template_utilisation(gait("revolute"))
    assert 0.0 < use["u"] <= 1.0 + 1e-3  # the optimiser enforces the template


# ---------------------------------------------------------------------------- write_report
NASTY = "<script>alert('x')</script> & \"q\" | *b* _i_"


def report_inputs(tmp_path):
    figures_dir = tmp_path / "figures"
    figures_dir.mkdir()
    png_bytes = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
    figures = {}
    for name in ("fig04_cost", "fig05_delta"):
        (figures_dir / f"{name}.png").write_bytes(png_bytes)
        (figures_dir / f"{name}.svg").write_text("<svg/>")
        figures[name] = [figures_dir / f"{name}.png", figures_dir / f"{name}.svg"]
    rows = make_table(better=True, speeds=SPEEDS[:3])
    rows.append(
        make_row(
            "fourbar", 1.8, status="failed", reason=NASTY, probe=True, feasible=False, cost=None
        )
    )
    gaits = {"fourbar": fake_gait(50.0, 0.0), "revolute": fake_gait(100.0, 0.0)}
    claims = evaluate_claims(rows, gaits=gaits)
    config = {
        "robots": ["revolute", "fourbar"],
        "speeds": SPEEDS[:3],
        "restarts": 2,
        "gait_options": {"motor": {"stall_torque": 250.0, "no_load_speed": 15.0}, "note": NASTY},
    }
    ranges = {"revolute": (0.4, 0.8), "fourbar": None}
    return rows, config, figures, claims, ranges, png_bytes


def test_write_report_md_and_html(tmp_path):
    rows, config, figures, claims, ranges, png_bytes = report_inputs(tmp_path)
    md_path, html_path = write_report(tmp_path, rows, config, figures, claims, ranges)
    assert (md_path, html_path) == (tmp_path / "report.md", tmp_path / "report.html")
    md, page = md_path.read_text(encoding="utf-8"), html_path.read_text(encoding="utf-8")
    md_plain = html.unescape(md.replace("\\", ""))
    page_plain = html.unescape(page)
    for claim in claims:
        assert claim.verdict in md and claim.verdict in page
        assert claim.evidence in md_plain
        assert claim.evidence in page_plain
        assert html.escape(claim.evidence) in page
    # set-up, ranges, results
    assert "gait_options.motor.stall_torque" in md_plain and "250" in md_plain
    assert "0.40 to 0.80" in md and "no feasible gait" in md
    assert "0.40 to 0.80" in page
    for speed in ("0.40", "0.60", "0.80", "1.80"):
        assert f"| {speed} |" in md
    # figures: relative links in md, data URIs in html
    assert "](figures/fig04_cost.png)" in md and "](figures/fig05_delta.svg)" in md
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(uris) == 2
    assert base64.b64decode(uris[0]) == png_bytes
    assert not re.search(r'(src|href)\s*=\s*"(?!data:)', page)
    assert "http://" not in page and "https://" not in page
    # no temporary files left
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_write_report_escapes_special_characters(tmp_path):
    rows, config, figures, claims, ranges, _ = report_inputs(tmp_path)
    md_path, html_path = write_report(tmp_path, rows, config, figures, claims, ranges)
    md, page = md_path.read_text(encoding="utf-8"), html_path.read_text(encoding="utf-8")
    assert "<script>" not in page and "<script>" not in md
    assert html.escape(NASTY) in page  # the failure reason, escaped
    assert NASTY in html.unescape(md.replace("\\", ""))
    # the pipe of the reason does not break the results table: same number of columns
    line = next(ln for ln in md.splitlines() if "alert" in ln and ln.startswith("| fourbar | 1.80"))
    header = next(ln for ln in md.splitlines() if ln.startswith("| Robot | Speed"))
    cells = re.split(r"(?<!\\)\|", line)
    assert len(cells) == len(re.split(r"(?<!\\)\|", header))


def test_write_report_without_figures_or_claims(tmp_path):
    rows = [
        make_row("revolute", 1.0, status="failed", reason="x", feasible=False, cost=float("nan"))
    ]
    md_path, html_path = write_report(tmp_path / "out", rows, {}, {}, [], {"revolute": None})
    assert "No figures were written." in md_path.read_text()
    assert "<table>" in html_path.read_text()


def test_relative_folder_and_figure_paths_from_another_folder(tmp_path, monkeypatch):
    """Figure paths relative to the current folder (as make_figures returns them for a relative
    folder) are linked relative to the report's folder, and embedded, wherever the report is."""
    rows, config, _, claims, ranges, png_bytes = report_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    figures = {"fig04_cost": [Path("figures/fig04_cost.png"), Path("figures/fig04_cost.svg")]}
    for out, link in (
        ("results", "../figures/"),
        ("results/deeper", "../../figures/"),
        (".", "figures/"),
    ):
        md_path, html_path = write_report(out, rows, config, figures, claims, ranges)
        md = md_path.read_text()
        assert f"]({link}fig04_cost.png)" in md and f"]({link}fig04_cost.svg)" in md
        for target in re.findall(r"\]\(([^)]+)\)", md):
            assert (md_path.parent / target).is_file()
        uris = re.findall(r'src="data:image/png;base64,([^"]+)"', html_path.read_text())
        assert [base64.b64decode(u) for u in uris] == [png_bytes]
    # and with absolute paths from elsewhere, the same links
    monkeypatch.chdir(tmp_path / "results")
    absolute = {"fig04_cost": [tmp_path / "figures" / "fig04_cost.png"]}
    md_path, _ = write_report(tmp_path / "results", rows, config, absolute, claims, ranges)
    assert "](../figures/fig04_cost.png)" in md_path.read_text()


def test_report_order_and_missing_figures_note(tmp_path):
    rows, config, _, claims, ranges, _ = report_inputs(tmp_path)
    note = 'No figures: matplotlib is not installed (pip install "bipedknee[plots]").'
    run = {"date": "2026-01-02T03:04:05+00:00", "python": "3.x", "software": {"numpy": "9.9"}}
    md_path, html_path = write_report(
        tmp_path, rows, config, {}, claims, ranges, run=run, missing_figures=note
    )
    md, page = md_path.read_text(), html_path.read_text()
    heads = [ln for ln in md.splitlines() if ln.startswith("#")]
    assert heads == [
        "# Knee study: single-axis (revolute) vs four-bar knees",
        "## Claims of the seed",
        "## Figures",
        "## Set-up",
        "## Feasible speed range",
        "## Results",
    ]
    assert md.index("Of the 7 claims of the seed checked") < md.index("## Claims of the seed")
    assert "on 2026-01-02T03:04:05+00:00" in md
    assert "| NumPy | 9.9 |" in md and "| date | 2026-01-02T03:04:05+00:00 |" in md
    assert note in html.unescape(page)
    assert 'pip install "bipedknee\\[plots\\]"' in md
    assert "<img" not in page
    # earlier runs over the same folder, with other versions
    old = {"date": "2025-05-05T00:00:00+00:00", "python": "3.10.1", "software": {"numpy": "1.0"}}
    md_path, _ = write_report(tmp_path, rows, config, {}, claims, ranges, run=run, runs=[old, run])
    assert (
        "| runs | 2 runs over this folder, the earliest recorded on 2025-05-05T00:00:00+00:00 "
        "(earlier runs also used NumPy 1.0, Python 3.10.1); each is recorded in study.json |"
    ) in md_path.read_text()
