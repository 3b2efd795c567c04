"""Figures and report of a knee design search (see :mod:`.design`).

The report (``report.md`` with figure links, ``report.html`` with the figures embedded) states the
answer in numbers: the best admissible four-bar's C_W against the single-axis knee at every
speed of the main range (from the full study of the best design), the seed's section V claims
evaluated on that study (:func:`~bipedknee.study.claims.evaluate_claims`, the single-axis rows
from the reference study), the families the refinement found, what the exploration rejected
and why, and every parameter of the search.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._io import inside

#: Figures of a design folder, name -> caption.
DESIGN_FIGURES = {
    "objective_vs_descriptors": (
        "Objective (mean C_W relative to the single-axis knee, %) of every scored design "
        "against its kinematic descriptors; rho is Spearman's rank correlation over the designs."
    ),
    "leg_shortening": (
        "Leg shortening (foot to hip) against knee flexion: best and worst admissible designs, "
        "the reconstruction and the single-axis leg."
    ),
    "best_linkage": (
        "The best design's linkage at extension (solid) and at 0.5, 1.0, 1.5 rad of flexion "
        "(faded), in the shin frame, with the path of its instantaneous centre of rotation over "
        "the knee range (the reconstruction's dashed) and the admissible box."
    ),
    "cw_over_speed": (
        "C_W over the study's speed range: the best design, the reconstruction and the "
        "single-axis robot (top), and relative to the single-axis robot (bottom)."
    ),
}

#: Descriptors plotted against the objective: column, label, scale.
DESCRIPTORS = (
    ("shortening_deficit_0.6", "shortening deficit at 0.6 rad [mm]", 1000.0),
    ("flexion_for_target", "flexion for 3 cm of shortening [rad]", 1.0),
    ("icr_z", "ICR height at extension [mm]", 1000.0),
    ("icr_x", "ICR forward at extension [mm]", 1000.0),
    ("icr_path_length", "ICR path length [mm]", 1000.0),
    ("hip_inertia_change", "leg inertia about the hip vs single axis [%]", 100.0),
)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _good(rows, robot: str):
    return sorted(
        (
            r
            for r in rows
            if r["robot"] == robot and r["status"] == "ok" and r["feasible"] and not r["probe"]
        ),
        key=lambda r: float(r["speed"]),
    )


def make_design_figures(out: Path, rows, best, space, refs, reference_rows, best_rows):
    """Write the figures of :data:`DESIGN_FIGURES` (PNG and SVG) into ``out/figures``.

    Raises:
        ImportError: matplotlib is not installed.
    """
    from ..model.knee_descriptors import knee_descriptors, leg_shortening, single_axis_shortening
    from ..model.knee_geometry import KneeGeometry
    from .figures import FigureFolder

    figures = FigureFolder(out / "figures")
    mpl, figure, save = figures.mpl, figures.figure, figures.save
    reconstruction = KneeGeometry.reconstruction()
    recon_row = knee_descriptors(reconstruction, space.mass_law).as_row()
    recon_objective = float(np.mean([v["fourbar"] / v["revolute"] for v in refs.values()]))
    scored = [r for r in rows if r["status"] == "ok"]

    from scipy.stats import spearmanr

    fig = figure((11, 6.5))
    axes = fig.subplots(2, 3)
    y = np.array([100 * (r["objective"] - 1) for r in scored])
    phases = sorted({r["phase"] for r in scored})
    for ax, (column, label, scale) in zip(axes.flat, DESCRIPTORS, strict=True):
        x = np.array([scale * r[column] if _finite(r[column]) else np.nan for r in scored])
        for phase in phases:
            mask = np.array([r["phase"] == phase for r in scored])
            ax.scatter(
                x[mask],
                y[mask],
                s=10 if phase == "explore" else 14,
                c="0.6" if phase == "explore" else None,
                label="exploration" if phase == "explore" else f"refinement {phase[6:]}",
                alpha=0.8,
            )
        ax.scatter(scale * best[column], 100 * (best["objective"] - 1), marker="*", s=150,
                   c="gold", edgecolors="k", zorder=5, label="best")  # fmt: skip
        ax.scatter(scale * recon_row[column], 100 * (recon_objective - 1), marker="X", s=80,
                   c="tab:red", edgecolors="k", zorder=5, label="reconstruction")  # fmt: skip
        ok = np.isfinite(x) & np.isfinite(y)
        rho = spearmanr(x[ok], y[ok]).statistic if ok.sum() > 2 else math.nan
        ax.set_xlabel(label)
        ax.set_ylabel("C_W vs single axis [%]")
        ax.set_title(f"rho = {rho:+.2f}", fontsize=9)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    save(fig, "objective_vs_descriptors")

    flex = np.linspace(0.0, 1.5, 301)
    fig = figure()
    ax = fig.add_subplot()
    worst = max(scored, key=lambda r: r["objective"])
    geometry = _geometry(best, space)
    for row, label, style in ((best, "best", "-"), (worst, "worst admissible", ":")):
        g = _geometry(row, space)
        ax.plot(flex, 1000 * leg_shortening(g, flex), style,
                label=f"{label} {row['id']} ({100 * (row['objective'] - 1):+.1f} %)")  # fmt: skip
    ax.plot(flex, 1000 * leg_shortening(reconstruction, flex), "--", color="tab:red",
            label=f"reconstruction ({100 * (recon_objective - 1):+.1f} %)")  # fmt: skip
    ax.plot(flex, 1000 * single_axis_shortening(flex), "k-", lw=1, label="single axis")
    ax.axhline(30.0, color="0.5", lw=0.6)
    ax.set_xlabel("knee flexion -theta1 [rad]")
    ax.set_ylabel("leg shortening [mm]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "leg_shortening")

    fig = figure((6.4, 6.4))
    ax = fig.add_subplot()
    half = space.half_box * 1000
    ax.add_patch(mpl.patches.Rectangle((-half[0], -half[1]), 2 * half[0], 2 * half[1],
                                       fill=False, ls=":", color="0.5"))  # fmt: skip
    p = {n: 1000 * geometry.pivot(n) for n in geometry.pivots}
    ax.plot(*np.array([p["shin_pivot_d"], p["shin_pivot_b"]]).T, "k-", lw=3, label="shin segment")
    for phi, alpha in ((0.0, 1.0), (0.5, 0.35), (1.0, 0.25), (1.5, 0.15)):
        pose = geometry.pose(phi)
        q3, q4 = 1000 * pose.thigh_pivot_b[0], 1000 * pose.thigh_pivot_d[0]
        kw = {"alpha": alpha}
        ax.plot(*np.array([p["shin_pivot_b"], q3]).T, "-", color="tab:blue", lw=2, **kw,
                label="bar b" if phi == 0 else None)  # fmt: skip
        ax.plot(*np.array([p["shin_pivot_d"], q4]).T, "-", color="tab:orange", lw=2, **kw,
                label="bar d (motor)" if phi == 0 else None)  # fmt: skip
        ax.plot(*np.array([q3, q4]).T, "-", color="tab:green", lw=3, **kw,
                label="thigh segment" if phi == 0 else None)  # fmt: skip
    grid = np.linspace(0.0, 1.5, 301)
    shown = [np.array([-half, half])]  # what the axes must hold [mm]
    for g, style, label in ((geometry, "m-", "ICR path, best"),
                            (reconstruction, "r--", "ICR path, reconstruction")):  # fmt: skip
        pose = g.pose(grid)
        icr = 1000 * pose.icr[pose.closes]
        icr = icr[np.all(np.abs(icr) <= 4 * half, axis=1)]  # near-parallel bars: far away
        ax.plot(icr[:, 0], icr[:, 1], style, lw=1.2, label=label)
        if len(icr):
            ax.plot(*icr[0], style[0] + "o", ms=5)
            shown.append(icr)
        shown.append(1000 * np.concatenate([pose.thigh_pivot_b, pose.thigh_pivot_d])[::50])
    ax.plot(0, 0, "k+", ms=10, label="knee point K_s")
    ax.set_aspect("equal")
    points = np.concatenate(shown)
    low, high = points.min(axis=0) - 5, points.max(axis=0) + 5
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_xlabel("x (forward) [mm]")
    ax.set_ylabel("z (along the shin) [mm]")
    ax.set_title(f"best design {best['id']}", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    save(fig, "best_linkage")

    cw_over_speed(figures, reference_rows, "single axis", f"best design {best['id']}",
                  _good(best_rows, "fourbar"))  # fmt: skip
    return figures.written


def cw_over_speed(figures, reference_rows, single: str, label: str, best_rows) -> None:
    """Draw and save a design search's ``cw_over_speed``: the reference study's single axis
    (named ``single``) and reconstruction, and the best design's study (its good rows,
    ``best_rows``, named ``label``), on a :class:`~.figures.FigureFolder`."""
    fig = figures.figure((6.4, 6.4))
    plot_cw_over_speed(
        fig,
        reference_rows,
        (
            (single, _good(reference_rows, "revolute"), "k-o"),
            ("reconstruction", _good(reference_rows, "fourbar"), "r--s"),
            (label, best_rows, "m-^"),
        ),
        f"C_W vs {single} [%]",
    )
    figures.save(fig, "cw_over_speed")


def plot_cw_over_speed(fig, reference_rows, series, label: str) -> None:
    """C_W over speed (top) and relative to the reference study's single axis (bottom) of each
    (label, rows, style) of ``series``, on a figure (the design reports' ``cw_over_speed``)."""
    top, bottom = fig.subplots(2, 1, sharex=True)
    revolute = {round(float(r["speed"]), 6): r["cost"] for r in _good(reference_rows, "revolute")}
    for name, good, style in series:
        if not good:
            continue
        v = [float(r["speed"]) for r in good]
        top.plot(v, [r["cost"] for r in good], style, ms=4, label=name)
        common = [(s, r["cost"] / revolute[round(s, 6)]) for s, r in zip(v, good, strict=True)
                  if round(s, 6) in revolute]  # fmt: skip
        if common:
            s, ratio = np.array(common).T
            bottom.plot(s, 100 * (ratio - 1), style, ms=4, label=name)
    top.set_ylabel("C_W [J/m]")
    top.legend(fontsize=8)
    bottom.axhline(0.0, color="k", lw=0.6)
    bottom.set_xlabel("speed [m/s]")
    bottom.set_ylabel(label)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)


