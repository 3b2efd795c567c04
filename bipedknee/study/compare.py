"""The fair verdict: the best four-bar knee against the best single-axis knee,
and against the single axis placed where the best four-bar's knee turns.

:func:`compare_designs` reads two design folders, a four-bar search's
(``bipedknee design``) and a single-axis search's (``bipedknee design --knee revolute``), each
with its ``best_design.json``, and runs a small study (:func:`~.runner.run_study`, the main range
by default) of three robots with the same gait options (those of both searches, which must
agree):

* ``fourbar``: the best four-bar;
* ``single_axis``: the best single-axis knee;
* ``axis_at_icr``: the named rival, a single axis placed at the best four-bar's instantaneous
  centre of rotation at extension (:func:`~bipedknee.model.knee_axis.icr_at_extension`), with the
  single-axis search's mass law: the knee where the four-bar's knee sits at extension, without
  the polycentric motion.

At each speed where the robots have gaits that pass
:meth:`Gait.check <bipedknee.gait.result.Gait.check>`, the linkage's own gain
``C_W(best four-bar) / C_W(best single axis)`` and ``C_W(best four-bar) / C_W(axis at the ICR)``
(below 1: the four-bar walks on less energy); the seed's section V claims best against best
(:func:`~.claims.evaluate_claims`); a figure of the best four-bar's ICR path beside the two axis
positions; and a paragraph that says in numbers whether the polycentric motion adds anything
beyond where the knee sits. The three study folders resume as any study's; the folder
(``out``) is data: ``compare.json`` records the designs compared and the gait options, a rerun
on other designs or options is refused.

The designs are searched in one gait family (the searches' options, which must agree); the
three robots' gaits may be computed in another (``options``, e.g. ``{"family": "free"}``: the
designs found at the searches' family re-evaluated at the free-trajectory limit). The report
says at which family the designs were searched and at which their gaits were computed, and
(``beside``) sets the answer beside other comparisons' in other families
(:mod:`~.family_verdict`): whether the four-bar's advantage exists only inside one family.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text, inside, read_json
from ..exceptions import InvalidInput, StudyError
from .design import BEST_FILE, read_best_design

#: The three robots of a comparison: folder name -> (robot, label).
COMPARED = {
    "fourbar": ("fourbar", "best four-bar"),
    "single_axis": ("revolute", "best single axis"),
    "axis_at_icr": ("revolute", "single axis at the four-bar's ICR"),
}

#: The comparison's record of what it compares.
MANIFEST = "compare.json"

#: Figures of a comparison, name -> caption.
COMPARE_FIGURES = {
    "icr_and_axes": (
        "The best four-bar's instantaneous centre of rotation over knee flexion 0-1.5 rad (its "
        "point at extension circled), in the shin frame relative to the knee point K_s, beside "
        "the best single-axis knee's axis (star), the single axis placed at the four-bar's ICR "
        "at extension (square), the default axis (cross) and the single-axis search's box "
        "(dotted)."
    ),
    "gain_over_speed": (
        "C_W of the three robots over the speeds (top) and relative to the best single axis "
        "(bottom): the best four-bar's line below zero, the linkage walks on less energy."
    ),
}

#: Largest relative difference [-] under which two C_W are reported as equal in the verdict's
#: words: 1e-3, ten times the search's FATOL (1e-4 of C_W, the scatter between starts that
#: reach the same gait optimum), so that the words do not rest on optimiser noise.
SAME_COST = 1e-3


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare_designs` produced.

    Attributes:
        out: The comparison folder.
        rows: One per speed where all three robots have a backed gait: ``speed``, ``cost_*`` and
            ``delta_*`` of each robot (keys of :data:`COMPARED`), ``gain_single_axis``
            (C_W four-bar / best single axis) and ``gain_axis_at_icr`` (C_W four-bar / axis at
            the four-bar's ICR).
        arguments: Xacro arguments of each robot, by the keys of :data:`COMPARED`.
        icr: The best four-bar's centre of rotation at extension relative to K_s (x, z) [m].
        claims: The seed's claims, best four-bar against best single axis.
        verdict: The paragraph that answers the question, in numbers.
        searched_options: The gait options both searches were run at.
        options: The gait options of the three robots' gaits (the searches' unless
            re-evaluated).
        families: The answer across gait families (None without ``beside``).
        report: Paths of report.md and report.html (empty if not written).
        computed: Points computed by this run, over the three studies.
        notes: Rows not reported (their gaits fail the oracle) and the studies' notes.
    """

    out: Path
    rows: list[dict[str, float]]
    arguments: Mapping[str, Mapping[str, Any]]
    icr: tuple[float, float]
    claims: list[Any]
    verdict: str
    report: tuple[Path, ...]
    computed: int
    notes: tuple[str, ...] = field(default_factory=tuple)
    searched_options: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    families: Any = None


