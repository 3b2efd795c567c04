"""The README and the documentation pages that hold its examples stay true: the set-up commands
are the CI's, every command line of a page parses, the Python examples run and do what their
comments say, every link leads to a file and every page to the documentation build, and the
README's answer is the results page's."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: The README's most lines: it stays one page, the rest is in docs/.
MAX_README_LINES = 200
#: Pages whose Python blocks run here, each in one namespace, block after block.
EXAMPLE_PAGES = ("README.md", "docs/tour.md")


def setup_commands():
    lines = README.read_text().splitlines()
    start = lines.index("```bash")
    return lines[start + 1], lines[start + 2]


def _pages() -> list[Path]:
    """The README and every Markdown page of the documentation."""
    return [README, *sorted(DOCS.glob("*.md"))]


def _blocks(path: Path, language: str) -> list[str]:
    """The fenced code blocks of one language in a Markdown page, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```$", path.read_text(), re.M | re.S)


def _toctree() -> list[str]:
    index = (DOCS / "index.md").read_text()
    tree = index[index.index("```{toctree}") :]
    tree = tree[: tree.index("```", 3)]
    return [line.strip() for line in tree.splitlines()[1:] if line.strip() and ":" not in line]


def test_readme_starts_with_two_setup_commands():
    lines = README.read_text().splitlines()
    assert lines[0].startswith("# ")
    main, tests = setup_commands()
    assert main.startswith("pip install") and "bipedknee study" in main
    assert tests.startswith("pip install") and "pytest" in tests


def test_ci_runs_the_readme_test_command():
    _, tests = setup_commands()
    script = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in script


def test_cli_has_the_main_job():
    from bipedknee.cli import build_parser

    args = build_parser().parse_args(["study"])
    assert args.speed_min == 0.4 and args.speed_max == 1.4 and args.speed_step == 0.1
    assert args.robots == ["revolute", "fourbar"] and args.out == "results"


def test_the_readme_is_one_page_and_the_docs_hold_the_rest():
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines"
    for page in DOCS.glob("*.md"):
        included = re.findall(r"^```\{(?:include|literalinclude)\}\s+(\S+)", page.read_text(), re.M)
        for name in included:
            assert (page.parent / name).resolve() != README, (
                f"{page.name} includes the README: the docs pages stand on their own"
            )


def test_every_link_leads_to_a_file_and_every_page_is_built():
    pages = set(_toctree())
    for page in _pages():
        links = re.findall(r"\]\(([^)\s]+)\)", page.read_text())
        for link in links:
            if re.match(r"[a-z]+:", link) or link.startswith("#"):
                continue
            target = (page.parent / link.split("#")[0]).resolve()
            assert target.exists(), f"{page.name} links {link}, which does not exist"
            assert target != README or page == README, f"{page.name} sends the reader to the README"
            if target.parent == DOCS and target.suffix == ".md" and target.stem != "index":
                assert target.stem in pages, f"{link} is not in the toctree of docs/index.md"
    for name in pages:
        assert (DOCS / f"{name}.md").is_file() or (DOCS / f"{name}.rst").is_file(), name
    orphans = {p.stem for p in DOCS.glob("*.md")} - pages - {"index"}
    assert not orphans, f"pages outside the toctree: {sorted(orphans)}"


def _command_lines() -> list[tuple[str, str]]:
    """(page, line) of every ``bipedknee ...`` line in the bash blocks of the pages."""
    found = []
    for page in _pages():
        for block in _blocks(page, "bash"):
            found += [
                (page.name, line) for line in block.splitlines() if line.startswith("bipedknee ")
            ]
    return found


def test_the_pages_show_commands():
    pages = {page for page, _ in _command_lines()}
    assert {"README.md", "command_line.md"} <= pages
    assert len(_command_lines()) >= 12


@pytest.mark.parametrize(("page", "line"), _command_lines())
def test_every_command_of_the_pages_parses(page, line, capsys):
    from bipedknee.cli import build_parser

    words = shlex.split(line, comments=True)[1:]
    if "--help" in words:
        with pytest.raises(SystemExit) as exit_:
            build_parser().parse_args(words)
        assert exit_.value.code == 0
        assert "--speed" in capsys.readouterr().out
    else:
        args = build_parser().parse_args(words)
        assert callable(args.func), (page, line)


def test_the_design_page_quotes_the_search_defaults():
    from bipedknee.cli import build_parser
    from bipedknee.study import design

    args = build_parser().parse_args(["design"])
    text = re.sub(r"\s+", " ", (DOCS / "design_search.md").read_text())
    assert args.speeds == [0.6, 1.0, 1.4] and "default 0.6 1.0 1.4 m/s" in text
    assert args.box_width == 0.08 and args.box_height == 0.12
    assert "`--box-width 0.08 --box-height 0.12` m" in text
    # None: the library's default of the structure (--knee), the four-bar's quoted
    assert args.designs is None and design.DEFAULT_DESIGNS == 512 and "`--designs` (512)" in text
    assert args.refine is None and design.DEFAULT_REFINE == 3 and "`--refine` (3)" in text
    assert args.refine_evaluations is None and design.DEFAULT_REFINE_EVALUATIONS == 60
    assert "`--refine-evaluations` (60)" in text
    assert args.family_separation == 0.3 and "`--family-separation` (0.3" in text
    assert args.min_bar_angle == 20.0 and args.min_dead_point_angle == 20.0
    assert args.min_link_length == 0.01 and "links under 1 cm" in text