def rank_correlations(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, float]]:
    """Spearman's rank correlation of each descriptor of :data:`DESCRIPTORS` with the objective
    over the scored (``ok``) rows, as (label, rho); NaN with fewer than three designs."""
    from scipy.stats import spearmanr

    scored = [r for r in rows if r["status"] == "ok"]
    y = np.array([r["objective"] for r in scored], dtype=float)
    out = []
    for column, label, _ in DESCRIPTORS:
        x = np.array([r[column] if _finite(r[column]) else np.nan for r in scored], dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        out.append((label, float(spearmanr(x[ok], y[ok]).statistic) if ok.sum() > 2 else math.nan))
    return out


def _geometry(row: Mapping[str, Any], space):
    from ..model.knee_geometry import PIVOT_NAMES, KneeGeometry

    points = [(row[f"{n}_x"], row[f"{n}_z"]) for n in PIVOT_NAMES]
    return KneeGeometry(*points, l_e=space.l_e, assembly=int(row["knee_assembly"]))


def _pct(value: float) -> str:
    return f"{100 * (value - 1):+.2f} %" if _finite(value) else "-"


def write_design_report(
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
    """Write the figures (when matplotlib is installed) and ``report.md``/``report.html``.

    Every number the report states comes from gaits that pass the oracle: ``best`` and the
    designs of ``unbacked`` were checked by the run (design id -> why its gaits fail: left out of
    every table and figure, and named), the rows of the reference and best-design studies are
    checked here (:func:`~.backing.backed_rows`: a row whose gait fails is not reported).
    """
    from .backing import checked_gait
    from .claims import evaluate_claims
    from .figures import drawn_figures
    from .report import _Block, _figure_blocks, _FigureFiles, _figures_or_note, write_pages

    every, rows, reference_rows, best_rows, notes = backed_inputs(
        out, rows, unbacked, reference_rows, best_rows, best_study
    )
    figures, missing = drawn_figures(
        lambda: make_design_figures(out, rows, best, space, refs, reference_rows, best_rows)
    )
    checks: dict[str, int] = {}
    for r in every:
        if r["status"] == "inadmissible":
            for c in r["checks"].split():
                checks[c] = checks.get(c, 0) + 1
    explored = [r for r in every if r["phase"] == "explore"]
    speeds = config["speeds"]
    b: list[Any] = [_Block("h1", "Knee design search: the best admissible four-bar knee")]
    relative = best["objective"] - 1
    answer = (
        f"Over {len(every)} designs ({len(explored)} Sobol points, "
        f"{len(every) - len(explored)} refinement designs), the best admissible four-bar knee "
        f"({best['id']}) needs {abs(100 * relative):.2f} % {'less' if relative < 0 else 'more'} "
        f"actuator energy per metre than the single-axis knee, averaged over "
        f"{', '.join(f'{v:g}' for v in speeds)} m/s ("
        + ", ".join(f"{v:g} m/s: {_pct(best[f'ratio_{v:g}'])}" for v in speeds)
        + "). The reconstruction scores "
        + _pct(float(np.mean([r["fourbar"] / r["revolute"] for r in refs.values()])))
        + " on the same objective."
    )
    b.append(_Block("p", answer))
    revolute = {round(float(r["speed"]), 6): r for r in _good(reference_rows, "revolute")}
    recon = {round(float(r["speed"]), 6): r for r in _good(reference_rows, "fourbar")}
    if best_rows:
        main = []
        for r in _good(best_rows, "fourbar"):
            s = round(float(r["speed"]), 6)
            if s in revolute:
                rev = revolute[s]["cost"]
                rc = recon.get(s, {}).get("cost", math.nan)
                main.append((f"{s:g}", f"{rev:.2f}", f"{r['cost']:.2f}", _pct(r["cost"] / rev),
                             f"{rc:.2f}", _pct(rc / rev)))  # fmt: skip
        ratios = [float(m[3].split()[0]) for m in main]
        if ratios:
            b.append(_Block("p", (
                f"On the full study of the best design ({best_study}), its C_W relative to the "
                f"single-axis knee ranges from {min(ratios):+.2f} % to {max(ratios):+.2f} % over "
                f"the {len(main)} speeds of the main range."
            )))  # fmt: skip
        b.append(_Block("h2", "The answer at each speed of the main range"))
        b.append(_Block("table", header=("speed [m/s]", "C_W single axis [J/m]",
                                         "C_W best [J/m]", "best vs single axis",
                                         "C_W reconstruction [J/m]",
                                         "reconstruction vs single axis"),
                        rows=tuple(main)))  # fmt: skip
        gaits = {}
        for robot, folder, table in (
            ("revolute", out / "reference", reference_rows),
            ("fourbar", out / best_study, best_rows),
        ):
            good = _good(table, robot)
            if good:
                near = min(good, key=lambda r: abs(float(r["speed"]) - 1.0))
                gaits[robot] = checked_gait(inside(folder, near["gait_file"], "gait_file"))[0]
        b += oracle_blocks(out / best_study, best_rows, "fourbar", speeds)
        claims = evaluate_claims(
            [*[r for r in reference_rows if r["robot"] == "revolute"], *best_rows], gaits=gaits
        )
        b.append(_Block("h2", "The seed's section V claims, with the best design"))
        b.append(_Block("table", header=("Claim", "Verdict", "Evidence"),
                        rows=tuple((c.statement, c.verdict, c.evidence) for c in claims)))  # fmt: skip
    else:
        b.append(_Block("p", "The full study of the best design was not run (study=False)."))
    b += backing_blocks(rows, best, families, speeds, reference_rows, best_rows, notes,
                        "The rank correlations and the objective figure are")  # fmt: skip
    b.append(_Block("h2", "Which kinematic property predicts the energy"))
    b.append(_Block("p", (
        "Spearman's rank correlation between each descriptor and the objective over the "
        f"{sum(r['status'] == 'ok' for r in rows)} scored designs (exploration and refinement; "
        "+1: the larger the "
        "descriptor, the more energy)."
    )))  # fmt: skip
    b.append(_Block("table", header=("descriptor", "rank correlation with the objective"),
                    rows=tuple((label, f"{rho:+.2f}")
                               for label, rho in rank_correlations(rows))))  # fmt: skip
    b.append(_Block("h2", "Families"))
    b.append(_Block("p", (
        "Each refinement (Nelder-Mead on the pivots in the unit cube, from one of the best "
        "exploration designs, starts at least family_separation apart) is one family."
    )))  # fmt: skip
    b.append(families_block(families, rows, ("ICR at extension [mm]",
                                             "shortening deficit at 0.6 rad [mm]",
                                             "hip inertia vs single axis"),
                            lambda r: (f"{1000 * r['icr_x']:.1f}, {1000 * r['icr_z']:.1f}",
                                       f"{1000 * r['shortening_deficit_0.6']:+.1f}",
                                       f"{100 * r['hip_inertia_change']:+.1f} %")))  # fmt: skip
    b.append(_Block("h2", "What the exploration rejected"))
    b.append(_Block("p", (
        status_text(every)
        + ". Inadmissible designs by violated criterion (a design may violate several): "
        + (", ".join(f"{k} {v}" for k, v in sorted(checks.items())) or "none")
        + ". An inadmissible design never reaches a gait; an infeasible one has no feasible "
        "gait at some objective speed and is not scored."
    )))  # fmt: skip
    b.append(_Block("figures"))
    b += _figure_blocks(figures, _FigureFiles(out), DESIGN_FIGURES)
    b += best_designs_blocks(rows, speeds, "l_a, l_b, l_c, l_d [mm]",
                             lambda r: ", ".join(f"{1000 * r[k]:.1f}"
                                                 for k in ("l_a", "l_b", "l_c", "l_d")))  # fmt: skip
    b += setup_blocks(config)
    return write_pages(out, _figures_or_note(b, figures, missing))


def backed_inputs(out: Path, rows, unbacked, reference_rows, best_rows, best_study):
    """What a design search's report may state (see :func:`write_design_report`).

    Returns:
        ``(every, rows, reference_rows, best_rows, notes)``: every design (the counts are of
        them), the designs not in ``unbacked`` (the numbers are of them), the reference and
        best-design studies' rows through :func:`~.backing.backed_rows`, and one line per
        design or study row not reported.
    """
    from .backing import backed_rows

    unbacked = dict(unbacked or {})
    notes = [f"design {i}: {reason}" for i, reason in unbacked.items()]
    every = list(rows)
    rows = [r for r in rows if r["id"] not in unbacked]
    reference_rows, left_out = backed_rows(out / "reference", reference_rows)
    notes += [f"reference study, {note}" for note in left_out]
    if best_study:
        best_rows, left_out = backed_rows(out / best_study, best_rows)
        notes += [f"{best_study}, {note}" for note in left_out]
    return every, rows, reference_rows, best_rows, notes


def status_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """``Designs by status: failed 1, ok 12, ...`` of a search's rows."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return "Designs by status: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def families_block(families, rows, header: tuple[str, ...], cells):
    """The table of the refinement's families: each family's start and refined design with
    their objectives and designs, then ``cells(row)`` of its refined design under ``header``
    (a family whose start or refined design is not reported, its gaits failing the oracle,
    says so)."""
    from .report import _Block

    by_id = {r["id"]: r for r in rows}
    table = []
    for f in families:
        r = by_id.get(f["best"])
        if r is None or f["start"] not in by_id:  # its gaits fail the oracle: named above
            table.append((str(f["family"]), f["start"], "not reported", f["best"],
                          "not reported", str(f["evaluations"]), *("-" for _ in header)))  # fmt: skip
            continue
        table.append((str(f["family"]), f["start"], _pct(f["start_objective"]), f["best"],
                      _pct(f["best_objective"]), str(f["evaluations"]), *cells(r)))  # fmt: skip
    return _Block("table", header=("family", "start", "start objective", "refined",
                                   "refined objective", "designs", *header),
                  rows=tuple(table))  # fmt: skip


def best_designs_blocks(rows, speeds, header: str, cell) -> list:
    """The report's "The ten best designs" section: the ten least objectives, each design's
    ratio at every objective speed and ``cell(row)`` (its geometry) under ``header``."""
    from .report import _Block

    top = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: r["objective"])[:10]
    return [
        _Block("h2", "The ten best designs"),
        _Block("table", header=("id", "phase", "objective", *(f"{v:g} m/s" for v in speeds),
                                header),
               rows=tuple((r["id"], r["phase"], _pct(r["objective"]),
                           *(_pct(r[f"ratio_{v:g}"]) for v in speeds), cell(r))
                          for r in top)),
    ]  # fmt: skip


def setup_blocks(config: Mapping[str, Any]) -> list:
    """The report's "Set-up" section: every parameter of the search (``config``, its space's
    and reference study's by name) and the software."""
    from .report import _Block, software_block

    params = [(k, str(v)) for k, v in config.items() if k not in ("space", "reference_study")]
    params += [(f"space.{k}", str(v)) for k, v in config["space"].items()]
    params += [(f"reference_study.{k}", str(v)) for k, v in config["reference_study"].items()]
    return [
        _Block("h2", "Set-up"),
        _Block("table", header=("parameter", "value"), rows=tuple(params)),
        software_block(),
    ]


def backing_blocks(rows, best, families, speeds, reference_rows, best_rows, notes, over: str):
    """The report's "Gaits behind the numbers" section: how many gaits the stated numbers rest
    on (the ten best designs, the best, the families' starts and bests at every objective
    speed, the reference and best-design studies' rows), all through the oracle, and what
    ``over`` (the figures over every scored row) rests on instead."""
    from .report import _Block, oracle_paragraph

    ok = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: r["objective"])
    stated = {r["id"] for r in ok[:10]}
    stated |= {best["id"], *(f["start"] for f in families), *(f["best"] for f in families)}
    checked = len(stated) * len(speeds) + sum(
        r["status"] == "ok" for r in (*reference_rows, *best_rows)
    )
    return [
        _Block("h2", "Gaits behind the numbers"),
        _Block(
            "p",
            oracle_paragraph(checked, notes)
            + f" {over} over every scored design's row, whose C_W and delta are those of its"
            " gait files (hashes and values checked on every run), not each put through the"
            " oracle.",
        ),
    ]


def oracle_blocks(folder, best_rows, robot: str, speeds) -> list:
    """The report's "The best design's gaits, checked" section: each gait of the best design's
    study (``folder``) at an objective speed, through the oracle (``Gait.check``)."""
    from .backing import checked_gait
    from .report import _Block, _fmt

    oracle = []
    for r in _good(best_rows, robot):
        if any(abs(float(r["speed"]) - v) < 1e-9 for v in speeds):
            _, reason = checked_gait(inside(folder, r["gait_file"], "gait_file"))
            oracle.append((f"{float(r['speed']):g}", f"{r['cost']:.2f}",
                           f"{r['max_violation']:.1e}", _fmt(r["delta"], ".4f"),
                           reason or "ok"))  # fmt: skip
    paragraph = (
        "Each gait of the best design's study at an objective speed, with every margin "
        "recomputed from its samples and parameters by the plain NumPy + Pinocchio oracle "
        "(Gait.check; bipedknee.gait.reference)."
    )
    header = ("speed [m/s]", "C_W [J/m]", "largest violation", "delta", "oracle")
    return [
        _Block("h2", "The best design's gaits, checked"),
        _Block("p", paragraph),
        _Block("table", header=header, rows=tuple(oracle)),
    ]
