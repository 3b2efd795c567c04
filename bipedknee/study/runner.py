"""The knee study: both robots over walking speed, resumable, on local processes or Dask.

Each (robot, speed) point is an optimisation (:func:`~bipedknee.gait.solve.optimize_gait`) warm-started
from its neighbour on the speed axis: the speeds of a robot form chains that start next to the
middle of the range and walk outwards, and a point is submitted when its predecessor is done. Every
finished point is written at once, atomically: its gait file (``gaits/``), its row (``rows/``) and
the whole table (``table.csv``, ``table.json``). A rerun of the same study skips finished points; a
point that fails is recorded with its reason and the study goes on.

A study folder is data that may come from elsewhere: every run checks each row (its schema, file
name and study, and the SHA-256 of its gait file, recorded in the row) and computes a corrupt,
foreign, truncated or missing point again, with one line saying so. Paths read from the folder
must lie inside it. ``study.json`` describes what the folder holds (every robot at every speed it
was asked for): a rerun extends that set, never narrows it, and the table and report cover every
row. ``study.lock`` keeps a second study out of a folder in use. The worker processes end with the
study, however it ends (:mod:`._lifetime`).

Beyond the main range the study probes where gaits stop existing (down to 0.2 and up to 2.0 m/s by
default), walking outwards from the range's ends until the first speed without a gait.

This module schedules the points (:func:`run_study`: chains of warm starts, then the return
sweeps, :mod:`.sweeps`); what a study computes and its manifest are in :mod:`.config`, its rows
and their checks in :mod:`.rows`, the worker in :mod:`.worker`, the progress bars in
:mod:`.progress`, and the folder's files in :mod:`.folder`.
"""

from __future__ import annotations

import json
import os
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from concurrent import futures
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, describe_os_error, inside, remove_temporary_files
from .._validation import speed_key
from ..exceptions import InvalidInput, StudyError
from ..gait.options import GaitOptions
from ..gait.result import Gait
from .config import (
    MAX_SPEEDS,
    StudyConfig,
    check_grid,
    check_robot_arguments,
    manifest_runs,
    merge_manifest,
    probe_speeds,
    speed_range,
    with_rows,
    write_manifest,
)
from .executors import check_scheduler, make_executor
from .folder import read_rows_file, remove_gait, save_gait, write_table
from .folder_lock import FolderLock, check_results_folder
from .progress import StudyProgress, sweep_budgets
from .rows import (
    COLUMNS,
    gait_parameters,
    global_record,
    load_study_rows,
    point_name,
    row_key,
    study_row_record,
)
from .sweeps import Sweeper
from .worker import solve_point


@dataclass
class _Chain:
    """Speeds of one robot walked in order, each warm-started from the previous success; the
    probe part (beyond the main range) stops at its first failure."""

    robot: str
    speeds: list[float]
    probes: list[bool]
    position: int = 0
    x0: list[float] | None = None

    def next_speed(self) -> float | None:
        return self.speeds[self.position] if self.position < len(self.speeds) else None

    @property
    def probe(self) -> bool:
        return self.probes[self.position]


@dataclass(frozen=True)
class StudyResult:
    """What a study produced.

    Attributes:
        out: Output folder.
        rows: Table rows (main range and probes), sorted by robot and speed.
        feasible_range: Per robot, (lowest, highest) speed with a gait, contiguous with the main
            range, or None when no point succeeded [m/s].
        figures: Figure files by name.
        report: Paths of report.md and report.html (empty if not written).
        wall_time: Duration of this run [s].
        computed: Points computed by this run (others were resumed from the folder).
        revisited: Points re-solved by the return sweeps in this run (see :mod:`.sweeps`).
        optimiser_time: Time spent optimising in this run, over all workers [s].
        notes: What this run found and repaired in the folder, one line each (a corrupt row or
            gait file computed again, a rewritten manifest, a stale lock taken over).
    """

    out: Path
    rows: list[dict[str, Any]]
    feasible_range: dict[str, tuple[float, float] | None]
    figures: dict[str, list[Path]]
    report: tuple[Path, ...]
    wall_time: float
    computed: int
    revisited: int = 0
    optimiser_time: float = 0.0
    notes: tuple[str, ...] = ()


