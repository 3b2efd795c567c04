"""The seed's claims at the free-trajectory limit, beside the seed's cubic, in a study's report.

The study's verdicts are computed inside one family of gaits (the seed's cubic by default); the
convergence run (:mod:`.convergence`) showed that family far from the best gait the robots can
walk under the same constraints. :func:`run_limit` finds, at a few speeds
(:data:`LIMIT_SPEEDS`), the free-trajectory gaits of the study's robots (direct collocation,
``family="free"``, :mod:`bipedknee.gait.free`) and those of the best design
(:class:`LimitDesign`: by default the shipped best four-bar of the default design search,
:mod:`.shipped_design`; or a design folder's best design) beside the other robot;
:func:`limit_sets` computes the claims on them (:func:`~.claims.evaluate_claims`) beside the
cubic's at the same speeds, and the study's report shows both, claim by claim, with what changes
at the limit.

Each set is a study of its own inside the study folder (``limit/free`` for the study's robots;
for the best design ``limit/design_KEY/cubic`` and ``limit/design_KEY/free`` of its designed
robot alone, KEY a digest of its arguments, and ``limit/design.json`` naming it), run by
:func:`~.runner.run_study` without probes and without return sweeps (the default speeds are 0.4
m/s apart: a neighbour carried that far is a poor start, and every free gait already starts from
the virtual-constraint gait at its own speed, which bounds it), so it resumes like any study and
has its own report. The best design's set takes the other robot's gaits from the study's own
sets (the same robot under the same options: the same gaits), so it costs one robot's gaits, not
two. Every number comes from its rows through :func:`~.backing.backed_rows`: a gait that fails
:meth:`Gait.check <bipedknee.gait.result.Gait.check>` is left out with its reason.

The limit is part of the default study (:func:`~.runner.run_study`'s ``free_limit=True``,
``bipedknee study``; ``free_limit=False``, ``--no-free-limit``, leaves it out). It needs the
``free`` extra (cyipopt): without it the default study skips the limit, says so on stderr and in
its report, with the install command (:data:`FREE_EXTRA`); a limit asked for explicitly (its
speeds or its design given) fails before anything is computed instead. It costs minutes: a free
gait takes about 25-240 s on one core (IPOPT, ``docs/performance.md``), nine of them by default
(two robots and the best design at three speeds), against about 12 s for the cubic study.
"""

from __future__ import annotations

import hashlib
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
from .claims import NOT_DEFINED, VERDICTS, Claim, evaluate_claims

#: The verdict of a claim with nothing to test it on (the last of :data:`~.claims.VERDICTS`).
UNTESTED = VERDICTS[-1]

#: Speeds of the limit by default [m/s]: the low end, the middle and the high end of the main
#: range, the convergence run's (:data:`~.convergence.DEFAULT_SPEEDS`).
LIMIT_SPEEDS = (0.6, 1.0, 1.4)

#: Folder of the limit's studies inside the study folder.
LIMIT_FOLDER = "limit"

#: Folder of the free gaits of the study's own robots, inside :data:`LIMIT_FOLDER`.
FREE_FOLDER = "free"

#: File inside :data:`LIMIT_FOLDER` naming the best design of the limit (:class:`LimitDesign`).
DESIGN_FILE = "design.json"

#: Format of :data:`DESIGN_FILE`.
DESIGN_FORMAT = "bipedknee-limit-design/1"

#: The install command of the ``free`` extra (cyipopt), which the limit needs.
FREE_EXTRA = 'pip install "bipedknee[free]"'

#: Most speeds of the limit (each is two free gaits, minutes each).
MAX_LIMIT_SPEEDS = 16

_DIGITS = 6


@dataclass(frozen=True)
class LimitDesign:
    """The best design of the limit's second set: one robot's xacro arguments.

    Attributes:
        knee: The robot designed (``"fourbar"``, or ``"revolute"`` for a single-axis search).
        arguments: Its xacro arguments (``load_biped(knee, **arguments)``).
        source: Where it comes from, for the report (the shipped file or the design folder).
    """

    knee: str
    arguments: Mapping[str, float]
    source: str

    @property
    def key(self) -> str:
        """The folder of its studies inside :data:`LIMIT_FOLDER`: ``design_`` and 12 hex digits
        of the SHA-256 of its knee and arguments (another design, another folder: a study folder
        holds one set of robot arguments)."""
        text = json.dumps({"knee": self.knee, "arguments": dict(self.arguments)}, sort_keys=True)
        return "design_" + hashlib.sha256(text.encode()).hexdigest()[:12]

    def to_dict(self) -> dict[str, Any]:
        """The record of :data:`DESIGN_FILE`."""
        return {"format": DESIGN_FORMAT, "knee": self.knee, "arguments": dict(self.arguments),
                "source": self.source, "folder": self.key}  # fmt: skip


