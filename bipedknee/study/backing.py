"""Numbers a report prints, backed by gaits that pass the oracle.

A row of a study (or a design) is data that may come from elsewhere: its gait file's SHA-256
tells that the file is the one the row was written with, not that the file is a gait. Before a
report states a result, :func:`backed_rows` loads the gait file behind each row whose numbers it
prints, checks that the row's numbers are the gait's (:data:`ROW_TOLERANCE`) and that the gait
passes :meth:`Gait.check <bipedknee.gait.result.Gait.check>` (the plain NumPy + Pinocchio oracle
recomputes every margin, the cost and delta from the samples and parameters) on the robot it
records. A row that fails is not reported as a result: the report says which and why instead.

The outcome of each check is kept for the process by the file's path and SHA-256
(:data:`MAX_REMEMBERED` of them), so that a robustness run, which reports its variants' studies
again, checks each gait once; :func:`check_ahead` runs the checks of many files on the workers of
a run (about 0.1 s of one core per gait, 0.25 s on a loaded machine) before it reports.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import threading
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .._io import file_sha256, inside
from ..exceptions import BipedKneeError, InvalidInput
from .rows import GAIT_COLUMNS, gait_numbers

#: Largest relative difference between a number a row reports and the same number of its gait
#: file [-]: both are written from one gait object and JSON keeps a float to the bit, so any
#: difference beyond round-off (1e-16) is an edit; 1e-9 leaves room for a table written by another
#: tool, far below the 1e-4 that separates two designs (``design_phases.FATOL``).
ROW_TOLERANCE = 1e-9

#: Gait checks remembered per process, by the file's path and SHA-256: a default robustness run
#: reports about 350 gaits, a design report about 80.
MAX_REMEMBERED = 4096

_remembered: OrderedDict[tuple[str, str], str] = OrderedDict()
_LOCK = threading.Lock()  # of _remembered
_THREAD = threading.local()  # robots by thread: a Biped's Pinocchio data is scratch space


def _close(a: Any, b: Any) -> bool:
    """Whether two numbers agree within :data:`ROW_TOLERANCE`; None and NaN are the same
    missing number (a free gait's delta, which a table holds as an empty cell)."""
    a, b = (math.nan if v is None else v for v in (a, b))
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError, OverflowError):
        return False
    if math.isnan(a) and math.isnan(b):
        return True
    return math.isclose(a, b, rel_tol=ROW_TOLERANCE)


def _robot(gait: Any):
    """The gait's robot, rebuilt from its record once per thread and record (the threads of an
    executor must not share a Biped: its Pinocchio data is scratch space)."""
    robots = _THREAD.__dict__.setdefault("robots", {})
    key = json.dumps([gait.robot, dict(gait.robot_parameters), gait.robot_urdf], sort_keys=True)
    if key not in robots:
        if len(robots) >= 64:  # a bound: a design report meets a few robots
            robots.clear()
        robots[key] = gait.load_robot()
    return robots[key]


def checked_gait(path: Path, sha256: str | None = None) -> tuple[Any, str]:
    """A gait file, loaded and put through the oracle.

    Args:
        path: The gait file.
        sha256: The hash its row records (None: not compared).

    Returns:
        ``(gait, reason)``: the gait (None when it cannot be read) and why it cannot back a
        number (empty when it passes :meth:`Gait.check <bipedknee.gait.result.Gait.check>`).
    """
    from ..gait.result import Gait

    try:
        digest = file_sha256(path)
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    if sha256 is not None and digest != sha256:
        return None, "is not the one its row records (hash differs)"
    try:
        gait = Gait.load(path)
    except BipedKneeError as exc:
        return None, f"is not a gait ({exc})"
    key = (os.path.realpath(path), digest)
    with _LOCK:
        if key in _remembered:
            _remembered.move_to_end(key)
            return gait, _remembered[key]
    reason = _verdict(gait)
    _remember(key, reason)
    return gait, reason


def _verdict(gait: Any) -> str:
    """Why a gait fails :meth:`Gait.check <bipedknee.gait.result.Gait.check>` on its own
    recorded robot (empty when it passes)."""
    try:
        check = gait.check(_robot(gait))
    except BipedKneeError as exc:
        return f"fails the oracle's check ({type(exc).__name__}: {exc})"
    return "" if check.ok else f"fails the oracle's check ({check.reason})"


def _remember(key: tuple[str, str], reason: str) -> None:
    with _LOCK:
        _remembered[key] = reason
        while len(_remembered) > MAX_REMEMBERED:
            _remembered.popitem(last=False)


def check_text(data: bytes) -> str:
    """The oracle's verdict on a gait file's bytes (runs in a worker: nothing is read there).

    Returns:
        Why it cannot back a number, as :func:`checked_gait` says it (empty when it passes).
    """
    from ..gait.result import Gait

    try:
        gait = Gait.from_dict(json.loads(data.decode("utf-8")), "<gait file>")
    except (ValueError, RecursionError, BipedKneeError) as exc:
        return f"is not a gait ({exc})"
    return _verdict(gait)