def _design_folder(folder: Any, knee: str, option: str) -> tuple[Path, dict[str, Any], dict]:
    """A design folder's config and best design, checked to be a finished search of ``knee``."""
    if not isinstance(folder, (str, os.PathLike)):
        raise InvalidInput(option, folder, "the path of a design folder")
    path = Path(folder)
    try:
        record = read_json(inside(path, "design.json", "design.json"))
    except (OSError, ValueError, InvalidInput) as exc:
        raise StudyError(f"design.json is unreadable ({exc}): not a design folder", path) from None
    config = record.get("config") if isinstance(record, dict) else None
    if not (
        isinstance(config, dict)
        and isinstance(config.get("space"), dict)
        and isinstance(config.get("options"), dict)
    ):
        raise StudyError("design.json holds no search configuration", path)
    found = config["space"].get("knee", "fourbar")
    if found != knee:
        raise InvalidInput(option, str(path), f"the folder of a {knee} search (it holds {found})")
    if not (path / BEST_FILE).exists():
        raise StudyError(f"no {BEST_FILE}: the search has not finished; run it to the end", path)
    return path, config, read_best_design(path)


def compare_designs(
    fourbar: str | os.PathLike,
    revolute: str | os.PathLike,
    out: str | os.PathLike = "compare",
    speeds: Sequence[float] | None = None,
    restarts: int = 2,
    sweeps: bool = True,
    workers: int | None = None,
    scheduler: Any | None = None,
    progress: bool = True,
    figures: bool = True,
    max_points: int | None = None,
    options: Mapping[str, Any] | None = None,
    beside: Sequence[str | os.PathLike] = (),
) -> Comparison:
    """Compare the best four-bar with the best single axis and with a single axis at the
    four-bar's ICR (or resume a comparison), see :mod:`bipedknee.study.compare`.

    Args:
        fourbar: A finished four-bar design folder (``bipedknee design``).
        revolute: A finished single-axis design folder (``bipedknee design --knee revolute``).
        out: The comparison folder (created; a rerun resumes it).
        speeds: Speeds of the three studies [m/s] (default the main range, 0.4 to 1.4 by 0.1).
        restarts: Deterministic restarts per point of the studies.
        sweeps: Return sweeps of the studies.
        workers: Local worker processes (default: all cores).
        scheduler: A Dask scheduler address, ``distributed.Client`` or ``Executor``.
        progress: Show the progress on stderr.
        figures: Write the figures and the report.
        max_points: Stop after computing this many points over the three studies (for tests of
            interruption): no report then.
        options: Gait options that replace the searches' for the three robots' gaits (e.g.
            ``{"family": "free"}`` or ``{"bezier_degree": 8}``): the designs found at the
            searches' options re-evaluated in another family (default: the searches' options).
        beside: Other comparison folders (finished, e.g. the same question in other gait
            families) whose answers the report sets beside this one's
            (:func:`~.family_verdict.family_verdict`).

    Returns:
        The comparison.

    Raises:
        InvalidInput, StudyError: Before anything is computed: a folder that is not a finished
            search of its structure, searches with other gait options, a bad argument, an
            unfinished comparison ``beside``.
    """
    from ..gait.options import GaitOptions
    from ..model.biped import load_biped
    from ..model.knee_axis import AxisMassLaw, KneeAxis, check_admissible, icr_at_extension
    from ..model.knee_geometry import KneeGeometry
    from .family_verdict import read_comparison
    from .runner import run_study, speed_range

    fb_path, fb_config, fb_arguments = _design_folder(fourbar, "fourbar", "fourbar")
    ax_path, ax_config, ax_arguments = _design_folder(revolute, "revolute", "revolute")
    if fb_config["options"] != ax_config["options"]:
        raise InvalidInput(
            "revolute",
            str(ax_path),
            f"a search with the four-bar search's gait options {fb_config['options']} (it has "
            f"{ax_config['options']}): a comparison at other options is not fair",
        )
    searched = dict(fb_config["options"])
    if options is None:
        options = {}
    if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
        raise InvalidInput("options", options, "a mapping of gait option names to values")
    options = {**searched, **options}
    GaitOptions.from_kwargs(**options)  # names and checks a bad option
    if isinstance(beside, (str, os.PathLike)) or not isinstance(beside, Sequence):
        raise InvalidInput("beside", beside, "a sequence of comparison folders")
    others = [read_comparison(folder) for folder in beside]
    speeds = speed_range() if speeds is None else speeds
    if max_points is not None and (
        isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 0
    ):
        raise InvalidInput("max_points", max_points, "an integer >= 0 or None")
    if not isinstance(out, (str, os.PathLike)):
        raise InvalidInput("out", out, "the path of the comparison folder (str or os.PathLike)")
    geometry = KneeGeometry.from_biped(load_biped("fourbar", **fb_arguments))
    icr = tuple(float(v) for v in icr_at_extension(geometry))
    law = AxisMassLaw(ax_config["space"].get("mass_law", "keep"))
    rival = KneeAxis(*icr)
    arguments = {
        "fourbar": dict(fb_arguments),
        "single_axis": dict(ax_arguments),
        "axis_at_icr": {k: float(v) for k, v in rival.xacro_arguments(law).items()},
    }
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "format": "bipedknee-compare/1",
        "fourbar": str(fb_path),
        "revolute": str(ax_path),
        "arguments": arguments,
        "searched_options": searched,
        "options": options,
    }
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            old = read_json(inside(out, MANIFEST, MANIFEST))
        except (OSError, ValueError, InvalidInput):
            old = None
        if isinstance(old, dict) and old.get("arguments") not in (None, arguments):
            raise StudyError(
                f"the folder compares other designs ({old.get('arguments')}); use another --out",
                out,
            )
        if isinstance(old, dict) and old.get("options", options) != options:
            raise StudyError(
                f"the folder compares gaits at other options ({old.get('options')}); use "
                "another --out",
                out,
            )
    atomic_write_text(manifest, json.dumps(record, indent=1))
    rows: dict[str, list[dict[str, Any]]] = {}
    notes: list[str] = []
    computed = 0
    budget = max_points
    for name, (robot, _) in COMPARED.items():
        if budget is not None and budget <= 0:
            break
        result = run_study(
            robots=(robot,),
            speeds=speeds,
            out=out / name,
            workers=workers,
            scheduler=scheduler,
            probe=False,
            restarts=restarts,
            progress=progress,
            figures=False,
            max_points=budget,
            sweeps=sweeps,
            robot_arguments={robot: arguments[name]},
            free_limit=False,
            **options,
        )
        rows[name] = result.rows
        computed += result.computed
        notes += [f"{name}: {n}" for n in result.notes]
        if budget is not None:
            budget -= result.computed
    if len(rows) < len(COMPARED) or (budget is not None and budget <= 0):
        # stopped by its budget (tests of interruption): no verdict, the studies resume
        return Comparison(out, [], arguments, icr, [], "", (), computed, tuple(notes),
                          searched, options)  # fmt: skip
    return _verdict(
        out, rows, arguments, icr, geometry, ax_config, notes, computed, figures,
        check_admissible(rival).admissible, searched, options, others,
    )  # fmt: skip