#: Name of the lock file in a study folder: it holds the pid of the study writing the folder.
LOCK_FILE = "study.lock"


#: Sub-folders a study writes into.
SUBFOLDERS = ("gaits", "rows", "figures")


def run_study(
    robots: Sequence[str] = ("revolute", "fourbar"),
    speeds: Sequence[float] | None = None,
    out: str | os.PathLike = "results",
    workers: int | None = None,
    scheduler: str | Executor | Any | None = None,
    probe: bool = True,
    probe_min: float = 0.2,
    probe_max: float = 2.0,
    restarts: int = 2,
    progress: bool = True,
    figures: bool = True,
    max_points: int | None = None,
    sweeps: bool = True,
    robot_arguments: Mapping[str, Mapping[str, Any]] | None = None,
    free_limit: bool = True,
    limit_speeds: Sequence[float] | None = None,
    limit_design: str | os.PathLike | None = None,
    **options: Any,
) -> StudyResult:
    """Run (or resume) the knee study.

    Args:
        robots: Robot names.
        speeds: Main speeds [m/s] (default 0.4 to 1.4 by 0.1).
        out: Output folder.
        workers: Local worker processes (default: all cores); 1 runs in this process.
        scheduler: Where to run instead of local processes: the address ``tcp://HOST:PORT`` of
            a Dask distributed scheduler (connected to and closed again), a Dask
            ``distributed.Client``, or any ``concurrent.futures.Executor`` (e.g. a
            ``ThreadPoolExecutor``); a client or executor stays the caller's: it is not shut down.
        probe: Probe below and above the range for where gaits stop existing.
        probe_min: Lowest probe speed [m/s].
        probe_max: Highest probe speed [m/s].
        restarts: Deterministic restarts per point.
        progress: Show the progress on stderr: the phase, a bar of the points and one of the
            return sweeps, each with a total fixed from the start. A callable
            ``progress(event, count)`` is told instead (no bars): ``("total", n)`` once, the
            points and sweep re-solves the run can settle at most, then ``("point", k)`` and
            ``("sweep", k)`` as they settle (:func:`~bipedknee.study.robustness.run_robustness`
            counts them across its variants).
        figures: Write the figures (needs matplotlib, the ``plots`` extra) and the report (also
            without matplotlib) at the end.
        max_points: Stop after computing this many points (for tests of interruption).
        sweeps: After the chains, sweep each robot's gaits back along the speed axis, keeping
            cheaper gaits found from a neighbour's (see :mod:`.sweeps`).
        robot_arguments: Xacro arguments by robot name, e.g. ``{"fourbar": json.load(f)}`` with
            the best design of a knee design search (``best_design.json``); the robot keeps its
            name in the table and its gait files record the arguments. A folder holds one set.
        free_limit: Also find the free-trajectory gaits of the robots and of the best design
            at the limit's speeds, into ``limit/``, and report the claims on them beside the
            study's (:mod:`.limit`; needs the ``free`` extra, cyipopt; minutes). Without
            cyipopt a limit on its defaults is skipped (said on stderr, in the report and in
            the result's notes); False: no limit (what ``limit/`` holds is still reported).
            A study of the free family has no limit of its own.
        limit_speeds: The limit's speeds [m/s] (``None`` or ``()``: the default
            :data:`~.limit.LIMIT_SPEEDS`). Given, the limit is asked for: a missing cyipopt
            raises ImportError before anything is computed.
        limit_design: A knee design folder whose best design (``best_design.json``) is the
            limit's best design (``None``: the shipped best four-bar of the default design
            search, :mod:`.shipped_design`). Given, the limit is asked for, as above.
        options: Gait options (fields of :class:`~bipedknee.gait.options.GaitOptions`).

    Returns:
        The study result.

    Raises:
        InvalidInput, UnknownParameter, RobotNotFound, StudyError: before anything is written.
    """
    tic = time.perf_counter()
    robots = tuple(robots)
    speeds = speed_range() if speeds is None else tuple(float(s) for s in speeds)
    check_grid(robots, speeds)
    restarts = options.pop("restarts", restarts)
    GaitOptions.from_kwargs(**options)  # validate before writing anything
    check_scheduler(scheduler)
    if not isinstance(restarts, int) or restarts < 0:
        raise InvalidInput("restarts", restarts, "an integer >= 0")
    low, high = probe_speeds(speeds, probe_min, probe_max) if probe else ((), ())
    arguments = check_robot_arguments(robot_arguments, robots)
    limit = None
    if not isinstance(free_limit, bool):
        raise InvalidInput("free_limit", free_limit, "True or False")
    if free_limit:
        from .limit import check_limit

        asked = limit_speeds is not None or limit_design is not None
        limit = check_limit(limit_speeds, limit_design, robots, required=asked)
    elif limit_speeds is not None or limit_design is not None:
        which = "limit_speeds" if limit_speeds is not None else "limit_design"
        raise InvalidInput(which, limit_speeds if limit_speeds is not None else limit_design,
                           "None with free_limit=False")  # fmt: skip
    if options.get("family") == "free":
        limit = None  # a free study is its own limit
    config = StudyConfig(
        robots, speeds, low, high, dict(options), restarts, bool(sweeps), arguments
    )
    if not isinstance(out, (str, os.PathLike)):
        raise InvalidInput("out", out, "the path of the output folder (str or os.PathLike)")
    out = Path(out)
    check_results_folder(out, SUBFOLDERS, "study")
    lock = FolderLock(out, LOCK_FILE, "study")
    lock.acquire()
    try:
        skipped = None
        if limit is not None and limit.skipped is not None:
            from .limit import skipped_text

            skipped = limit.skipped
            print(f"bipedknee: {skipped_text(skipped)}", file=sys.stderr, flush=True)
        elif limit is not None and max_points is None:
            from .limit import run_limit  # studies of their own in limit/, before the report

            run_limit(out, robots, limit, options, restarts, robot_arguments, workers,
                      scheduler, progress)  # fmt: skip
        return _run_locked(
            out, config, lock, tic, workers, scheduler, progress, figures, max_points, skipped
        )
    except OSError as exc:  # a full disk, a folder made read-only meanwhile, ...
        where = f": {exc.filename}" if exc.filename else ""
        raise StudyError(
            f"cannot write the study folder ({describe_os_error(exc)}{where}); every point "
            "finished so far is kept: fix the cause and rerun the same command to resume",
            out,
        ) from exc
    finally:
        lock.release()


