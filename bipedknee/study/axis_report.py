"""Figures and report of a single-axis knee design search (see
:mod:`.axis_design`).

The report (``report.md``, ``report.html``) states the best axis position and its objective, its
C_W against the default single-axis knee at every speed of the main range (from the full study
of the best design), its gaits through the oracle, the families of the refinement, what the
exploration rejected and every parameter of the search. Every number comes from gaits that pass
:meth:`Gait.check <bipedknee.gait.result.Gait.check>` (as the four-bar's report,
:mod:`.design_report`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .design_report import (
    _good,
    _pct,
    backed_inputs,
    backing_blocks,
    best_designs_blocks,
    cw_over_speed,
    families_block,
    oracle_blocks,
    setup_blocks,
    status_text,
)

#: Figures of a single-axis design folder, name -> caption.
AXIS_FIGURES = {
    "objective_over_box": (
        "Objective (mean C_W relative to the default single-axis knee, %) of every scored axis "
        "position in the box (dotted), relative to the knee point K_s of the straight leg; the "
        "best position starred, the default axis (K_s) a cross."
    ),
    "cw_over_speed": (
        "C_W over the study's speed range: the best axis position, the default single axis and "
        "the reconstructed four-bar (top), and relative to the default single axis (bottom)."
    ),
}


def make_axis_figures(out: Path, rows, best, space, reference_rows, best_rows):
    """Write the figures of :data:`AXIS_FIGURES` (PNG and SVG) into ``out/figures``.

    Raises:
        ImportError: matplotlib is not installed.
    """
    from .figures import FigureFolder

    figures = FigureFolder(out / "figures")
    mpl, figure, save = figures.mpl, figures.figure, figures.save
    fig = figure((6.4, 6.0))
    ax = fig.add_subplot()
    axis_box(mpl, ax, space.box.x_range, space.box.z_range)
    scored = [r for r in rows if r["status"] == "ok"]
    x = np.array([1000 * r["knee_axis_x"] for r in scored])
    z = np.array([1000 * r["knee_axis_z"] for r in scored])
    c = np.array([100 * (r["objective"] - 1) for r in scored])
    points = ax.scatter(x, z, c=c, cmap="viridis", s=30, edgecolors="k", linewidths=0.3)
    fig.colorbar(points, ax=ax, label="C_W vs default single axis [%]")
    others = [r for r in rows if r["status"] != "ok"]
    if others:
        ax.scatter([1000 * r["knee_axis_x"] for r in others],
                   [1000 * r["knee_axis_z"] for r in others], marker="x", c="tab:red", s=20,
                   label="not scored")  # fmt: skip
    ax.scatter(1000 * best["knee_axis_x"], 1000 * best["knee_axis_z"], marker="*", s=200,
               c="gold", edgecolors="k", zorder=5,
               label=f"best {best['id']} ({_pct(best['objective'])})")  # fmt: skip
    ks_frame(ax, "axis ")
    save(fig, "objective_over_box")

    cw_over_speed(figures, reference_rows, "default single axis", f"best axis {best['id']}",
                  _good(best_rows, "revolute"))  # fmt: skip
    return figures.written


def axis_box(mpl, ax, x_range, z_range, **label: str) -> None:
    """Draw the box of a single axis's positions [m] (dotted, in mm) on ``ax``."""
    (x0, x1), (z0, z1) = x_range, z_range
    ax.add_patch(mpl.patches.Rectangle((1000 * x0, 1000 * z0), 1000 * (x1 - x0),
                                       1000 * (z1 - z0), fill=False, ls=":", color="0.5",
                                       **label))  # fmt: skip


def ks_frame(ax, what: str) -> None:
    """Finish an axes drawn relative to the knee point K_s [mm]: K_s (the default axis) marked,
    equal scales, ``what`` x forward and z up of K_s labelled, the legend and the grid."""
    ax.plot(0, 0, "k+", ms=12, label="default axis, K_s")
    ax.set_aspect("equal")
    ax.set_xlabel(f"{what}x (forward of K_s) [mm]")
    ax.set_ylabel(f"{what}z (above K_s) [mm]")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)