def test_the_readme_answer_is_the_results_page_s():
    readme = README.read_text()
    answer = readme.split("## The answer so far", 1)[1].split("\n## ", 1)[0]
    results = re.sub(r"\s+", " ", (DOCS / "results.md").read_text())
    figures = re.findall(r"\d+(?:\.\d+)?(?:-\d+(?:\.\d+)?)? %", answer)
    assert len(figures) >= 4
    for figure in figures:
        assert figure in results, f"the README's {figure} is not on the results page"
    dates = set(re.findall(r"\d{4}-\d{2}-\d{2}", answer))
    assert dates and "(docs/results.md)" in answer
    for date in dates:  # every result the answer quotes carries the date of its run there
        assert f"{date})" in results, date


class _Visualizers:
    """Wraps ``bk.replay`` and ``bk.show`` to close every Meshcat server an example starts."""

    def __init__(self, monkeypatch):
        import bipedknee as bk

        self.started: list = []
        for name in ("replay", "show"):
            monkeypatch.setattr(bk, name, self._recording(getattr(bk, name)))

    def _recording(self, function):
        def wrapper(*args, **kwargs):
            viz = function(*args, **kwargs)
            self.started.append(viz)
            return viz

        return wrapper

    def close(self):
        for viz in self.started:
            viz.close()


def _run_examples(page: str, tmp_path, monkeypatch) -> dict:
    """Runs the Python blocks of a page in a fresh folder, in one namespace."""
    blocks = _blocks(ROOT / page, "python")
    assert blocks, f"{page} has no Python example"
    monkeypatch.chdir(tmp_path)
    visualizers = _Visualizers(monkeypatch)
    namespace: dict = {"__name__": "__example__"}
    try:
        for block in blocks:
            exec(compile(block, page, "exec"), namespace)
    finally:
        visualizers.close()
    namespace["_visualizers"] = visualizers.started
    return namespace


def _check_gait_example(ns: dict, tmp_path) -> None:
    """What the comments of the gait lines say: a feasible gait that passes the oracle's check,
    a file that reads back to it, and a simulated multiplier of delta^2."""
    import bipedknee as bk

    gait, robot, sim = ns["gait"], ns["robot"], ns["sim"]
    assert gait.is_feasible() and gait.check(robot).ok
    assert gait.speed == pytest.approx(1.0, abs=1e-3)  # within the feasibility tolerance
    again = bk.Gait.load(tmp_path / "fourbar-1.0.json")
    np.testing.assert_allclose(again.cost, gait.cost, rtol=1e-12)
    np.testing.assert_allclose(sim.multiplier, gait.delta**2, rtol=1e-6)


def test_the_readme_examples_run(tmp_path, monkeypatch, capsys):
    ns = _run_examples("README.md", tmp_path, monkeypatch)
    printed = capsys.readouterr().out.splitlines()
    assert "True" in printed  # gait.check(robot).ok
    assert ns["A"].shape == (5, 5) and ns["D"].shape == (5, 4)
    np.testing.assert_allclose(ns["A"], ns["A"].T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(ns["A"]) > 0)
    _check_gait_example(ns, tmp_path)
    page = (tmp_path / "walk.html").read_text(encoding="utf-8")
    assert "<html" in page.lower() and not re.search(r'<script[^>]+src="https?:', page)


def test_the_tour_examples_run(tmp_path, monkeypatch):
    ns = _run_examples("docs/tour.md", tmp_path, monkeypatch)
    import pinocchio as pin

    robot, theta, dtheta = ns["robot"], ns["theta"], ns["dtheta"]
    assert ns["A"].shape == (5, 5) and ns["D"].shape == (5, 4)
    # dA/dt - 2C is skew-symmetric, dA/dt by central differences along dtheta
    h = 1e-6
    dA = (robot.mass_matrix(theta + h * dtheta) - robot.mass_matrix(theta - h * dtheta)) / (2 * h)
    N = dA - 2 * ns["C"]
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-5 * np.abs(dA).max())
    assert isinstance(robot.model, pin.Model) and isinstance(ns["wrapper"], pin.RobotWrapper)
    np.testing.assert_allclose(ns["wrapper"].q0, ns["q0"], atol=1e-12)
    assert ns["x"].shape == (robot.model.nq,)
    _check_gait_example(ns, tmp_path)
    assert (tmp_path / "walk.html").is_file()
    assert len(ns["_visualizers"]) == 2
    assert all(viz.window.server_proc.poll() is not None for viz in ns["_visualizers"])