def _by_speed(rows: Sequence[Mapping[str, Any]]) -> dict[float, Mapping[str, Any]]:
    return {
        round(float(r["speed"]), 6): r
        for r in rows
        if r["status"] == "ok" and r["feasible"] and not r["probe"]
    }


def _verdict(out, rows, arguments, icr, geometry, ax_config, notes, computed, figures, inside_box,
             searched, options, others):  # fmt: skip
    from .backing import backed_rows, checked_gait
    from .claims import evaluate_claims
    from .family_verdict import FamilyAnswer, family_verdict

    backed = {}
    for name, table in rows.items():
        good, left_out = backed_rows(out / name, table)
        backed[name] = good
        notes += [f"{name} study, {n}" for n in left_out]
    by = {name: _by_speed(table) for name, table in backed.items()}
    common = sorted(set.intersection(*(set(t) for t in by.values())))
    table = []
    for s in common:
        entry: dict[str, float] = {"speed": s}
        for name in COMPARED:
            entry[f"cost_{name}"] = float(by[name][s]["cost"])
            delta = by[name][s]["delta"]  # None: a free gait's (no Poincare map)
            entry[f"delta_{name}"] = None if delta is None else float(delta)
        entry["gain_single_axis"] = entry["cost_fourbar"] / entry["cost_single_axis"]
        entry["gain_axis_at_icr"] = entry["cost_fourbar"] / entry["cost_axis_at_icr"]
        table.append(entry)
    gaits = {}
    for name, robot in (("fourbar", "fourbar"), ("single_axis", "revolute")):
        if by[name]:
            near = min(by[name].values(), key=lambda r: abs(float(r["speed"]) - 1.0))
            gaits[robot] = checked_gait(inside(out / name, near["gait_file"], "gait_file"))[0]
    claims = evaluate_claims([*backed["single_axis"], *backed["fourbar"]], gaits=gaits)
    verdict = verdict_text(table, icr, arguments["single_axis"], inside_box)
    atomic_write_text(out / "comparison.json", json.dumps(table, indent=1))
    families = None
    if others:
        families = family_verdict([FamilyAnswer.of(out, searched, options, table), *others])
    report: tuple[Path, ...] = ()
    if figures:
        report = _write_report(out, backed, table, claims, verdict, icr, geometry, ax_config,
                               arguments, notes, searched, options, families)  # fmt: skip
    return Comparison(out, table, arguments, icr, claims, verdict, report, computed, tuple(notes),
                      searched, options, families)  # fmt: skip


