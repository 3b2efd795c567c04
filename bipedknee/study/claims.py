"""The seed's claims, checked against the computed gaits.

:func:`evaluate_claims` turns a study's table rows (and the gaits at 1 m/s) into one
:class:`Claim` per statement of the seed's section V and conclusion, each with a computed verdict
and the numbers behind it. Claims compare the two robots at the main-range speeds (``probe``
false) where both have a gait with ``status == "ok"`` and ``feasible`` true; speeds are matched
after rounding to 1e-6 m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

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
    rows: Sequence[Mapping[str, Any]],
    gaits: Mapping[str, Any] | None = None,
    family: str | None = None,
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
        family: ``"free"`` when the rows are free-trajectory gaits: the ``stability`` claim is
            then untested, its evidence saying that delta is not defined for free gaits
            (:data:`NOT_DEFINED`) rather than that the gaits are missing. ``None``: ``"free"``
            when every gait given is a free gait (``gait.family``), else the virtual family.

    Returns:
        The seven claims, in the order above.
    """
    table = _main_points(rows)
    if family is None:
        families = {getattr(g, "family", None) for g in (gaits or {}).values()}
        family = "free" if families == {"free"} else "virtual"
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
        _stability(table, family),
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


#: The stability claim's evidence for free-trajectory gaits.
NOT_DEFINED = (
    "not defined for free gaits: delta of eq. (29) is the impact's momentum ratio on the hybrid "
    "zero dynamics of virtual constraints, which a free-trajectory gait has not, so no delta is "
    "reported for it; its stability is the table's floquet_max instead, the largest Floquet "
    "multiplier of its closed loop under the tracking controller with the gains its gait file "
    "records (bipedknee.floquet_multipliers): another quantity, which depends on the "
    "controller, so this claim on delta is not tested on it"
)

_STABILITY = (
    "The four-bar knee decreases the orbital stability: its criterion delta (eq. 29) is "
    "higher at every walking speed (Fig. 5)."
)


def _stability(table: Mapping[str, Mapping[float, Mapping[str, Any]]], family: str) -> Claim:
    """Fig. 5 on delta; untested, and said so, for free-trajectory gaits."""
    if family == "free":
        return Claim("stability", _STABILITY, "untested", NOT_DEFINED, {"n_common": 0})
    return _compare(
        table, "stability", _STABILITY, "delta", "", lambda r: _number(r, "delta"),
        lower=False, fmt=".4f",
    )  # fmt: skip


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
