"""The fair verdict across gait families: is the four-bar's advantage the
linkage's, or the family's?

A comparison (:func:`~.compare.compare_designs`) answers best against best inside one gait
family: the seed's cubic, a richer Bezier family (``bezier_degree`` up to 8) or the
free-trajectory limit (``family="free"``, the designs found in another family re-evaluated
there). :func:`family_verdict` sets several comparisons' answers side by side: per family the
linkage's own gain C_W(best four-bar) / C_W(best single axis) and C_W(best four-bar) / C_W(axis
at the four-bar's ICR) over its speeds, at the speeds all of them share, and a paragraph that
says plainly whether an advantage of the four-bar exists in every family, in none, or only inside
some: an advantage that exists only inside one family is an artefact of that family, not of the
linkage. A family "has the advantage" when its mean gain is below ``1 - SAME_COST``
(:data:`~.compare.SAME_COST`, 0.1 %, the words not resting on optimiser noise); the speeds won and
lost are counted beside.

Comparison folders are data: :func:`read_comparison` reads their ``compare.json`` and
``comparison.json`` (inside the folder) and executes nothing.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._io import inside, read_json
from ..exceptions import InvalidInput, StudyError

#: The two gains of a comparison row: key -> the rival's words.
GAINS = {
    "gain_single_axis": "the best single axis",
    "gain_axis_at_icr": "the single axis at the four-bar's ICR",
}

#: Most comparisons set side by side.
MAX_FAMILIES = 16


def family_label(options: Mapping[str, Any]) -> str:
    """The gait family of a set of gait options, in words (``"the seed's cubic"``, ``"Bezier
    degree 8"``, ``"free trajectory (...)"``).

    Raises:
        InvalidInput, UnknownParameter: Not valid gait options.
    """
    from ..gait.options import GaitOptions

    if not isinstance(options, Mapping):
        raise InvalidInput("options", options, "a mapping of gait options")
    opts = GaitOptions.from_kwargs(**options)
    degree = (
        "the seed's cubic" if opts.bezier_degree == 3 else f"Bezier degree {opts.bezier_degree}"
    )
    if opts.family == "free":
        mesh = f"{opts.free_intervals} intervals"
        if opts.free_refine:
            mesh += f" refined up to {opts.free_max_intervals}"
        weight = f"torque-rate weight {opts.torque_rate_weight:g}"
        if opts.free_weight_continuation:
            weight += f" lowered towards {opts.free_min_torque_rate_weight:g}"
            if opts.free_refine:
                weight += " on each mesh" if opts.free_alternate else " on the first mesh"
        return f"free trajectory (direct collocation, {mesh}, {weight}, from {degree} gaits)"
    return degree


def searched_and_evaluated(searched: Mapping[str, Any], options: Mapping[str, Any]) -> str:
    """The sentence that says in which family the designs were searched and in which their gaits
    were computed."""
    found, used = family_label(searched), family_label(options)
    if dict(searched) == dict(options):
        return f"Designs searched and gaits compared at the same gait options: {found}."
    if found == used:
        return (
            f"Designs searched at {found}; gaits compared at other options of the same family "
            f"({dict(options)})."
        )
    return (
        f"Designs searched at {found}; their gaits re-evaluated at {used}. The designs were not "
        f"searched at {used}: each structure's best there may lie elsewhere."
    )


@dataclass(frozen=True)
class FamilyAnswer:
    """One comparison's answer, in its family.

    Attributes:
        folder: The comparison folder.
        searched: Gait options the designs were searched at.
        options: Gait options of the gaits compared.
        rows: The comparison's rows (speed, costs, ``gain_single_axis``, ``gain_axis_at_icr``).
    """

    folder: Path
    searched: Mapping[str, Any]
    options: Mapping[str, Any]
    rows: tuple[Mapping[str, float], ...]

    @classmethod
    def of(cls, folder, searched, options, rows) -> FamilyAnswer:
        return cls(Path(folder), dict(searched), dict(options), tuple(rows))

    @property
    def label(self) -> str:
        """The family of the gaits, and of the search when it differs."""
        used, found = family_label(self.options), family_label(self.searched)
        return used if used == found else f"{used}; designs searched at {found}"

    def gains(self, key: str) -> list[float]:
        return [float(r[key]) for r in self.rows]

    def counts(self, key: str) -> tuple[int, int]:
        """Speeds where the four-bar needs less energy than the rival, and more (beyond
        :data:`~.compare.SAME_COST`)."""
        from .compare import SAME_COST

        values = self.gains(key)
        return sum(v < 1 - SAME_COST for v in values), sum(v > 1 + SAME_COST for v in values)

    def mean(self, key: str) -> float:
        values = self.gains(key)
        return float(np.mean(values)) if values else math.nan

    def advantage(self, key: str) -> bool:
        """Whether the four-bar needs less energy than the rival on average over the speeds."""
        from .compare import SAME_COST

        return self.mean(key) < 1 - SAME_COST


def read_comparison(folder: str | os.PathLike) -> FamilyAnswer:
    """A finished comparison folder's answer (its ``compare.json`` and ``comparison.json``).

    Raises:
        InvalidInput: Not a path.
        StudyError: Not a finished comparison folder.
    """
    if not isinstance(folder, (str, os.PathLike)):
        raise InvalidInput("beside", folder, "the path of a comparison folder")
    path = Path(folder)
    try:
        record = read_json(inside(path, "compare.json", "compare.json"))
        rows = read_json(inside(path, "comparison.json", "comparison.json"))
    except (OSError, ValueError, InvalidInput) as exc:
        raise StudyError(
            f"not a finished comparison ({exc}): run bipedknee compare on it to the end", path
        ) from None
    good = (
        isinstance(record, dict)
        and isinstance(record.get("options"), dict)
        and isinstance(rows, list)
        and all(isinstance(r, dict) and {"speed", *GAINS} <= set(r) for r in rows)
    )
    if not good:
        raise StudyError("compare.json or comparison.json holds no comparison", path)
    try:
        for r in rows:
            if not all(math.isfinite(float(r[k])) for k in ("speed", *GAINS)):
                raise ValueError
    except (TypeError, ValueError):
        raise StudyError("comparison.json holds a gain that is not a number", path) from None
    searched = record.get("searched_options", record["options"])
    return FamilyAnswer.of(path, searched, record["options"], rows)


def _span(values: Sequence[float]) -> str:
    low, high = 100 * (min(values) - 1), 100 * (max(values) - 1)
    return (
        f"{low:+.2f} %" if math.isclose(low, high, abs_tol=5e-3) else f"{low:+.2f} to {high:+.2f} %"
    )


def _pct(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{100 * (value - 1):+.2f} %"


def _conclusion(answers: Sequence[FamilyAnswer], key: str, what: str) -> str:
    having = [a for a in answers if a.advantage(key)]
    if not having:
        return (
            f"In none of the {len(answers)} families does the best four-bar need less energy "
            f"than {what} on average: {what} walks on less energy whatever the family."
        )
    if len(having) == len(answers):
        return (
            f"In every one of the {len(answers)} families the best four-bar needs less energy "
            f"than {what} on average: that advantage does not depend on the family."
        )
    names = "; ".join(a.label for a in having)
    return (
        f"The best four-bar needs less energy than {what} on average only inside {names}, not "
        f"in the other {len(answers) - len(having)} famil"
        f"{'y' if len(answers) - len(having) == 1 else 'ies'}: an advantage that exists only "
        "there is an artefact of the family, not of the linkage."
    )


@dataclass(frozen=True)
class FamilyVerdict:
    """What :func:`family_verdict` produced.

    Attributes:
        answers: The comparisons, in the order given.
        speeds: The speeds every comparison has a row at [m/s].
        text: The paragraph that answers, in numbers, per family and across them.
    """

    answers: tuple[FamilyAnswer, ...]
    speeds: tuple[float, ...]
    text: str

    def blocks(self) -> list[Any]:
        """The report's blocks: the paragraph, a table per family, a table per shared speed."""
        from .report import _Block

        def summary(a: FamilyAnswer, key: str) -> str:
            if not a.rows:
                return "-"
            wins, losses = a.counts(key)
            return (
                f"{_span(a.gains(key))} (mean {_pct(a.mean(key))}; wins {wins}, loses {losses} "
                f"of {len(a.rows)})"
            )

        b: list[Any] = [_Block("p", self.text)]
        b.append(_Block("table", header=("gait family", "speeds [m/s]",
                                         "four-bar vs best single axis",
                                         "four-bar vs axis at its ICR"),
                        rows=tuple((a.label,
                                    f"{a.rows[0]['speed']:g}-{a.rows[-1]['speed']:g} "
                                    f"({len(a.rows)})" if a.rows else "-",
                                    summary(a, "gain_single_axis"),
                                    summary(a, "gain_axis_at_icr")) for a in self.answers)))  # fmt: skip
        if self.speeds:
            header = ("speed [m/s]", *(f"{a.label}: vs best single axis / vs axis at ICR"
                                       for a in self.answers))  # fmt: skip
            rows = []
            for s in self.speeds:
                cells = []
                for a in self.answers:
                    (r,) = [r for r in a.rows if round(float(r["speed"]), 6) == s]
                    cells.append(f"{_pct(r['gain_single_axis'])} / {_pct(r['gain_axis_at_icr'])}")
                rows.append((f"{s:g}", *cells))
            b.append(_Block("table", header=header, rows=tuple(rows)))
        return b


def family_verdict(answers: Sequence[FamilyAnswer | str | os.PathLike]) -> FamilyVerdict:
    """Set comparisons' answers side by side and say whether the four-bar's advantage exists in
    every family, in none or only inside some, see :mod:`bipedknee.study.family_verdict`.

    Args:
        answers: Comparisons (:class:`FamilyAnswer` or finished comparison folders), 1 to
            :data:`MAX_FAMILIES`.

    Returns:
        The verdict.

    Raises:
        InvalidInput: Not a sequence of comparisons.
        StudyError: A folder that is not a finished comparison.
    """
    if isinstance(answers, (str, os.PathLike)) or not isinstance(answers, Sequence):
        raise InvalidInput("answers", answers, "a sequence of comparisons")
    if not 0 < len(answers) <= MAX_FAMILIES:
        raise InvalidInput("answers", answers, f"1 to {MAX_FAMILIES} comparisons")
    answers = tuple(a if isinstance(a, FamilyAnswer) else read_comparison(a) for a in answers)
    shared = set.intersection(*({round(float(r["speed"]), 6) for r in a.rows} for a in answers))
    parts = []
    for a in answers:
        if not a.rows:
            parts.append(
                f"{a.label[0].upper()}{a.label[1:]}: no speed where all three robots walk."
            )
            continue
        wins, losses = a.counts("gain_single_axis")
        parts.append(
            f"{a.label[0].upper()}{a.label[1:]} ({len(a.rows)} speeds, {a.rows[0]['speed']:g}-{a.rows[-1]['speed']:g} "
            f"m/s): the best four-bar is {_span(a.gains('gain_single_axis'))} against the best "
            f"single axis (mean {_pct(a.mean('gain_single_axis'))}; it wins at {wins}, loses at "
            f"{losses}) and {_span(a.gains('gain_axis_at_icr'))} against the single axis at its "
            f"ICR (mean {_pct(a.mean('gain_axis_at_icr'))})."
        )
    walking = [a for a in answers if a.rows]
    if walking:
        parts.append(_conclusion(walking, "gain_single_axis", GAINS["gain_single_axis"]))
        parts.append(_conclusion(walking, "gain_axis_at_icr", GAINS["gain_axis_at_icr"]))
    return FamilyVerdict(answers, tuple(sorted(shared)), " ".join(parts))


__all__ = [
    "FamilyAnswer",
    "FamilyVerdict",
    "family_label",
    "family_verdict",
    "read_comparison",
    "searched_and_evaluated",
]
