"""A knee study's rows: the table's columns (:data:`COLUMNS`), the row of a gait or of a failed
point, and what a rerun checks of each row file before it trusts it (:func:`load_study_rows`).

A row file (``rows/ROBOT_vSPEED.json``) holds the table's columns, the SHA-256 of its gait file
and the digest of the study; the files themselves are read and written by :mod:`.folder`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, file_sha256, inside
from .._validation import speed_key
from ..exceptions import BipedKneeError, RobotMismatch
from ..gait.result import ACTUATORS, Gait
from ..model.description import robot_names
from .folder import (
    BOOL,
    NUMBER,
    TEXT,
    BadRow,
    check_columns,
    check_gait_file,
    load_rows,
    read_row_file,
    row_record,
)

#: Columns of a study row that are numbers of its gait (:func:`gait_numbers`), in table order:
#: what a report checks against the gait file (:func:`~.backing.backing_reason`).
GAIT_COLUMNS = (
    "feasible",
    "cost",
    "delta",
    "floquet_max",
    "step_length",
    "period",
    *(f"psi_{a}" for a in ACTUATORS),
    *(f"energy_{a}" for a in ACTUATORS),
    "delta_h",
    "impulse_norm",
    "max_torque",
    *(f"max_torque_{a}" for a in ACTUATORS),
    "max_violation",
)

#: Columns of ``table.csv``, in order.
COLUMNS = (
    "robot",
    "speed",
    "status",
    "reason",
    "probe",
    "start",
    *GAIT_COLUMNS,
    "wall_time",
    "gait_file",
)

#: Columns a row file written before them may lack (read as missing numbers): ``floquet_max``,
#: a free gait's stability (:attr:`bipedknee.gait.result.Gait.floquet_max`; empty for a
#: virtual-constraint gait, whose stability is ``delta``).
OPTIONAL_COLUMNS = ("floquet_max",)

#: Columns that are text in a row; the others are numbers (None when missing) or booleans.
TEXT_COLUMNS = ("robot", "status", "reason", "start", "gait_file")
BOOL_COLUMNS = ("probe", "feasible")


def column_kind(column: str) -> str:
    """The kind of a study column (:func:`~.folder.check_columns`)."""
    return TEXT if column in TEXT_COLUMNS else BOOL if column in BOOL_COLUMNS else NUMBER


def point_name(robot: str, speed: float) -> str:
    """File stem of a point: ``fourbar_v1.000``."""
    return f"{robot}_v{speed:.3f}"


def row_key(row: Mapping[str, Any]) -> tuple[str, float]:
    """The order of a study's table: by robot, then speed."""
    return (row["robot"], float(row["speed"]))


def gait_numbers(gait: Gait) -> dict[str, Any]:
    """The numbers of a gait that its study row holds (the columns of :data:`GAIT_COLUMNS`;
    ``feasible`` a bool, 1 or 0 as a number; a free gait's ``delta`` None)."""
    torques = gait.metrics["max_torque"]
    return {
        "feasible": gait.is_feasible(),
        "cost": gait.cost,
        "delta": gait.delta,
        "floquet_max": gait.floquet_max,
        "step_length": gait.step_length,
        "period": gait.period,
        **{f"psi_{a}": gait.psi[a] for a in ACTUATORS},
        **{f"energy_{a}": gait.energies[a] for a in ACTUATORS},
        "delta_h": gait.delta_h,
        "impulse_norm": gait.impulse_norm,
        "max_torque": max(torques.values()),
        **{f"max_torque_{a}": torques[a] for a in ACTUATORS},
        "max_violation": gait.max_violation(),
    }


def gait_row(gait: Gait, robot: str, speed: float, wall_time: float) -> dict[str, Any]:
    """The table row of a gait."""
    return {
        "robot": robot,
        "speed": speed,
        "status": "ok",
        "reason": "",
        "probe": False,
        "start": gait.metrics.get("start", ""),
        **gait_numbers(gait),
        "wall_time": wall_time,
        "gait_file": f"gaits/{point_name(robot, speed)}.json",
    }


def failed_row(robot: str, speed: float, reason: str, wall_time: float) -> dict[str, Any]:
    """The table row of a point without a gait, with the reason."""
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


def study_row_record(row: Mapping[str, Any], digest: str | None = None) -> dict[str, Any]:
    """What a study's row file holds: the table's columns, the gait file's hash and the study
    digest (``digest``, else the row's own)."""
    extra = {}
    if row.get("gait_sha256"):
        extra["gait_sha256"] = row["gait_sha256"]
    if digest is not None or row.get("digest"):
        extra["digest"] = digest or row["digest"]
    return row_record(row, COLUMNS, **extra)