@dataclass(frozen=True)
class LimitPlan:
    """What a study's limit computes, decided before anything is computed (:func:`check_limit`).

    Attributes:
        speeds: The limit's speeds [m/s].
        design: The best design's set (None: the study's robots only).
        skipped: Why the limit is not computed (the ``free`` extra missing), or None.
    """

    speeds: tuple[float, ...]
    design: LimitDesign | None = None
    skipped: str | None = None


@dataclass(frozen=True)
class LimitSet:
    """The claims of one robot set at the free-trajectory limit, beside the cubic's.

    Attributes:
        name: ``"reconstruction"`` or ``"best design"``.
        speeds: The limit's speeds [m/s].
        cubic: The claims on the study's family at those speeds (the main study's rows for the
            reconstruction; for the best design, its designed robot's from
            ``limit/design_KEY/cubic`` and the other robot's from the main study).
        free: The claims on the free-trajectory gaits at those speeds.
        folder: The free gaits' study folder, relative to the study folder.
        unbacked: Rows left out because their gaits fail the oracle, one line each.
        checked: Free-gait files behind the numbers (each passes ``Gait.check``).
        family: The family of the cubic column's gaits (``"cubic"`` or ``"Bezier degree M"``).
        costs: Robot -> speed -> (C_W of the study's family, C_W free) [J/m].
        design: The best design of the set (None for the reconstruction).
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
    design: LimitDesign | None = None

    def changed(self) -> list[str]:
        """The claims whose verdict differs at the limit (keys); a claim not defined for free
        gaits (delta, :data:`~.claims.NOT_DEFINED`) or untested on them (no free gaits to test
        it on) has no verdict there to differ."""
        cubic = {c.key: c.verdict for c in self.cubic}
        return [c.key for c in self.free if cubic.get(c.key) != c.verdict and decided(c)]


def defined(claim: Claim) -> bool:
    """Whether a claim of free gaits has a verdict (the stability claim has none: delta is not
    defined for free gaits)."""
    return claim.evidence != NOT_DEFINED


def decided(claim: Claim) -> bool:
    """Whether a claim of free gaits is defined for them and was tested on them (not
    ``"untested"``: e.g. no free gait of a robot passed its check)."""
    return defined(claim) and claim.verdict != UNTESTED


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


def limit_design(design: str | os.PathLike | None) -> LimitDesign:
    """The best design of the limit: a design folder's ``best_design.json`` (its knee from its
    ``design.json``, :func:`designed_robot`), or for ``None`` the shipped best four-bar of the
    default design search (:func:`~.shipped_design.shipped_design`).

    Raises:
        StudyError: A design folder without a readable ``best_design.json``, or a shipped file
            that is not a design.
    """
    if design is None:
        from .shipped_design import SHIPPED_FILE, shipped_design

        shipped = shipped_design()
        command = shipped.provenance.get("command", "bipedknee design")
        return LimitDesign(
            shipped.knee,
            dict(shipped.arguments),
            f"the best {shipped.knee} of the default design search ({command}), shipped as "
            f"bipedknee/study/{SHIPPED_FILE}",
        )
    from .design import read_best_design

    knee = designed_robot(design)
    return LimitDesign(knee, read_best_design(design), f"the best design of {os.fspath(design)}")


def check_limit(
    speeds: Sequence[float] | None,
    design: str | os.PathLike | None,
    robots: Sequence[str] = ("revolute", "fourbar"),
    required: bool = True,
) -> LimitPlan:
    """The limit's arguments, checked before anything is computed: its speeds
    (:func:`limit_speeds`), its best design (:func:`limit_design`; none when the study has not
    its robot), and the ``free`` extra.

    Args:
        speeds: The limit's speeds [m/s] (``None`` or empty: :data:`LIMIT_SPEEDS`).
        design: A design folder, or ``None`` for the shipped best four-bar.
        robots: The study's robots.
        required: Raise when cyipopt is missing (a limit asked for); False: a plan that says why
            the limit is skipped (the default study's limit).

    Raises:
        InvalidInput: Bad speeds.
        StudyError: A design folder without a readable ``best_design.json``.
        ImportError: cyipopt is not installed (with the install hint), when ``required``.
    """
    from ..gait.free import _cyipopt

    speeds = limit_speeds(speeds)
    best = limit_design(design)
    if best.knee not in robots:
        best = None
    try:
        _cyipopt()
    except ImportError as exc:
        if required:
            raise
        return LimitPlan(speeds, best, skipped=f"cyipopt is not installed ({exc})")
    return LimitPlan(speeds, best)


def free_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """The limit's gait options: the study's, with ``family="free"``."""
    return {**dict(options), "family": "free"}


def run_limit(
    out: str | os.PathLike,
    robots: Sequence[str],
    plan: LimitPlan,
    options: Mapping[str, Any],
    restarts: int,
    robot_arguments: Mapping[str, Mapping[str, Any]] | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Any = True,
) -> dict[str, Any]:
    """Find (or resume) the free-trajectory gaits of a study's robots at the limit's speeds.

    Args:
        out: The study folder (the limit's studies go into its ``limit/``).
        robots: The study's robots.
        plan: The limit's speeds and best design (:func:`check_limit`).
        options: The study's gait options (the limit adds ``family="free"``).
        restarts: The study's restarts (of the virtual-constraint search each free gait starts
            from).
        robot_arguments: The study's robot arguments (the reconstruction's set uses them).
        workers, scheduler, progress: As for :func:`~.runner.run_study`.

    Returns:
        Set name -> its free study's :class:`~.runner.StudyResult`.
    """
    from .._io import atomic_write_text
    from .runner import run_study

    root = Path(out) / LIMIT_FOLDER
    common = dict(workers=workers, scheduler=scheduler, probe=False, restarts=restarts,
                  progress=progress, sweeps=False, free_limit=False)  # fmt: skip
    results = {}
    results["reconstruction"] = run_study(
        robots=robots, speeds=plan.speeds, out=root / FREE_FOLDER,
        robot_arguments=robot_arguments or None, **common, **free_options(options),
    )  # fmt: skip
    design = plan.design
    if design is not None:
        # its robot alone: the other robot's gaits are the reconstruction's (same arguments)
        arguments = {design.knee: dict(design.arguments)}
        for name, gait_options in (("cubic", dict(options)), ("free", free_options(options))):
            result = run_study(
                robots=(design.knee,), speeds=plan.speeds, out=root / design.key / name,
                robot_arguments=arguments, **common, **gait_options,
            )  # fmt: skip
        results["best design"] = result
        atomic_write_text(root / DESIGN_FILE, json.dumps(design.to_dict(), indent=1))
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


def read_limit_design(out: str | os.PathLike) -> LimitDesign | None:
    """The best design a study folder's limit holds (:data:`DESIGN_FILE`), or None when it has
    none or the file is not such a record."""
    from .design_folder import is_xacro_arguments

    try:
        data = read_json(inside(Path(out) / LIMIT_FOLDER, DESIGN_FILE, DESIGN_FILE))
    except (OSError, ValueError, InvalidInput):
        return None
    if (
        not isinstance(data, dict)
        or data.get("format") != DESIGN_FORMAT
        or not isinstance(data.get("knee"), str)
        or not is_xacro_arguments(data.get("arguments"))
        or not isinstance(data.get("source"), str)
    ):
        return None
    return LimitDesign(data["knee"], dict(data["arguments"]), data["source"])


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


@dataclass
class _Part:
    """Rows of one set from one folder: the set's rows of some robots (backed by the oracle)."""

    folder: Path
    rows: list[dict[str, Any]]
    gaits: Mapping[str, Any] | None = None  # its gaits near 1 m/s, when known


