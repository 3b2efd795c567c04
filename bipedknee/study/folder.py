"""The files of a results folder, shared by the study (:mod:`.runner`), the knee design search
(:mod:`.design`) and the robustness run (:mod:`.robustness`).

A results folder is data that may come from elsewhere. What it holds, and how each piece is read
and written here:

- **The manifest** (``study.json``, ``design.json``, ``robustness.json``): what the folder holds
  and the runs that computed it; :func:`read_manifest` reads it inside the folder,
  :func:`recorded_runs` and :func:`with_this_run` keep the last :data:`MAX_RECORDED_RUNS` runs.
- **Rows** (``rows/NAME.json``), one per finished point or design, written atomically as it
  finishes (:func:`row_record`): a rerun checks each one (:func:`read_row_file`,
  :func:`check_columns`, :func:`check_gait_file`; a row that fails raises :class:`BadRow`) and
  computes a bad one again, with one line saying so (:func:`load_rows`).
- **Gait files** (``gaits/NAME.json``), whose SHA-256 the row records (:func:`save_gait`).
- **The tables** (``table.csv``, ``table.json``), derived from the rows (:func:`write_table`,
  :func:`read_rows_file`).

Every number goes to JSON through :func:`jsonable` (NumPy numbers as Python numbers, NaN and the
infinities as ``null``). The lock of a folder and the check that it takes files are in
:mod:`.folder_lock`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._io import MAX_TABLE_BYTES, atomic_write_text, file_sha256, inside, read_json
from .._validation import is_finite_number
from ..exceptions import InvalidInput, StudyError

#: Runs kept in a manifest (the most recent; a study's first run's date is kept as ``created``).
MAX_RECORDED_RUNS = 100


# ------------------------------------------------------------------------------------ JSON
def jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: mappings (keys as text), lists and tuples, NumPy arrays and
    dataclasses (as their fields) converted item by item; NumPy numbers as Python numbers; NaN and
    the infinities as None (``null``: JSON has no such numbers)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return jsonable(dataclasses.asdict(value))
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# ---------------------------------------------------------------------------------- tables
def write_table(out: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    """Write ``table.csv`` and ``table.json`` atomically: every column of every row (None, an
    empty cell in the CSV, for a missing or non-finite number)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    records = []
    for row in rows:
        record = {c: jsonable(row.get(c)) for c in columns}
        records.append(record)
        writer.writerow({c: "" if v is None else v for c, v in record.items()})
    atomic_write_text(out / "table.csv", buffer.getvalue())
    atomic_write_text(out / "table.json", json.dumps(records, indent=1))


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


# ------------------------------------------------------------------------------------ rows
class BadRow(StudyError):
    """A row file that cannot be trusted (its reason is the message); a project error, so that a
    reader of rows raises nothing else."""


#: Kinds of a row's columns (:func:`check_columns`): text; text or None; a bool; a number kept as
#: it is (an integer column); a number as a float (NaN when None).
TEXT, OPTIONAL_TEXT, BOOL, INTEGER, NUMBER = "text", "optional text", "bool", "integer", "number"