def load_study_rows(
    out: Path,
    digest: str,
    notes: list[str],
    robot_arguments: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[tuple[str, float], dict[str, Any]]:
    """The trustworthy rows of the folder, by (robot, speed); a row that is not (corrupt, foreign,
    truncated, or whose gait file is missing, changed, outside the folder or of another robot
    than the study's, :meth:`Gait.check_fit`) is left out, so that its point is computed again,
    with one line in ``notes``."""

    def check(path: Path) -> dict[str, Any]:
        row, hashed = check_row(out, path, digest)
        check_fit(out, row, (robot_arguments or {}).get(row["robot"]))
        if hashed:  # its gait file checked by loading it: the row records its hash now
            atomic_write_text(path, json.dumps(study_row_record(row)))
        return row

    rows = load_rows(out, check, notes, "point")
    return {(row["robot"], row["speed"]): row for row in rows}


def check_row(out: Path, path: Path, digest: str) -> tuple[dict[str, Any], bool]:
    """Validate one row file (schema, name, study, gait file and its hash).

    Returns:
        The row (every column) and whether its gait file's hash was computed here (a row that
        records none, whose gait file was checked by loading it instead).

    Raises:
        BadRow: With the reason.
    """
    data = read_row_file(out, path)
    row = check_columns(data, [c for c in COLUMNS if c not in OPTIONAL_COLUMNS], column_kind)
    row.update(check_columns(data, OPTIONAL_COLUMNS, column_kind, required=False))
    if row["robot"] not in robot_names():
        raise BadRow(f"unknown robot {row['robot']!r}")
    if not math.isfinite(row["speed"]) or row["speed"] <= 0:
        raise BadRow(f"speed {row['speed']!r} is not a positive number")
    row["speed"] = speed_key(row["speed"])
    if path.name != f"{point_name(row['robot'], row['speed'])}.json":
        raise BadRow(f"holds another point ({row['robot']} at {row['speed']:g} m/s)")
    if data.get("digest", digest) != digest:
        raise BadRow("belongs to a study with other gait options")
    row["digest"] = digest
    if row["status"] == "failed":
        row["gait_file"] = ""
        return row, False
    if row["status"] != "ok":
        raise BadRow(f"status {row['status']!r} is neither ok nor failed")
    if not math.isfinite(row["cost"]):
        raise BadRow("an ok row without a cost")
    recorded = data.get("gait_sha256")
    gait_path = check_gait_file(out, row["gait_file"], recorded)
    if recorded is not None:
        row["gait_sha256"] = recorded
        return row, False
    try:  # a row without the hash: the gait file must load and match it
        gait = Gait.load(gait_path)
    except BipedKneeError:
        raise BadRow(f"gait file {row['gait_file']} is corrupt") from None
    if gait.robot != row["robot"] or gait.cost != row["cost"]:
        raise BadRow(f"gait file {row['gait_file']} is another point's")
    row["gait_sha256"] = file_sha256(gait_path)
    return row, True


def check_fit(out: Path, row: Mapping[str, Any], arguments: Mapping[str, Any] | None) -> None:
    """An ok row's gait belongs to the study's robot: its description and its dynamics
    (:meth:`Gait.check_fit`, the oracle's step: 0.05-0.15 s a row).

    Raises:
        BadRow: With the check that failed.
    """
    from ..model.biped import shared_biped

    if row["status"] != "ok":
        return
    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
        gait.check_fit(shared_biped(row["robot"], arguments))
    except RobotMismatch as exc:
        raise BadRow(
            f"gait file {row['gait_file']} does not fit the study's {row['robot']} robot "
            f"({exc.check} check)"
        ) from None
    except BipedKneeError:
        raise BadRow(f"gait file {row['gait_file']} is corrupt") from None


def global_record(out: Path, row: Mapping[str, Any] | None) -> Mapping[str, Any] | None:
    """The global search record of a row's gait (``None`` if it has none or is unreadable)."""
    if not row or row.get("status") != "ok" or not row.get("gait_file"):
        return None
    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
    except BipedKneeError:
        return None
    record = (gait.metrics.get("search") or {}).get("global_record")
    return record if isinstance(record, Mapping) else None


def gait_parameters(out: Path, row: Mapping[str, Any]) -> Any:
    """The warm start of a row's gait file (:func:`~bipedknee.gait.warm_start.warm_start`), None
    if it is unreadable."""
    from ..gait.warm_start import warm_start

    try:
        gait = Gait.load(inside(out, row["gait_file"], "gait_file"))
    except BipedKneeError:
        return None
    return warm_start(gait)