def write_axis_report(
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    best: Mapping[str, Any],
    config: Mapping[str, Any],
    space,
    refs: Mapping[str, Mapping[str, Any]],
    families: Sequence[Mapping[str, Any]],
    reference_rows: Sequence[Mapping[str, Any]],
    best_rows: Sequence[Mapping[str, Any]],
    best_study: str | None = None,
    unbacked: Mapping[str, str] | None = None,
) -> tuple[Path, Path]:
    """Write the figures (when matplotlib is installed) and ``report.md``/``report.html`` of a
    single-axis search; the numbers are backed as in
    :func:`~.design_report.write_design_report`."""
    from .figures import drawn_figures
    from .report import _Block, _figure_blocks, _FigureFiles, _figures_or_note, _fmt, write_pages

    every, rows, reference_rows, best_rows, notes = backed_inputs(
        out, rows, unbacked, reference_rows, best_rows, best_study
    )
    figures, missing = drawn_figures(
        lambda: make_axis_figures(out, rows, best, space, reference_rows, best_rows)
    )
    explored = [r for r in every if r["phase"] == "explore"]
    speeds = config["speeds"]
    relative = best["objective"] - 1
    b: list[Any] = [_Block("h1", "Knee design search: the best single-axis knee")]
    b.append(_Block("p", (
        f"Over {len(every)} axis positions ({len(explored)} Sobol points, "
        f"{len(every) - len(explored)} refinement designs) in the box x in "
        f"[{1000 * space.box.x_range[0]:.1f}, {1000 * space.box.x_range[1]:.1f}] mm, z in "
        f"[{1000 * space.box.z_range[0]:.1f}, {1000 * space.box.z_range[1]:.1f}] mm of the knee "
        f"point K_s (mass law {space.mass_law.rule!r}), the best single-axis knee ({best['id']}) "
        f"has its axis {1000 * best['knee_axis_x']:+.1f} mm forward of and "
        f"{1000 * best['knee_axis_z']:+.1f} mm above K_s and needs "
        f"{abs(100 * relative):.2f} % {'less' if relative < 0 else 'more'} actuator energy per "
        f"metre than the default single-axis knee, averaged over "
        f"{', '.join(f'{v:g}' for v in speeds)} m/s ("
        + ", ".join(f"{v:g} m/s: {_pct(best[f'ratio_{v:g}'])}" for v in speeds)
        + ")."
    )))  # fmt: skip
    if best_rows:
        revolute = {round(float(r["speed"]), 6): r for r in _good(reference_rows, "revolute")}
        main = []
        for r in _good(best_rows, "revolute"):
            s = round(float(r["speed"]), 6)
            if s in revolute:
                rev = revolute[s]["cost"]
                main.append((f"{s:g}", f"{rev:.2f}", f"{r['cost']:.2f}", _pct(r["cost"] / rev),
                             _fmt(revolute[s]["delta"], ".4f"), _fmt(r["delta"], ".4f")))  # fmt: skip
        b.append(_Block("h2", "The answer at each speed of the main range"))
        b.append(_Block("table", header=("speed [m/s]", "C_W default axis [J/m]",
                                         "C_W best axis [J/m]", "best vs default",
                                         "delta default", "delta best"),
                        rows=tuple(main)))  # fmt: skip
        b += oracle_blocks(out / best_study, best_rows, "revolute", speeds)
    else:
        b.append(_Block("p", "The full study of the best design was not run (study=False)."))
    b += backing_blocks(rows, best, families, speeds, reference_rows, best_rows, notes,
                        "The objective figure is")  # fmt: skip
    b.append(_Block("h2", "Families"))
    b.append(families_block(families, rows, ("axis x, z [mm]",), lambda r: (_axis(r),)))
    b.append(_Block("p", (
        status_text(every)
        + ". An inadmissible axis never reaches a gait; an infeasible one has no feasible gait "
        "at some objective speed and is not scored."
    )))  # fmt: skip
    b.append(_Block("figures"))
    b += _figure_blocks(figures, _FigureFiles(out), AXIS_FIGURES)
    b += best_designs_blocks(rows, speeds, "axis x, z [mm]", _axis)
    b += setup_blocks(config)
    return write_pages(out, _figures_or_note(b, figures, missing))


def _axis(row: Mapping[str, Any]) -> str:
    """A row's axis position relative to the knee point [mm], ``x, z``."""
    return f"{1000 * row['knee_axis_x']:.1f}, {1000 * row['knee_axis_z']:.1f}"
