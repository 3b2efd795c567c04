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
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import sys
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from concurrent import futures
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import (
    MAX_TABLE_BYTES,
    atomic_write_text,
    describe_os_error,
    file_sha256,
    inside,
    read_json,
    remove_temporary_files,
)
from .._validation import is_finite_number
from ..exceptions import (
    BipedKneeError,
    GaitNotFound,
    InvalidInput,
    RobotMismatch,
    RobotNotFound,
    StudyError,
)
from ..gait.options import GaitOptions
from ..gait.result import ACTUATORS, Gait
from ..gait.warm_start import warm_start
from ..model.description import robot_names
from .executors import InlineExecutor as _InlineExecutor  # noqa: F401 (the study's names)
from .executors import check_scheduler as _check_scheduler
from .executors import make_executor as _executor
from .folder_lock import FolderLock, check_results_folder
from .sweeps import Sweeper

#: Columns of ``table.csv``, in order.
COLUMNS = (
    "robot",
    "speed",
    "status",
    "reason",
    "probe",
    "start",
    "feasible",
    "cost",
    "delta",
    "step_length",
    "period",
    *(f"psi_{a}" for a in ACTUATORS),
    *(f"energy_{a}" for a in ACTUATORS),
    "delta_h",
    "impulse_norm",
    "max_torque",
    *(f"max_torque_{a}" for a in ACTUATORS),
    "max_violation",
    "wall_time",
    "gait_file",
)


