"""The study report, in Markdown and HTML, with the seed's claims (:mod:`.claims`) first.

:func:`write_report` writes ``report.md`` and a self-contained
``report.html`` (figures embedded as data URIs): a short summary and the claims first, then the
figures, then the set-up (with the software that produced the results, see :func:`provenance`),
the feasible speed ranges and the full results table. Without matplotlib the report is still
written, without figures, and says which extra adds them.
"""

from __future__ import annotations

import base64
import datetime
import html
import importlib.metadata
import importlib.util
import json
import math
import os
import platform
import urllib.parse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes

#: The robots compared: (four-bar, revolute) names as used in the rows.
from .claims import VERDICTS, Claim

SOFTWARE = (
    ("bipedknee", "bipedknee"),
    ("pinocchio", "Pinocchio"),
    ("numpy", "NumPy"),
    ("scipy", "SciPy"),
    ("numba", "Numba"),
    ("matplotlib", "matplotlib"),
)

#: The install command that adds the figures.
PLOTS_EXTRA = 'pip install "bipedknee[plots]"'


def provenance() -> dict[str, Any]:
    """What is producing a result now: the date and the versions of the software.

    Returns:
        ``{"date": ISO 8601 UTC time to the second, "python": version, "platform": text,
        "software": {module: version}}`` with the modules of :data:`SOFTWARE`; matplotlib is left
        out when it cannot be imported, and a module that cannot be found says
        ``"not installed"``. matplotlib is not imported (its version comes from the package
        metadata), the others are dependencies of bipedknee and imported anyway.
    """
    software: dict[str, str] = {}
    for module, _ in SOFTWARE:
        version = _module_version(module)
        if version is not None or module != "matplotlib":
            software[module] = version or "not installed"
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "software": software,
    }


def _module_version(module: str) -> str | None:
    """The version of an importable module, None when it cannot be imported."""
    try:
        if importlib.util.find_spec(module) is None:  # also None when blocked in sys.modules
            return None
    except (ImportError, ValueError):
        return None
    if module != "matplotlib":  # imported anyway by bipedknee: read the running version
        try:
            version = getattr(__import__(module), "__version__", None)
        except ImportError:
            return None
        if version:
            return str(version)
    distribution = {"pinocchio": "pin"}.get(module, module)
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _software_rows(run: Mapping[str, Any], runs: Sequence[Mapping[str, Any]]):
    """(item, value) rows of the software table of the report."""
    yield "date", str(run.get("date", "-"))
    yield "Python", str(run.get("python", "-"))
    software = run.get("software") or {}
    for module, label in SOFTWARE:
        if module in software:
            yield label, str(software[module])
    if run.get("platform"):
        yield "platform", str(run["platform"])
    earlier = [r for r in runs if isinstance(r, Mapping) and r is not run and r != run]
    if earlier:
        other = set()  # versions of earlier runs that differ from this run's
        for r in earlier:
            versions = r.get("software") if isinstance(r.get("software"), Mapping) else {}
            other |= {
                f"{label} {versions[m]}"
                for m, label in SOFTWARE
                if m in versions and versions[m] != software.get(m)
            }
            if r.get("python") and r.get("python") != run.get("python"):
                other.add(f"Python {r['python']}")
        first = earlier[0].get("date", "?")
        text = f"{len(earlier) + 1} runs over this folder, the earliest recorded on {first}"
        if other:
            text += f" (earlier runs also used {', '.join(sorted(other))})"
        yield "runs", text + "; each is recorded in study.json"


