"""The study report: the seed's claims checked against the computed gaits, in Markdown and HTML.

:func:`evaluate_claims` turns the study's table rows (and the gaits at 1 m/s) into one
:class:`Claim` per statement of the seed's section V and conclusion, each with a computed verdict
and the numbers behind it. :func:`write_report` writes ``report.md`` and a self-contained
``report.html`` (figures embedded as data URIs): a short summary and the claims first, then the
figures, then the set-up (with the software that produced the results, see :func:`provenance`),
the feasible speed ranges and the full results table. Without matplotlib the report is still
written, without figures, and says which extra adds them.

Claims compare the two robots at the main-range speeds (``probe`` false) where both have a gait
with ``status == "ok"`` and ``feasible`` true; speeds are matched after rounding to 1e-6 m/s.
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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes

#: The robots compared: (four-bar, revolute) names as used in the rows.
FOURBAR = "fourbar"
REVOLUTE = "revolute"

#: Verdicts a claim can receive.
VERDICTS = ("holds", "does not hold", "partly", "untested")

#: Threshold of the stance-leg share (seed section V, Figs. 7-8) [-].
STANCE_LEG_SHARE = 0.60

#: Utilisation of the stance-knee template below which it counts as oversized (Fig. 9) [-].
TEMPLATE_OVERSIZED = 0.5

_SPEED_DIGITS = 6


@dataclass(frozen=True)
class Claim:
    """A statement of the seed and what the study says about it.

    Attributes:
        key: Short identifier (``"cost"``, ``"stability"``, ...).
        statement: The seed's claim in words, citing its figure.
        verdict: One of :data:`VERDICTS`.
        evidence: The computed numbers behind the verdict, in words.
        values: The same numbers, machine-readable.
    """

    key: str
    statement: str
    verdict: str
    evidence: str
    values: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------- claims
def evaluate_claims(
    rows: Sequence[Mapping[str, Any]], gaits: Mapping[str, Any] | None = None
) -> list[Claim]:
    """Check the seed's claims (section V and conclusion) on the study's rows.

    Only main-range rows (``probe`` false) with ``status == "ok"`` and ``feasible`` true count; the
    robots are compared at the speeds where both have such a row (speeds rounded to 1e-6 m/s; when
    a robot has several rows at one speed, the one with the lowest C_W is used). A comparison
    claim *holds* when it is true at every common speed, *does not hold* when it is true at none,
    and holds *partly* otherwise; it is *untested* without a common speed. Ties count against the
    claim.

    The claims, in order: ``cost`` (Fig. 4), ``stability`` (Fig. 5), ``stance_knee_energy``
    (Fig. 6, energy per step; the per-metre comparison is given in the evidence),
    ``stance_leg_share`` (Figs. 7-8: psi_stance_knee + psi_stance_hip above 60 % for the revolute
    robot and below 60 % for the four-bar robot at every speed; holds when both parts hold at every
    speed, does not hold when neither part holds at any speed), ``delta_h`` (Fig. 10), ``impulse``
    (Fig. 11) and ``template`` (Fig. 9).

    The ``template`` claim uses the gaits: the utilisation of the stance-knee template is
    ``u = max over the step of |Gamma_1| / (stall_torque (1 - |w_1| / no_load_speed))`` with
    Gamma_1 the stance-knee torque [N m] and w_1 its actuated velocity [rad/s] (``u = inf`` where
    ``|w_1| >= no_load_speed``). The claim holds when ``u_fourbar < 0.5`` and
    ``u_fourbar < u_revolute``, holds partly when exactly one of the two is true, and is untested
    when a gait is missing.

    Args:
        rows: Study rows (see :mod:`bipedknee.study.runner`); numbers may be NaN or None when missing.
        gaits: Robot name -> gait at (or near) 1 m/s, or gait-like objects exposing
            ``samples.torque``, ``samples.actuated_velocity`` and ``options["motor"]``.

    Returns:
        The seven claims, in the order above.
    """
    table = _main_points(rows)
    claims = [
        _compare(
            table,
            "cost",
            "The four-bar knee lowers the energy cost C_W (eq. 30) at every walking speed (Fig. 4).",
            "C_W",
            "J/m",
            lambda r: _number(r, "cost"),
            lower=True,
        ),
        _compare(
            table,
            "stability",
            "The four-bar knee decreases the orbital stability: its criterion delta (eq. 29) is "
            "higher at every walking speed (Fig. 5).",
            "delta",
            "",
            lambda r: _number(r, "delta"),
            lower=False,
            fmt=".4f",
        ),
        _stance_knee_energy(table),
        _stance_leg_share(table),
        _compare(
            table,
            "delta_h",
            "The four-bar knee reduces the vertical excursion Delta_H of the centre of mass "
            "(eq. 37) (Fig. 10).",
            "Delta_H",
            "mm",
            lambda r: 1000.0 * _number(r, "delta_h"),
            lower=True,
        ),
        _compare(
            table,
            "impulse",
            "The four-bar knee reduces the impulsive ground reaction at impact (its norm) "
            "(Fig. 11).",
            "impulse norm",
            "N s",
            lambda r: _number(r, "impulse_norm"),
            lower=True,
        ),
        _template(gaits or {}),
    ]
    return claims


def _number(row: Mapping[str, Any], key: str) -> float:
    """A numeric field of a row as a float (NaN when missing or None)."""
    value = row.get(key)
    if value is None or isinstance(value, str):
        return math.nan
    return float(value)


def _speed_key(speed: Any) -> float:
    return round(float(speed), _SPEED_DIGITS)


def _is_main_point(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok" and bool(row.get("feasible")) and not bool(row.get("probe"))


def _main_points(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[float, Mapping[str, Any]]]:
    """Robot -> rounded speed -> the feasible main-range row (lowest C_W when repeated)."""
    table: dict[str, dict[float, Mapping[str, Any]]] = {}
    for row in rows:
        if not _is_main_point(row):
            continue
        points = table.setdefault(str(row["robot"]), {})
        key = _speed_key(row["speed"])
        old = points.get(key)
        if old is None or _number(row, "cost") < _number(old, "cost"):
            points[key] = row
    return table


def _pairs(
    table: Mapping[str, Mapping[float, Mapping[str, Any]]],
    value: Callable[[Mapping[str, Any]], float],
) -> list[tuple[float, float, float]]:
    """(speed, four-bar value, revolute value) at common speeds where both values are finite."""
    fourbar, revolute = table.get(FOURBAR, {}), table.get(REVOLUTE, {})
    out = []
    for speed in sorted(set(fourbar) & set(revolute)):
        f, r = value(fourbar[speed]), value(revolute[speed])
        if math.isfinite(f) and math.isfinite(r):
            out.append((speed, f, r))
    return out


def _no_common_speed(table: Mapping[str, Mapping[float, Any]]) -> str:
    counts = ", ".join(f"{robot} {len(table.get(robot, {}))}" for robot in (REVOLUTE, FOURBAR))
    return (
        "untested: no main-range speed where both robots have a feasible gait with this "
        f"quantity (feasible main-range speeds: {counts})"
    )


def _verdict(count: int, total: int) -> str:
    if count == total:
        return "holds"
    return "does not hold" if count == 0 else "partly"


def _speeds_text(speeds: Sequence[float]) -> str:
    return ", ".join(f"{v:g}" for v in speeds)


def _range_text(values: Sequence[float], fmt: str = ".3g") -> str:
    lo, hi = f"{min(values):{fmt}}", f"{max(values):{fmt}}"
    return lo if lo == hi else f"{lo} to {hi}"


def _compare(
    table: Mapping[str, Mapping[float, Mapping[str, Any]]],
    key: str,
    statement: str,
    label: str,
    unit: str,
    value: Callable[[Mapping[str, Any]], float],
    lower: bool,
    fmt: str = ".3g",
) -> Claim:
    """A claim "the four-bar's value is lower (or higher) than the revolute's at every speed"."""
    pairs = _pairs(table, value)
    if not pairs:
        return Claim(key, statement, "untested", _no_common_speed(table), {"n_common": 0})
    speeds = [p[0] for p in pairs]
    fourbar = [p[1] for p in pairs]
    revolute = [p[2] for p in pairs]
    good = [(f < r) if lower else (f > r) for _, f, r in pairs]
    relative = [100.0 * (f - r) / abs(r) if r != 0 else math.nan for _, f, r in pairs]
    exceptions = [v for v, ok in zip(speeds, good) if not ok]
    word = "lower" if lower else "higher"
    suffix = f" {unit}" if unit else ""
    finite_rel = [x for x in relative if math.isfinite(x)]
    evidence = (
        f"four-bar {label} {word} than revolute at {sum(good)} of {len(pairs)} common speeds "
        f"({_range_text(speeds, 'g')} m/s)"
    )
    if finite_rel:
        evidence += (
            "; relative difference (four-bar - revolute) / revolute "
            f"{_range_text(finite_rel, '+.1f')} %"
        )
    evidence += (
        f"; four-bar {_range_text(fourbar, fmt)}{suffix}, "
        f"revolute {_range_text(revolute, fmt)}{suffix}"
    )
    if exceptions and len(exceptions) < len(pairs):
        evidence += f"; not {word} at {_speeds_text(exceptions)} m/s"
    values = {
        "speeds": speeds,
        FOURBAR: fourbar,
        REVOLUTE: revolute,
        "relative_difference_percent": relative,
        "n_common": len(pairs),
        "n_holds": sum(good),
        "exceptions": exceptions,
    }
    return Claim(key, statement, _verdict(sum(good), len(pairs)), evidence, values)


def _stance_knee_energy(table: Mapping[str, Mapping[float, Mapping[str, Any]]]) -> Claim:
    """Fig. 6 on the energy per step, with the per-metre comparison added to the evidence."""
    claim = _compare(
        table,
        "stance_knee_energy",
        "The energy of the stance-knee actuator is always lower with the four-bar knee (Fig. 6; "
        "compared per step).",
        "stance-knee energy per step",
        "J",
        lambda r: _number(r, "energy_stance_knee"),
        lower=True,
    )
    per_metre = _pairs(
        table, lambda r: _number(r, "energy_stance_knee") / _number(r, "step_length")
    )
    if not per_metre or claim.verdict == "untested":
        return claim
    count = sum(f < r for _, f, r in per_metre)
    evidence = (
        f"{claim.evidence}; per metre walked (energy / step length): lower at {count} of "
        f"{len(per_metre)} common speeds"
    )
    values = dict(claim.values, n_holds_per_metre=count, n_common_per_metre=len(per_metre))
    return replace(claim, evidence=evidence, values=values)


def _stance_leg_share(table: Mapping[str, Mapping[float, Mapping[str, Any]]]) -> Claim:
    """Figs. 7-8: stance-leg share above 60 % (revolute) and below 60 % (four-bar)."""
    statement = (
        "The stance leg (knee + hip actuators, psi of eq. 36) takes more than 60 % of the actuator "
        "energy for the revolute robot and less than 60 % for the four-bar robot at every speed "
        "(Figs. 7-8)."
    )
    pairs = _pairs(table, lambda r: _number(r, "psi_stance_knee") + _number(r, "psi_stance_hip"))
    if not pairs:
        evidence = _no_common_speed(table)
        return Claim("stance_leg_share", statement, "untested", evidence, {"n_common": 0})
    n = len(pairs)
    threshold = 100.0 * STANCE_LEG_SHARE
    fourbar = [100.0 * f for _, f, _ in pairs]
    revolute = [100.0 * r for _, _, r in pairs]
    rev_ok = sum(r > threshold for r in revolute)
    four_ok = sum(f < threshold for f in fourbar)
    if rev_ok == n and four_ok == n:
        verdict = "holds"
    elif rev_ok == 0 and four_ok == 0:
        verdict = "does not hold"
    else:
        verdict = "partly"
    evidence = (
        f"revolute stance-leg share {_range_text(revolute, '.1f')} % (above {threshold:g} % at "
        f"{rev_ok} of {n} common speeds); four-bar {_range_text(fourbar, '.1f')} % (below "
        f"{threshold:g} % at {four_ok} of {n})"
    )
    values = {
        "speeds": [p[0] for p in pairs],
        FOURBAR: fourbar,
        REVOLUTE: revolute,
        "n_common": n,
        "n_revolute_above": rev_ok,
        "n_fourbar_below": four_ok,
    }
    return Claim("stance_leg_share", statement, verdict, evidence, values)


def template_utilisation(gait: Any) -> dict[str, float]:
    """How much of the stance-knee motor template a gait uses.

    ``u = max over the step of |Gamma_1| / (stall_torque (1 - |w_1| / no_load_speed))``, with
    Gamma_1 the stance-knee torque and w_1 its actuated velocity; ``u = inf`` where the speed
    reaches the no-load speed. u <= 1 on a gait that satisfies the template.

    Args:
        gait: A gait, or an object exposing ``samples.torque`` (n, 4) [N m],
            ``samples.actuated_velocity`` (n, 4) [rad/s] and ``options["motor"]`` (a mapping or a
            :class:`~bipedknee.gait.options.MotorTemplate`; the default template when missing).

    Returns:
        ``{"u", "peak_torque" [N m], "peak_velocity" [rad/s], "stall_torque" [N m],
        "no_load_speed" [rad/s]}``.
    """
    from ..gait.options import MotorTemplate

    motor = (getattr(gait, "options", None) or {}).get("motor") or MotorTemplate()
    if isinstance(motor, Mapping):
        stall, no_load = float(motor["stall_torque"]), float(motor["no_load_speed"])
    else:
        stall, no_load = float(motor.stall_torque), float(motor.no_load_speed)
    torque = np.abs(np.asarray(gait.samples.torque, dtype=float)[:, 0])
    speed = np.abs(np.asarray(gait.samples.actuated_velocity, dtype=float)[:, 0])
    available = stall * (1.0 - speed / no_load)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(available > 0, torque / available, np.inf)
    return {
        "u": float(np.max(ratio)) if ratio.size else math.nan,
        "peak_torque": float(np.max(torque)) if torque.size else math.nan,
        "peak_velocity": float(np.max(speed)) if speed.size else math.nan,
        "stall_torque": stall,
        "no_load_speed": no_load,
    }


def _template(gaits: Mapping[str, Any]) -> Claim:
    """Fig. 9: the four-bar's stance-knee template is oversized."""
    statement = (
        "For the four-bar robot the torque/velocity template of the stance-knee motor is clearly "
        "oversized (Fig. 9, step at 1 m/s). Tested with the template utilisation u = max over the "
        "step of |Gamma_1| / (stall torque x (1 - |w_1| / no-load speed)) (Gamma_1 stance-knee "
        f"torque, w_1 its actuated velocity): u_fourbar < {TEMPLATE_OVERSIZED:g} and "
        "u_fourbar < u_revolute."
    )
    missing = [robot for robot in (FOURBAR, REVOLUTE) if gaits.get(robot) is None]
    if missing:
        evidence = f"untested: no gait of the {' and '.join(missing)} robot"
        return Claim("template", statement, "untested", evidence, {"missing": missing})
    use = {robot: template_utilisation(gaits[robot]) for robot in (FOURBAR, REVOLUTE)}
    u_f, u_r = use[FOURBAR]["u"], use[REVOLUTE]["u"]
    small, smaller = u_f < TEMPLATE_OVERSIZED, u_f < u_r
    verdict = "holds" if small and smaller else ("partly" if small or smaller else "does not hold")
    parts = []
    for robot in (FOURBAR, REVOLUTE):
        x = use[robot]
        speed = getattr(gaits[robot], "speed", None)
        at = f" at {float(speed):.2f} m/s" if speed is not None else ""
        parts.append(
            f"u_{robot} = {x['u']:.3f}{at} (peak |Gamma_1| {x['peak_torque']:.1f} N m, peak "
            f"|w_1| {x['peak_velocity']:.2f} rad/s, template {x['stall_torque']:g} N m / "
            f"{x['no_load_speed']:g} rad/s)"
        )
    evidence = (
        f"{'; '.join(parts)}; u_fourbar < {TEMPLATE_OVERSIZED:g}: {'yes' if small else 'no'}; "
        f"u_fourbar < u_revolute: {'yes' if smaller else 'no'}"
    )
    return Claim("template", statement, verdict, evidence, use)


