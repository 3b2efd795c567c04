"""How far the virtual-constraint families are from the free-trajectory optimum.

``bipedknee convergence`` (:func:`run_convergence`) finds, for each robot at each speed, the
energy-optimal gait of every family: the seed's cubic (eq. 11, Bezier degree 3), the Bezier
polynomials of degree 4 to 8 (each started from the degree below elevated exactly, so C_W cannot
rise with the degree) and the free-trajectory gait of direct collocation (the limit they
approach under the same constraints, started from the best virtual-constraint gait), and writes
them to a folder like the study's: ``gaits/``, ``rows/``, ``table.csv``/``table.json``, a figure
and ``report.md``/``report.html``, which states the degree at which each robot's C_W comes within
:data:`CONVERGED` of its free-trajectory optimum at every speed, if any.

Every number the report prints is backed by a gait file in the folder that passes
:meth:`~bipedknee.gait.result.Gait.check` (the oracle recomputes its margins and cost from its
samples); a gait that fails is listed with its reason and enters no comparison. The folder
resumes: each point's gaits are written as they finish, with their SHA-256 in the point's row,
and a rerun of the same command recomputes only what is missing or does not check out.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, file_sha256, inside, read_json
from .._validation import speed_key
from ..exceptions import BipedKneeError, GaitNotFound, InvalidInput, StudyError
from ..gait.options import MAX_BEZIER_DEGREE, GaitOptions
from .executors import check_scheduler, make_executor
from .folder_lock import FolderLock, check_results_folder

#: Robots of the default run.
DEFAULT_ROBOTS = ("revolute", "fourbar")
#: Output folder of the default run (relative to the current folder).
DEFAULT_OUT = "convergence"
#: Speeds of the default run [m/s]: the low end, the middle and the high end of the main range.
DEFAULT_SPEEDS = (0.6, 1.0, 1.4)
#: Bezier degrees of the default run (3: the seed's cubic).
DEFAULT_DEGREES = tuple(range(3, MAX_BEZIER_DEGREE + 1))
#: A family has converged at a point when its C_W is within this relative distance above the
#: free-trajectory optimum's (1 %: a tenth of the largest difference between the knees).
CONVERGED = 0.01
#: Most points (robots x speeds) of one run.
MAX_POINTS = 64
#: Name of the free-trajectory family in the table.
FREE = "free"
#: The folder's lock file (a second run into a folder in use is refused).
LOCK_FILE = "convergence.lock"


def family_name(degree: int | None) -> str:
    """``"bezier3"`` ... ``"bezier8"``, or ``"free"`` for ``None``."""
    return FREE if degree is None else f"bezier{degree}"


@dataclass(frozen=True)
class ConvergenceRow:
    """One gait of the run.

    Attributes:
        robot: Robot name.
        speed: Requested walking speed [m/s].
        family: ``"bezierM"`` or ``"free"``.
        degree: Bezier degree (``None`` for the free gait).
        cost: C_W of the gait [J/m] (NaN when there is none or it fails its check).
        checked: The gait passes ``Gait.check`` on its robot.
        reason: Why there is no number ("" when there is one).
        wall_time: Time to find it, the degrees below of its chain included [s].
        gait_file: Its file, relative to the folder ("" if none).
    """

    robot: str
    speed: float
    family: str
    degree: int | None
    cost: float
    checked: bool
    reason: str
    wall_time: float
    gait_file: str

    @property
    def ok(self) -> bool:
        """A number that may be reported: a gait that passes its check."""
        return self.checked and math.isfinite(self.cost)


@dataclass(frozen=True)
class ConvergenceResult:
    """What :func:`run_convergence` found.

    Attributes:
        out: The folder.
        rows: Every gait of the run, by robot, speed and family.
        converged_degree: Per robot, the lowest degree within :data:`CONVERGED` of the free
            optimum at every speed (``None``: no degree is, or no free gait to compare with).
        computed: Points computed in this run (the others were resumed).
        report: ``(report.md, report.html)``.
        wall_time: Duration of the run [s].
    """

    out: Path
    rows: tuple[ConvergenceRow, ...]
    converged_degree: Mapping[str, int | None]
    computed: int
    report: tuple[Path, ...]
    wall_time: float

    def gap(self, robot: str, speed: float, family: str) -> float:
        """C_W of a family above the free optimum at a point, relative to it (NaN if either
        has no checked gait)."""
        costs = {
            r.family: r.cost for r in self.rows if r.ok and (r.robot, r.speed) == (robot, speed)
        }
        if family not in costs or FREE not in costs:
            return math.nan
        return costs[family] / costs[FREE] - 1.0


def convergence_point(
    robot: str,
    speed: float,
    degrees: Sequence[int],
    free: bool,
    options: Mapping[str, Any],
) -> list[dict[str, Any]]:
    """Every family's gait of one robot at one speed (runs in a worker).

    The degrees are solved in increasing order in one thread, so each degree's chain starts
    from the gaits of the degrees below already found (``optimize_gait``'s chain memo); the
    free gait starts from the highest degree's. Each gait is checked here (``Gait.check``).

    Returns:
        One ``{"degree", "gait" (dict or None), "checked", "reason", "wall_time"}`` per family.
    """
    from ..gait.solve import optimize_gait
    from ..model.biped import shared_biped

    biped = shared_biped(robot)
    entries = []
    families: list[int | None] = sorted(degrees) + ([None] if free else [])
    for degree in families:
        tic = time.perf_counter()
        changes = {"bezier_degree": degree if degree is not None else max(degrees)}
        if degree is None:
            changes["family"] = FREE
        entry: dict[str, Any] = {"degree": degree, "gait": None, "checked": False, "reason": ""}
        try:
            gait = optimize_gait(biped, speed, **{**options, **changes})
            check = gait.check(biped)
            entry.update(gait=gait.to_dict(), checked=bool(check.ok))
            if not check.ok:
                entry["reason"] = f"fails its check: {check}"[:500]
        except GaitNotFound as exc:
            entry["reason"] = f"no gait: {exc.reason}"[:500]
        except BipedKneeError as exc:
            entry["reason"] = f"{type(exc).__name__}: {exc}"[:500]
        entry["wall_time"] = time.perf_counter() - tic
        entries.append(entry)
    return entries


def run_convergence(
    robots: Sequence[str] = DEFAULT_ROBOTS,
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    degrees: Sequence[int] = DEFAULT_DEGREES,
    free: bool = True,
    out: str | os.PathLike = DEFAULT_OUT,
    workers: int | None = None,
    scheduler: Any = None,
    **options: Any,
) -> ConvergenceResult:
    """C_W of each robot against the gait family, into a resumable report folder.

    Args:
        robots: Built-in robot names.
        speeds: Walking speeds [m/s].
        degrees: Bezier degrees, 3 (the seed's cubic) to
            :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE`.
        free: Also find the free-trajectory gait (direct collocation; needs the ``free`` extra).
        out: Output folder (a rerun with the same arguments resumes it).
        workers: Local worker processes (default: one per core; 1: this process).
        scheduler: A Dask scheduler address, a ``distributed.Client`` or an ``Executor``.
        options: Gait options shared by every gait (fields of
            :class:`~bipedknee.gait.options.GaitOptions`; not ``bezier_degree`` or ``family``,
            which the run sets).

    Returns:
        The result (also in ``table.json`` and the report).

    Raises:
        InvalidInput: A bad robot, speed, degree or option; options the folder was not made with
            (:class:`~bipedknee.exceptions.StudyError`).
    """
    tic = time.perf_counter()
    robots, speeds, degrees = _check_arguments(robots, speeds, degrees, options)
    if free:  # the free extra, before anything is computed (ImportError with the install hint)
        from ..gait.free import _cyipopt

        _cyipopt()
    check_scheduler(scheduler)
    out = Path(out)
    check_results_folder(out, ("gaits", "rows", "figures"), "convergence")
    setup = {
        "format": "bipedknee-convergence/1",
        "robots": list(robots),
        "speeds": list(speeds),
        "degrees": list(degrees),
        "free": bool(free),
        "options": {
            k: v
            for k, v in GaitOptions.from_kwargs(**options).to_dict().items()
            if k not in ("bezier_degree", "family")  # the run's own
        },
    }
    lock = FolderLock(out, LOCK_FILE, "convergence run")
    lock.acquire()
    try:
        _check_setup(out, setup)
        digest = hashlib.sha256(json.dumps(setup, sort_keys=True).encode()).hexdigest()
        points = [(r, s) for r in robots for s in speeds]
        done = {p: rows for p in points if (rows := _read_point(out, p, digest)) is not None}
        todo = [p for p in points if p not in done]
        if todo:
            executor, shutdown = make_executor(workers, scheduler)
            interrupted = True
            try:
                futures = {
                    executor.submit(convergence_point, r, s, degrees, free, options): (r, s)
                    for r, s in todo
                }
                pending = set(futures)
                while pending:  # each point written as soon as it is finished
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in finished:
                        point = futures[future]
                        done[point] = _write_point(out, point, future.result(), digest)
                interrupted = False
            finally:
                shutdown(interrupted)
        rows = tuple(row for p in points for row in done[p])
        converged = {r: converged_degree(rows, r, speeds, degrees) for r in robots}
        _write_table(out, rows)
        report = _write_report(out, rows, converged, setup)
    finally:
        lock.release()
    return ConvergenceResult(
        out=out,
        rows=rows,
        converged_degree=converged,
        computed=len(todo),
        report=report,
        wall_time=time.perf_counter() - tic,
    )


def converged_degree(
    rows: Sequence[ConvergenceRow], robot: str, speeds: Sequence[float], degrees: Sequence[int]
) -> int | None:
    """The lowest degree whose C_W is within :data:`CONVERGED` of the free optimum at every
    speed (``None`` if none is, or a speed has no checked free gait)."""
    costs = {(r.speed, r.family): r.cost for r in rows if r.robot == robot and r.ok}
    if any((s, FREE) not in costs for s in speeds):
        return None
    for degree in sorted(degrees):
        name = family_name(degree)
        if all(
            (s, name) in costs and costs[(s, name)] <= (1 + CONVERGED) * costs[(s, FREE)]
            for s in speeds
        ):
            return degree
    return None


# ------------------------------------------------------------------------------ the folder
def _check_arguments(robots, speeds, degrees, options):
    from ..model.description import ROBOT_FILES

    robots = tuple(robots) if not isinstance(robots, str) else (robots,)
    for robot in robots:
        if not isinstance(robot, str) or robot not in ROBOT_FILES:
            raise InvalidInput("robots", robot, f"built-in robot names ({', '.join(ROBOT_FILES)})")
    if not robots or len(set(robots)) != len(robots):
        raise InvalidInput("robots", robots, "one or more distinct robot names")
    try:
        speeds = tuple(sorted({speed_key(s) for s in speeds}))
    except (TypeError, ValueError):
        raise InvalidInput("speeds", speeds, "walking speeds [m/s]") from None
    if not speeds or not all(math.isfinite(s) and 0 < s <= 5 for s in speeds):
        raise InvalidInput("speeds", speeds, "walking speeds in (0, 5] m/s")
    if len(robots) * len(speeds) > MAX_POINTS:
        raise InvalidInput("speeds", speeds, f"at most {MAX_POINTS} points (robots x speeds)")
    try:
        degrees = tuple(sorted({int(d) for d in degrees if int(d) == d}))
    except (TypeError, ValueError):
        raise InvalidInput("degrees", degrees, "Bezier degrees") from None
    if not degrees or not all(3 <= d <= MAX_BEZIER_DEGREE for d in degrees):
        raise InvalidInput("degrees", degrees, f"Bezier degrees in 3..{MAX_BEZIER_DEGREE}")
    for name in ("bezier_degree", "family"):
        if name in options:
            raise InvalidInput(name, options[name], "left to the convergence run (it sets it)")
    GaitOptions.from_kwargs(**options)
    return robots, speeds, degrees


def _check_setup(out: Path, setup: Mapping[str, Any]) -> None:
    path = out / "convergence.json"
    if path.exists():
        try:
            old = read_json(path)
        except ValueError:
            old = None
        if isinstance(old, Mapping) and old != json.loads(json.dumps(setup)):
            raise StudyError(
                f"{out} holds a convergence run with other arguments or options; use another "
                "--out (or remove the folder)"
            )
    atomic_write_text(path, json.dumps(setup, indent=2, sort_keys=True))


def _point_name(point: tuple[str, float]) -> str:
    return f"{point[0]}-{point[1]:.3f}"


def _write_point(out, point, entries, digest) -> list[ConvergenceRow]:
    """Write a point's gaits, then its row record (the gaits' hashes), atomically."""
    from ..gait.result import Gait

    records = []
    for entry in entries:
        name = f"gaits/{_point_name(point)}-{family_name(entry['degree'])}.json"
        record = {k: entry[k] for k in ("degree", "checked", "reason", "wall_time")}
        record.update(cost=math.nan, gait_file="", gait_sha256="")
        if entry["gait"] is not None:
            gait = Gait.from_dict(entry["gait"])
            path = gait.save(inside(out, name, "gait_file"))
            record.update(cost=gait.cost, gait_file=name, gait_sha256=file_sha256(path))
        records.append(record)
    text = json.dumps({"digest": digest, "robot": point[0], "speed": point[1], "gaits": records})
    atomic_write_text(out / "rows" / f"{_point_name(point)}.json", text)
    return [_row(point, r) for r in records]


def _read_point(out: Path, point, digest: str) -> list[ConvergenceRow] | None:
    """A point's rows, or None when its record or a gait file does not check out."""
    path = out / "rows" / f"{_point_name(point)}.json"
    if not path.is_file():
        return None
    try:
        data = read_json(path)
        if not (isinstance(data, Mapping) and data.get("digest") == digest):
            return None
        if (data.get("robot"), data.get("speed")) != point or not isinstance(data["gaits"], list):
            return None
        rows = []
        for record in data["gaits"]:
            if record["gait_file"]:
                gait_path = inside(out, record["gait_file"], "gait_file")
                if file_sha256(gait_path) != record["gait_sha256"]:
                    return None
                if record["checked"] and not _passes_check(gait_path, point[0], record):
                    return None  # a record is not believed: the oracle sees the gait again
            rows.append(_row(point, record))
        return rows
    except (ValueError, KeyError, TypeError, OSError, BipedKneeError):
        return None


def _passes_check(path: Path, robot: str, record: Mapping[str, Any]) -> bool:
    """A resumed gait file is the gait its record says (family, degree, cost) and passes
    ``Gait.check`` on its robot."""
    from ..gait.result import Gait
    from ..model.biped import shared_biped

    gait = Gait.load(path)
    degree = None if gait.virtual_constraints is None else gait.virtual_constraints.degree
    if degree != record["degree"] or gait.cost != record["cost"]:
        return False
    return bool(gait.check(shared_biped(robot)).ok)


def _row(point, record: Mapping[str, Any]) -> ConvergenceRow:
    degree = record["degree"]
    if degree is not None and not isinstance(degree, int):
        raise TypeError("degree")
    cost = float(record["cost"]) if record["cost"] is not None else math.nan
    return ConvergenceRow(
        robot=point[0],
        speed=point[1],
        family=family_name(degree),
        degree=degree,
        cost=cost if bool(record["checked"]) else math.nan,
        checked=bool(record["checked"]),
        reason=str(record["reason"]),
        wall_time=float(record["wall_time"]),
        gait_file=str(record["gait_file"]),
    )


def _write_table(out: Path, rows: Sequence[ConvergenceRow]) -> None:
    from .folder import write_table

    fields = ("robot", "speed", "family", "degree", "cost", "checked", "reason", "wall_time",
              "gait_file")  # fmt: skip
    write_table(out, [{f: getattr(r, f) for f in fields} for r in rows], fields)


def _write_report(out, rows, converged, setup) -> tuple[Path, ...]:
    from .convergence_report import write_convergence_report

    return write_convergence_report(out, rows, converged, setup)