# ----------------------------------------------------------------------------------- report
def write_report(
    out_dir: str | os.PathLike,
    rows: Sequence[Mapping[str, Any]],
    config: Mapping[str, Any],
    figures: Mapping[str, Sequence[str | os.PathLike]],
    claims: Sequence[Claim],
    feasible_range: Mapping[str, tuple[float, float] | None],
    *,
    run: Mapping[str, Any] | None = None,
    runs: Sequence[Mapping[str, Any]] = (),
    missing_figures: str | None = None,
    unbacked: Sequence[str] | None = None,
    limit: Sequence[Any] = (),
    limit_skipped: str | None = None,
) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` atomically in ``out_dir``.

    The report opens with a short summary (speeds, feasible ranges, verdict counts) and the
    claims table (see :func:`~bipedknee.study.claims.evaluate_claims`), then the figures (Markdown: links relative to the
    report's folder; HTML: the PNGs embedded as base64 data URIs, so the file is self-contained),
    then the set-up (``config`` flattened into a parameter table, and the software and date that
    produced the results), the feasible speed range and probe results of each robot, and the
    results table (one row per study row; a failure shows its reason).

    Args:
        out_dir: Folder of the report (created if needed), relative to the current folder or
            absolute.
        rows: Study rows.
        config: Study configuration: parameters and their values (nested mappings allowed).
        figures: Figure name -> its files (as returned by :func:`bipedknee.study.figures.make_figures`):
            ordinary paths, absolute or relative to the current folder. Files outside
            ``out_dir`` are linked with ``..`` (the HTML embeds them all the same).
        claims: Claims to report, in order.
        feasible_range: Robot -> (lowest, highest) speed with a feasible gait [m/s], or None.
        run: The software and date of the run (as :func:`provenance` returns; default: now).
        runs: Earlier runs over the same results (as recorded in the study's ``study.json``),
            mentioned in the software table when there are any.
        missing_figures: Why there are no figures (shown in their place), e.g. matplotlib not
            installed.
        unbacked: The rows left out because their gaits fail the oracle, one line each (see
            :func:`~bipedknee.study.backing.backed_rows`); given, the report says that its
            numbers come from gaits that pass :meth:`Gait.check
            <bipedknee.gait.result.Gait.check>` and lists these; None says nothing of it.
        limit: The claims at the free-trajectory limit beside the study's family's
            (:class:`~bipedknee.study.limit.LimitSet`, one per robot set): a section after the
            claims shows them claim by claim, with what changes at the limit, and the C_W of
            both families at the limit's speeds.
        limit_skipped: Why this run did not compute the limit (the ``free`` extra missing):
            that section says so, with the command that installs it, beside what ``limit``
            holds from earlier runs.

    Returns:
        ``(report.md, report.html)`` paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = provenance() if run is None else run
    files = _FigureFiles(out)
    blocks = _blocks(rows, config, figures, claims, feasible_range, files, run, runs)
    if limit or limit_skipped is not None:
        from .limit import limit_blocks

        at = next(i for i, b in enumerate(blocks) if b.kind == "h2" and b.text == "Figures")
        blocks[at:at] = limit_blocks(limit, limit_skipped)
    if unbacked is not None:
        at = next(i for i, b in enumerate(blocks) if b.kind == "h2" and b.text == "Figures")
        checked = sum(1 for r in rows if r.get("status") == "ok")
        blocks.insert(at, _Block("p", oracle_paragraph(checked, unbacked)))
    return write_pages(out, _figures_or_note(blocks, figures, missing_figures))


def oracle_paragraph(checked: int, unbacked: Sequence[str]) -> str:
    """What a report says of the gaits behind its numbers: how many pass the oracle
    (``checked``), and the rows left out because theirs do not (``unbacked``, one line each)."""
    text = (
        f"Every number of this report comes from a gait that passes Gait.check ({checked} gait "
        f"file{'s' if checked != 1 else ''}: the plain NumPy + Pinocchio oracle recomputes each "
        "gait's margins, cost and delta from its samples and parameters)."
    )
    if unbacked:
        text += (
            f" Not reported as results ({len(unbacked)}, shown as failed below): "
            + "; ".join(unbacked)
            + "."
        )
    return text


def _figures_or_note(blocks: list[_Block], figures: Any, missing: str | None) -> list[_Block]:
    """The blocks with the ``"figures"`` placeholder dropped, or replaced by the reason there
    are no figures when none were written."""
    if figures:
        return [b for b in blocks if b.kind != "figures"]
    index = next(i for i, b in enumerate(blocks) if b.kind == "figures")
    return [
        *blocks[:index],
        _Block("p", missing or "No figures were written."),
        *blocks[index + 1 :],
    ]


def write_pages(
    out: Path, blocks: Sequence[_Block], html: Callable[[str], str] | None = None
) -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` of the blocks into ``out``
    (atomically), the HTML page passed through ``html`` when given (e.g. cell colours).

    The study, the design search and the robustness run write their reports with it.

    Returns:
        ``(report.md, report.html)`` paths.
    """
    md_path, html_path = out / "report.md", out / "report.html"
    page = _render_html(blocks)
    atomic_write_bytes(md_path, _render_markdown(blocks).encode("utf-8"))
    atomic_write_bytes(html_path, (html(page) if html else page).encode("utf-8"))
    return md_path, html_path


@dataclass(frozen=True)
class _File:
    """A file of the report: where it is and how the report's folder links to it."""

    path: Path  # absolute
    link: str  # URL relative to the report's folder (percent-encoded, forward slashes)

    @property
    def suffix(self) -> str:
        return self.path.suffix.lower()