def _run_locked(
    out, config, lock, tic, workers, scheduler, progress, figures, max_points, limit_skipped=None
):
    """The study in a folder this process has locked (see :func:`run_study`; ``limit_skipped``:
    why the limit was not computed, for the report and the result's notes)."""
    sweeps = config.sweeps
    notes: list[str] = []
    if lock.stale is not None:
        notes.append(f"{LOCK_FILE}: left by process {lock.stale}, which has ended; taken over")
    config, manifest = merge_manifest(out, config, notes)
    for name in ("gaits", "rows"):
        (out / name).mkdir(exist_ok=True)
    for folder in (out, *(out / name for name in SUBFOLDERS)):
        if folder.is_dir():  # what a killed run was writing (this process holds the lock)
            remove_temporary_files(folder)
    done = load_study_rows(out, config.digest(), notes, config.robot_arguments)
    config = with_rows(config, done)
    main = {speed_key(v) for v in config.speeds}
    for (_, speed), row in done.items():  # a probe of an earlier run may lie in today's range
        row["probe"] = speed_key(speed) not in main
    write_manifest(out, config, manifest)
    for note in notes:
        print(f"bipedknee: {note}", file=sys.stderr, flush=True)
    digest = config.digest()
    chain_robots: set[str] = set()  # robots whose chains computed a point in this run
    chains = make_chains(config)
    bar = StudyProgress(
        sum(len(c.speeds) for c in chains), sweep_budgets(done, chains) if sweeps else {}, progress
    )
    if scheduler is None or isinstance(
        scheduler, (futures.ProcessPoolExecutor, futures.ThreadPoolExecutor)
    ):
        # workers on this machine: a cold kernel cache is filled here once (announced by one log
        # line), not by every worker at the same time; a filled one is not even loaded
        from ..gait.compilation import compile_kernels
        from ..gait.kernels import _jit

        if not _jit.cache_is_complete():
            bar.phase("compiling the evaluation kernels (once per machine)")
            compile_kernels()
    bar.phase("starting workers")
    executor, shutdown = make_executor(workers, scheduler)
    computed, failures, optimiser_time = 0, 0, 0.0
    pending: dict[Future, _Chain] = {}
    try:

        def advance(chain: _Chain, submit: bool = True) -> None:
            """Walk a chain over its finished points, then submit its next point (if submit)."""
            nonlocal failures
            while (speed := chain.next_speed()) is not None:
                key = (chain.robot, speed)
                if key not in done:
                    if not submit:
                        return
                    if max_points is not None and computed + len(pending) >= max_points:
                        return
                    fut = executor.submit(
                        solve_point,
                        chain.robot,
                        speed,
                        config.options,
                        config.restarts,
                        chain.x0,
                        config.robot_arguments.get(chain.robot),
                    )
                    pending[fut] = chain
                    return
                row = done[key]
                bar.point()
                failures += row["status"] != "ok"
                was_probe = chain.probe
                chain.position += 1
                if row["status"] == "ok":
                    chain.x0 = gait_parameters(out, row) or chain.x0
                elif was_probe:
                    bar.point(len(chain.speeds) - chain.position, skipped=True)
                    chain.position = len(chain.speeds)

        def record(robot: str, speed: float, result: dict[str, Any], gait_file: str) -> None:
            """Write a finished point: its gait file, then its row, then the table."""
            row = result["row"]
            row["speed"] = speed
            if result["gait"] is not None:
                row["gait_file"] = gait_file
                row["gait_sha256"] = save_gait(out, gait_file, result["gait"])
            atomic_write_text(
                out / "rows" / f"{point_name(robot, speed)}.json",
                json.dumps(study_row_record(row, digest)),
            )
            done[(robot, speed)] = row
            write_table(out, sorted(done.values(), key=row_key), COLUMNS)

        def submit(robot: str, speed: float, x0: list[float] | None) -> Future:
            # a global search's point already knows where its global starts end: the sweep
            # takes them from its gait instead of running them again (same result)
            reuse = None
            if config.options.get("search") == "global":
                reuse = global_record(out, done.get((robot, speed)))
            return executor.submit(
                solve_point,
                robot,
                speed,
                config.options,
                0,
                x0,
                config.robot_arguments.get(robot),
                reuse,
            )

        def replace(robot: str, speed: float, result: dict[str, Any], label: str) -> None:
            old = done[(robot, speed)]
            result["row"]["probe"] = old["probe"]
            gait_file = f"gaits/{point_name(robot, speed)}.{label}.json"
            record(robot, speed, result, gait_file)
            if old.get("gait_file") and old["gait_file"] != gait_file:
                remove_gait(out, old["gait_file"])  # the row points elsewhere now

        sweeper = Sweeper(
            done, out, submit, lambda row: gait_parameters(out, row), replace, progress=bar.sweep
        )
        swept: set[str] = set()

        def sweep_finished_robots(submit: bool = True) -> list[str]:
            """Start (or only plan) the sweeps of the robots whose chains are done."""
            planned = []
            for robot in config.robots:
                mine = [c for c in chains if c.robot == robot]
                if sweeps and robot not in swept and all(c.next_speed() is None for c in mine):
                    swept.add(robot)
                    # points computed by the chains in this run (a repaired or a new point)
                    # have not been swept: the robot's sweeps start over
                    fresh = robot in chain_robots
                    if sweeper.plan(robot, bar.sweep_budget(robot), fresh=fresh):
                        planned.append(robot)
                        if submit:
                            sweeper.run(robot)
            if bar.started and not any(c.next_speed() is not None for c in chains):
                bar.phase("sweeps")
            return planned

        # what the folder holds already counts as done, before the clock of the ETA starts
        for chain in chains:
            advance(chain, submit=False)
        resumed_sweeps = sweep_finished_robots(submit=False)
        bar.start("solving" if any(c.next_speed() is not None for c in chains) else "sweeps")
        for chain in chains:
            advance(chain)
        for robot in resumed_sweeps:
            sweeper.run(robot)
        while pending or sweeper.pending:
            finished, _ = wait([*pending, *sweeper.pending], return_when=FIRST_COMPLETED)
            for fut in finished:
                if fut in sweeper.pending:
                    sweeper.handle(fut)
                    continue
                chain = pending.pop(fut)
                result = fut.result()
                row = result["row"]
                row["probe"] = chain.probe
                speed = chain.next_speed()
                record(chain.robot, speed, result, row["gait_file"])
                chain_robots.add(chain.robot)
                computed += 1
                optimiser_time += float(row["wall_time"])
                failures += row["status"] != "ok"
                bar.point(failures=failures)
                was_probe = chain.probe
                chain.position += 1
                if row["status"] == "ok":
                    chain.x0 = result["parameters"]
                elif was_probe:  # gaits stop existing here: no need to probe further out
                    bar.point(len(chain.speeds) - chain.position, skipped=True)
                    chain.position = len(chain.speeds)
                advance(chain)
                sweep_finished_robots()
        revisited = sweeper.solved
        optimiser_time += sweeper.seconds
        if figures and max_points is None:  # the report's gaits, on the workers (see .backing)
            from .backing import check_ahead, gait_paths

            bar.phase("checking the gaits (oracle)")
            check_ahead(executor, gait_paths(out, done.values()))
    except BaseException:
        bar.close()
        shutdown(True)  # the points under way end now: they are computed again on resume
        raise
    shutdown(False)
    try:
        rows = sorted(done.values(), key=row_key)
        write_table(out, rows, COLUMNS)
        ranges = feasible_ranges(rows, config)
        figure_files: dict[str, list[Path]] = {}
        report: tuple[Path, ...] = ()
        if figures and max_points is None:
            figure_files, report = _write_outputs(
                out, rows, config, ranges, bar.phase, limit_skipped
            )
    finally:
        bar.close()
    wall = time.perf_counter() - tic
    return StudyResult(
        out,
        rows,
        ranges,
        figure_files,
        report,
        wall,
        computed,
        revisited,
        optimiser_time,
        (*notes, *([f"free-trajectory limit skipped: {limit_skipped}"] if limit_skipped else [])),
    )