def check_ahead(executor: Any, paths: Iterable[str | os.PathLike]) -> int:
    """Put gait files through the oracle on an executor's workers, the outcomes remembered for
    :func:`checked_gait` (which then does not check them again). A file that cannot be read, or
    whose check fails to run on a worker, is left to :func:`checked_gait`.

    Args:
        executor: A ``concurrent.futures.Executor`` (or a ``distributed.Client``).
        paths: Gait files (each read here, its bytes sent to a worker).

    Returns:
        How many files were checked on the workers.
    """
    from ..gait.result import MAX_GAIT_FILE_BYTES

    futures = {}
    for path in paths:
        try:
            if os.path.getsize(path) > MAX_GAIT_FILE_BYTES:
                continue  # refused by Gait.load, with its reason, when reported
            data = Path(path).read_bytes()
        except OSError:
            continue
        key = (os.path.realpath(path), hashlib.sha256(data).hexdigest())
        with _LOCK:
            known = key in _remembered
        if not known and key not in futures:
            futures[key] = executor.submit(check_text, data)
    checked = 0
    for key, future in futures.items():
        try:
            reason = future.result()
        except Exception:  # a lost worker: checked in this process when reported
            continue
        _remember(key, reason)
        checked += 1
    return checked


def gait_paths(folder: str | os.PathLike, rows: Iterable[Mapping[str, Any]]) -> list[Path]:
    """The gait files behind a study's ``ok`` rows that lie inside its folder (for
    :func:`check_ahead`)."""
    out = []
    for row in rows:
        if row.get("status") == "ok":
            try:
                out.append(inside(Path(folder), row.get("gait_file"), "gait_file"))
            except InvalidInput:
                pass  # not reported, with the reason, by backed_rows
    return out


def backing_reason(
    folder: str | os.PathLike,
    gait_file: Any,
    numbers: Mapping[str, Any],
    sha256: str | None = None,
    robot: str | None = None,
    speed: float | None = None,
) -> str:
    """Why a row's numbers are not backed by its gait file (empty when they are).

    Args:
        folder: The folder the row was read from (its gait file must lie inside it).
        gait_file: The gait file the row names, relative to ``folder``.
        numbers: The row's numbers that its gait also holds (columns of
            :func:`~.rows.gait_numbers`; others are ignored).
        sha256: The hash the row records for the file (None: not compared).
        robot: The robot the row is of (None: not compared).
        speed: The speed the row is at [m/s], that the gait was optimised for (its d / T less
            its speed residual; None: not compared).

    Returns:
        The reason, in words (it names the file), or ``""``.
    """
    try:
        path = inside(Path(folder), gait_file, "gait_file")
    except InvalidInput:
        return f"its gait file {gait_file!r} is not inside the folder"
    gait, reason = checked_gait(path, sha256)
    if reason:
        return f"its gait file {gait_file} {reason}"
    if robot is not None and gait.robot != robot:
        return f"its gait file {gait_file} is a gait of robot {gait.robot!r}, not {robot!r}"
    if speed is not None:
        optimised = gait.speed - gait.metrics["constraints"]["speed"]["margin"]
        if not _close(optimised, speed):
            return f"its gait file {gait_file} is a gait at {optimised:.9g} m/s, not {speed:g}"
    held = gait_numbers(gait)
    for name, value in numbers.items():
        if name in held and not _close(value, held[name]):
            return f"its {name} {value!r} is not its gait file's ({held[name]!r})"
    return ""


def backed_rows(
    folder: str | os.PathLike, rows: Sequence[Mapping[str, Any]]
) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows of a study folder as a report may state them.

    A row with a gait (``status == "ok"``) is kept when :func:`backing_reason` finds nothing;
    otherwise it becomes a ``failed`` row without numbers whose reason says why it is not
    reported, so that claims, figures and tables leave it out and show the reason.

    Args:
        folder: The study folder.
        rows: Its rows (as the runner holds them, with ``gait_sha256`` when recorded, or as
            ``table.json`` holds them).

    Returns:
        ``(rows, notes)``: the rows in the same order, and one line per row not reported.
    """
    from .rows import COLUMNS

    out, notes = [], []
    for row in rows:
        row = dict(row)
        if row.get("status") != "ok":
            out.append(row)
            continue
        numbers = {c: row.get(c) for c in GAIT_COLUMNS}
        try:
            speed = float(row.get("speed"))
        except (TypeError, ValueError):
            speed = math.nan
        reason = backing_reason(
            folder, row.get("gait_file"), numbers, row.get("gait_sha256"), row.get("robot"), speed
        )
        if reason:
            text = f"not reported: {reason}"
            notes.append(f"{row.get('robot')} at {speed:g} m/s: {text}")
            failed = {c: math.nan for c in COLUMNS}
            failed.update(
                {k: row.get(k) for k in ("robot", "speed", "probe", "wall_time", "gait_file")},
                status="failed",
                reason=text,
                start="",
                feasible=False,
            )
            row = failed
        out.append(row)
    return out, notes


__all__ = [
    "MAX_REMEMBERED",
    "ROW_TOLERANCE",
    "backed_rows",
    "backing_reason",
    "check_ahead",
    "check_text",
    "gait_paths",
    "gait_numbers",
    "checked_gait",
]