class _FigureFiles:
    """The one place that knows paths relative to the report's folder.

    Figure paths are ordinary paths (absolute, or relative to the current folder, as
    :func:`bipedknee.study.figures.make_figures` returns them for a relative output folder); both they and
    the report's folder are made absolute before the link is computed, so the link is right for
    a relative or absolute folder and from any current folder.
    """

    def __init__(self, out: Path):
        self.out = Path(os.path.abspath(out))

    def file(self, path: str | os.PathLike) -> _File:
        absolute = Path(os.path.abspath(path))
        relative = Path(os.path.relpath(absolute, self.out)).as_posix()
        return _File(absolute, urllib.parse.quote(relative))


@dataclass(frozen=True)
class _Block:
    """A piece of the report, rendered to Markdown or HTML (all text is plain, unescaped)."""

    kind: str  # "h1", "h2", "p", "table", "figure" or "figures" (where the figures go)
    text: str = ""
    header: tuple[str, ...] = ()
    rows: tuple[tuple[str, ...], ...] = ()
    image: _File | None = None
    others: tuple[_File, ...] = ()


def _summary(rows, claims: Sequence[Claim], feasible_range, run: Mapping[str, Any]) -> str:
    """The report's opening paragraph."""
    from .._version import __version__

    main = sorted({float(r["speed"]) for r in rows if not r.get("probe")})
    robots = list(dict.fromkeys([*feasible_range, *(str(r["robot"]) for r in rows)]))
    parts = [
        "Energy-optimal cyclic gaits of the two planar bipeds over walking speed, reproducing "
        "section V of the seed paper (Hamon and Aoustin, Humanoids 2009)."
    ]
    if main:
        span = f"{main[0]:.2f}" if len(main) == 1 else f"{main[0]:.2f} to {main[-1]:.2f}"
        parts.append(
            f"{len(robots)} robot{'s' if len(robots) != 1 else ''} at {len(main)} main speed"
            f"{'s' if len(main) != 1 else ''} ({span} m/s), {len(rows)} points in all."
        )
    ranges = []
    for robot in robots:
        span = feasible_range.get(robot)
        ranges.append(f"{robot} {span[0]:.2f} to {span[1]:.2f} m/s" if span else f"{robot} none")
    if ranges:
        parts.append(f"Speeds with a feasible gait: {'; '.join(ranges)}.")
    if claims:
        words = {  # verdict -> (singular, plural)
            "holds": ("holds", "hold"),
            "partly": ("holds partly", "hold partly"),
            "does not hold": ("does not hold", "do not hold"),
            "untested": ("is untested", "are untested"),
        }
        counts = [(sum(c.verdict == v for c in claims), words[v]) for v in VERDICTS]
        said = [f"{n} {one if n == 1 else many}" for n, (one, many) in counts if n]
        text = said[0] if len(said) == 1 else ", ".join(said[:-1]) + " and " + said[-1]
        parts.append(f"Of the {len(claims)} claims of the seed checked, {text}.")
    parts.append(
        f"Produced by bipedknee {run.get('software', {}).get('bipedknee', __version__)} on "
        f"{run.get('date', '?')} (software versions under Set-up)."
    )
    return " ".join(parts)


def _blocks(rows, config, figures, claims, feasible_range, files, run, runs) -> list[_Block]:
    return [
        _Block("h1", "Knee study: single-axis (revolute) vs four-bar knees"),
        _Block("p", _summary(rows, claims, feasible_range, run)),
        _Block("h2", "Claims of the seed"),
        _Block(
            "table",
            header=("Claim", "Verdict", "Evidence"),
            rows=tuple((f"{c.key}: {c.statement}", c.verdict, c.evidence) for c in claims),
        ),
        _Block(
            "p",
            "Verdicts are computed by bipedknee.study.claims.evaluate_claims from the main-range points "
            "where both robots have a feasible gait: a claim holds when it is true at every "
            "common speed, does not hold when it is true at none, and holds partly otherwise "
            "(the stance-leg share and template claims combine two conditions, as their "
            "statements say).",
        ),
        _Block("h2", "Figures"),
        _Block("figures"),
        *_figure_blocks(figures, files),
        _Block("h2", "Set-up"),
        _Block("table", header=("Parameter", "Value"), rows=tuple(_flatten(config))),
        _Block("p", "Software that produced these results:"),
        _Block("table", header=("Item", "Version"), rows=tuple(_software_rows(run, runs))),
        _Block("h2", "Feasible speed range"),
        _Block(
            "table",
            header=("Robot", "Feasible range [m/s]", "Main-range points with a feasible gait"),
            rows=tuple(_range_rows(rows, feasible_range)),
        ),
        _Block("p", "Probes (speeds outside the main range, walked outwards until a failure):"),
        _Block("table", header=("Robot", "Speed [m/s]", "Result"), rows=tuple(_probe_rows(rows))),
        _Block("h2", "Results"),
        _Block("table", header=_RESULT_HEADER, rows=tuple(_result_rows(rows))),
    ]