def _span(values: Sequence[float]) -> str:
    low, high = 100 * (min(values) - 1), 100 * (max(values) - 1)
    return (
        f"{low:+.2f} %" if math.isclose(low, high, abs_tol=5e-3) else f"{low:+.2f} to {high:+.2f} %"
    )


def verdict_text(
    table: Sequence[Mapping[str, float]],
    icr: Sequence[float],
    single_axis: Mapping[str, Any],
    inside_box: bool = True,
) -> str:
    """The paragraph that answers, in numbers, whether the polycentric motion adds anything
    beyond where the knee sits (:data:`SAME_COST` decides "as much as").

    Args:
        table: The comparison's rows (:attr:`Comparison.rows`).
        icr: The best four-bar's ICR at extension relative to K_s [m].
        single_axis: The best single axis's xacro arguments.
        inside_box: Whether the axis at the ICR lies in the single-axis search's default box.
    """
    if not table:
        return "No speed has a gait of all three robots that passes the oracle: no verdict."
    n = len(table)
    best = [r["gain_single_axis"] for r in table]
    rival = [r["gain_axis_at_icr"] for r in table]

    def count(values, below):
        return sum((v < 1 - SAME_COST) if below else (v > 1 + SAME_COST) for v in values)

    x, z = 1000 * single_axis.get("knee_axis_x", 0.0), 1000 * single_axis.get("knee_axis_z", 0.0)
    text = (
        f"At the {n} speed{'s' if n != 1 else ''} where all three robots walk "
        f"({table[0]['speed']:g}-{table[-1]['speed']:g} m/s), the best four-bar's actuator "
        f"energy per metre C_W is {_span(best)} against the best single-axis knee's (axis "
        f"{x:+.1f} mm forward, {z:+.1f} mm up from K_s; mean {100 * (np.mean(best) - 1):+.2f} %) "
        f"and {_span(rival)} against a single axis at its own centre of rotation at extension "
        f"({1000 * icr[0]:+.1f} mm, {1000 * icr[1]:+.1f} mm; mean "
        f"{100 * (np.mean(rival) - 1):+.2f} %). "
    )
    wins, losses = count(best, True), count(best, False)
    if wins == n:
        text += "The linkage beats the best single axis at every speed: "
    elif losses == n:
        text += "The best single axis beats the linkage at every speed: "
    else:
        text += (
            f"The linkage beats the best single axis at {wins} of {n} speeds and loses at "
            f"{losses} (within {100 * SAME_COST:g} % at the others): "
        )
    gains, loses = count(rival, True), count(rival, False)
    if gains == n:
        text += (
            "its polycentric motion saves energy beyond where its knee sits at extension, at "
            "every speed."
        )
    elif loses == n:
        text += (
            "the polycentric motion adds nothing beyond where the knee sits: a single axis at the "
            "four-bar's centre of rotation walks on less energy at every speed."
        )
    else:
        text += (
            f"against the single axis at its centre of rotation the linkage saves energy at "
            f"{gains} of {n} speeds and costs more at {loses}."
        )
    if not inside_box:
        text += " The axis at the ICR lies outside the single-axis search's default box."
    return text