def make_chains(config: StudyConfig) -> list[_Chain]:
    """Two chains per robot, from the speed nearest 1 m/s upwards and downwards, each continued
    by its probes."""
    chains = []
    speeds = list(config.speeds)
    middle = min(range(len(speeds)), key=lambda i: abs(speeds[i] - 1.0))
    for robot in config.robots:
        up = speeds[middle:]
        down = speeds[:middle][::-1]
        high, low = list(config.probe_high), list(config.probe_low)
        chains.append(_Chain(robot, up + high, [False] * len(up) + [True] * len(high)))
        if down or low:
            chains.append(_Chain(robot, down + low, [False] * len(down) + [True] * len(low)))
    return chains


def read_table(out: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a study's ``table.json`` (None for missing numbers).

    Raises:
        StudyError: The file is missing, unreadable, or not a JSON array of objects.
    """
    return read_rows_file(Path(out), "table.json")


def feasible_ranges(
    rows: Sequence[Mapping[str, Any]], config: StudyConfig
) -> dict[str, tuple[float, float] | None]:
    """Per robot, the contiguous range of speeds with a feasible gait around the main range."""
    ranges: dict[str, tuple[float, float] | None] = {}
    for robot in config.robots:
        ok = {
            speed_key(r["speed"])
            for r in rows
            if r["robot"] == robot and r["status"] == "ok" and r["feasible"]
        }
        if not ok:
            ranges[robot] = None
            continue
        grid = sorted(set(config.probe_low) | set(config.speeds) | set(config.probe_high))
        grid = [speed_key(v) for v in grid]
        best = None
        i = 0
        while i < len(grid):  # the longest run of consecutive feasible speeds
            if grid[i] in ok:
                j = i
                while j + 1 < len(grid) and grid[j + 1] in ok:
                    j += 1
                if best is None or (j - i) > (best[1] - best[0]):
                    best = (i, j)
                i = j + 1
            else:
                i += 1
        ranges[robot] = (grid[best[0]], grid[best[1]])
    return ranges


def _write_outputs(
    out: Path, rows, config: StudyConfig, ranges, phase=lambda name: None, limit_skipped=None
):
    """Figures (when matplotlib is installed) and the report, of the rows whose gaits back them
    (:func:`~.backing.backed_rows`: a row whose gait fails the oracle is not reported;
    ``limit_skipped``: why the limit was not computed, said in its section)."""
    from .backing import backed_rows
    from .claims import evaluate_claims
    from .figures import make_figures
    from .report import PLOTS_EXTRA, write_report

    phase("checking the gaits (oracle)")
    rows, unbacked = backed_rows(out, rows)
    for note in unbacked:
        print(f"bipedknee: {note}", file=sys.stderr, flush=True)
    ranges = feasible_ranges(rows, config)
    gaits = {}
    for robot in config.robots:
        candidates = [
            r for r in rows if r["robot"] == robot and r["status"] == "ok" and r["feasible"]
        ]
        if candidates:
            nearest = min(candidates, key=lambda r: abs(float(r["speed"]) - 1.0))
            gaits[robot] = Gait.load(inside(out, nearest["gait_file"], "gait_file"))
    phase("figures")
    missing = None
    try:
        figures = make_figures(rows, gaits, out / "figures")
    except ImportError as exc:  # matplotlib missing: the report is written without figures
        figures = {}
        missing = (
            "No figures: matplotlib is not installed. The plots extra adds them: "
            f"{PLOTS_EXTRA}, then run the study again over this folder (finished points are "
            "kept, the figures and this report are written anew)."
        )
        warnings.warn(f"figures skipped, report written without them: {exc}", stacklevel=3)
    phase("report")
    claims = evaluate_claims(rows, gaits=gaits)
    setup = config.to_dict()
    setup["gait_options"] = GaitOptions.from_kwargs(
        **config.options, restarts=config.restarts
    ).to_dict()  # the restarts the points ran with
    runs = manifest_runs(out)
    run = runs[-1] if runs else None
    from .limit import limit_sets

    limit = limit_sets(out, rows, config.options, gaits)  # what limit/ holds, if anything
    report = write_report(
        out, rows, setup, figures, claims, ranges, run=run, runs=runs, missing_figures=missing,
        unbacked=unbacked, limit=limit, limit_skipped=limit_skipped,
    )  # fmt: skip
    return figures, tuple(report)


__all__ = [
    "COLUMNS",
    "LOCK_FILE",
    "MAX_SPEEDS",
    "StudyConfig",
    "StudyResult",
    "point_name",
    "read_table",
    "run_study",
    "solve_point",
    "speed_range",
]