_RESULT_HEADER = (
    "Robot",
    "Speed [m/s]",
    "Status",
    "C_W [J/m]",
    "delta",
    "Step [m]",
    "Period [s]",
    "psi knee [%]",
    "psi hip [%]",
    "Delta_H [mm]",
    "Impulse [N s]",
    "Max torque [N m]",
    "Start",
    "Wall time [s]",
)


def _fmt(value: Any, spec: str, scale: float = 1.0) -> str:
    """A number formatted, or "-" when missing or not finite."""
    if value is None or isinstance(value, str):
        return "-" if not value else str(value)
    number = float(value)
    return f"{scale * number:{spec}}" if math.isfinite(number) else "-"


def _status(row: Mapping[str, Any]) -> str:
    if row.get("status") == "ok":
        text = "ok" if row.get("feasible") else "infeasible"
        if not row.get("feasible"):
            text += f" (max violation {_fmt(row.get('max_violation'), '.2g')})"
    else:
        reason = str(row.get("reason") or "").strip()
        text = f"{row.get('status', 'failed')}: {reason}" if reason else str(row.get("status"))
    return text + (" (probe)" if row.get("probe") else "")


def _sorted_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    order = {robot: i for i, robot in enumerate(dict.fromkeys(str(r["robot"]) for r in rows))}
    return sorted(rows, key=lambda r: (order[str(r["robot"])], float(r["speed"])))


def _result_rows(rows: Sequence[Mapping[str, Any]]):
    for r in _sorted_rows(rows):
        yield (
            str(r["robot"]),
            _fmt(r["speed"], ".2f"),
            _status(r),
            _fmt(r.get("cost"), ".2f"),
            _fmt(r.get("delta"), ".4f"),
            _fmt(r.get("step_length"), ".3f"),
            _fmt(r.get("period"), ".3f"),
            _fmt(r.get("psi_stance_knee"), ".1f", 100.0),
            _fmt(r.get("psi_stance_hip"), ".1f", 100.0),
            _fmt(r.get("delta_h"), ".1f", 1000.0),
            _fmt(r.get("impulse_norm"), ".2f"),
            _fmt(r.get("max_torque"), ".1f"),
            str(r.get("start") or "-"),
            _fmt(r.get("wall_time"), ".1f"),
        )


def _range_rows(rows, feasible_range: Mapping[str, tuple[float, float] | None]):
    robots = list(dict.fromkeys([*feasible_range, *(str(r["robot"]) for r in rows)]))
    for robot in robots:
        span = feasible_range.get(robot)
        text = f"{span[0]:.2f} to {span[1]:.2f}" if span else "no feasible gait"
        main = [r for r in rows if r["robot"] == robot and not r.get("probe")]
        good = sum(1 for r in main if r.get("status") == "ok" and r.get("feasible"))
        yield robot, text, f"{good} of {len(main)}"


def _probe_rows(rows):
    probes = [r for r in _sorted_rows(rows) if r.get("probe")]
    if not probes:
        yield "-", "-", "no probe points"
    for r in probes:
        found = r.get("status") == "ok" and r.get("feasible")
        result = "feasible gait" if found else _status(r).removesuffix(" (probe)")
        yield str(r["robot"]), _fmt(r["speed"], ".2f"), result


def _flatten(config: Mapping[str, Any], prefix: str = ""):
    """(dotted name, value text) pairs of a nested mapping."""
    if not config and not prefix:
        yield "-", "no configuration given"
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            yield from _flatten(value, f"{name}.")
        else:
            yield name, _value_text(value)


