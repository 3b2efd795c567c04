"""A knee design search's folder: its files (the lock, ``best_design.json``, the sub-folders),
the row of a design scored from its worker's result, and what a rerun checks of each row file
before it trusts it (:func:`check_row`, :func:`check_objective`); the files themselves are read
and written by :mod:`.folder`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._io import inside, read_json
from .._validation import is_finite_number
from ..exceptions import BipedKneeError, InvalidInput, StudyError
from .design_space import TEXT_COLUMNS, speed_column
from .folder import (
    INTEGER,
    NUMBER,
    OPTIONAL_TEXT,
    TEXT,
    BadRow,
    check_columns,
    check_gait_file,
    load_rows,
    read_row_file,
    read_rows_file,
    row_record,
    short,
)
from .folder_lock import check_results_folder
from .rows import point_name

#: Name of the lock file of a design folder.
LOCK_FILE = "design.lock"

#: File of the best design's xacro arguments.
BEST_FILE = "best_design.json"

#: Sub-folders a design search writes into.
DESIGN_SUBFOLDERS = ("rows", "gaits", "figures", "reference", "best_study")


def check_design_output(out: Path) -> None:
    """Create the design folder and check it takes files, before anything is computed."""
    check_results_folder(out, DESIGN_SUBFOLDERS, "design")


def score(row: dict[str, Any], result: Mapping[str, Any], speeds, references) -> None:
    """Fill a row from a worker's result: per-speed numbers, status, objective."""
    row.update(result["descriptors"])
    missing = []
    ratios = []
    for v in speeds:
        k = speed_column(v)
        entry = result["speeds"].get(k)
        if entry is None or "cost" not in entry:
            missing.append(f"{k} m/s: {entry['reason'] if entry else 'not solved'}")
            continue
        row[f"cost_{k}"] = entry["cost"]
        row[f"delta_{k}"] = entry["delta"]
        row[f"start_{k}"] = entry["start"]
        row[f"ratio_{k}"] = entry["cost"] / references[k]["revolute"]
        row[f"gait_{k}"] = entry.get("gait_file")
        ratios.append(row[f"ratio_{k}"])
    row["parameters"] = {
        k: e["parameters"] for k, e in result["speeds"].items() if "parameters" in e
    }
    row["gait_sha256"] = {
        k: e["gait_sha256"] for k, e in result["speeds"].items() if "gait_sha256" in e
    }
    if result["reason"]:
        row["status"], row["reason"] = "failed", result["reason"]
    elif missing:
        row["status"] = "infeasible"
        row["reason"] = "no feasible gait at " + "; ".join(missing)
    else:
        row["status"] = "ok"
        row["objective"] = float(np.mean(ratios))


def gait_file(design: str, key: str) -> str:
    """The gait file of a design at an objective speed (its :func:`~.design_space.speed_column`
    key), relative to the design folder."""
    return f"gaits/{point_name(design, float(key))}.json"


#: Largest relative difference between a row's ratio or objective and the same number recomputed
#: from its C_W and the reference study's [-]: recomputed the way it was computed, it is equal to
#: the bit; 1e-9 leaves room for round-off in another order of summation and is far below the
#: 1e-4 that separates two designs (``design_phases.FATOL``).
OBJECTIVE_TOLERANCE = 1e-9


def check_objective(
    row: Mapping[str, Any], keys: Sequence[str], references: Mapping[str, Mapping[str, Any]]
) -> str:
    """Why a row's ratios and objective are not those of its own C_W and the reference costs
    (empty when they are): ``ratio_K = cost_K / C_W(single axis, K)`` at each objective speed K
    with a C_W, and for an ``ok`` row ``objective`` their mean.

    Args:
        row: A row (as :func:`check_row` returns it).
        keys: The objective speeds' keys (``"1"``, ``"0.6"``).
        references: Per key, ``{"revolute": C_W [J/m], ...}`` of the reference study.
    """

    def close(a: float, b: float) -> bool:
        return math.isclose(a, b, rel_tol=OBJECTIVE_TOLERANCE)

    ratios = []
    for k in keys:
        cost, ratio = row.get(f"cost_{k}", math.nan), row.get(f"ratio_{k}", math.nan)
        if not math.isfinite(cost):
            if math.isfinite(ratio):
                return f"a ratio at {k} m/s without a C_W ({ratio!r})"
            continue
        expected = cost / references[k]["revolute"]
        if not close(ratio, expected):
            return (
                f"its ratio at {k} m/s ({ratio!r}) is not its C_W over the single axis's "
                f"({expected!r})"
            )
        ratios.append(expected)
    objective = row.get("objective", math.nan)
    if row.get("status") == "ok":
        expected = float(np.mean(ratios)) if len(ratios) == len(keys) else math.nan
        if not (math.isfinite(expected) and close(objective, expected)):
            return f"its objective ({objective!r}) is not the mean of its ratios ({expected!r})"
    elif math.isfinite(objective):
        return f"a {row.get('status')} row with an objective ({objective!r})"
    return ""


