"""The convergence run's figure and report (:mod:`.convergence`)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

#: File name (without suffix) of the figure.
FIGURE = "cw_by_family"


def convergence_figure(
    rows: Sequence[Any], out_dir: str | os.PathLike, formats: Sequence[str] = ("png", "svg")
) -> list[Path]:
    """C_W against the Bezier degree, one panel per robot, one line per speed, the free
    optimum as a dashed level of the same colour; only gaits that pass their check.

    Raises:
        ImportError: matplotlib is not installed (``pip install "bipedknee[plots]"``).
    """
    from .convergence import FREE
    from .figures import DPI, _matplotlib, _save

    mpl = _matplotlib()
    robots = sorted({r.robot for r in rows})
    speeds = sorted({r.speed for r in rows})
    fig = mpl.figure.Figure(figsize=(4.4 * len(robots), 3.4), dpi=DPI, layout="constrained")
    mpl.backends.backend_agg.FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(robots), squeeze=False, sharey=True)[0]
    for ax, robot in zip(axes, robots):
        for i, speed in enumerate(speeds):
            mine = [r for r in rows if r.robot == robot and r.speed == speed and r.ok]
            bezier = sorted((r.degree, r.cost) for r in mine if r.degree is not None)
            if bezier:
                ax.plot(*zip(*bezier), color=f"C{i}", marker="o", markersize=3,
                        label=f"{speed:g} m/s")  # fmt: skip
            free = [r.cost for r in mine if r.family == FREE]
            if free:
                ax.axhline(free[0], color=f"C{i}", linestyle="--", linewidth=1.0)
        ax.set_title(robot, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel(r"$C_W$ [J/m]")
    fig.supxlabel("Bezier degree (3: the seed's cubic); dashed: the free-trajectory gait")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / f"{FIGURE}.{fmt}", fmt) for fmt in formats]


def write_convergence_report(
    out: Path,
    rows: Sequence[Any],
    converged: Mapping[str, int | None],
    setup: Mapping[str, Any],
) -> tuple[Path, Path]:
    """Write the figure (when matplotlib is there) and ``report.md`` / ``report.html``."""
    from .convergence import CONVERGED, FREE
    from .report import (
        PLOTS_EXTRA,
        _Block,
        _FigureFiles,
        _flatten,
        _software_rows,
        provenance,
        write_pages,
    )

    files = _FigureFiles(out)
    try:
        written = [files.file(p) for p in convergence_figure(rows, out / "figures")]
        missing = None
    except ImportError:
        written, missing = [], f"No figure: matplotlib is not installed ({PLOTS_EXTRA})."
    robots = sorted({r.robot for r in rows})
    families = sorted({r.family for r in rows}, key=lambda f: (f == FREE, len(f), f))
    lines = []
    for robot in robots:
        degree = converged.get(robot)
        has_free = any(r.robot == robot and r.family == FREE and r.ok for r in rows)
        if degree is not None:
            lines.append(
                f"{robot}: Bezier degree {degree} is the lowest within {100 * CONVERGED:g} % of "
                "the free-trajectory optimum at every speed."
            )
        elif has_free:
            lines.append(
                f"{robot}: no Bezier degree of the run comes within {100 * CONVERGED:g} % of the "
                "free-trajectory optimum at every speed."
            )
        else:
            lines.append(f"{robot}: no checked free-trajectory gait to compare with.")
    compared = [f for f in families if f != FREE] if FREE in families else []
    header = ("Robot", "Speed [m/s]", *families, *(f"{f} - free [%]" for f in compared))
    table = []
    for robot in robots:
        for speed in sorted({r.speed for r in rows if r.robot == robot}):
            mine = {r.family: r for r in rows if r.robot == robot and r.speed == speed}
            costs = [mine[f].cost if f in mine and mine[f].ok else math.nan for f in families]
            free = costs[families.index(FREE)] if FREE in families else math.nan
            gaps = [100 * (c / free - 1) for f, c in zip(families, costs) if f in compared]
            table.append(
                (
                    robot,
                    f"{speed:g}",
                    *(_number(c, ".2f") for c in costs),
                    *(_number(g, "+.2f") for g in gaps),
                )  # fmt: skip
            )
    missing_rows = tuple((r.robot, f"{r.speed:g}", r.family, r.reason) for r in rows if not r.ok)
    blocks = [
        _Block("h1", "C_W against the gait family: how far the cubic is from the limit"),
        _Block(
            "p",
            "C_W of each robot's energy-optimal gait in each family: the seed's cubic (Bezier "
            "degree 3), Bezier degrees above it (each started from the degree below, elevated "
            "exactly) and the free-trajectory gait of direct collocation under the same "
            "constraints. Only gaits that pass Gait.check (the oracle) are shown. "
            + " ".join(lines),
        ),
        _Block("h2", "C_W [J/m]"),
        _Block("table", header=header, rows=tuple(table)),
    ]
    png = next((f for f in written if f.suffix == ".png"), None)
    if png is not None:
        others = tuple(f for f in written if f != png)
        blocks.append(_Block("figure", text="C_W against the family", image=png, others=others))
    else:
        blocks.append(_Block("p", missing or "No figure was written."))
    free_rows = _free_convergence(out, rows)
    if free_rows:
        blocks += [
            _Block("h2", "How converged each free-trajectory gait is"),
            _Block(
                "p",
                "The torque-rate weight and the mesh each free gait ended at, what ended its "
                "continuation (converged: neither the last doubling of the mesh nor a lower weight "
                "on it changed the integrated C_W by more than free_refine_tolerance; "
                "max_intervals: the next doubling would pass free_max_intervals; mesh_refused: "
                "the doubled mesh's solve failed its check), why the weight stopped on the last "
                "mesh (refused: the next lower weight failed its check; converged; min_weight), "
                "and the change of C_W at the last doubling.",
            ),
            _Block(
                "table",
                header=(
                    "Robot",
                    "Speed [m/s]",
                    "Weight [s/(N m)]",
                    "Intervals",
                    "Stop",
                    "Weight's end",
                    "Last doubling [%]",
                    "Solves",
                ),  # fmt: skip
                rows=tuple(free_rows),
            ),
        ]
    if missing_rows:
        blocks += [
            _Block("h2", "Gaits without a number"),
            _Block("table", header=("Robot", "Speed", "Family", "Why"), rows=missing_rows),
        ]
    blocks += [
        _Block("h2", "Set-up"),
        _Block("table", header=("Parameter", "Value"), rows=tuple(_flatten(dict(setup)))),
        _Block("p", "Software that produced these results:"),
        _Block("table", header=("Item", "Version"), rows=tuple(_software_rows(provenance(), ()))),
    ]
    return write_pages(out, blocks)


def _free_convergence(out: Path, rows: Sequence[Any]) -> list[tuple[str, ...]]:
    """One row per checked free gait: its final weight and mesh and its stop record (read from
    its gait file; a gait file without a stop record, written before it was kept, shows "-")."""
    from .._io import read_json
    from .convergence import FREE

    table = []
    for r in rows:
        if r.family != FREE or not r.ok or not r.gait_file:
            continue
        try:
            record = read_json(out / r.gait_file)["metrics"]["free_trajectory"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        stop = record.get("stop") or {}
        change = stop.get("mesh_change")
        table.append(
            (
                r.robot,
                f"{r.speed:g}",
                f"{record['torque_rate_weight']:g}",
                str(record["intervals"]),
                str(stop.get("criterion", "-")),
                str(stop.get("weight", "-")),
                _number(100 * change, ".3f") if isinstance(change, (int, float)) else "-",
                str(len(record.get("stages", []))),
            )
        )
    return table


def _number(value: float, spec: str) -> str:
    return format(value, spec) if math.isfinite(value) else "-"