def _value_text(value: Any) -> str:
    if isinstance(value, (str, bool)) or value is None:
        return str(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return f"{value:g}" if isinstance(value, (float, np.floating)) else str(value)
    if isinstance(value, Mapping):
        return "{}"
    try:
        return json.dumps(value, default=str)
    except (TypeError, ValueError):
        return str(value)


def _figure_blocks(
    figures: Mapping[str, Sequence[str | os.PathLike]],
    files: _FigureFiles,
    captions: Mapping[str, str] | None = None,
) -> list[_Block]:
    """One figure block per figure (name -> its files): the PNG shown, the other files linked,
    the caption of its name in ``captions`` (default: the study's, :data:`.figures.FIGURES`)."""
    from .figures import FIGURES

    captions = FIGURES if captions is None else captions
    blocks = []
    for name, paths in figures.items():
        written = [files.file(p) for p in paths]
        png = next((f for f in written if f.suffix == ".png"), None)
        others = tuple(f for f in written if f != png)
        blocks.append(_Block("figure", text=captions.get(name, name), image=png, others=others))
    return blocks


def software_block() -> _Block:
    """The software table of a report on this run (:func:`provenance`)."""
    return _Block(
        "table", header=("software", "version"), rows=tuple(_software_rows(provenance(), ()))
    )


# -------------------------------------------------------------------------------- rendering
_MD_SPECIAL = str.maketrans({c: f"\\{c}" for c in "\\`*_[]|#"} | {"<": "&lt;", ">": "&gt;"})


def _md(text: str) -> str:
    """Plain text made safe inside a Markdown paragraph or table cell."""
    return " ".join(str(text).split()).replace("&", "&amp;").translate(_MD_SPECIAL)


def _render_markdown(blocks: Sequence[_Block]) -> str:
    lines: list[str] = []
    for b in blocks:
        if b.kind == "h1":
            lines += [f"# {_md(b.text)}", ""]
        elif b.kind == "h2":
            lines += [f"## {_md(b.text)}", ""]
        elif b.kind == "p":
            lines += [_md(b.text), ""]
        elif b.kind == "table":
            lines.append("| " + " | ".join(_md(h) for h in b.header) + " |")
            lines.append("|" + "---|" * len(b.header))
            lines += ["| " + " | ".join(_md(c) for c in row) + " |" for row in b.rows]
            lines.append("")
        elif b.kind == "figure":
            if b.image is not None:
                lines.append(f"![{_md(b.text)}]({b.image.link})")
                lines.append("")
            links = ", ".join(f"[{_md(f.suffix.lstrip('.').upper())}]({f.link})" for f in b.others)
            caption = f"*{_md(b.text)}*" + (f" Also as {links}." if links else "")
            lines += [caption, ""]
    return "\n".join(lines)


_CSS = """
body { font-family: sans-serif; max-width: 70em; margin: 2em auto; padding: 0 1em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; }
figcaption { font-style: italic; }
.verdict-holds { background: #d9f2d9; }
.verdict-does-not-hold { background: #f7d4d4; }
.verdict-partly { background: #fcefc7; }
.verdict-untested { background: #e6e6e6; }
"""


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _html_table(block: _Block) -> list[str]:
    verdict_column = block.header.index("Verdict") if "Verdict" in block.header else -1
    lines = ["<table>", "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in block.header) + "</tr>"]
    for row in block.rows:
        cells = []
        for i, cell in enumerate(row):
            css = f' class="verdict-{cell.replace(" ", "-")}"' if i == verdict_column else ""
            cells.append(f"<td{css}>{_e(cell)}</td>")
        lines.append("<tr>" + "".join(cells) + "</tr>")
    lines.append("</table>")
    return lines


def _html_figure(block: _Block) -> list[str]:
    lines = ["<figure>"]
    if block.image is not None and block.image.path.is_file():
        data = base64.b64encode(block.image.path.read_bytes()).decode("ascii")
        lines.append(f'<img src="data:image/png;base64,{data}" alt="{_e(block.text)}">')
    elif block.image is not None:
        lines.append(f"<p>(PNG file missing: {_e(block.image.path)})</p>")
    else:
        lines.append("<p>(no PNG image written)</p>")
    lines += [f"<figcaption>{_e(block.text)}</figcaption>", "</figure>"]
    return lines


def _render_html(blocks: Sequence[_Block]) -> str:
    title = next((b.text for b in blocks if b.kind == "h1"), "Report")
    lines = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        f"<title>{_e(title)}</title>",
        f"<style>{_CSS}</style>",
        "</head>",
        "<body>",
    ]
    for b in blocks:
        if b.kind in ("h1", "h2", "p"):
            lines.append(f"<{b.kind}>{_e(b.text)}</{b.kind}>")
        elif b.kind == "table":
            lines += _html_table(b)
        elif b.kind == "figure":
            lines += _html_figure(b)
    lines += ["</body>", "</html>", ""]
    return "\n".join(lines)