def read_design_table(out: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of a design folder's ``table.json`` (None for missing numbers); reads nothing
    else and never executes anything.

    Raises:
        InvalidInput: ``table.json`` leads out of the folder (a link).
        StudyError: It is missing, unreadable, or not a JSON array of rows.
    """
    return read_rows_file(Path(out), "table.json")


def read_best_design(out: str | os.PathLike) -> dict[str, Any]:
    """The best design's xacro arguments from a design folder (``best_design.json``):
    ``load_biped("fourbar", **read_best_design(folder))``.

    Raises:
        StudyError: The file is missing or not an object of numbers.
    """
    folder = Path(out)
    try:
        data = read_json(inside(folder, BEST_FILE, BEST_FILE))
    except (OSError, ValueError, InvalidInput) as exc:
        raise StudyError(f"{BEST_FILE} is unreadable ({exc})", folder) from None
    if not is_xacro_arguments(data):
        raise StudyError(f"{BEST_FILE} is not an object of xacro arguments", folder)
    return data


def is_xacro_arguments(data: Any) -> bool:
    """Whether a document read from a file is an object of xacro arguments NAME: finite number
    (``best_design.json``, ``--fourbar-args``): NaN, infinities and integers no float holds are
    refused where the file is read."""
    return isinstance(data, dict) and all(is_finite_number(v) for v in data.values())


def _text_or_none(column: str) -> bool:
    return column.startswith(("start_", "gait_"))


def check_row(
    path: Path, space: Any, digest: str, columns, out: Path | None = None
) -> dict[str, Any]:
    """A row file of the folder, validated: a JSON object with every column of the right type,
    its id that of its own geometry (recomputed from its pivots), its status, failed checks,
    lengths and masses those :func:`~bipedknee.model.check_admissible` and the mass law give its
    geometry now, the search's digest, and each
    of its gait files inside the folder's ``gaits/``, of the SHA-256 it records, a gait of its
    own four-bar (the xacro arguments of its geometry) whose C_W and delta are the row's. The
    objective is checked once the reference costs are known (:func:`check_objective`).

    Args:
        path: The row file.
        space: The search's design space (:class:`~.design_space.DesignSpace`, or the single axis's
            :class:`~.axis_design.AxisDesignSpace`).
        digest: The search's digest.
        columns: The table's columns (:func:`~.design_space.design_columns`).
        out: The design folder (default: the folder of ``path``'s folder).

    Raises:
        StudyError: Its reason says what is wrong (the rows reader raises nothing else).
    """
    from ..gait.result import Gait
    from .backing import ROW_TOLERANCE

    out = path.parent.parent if out is None else out
    data = read_row_file(out, path)
    if data.get("digest") != digest:
        raise BadRow("not a row of this search (another digest)")

    def kind(column: str) -> str:
        if column in TEXT_COLUMNS:
            return TEXT
        if _text_or_none(column):
            return OPTIONAL_TEXT
        return INTEGER if column in space.integer_columns else NUMBER

    row = check_columns(data, columns, kind, required=False)
    if row["status"] not in ("ok", "infeasible", "inadmissible", "failed"):
        raise BadRow(f"status {short(row['status'])}")
    try:
        geometry = space.design_of(row)
    except (BipedKneeError, KeyError, TypeError, ValueError, OverflowError):
        raise BadRow("its pivots are not a knee") from None
    if space.design_id(geometry) != row["id"] or path.name != f"{row['id']}.json":
        raise BadRow("its id is not that of its geometry")
    try:  # what check_admissible finds now, and the numbers of the geometry
        fresh, admissible = space.design_row(geometry, row["phase"], 0)
    except (BipedKneeError, ArithmeticError, ValueError):
        raise BadRow("its geometry cannot be checked") from None
    inadmissible = row["status"] == "inadmissible"
    if (
        inadmissible == admissible
        or row["checks"] != fresh["checks"]
        or (inadmissible and row["reason"] != fresh["reason"])
    ):
        raise BadRow(
            f"its status {row['status']} ({row['checks'] or 'no check'}) is not what "
            f"check_admissible finds ({fresh['checks'] or 'admissible'})"
        )
    for column, value in fresh.items():
        if column not in TEXT_COLUMNS and column != "index" and not _same(row.get(column), value):
            raise BadRow(f"its {column} ({short(row.get(column))}) is not its geometry's")
    if row["status"] == "ok" and not math.isfinite(row["objective"]):
        raise BadRow("an ok row without an objective")
    parameters = data.get("parameters", {})
    if not isinstance(parameters, dict) or not all(
        isinstance(p, list) and all(is_finite_number(x) for x in p) for p in parameters.values()
    ):
        raise BadRow("its gait parameters are not lists of numbers")
    row["parameters"] = parameters
    hashes = data.get("gait_sha256", {})
    if not isinstance(hashes, dict):
        raise BadRow("its gait files' hashes are not an object")
    row["gait_sha256"] = {}
    expected = None
    for c in columns:
        if not c.startswith("gait_"):
            continue
        k = c.removeprefix("gait_")
        name, cost = row[c], row[f"cost_{k}"]
        if name is None:
            if math.isfinite(cost) or row["status"] == "ok":
                raise BadRow(f"its C_W at {k} m/s is backed by no gait file")
            continue
        if name != gait_file(row["id"], k):
            raise BadRow(f"its gait file at {k} m/s is {short(name)}, not its own")
        if not isinstance(hashes.get(k), str):
            raise BadRow(f"its gait file {name} has no recorded hash")
        try:
            gait = Gait.load(check_gait_file(out, name, hashes[k]))
        except BipedKneeError as exc:
            if isinstance(exc, BadRow):
                raise
            raise BadRow(f"its gait file {name} is not a gait ({type(exc).__name__})") from None
        if expected is None:
            try:
                expected = space.xacro_arguments(geometry)
            except BipedKneeError:
                raise BadRow("its geometry has no masses") from None
        held = dict(gait.robot_parameters)
        try:
            same = set(held) == set(expected) and all(
                math.isclose(float(held[a]), expected[a], rel_tol=ROW_TOLERANCE, abs_tol=1e-15)
                for a in expected
            )
        except (TypeError, ValueError, OverflowError):  # an argument that is not a number
            same = False
        if gait.robot != space.knee or not same:
            raise BadRow(f"its gait file {name} is a gait of another robot")
        for column, value in ((f"cost_{k}", gait.cost), (f"delta_{k}", gait.delta)):
            if not _same(row[column], math.nan if value is None else value):  # (free: None)
                raise BadRow(f"its {column} ({row[column]!r}) is not its gait file's ({value!r})")
        row["gait_sha256"][k] = hashes[k]
    return row


def _same(a: Any, b: Any) -> bool:
    """Two numbers of a row equal to :data:`~bipedknee.study.backing.ROW_TOLERANCE` (NaN equals
    NaN: a number the geometry does not have)."""
    from .backing import ROW_TOLERANCE

    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError, OverflowError):
        return False
    return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=ROW_TOLERANCE)


def load_design_rows(out: Path, space: Any, digest: str, columns, notes: list[str]):
    """The trustworthy rows of the folder by id (:func:`check_row`); a bad one is left out
    (computed again), with a line in ``notes``."""
    rows = load_rows(
        out, lambda path: check_row(path, space, digest, columns, out), notes, "design"
    )
    return {row["id"]: row for row in rows}


def design_row_record(row: Mapping[str, Any], columns, digest: str) -> dict[str, Any]:
    """What a design's row file holds: the table's columns, its gait parameters and gait files'
    hashes by objective speed, and the search's digest."""
    return row_record(
        row,
        columns,
        parameters=row.get("parameters", {}),
        gait_sha256=row.get("gait_sha256", {}),
        digest=digest,
    )