def short(value: Any) -> str:
    """``repr(value)``, cut to 80 characters (a row's value in a message)."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def read_row_file(out: Path, path: Path) -> dict[str, Any]:
    """The JSON object of a row file of ``out/rows/``, read inside the folder.

    Raises:
        BadRow: A link that leads out of the folder, an unreadable file or not a JSON object.
    """
    try:
        path = inside(out, f"rows/{path.name}", "row file")
    except InvalidInput:
        raise BadRow("a link that leads out of the folder") from None
    try:
        data = read_json(path)
    except (OSError, ValueError) as exc:
        raise BadRow(f"unreadable ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise BadRow("not a row (a JSON object was expected)")
    return data


def check_columns(
    data: Mapping[str, Any],
    columns: Sequence[str],
    kind: Callable[[str], str],
    required: bool = True,
) -> dict[str, Any]:
    """The columns of a row file, each of its kind.

    Args:
        data: The row file's object (:func:`read_row_file`).
        columns: The table's columns.
        kind: The kind of a column: :data:`TEXT`, :data:`OPTIONAL_TEXT`, :data:`BOOL`,
            :data:`INTEGER` or :data:`NUMBER` (a number is checked before it is converted: a
            list, NaN, an infinity or an integer no float holds is refused; None is NaN).
        required: Refuse a row without every column (else a missing column is None).

    Raises:
        BadRow: A missing column (``required``) or one that holds a value of another kind.
    """
    if required:
        missing = [c for c in columns if c not in data]
        if missing:
            more = ", ..." if len(missing) > 3 else ""
            raise BadRow(f"not a row (no {', '.join(missing[:3])}{more})")
    row: dict[str, Any] = {}
    for c in columns:
        v, k = data.get(c), kind(c)
        if k == TEXT:
            ok = isinstance(v, str)
        elif k == OPTIONAL_TEXT:
            ok = v is None or isinstance(v, str)
        elif k == BOOL:
            ok = isinstance(v, bool)
        else:
            ok = v is None or is_finite_number(v)
        if not ok:
            raise BadRow(f"column {c} holds {short(v)}")
        if k in (INTEGER, NUMBER):
            v = math.nan if v is None else float(v) if k == NUMBER else v
        row[c] = v
    return row


def check_gait_file(out: Path, gait_file: Any, recorded: Any) -> Path:
    """The gait file a row names, checked: inside the folder's ``gaits/``, present, and of the
    SHA-256 the row records (not compared when ``recorded`` is None: a row without the hash).

    Returns:
        The file's path.

    Raises:
        BadRow: With the reason.
    """
    try:
        gait_path = inside(out, gait_file, "gait_file")
    except InvalidInput:
        raise BadRow(f"gait file {gait_file!r} is not inside the folder") from None
    if not gait_file.startswith("gaits/") or not gait_path.is_file():
        raise BadRow(f"gait file {gait_file} is missing")
    if recorded is not None and (
        not isinstance(recorded, str) or file_sha256(gait_path) != recorded
    ):
        raise BadRow(f"gait file {gait_file} is not the one computed (hash differs)")
    return gait_path


def load_rows(out: Path, check: Callable[[Path], Any], notes: list[str], what: str) -> list[Any]:
    """What ``check`` makes of each row file of ``out/rows/`` (in the order of their names); a
    row it refuses (:class:`BadRow`) is left out, so that its point is computed again, with one
    line in ``notes``.

    Args:
        out: The folder.
        check: A row file -> the checked row.
        notes: Where the lines go.
        what: What a row is of (``"point"``, ``"design"``), for the line.
    """
    rows = []
    for path in sorted((out / "rows").glob("*.json")):
        try:
            rows.append(check(path))
        except BadRow as exc:
            notes.append(f"rows/{path.name}: {exc}; the {what} is computed again")
    return rows


def row_record(row: Mapping[str, Any], columns: Sequence[str], **extra: Any) -> dict[str, Any]:
    """What a row file holds: the table's columns (:func:`jsonable`), then ``extra`` (the gait
    files' hashes, the digest of the computation, ...)."""
    return {**{c: jsonable(row.get(c)) for c in columns}, **extra}


def save_gait(out: Path, gait_file: str, gait: Mapping[str, Any]) -> str:
    """Write a gait (its dictionary, as a worker returns it) to ``out / gait_file`` atomically.

    Returns:
        The SHA-256 of the file written, which the row records.
    """
    from ..gait.result import Gait

    path = Gait.from_dict(gait).save(inside(out, gait_file, "gait_file"))
    return file_sha256(path)


def remove_gait(out: Path, gait_file: str) -> None:
    """Remove a gait file that no row names any more, if it lies in the folder's ``gaits/``."""
    try:
        path = inside(out / "gaits", gait_file.removeprefix("gaits/"), "gait_file")
    except InvalidInput:
        return  # never touch a path outside the folder
    if gait_file.startswith("gaits/"):
        path.unlink(missing_ok=True)


# -------------------------------------------------------------------------------- manifest
def read_manifest(out: Path, name: str) -> Any:
    """The manifest ``out/name`` as read (any JSON value), or None when the folder has none.

    Raises:
        OSError, ValueError: It is unreadable, not JSON, or a link that leads out of the folder
            (:class:`~bipedknee.exceptions.InvalidInput`, a ``ValueError``).
    """
    if not os.path.lexists(out / name):
        return None
    return read_json(inside(out, name, name))


def recorded_runs(manifest: Any) -> list[dict[str, Any]]:
    """The runs a manifest records (software and date), oldest first; none when it records none."""
    runs = manifest.get("runs") if isinstance(manifest, Mapping) else None
    return [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []


def with_this_run(runs: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """``runs`` and this run's provenance (:func:`~.report.provenance`), the last
    :data:`MAX_RECORDED_RUNS`."""
    from .report import provenance

    return [*runs, provenance()][-MAX_RECORDED_RUNS:]
