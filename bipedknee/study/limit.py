"""The seed's claims at the free-trajectory limit, beside the seed's cubic, in a study's report.

The study's verdicts are computed inside one family of gaits (the seed's cubic by default); the
convergence run (:mod:`.convergence`) showed that family far from the best gait the robots can
walk under the same constraints. :func:`run_limit` finds, at a few speeds
(:data:`LIMIT_SPEEDS`), the free-trajectory gaits of the study's robots (direct collocation,
``family="free"``, :mod:`bipedknee.gait.free`) and, when a knee design folder's best design is
given, those of the best design's four-bar beside the single axis; :func:`limit_sets` computes
the claims on them (:func:`~.claims.evaluate_claims`) beside the cubic's at the same speeds, and
the study's report shows both, claim by claim, with what changes at the limit.

Each set is a study of its own inside the study folder (``limit/free``; for the best design
``limit/design_free`` and, for its cubic verdicts, ``limit/design_cubic``), run by
:func:`~.runner.run_study` without probes and without return sweeps (the default speeds are 0.4
m/s apart: a neighbour carried that far is a poor start, and every free gait already starts from
the virtual-constraint gait at its own speed, which bounds it), so it resumes like any study and
has its own report. Every number comes from its rows through :func:`~.backing.backed_rows`: a
gait that fails :meth:`Gait.check <bipedknee.gait.result.Gait.check>` is left out with its reason.

Why it is an option (``bipedknee study --free-limit``) and not the default: a free gait takes
about 25-240 s on one core today (IPOPT, ``docs/performance.md``), so the limit's six gaits of the
reconstruction (two robots at three speeds) take minutes, against about 12 s for the whole
default study of the cubic family.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._io import inside, read_json
from .._validation import speed_key
from ..exceptions import BipedKneeError, InvalidInput
from .claims import NOT_DEFINED, Claim, evaluate_claims

#: Speeds of the limit by default [m/s]: the low end, the middle and the high end of the main
#: range, the convergence run's (:data:`~.convergence.DEFAULT_SPEEDS`).
LIMIT_SPEEDS = (0.6, 1.0, 1.4)

#: Folder of the limit's studies inside the study folder.
LIMIT_FOLDER = "limit"

#: The sets of the limit: name -> (free study folder, cubic study folder or None when the main
#: study's own rows give the cubic verdicts), inside :data:`LIMIT_FOLDER`.
SETS = {
    "reconstruction": ("free", None),
    "best design": ("design_free", "design_cubic"),
}

#: Most speeds of the limit (each is two free gaits, minutes each).
MAX_LIMIT_SPEEDS = 16

_DIGITS = 6


@dataclass(frozen=True)
class LimitSet:
    """The claims of one robot set at the free-trajectory limit, beside the cubic's.

    Attributes:
        name: ``"reconstruction"`` or ``"best design"``.
        speeds: The limit's speeds [m/s].
        cubic: The claims on the study's family at those speeds (the main study's rows for the
            reconstruction, ``limit/design_cubic`` for the best design).
        free: The claims on the free-trajectory gaits at those speeds.
        folder: The free gaits' study folder, relative to the study folder.
        unbacked: Rows left out because their gaits fail the oracle, one line each.
        checked: Free-gait files behind the numbers (each passes ``Gait.check``).
        family: The family of the cubic column's gaits (``"cubic"`` or ``"Bezier degree M"``).
    """

    name: str
    speeds: tuple[float, ...]
    cubic: tuple[Claim, ...]
    free: tuple[Claim, ...]
    folder: str
    unbacked: tuple[str, ...] = ()
    checked: int = 0
    family: str = "cubic"
    costs: Mapping[str, Mapping[float, tuple[float, float]]] = field(default_factory=dict)

    def changed(self) -> list[str]:
        """The claims whose verdict differs at the limit (keys); a claim not defined for free
        gaits (delta, :data:`~.claims.NOT_DEFINED`) has no verdict there to differ."""
        cubic = {c.key: c.verdict for c in self.cubic}
        return [c.key for c in self.free if cubic.get(c.key) != c.verdict and defined(c)]


def defined(claim: Claim) -> bool:
    """Whether a claim of free gaits has a verdict (the stability claim has none: delta is not
    defined for free gaits)."""
    return claim.evidence != NOT_DEFINED


def limit_speeds(speeds: Sequence[float] | None) -> tuple[float, ...]:
    """The limit's speeds, checked: :data:`LIMIT_SPEEDS` for ``None`` or an empty list.

    Raises:
        InvalidInput: Not distinct positive finite speeds, or more than
            :data:`MAX_LIMIT_SPEEDS`.
    """
    if speeds is None or (not isinstance(speeds, str) and len(speeds) == 0):
        return LIMIT_SPEEDS
    try:
        values = tuple(sorted({speed_key(s) for s in speeds}))
    except (TypeError, ValueError):
        raise InvalidInput("limit_speeds", speeds, "walking speeds [m/s]") from None
    if not all(math.isfinite(s) and s > 0 for s in values) or len(values) > MAX_LIMIT_SPEEDS:
        raise InvalidInput(
            "limit_speeds", speeds, f"1 to {MAX_LIMIT_SPEEDS} distinct speeds > 0 [m/s]"
        )
    return values


def check_limit(
    speeds: Sequence[float] | None, design: str | os.PathLike | None
) -> tuple[float, ...]:
    """The limit's arguments, checked before anything is computed: its speeds
    (:func:`limit_speeds`), the design folder's best design, and the ``free`` extra.

    Raises:
        InvalidInput: Bad speeds.
        StudyError: A design folder without a readable ``best_design.json``.
        ImportError: cyipopt is not installed (with the install hint).
    """
    from ..gait.free import _cyipopt

    speeds = limit_speeds(speeds)
    if design is not None:
        from .design import read_best_design

        read_best_design(design)
    _cyipopt()
    return speeds


def free_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The limit's gait options: the study's, with ``family="free"``."""
    return {**dict(options), "family": "free"}


