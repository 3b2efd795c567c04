"""What a knee study computes: its robots, speeds and probes, gait options, restarts and robot
arguments (:class:`StudyConfig`), checked before anything is written, and the folder's manifest
(``study.json``), which a rerun extends and never narrows.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text
from .._validation import is_finite_number, speed_key
from ..exceptions import InvalidInput, RobotNotFound, StudyError
from ..model.description import robot_names
from .folder import read_manifest, recorded_runs, with_this_run

#: The manifest of a study folder: what it holds and the runs that computed it.
MANIFEST = "study.json"

#: Most main speeds of a study: a point costs 0.1-1 s per robot and about 50 kB of files, so 1000
#: speeds (1 mm/s steps over 1 m/s) are already an hour and 100 MB; a step of 1e-9 m/s would ask
#: for a billion points, more than memory holds.
MAX_SPEEDS = 1000

#: Most probe speeds on each side of the main range, in steps of the range.
MAX_PROBES = 99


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


def speed_range(start: float = 0.4, stop: float = 1.4, step: float = 0.1) -> tuple[float, ...]:
    """Speeds from start to stop inclusive by step [m/s], as speed keys
    (:func:`~bipedknee._validation.speed_key`).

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
    return tuple(speed_key(start + k * step) for k in range(count))


def check_grid(robots: Sequence[str], speeds: Sequence[float]) -> None:
    """The robots and main speeds of a study, checked before anything is written.

    Raises:
        InvalidInput, RobotNotFound: No robot, an unknown one, no speed, more than
            :data:`MAX_SPEEDS`, a speed that is not > 0 and finite, or speeds not increasing.
    """
    if not robots:
        raise InvalidInput("robots", robots, "at least one robot name")
    for robot in robots:
        if robot not in robot_names():
            raise RobotNotFound(robot, robot_names())
    if not speeds:
        raise InvalidInput("speeds", speeds, "a non-empty list of speeds [m/s]")
    if len(speeds) > MAX_SPEEDS:
        raise InvalidInput("speeds", speeds, f"at most {MAX_SPEEDS} speeds (MAX_SPEEDS)")
    for s in speeds:
        if not math.isfinite(s) or s <= 0:
            raise InvalidInput("speed", s, "speeds > 0 [m/s]")
    if list(speeds) != sorted(set(speeds)):
        raise InvalidInput("speeds", speeds, "increasing, distinct speeds [m/s]")


def probe_speeds(
    speeds: Sequence[float], probe_min: float, probe_max: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The probe speeds below and above the main range, in its step (0.1 m/s for a single
    speed), down to ``probe_min`` and up to ``probe_max`` [m/s], nearest the range first."""
    step = speeds[1] - speeds[0] if len(speeds) > 1 else 0.1
    ks = range(1, MAX_PROBES + 1)
    low = tuple(
        speed_key(speeds[0] - k * step) for k in ks if speeds[0] - k * step >= probe_min - 1e-9
    )
    high = tuple(
        speed_key(speeds[-1] + k * step) for k in ks if speeds[-1] + k * step <= probe_max + 1e-9
    )
    return low, high


def check_robot_arguments(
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
        # such as --fourbar-args) would be taken for that parameter
        check_arguments(robot, resolve_source(robot)[1], values)
        load_biped(robot, **values)  # every error before anything is written
        if values:
            out[robot] = values
    return out


def extended(config: StudyConfig, robots, speeds, low, high) -> StudyConfig:
    """``config`` with more robots and speeds; probes inside the main range are dropped."""
    main = sorted({speed_key(v) for v in (*config.speeds, *speeds)})
    low = sorted({speed_key(v) for v in (*config.probe_low, *low) if v < main[0]}, reverse=True)
    high = sorted({speed_key(v) for v in (*config.probe_high, *high) if v > main[-1]})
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


def with_rows(config: StudyConfig, done: Mapping[tuple[str, float], Mapping[str, Any]]):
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
    return extended(
        config,
        robots,
        main,
        [s for _, s, probe in extra if probe and s < lo],
        [s for _, s, probe in extra if probe and s > hi],
    )


def merge_manifest(
    out: Path, config: StudyConfig, notes: list[str]
) -> tuple[StudyConfig, dict[str, Any] | None]:
    """The study the folder holds after this run: the folder's set (``study.json``) extended by
    the requested one, never narrowed.

    Returns:
        The extended configuration and the manifest read (None for a new folder, empty if
        unreadable).

    Raises:
        StudyError: The folder holds a study with other gait options or restarts.
    """
    try:
        old = read_manifest(out, MANIFEST)
        if old is None:
            return config, None
        if not isinstance(old, dict) or not isinstance(old.get("config"), dict):
            raise ValueError("not a study manifest")
        held = old["config"]
        digest = old["digest"]
        robots = [str(r) for r in held.get("robots", [])]
        speeds = [_speed(v) for v in held.get("speeds", [])]
        low = [_speed(v) for v in held.get("probe_low", [])]
        high = [_speed(v) for v in held.get("probe_high", [])]
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        notes.append(f"{MANIFEST} is unreadable ({exc}); it is rewritten for this study")
        return config, {}
    if digest != config.digest():
        raise StudyError(
            "the folder holds a study with other gait options, restarts or robot arguments "
            f"({held.get('options')}, restarts {held.get('restarts')}, robot arguments "
            f"{held.get('robot_arguments', {})}); use another --out folder",
            out,
        )
    robots = [*config.robots, *(r for r in robots if r in robot_names() and r not in config.robots)]
    return extended(config, robots, speeds, low, high), old


def _speed(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"speed {value!r:.80} is not a number")
    if not is_finite_number(value) or value <= 0:  # NaN, inf, an int no float holds
        raise ValueError(f"speed {value!r:.80} is not a positive number")
    return speed_key(value)


def write_manifest(out: Path, config: StudyConfig, old: Mapping[str, Any] | None) -> None:
    """Write ``study.json``: what the folder holds, and the runs that computed it (``old`` is the
    manifest read: None for a new folder, empty when it was unreadable)."""
    earlier = recorded_runs(old)
    runs = with_this_run(earlier)  # this run last: what it computes with, and when
    if not old:  # a new folder (or one whose manifest was unreadable and is rewritten)
        created = runs[-1]["date"]
    else:  # unknown (None) for a manifest that records neither: not invented
        created = old.get("created") or (earlier[0].get("date") if earlier else None)
    record = {
        "format": "bipedknee-study/1",
        "digest": config.digest(),
        "config": config.to_dict(),
        "created": created,
        "runs": runs,
    }
    atomic_write_text(out / MANIFEST, json.dumps(record, indent=1))


def manifest_runs(out: Path) -> list[dict[str, Any]]:
    """The runs ``study.json`` records (software and date), oldest first; none when it records
    none or is unreadable."""
    try:
        return recorded_runs(read_manifest(out, MANIFEST))
    except (OSError, ValueError):
        return []