@dataclass(frozen=True)
class StudyConfig:
    """What a study computes.

    Attributes:
        robots: Robot names.
        speeds: Main walking speeds [m/s], increasing.
        probe_low: Probe speeds below the range, walked downwards [m/s].
        probe_high: Probe speeds above the range, walked upwards [m/s].
        options: Gait options (``GaitOptions`` fields) shared by every point.
        restarts: Further starts per point after the first (the default guess after a warm start,
            then deterministic perturbations), stopping early once two agree (see
            :attr:`~bipedknee.gait.options.GaitOptions.restart_tolerance`).
        sweeps: Return sweeps after the chains (not part of the digest: sweeping a folder again
            only keeps cheaper gaits).
        robot_arguments: Xacro arguments of a robot by its name (e.g. a four-bar design's
            pivots, ``bipedknee study --fourbar-args FILE``); a robot not named here is built on
            its defaults. Part of the digest when not empty.
    """

    robots: tuple[str, ...]
    speeds: tuple[float, ...]
    probe_low: tuple[float, ...] = ()
    probe_high: tuple[float, ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)
    restarts: int = 2
    sweeps: bool = True
    robot_arguments: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "robots": list(self.robots),
            "speeds": list(self.speeds),
            "probe_low": list(self.probe_low),
            "probe_high": list(self.probe_high),
            "options": dict(self.options),
            "restarts": self.restarts,
            "sweeps": self.sweeps,
            "robot_arguments": {r: dict(a) for r, a in self.robot_arguments.items()},
        }

    def digest(self) -> str:
        """Hash identifying the computation (the folder can only resume the same study)."""
        record: dict[str, Any] = {"options": dict(self.options), "restarts": self.restarts}
        if self.robot_arguments:  # absent from the default study's digest: its folders resume
            record["robot_arguments"] = {r: dict(a) for r, a in self.robot_arguments.items()}
        text = json.dumps(record, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


#: Most main speeds of a study: a point costs 0.1-1 s per robot and about 50 kB of files, so 1000
#: speeds (1 mm/s steps over 1 m/s) are already an hour and 100 MB; ``--speed-step 1e-9`` asked
#: for a billion points and exhausted memory before computing one.
MAX_SPEEDS = 1000


def speed_range(start: float = 0.4, stop: float = 1.4, step: float = 0.1) -> tuple[float, ...]:
    """Speeds from start to stop inclusive by step [m/s], rounded to 1e-9.

    Raises:
        InvalidInput: A non-positive or non-finite bound or step, stop < start, or more than
            :data:`MAX_SPEEDS` speeds.
    """
    for name, value in (("speed_min", start), ("speed_max", stop), ("speed_step", step)):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise InvalidInput(name, value, "a finite number [m/s]")
    if start <= 0:
        raise InvalidInput("speed_min", start, "a speed > 0 [m/s]")
    if step <= 0:
        raise InvalidInput("speed_step", step, "a step > 0 [m/s]")
    if stop < start:
        raise InvalidInput(
            "speed range", (start, stop), "speed_max >= speed_min (a non-empty range)"
        )
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > MAX_SPEEDS:
        raise InvalidInput(
            "speed_step",
            step,
            f"a step giving at most {MAX_SPEEDS} speeds from {start:g} to {stop:g} m/s "
            f"(this one gives {count}; MAX_SPEEDS)",
        )
    return tuple(round(start + k * step, 9) for k in range(count))


def point_name(robot: str, speed: float) -> str:
    """File stem of a point: ``fourbar_v1.000``."""
    return f"{robot}_v{speed:.3f}"


# ---------------------------------------------------------------------------------------- worker
_THREAD = threading.local()


def _biped(robot: str, arguments: Mapping[str, Any] | None = None):
    """The robot (with its xacro arguments), loaded once per worker thread
    (:func:`bipedknee.model.biped.shared_biped`: a Biped holds Pinocchio scratch data, which
    threads of one process, a Dask worker with several threads, must not share)."""
    from ..model.biped import shared_biped

    return shared_biped(robot, arguments)


def solve_point(
    robot: str,
    speed: float,
    options: Mapping[str, Any],
    restarts: int,
    x0: Sequence[float] | None,
    arguments: Mapping[str, Any] | None = None,
    reuse: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Optimise one point (runs in a worker process). Never raises for an infeasible point.

    Args:
        robot: Robot name.
        speed: Walking speed [m/s].
        options: Gait options.
        restarts: Restarts after the first start.
        x0: Warm start (what :func:`~bipedknee.gait.warm_start.warm_start` hands on: a
            virtual-constraint gait's parameters, a free gait's record) or None.
        arguments: Xacro arguments of the robot (None: its defaults).
        reuse: The global search record of the point's own gait (a sweep re-solving a point of
            a global search), see :func:`bipedknee.gait.solve.optimize_gait`.

    Returns:
        ``{"row": ..., "gait": gait dict or None, "parameters": the gait's warm start or
        None}``.
    """
    from ..gait.solve import optimize_gait

    tic = time.perf_counter()
    try:
        # optimize_gait runs BLAS on one thread (bipedknee._blas)
        gait = optimize_gait(
            _biped(robot, arguments),
            speed,
            x0=x0 if x0 is None or isinstance(x0, Mapping) else np.asarray(x0),
            reuse=reuse,
            restarts=restarts,
            **options,
        )
    except GaitNotFound as exc:
        return {
            "row": _failed_row(robot, speed, exc.reason, time.perf_counter() - tic),
            "gait": None,
            "parameters": None,
        }
    except BipedKneeError as exc:
        return {
            "row": _failed_row(
                robot, speed, f"{type(exc).__name__}: {exc}", time.perf_counter() - tic
            ),
            "gait": None,
            "parameters": None,
        }
    row = gait_row(gait, robot, speed, time.perf_counter() - tic)
    return {
        "row": row,
        "gait": gait.to_dict(),
        "parameters": warm_start(gait),
    }


def gait_row(gait: Gait, robot: str, speed: float, wall_time: float) -> dict[str, Any]:
    """The table row of a gait."""
    row: dict[str, Any] = {
        "robot": robot,
        "speed": speed,
        "status": "ok",
        "reason": "",
        "probe": False,
        "start": gait.metrics.get("start", ""),
        "feasible": gait.is_feasible(),
        "cost": gait.cost,
        "delta": gait.delta,
        "step_length": gait.step_length,
        "period": gait.period,
        "delta_h": gait.delta_h,
        "impulse_norm": gait.impulse_norm,
        "max_torque": max(gait.metrics["max_torque"].values()),
        "max_violation": gait.max_violation(),
        "wall_time": wall_time,
        "gait_file": f"gaits/{point_name(robot, speed)}.json",
    }
    for a in ACTUATORS:
        row[f"psi_{a}"] = gait.psi[a]
        row[f"energy_{a}"] = gait.energies[a]
        row[f"max_torque_{a}"] = gait.metrics["max_torque"][a]
    return row


def _failed_row(robot: str, speed: float, reason: str, wall_time: float) -> dict[str, Any]:
    row = {c: float("nan") for c in COLUMNS}
    row.update(
        robot=robot,
        speed=speed,
        status="failed",
        reason=reason,
        probe=False,
        start="",
        feasible=False,
        wall_time=wall_time,
        gait_file="",
    )
    return row


# ---------------------------------------------------------------------------------------- runner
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


def _FolderLock(out: Path) -> FolderLock:  # noqa: N802 (the study's lock, by its old name)
    return FolderLock(out, LOCK_FILE, "study")


#: Sub-folders a study writes into.
SUBFOLDERS = ("gaits", "rows", "figures")


def _check_output(out: Path) -> None:
    """Create the output folder and check that it takes files, before anything is computed."""
    check_results_folder(out, SUBFOLDERS, "study")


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
        limit_speeds: Also find the free-trajectory gaits at these speeds [m/s] (``()``: the
            default :data:`~.limit.LIMIT_SPEEDS`; ``None``: not), into ``limit/``, and report
            the claims on them beside the study's (:mod:`.limit`; needs the ``free`` extra).
        limit_design: A knee design folder: the limit also for its best design's four-bar
            beside the single axis (with ``limit_speeds``).
        options: Gait options (fields of :class:`~bipedknee.gait.options.GaitOptions`).

    Returns:
        The study result.

    Raises:
        InvalidInput, UnknownParameter, RobotNotFound, StudyError: before anything is written.
    """
    tic = time.perf_counter()
    robots = tuple(robots)
    if not robots:
        raise InvalidInput("robots", robots, "at least one robot name")
    for robot in robots:
        if robot not in robot_names():
            raise RobotNotFound(robot, robot_names())
    speeds = speed_range() if speeds is None else tuple(float(s) for s in speeds)
    if not speeds:
        raise InvalidInput("speeds", speeds, "a non-empty list of speeds [m/s]")
    if len(speeds) > MAX_SPEEDS:
        raise InvalidInput("speeds", speeds, f"at most {MAX_SPEEDS} speeds (MAX_SPEEDS)")
    for s in speeds:
        if not math.isfinite(s) or s <= 0:
            raise InvalidInput("speed", s, "speeds > 0 [m/s]")
    if list(speeds) != sorted(set(speeds)):
        raise InvalidInput("speeds", speeds, "increasing, distinct speeds [m/s]")
    restarts = options.pop("restarts", restarts)
    GaitOptions.from_kwargs(**options)  # validate before writing anything
    _check_scheduler(scheduler)
    if not isinstance(restarts, int) or restarts < 0:
        raise InvalidInput("restarts", restarts, "an integer >= 0")
    step = speeds[1] - speeds[0] if len(speeds) > 1 else 0.1
    low = (
        tuple(
            round(speeds[0] - k * step, 9)
            for k in range(1, 100)
            if speeds[0] - k * step >= probe_min - 1e-9
        )
        if probe
        else ()
    )
    high = (
        tuple(
            round(speeds[-1] + k * step, 9)
            for k in range(1, 100)
            if speeds[-1] + k * step <= probe_max + 1e-9
        )
        if probe
        else ()
    )
    arguments = _robot_arguments(robot_arguments, robots)
    if limit_speeds is not None:
        from .limit import check_limit

        limit_speeds = check_limit(limit_speeds, limit_design)
    elif limit_design is not None:
        raise InvalidInput("limit_design", limit_design, "None without limit_speeds")
    config = StudyConfig(
        robots, speeds, low, high, dict(options), restarts, bool(sweeps), arguments
    )
    if not isinstance(out, (str, os.PathLike)):
        raise InvalidInput("out", out, "the path of the output folder (str or os.PathLike)")
    out = Path(out)
    _check_output(out)
    lock = _FolderLock(out)
    lock.acquire()
    try:
        if limit_speeds is not None and max_points is None and options.get("family") != "free":
            from .limit import run_limit  # studies of their own in limit/, before the report

            run_limit(out, robots, limit_speeds, options, restarts, robot_arguments,
                      limit_design, workers, scheduler, progress)  # fmt: skip
        return _run_locked(
            out, config, lock, tic, workers, scheduler, progress, figures, max_points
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


def _run_locked(out, config, lock, tic, workers, scheduler, progress, figures, max_points):
    """The study in a folder this process has locked (see :func:`run_study`)."""
    sweeps = config.sweeps
    notes: list[str] = []
    if lock.stale is not None:
        notes.append(f"{LOCK_FILE}: left by process {lock.stale}, which has ended; taken over")
    config, manifest = _merge_manifest(out, config, notes)
    for name in ("gaits", "rows"):
        (out / name).mkdir(exist_ok=True)
    for folder in (out, *(out / name for name in SUBFOLDERS)):
        if folder.is_dir():  # what a killed run was writing (this process holds the lock)
            remove_temporary_files(folder)
    done = _load_rows(out, config.digest(), notes, config.robot_arguments)
    config = _with_rows(config, done)
    main = {round(v, 9) for v in config.speeds}
    for (_, speed), row in done.items():  # a probe of an earlier run may lie in today's range
        row["probe"] = round(speed, 9) not in main
    _write_manifest(out, config, manifest)
    for note in notes:
        print(f"bipedknee: {note}", file=sys.stderr, flush=True)
    digest = config.digest()
    chain_robots: set[str] = set()  # robots whose chains computed a point in this run
    chains = _make_chains(config)
    bar = _StudyProgress(
        sum(len(c.speeds) for c in chains), _sweep_budgets(done, chains) if sweeps else {}, progress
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
    executor, shutdown = _executor(workers, scheduler)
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
                    chain.x0 = _parameters(out, row) or chain.x0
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
                json.dumps(_row_record(row, digest)),
            )
            done[(robot, speed)] = row
            write_table(out, sorted(done.values(), key=_row_key))

        def submit(robot: str, speed: float, x0: list[float] | None) -> Future:
            # a global search's point already knows where its global starts end: the sweep
            # takes them from its gait instead of running them again (same result)
            reuse = None
            if config.options.get("search") == "global":
                reuse = _global_record(out, done.get((robot, speed)))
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
                _remove_gait(out, old["gait_file"])  # the row points elsewhere now

        sweeper = Sweeper(
            done, out, submit, lambda row: _parameters(out, row), replace, progress=bar.sweep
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
        rows = sorted(done.values(), key=_row_key)
        write_table(out, rows)
        ranges = feasible_ranges(rows, config)
        figure_files: dict[str, list[Path]] = {}
        report: tuple[Path, ...] = ()
        if figures and max_points is None:
            figure_files, report = _write_outputs(out, rows, config, ranges, bar.phase)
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
        tuple(notes),
    )


def _with_rows(config: StudyConfig, done: Mapping[tuple[str, float], Mapping[str, Any]]):
    """``config`` extended by the points of valid rows it does not name (the manifest describes
    what the folder holds, even when it had to be rewritten)."""
    grid = {*config.speeds, *config.probe_low, *config.probe_high}
    extra = [
        (r, s, row["probe"])
        for (r, s), row in done.items()
        if r not in config.robots or s not in grid
    ]
    if not extra:
        return config
    lo, hi = config.speeds[0], config.speeds[-1]
    main = [s for _, s, probe in extra if not probe or lo <= s <= hi]
    robots = [*config.robots, *(r for r, _, _ in extra)]
    return _extended(
        config,
        robots,
        main,
        [s for _, s, probe in extra if probe and s < lo],
        [s for _, s, probe in extra if probe and s > hi],
    )


def _robot_arguments(
    robot_arguments: Mapping[str, Mapping[str, Any]] | None, robots: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """The study's robot arguments, checked by building each robot with them (before anything is
    written), as plain JSON numbers and text.

    Raises:
        InvalidInput, UnknownParameter, DescriptionError, AssemblyError: A robot the study does not
            run, an argument the description does not declare, or a robot that cannot be built.
    """
    from ..model.biped import load_biped
    from ..model.description import check_arguments, resolve_source

    if robot_arguments is None:
        return {}
    if not isinstance(robot_arguments, Mapping):
        raise InvalidInput(
            "robot_arguments", robot_arguments, "a mapping robot name -> xacro arguments"
        )
    out: dict[str, dict[str, Any]] = {}
    for robot, arguments in robot_arguments.items():
        if robot not in robots:
            raise InvalidInput("robot_arguments", robot, f"a robot of the study {list(robots)}")
        if not isinstance(arguments, Mapping):
            raise InvalidInput(f"robot_arguments[{robot!r}]", arguments, "a mapping of arguments")
        values: dict[str, Any] = {}
        for name, value in arguments.items():
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, str, np.integer, np.floating)
            ):
                raise InvalidInput(f"robot_arguments[{robot!r}][{name!r}]", value, "a number")
            values[str(name)] = value.item() if isinstance(value, np.generic) else value
        # the names first: one named like load_biped's own parameter ("robot", from a file
        # such as --fourbar-args) raised TypeError there
        check_arguments(robot, resolve_source(robot)[1], values)
        load_biped(robot, **values)  # every error before anything is written
        if values:
            out[robot] = values
    return out


def _remove_gait(out: Path, gait_file: str) -> None:
    """Remove a gait file that no row names any more, if it lies in the folder's ``gaits/``."""
    try:
        path = inside(out / "gaits", gait_file.removeprefix("gaits/"), "gait_file")
    except InvalidInput:
        return  # never touch a path outside the folder
    if gait_file.startswith("gaits/"):
        path.unlink(missing_ok=True)


def _make_chains(config: StudyConfig) -> list[_Chain]:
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


def _merge_manifest(
    out: Path, config: StudyConfig, notes: list[str]
) -> tuple[StudyConfig, dict[str, Any]]:
    """The study the folder holds after this run: the folder's set (``study.json``) extended by
    the requested one, never narrowed.

    Returns:
        The extended configuration and the manifest read (None for a new folder, empty if
        unreadable).

    Raises:
        StudyError: The folder holds a study with other gait options or restarts.
    """
    manifest = out / "study.json"
    if not os.path.lexists(manifest):
        return config, None
    try:
        old = read_json(inside(out, "study.json", "study.json"))
        if not isinstance(old, dict) or not isinstance(old.get("config"), dict):
            raise ValueError("not a study manifest")
        held = old["config"]
        digest = old["digest"]
        robots = [str(r) for r in held.get("robots", [])]
        speeds = [_speed(v) for v in held.get("speeds", [])]
        low = [_speed(v) for v in held.get("probe_low", [])]
        high = [_speed(v) for v in held.get("probe_high", [])]
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        notes.append(f"study.json is unreadable ({exc}); it is rewritten for this study")
        return config, {}
    if digest != config.digest():
        raise StudyError(
            "the folder holds a study with other gait options, restarts or robot arguments "
            f"({held.get('options')}, restarts {held.get('restarts')}, robot arguments "
            f"{held.get('robot_arguments', {})}); use another --out folder",
            out,
        )
    robots = [*config.robots, *(r for r in robots if r in robot_names() and r not in config.robots)]
    return _extended(config, robots, speeds, low, high), old


def _extended(config, robots, speeds, low, high) -> StudyConfig:
    """``config`` with more robots and speeds; probes inside the main range are dropped."""
    main = sorted({round(v, 9) for v in (*config.speeds, *speeds)})
    low = sorted({round(v, 9) for v in (*config.probe_low, *low) if v < main[0]}, reverse=True)
    high = sorted({round(v, 9) for v in (*config.probe_high, *high) if v > main[-1]})
    return StudyConfig(
        tuple(dict.fromkeys(robots)),
        tuple(main),
        tuple(low),
        tuple(high),
        config.options,
        config.restarts,
        config.sweeps,
        config.robot_arguments,
    )


def _speed(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"speed {value!r:.80} is not a number")
    if not is_finite_number(value) or value <= 0:  # NaN, inf, an int no float holds
        raise ValueError(f"speed {value!r:.80} is not a positive number")
    return round(float(value), 9)


#: Runs kept in ``study.json`` (the most recent; the first run's date is kept as ``created``).
MAX_RECORDED_RUNS = 100


def _write_manifest(out: Path, config: StudyConfig, old: Mapping[str, Any] | None) -> None:
    """Write ``study.json``: what the folder holds, and the runs that computed it (``old`` is the
    manifest read: None for a new folder, empty when it was unreadable)."""
    from .report import provenance

    run = provenance()  # what this run computes with, and when
    runs = (old or {}).get("runs")  # absent in folders written before the runs were recorded
    runs = [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []
    if not old:  # a new folder (or one whose manifest was unreadable and is rewritten)
        created = run["date"]
    else:  # unknown (None) for a folder written before the runs were recorded: not invented
        created = old.get("created") or (runs[0].get("date") if runs else None)
    record = {
        "format": "bipedknee-study/1",
        "digest": config.digest(),
        "config": config.to_dict(),
        "created": created,
        "runs": [*runs, run][-MAX_RECORDED_RUNS:],
    }
    atomic_write_text(out / "study.json", json.dumps(record, indent=1))


class _BadRow(StudyError):
    """A row file that cannot be trusted (its reason is the message); a project error, so that a
    reader of rows raises nothing else."""


#: Columns that are text in a row; the others are numbers (None when missing) or booleans.
_TEXT_COLUMNS = ("robot", "status", "reason", "start", "gait_file")
_BOOL_COLUMNS = ("probe", "feasible")


def _load_rows(
    out: Path,
    digest: str,
    notes: list[str],
    robot_arguments: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[tuple[str, float], dict[str, Any]]:
    """The trustworthy rows of the folder, by (robot, speed); a row that is not (corrupt, foreign,
    truncated, or whose gait file is missing, changed, outside the folder or of another robot
    than the study's, :meth:`Gait.check_fit`) is left out, so that its point is computed again,
    with one line in ``notes``."""
    done = {}
    for path in sorted((out / "rows").glob("*.json")):
        try:
            row, upgraded = _check_row(out, path, digest)
            _check_fit(out, row, (robot_arguments or {}).get(row["robot"]))
        except _BadRow as exc:
            notes.append(f"rows/{path.name}: {exc}; the point is computed again")
            continue
        if upgraded:  # a row of an older folder: its gait file is valid, record its hash
            atomic_write_text(path, json.dumps(_row_record(row)))
        done[(row["robot"], row["speed"])] = row
    return done


def _check_row(out: Path, path: Path, digest: str) -> tuple[dict[str, Any], bool]:
    """Validate one row file (schema, name, study, gait file and its hash).

    Returns:
        The row (every column) and whether it lacked its gait file's hash (a row of an older
        folder, whose gait file was checked by loading it instead).

    Raises:
        _BadRow: With the reason.
    """
    try:
        path = inside(out, f"rows/{path.name}", "row file")
    except InvalidInput:
        raise _BadRow("a link that leads out of the folder") from None
    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise _BadRow(f"unreadable ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise _BadRow("not a row (a JSON object was expected)")
    missing = [c for c in COLUMNS if c not in data]
    if missing:
        raise _BadRow(
            f"not a row (no {', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''})"
        )
    row: dict[str, Any] = {}
    for c in COLUMNS:
        v = data[c]
        if c in _TEXT_COLUMNS:
            ok = isinstance(v, str)
        elif c in _BOOL_COLUMNS:
            ok = isinstance(v, bool)
        else:  # checked before it is converted (a list, or an integer no float holds)
            ok = v is None or is_finite_number(v)
            v = float(v) if ok and v is not None else float("nan") if ok else v
        if not ok:
            raise _BadRow(f"column {c} holds {v!r:.80}")
        row[c] = v
    if row["robot"] not in robot_names():
        raise _BadRow(f"unknown robot {row['robot']!r}")
    if not math.isfinite(row["speed"]) or row["speed"] <= 0:
        raise _BadRow(f"speed {row['speed']!r} is not a positive number")
    row["speed"] = round(row["speed"], 9)
    if path.name != f"{point_name(row['robot'], row['speed'])}.json":
        raise _BadRow(f"holds another point ({row['robot']} at {row['speed']:g} m/s)")
    if data.get("digest", digest) != digest:
        raise _BadRow("belongs to a study with other gait options")
    row["digest"] = digest
    if row["status"] == "failed":
        row["gait_file"] = ""
        return row, False
    if row["status"] != "ok":
        raise _BadRow(f"status {row['status']!r} is neither ok nor failed")
    if not math.isfinite(row["cost"]):
        raise _BadRow("an ok row without a cost")
    recorded = data.get("gait_sha256")
    gait_path = check_gait_file(out, row["gait_file"], recorded)
    if recorded is not None:
        row["gait_sha256"] = recorded
        return row, False
    try:  # an older row without a hash: the gait file must load and match it
        gait = Gait.load(gait_path)
    except BipedKneeError:
        raise _BadRow(f"gait file {row['gait_file']} is corrupt") from None
    if gait.robot != row["robot"] or gait.cost != row["cost"]:
        raise _BadRow(f"gait file {row['gait_file']} is another point's")
    row["gait_sha256"] = file_sha256(gait_path)
    return row, True


def _check_fit(out: Path, row: Mapping[str, Any], arguments: Mapping[str, Any] | None) -> None:
    """An ok row's gait belongs to the study's robot: its description and its dynamics
    (:meth:`Gait.check_fit`, the oracle's step: 0.05-0.15 s a row).

    Raises:
        _BadRow: With the check that failed.
    """
    if row["status"] != "ok":
        return
    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
        gait.check_fit(_biped(row["robot"], arguments))
    except RobotMismatch as exc:
        raise _BadRow(
            f"gait file {row['gait_file']} does not fit the study's {row['robot']} robot "
            f"({exc.check} check)"
        ) from None
    except BipedKneeError:
        raise _BadRow(f"gait file {row['gait_file']} is corrupt") from None


def check_gait_file(out: Path, gait_file: Any, recorded: Any) -> Path:
    """The gait file a row of a results folder names, checked: inside the folder's ``gaits/``,
    present, and of the SHA-256 the row records (not compared when ``recorded`` is None: a row of
    an older study folder). The study's rows and the knee design search's use it.

    Returns:
        The file's path.

    Raises:
        _BadRow: With the reason.
    """
    try:
        gait_path = inside(out, gait_file, "gait_file")
    except InvalidInput:
        raise _BadRow(f"gait file {gait_file!r} is not inside the folder") from None
    if not gait_file.startswith("gaits/") or not gait_path.is_file():
        raise _BadRow(f"gait file {gait_file} is missing")
    if recorded is not None and (
        not isinstance(recorded, str) or file_sha256(gait_path) != recorded
    ):
        raise _BadRow(f"gait file {gait_file} is not the one computed (hash differs)")
    return gait_path


def save_gait(out: Path, gait_file: str, gait: Mapping[str, Any]) -> str:
    """Write a gait (its dictionary, as a worker returns it) to ``out / gait_file`` atomically.

    Returns:
        The SHA-256 of the file written, which the row records.
    """
    path = Gait.from_dict(gait).save(inside(out, gait_file, "gait_file"))
    return file_sha256(path)


def _row_record(row: Mapping[str, Any], digest: str | None = None) -> dict[str, Any]:
    """What a row file holds: the table's columns, the gait file's hash and the study digest."""
    record = _jsonable_row(row)
    if row.get("gait_sha256"):
        record["gait_sha256"] = row["gait_sha256"]
    if digest is not None or row.get("digest"):
        record["digest"] = digest or row["digest"]
    return record


def _global_record(out: Path, row: Mapping[str, Any] | None) -> Mapping[str, Any] | None:
    """The global search record of a row's gait (``None`` if it has none or is unreadable)."""
    if not row or row.get("status") != "ok" or not row.get("gait_file"):
        return None
    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
    except BipedKneeError:
        return None
    record = (gait.metrics.get("search") or {}).get("global_record")
    return record if isinstance(record, Mapping) else None


def _parameters(out: Path, row: Mapping[str, Any]) -> list[float] | None:
    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
    except BipedKneeError:
        return None
    return warm_start(gait)


def _progress_bar(**kwargs: Any):
    """A tqdm progress bar (the one place that makes them, replaced in tests)."""
    from tqdm.auto import tqdm

    return tqdm(dynamic_ncols=True, **kwargs)


def _sweep_budgets(
    done: Mapping[tuple[str, float], Any], chains: Sequence[_Chain]
) -> dict[str, int]:
    """Per robot, the most points its two return sweeps can visit: each sweep visits at most
    every speed of the robot but one (its start), over the speeds of its chains and of the rows
    already in the folder."""
    speeds: dict[str, set[float]] = {}
    for robot, speed in done:
        speeds.setdefault(robot, set()).add(round(float(speed), 9))
    for chain in chains:
        speeds.setdefault(chain.robot, set()).update(round(s, 9) for s in chain.speeds)
    robots = {chain.robot for chain in chains}
    return {robot: 2 * max(len(s) - 1, 0) for robot, s in speeds.items() if robot in robots}


class _StudyProgress:
    """The study's progress: a bar of the points with a total fixed from the start, a bar of the
    return sweeps with a total fixed from the start, and the phase of the study.

    The points bar counts every (robot, speed) of the chains; probe speeds beyond a probe that
    failed are counted as settled ("skipped") rather than taken off the total. The sweeps bar
    counts, per robot, the most points its sweeps can visit (:func:`_sweep_budgets`); points a
    sweep turns out not to need are counted as settled when that is known. The clock of the ETA
    starts with :meth:`start`, after the workers are up and the resumed points are counted (they
    count as done, not as speed). Before that, and for the phases after the points (figures,
    report), the phase is shown in the points bar's description or, before the bars exist, as a
    line of its own.

    Args:
        points: Points of the chains.
        sweep_budgets: Robot -> most points of its sweeps (empty without sweeps).
        enabled: Show anything at all; a callable gets the counts instead of bars (see the
            ``progress`` of :func:`run_study`).
    """

    def __init__(self, points: int, sweep_budgets: Mapping[str, int], enabled: Any = True):
        self.points_total = int(points)
        self.budgets = dict(sweep_budgets)
        self.sweeps_total = sum(self.budgets.values())
        self.listener = enabled if callable(enabled) else None
        self.enabled = bool(enabled) and self.listener is None
        if self.listener is not None:
            self.listener("total", self.points_total + self.sweeps_total)
        self.points_done = self.sweeps_done = self.skipped = 0
        self.failures = 0
        self.current = ""
        self.points_bar: Any = None
        self.sweeps_bar: Any = None

    def phase(self, name: str) -> None:
        """Show the phase of the study (``"starting workers"``, ``"solving"``, ``"sweeps"``,
        ``"figures"``, ``"report"``, ...)."""
        if name == self.current:
            return
        self.current = name
        if self.points_bar is not None:
            self.points_bar.set_description(f"knee study: {name}", refresh=True)
        elif self.enabled:
            import sys

            from tqdm.auto import tqdm

            tqdm.write(f"knee study: {name}", file=sys.stderr)

    @property
    def started(self) -> bool:
        return self.points_bar is not None

    def start(self, phase: str = "solving") -> None:
        """Show the bars (their ETA clock starts now), in the given phase."""
        self.current = phase
        self.points_bar = _progress_bar(
            total=self.points_total,
            initial=self.points_done,
            unit="point",
            desc=f"knee study: {phase}",
            disable=not self.enabled,
            position=0,
        )
        self._postfix()
        if self.sweeps_total:
            self.sweeps_bar = _progress_bar(
                total=self.sweeps_total,
                initial=self.sweeps_done,
                unit="point",
                desc="return sweeps",
                disable=not self.enabled,
                position=1,
            )

    def point(self, count: int = 1, skipped: bool = False, failures: int | None = None) -> None:
        """Count points of the chains as settled (solved, resumed, or skipped probes)."""
        self.points_done += count
        self.skipped += count if skipped else 0
        if self.listener is not None and count:
            self.listener("point", count)
        if failures is not None:
            self.failures = failures
        if self.points_bar is not None:
            self.points_bar.update(count)
            self._postfix()

    def sweep_budget(self, robot: str) -> int:
        return self.budgets.get(robot, 0)

    def sweep(self, count: int = 1) -> None:
        """Count points of the sweeps as settled (solved, or known not to be needed). The sweeps'
        clock starts with the first sweep (they wait for the chains of their robot)."""
        if self.sweeps_bar is not None and self.sweeps_done == 0 and self.sweeps_bar.n == 0:
            self.sweeps_bar.reset(total=self.sweeps_total)  # restarts the clock, same total
        self.sweeps_done += count
        if self.listener is not None and count:
            self.listener("sweep", count)
        if self.sweeps_bar is not None and count:
            self.sweeps_bar.update(count)

    def _postfix(self) -> None:
        info = {}
        if self.failures:
            info["failures"] = self.failures
        if self.skipped:
            info["skipped"] = self.skipped
        if info:
            self.points_bar.set_postfix(info, refresh=False)

    def close(self) -> None:
        for bar in (self.sweeps_bar, self.points_bar):
            if bar is not None:
                bar.close()
        self.sweeps_bar = self.points_bar = None


def _row_key(row: Mapping[str, Any]) -> tuple[str, float]:
    return (row["robot"], float(row["speed"]))


def _jsonable_row(row: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for c in COLUMNS:
        v = row.get(c)
        if isinstance(v, (float, np.floating)) and not math.isfinite(float(v)):
            v = None
        elif isinstance(v, np.generic):
            v = v.item()
        out[c] = v
    return out


def write_table(out: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``table.csv`` and ``table.json`` atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: ("" if (v := _jsonable_row(row)[c]) is None else v) for c in COLUMNS})
    atomic_write_text(out / "table.csv", buffer.getvalue())
    atomic_write_text(out / "table.json", json.dumps([_jsonable_row(r) for r in rows], indent=1))


def read_table(out: str | os.PathLike) -> list[dict[str, Any]]:
    """Rows of a study's ``table.json`` (None for missing numbers).

    Raises:
        StudyError: The file is missing, unreadable, or not a JSON array of objects.
    """
    return read_rows_file(Path(out), "table.json")


def read_rows_file(folder: Path, name: str) -> list[dict[str, Any]]:
    """The JSON array of objects of ``folder/name`` (a study's or a design's ``table.json``), read
    as data: bounded (:data:`~bipedknee._io.MAX_TABLE_BYTES`), never followed out of ``folder``.

    Raises:
        InvalidInput: The file leads out of the folder (a link).
        StudyError: The file is missing, unreadable, or not a JSON array of objects.
    """
    path = inside(folder, name, name)
    try:
        data = read_json(path, MAX_TABLE_BYTES)
    except (OSError, ValueError) as exc:
        raise StudyError(f"{name} is unreadable ({exc})", folder) from None
    if not isinstance(data, list) or not all(isinstance(row, dict) for row in data):
        raise StudyError(f"{name} is not a JSON array of rows (objects)", folder)
    return data


def feasible_ranges(
    rows: Sequence[Mapping[str, Any]], config: StudyConfig
) -> dict[str, tuple[float, float] | None]:
    """Per robot, the contiguous range of speeds with a feasible gait around the main range."""
    ranges: dict[str, tuple[float, float] | None] = {}
    for robot in config.robots:
        ok = {
            round(float(r["speed"]), 9)
            for r in rows
            if r["robot"] == robot and r["status"] == "ok" and r["feasible"]
        }
        if not ok:
            ranges[robot] = None
            continue
        grid = sorted(set(config.probe_low) | set(config.speeds) | set(config.probe_high))
        grid = [round(v, 9) for v in grid]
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


def _write_outputs(out: Path, rows, config: StudyConfig, ranges, phase=lambda name: None):
    """Figures (when matplotlib is installed) and the report, of the rows whose gaits back them
    (:func:`~.backing.backed_rows`: a row whose gait fails the oracle is not reported)."""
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
    runs = _recorded_runs(out)
    run = runs[-1] if runs else None
    from .limit import limit_sets

    limit = limit_sets(out, rows, config.options, gaits)  # what limit/ holds, if anything
    report = write_report(
        out, rows, setup, figures, claims, ranges, run=run, runs=runs, missing_figures=missing,
        unbacked=unbacked, limit=limit,
    )  # fmt: skip
    return figures, tuple(report)


def _recorded_runs(out: Path) -> list[dict[str, Any]]:
    """The runs recorded in ``study.json`` (software and date), oldest first; none for a folder
    written before bipedknee recorded them."""
    try:
        runs = read_json(out / "study.json").get("runs")
    except (OSError, ValueError, AttributeError):
        return []
    return [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []
