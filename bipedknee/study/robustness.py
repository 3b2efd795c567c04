"""The robustness run: the knee study repeated over the choices the seed leaves open.

Every verdict of the study rests on choices the seed does not fix (friction, the clearance
quartic, the motor template, the landing speed, the family of virtual constraints, the search,
the four-bar geometry). A :class:`Variant` is one such choice, declared once (:data:`VARIANTS`):
a name, the factor it belongs to, the gait options and/or robot arguments it changes from the
defaults, and why it is a defensible alternative. :func:`run_robustness` runs the study for every
variant, one factor at a time around the defaults, each into its own study folder
(``variants/NAME/`` inside the robustness folder), on one set of workers (local processes, an
``Executor``, a Dask ``Client`` or address), with one progress bar across all variants; then it
writes the verdict matrix (:mod:`.verdict_matrix`): ``matrix.json`` and the report.

A robustness folder resumes like a study folder: each variant's study resumes its own points, so
an interrupted run, rerun with the same arguments, goes on where it stopped and ends with the same
matrix. A variant that needs something this version does not have (a ``GaitOptions`` field, a
knee design folder) is declared but skipped, with its reason in the report.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import atomic_write_text, check_output_folder, describe_os_error, read_json
from ..exceptions import InvalidInput, OutputError, StudyError
from ..gait.options import GaitOptions
from .config import check_grid, speed_range
from .executors import check_scheduler, make_executor
from .folder import jsonable, read_manifest, recorded_runs, with_this_run
from .folder_lock import FolderLock
from .runner import run_study
from .variants import (
    BASELINE,
    DESIGN_VARIANT,
    VARIANTS,
    Variant,
    default_variants,
    design_variant,
)

if TYPE_CHECKING:  # pragma: no cover
    from .verdict_matrix import VerdictMatrix


@dataclass(frozen=True)
class RobustnessResult:
    """What a robustness run produced.

    Attributes:
        out: The robustness folder.
        variants: Every declared variant, in order.
        skipped: Name -> why it was not run.
        studies: Name -> the study result of each variant run (its folder ``variants/NAME``).
        matrix: The verdict matrix (None when the run was stopped by ``max_points``).
        report: Paths of report.md and report.html (empty if not written).
        figure: Files of the C_W ratio figure.
        wall_time: Duration of this run [s].
        computed: Points computed by this run over all variants.
    """

    out: Path
    variants: tuple[Variant, ...]
    skipped: Mapping[str, str]
    studies: Mapping[str, Any]
    matrix: VerdictMatrix | None
    report: tuple[Path, ...]
    figure: tuple[Path, ...]
    wall_time: float
    computed: int


#: Name of the lock file of a robustness folder (one run at a time writes it).
LOCK_FILE = "robustness.lock"

#: The manifest of a robustness folder: the variants, the shared set-up and the runs.
MANIFEST = "robustness.json"


def run_robustness(
    out: str | os.PathLike = "robustness",
    variants: Sequence[Variant] | None = None,
    robots: Sequence[str] = ("revolute", "fourbar"),
    speeds: Sequence[float] | None = None,
    workers: int | None = None,
    scheduler: str | Executor | Any | None = None,
    restarts: int = 2,
    sweeps: bool = True,
    probe: bool = False,
    design: str | os.PathLike | None = None,
    progress: bool = True,
    figures: bool = True,
    variant_reports: bool = False,
    max_points: int | None = None,
    **options: Any,
) -> RobustnessResult:
    """Run (or resume) the study under every variant and write the verdict matrix.

    Args:
        out: The robustness folder; each variant's study goes to ``out/variants/NAME``.
        variants: The variants, the baseline first (default: :func:`default_variants`, with the
            design's variant when ``design`` is given); names must be distinct.
        robots: Robot names (the claims compare ``revolute`` and ``fourbar``).
        speeds: Main speeds [m/s] (default 0.4 to 1.4 by 0.1).
        workers: Local worker processes shared by every variant (default: one per core);
            1 runs in this process.
        scheduler: A Dask scheduler address, a ``distributed.Client`` or a
            ``concurrent.futures.Executor`` to run on instead (not shut down here).
        restarts: Deterministic restarts per point.
        sweeps: Return sweeps in each variant's study.
        probe: Probe beyond the range in each study (the claims use the main range only).
        design: A knee design folder or JSON file of xacro arguments (see :func:`design_variant`).
        progress: One progress bar across all variants on stderr.
        figures: Write the C_W ratio figure (needs matplotlib) and the report.
        variant_reports: Also write each variant's own figures and study report (slower).
        max_points: Stop after computing this many points over all variants (for tests of
            interruption); the matrix and report are then not written.
        options: Gait options shared by every variant (each variant's changes apply on top).

    Returns:
        The result, with the verdict matrix.

    Raises:
        InvalidInput, UnknownParameter, RobotNotFound, StudyError: before anything is computed.
    """
    tic = time.perf_counter()
    variants = tuple(default_variants(design) if variants is None else variants)
    if not variants:
        raise InvalidInput("variants", variants, "at least one variant")
    for v in variants:
        if not isinstance(v, Variant):
            raise InvalidInput("variants", v, "Variant records (bipedknee.study.robustness)")
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise InvalidInput("variants", names, "distinct variant names")
    speeds = speed_range() if speeds is None else tuple(float(s) for s in speeds)
    check_grid(tuple(robots), speeds)  # as the study checks them, before anything is written
    check_scheduler(scheduler)
    if max_points is not None and (not isinstance(max_points, int) or max_points < 0):
        raise InvalidInput("max_points", max_points, "None or an integer >= 0")
    skipped = {v.name: why for v in variants if (why := v.unavailable()) is not None}
    for v in variants:  # every option checked before anything is written
        if v.name not in skipped:
            GaitOptions.from_kwargs(**{**options, **dict(v.options), "restarts": restarts})
    if not isinstance(out, (str, os.PathLike)):
        raise InvalidInput("out", out, "the path of the robustness folder (str or os.PathLike)")
    out = Path(out)
    try:
        check_output_folder(out)
    except OutputError as exc:
        raise StudyError(f"robustness folder {exc.reason}", out) from exc
    lock = FolderLock(out, LOCK_FILE, "robustness run")
    lock.acquire()
    try:
        return _run(
            out, variants, skipped, robots, speeds, workers, scheduler, restarts, sweeps, probe,
            progress, figures, variant_reports, max_points, options, tic,
        )  # fmt: skip
    except OSError as exc:
        raise StudyError(
            f"cannot write the robustness folder ({describe_os_error(exc)}); rerun the same "
            "command to resume",
            out,
        ) from exc
    finally:
        lock.release()


def _run(out, variants, skipped, robots, speeds, workers, scheduler, restarts, sweeps, probe,
         progress, figures, variant_reports, max_points, options, tic) -> RobustnessResult:  # fmt: skip
    setup = {
        "robots": list(robots),
        "speeds": list(speeds),
        "restarts": restarts,
        "sweeps": bool(sweeps),
        "probe": bool(probe),
        "options": jsonable(options),
    }
    _write_manifest(out, variants, skipped, setup, _read_manifest(out, variants, setup))
    (out / "variants").mkdir(exist_ok=True)
    to_run = [v for v in variants if v.name not in skipped]
    bar = _Progress(to_run, len(robots), len(speeds), sweeps, progress)
    if workers == 1 and scheduler is None:
        where: dict[str, Any] = {"workers": 1}
        shutdown = None
    else:  # one pool for every variant (its workers keep their robots and compiled kernels)
        if scheduler is None:
            _compile_kernels(bar)
        executor, shutdown = make_executor(workers, scheduler)
        where = {"scheduler": executor}
    studies: dict[str, Any] = {}
    computed = 0
    try:
        for v in to_run:
            budget = None if max_points is None else max_points - computed
            if budget is not None and budget <= 0:
                break
            bar.variant(v.name)
            result = run_study(
                robots=robots,
                speeds=speeds,
                out=out / "variants" / v.name,
                probe=probe,
                restarts=restarts,
                progress=bar.listener,
                figures=variant_reports,
                max_points=budget,
                sweeps=sweeps,
                robot_arguments=dict(v.robot_arguments) or None,
                free_limit=False,
                **where,
                **{**options, **dict(v.options)},
            )
            studies[v.name] = result
            computed += result.computed
            bar.variant_done()
        if shutdown is not None and (max_points is None or computed < max_points):
            from .backing import check_ahead, gait_paths  # the matrix's gaits, on the workers

            bar.write("robustness: checking the gaits (oracle)")
            for study in studies.values():
                check_ahead(where["scheduler"], gait_paths(study.out, study.rows))
    except BaseException:
        bar.close()
        if shutdown is not None:
            shutdown(True)  # the points under way end now: they are computed again on resume
        raise
    if shutdown is not None:
        shutdown(False)
    bar.close()
    matrix, report, figure = None, (), ()
    if max_points is None or computed < max_points:
        matrix, report, figure = _write_outputs(out, variants, skipped, studies, setup, figures)
    return RobustnessResult(
        out,
        tuple(variants),
        dict(skipped),
        studies,
        matrix,
        tuple(report),
        tuple(figure),
        time.perf_counter() - tic,
        computed,
    )


def _compile_kernels(bar: _Progress) -> None:
    """Fill a cold kernel cache here once, before the workers start (as the study does)."""
    from ..gait.compilation import compile_kernels
    from ..gait.kernels import _jit

    if not _jit.cache_is_complete():
        bar.write("robustness: compiling the evaluation kernels (once per machine)")
        compile_kernels()


def _write_outputs(out, variants, skipped, studies, setup, figures):
    """The verdict matrix (``matrix.json``), the C_W ratio figure and the report, of the rows
    whose gaits back them (:func:`~.backing.backed_rows`: a variant's row whose gait fails the
    oracle is not reported, and the report says so)."""
    from .._io import inside
    from ..gait.result import Gait
    from .backing import backed_rows
    from .claims import evaluate_claims
    from .verdict_matrix import cw_ratio_figure, verdict_matrix, write_robustness_report

    claims, tables, unbacked = {}, {}, []
    for v in variants:
        if v.name not in studies:
            continue
        study = studies[v.name]
        rows, notes = backed_rows(study.out, study.rows)
        for note in notes:
            print(f"bipedknee: variant {v.name}: {note}", file=sys.stderr, flush=True)
        unbacked += [f"{v.name}: {note}" for note in notes]
        gaits = {}
        for robot in ("revolute", "fourbar"):
            good = [
                r
                for r in rows
                if r["robot"] == robot
                and r["status"] == "ok"
                and r["feasible"]
                and not r.get("probe")
            ]
            if good:
                near = min(good, key=lambda r: abs(float(r["speed"]) - 1.0))
                gaits[robot] = Gait.load(inside(study.out, near["gait_file"], "gait_file"))
        claims[v.name] = evaluate_claims(rows, gaits=gaits)
        tables[v.name] = rows
    if not claims:
        return None, (), ()
    descriptions = {v.name: v.changes(short=True) for v in variants}
    matrix = verdict_matrix(claims, descriptions)
    atomic_write_text(out / "matrix.json", json.dumps(matrix.to_dict(), indent=1))
    if not figures:
        return matrix, (), ()
    figure, missing = [], None
    try:
        figure = cw_ratio_figure(tables, {v.name: v.factor for v in variants}, out / "figures")
    except ImportError:
        from .report import PLOTS_EXTRA

        missing = f"No figure: matplotlib is not installed ({PLOTS_EXTRA} adds it)."
    rows = []
    for v in variants:
        report = out / "variants" / v.name / "report.md"
        rows.append(
            {
                "name": v.name,
                "factor": v.factor,
                "changes": v.changes(),
                "reason": v.reason,
                "status": "run" if v.name in studies else f"skipped: {skipped.get(v.name, '')}",
                "report": f"variants/{v.name}/report.md" if report.is_file() else "",
            }
        )
    checked = sum(r.get("status") == "ok" for t in tables.values() for r in t)
    report = write_robustness_report(
        out, matrix, rows, setup, figure, missing, checked=checked, unbacked=unbacked
    )
    return matrix, report, figure


def _variant_record(v: Variant, skipped: Mapping[str, str]) -> dict[str, Any]:
    return {
        "name": v.name,
        "factor": v.factor,
        "options": jsonable(dict(v.options)),
        "robot_arguments": jsonable({k: dict(a) for k, a in v.robot_arguments.items()}),
        "reason": v.reason,
        "skipped": skipped.get(v.name),
    }


def _read_manifest(out: Path, variants, setup) -> dict[str, Any] | None:
    """The folder's ``robustness.json`` (None for a new folder or an unreadable one).

    Raises:
        StudyError: The folder holds a run with other shared options or restarts, or a variant
            of the same name that changes something else.
    """
    try:
        old = read_manifest(out, MANIFEST)
        held, declared = old["setup"], {v["name"]: v for v in old["variants"]}
        if not isinstance(held, dict) or not all(isinstance(v, dict) for v in declared.values()):
            raise TypeError("not a robustness manifest")
    except (OSError, ValueError, KeyError, TypeError):
        return None
    for key in ("options", "restarts"):
        if held.get(key) != setup[key]:
            raise StudyError(
                f"the folder holds a robustness run with other {key} ({held.get(key)}, not "
                f"{setup[key]}); use another --out folder",
                out,
            )
    for v in variants:
        mine, theirs = _variant_record(v, {}), declared.get(v.name)
        if theirs is not None and any(
            mine[k] != theirs.get(k) for k in ("options", "robot_arguments")
        ):
            raise StudyError(
                f"variant {v.name} of this folder changes {theirs.get('options')} "
                f"{theirs.get('robot_arguments') or ''}, not {mine['options']} "
                f"{mine['robot_arguments'] or ''}; rename it or use another --out folder",
                out,
            )
    return old


def _write_manifest(out: Path, variants, skipped, setup, old: Mapping[str, Any] | None) -> None:
    """``robustness.json``: the declared variants, which are skipped and why, the shared set-up,
    and the runs over the folder (software and date, the last :data:`~.folder.MAX_RECORDED_RUNS`)."""
    record = {
        "format": "bipedknee-robustness/1",
        "setup": setup,
        "variants": [_variant_record(v, skipped) for v in variants],
        "runs": with_this_run(recorded_runs(old)),
    }
    atomic_write_text(out / MANIFEST, json.dumps(record, indent=1))


class _Progress:
    """One bar across every variant: the points and sweep re-solves of all their studies.

    The total is fixed from the start (per variant, its chains' points and its sweeps' budget,
    as the study counts them); a variant whose study finds more (speeds of an earlier run in its
    folder) corrects it when its count arrives, and one that settles fewer (sweeps it did not
    need) is topped up when it ends.
    """

    def __init__(self, variants, robots: int, speeds: int, sweeps: bool, enabled: bool):
        self.per_variant = robots * speeds + (robots * 2 * max(speeds - 1, 0) if sweeps else 0)
        self.names = [v.name for v in variants]
        self.enabled = bool(enabled)
        self.expected = self.per_variant
        self.done_in_variant = 0
        self.index = 0
        self.bar = None
        if self.enabled and self.names:
            from .progress import progress_bar

            self.bar = progress_bar(
                total=self.per_variant * len(self.names), unit="point", desc="robustness"
            )

    def write(self, text: str) -> None:
        if self.enabled:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)

    def variant(self, name: str) -> None:
        self.index += 1
        self.expected, self.done_in_variant = self.per_variant, 0
        if self.bar is not None:
            self.bar.set_description(
                f"robustness {self.index}/{len(self.names)}: {name}", refresh=True
            )

    def listener(self, event: str, count: int) -> None:
        if event == "total":
            if count != self.expected and self.bar is not None:
                self.bar.total += count - self.expected
                self.bar.refresh()
            self.expected = count
            return
        self.done_in_variant += count
        if self.bar is not None:
            self.bar.update(count)

    def variant_done(self) -> None:
        rest = self.expected - self.done_in_variant
        if rest > 0 and self.bar is not None:
            self.bar.update(rest)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def read_matrix(out: str | os.PathLike) -> dict[str, Any]:
    """The verdict matrix of a robustness folder (``matrix.json``).

    Raises:
        StudyError: The file is missing, unreadable or not a JSON object.
    """
    try:
        data = read_json(Path(out) / "matrix.json")
    except (OSError, ValueError) as exc:
        raise StudyError(f"matrix.json is unreadable ({exc})", Path(out)) from None
    if not isinstance(data, dict):
        raise StudyError("matrix.json is not a JSON object", Path(out))
    return data


__all__ = [
    "BASELINE",
    "DESIGN_VARIANT",
    "RobustnessResult",
    "VARIANTS",
    "Variant",
    "default_variants",
    "design_variant",
    "read_matrix",
    "run_robustness",
]