def run_limit(
    out: str | os.PathLike,
    robots: Sequence[str],
    speeds: Sequence[float] | None,
    options: Mapping[str, Any],
    restarts: int,
    robot_arguments: Mapping[str, Mapping[str, Any]] | None = None,
    design: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Any = True,
) -> dict[str, Any]:
    """Find (or resume) the free-trajectory gaits of a study's robots at the limit's speeds.

    Args:
        out: The study folder (the limit's studies go into its ``limit/``).
        robots: The study's robots.
        speeds: The limit's speeds [m/s] (``None``: :data:`LIMIT_SPEEDS`).
        options: The study's gait options (the limit adds ``family="free"``).
        restarts: The study's restarts (of the virtual-constraint search each free gait starts
            from).
        robot_arguments: The study's robot arguments (the reconstruction's set uses them).
        design: A knee design folder whose ``best_design.json`` gives the best design's set
            (its four-bar beside the single axis, or its single axis beside the four-bar for a
            single-axis search, :func:`designed_robot`), or ``None``.
        workers, scheduler, progress: As for :func:`~.runner.run_study`.

    Returns:
        Set name -> its free study's :class:`~.runner.StudyResult`.
    """
    from .runner import run_study

    speeds = limit_speeds(speeds)
    root = Path(out) / LIMIT_FOLDER
    common = dict(workers=workers, scheduler=scheduler, probe=False, restarts=restarts,
                  progress=progress, sweeps=False)  # fmt: skip
    results = {}
    results["reconstruction"] = run_study(
        robots=robots, speeds=speeds, out=root / SETS["reconstruction"][0],
        robot_arguments=robot_arguments or None, **common, **free_options(options),
    )  # fmt: skip
    if design is not None:
        from .design import read_best_design

        knee = designed_robot(design)
        arguments = {**dict(robot_arguments or {}), knee: read_best_design(design)}
        free_folder, cubic_folder = SETS["best design"]
        for folder, gait_options in ((cubic_folder, dict(options)),
                                     (free_folder, free_options(options))):  # fmt: skip
            results_set = run_study(
                robots=robots, speeds=speeds, out=root / folder, robot_arguments=arguments,
                **common, **gait_options,
            )  # fmt: skip
            if folder == free_folder:
                results["best design"] = results_set
    return results