# ------------------------------------------------------------------------------- provenance
#: Python modules whose versions a result records, with their labels; matplotlib only when it
#: can be imported (the ``plots`` extra).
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
) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` atomically in ``out_dir``.

    The report opens with a short summary (speeds, feasible ranges, verdict counts) and the
    claims table (see :func:`evaluate_claims`), then the figures (Markdown: links relative to the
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

    Returns:
        ``(report.md, report.html)`` paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = provenance() if run is None else run
    files = _FigureFiles(out)
    blocks = _blocks(rows, config, figures, claims, feasible_range, files, run, runs)
    if not figures:
        note = missing_figures or "No figures were written."
        index = next(i for i, b in enumerate(blocks) if b.kind == "figures")
        blocks[index] = _Block("p", note)
    else:
        blocks = [b for b in blocks if b.kind != "figures"]
    md_path, html_path = out / "report.md", out / "report.html"
    atomic_write_bytes(md_path, _render_markdown(blocks).encode("utf-8"))
    atomic_write_bytes(html_path, _render_html(blocks).encode("utf-8"))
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
            "Verdicts are computed by bipedknee.study.report.evaluate_claims from the main-range points "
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
    figures: Mapping[str, Sequence[str | os.PathLike]], files: _FigureFiles
) -> list[_Block]:
    from .figures import FIGURES

    blocks = []
    for name, paths in figures.items():
        written = [files.file(p) for p in paths]
        png = next((f for f in written if f.suffix == ".png"), None)
        others = tuple(f for f in written if f != png)
        caption = FIGURES.get(name, name)
        blocks.append(_Block("figure", text=caption, image=png, others=others))
    return blocks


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