def _write_report(out, backed, table, claims, verdict, icr, geometry, ax_config, arguments, notes,
                  searched, options, families):  # fmt: skip
    from .figures import drawn_figures
    from .report import (
        _Block,
        _figure_blocks,
        _FigureFiles,
        _figures_or_note,
        oracle_paragraph,
        software_block,
        write_pages,
    )

    figures, missing = drawn_figures(
        lambda: _figures(out, backed, icr, geometry, ax_config, arguments)
    )
    from .family_verdict import family_label, searched_and_evaluated

    b: list[Any] = [_Block("h1", "Best against best: what the four-bar linkage itself adds")]
    b.append(_Block("p", searched_and_evaluated(searched, options)))
    b.append(_Block("p", verdict))
    if families is not None:
        b.append(_Block("h2", "Across gait families"))
        b.extend(families.blocks())
    b.append(_Block("h2", "At each speed"))
    b.append(_Block("table", header=("speed [m/s]", "C_W best four-bar [J/m]",
                                     "C_W best single axis [J/m]",
                                     "C_W axis at the ICR [J/m]", "four-bar vs best single axis",
                                     "four-bar vs axis at the ICR"),
                    rows=tuple((f"{r['speed']:g}", f"{r['cost_fourbar']:.2f}",
                                f"{r['cost_single_axis']:.2f}", f"{r['cost_axis_at_icr']:.2f}",
                                f"{100 * (r['gain_single_axis'] - 1):+.2f} %",
                                f"{100 * (r['gain_axis_at_icr'] - 1):+.2f} %")
                               for r in table)))  # fmt: skip
    b.append(_Block("h2", "The seed's section V claims, best against best"))
    b.append(_Block("table", header=("Claim", "Verdict", "Evidence"),
                    rows=tuple((c.statement, c.verdict, c.evidence) for c in claims)))  # fmt: skip
    b.append(_Block("h2", "Gaits behind the numbers"))
    checked = sum(r["status"] == "ok" for t in backed.values() for r in t)
    b.append(_Block("p", oracle_paragraph(checked, notes)))
    b.append(_Block("figures"))
    b += _figure_blocks(figures, _FigureFiles(out), COMPARE_FIGURES)
    b.append(_Block("h2", "Set-up"))
    params = [(f"{k} xacro arguments", json.dumps(v)) for k, v in arguments.items()]
    params.append(("gait options of the searches", json.dumps(searched)))
    params.append(("gait options of the gaits compared", json.dumps(options)))
    params.append(("gait family of the gaits compared", family_label(options)))
    params.append(("single-axis mass law", str(ax_config["space"].get("mass_law"))))
    b.append(_Block("table", header=("parameter", "value"), rows=tuple(params)))
    b.append(software_block())
    return write_pages(out, _figures_or_note(b, figures, missing))


def _figures(out, backed, icr, geometry, ax_config, arguments):
    from .axis_report import axis_box, ks_frame
    from .design_report import plot_cw_over_speed
    from .figures import FigureFolder

    figures = FigureFolder(out / "figures")
    mpl, figure, save = figures.mpl, figures.figure, figures.save
    fig = figure((6.4, 6.4))
    ax = fig.add_subplot()
    (x0, x1), (z0, z1) = ax_config["space"]["x_range"], ax_config["space"]["z_range"]
    axis_box(mpl, ax, (x0, x1), (z0, z1), label="single-axis box")
    pose = geometry.pose(np.linspace(0.0, 1.5, 301))
    path = 1000 * pose.icr[pose.closes]
    box = 1000 * np.array([[x0, z0], [x1, z1]])
    path = path[np.all((path >= 2 * box[0]) & (path <= 2 * box[1]), axis=1)]  # parallel bars
    ax.plot(path[:, 0], path[:, 1], "m-", lw=1.2, label="ICR path, best four-bar")
    ax.plot(1000 * icr[0], 1000 * icr[1], "mo", ms=7, mfc="none", label="ICR at extension")
    single = arguments["single_axis"]
    ax.plot(1000 * single.get("knee_axis_x", 0.0), 1000 * single.get("knee_axis_z", 0.0), "*",
            ms=14, c="gold", mec="k", label="best single axis")  # fmt: skip
    ax.plot(1000 * icr[0], 1000 * icr[1], "s", ms=5, c="tab:blue", label="axis at the ICR")
    ks_frame(ax, "")
    save(fig, "icr_and_axes")

    fig = figure((6.4, 6.4))
    single_rows = [dict(r, robot="revolute") for r in backed["single_axis"]]
    plot_cw_over_speed(
        fig,
        single_rows,
        (
            (COMPARED["fourbar"][1], _good(backed["fourbar"]), "m-^"),
            (COMPARED["single_axis"][1], _good(backed["single_axis"]), "k-o"),
            (COMPARED["axis_at_icr"][1], _good(backed["axis_at_icr"]), "b--s"),
        ),
        "C_W vs best single axis [%]",
    )
    save(fig, "gain_over_speed")
    return figures.written


def _good(rows):
    return sorted(_by_speed(rows).values(), key=lambda r: float(r["speed"]))


__all__ = ["COMPARED", "Comparison", "compare_designs", "verdict_text"]
