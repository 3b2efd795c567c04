"""The verdict matrix of a robustness run: the seed's claims under every variant.

:func:`verdict_matrix` turns the claims of each variant's study (:func:`~.claims.evaluate_claims`
on its table) into one :class:`Cell` per (claim, variant): the verdict and the range of the
relative difference behind it. :meth:`VerdictMatrix.paragraph` states, computed from the cells,
which verdicts hold under every variant and which flip, under which choices.
:func:`write_robustness_report` writes the report (Markdown and a self-contained HTML page, like the
study's report): the matrix first, then the figure of the four-bar / single-axis C_W ratio over
speed for every variant (:func:`cw_ratio_figure`), then the paragraph, the variants and the set-up.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..exceptions import InvalidInput
from .claims import FOURBAR, REVOLUTE, VERDICTS, Claim

#: What each claim's cell reports as "the difference behind the verdict".
QUANTITIES = {
    "cost": "relative difference of C_W (four-bar - single-axis) / single-axis [%]",
    "stability": "relative difference of delta [%]",
    "stance_knee_energy": "relative difference of the stance-knee energy per step [%]",
    "stance_leg_share": "stance-leg share psi_knee + psi_hip of the single-axis (rev) and "
    "four-bar (4b) robots [%]",
    "delta_h": "relative difference of Delta_H [%]",
    "impulse": "relative difference of the impact impulse norm [%]",
    "template": "relative difference of the stance-knee template utilisation u [%] (and u of "
    "the four-bar robot)",
}


@dataclass(frozen=True)
class Cell:
    """One claim under one variant.

    Attributes:
        verdict: One of :data:`~.claims.VERDICTS`.
        low, high: Range of the relative difference (four-bar - single-axis) / single-axis behind
            the verdict over the common speeds [%]; None when it does not apply (untested, or the
            stance-leg share, which compares shares with 60 %).
        text: The verdict with its range, as the report shows it.
    """

    verdict: str
    low: float | None
    high: float | None
    text: str


@dataclass(frozen=True)
class VerdictMatrix:
    """The seed's claims (rows) under the variants (columns).

    Attributes:
        claims: Claim keys, in the order of :func:`~.claims.evaluate_claims`.
        statements: Claim key -> the seed's statement.
        variants: Variant names, in order; the first is the baseline the flips refer to.
        cells: ``(claim, variant)`` -> :class:`Cell`.
        descriptions: Variant name -> what it changes, in words (used by the paragraph).
    """

    claims: tuple[str, ...]
    statements: Mapping[str, str]
    variants: tuple[str, ...]
    cells: Mapping[tuple[str, str], Cell]
    descriptions: Mapping[str, str]

    @property
    def baseline(self) -> str:
        return self.variants[0]

    def row(self, claim: str) -> list[Cell]:
        """The cells of one claim, in the order of the variants."""
        return [self.cells[(claim, v)] for v in self.variants]

    def stable(self) -> dict[str, str]:
        """Claim -> its verdict, for the claims with one verdict under every variant."""
        out = {}
        for claim in self.claims:
            verdicts = {c.verdict for c in self.row(claim)}
            if len(verdicts) == 1:
                out[claim] = verdicts.pop()
        return out

    def flips(self) -> dict[str, list[tuple[str, str]]]:
        """Claim -> the (variant, verdict) pairs whose verdict differs from the baseline's."""
        out = {}
        for claim in self.claims:
            base = self.cells[(claim, self.baseline)].verdict
            other = [
                (v, self.cells[(claim, v)].verdict)
                for v in self.variants[1:]
                if self.cells[(claim, v)].verdict != base
            ]
            if other:
                out[claim] = other
        return out

    def paragraph(self) -> str:
        """Which verdicts hold under every variant, which flip, and under which choices."""
        n = len(self.variants)
        parts = []
        stable = self.stable()
        by_verdict: dict[str, list[str]] = {}
        for claim, verdict in stable.items():
            by_verdict.setdefault(verdict, []).append(claim)
        if n == 1:
            parts.append(f"Only one variant ({self.baseline}) was run: nothing can flip.")
        if stable:
            said = [
                f"{_claims_text(claims)} {_verdict_text(verdict, len(claims))}"
                for verdict, claims in sorted(by_verdict.items(), key=lambda i: _order(i[0]))
            ]
            where = "under every variant" if n > 1 else "under it"
            parts.append(f"The same verdict {where} ({n} run): {'; '.join(said)}.")
        flips = self.flips()
        for claim, changed in flips.items():
            base = self.cells[(claim, self.baseline)].verdict
            groups: dict[str, list[str]] = {}
            for variant, verdict in changed:
                groups.setdefault(verdict, []).append(self._describe(variant))
            said = "; ".join(
                f"{verdict} under {', '.join(names)}"
                for verdict, names in sorted(groups.items(), key=lambda i: _order(i[0]))
            )
            parts.append(
                f"{claim} flips: {base} under {self.baseline}, but {said} "
                f"({len(changed)} of {n - 1} other variants)."
            )
        if n > 1 and not flips:
            parts.append("No verdict flips under any variant.")
        never = [c for c in self.claims if all(x.verdict != "holds" for x in self.row(c))]
        if len(never) == len(self.claims):
            parts.append(f"No claim holds under any of the {n} variants.")
        elif never:
            parts.append(
                f"{_claims_text(never)} {'holds' if len(never) == 1 else 'hold'} under none of "
                f"the {n} variants."
            )
        return " ".join(parts)

    def _describe(self, variant: str) -> str:
        text = self.descriptions.get(variant)
        return f"{variant} ({text})" if text else variant

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``{"claims", "variants", "cells": {claim: {variant: cell}}, "paragraph"}``."""
        return {
            "claims": list(self.claims),
            "variants": list(self.variants),
            "cells": {
                claim: {
                    v: {
                        "verdict": self.cells[(claim, v)].verdict,
                        "low": self.cells[(claim, v)].low,
                        "high": self.cells[(claim, v)].high,
                        "text": self.cells[(claim, v)].text,
                    }
                    for v in self.variants
                }
                for claim in self.claims
            },
            "paragraph": self.paragraph(),
        }


def _order(verdict: str) -> int:
    return VERDICTS.index(verdict) if verdict in VERDICTS else len(VERDICTS)


def _claims_text(claims: Sequence[str]) -> str:
    return claims[0] if len(claims) == 1 else ", ".join(claims[:-1]) + " and " + claims[-1]


def _verdict_text(verdict: str, count: int) -> str:
    one = count == 1
    return {
        "holds": "holds" if one else "hold",
        "does not hold": "does not hold" if one else "do not hold",
        "partly": "holds partly" if one else "hold partly",
        "untested": "is untested" if one else "are untested",
    }.get(verdict, verdict)


def cell(claim: Claim) -> Cell:
    """The cell of one claim: its verdict and the range of the relative difference behind it."""
    values = claim.values or {}
    if claim.verdict == "untested":
        return Cell("untested", None, None, "untested")
    if claim.key == "stance_leg_share":
        rev, four = values.get(REVOLUTE) or [], values.get(FOURBAR) or []
        text = claim.verdict
        if rev and four:
            text += f" (rev {_span(rev, '.1f')} %, 4b {_span(four, '.1f')} %)"
        return Cell(claim.verdict, None, None, text)
    if claim.key == "template":
        u_f = (values.get(FOURBAR) or {}).get("u", math.nan)
        u_r = (values.get(REVOLUTE) or {}).get("u", math.nan)
        if math.isfinite(u_f) and math.isfinite(u_r) and u_r != 0:
            rel = 100.0 * (u_f - u_r) / abs(u_r)
            return Cell(claim.verdict, rel, rel, f"{claim.verdict} ({rel:+.1f} %, u {u_f:.2f})")
        return Cell(claim.verdict, None, None, claim.verdict)
    relative = [x for x in values.get("relative_difference_percent") or [] if math.isfinite(x)]
    if not relative:
        return Cell(claim.verdict, None, None, claim.verdict)
    low, high = min(relative), max(relative)
    return Cell(claim.verdict, low, high, f"{claim.verdict} ({_span(relative, '+.1f')} %)")


def _span(values: Sequence[float], fmt: str) -> str:
    lo, hi = f"{min(values):{fmt}}", f"{max(values):{fmt}}"
    return lo if lo == hi else f"{lo} to {hi}"


def verdict_matrix(
    claims: Mapping[str, Sequence[Claim]], descriptions: Mapping[str, str] | None = None
) -> VerdictMatrix:
    """The verdict matrix of the claims of several variants.

    Args:
        claims: Variant name -> its claims (as :func:`~.claims.evaluate_claims` returns them),
            the baseline first (the flips of the paragraph are relative to it).
        descriptions: Variant name -> what it changes, in words, for the paragraph.

    Returns:
        The matrix: the claims of the first variant as rows (a claim another variant lacks is
        untested there).

    Raises:
        InvalidInput: No variant.
    """
    if not claims:
        raise InvalidInput("claims", claims, "the claims of at least one variant")
    variants = tuple(claims)
    first = list(claims[variants[0]])
    keys = tuple(c.key for c in first)
    statements = {c.key: c.statement for c in first}
    cells = {}
    for variant, found in claims.items():
        by_key = {c.key: c for c in found}
        for key in keys:
            c = by_key.get(key)
            cells[(key, variant)] = cell(c) if c is not None else Cell("untested", None, None, "-")
    return VerdictMatrix(keys, statements, variants, cells, dict(descriptions or {}))


# ------------------------------------------------------------------------------------- figure
#: File name (without suffix) of the C_W ratio figure in the robustness folder's ``figures/``.
RATIO_FIGURE = "cw_ratio"

RATIO_CAPTION = (
    "C_W of the four-bar robot over C_W of the single-axis robot against walking speed, one "
    "panel per factor: the defaults (black) and each variant of that factor; below 1 the "
    "four-bar knee walks on less energy."
)


def cw_ratios(rows: Sequence[Mapping[str, Any]]) -> tuple[list[float], list[float]]:
    """(speeds [m/s], C_W four-bar / C_W single-axis) at the main-range speeds where both robots
    have a feasible gait (the rows the claims use)."""
    from .claims import _main_points

    table = _main_points(rows)
    four, rev = table.get(FOURBAR, {}), table.get(REVOLUTE, {})
    speeds, ratios = [], []
    for speed in sorted(set(four) & set(rev)):
        f, r = float(four[speed]["cost"]), float(rev[speed]["cost"])
        if math.isfinite(f) and math.isfinite(r) and r > 0:
            speeds.append(speed)
            ratios.append(f / r)
    return speeds, ratios


def cw_ratio_figure(
    tables: Mapping[str, Sequence[Mapping[str, Any]]],
    factors: Mapping[str, str],
    out_dir: str | os.PathLike,
    formats: Sequence[str] = ("png", "svg"),
) -> list[Path]:
    """Draw the four-bar / single-axis C_W ratio over speed for every variant.

    Args:
        tables: Variant name -> its study rows, the baseline first.
        factors: Variant name -> its factor (one panel per factor besides the baseline's).
        out_dir: Folder of the files (created if needed).
        formats: File formats.

    Returns:
        The files written (``cw_ratio.png``, ``cw_ratio.svg``).

    Raises:
        ImportError: matplotlib is not installed (``pip install "bipedknee[plots]"``).
    """
    from .figures import DPI, _matplotlib, _save

    mpl = _matplotlib()
    names = list(tables)
    baseline = names[0]
    panels: dict[str, list[str]] = {}
    for name in names[1:]:
        panels.setdefault(factors.get(name, name), []).append(name)
    if not panels:
        panels = {factors.get(baseline, baseline): []}
    columns = min(3, len(panels))
    lines = math.ceil(len(panels) / columns)
    fig = mpl.figure.Figure(figsize=(4.2 * columns, 3.2 * lines), dpi=DPI, layout="constrained")
    mpl.backends.backend_agg.FigureCanvasAgg(fig)
    axes = fig.subplots(lines, columns, squeeze=False, sharex=True, sharey=True)
    base = cw_ratios(tables[baseline])
    for ax, (factor, members) in zip(axes.flat, panels.items()):
        ax.axhline(1.0, color="0.6", linewidth=0.8)
        if base[0]:
            ax.plot(*base, color="k", marker="o", markersize=3, label=baseline)
        for i, name in enumerate(members):
            speeds, ratios = cw_ratios(tables[name])
            style = {"color": f"C{i}", "marker": "s^vD"[i % 4], "markersize": 3}
            if speeds:
                ax.plot(speeds, ratios, linestyle="--", label=name, **style)
            else:
                ax.plot([], [], linestyle="--", label=f"{name} (no common speed)", **style)
        ax.set_title(factor, fontsize=9)
        if ax.get_legend_handles_labels()[0]:  # nothing to name without a common speed
            ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    for ax in list(axes.flat)[: len(panels)]:
        ax.xaxis.set_tick_params(labelbottom=True)  # also above a hidden panel
    fig.supxlabel("walking speed [m/s]")
    fig.supylabel(r"$C_W$ four-bar / $C_W$ single-axis [-]")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / f"{RATIO_FIGURE}.{fmt}", fmt) for fmt in formats]


# ------------------------------------------------------------------------------------- report
def write_robustness_report(
    out_dir: str | os.PathLike,
    matrix: VerdictMatrix,
    variants: Sequence[Mapping[str, str]],
    setup: Mapping[str, Any],
    figure: Sequence[str | os.PathLike] = (),
    missing_figure: str | None = None,
    run: Mapping[str, Any] | None = None,
    checked: int | None = None,
    unbacked: Sequence[str] = (),
) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` of a robustness run atomically in ``out_dir``.

    The first table is the matrix (claims as rows, variants as columns), then the C_W ratio
    figure (embedded in the HTML), then the paragraph of :meth:`VerdictMatrix.paragraph`, the
    claims' statements and quantities, the variants (with the skipped ones and why), and the
    set-up with the software that produced it.

    Args:
        out_dir: The robustness folder.
        matrix: The verdict matrix.
        variants: One mapping per declared variant: ``name``, ``factor``, ``changes``,
            ``reason``, ``status`` and ``report`` (a link to its study report, relative to
            ``out_dir``, or empty).
        setup: Settings shared by every variant (flattened into a table).
        figure: Files of the C_W ratio figure (PNG embedded, others linked).
        missing_figure: Why there is no figure (shown in its place).
        run: Software and date (default: now, :func:`~.report.provenance`).
        checked: How many gaits back the matrix (each passed the oracle, see
            :func:`~bipedknee.study.backing.backed_rows`); None says nothing of it.
        unbacked: The variants' rows left out because their gaits fail the oracle, one line each.

    Returns:
        ``(report.md, report.html)``.
    """
    from .report import (
        _Block,
        _FigureFiles,
        _flatten,
        _software_rows,
        oracle_paragraph,
        provenance,
        write_pages,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = provenance() if run is None else run
    files = _FigureFiles(out)
    skipped = [v for v in variants if v["status"] != "run"]
    summary = (
        f"The seed's {len(matrix.claims)} claims re-evaluated under {len(matrix.variants)} "
        "variants of the choices the seed leaves open, one factor at a time around the "
        f"defaults ({matrix.baseline}); {len(skipped)} declared variant"
        f"{'s' if len(skipped) != 1 else ''} not run (listed under Variants). Each cell: the "
        "verdict over the main-range speeds where both robots have a feasible gait, and the "
        "range over those speeds of the difference behind it (see Claims)."
    )
    header = ("Claim", *matrix.variants)
    rows = tuple((claim, *(c.text for c in matrix.row(claim))) for claim in matrix.claims)
    blocks = [
        _Block("h1", "Robustness of the verdicts: the seed's claims under open choices"),
        _Block("p", summary),
        _Block("h2", "Verdict matrix"),
        _Block("table", header=header, rows=rows),
        _Block("h2", "C_W ratio over speed"),
    ]
    written = [files.file(p) for p in figure]
    png = next((f for f in written if f.suffix == ".png"), None)
    if written:
        others = tuple(f for f in written if f != png)
        blocks.append(_Block("figure", text=RATIO_CAPTION, image=png, others=others))
    else:
        blocks.append(_Block("p", missing_figure or "No figure was written."))
    blocks += [
        _Block("h2", "What holds and what flips"),
        _Block("p", matrix.paragraph()),
        *(
            [_Block("p", oracle_paragraph(checked or 0, unbacked))]
            if checked is not None or unbacked
            else []
        ),
        _Block("h2", "Claims"),
        _Block(
            "table",
            header=("Claim", "Statement of the seed", "Range in the cells"),
            rows=tuple(
                (k, matrix.statements.get(k, ""), QUANTITIES.get(k, "-")) for k in matrix.claims
            ),
        ),
        _Block("h2", "Variants"),
        _Block(
            "table",
            header=("Variant", "Factor", "Changes", "Reason", "Status", "Study report"),
            rows=tuple(
                (
                    v["name"],
                    v["factor"],
                    v["changes"],
                    v["reason"],
                    v["status"],
                    v.get("report") or "-",
                )
                for v in variants
            ),
        ),
        _Block("h2", "Set-up"),
        _Block("table", header=("Parameter", "Value"), rows=tuple(_flatten(dict(setup)))),
        _Block("p", "Software that produced these results:"),
        _Block("table", header=("Item", "Version"), rows=tuple(_software_rows(run, ()))),
    ]
    return write_pages(out, blocks, html=_coloured)


def _coloured(page: str) -> str:
    """The page with the matrix's cells (its first table) coloured by verdict, as the study's
    report colours its verdict column."""
    start = page.index("<table>")
    end = page.index("</table>", start)
    table = re.sub(
        r"<td>(holds|does not hold|partly|untested)\b",
        lambda m: f'<td class="verdict-{m.group(1).replace(" ", "-")}">{m.group(1)}',
        page[start:end],
    )
    return page[:start] + table + page[end:]
