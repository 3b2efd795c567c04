"""The study's report as users get it: the command line from a temp folder with a relative and an
absolute ``--out``, without matplotlib, and the software versions and date it records."""

from __future__ import annotations

import base64
import datetime
import html
import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest

from bipedknee.study.figures import FIGURES

RUNNER = Path(__file__).resolve().parents[1] / "_cli_runner.py"

#: A small study in the default style (both robots, sweeps on), two speeds, no probes.
STUDY = ["study", "--speed-min", "0.9", "--speed-max", "1.0", "--no-probe", "--restarts", "0"]
STUDY += ["--no-free-limit"]
STUDY += ["--workers", "1", "--quiet"]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CLAIMS = ("cost", "stability", "stance_knee_energy", "stance_leg_share", "delta_h", "impulse")


def bipedknee_command() -> list[str]:
    """The ``bipedknee`` entry point of this environment, or the runner when not installed."""
    script = Path(sys.executable).with_name("bipedknee")
    return [str(script)] if script.is_file() else [sys.executable, str(RUNNER)]


def run(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done


def expected_versions(matplotlib: bool) -> dict[str, str]:
    """The versions the report must give, read independently of bipedknee.study.report."""
    import numba
    import numpy
    import pinocchio
    import scipy

    import bipedknee

    versions = {
        "bipedknee": bipedknee.__version__,
        "Python": ".".join(map(str, sys.version_info[:3])),
        "Pinocchio": pinocchio.__version__,
        "NumPy": numpy.__version__,
        "SciPy": scipy.__version__,
        "Numba": numba.__version__,
    }
    if matplotlib:
        versions["matplotlib"] = importlib.metadata.version("matplotlib")
    return versions


def markdown_links(md: str) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", md)


def check_report(folder: Path, matplotlib: bool = True) -> None:
    """Both report files are complete: figures embedded and linked, claims first, versions."""
    md = (folder / "report.md").read_text(encoding="utf-8")
    page = (folder / "report.html").read_text(encoding="utf-8")
    # every Markdown link resolves relative to the Markdown file's own folder
    links = markdown_links(md)
    for link in links:
        assert not re.match(r"[a-z]+:", link), link
        assert (folder / urllib.parse.unquote(link)).is_file(), link
    png_links = [link for link in links if link.endswith(".png")]
    uris = re.findall(r'<img src="data:image/png;base64,([^"]+)"', page)
    assert not re.search(r'(src|href)\s*=\s*"(?!data:)', page)  # self-contained
    if matplotlib:
        assert len(png_links) == len(FIGURES) == len(uris)
        assert [Path(link).stem for link in png_links] == list(FIGURES)
        for link, uri in zip(png_links, uris):
            data = base64.b64decode(uri)
            assert data.startswith(PNG_SIGNATURE)
            assert data == (folder / urllib.parse.unquote(link)).read_bytes()
        assert "(no PNG image written)" not in page and "PNG file missing" not in page
    else:
        assert links == [] and uris == []
        assert 'pip install "bipedknee\\[plots\\]"' in md
        assert "pip install &quot;bipedknee[plots]&quot;" in page
    # the order: summary, claims, figures, set-up, results
    heads = [line for line in md.splitlines() if line.startswith("## ")]
    assert heads[:3] == ["## Claims of the seed", "## Figures", "## Set-up"]
    assert heads[-1] == "## Results"
    summary = md.split("## Claims of the seed")[0]
    assert "Of the 7 claims of the seed checked" in summary
    for key in CLAIMS:
        assert f"| {key.replace('_', chr(92) + '_')}: " in md
        assert f"<td>{key}: " in page
    # the software and the date
    today = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    for label, version in expected_versions(matplotlib).items():
        assert f"| {label} | {version} |" in md, label
        assert f"<td>{html.escape(label)}</td><td>{html.escape(version)}</td>" in page
    assert ("| matplotlib |" in md) == matplotlib
    assert re.search(rf"\| date \| {today}T\d\d:\d\d:\d\d\+00:00 \|", md)


def check_runs(folder: Path, count: int, matplotlib: bool = True) -> list[dict]:
    """study.json records every run's software and date (the latest last)."""
    record = json.loads((folder / "study.json").read_text())
    runs = record["runs"]
    assert len(runs) == count
    latest = runs[-1]
    versions = expected_versions(matplotlib)
    assert latest["python"] == versions.pop("Python")
    assert latest["software"] == {label.lower(): v for label, v in versions.items()}
    date = datetime.datetime.fromisoformat(latest["date"])
    age = datetime.datetime.now(datetime.timezone.utc) - date
    assert datetime.timedelta(0) <= age < datetime.timedelta(minutes=15)
    return runs


@pytest.fixture(scope="module")
def relative_study(tmp_path_factory):
    """The study run from a temp folder with the default-style relative ``--out results``."""
    cwd = tmp_path_factory.mktemp("cwd")
    done = run([*bipedknee_command(), *STUDY, "--out", "results"], cwd)
    return cwd / "results", done


def test_relative_out_report_from_a_temp_folder(relative_study):
    folder, done = relative_study
    assert "report: results/report.md" in done.stdout
    check_report(folder)
    check_runs(folder, 1)
    md = (folder / "report.md").read_text()
    assert "](figures/fig04_cost.png)" in md  # relative to the report, not to the cwd
    assert "results/" not in " ".join(markdown_links(md))


def test_absolute_out_from_another_folder(relative_study, tmp_path):
    folder, _ = relative_study
    for name in ("report.md", "report.html", "figures"):  # written anew by the rerun
        path = folder / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = run([*bipedknee_command(), *STUDY, "--out", str(folder.resolve())], elsewhere)
    assert "(0 computed now" in done.stdout
    check_report(folder)
    runs = check_runs(folder, 2)
    assert runs[0]["date"] <= runs[1]["date"]
    assert not list(elsewhere.iterdir())  # nothing written in the current folder


def test_report_without_matplotlib_on_a_folder_without_recorded_runs(relative_study, tmp_path):
    """A folder whose manifest records no runs, rerun where matplotlib cannot be imported:
    the report (tables and claims) is still written and says which extra adds the figures."""
    source, _ = relative_study
    folder = tmp_path / "unrecorded"
    shutil.copytree(source, folder, ignore=shutil.ignore_patterns("figures", "report.*"))
    record = json.loads((folder / "study.json").read_text())
    unrecorded = {k: v for k, v in record.items() if k not in ("runs", "created")}
    (folder / "study.json").write_text(json.dumps(unrecorded, indent=1))
    done = run(
        [sys.executable, str(RUNNER), "--block", "matplotlib", *STUDY, "--out", "unrecorded"],
        tmp_path,
    )
    assert "(0 computed now" in done.stdout
    assert "matplotlib" in done.stderr  # the warning says what is missing
    assert not (folder / "figures").exists()
    check_report(folder, matplotlib=False)
    check_runs(folder, 1, matplotlib=False)
    record = json.loads((folder / "study.json").read_text())
    assert record["created"] is None  # unknown for a manifest without runs: not invented
    md = (folder / "report.md").read_text()
    rows = json.loads((folder / "table.json").read_text())
    for row in rows:  # the full results table is there
        assert f"| {row['robot']} | {row['speed']:.2f} | ok |" in md