def _free_part(folder: Path, options, robots=None) -> tuple[_Part, list[str]] | None:
    """A limit study's free rows (of ``robots``, None: all) backed by the oracle, or None."""
    from .backing import backed_rows

    rows = _study_rows(folder, free_options(options))
    if rows is None:
        return None
    rows = [r for r in rows if robots is None or r["robot"] in robots]
    rows, unbacked = backed_rows(folder, rows)
    return _Part(folder, rows), list(unbacked)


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
    root = out / LIMIT_FOLDER
    if options.get("family") == "free" or not root.is_dir():
        return []
    main = _Part(out, list(rows), gaits)
    sets = []
    own = _free_part(root / FREE_FOLDER, options)
    if own is not None:
        sets.append(
            _limit_set(
                "reconstruction", f"{LIMIT_FOLDER}/{FREE_FOLDER}", [own[0]], [main], own[1], options
            )
        )
    design = read_limit_design(out)
    if design is not None:
        folder = root / design.key
        mine = _free_part(folder / "free", options, {design.knee})
        cubic_rows = _study_rows(folder / "cubic", options)
        if mine is not None and cubic_rows is not None:
            cubic_rows = [r for r in cubic_rows if r["robot"] == design.knee]
            cubic_rows, more = backed_rows(folder / "cubic", cubic_rows)
            # the other robots' free gaits: the reconstruction's (their rows left out by the
            # oracle are told in the reconstruction's set)
            free_parts = [mine[0]]
            if own is not None:
                others = [r for r in own[0].rows if r["robot"] != design.knee]
                free_parts.append(_Part(own[0].folder, others))
            unbacked = [*mine[1], *more]
            main_others = _Part(out, [r for r in rows if r["robot"] != design.knee],
                                {k: g for k, g in (gaits or {}).items() if k != design.knee})  # fmt: skip
            cubic_parts = [_Part(folder / "cubic", cubic_rows), main_others]
            sets.append(
                _limit_set(
                    "best design",
                    f"{LIMIT_FOLDER}/{design.key}/free",
                    free_parts,
                    cubic_parts,
                    unbacked,
                    options,
                    design,
                )
            )
    return sets


