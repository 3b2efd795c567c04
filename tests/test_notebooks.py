"""The notebooks run top to bottom, quickly, leave nothing behind and are stored without outputs;
notebook 03's output embeds the replay page so that it shows without a kernel or a server."""

from __future__ import annotations

import html
import json
import re
import shutil
import sys
from pathlib import Path

import pytest

from bipedknee.viz.replay import page_info, scene_commands

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

FOLDER = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = ("01_inspect_dynamics.ipynb", "02_optimize_gait.ipynb", "03_replay.ipynb")
#: The kernel the notebooks run in: this interpreter's, under a name of its own. A kernel
#: named "python3" can be a user's or the machine's kernelspec (~/.local/share/jupyter, found
#: before the environment's own), and run another interpreter without these packages.
KERNEL = "bipedknee-tests"


@pytest.fixture
def this_interpreter_kernel(tmp_path, monkeypatch) -> str:
    """A kernelspec that runs ``sys.executable``, found through ``JUPYTER_PATH``."""
    spec = tmp_path / "jupyter" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    spec.joinpath("kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": KERNEL, "language": "python"})
    )
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    return KERNEL


def test_the_notebooks_kernel_is_this_interpreter(this_interpreter_kernel, tmp_path):
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell("import sys; print(sys.executable)")]
    client = nbclient.NotebookClient(notebook, timeout=120, kernel_name=this_interpreter_kernel)
    client.execute(cwd=str(tmp_path))
    assert notebook.cells[0].outputs[0]["text"].strip() == sys.executable


def test_notebooks_are_stored_without_outputs():
    assert sorted(p.name for p in FOLDER.glob("*.ipynb")) == sorted(NOTEBOOKS)
    for name in NOTEBOOKS:
        notebook = nbformat.read(FOLDER / name, as_version=4)
        nbformat.validate(notebook)
        assert notebook.cells[0].cell_type == "markdown"
        for cell in notebook.cells:
            if cell.cell_type == "code":
                assert cell.outputs == [] and cell.execution_count is None, name


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path, monkeypatch, this_interpreter_kernel):
    """Execute a copy (outputs are never written back) in a kernel of this interpreter, with a
    temporary folder of its own that must be as empty after the run as before."""
    work = tmp_path / "notebooks"
    shutil.copytree(FOLDER, work)
    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))  # the kernel's tempfile.gettempdir()
    original = (FOLDER / name).read_bytes()
    notebook = nbformat.read(work / name, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=300,
        kernel_name=this_interpreter_kernel,
        resources={"metadata": {"path": str(work)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    errors = [
        output
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "error"
    ]
    assert not errors
    assert (FOLDER / name).read_bytes() == original
    assert sorted(p.name for p in temp.iterdir()) == [], f"{name} left files in the temp folder"
    assert sorted(p.name for p in work.iterdir()) == sorted(p.name for p in FOLDER.iterdir())
    # nothing points at a server that dies with the kernel
    for cell in notebook.cells:
        for output in cell.get("outputs", []):
            markup = output.get("data", {}).get("text/html", "")
            assert not re.search(r"<iframe[^>]*\ssrc=", markup), name
    if name == "03_replay.ipynb":
        check_embedded_replay(notebook)


def check_embedded_replay(notebook):
    """The replay page is embedded whole: the srcdoc of an iframe holds the exported page with
    its scene (every frame of the animation) and no reference to a server."""
    markups = [
        output["data"]["text/html"]
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if "text/html" in output.get("data", {})
    ]
    pages = [
        html.unescape(match)
        for markup in markups
        for match in re.findall(r'<iframe[^>]*\ssrcdoc="([^"]*)"', markup)
    ]
    assert len(pages) == 2, "the exported replay and the static snapshot of show()"
    info = page_info(pages[0])
    assert info["robot"] == "fourbar" and info["steps"] == 6 and info["fps"] == 30
    replay, still = (scene_commands(page) for page in pages)
    (animation,) = [c for c in replay if c["type"] == "set_animation"]
    assert len(animation["animations"]) > 10  # every link, the CoM, the arrow, the view
    for track in animation["animations"][0]["clip"]["tracks"]:
        assert len(track["keys"]) == info["keyframes"]
    assert not [c for c in still if c["type"] == "set_animation"]
    for commands in (replay, still):
        objects = [c["path"] for c in commands if c["type"] == "set_object"]
        assert any(p.startswith("/meshcat/bipedknee/fourbar/visuals/") for p in objects)
    for page in pages:  # three.js inlined, no server, no address but XML namespaces
        assert len(page) > 500_000 and not re.search(r"<script[^>]*\bsrc\s*=", page, re.I)
        assert "viewer.connect(" not in page
        urls = set(re.findall(r"https?://[^\s\"'<>)]*", page))
        assert urls <= {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg"}, urls