def designed_robot(design: str | os.PathLike) -> str:
    """The robot whose knee a design folder designed: ``"revolute"`` for a single-axis search
    (its ``design.json`` says so), else ``"fourbar"``."""
    try:
        config = read_json(inside(Path(design), "design.json", "design.json"))["config"]
        knee = config["space"].get("knee")
    except (OSError, ValueError, KeyError, TypeError, AttributeError, InvalidInput):
        knee = None
    return "revolute" if knee == "revolute" else "fourbar"


def _speed(value: Any) -> float:
    return round(float(value), _DIGITS)


def _family_name(options: Mapping[str, Any]) -> str:
    degree = int(options.get("bezier_degree", 3) or 3)
    return "cubic" if degree == 3 else f"Bezier degree {degree}"


def _study_rows(folder: Path, options: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    """A limit study's rows when its folder holds a study of these options (else None)."""
    from .runner import read_table

    try:
        manifest = read_json(inside(folder, "study.json", "study.json"))
        held = manifest["config"]["options"]
        rows = read_table(folder)
    except (OSError, ValueError, KeyError, TypeError, InvalidInput, BipedKneeError):
        return None
    as_held = json.loads(json.dumps(dict(options), default=str))  # (tuples become lists)
    if not isinstance(held, Mapping) or dict(held) != as_held:
        return None
    return rows


def _gaits_near_one(folder: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Robot -> its reported gait nearest 1 m/s (for the template claim)."""
    from ..gait.result import Gait

    gaits = {}
    for robot in {str(r["robot"]) for r in rows}:
        mine = [r for r in rows if r["robot"] == robot and r["status"] == "ok" and r["feasible"]]
        if mine:
            nearest = min(mine, key=lambda r: abs(float(r["speed"]) - 1.0))
            try:
                gaits[robot] = Gait.load(inside(folder, nearest["gait_file"], "gait_file"))
            except BipedKneeError:
                continue
    return gaits


def _at(rows: Sequence[Mapping[str, Any]], speeds: Sequence[float]) -> list[dict[str, Any]]:
    wanted = {_speed(s) for s in speeds}
    return [dict(r, probe=False) for r in rows if _speed(r["speed"]) in wanted]


def limit_sets(
    out: str | os.PathLike,
    rows: Sequence[Mapping[str, Any]],
    options: Mapping[str, Any],
    gaits: Mapping[str, Any] | None = None,
) -> list[LimitSet]:
    """The limit's claims beside the study's, for every set the study folder holds.

    Args:
        out: The study folder.
        rows: The study's rows as its report states them (backed by the oracle).
        options: The study's gait options (a limit folder of other options is not read).
        gaits: The study's gaits near 1 m/s by robot (the cubic template claim of the
            reconstruction; ``None``: loaded from the rows at the limit's speeds).

    Returns:
        One :class:`LimitSet` per set with free gaits (none when the study is itself of the
        free family, or has no ``limit/``).
    """
    from .backing import backed_rows

    out = Path(out)
    if options.get("family") == "free" or not (out / LIMIT_FOLDER).is_dir():
        return []
    sets = []
    for name, (free_folder, cubic_folder) in SETS.items():
        folder = out / LIMIT_FOLDER / free_folder
        free_rows = _study_rows(folder, free_options(options))
        if free_rows is None:
            continue
        free_rows, unbacked = backed_rows(folder, free_rows)
        speeds = tuple(sorted({_speed(r["speed"]) for r in free_rows}))
        if cubic_folder is None:
            cubic_rows, cubic_folder_path, cubic_gaits = list(rows), out, gaits
        else:
            cubic_folder_path = out / LIMIT_FOLDER / cubic_folder
            cubic_rows = _study_rows(cubic_folder_path, options)
            if cubic_rows is None:
                continue
            cubic_rows, more = backed_rows(cubic_folder_path, cubic_rows)
            unbacked = [*unbacked, *more]
            cubic_gaits = None
        cubic_rows = _at(cubic_rows, speeds)
        if cubic_gaits is None or any(
            _speed(getattr(g, "speed", math.nan)) not in speeds for g in cubic_gaits.values()
        ):
            cubic_gaits = _gaits_near_one(cubic_folder_path, cubic_rows)
        free_gaits = _gaits_near_one(folder, free_rows)
        costs: dict[str, dict[float, tuple[float, float]]] = {}
        for r in free_rows:
            if r["status"] == "ok" and r["feasible"]:
                match = [c for c in cubic_rows if c["robot"] == r["robot"]
                         and _speed(c["speed"]) == _speed(r["speed"]) and c["status"] == "ok"
                         and c["feasible"]]  # fmt: skip
                if match:
                    costs.setdefault(str(r["robot"]), {})[_speed(r["speed"])] = (
                        float(match[0]["cost"]),
                        float(r["cost"]),
                    )
        sets.append(
            LimitSet(
                name=name,
                speeds=speeds,
                cubic=tuple(evaluate_claims(cubic_rows, gaits=cubic_gaits)),
                free=tuple(evaluate_claims(free_rows, gaits=free_gaits, family="free")),
                folder=f"{LIMIT_FOLDER}/{free_folder}",
                unbacked=tuple(unbacked),
                checked=sum(1 for r in free_rows if r.get("status") == "ok"),
                family=_family_name(options),
                costs=costs,
            )
        )
    return sets


def limit_blocks(sets: Sequence[LimitSet]) -> list[Any]:
    """The study report's section on the claims at the free-trajectory limit (see
    :func:`~.report.write_report`): per set, what changes, the claims side by side and the C_W
    of both families."""
    from .report import _Block

    blocks = [_Block("h2", "At the free-trajectory limit")]
    for s in sets:
        speeds = ", ".join(f"{v:g}" for v in s.speeds) + " m/s"
        changed = s.changed()
        decided = sum(defined(c) for c in s.free)
        verb = "changes" if len(changed) == 1 else "change"
        said = (
            f"{len(changed)} of the {decided} verdicts defined for free gaits {verb} at the limit "
            f"({', '.join(changed)})"
            if changed
            else f"none of the {decided} verdicts defined for free gaits changes at the limit"
        )
        text = (
            f"The {s.name}: the seed's claims on the free-trajectory gaits (direct collocation, "
            "the joint trajectories and torques free under the same constraints; each free "
            f"gait's C_W carries its torque-rate term, so it bounds the limit from above) at "
            f"{speeds}, beside the same claims on the study's {s.family} gaits at those speeds: "
            f"{said}. A claim whose verdict changes depends on the family of gaits, not only on "
            f"the knee. Free gaits: {s.folder}/ ({s.checked} gait file"
            f"{'s' if s.checked != 1 else ''}, each passing Gait.check)."
        )
        if s.unbacked:
            text += f" Not reported ({len(s.unbacked)}): " + "; ".join(s.unbacked) + "."
        blocks.append(_Block("p", text))
        cubic = {c.key: c for c in s.cubic}
        rows = []
        for c in s.free:
            before = cubic.get(c.key)
            verdict = before.verdict if before is not None else "-"
            if not defined(c):
                change = "not defined for free gaits"
            else:
                change = "same" if verdict == c.verdict else f"changes: {verdict} to {c.verdict}"
            rows.append((c.key, verdict, c.verdict, change, c.evidence))
        blocks.append(
            _Block(
                "table",
                header=(
                    "Claim",
                    f"Verdict, {s.family}",
                    "Verdict, free",
                    "At the limit",
                    "Evidence, free gaits",
                ),
                rows=tuple(rows),
            )  # fmt: skip
        )
        cost_rows = [
            (robot, f"{v:.2f}", f"{pair[0]:.2f}", f"{pair[1]:.2f}",
             f"{100 * (pair[0] / pair[1] - 1):+.1f} %", f"{100 * (1 - pair[1] / pair[0]):.1f} %")
            for robot, by in sorted(s.costs.items())
            for v, pair in sorted(by.items())
        ]  # fmt: skip
        if cost_rows:
            blocks.append(
                _Block(
                    "table",
                    header=(
                        "Robot",
                        "Speed [m/s]",
                        f"C_W {s.family} [J/m]",
                        "C_W free [J/m]",
                        f"{s.family} above free",
                        f"free saves on {s.family}",
                    ),
                    rows=tuple(cost_rows),
                )  # fmt: skip
            )
    return blocks