def _limit_set(name, folder, free_parts, cubic_parts, unbacked, options, design=None) -> LimitSet:
    """One set's claims from its free rows and its cubic rows, each from its own folders
    (``folder``: the set's free study, relative to the study folder, for the report)."""
    free_rows = [r for p in free_parts for r in p.rows]
    speeds = tuple(sorted({_speed(r["speed"]) for r in free_rows}))
    cubic_rows: list[dict[str, Any]] = []
    cubic_gaits: dict[str, Any] = {}
    for part in cubic_parts:
        at = _at(part.rows, speeds)
        cubic_rows += at
        known = part.gaits
        if known is None or any(
            _speed(getattr(g, "speed", math.nan)) not in speeds for g in known.values()
        ):
            known = _gaits_near_one(part.folder, at)
        cubic_gaits.update(known)
    free_gaits: dict[str, Any] = {}
    for part in free_parts:
        free_gaits.update(_gaits_near_one(part.folder, part.rows))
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
    return LimitSet(
        name=name,
        speeds=speeds,
        cubic=tuple(evaluate_claims(cubic_rows, gaits=cubic_gaits)),
        free=tuple(evaluate_claims(free_rows, gaits=free_gaits, family="free")),
        folder=folder,
        unbacked=tuple(unbacked),
        checked=sum(1 for r in free_rows if r.get("status") == "ok"),
        family=_family_name(options),
        costs=costs,
        design=design,
    )


def skipped_text(why: str) -> str:
    """What the report and stderr say of a default limit that was not computed (``why``)."""
    return (
        f"The claims at the free-trajectory limit were skipped: {why}. The free extra adds "
        f"them: {FREE_EXTRA}, then run the study again over this folder (finished points are "
        "kept; the limit's free gaits take minutes)."
    )


def limit_blocks(sets: Sequence[LimitSet], skipped: str | None = None) -> list[Any]:
    """The study report's section on the claims at the free-trajectory limit (see
    :func:`~.report.write_report`): per set, what changes, the claims side by side and the C_W
    of both families; ``skipped``: why the limit was not computed in this run (shown first)."""
    from .report import _Block

    blocks = [_Block("h2", "At the free-trajectory limit")]
    if skipped is not None:
        blocks.append(_Block("p", skipped_text(skipped)))
    for s in sets:
        speeds = ", ".join(f"{v:g}" for v in s.speeds) + " m/s"
        changed = s.changed()
        tested = sum(decided(c) for c in s.free)
        verb = "changes" if len(changed) == 1 else "change"
        said = (
            f"{len(changed)} of the {tested} verdicts tested on free gaits {verb} at the limit "
            f"({', '.join(changed)})"
            if changed
            else f"none of the {tested} verdicts tested on free gaits changes at the limit"
        )
        who, others = f"The {s.name}", ""
        if s.design is not None:
            others = f" (its {s.design.knee}) and {LIMIT_FOLDER}/{FREE_FOLDER}/ (the others)"
            who += (
                f" ({s.design.source}; its {s.design.knee} beside the study's other robots, whose "
                f"gaits are those of the reconstruction's set)"
            )
        text = (
            f"{who}: the seed's claims on the free-trajectory gaits (direct collocation, "
            "the joint trajectories and torques free under the same constraints; each free "
            f"gait's C_W carries its torque-rate term, so it bounds the limit from above) at "
            f"{speeds}, beside the same claims on the study's {s.family} gaits at those speeds: "
            f"{said}. A claim whose verdict changes depends on the family of gaits, not only on "
            f"the knee. Free gaits: {s.folder}/{others} ({s.checked} gait file"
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
            elif not decided(c):
                change = "untested on free gaits"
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
