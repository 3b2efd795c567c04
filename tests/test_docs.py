"""The documentation builds with Sphinx without a warning, documents every public name, renders the
Google docstrings, executes the notebooks and shows the replay of notebook 03 offline."""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import chromium_screenshot_command

import bipedknee
from bipedknee.viz.replay import page_info

pytest.importorskip("sphinx")
pytest.importorskip("myst_nb")

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
NOTEBOOKS = ("01_inspect_dynamics", "02_optimize_gait", "03_replay")

pytestmark = pytest.mark.slow


def _tree(folder: Path) -> dict[str, int]:
    """Relative path -> modification time of every file under a folder (symlinks followed)."""
    return {
        str(p.relative_to(folder)): p.stat().st_mtime_ns
        for p in folder.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """``sphinx-build -W --keep-going -b html docs <tmp>``: the build the README documents."""
    out = tmp_path_factory.mktemp("docs") / "html"
    # the notebooks' "python3" kernel is this interpreter: a user's or the machine's kernelspec
    # of that name (found before the environment's own) could run another one
    jupyter = tmp_path_factory.mktemp("jupyter")
    spec = jupyter / "path" / "kernels" / "python3"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    spec.joinpath("kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "python3", "language": "python"})
    )
    kernel = {"JUPYTER_DATA_DIR": str(jupyter / "data"), "JUPYTER_PATH": str(jupyter / "path")}
    sources = (DOCS, ROOT / "notebooks")
    before = [_tree(folder) for folder in sources]
    result = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", str(DOCS), str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path_factory.getbasetemp(),
        env={**os.environ, "MPLBACKEND": "Agg", **kernel},
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-5000:]
    assert "build succeeded" in result.stdout
    assert [_tree(folder) for folder in sources] == before, "the build wrote into the sources"
    return out


def _page(site: Path, name: str) -> str:
    path = site / f"{name}.html"
    assert path.is_file(), f"no page {name}.html"
    return path.read_text(encoding="utf-8")


def _text(site: Path, name: str) -> str:
    """A page's text without markup (code is split into highlighting spans), with single spaces
    and plain quotes (Sphinx typesets them)."""
    text = html.unescape(re.sub(r"<[^>]+>", "", _page(site, name)))
    text = text.replace("\u2019", "'").replace("\u201c", '"').replace("\u201d", '"')
    return re.sub(r"[ \t\n]+", " ", text)


def test_every_public_name_is_documented(site):
    ids = set()
    for page in (site / "api").glob("*.html"):
        ids |= set(re.findall(r'\bid="(bipedknee\.[\w.]+)"', page.read_text(encoding="utf-8")))
    documented = {name.rsplit(".", 1)[1] for name in ids}
    missing = sorted(set(bipedknee.__all__) - documented)
    assert not missing, f"public names without an entry in the API reference: {missing}"


@pytest.mark.parametrize(
    ("page", "names"),
    [
        ("api/robots", ["bipedknee.load_biped", "bipedknee.Biped", "bipedknee.Biped.mass_matrix"]),
        ("api/gaits", ["bipedknee.optimize_gait", "bipedknee.GaitOptions", "bipedknee.Gait"]),
        ("api/simulation", ["bipedknee.simulate", "bipedknee.SimulationResult"]),
        ("api/study", ["bipedknee.run_study"]),
        ("api/replay", ["bipedknee.replay", "bipedknee.export_html", "bipedknee.show"]),
        ("api/exceptions", ["bipedknee.BipedKneeError", "bipedknee.InvalidInput"]),
    ],
)
def test_api_pages_render_the_google_docstrings(site, page, names):
    text = _page(site, page)
    for name in names:
        assert f'id="{name}"' in text, f"{name} is not documented on {page}"
    # napoleon turned the Google sections into field lists: no raw "Args:" is left
    assert "Parameters" in text or page == "api/exceptions"
    assert not re.search(r">\s*(Args|Returns|Raises):\s*<", text)


