"""The allowance curve: the best objective of each structure against the size of
its box.

The answer of the design searches depends on the box: the best four-bar sits at its box's lower
edge, the best single axis at its own. :func:`allowance_curve` runs both searches
(:func:`~.design.design_knee`) at each of a range of four-bar pivot box heights, the width in
proportion (the four-bar search's 8 x 12 cm by default), and gives each single axis the fair box
of that allowance: the centres of rotation at extension of the admissible four-bars of the same
pivot box, with the 1 cm margin (:func:`~bipedknee.model.knee_axis.fourbar_icr_range`, on a
sample of ``icr_designs`` Sobol points). Each search is its own resumable design folder
(``fourbar_H``, ``revolute_H`` for a height H in mm) with the same objective speeds and gait
options; they share one reference study (computed by the first, copied into the others, which
check it as theirs). Each best objective is a search's best design, whose gaits passed
:meth:`Gait.check <bipedknee.gait.result.Gait.check>`. ``allowance.json`` holds the curve, the
figure ``figures/allowance.png`` plots it, ``report.md`` states it.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._io import atomic_write_text
from ..exceptions import InvalidInput

#: The full range of pivot box heights [m]: 4 to 20 cm (the four-bar search's box is 12 cm high).
FULL_HEIGHTS = (0.04, 0.08, 0.12, 0.16, 0.20)

#: Default pivot box heights [m] of the curve: the full range (two searches per height on the
#: default budgets; ``benchmarks/bench_allowance.py`` times it, docs/performance.md has the
#: figures: 50 minutes at a load of 15-25, about 10 on 2 quiet cores by the three middle heights).
DEFAULT_HEIGHTS = FULL_HEIGHTS

#: Default width / height of the pivot box [-]: the four-bar search's 8 x 12 cm.
DEFAULT_ASPECT = 0.08 / 0.12

#: Default Sobol points of each height's four-bar sample for the single axis's box: 4096, about
#: 5 s each; the extremes grow with the sample (see ``knee_axis.ICR_SAMPLE_DESIGNS``), so a
#: larger sample widens the single axis's box a little.
DEFAULT_ICR_DESIGNS = 4096

#: Default search budgets of the curve (designs, refinements, designs per refinement): a quarter
#: of the four-bar search's exploration, the single axis's default search.
DEFAULT_FOURBAR_BUDGET = (128, 1, 20)
DEFAULT_REVOLUTE_BUDGET = (32, 1, 12)

#: Most heights of one curve.
MAX_HEIGHTS = 32


@dataclass(frozen=True)
class AllowanceCurve:
    """What :func:`allowance_curve` produced.

    Attributes:
        out: The folder.
        rows: One per structure and height: ``knee``, ``height`` and ``width`` of the pivot box
            [m], the single axis's box ``x_range``, ``z_range`` [m] (None for the four-bar),
            ``folder``, ``best`` (design id or None), ``objective`` (NaN without a scored
            design), ``scored`` (designs with an objective).
        report: Paths of report.md and report.html (empty if not written).
        computed: Designs whose gaits this run computed, over all the searches.
        finished: False when ``max_designs`` stopped the run (the rows then are those reached,
            the curve is not written; a rerun resumes).
        timings: Seconds of this run by search folder (its :attr:`DesignResult.timings
            <.design.DesignResult.timings>`: reference, search, report).
    """

    out: Path
    rows: list[dict[str, Any]]
    report: tuple[Path, ...]
    computed: int = 0
    finished: bool = True
    timings: Mapping[str, Mapping[str, float]] = field(default_factory=dict)


def allowance_curve(
    out: str | os.PathLike = "allowance",
    heights: Sequence[float] = DEFAULT_HEIGHTS,
    aspect: float = DEFAULT_ASPECT,
    fourbar_budget: Sequence[int] = DEFAULT_FOURBAR_BUDGET,
    revolute_budget: Sequence[int] = DEFAULT_REVOLUTE_BUDGET,
    icr_designs: int = DEFAULT_ICR_DESIGNS,
    workers: int | None = None,
    scheduler: Any | None = None,
    progress: bool = True,
    figures: bool = True,
    max_designs: int | None = None,
    **search: Any,
) -> AllowanceCurve:
    """Run the four-bar and single-axis searches at each box height and collect their best
    objectives (or resume), see :mod:`bipedknee.study.allowance`.

    Args:
        out: The folder (created; a rerun resumes every search).
        heights: Pivot box heights [m], increasing, each in (0, 0.5].
        aspect: Pivot box width / height [-], in (0, 4].
        fourbar_budget: (designs, refine, refine_evaluations) of each four-bar search.
        revolute_budget: The same for each single-axis search.
        icr_designs: Sobol points of the four-bar sample that makes each single-axis box.
        workers: Local worker processes.
        scheduler: A Dask scheduler address, ``distributed.Client`` or ``Executor``.
        progress: Show the progress on stderr.
        figures: Write the figure and the report.
        max_designs: Stop after computing this many designs over all the searches (for tests
            of interruption): no curve then.
        search: Other arguments of :func:`~.design.design_knee` shared by every search
            (``speeds``, ``seed``, ``reference_study``, gait options); not ``out``, ``knee``,
            ``space``, ``designs``, ``refine``, ``refine_evaluations``, ``study``.

    Returns:
        The curve.

    Raises:
        InvalidInput: A bad argument, before anything is written.
    """
    from ..model.knee_admissibility import AdmissibilityCriteria
    from ..model.knee_axis import fourbar_icr_range
    from .axis_design import AxisDesignSpace
    from .design import DesignSpace, design_knee

    try:
        heights = tuple(float(h) for h in heights)
    except (TypeError, ValueError):
        raise InvalidInput("heights", heights, "box heights [m]") from None
    if (
        not 0 < len(heights) <= MAX_HEIGHTS
        or list(heights) != sorted(set(heights))
        or not all(math.isfinite(h) and 0 < h <= 0.5 for h in heights)
    ):
        raise InvalidInput(
            "heights", heights, f"1 to {MAX_HEIGHTS} increasing heights in (0, 0.5] [m]"
        )
    if isinstance(aspect, bool) or not isinstance(aspect, (int, float)) or not 0 < aspect <= 4:
        raise InvalidInput("aspect", aspect, "a width / height in (0, 4]")
    budgets = {}
    for name, budget in (("fourbar_budget", fourbar_budget), ("revolute_budget", revolute_budget)):
        if not (isinstance(budget, Sequence) and len(budget) == 3):
            raise InvalidInput(name, budget, "(designs, refine, refine_evaluations)")
        budgets[name] = dict(zip(("designs", "refine", "refine_evaluations"), budget, strict=True))
    reserved = {"out", "knee", "space", "designs", "refine", "refine_evaluations", "study"}
    if reserved & set(search):
        raise InvalidInput(", ".join(sorted(reserved & set(search))), search, "not set here")
    if not isinstance(out, (str, os.PathLike)):
        raise InvalidInput("out", out, "the path of the folder (str or os.PathLike)")
    if max_designs is not None and (
        isinstance(max_designs, bool) or not isinstance(max_designs, int) or max_designs < 0
    ):
        raise InvalidInput("max_designs", max_designs, "an integer >= 0 or None")
    out = Path(out)
    computed, budget = 0, max_designs
    timings: dict[str, dict[str, float]] = {}
    shared = dict(workers=workers, scheduler=scheduler, progress=progress, study=False, **search)
    rows: list[dict[str, Any]] = []
    reference: Path | None = None
    for height in heights:
        criteria = AdmissibilityCriteria(box_width=aspect * height, box_height=height)
        try:
            box = fourbar_icr_range(criteria, designs=icr_designs).box
        except InvalidInput:  # no admissible four-bar in the sample: neither structure's box
            box = None
        for knee in ("fourbar", "revolute"):
            folder = out / f"{knee}_{round(1000 * height)}"
            row: dict[str, Any] = {
                "knee": knee,
                "height": height,
                "width": aspect * height,
                "x_range": None if knee == "fourbar" or box is None else list(box.x_range),
                "z_range": None if knee == "fourbar" or box is None else list(box.z_range),
                "folder": folder.name,
                "best": None,
                "objective": math.nan,
                "scored": 0,
            }
            rows.append(row)
            if knee == "revolute" and box is None:
                continue
            if budget is not None and budget <= 0:
                return AllowanceCurve(out, rows, (), computed, False, timings)
            space = DesignSpace(criteria) if knee == "fourbar" else AxisDesignSpace(box)
            if reference is not None and not (folder / "reference").exists():
                folder.mkdir(parents=True, exist_ok=True)
                shutil.copytree(reference, folder / "reference",
                                ignore=shutil.ignore_patterns("*.lock"))  # fmt: skip
            result = design_knee(
                out=folder,
                knee=knee,
                space=space,
                figures=figures,
                **budgets[f"{knee}_budget"],
                **shared,
                max_designs=budget,
            )
            computed += result.computed
            timings[folder.name] = dict(result.timings)
            if budget is not None:
                budget -= result.computed
            reference = reference or folder / "reference"
            row["scored"] = result.counts.get("ok", 0)
            if result.best is not None:
                row["best"], row["objective"] = result.best["id"], result.best["objective"]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "allowance.json",
        json.dumps([{k: (None if v != v else v) for k, v in r.items()} for r in rows], indent=1),
    )
    report: tuple[Path, ...] = ()
    if figures:
        report = _write_report(out, rows, aspect)
    return AllowanceCurve(out, rows, report, computed, True, timings)


def _write_report(out: Path, rows: Sequence[Mapping[str, Any]], aspect: float):
    from .figures import drawn_figures
    from .report import _Block, _figure_blocks, _FigureFiles, _figures_or_note, write_pages

    figures, missing = drawn_figures(lambda: _figure(out, rows))

    def pct(v):
        return "-" if not math.isfinite(v) else f"{100 * (v - 1):+.2f} %"

    b: list[Any] = [_Block("h1", "The allowance curve: best objective against the box")]
    b.append(_Block("p", (
        "The best objective (mean C_W over the objective speeds relative to the default "
        "single-axis knee) of the four-bar search in a pivot box of each height (width "
        f"{aspect:.3g} of it) and of the single-axis search in the box of the centres of "
        "rotation at extension of that pivot box's admissible four-bars; each a search's best "
        "design, whose gaits pass Gait.check."
    )))  # fmt: skip
    by = {(r["knee"], r["height"]): r for r in rows}
    heights = sorted({r["height"] for r in rows})
    b.append(_Block("table", header=("pivot box [cm]", "best four-bar", "best single axis",
                                     "single-axis box z [mm]"),
                    rows=tuple((f"{100 * by['fourbar', h]['width']:.3g} x {100 * h:.3g}",
                                pct(by["fourbar", h]["objective"]),
                                pct(by["revolute", h]["objective"]),
                                "-" if by["revolute", h]["z_range"] is None else
                                "{:.1f} to {:.1f}".format(*(1000 * z for z in
                                                            by["revolute", h]["z_range"])))
                               for h in heights)))  # fmt: skip
    b.append(_Block("figures"))
    b += _figure_blocks(figures, _FigureFiles(out), {"allowance": ALLOWANCE_CAPTION})
    return write_pages(out, _figures_or_note(b, figures, missing))


#: The caption of the allowance curve's figure in its report.
ALLOWANCE_CAPTION = "Best objective of each structure against the pivot box height."


def _figure(out: Path, rows):
    from .figures import FigureFolder

    figures = FigureFolder(out / "figures")
    fig = figures.figure()
    ax = fig.add_subplot()
    for knee, style, label in (("fourbar", "m-^", "best four-bar"),
                               ("revolute", "k-o", "best single axis")):  # fmt: skip
        points = [(100 * r["height"], 100 * (r["objective"] - 1)) for r in rows
                  if r["knee"] == knee and math.isfinite(r["objective"])]  # fmt: skip
        if points:
            ax.plot(*zip(*points, strict=True), style, label=label)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("pivot box height (allowance) [cm]")
    ax.set_ylabel("best objective vs default single axis [%]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    figures.save(fig, "allowance")
    return figures.written


__all__ = ["AllowanceCurve", "DEFAULT_HEIGHTS", "FULL_HEIGHTS", "allowance_curve"]