def test_function_page_has_its_parameters_and_errors(site):
    text = _text(site, "api/gaits")
    start = text.index("optimize_gait(")
    entry = text[start : text.index("class bipedknee.GaitOptions", start)]
    for part in ("robot", "speed", "x0", "Returns", "Raises", "GaitNotFound", "[m/s]"):
        assert part in entry


@pytest.mark.parametrize(
    ("page", "part"),
    [
        ("tour", "bk.optimize_gait(robot, speed=1.0)"),
        ("install", "BIPEDKNEE_CACHE_DIR"),
        ("command_line", "--option NAME=VALUE"),
        ("study_folder", "study.lock"),
        ("design_search", "best_design.json"),
        ("robustness", "bipedknee robustness --list"),
        ("results", "none of the paper's section V"),
        ("gait_files", "bipedknee-gait/3"),
        ("modelling", "theta1 = q1 - q2"),
        ("performance", "bench_first_run.py"),
        ("architecture", "tests/test_layers.py"),
    ],
)
def test_the_pages_hold_their_text(site, page, part):
    assert part in _text(site, page)


def test_citation(site):
    citing = _text(site, "citing")
    for part in ("Hamon", "Aoustin", "Study of different structures of the knee joint", "2009"):
        assert part in citing


def test_notebooks_are_executed(site):
    for name in NOTEBOOKS:
        text = _page(site, f"notebooks/{name}")
        assert "cell_output" in text, f"{name} has no outputs"
        assert "Traceback" not in text
    for name in NOTEBOOKS[:2]:  # matplotlib figures
        images = re.findall(
            r'<img [^>]*src="\.\./(_images/[^"]+\.png)"', _page(site, f"notebooks/{name}")
        )
        assert images and all((site / image).is_file() for image in images), name
    summary = _text(site, "notebooks/02_optimize_gait")
    assert summary.count("feasible") >= 2 and "multiplier" in summary


def _embedded_pages(site: Path) -> list[str]:
    text = _page(site, "notebooks/03_replay")
    return [html.unescape(m) for m in re.findall(r'<iframe[^>]*\ssrcdoc="([^"]*)"', text)]


def test_replay_page_is_embedded(site):
    pages = _embedded_pages(site)
    assert len(pages) == 2
    info = page_info(pages[0])
    assert info["robot"] == "fourbar" and info["steps"] == 6
    assert not re.search(r'<iframe[^>]*\ssrc="', _page(site, "notebooks/03_replay"))


@pytest.mark.browser
def test_embedded_replay_renders_offline(site, tmp_path):
    """Headless Chromium, network off, draws the robot from the iframe of the built page."""
    chromium = shutil.which("chromium")
    if chromium is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    text = _page(site, "notebooks/03_replay")
    (frame,) = re.findall(r'<iframe[^>]*\ssrcdoc="[^"]*"[^>]*>\s*</iframe>', text)[:1]
    frame = re.sub(r'style="[^"]*"', 'style="width: 800px; height: 600px; border: none"', frame)
    wrapper = tmp_path / "embedded.html"
    wrapper.write_text(f'<html><body style="margin: 0">{frame}</body></html>', encoding="utf-8")
    shot = tmp_path / "embedded.png"
    subprocess.run(
        chromium_screenshot_command(
            chromium, wrapper.as_uri(), shot, tmp_path / "profile", budget_ms=3000
        ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        timeout=120,
    )
    from PIL import Image

    image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    trunk = (b > 150) & (r < 110) & (g < 130)  # the blue trunk of the URDF
    legs = (r > 180) & (g > 100) & (b < 140) | (g > 140) & (r < 150) & (b < 140)
    assert trunk.sum() > 500 and legs.sum() > 500
    assert np.nonzero(trunk)[0].mean() < np.nonzero(legs)[0].mean()  # upright, trunk on top
