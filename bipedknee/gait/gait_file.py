"""The gait file format ``bipedknee-gait/3``: its writer and its checked reader.

A gait file is JSON::

    {"format": "bipedknee-gait/3", "robot": name, "robot_parameters": {xacro arguments},
     "robot_urdf": null or the URDF text (with its <bipedknee> element),
     "speed": m/s, "step_length": m, "period": s, "cost": C_W in J/m, "delta": float,
     "friction_coefficient": float,
     "virtual_constraints": {"family": "cubic" or "bezier", "degree": M,
                             "q1_start": rad, "q1_end": rad,
                             "coefficients": [[a0, ..., aM] for theta1..theta4],
                             "control_points": null or [[alpha0, ..., alphaM] for theta1..4]},
     "samples": {"t": [...], "q": [[theta1, theta2, theta3, theta4, q1], ...], "dq": [...],
                 "ddq": [...], "torque": [[Gamma1..Gamma4], ...],
                 "actuated_velocity": [[4 values], ...], "ground_reaction": [[Rx, Rz], ...]},
     "impact": {"impulse": [Ix, Iz]}, "metrics": {...}, "options": {...}}

Samples run from just after one impact to just before the next, inclusive, in time order
(``t`` from 0 to ``period``), in the seed's coordinates. ``actuated_velocity`` is (alpha1dot,
theta2dot, theta3dot, alpha2dot) for the four-bar robot and the theta rates for the revolute
robot. A free-trajectory gait records ``"virtual_constraints": null`` and ``"delta": null``, and
its collocation mesh in ``metrics["free_trajectory"]``.

**A gait file is data.** It records its robot either as a built-in name (``"revolute"``,
``"fourbar"``) with its xacro arguments (``robot_urdf`` null), or, for any other robot, as the full
URDF text it was computed with (``robot`` is then only a label; a URDF that refers to a mesh or
any other file is refused when read). It never names a file: reading a gait never renders a xacro
file (a xacro file is a program) and never reads another file.
:meth:`Gait.load_robot <bipedknee.gait.result.Gait.load_robot>` rebuilds the robot from that
record.

The virtual constraints are the seed's cubics (``"family": "cubic"``, degree 3, evaluated from
their ``coefficients`` in powers of q1) or Bezier polynomials of degree 4-8 in the normalised q1
(``"family": "bezier"``, evaluated from their ``control_points``; ``coefficients`` then records
the same polynomials in powers of q1 for other tools). Version 2 (``bipedknee-gait/2``: the
cubics' ``coefficients`` only, no family) is read as cubics.

Version 1 (``bipedknee-gait/1``, no ``robot_urdf``) is read when its ``robot`` is a built-in
name. A version 1 file whose ``robot`` is a path (to a xacro or URDF file) is refused: reading it
would render that file. If you trust the file it names, build the robot yourself and pass it:
``Gait.load(path, robot=load_biped(that_path))`` (saving the result writes the current version,
with the URDF inside).

Reading checks every field (finite numbers, shapes, ``t`` increasing from 0 to ``period``,
positive period and step length) and bounds the sizes (:data:`MAX_GAIT_PERIOD`,
:data:`MAX_GAIT_SAMPLES`, :data:`MAX_GAIT_FILE_BYTES`). :class:`~bipedknee.gait.result.Gait`'s
``to_dict``, ``save``, ``from_dict`` and ``load`` are this module's functions.
"""

from __future__ import annotations

import json
import math
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_text
from ..exceptions import GaitFileError, InvalidInput
from .options import BEZIER_DEGREES
from .virtual_constraints import VirtualConstraints

if TYPE_CHECKING:  # pragma: no cover
    from .result import Gait

#: Format tag of gait files written by this version.
GAIT_FORMAT = "bipedknee-gait/3"

#: Format tags this version reads (version 1: robot by name only; version 2: cubic virtual
#: constraints only; see the module docstring).
GAIT_FORMATS_READ = ("bipedknee-gait/1", "bipedknee-gait/2", GAIT_FORMAT)

#: Longest step period accepted in a gait file [s]. Walking steps of a 1.6 m biped last 0.3-2 s;
#: the optimiser's smallest q1 rate (``min_q1_rate``, 0.05 rad/s) bounds a step to about 40 s, and
#: a replay draws ``steps * period * fps`` keyframes (a period of 1000 s took minutes and a GB).
MAX_GAIT_PERIOD = 60.0

#: Most time samples accepted in a gait file: the output grid has ``output_nodes`` samples, at
#: most :data:`bipedknee.gait.options.MAX_OUTPUT_NODES`; this leaves room for other tools' finer grids
#: while keeping a file's arrays (30 numbers a sample) to a few MB.
MAX_GAIT_SAMPLES = 20_001

#: Largest gait file read [bytes]: 20 001 samples of 30 numbers as JSON text are about 13 MB, and
#: a recorded URDF about 50 kB; a bigger file is not a gait and would only exhaust memory.
MAX_GAIT_FILE_BYTES = 32 * 1024 * 1024

#: Relative tolerance on the first and last sample times (0 and ``period``): JSON keeps the 17
#: digits of a float, so a file written by bipedknee matches exactly; 1e-6 admits other tools'
#: rounding.
SAMPLE_TIME_TOLERANCE = 1e-6

#: Largest difference on the step between a Bezier gait's recorded powers of q1 and its control
#: points' polynomials, relative to the path's size: the powers are derived from the points by a
#: Vandermonde solve of degree <= 8 (rounding about 1e-13; 1e-15 measured on the degree-8 optima
#: at 1.0 m/s, whose powers reach 1e5); 1e-9 refuses a tampered record.
COEFFICIENT_TOLERANCE = 1e-9

#: Metrics the library reads from a gait (summary, report, warm starts).
REQUIRED_METRICS = ("energy", "psi", "delta_h", "sigma_minus", "constraints", "parameters")

#: Width of each sample array besides ``t`` (one row a sample), in the order of
#: :class:`~bipedknee.gait.result.GaitSamples`: Theta, its rate and acceleration (5), the motor
#: torques and actuated rates (4), the stance-foot reaction (2).
SAMPLE_WIDTHS = {
    "q": 5,
    "dq": 5,
    "ddq": 5,
    "torque": 4,
    "actuated_velocity": 4,
    "ground_reaction": 2,
}

#: The sample arrays a gait file holds.
SAMPLE_FIELDS = ("t", *SAMPLE_WIDTHS)


def gait_to_dict(gait: Gait) -> dict[str, Any]:
    """A gait as the JSON-ready dictionary of the file format (:data:`GAIT_FORMAT`)."""
    s = gait.samples
    vc = gait.virtual_constraints
    return {
        "format": GAIT_FORMAT,
        "robot": gait.robot,
        "robot_parameters": _jsonable(dict(gait.robot_parameters)),
        "robot_urdf": gait.robot_urdf,
        "speed": float(gait.speed),
        "step_length": float(gait.step_length),
        "period": float(gait.period),
        "cost": float(gait.cost),
        "delta": None if gait.delta is None else float(gait.delta),
        "friction_coefficient": float(gait.friction_coefficient),
        "virtual_constraints": None
        if vc is None
        else {
            "family": vc.family,
            "degree": vc.degree,
            "q1_start": float(vc.q1_start),
            "q1_end": float(vc.q1_end),
            "coefficients": vc.coefficients.tolist(),
            "control_points": (None if vc.control_points is None else vc.control_points.tolist()),
        },
        "samples": {
            "t": s.t.tolist(),
            "q": s.q.tolist(),
            "dq": s.dq.tolist(),
            "ddq": s.ddq.tolist(),
            "torque": s.torque.tolist(),
            "actuated_velocity": s.actuated_velocity.tolist(),
            "ground_reaction": s.ground_reaction.tolist(),
        },
        "impact": {"impulse": [float(v) for v in gait.impulse]},
        "metrics": _jsonable(gait.metrics),
        "options": _jsonable(gait.options),
    }


def write_gait_file(gait: Gait, path: str | os.PathLike) -> Path:
    """Write a gait file atomically (JSON, :data:`GAIT_FORMAT`) and return its path."""
    path = Path(path)
    text = json.dumps(gait_to_dict(gait), indent=1, allow_nan=False)
    atomic_write_text(path, text + "\n")
    return path


def read_gait_file(path: str | os.PathLike) -> Any:
    """The JSON data of a gait file, read within :data:`MAX_GAIT_FILE_BYTES` (not yet checked:
    :func:`gait_fields` checks it).

    Raises:
        GaitFileError: The file is missing, not a regular file, too large, not UTF-8 or not JSON.
    """
    path = Path(path)
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):  # a FIFO or a device would block or never end
            raise GaitFileError(path, "is not a regular file")
        size = info.st_size
        if size > MAX_GAIT_FILE_BYTES:
            raise GaitFileError(
                path, f"{size} bytes, more than a gait file holds ({MAX_GAIT_FILE_BYTES})"
            )
        text = path.read_text()
    except OSError as exc:
        raise GaitFileError(path, f"cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise GaitFileError(path, f"not UTF-8 text ({exc.reason})") from exc
    try:
        data = json.loads(text)
    except (ValueError, RecursionError) as exc:  # ValueError: also an integer of >4300 digits
        raise GaitFileError(path, f"not valid JSON ({_short(str(exc))})") from exc
    return data


def robot_record(biped: Any) -> tuple[str, dict[str, Any], str | None]:
    """How a gait file records a biped: ``(robot, robot_parameters, robot_urdf)``.

    A built-in robot loaded from its installed description is recorded by name and the xacro
    arguments it was given; any other robot by its URDF text (and its name as a label).
    """
    from ..model.description import ROBOT_FILES, _format_argument, robots_directory, xacro_arguments

    description = biped.description
    source = description.source
    parameters = dict(getattr(biped, "user_arguments", {}) or {})
    if biped.name in ROBOT_FILES and source == robots_directory() / ROBOT_FILES[biped.name]:
        # by name only if the name and these arguments rebuild this very description (a Biped
        # made from load_description(name, **arguments) directly has no user_arguments)
        rebuilt = {**xacro_arguments(source)}
        rebuilt.update({k: _format_argument(v) for k, v in parameters.items()})
        if dict(description.arguments) == rebuilt:
            return biped.name, parameters, None
    return str(biped.name), parameters, description.urdf


def check_file_record(data: Mapping[str, Any], biped: Any, path: Any) -> None:
    """The description check of ``Gait.load(path, robot=biped)``: the file's own robot record
    (before ``biped``'s replaced it) must describe ``biped``; a version 1 file that names its
    robot by a path has no description to compare (the dynamics check still runs).

    Raises:
        RobotMismatch: The record describes another robot.
    """
    from ..exceptions import RobotMismatch
    from ..model.description import ROBOT_FILES
    from .fit import description_mismatch

    name = data.get("robot")
    urdf = data.get("robot_urdf") if data.get("format") != "bipedknee-gait/1" else None
    if urdf is None and data.get("format") == "bipedknee-gait/1" and name not in ROBOT_FILES:
        return
    reason = description_mismatch(name, data.get("robot_parameters"), urdf, biped)
    if reason:
        raise RobotMismatch("description", f"{path}: {reason}", biped.name, str(name))


def gait_fields(data: Any, path: Any = "<dict>", robot: Any = None) -> dict[str, Any]:
    """The checked fields of a gait file's data: the keyword arguments of
    :class:`~bipedknee.gait.result.Gait`, with ``samples`` the mapping of
    :class:`~bipedknee.gait.result.GaitSamples`' arrays.

    Args:
        data: The file's JSON data (``bipedknee-gait/3``, ``/2`` or ``/1``).
        path: Where it came from, for the error messages.
        robot: A :class:`~bipedknee.model.biped.Biped` whose record (:func:`robot_record`)
            replaces the file's, or ``None``.

    Raises:
        GaitFileError: Another format version, a missing field, a value that is not finite,
            of the wrong shape or out of its bounds, or a robot recorded by path.
        InvalidInput: ``robot`` is not a Biped.
    """
    from ..model.description import ROBOT_FILES

    def fail(reason: str) -> GaitFileError:
        return GaitFileError(path, reason)

    if not isinstance(data, Mapping):
        raise fail("top level is not a JSON object")
    fmt = data.get("format")
    if fmt not in GAIT_FORMATS_READ:
        raise fail(f"format {fmt!r} is not supported (expected one of {GAIT_FORMATS_READ})")
    required = [
        "robot", "robot_parameters", "speed", "step_length", "period", "cost", "delta",
        "friction_coefficient", "virtual_constraints", "samples", "impact", "metrics", "options",
    ]  # fmt: skip
    if fmt != "bipedknee-gait/1":
        required.insert(2, "robot_urdf")
    missing = [k for k in required if k not in data]
    if missing:
        raise fail(f"missing field(s) {', '.join(missing)}")

    def number(key: str, value: Any, low: float | None = None, high: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(f"{key} is {_short(value)}, expected a number")
        try:
            value = float(value)
        except OverflowError:  # an integer no float holds (JSON writes any number of digits)
            value = math.inf
        if not math.isfinite(value):
            raise fail(f"{key} is {value}, expected a finite number")
        if low is not None and not value > low:
            raise fail(f"{key} is {value!r}, expected a number > {low:g}")
        if high is not None and not value <= high:
            raise fail(f"{key} is {value!r}, expected at most {high:g} (MAX_GAIT_PERIOD)")
        return value

    def mapping(key: str, value: Any) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            raise fail(f"{key} is {_short(value)}, expected a JSON object")
        return dict(value)

    def array(key: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
        try:
            out = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an int no float holds
            raise fail(f"{key} is {_short(value)}, expected an array of numbers") from None
        expected = tuple(out.shape[i] if n is None else n for i, n in enumerate(shape))
        if out.ndim != len(shape) or out.shape != expected:
            raise fail(f"{key} has shape {out.shape}, expected {_shape_text(shape)}")
        if not np.all(np.isfinite(out)):
            raise fail(f"{key} holds non-finite values (NaN or infinity)")
        return out

    # --- the robot record: a built-in name and its arguments, or URDF text; never a path
    if robot is not None:
        from ..model.biped import Biped

        if not isinstance(robot, Biped):
            raise InvalidInput("robot", robot, "a Biped (see bipedknee.load_biped) or None")
        name, parameters, urdf = robot_record(robot)
    else:
        name = data["robot"]
        if not isinstance(name, str) or not name:
            raise fail(f"robot is {_short(name)}, expected a robot name")
        parameters = mapping("robot_parameters", data["robot_parameters"])
        urdf = data.get("robot_urdf") if fmt != "bipedknee-gait/1" else None
        if urdf is not None:
            if not isinstance(urdf, str):
                raise fail(f"robot_urdf is {_short(urdf)}, expected URDF text or null")
            from ..exceptions import DescriptionError
            from ..model.description import parse_semantics

            try:
                description = parse_semantics(urdf, name=name)
            except DescriptionError as exc:
                raise fail(f"robot_urdf: {exc.reason}") from exc
            files = _referenced_files(description.urdf)
            if files:
                raise fail(
                    f"robot_urdf refers to the file {files[0]!r}: a gait file's URDF must be "
                    "self-contained (primitives), loading a gait reads no other file; load the "
                    "robot yourself and pass it: Gait.load(file, robot=load_biped(description))"
                )
        elif name not in ROBOT_FILES:
            why = (
                "a version 1 file that names its robot by a path is refused: loading it would "
                "render that file, and a xacro file is a program"
                if fmt == "bipedknee-gait/1"
                else "a gait records a built-in robot by name or another robot as URDF text"
            )
            raise fail(
                f"robot {name!r} is not a built-in robot ({', '.join(sorted(ROBOT_FILES))}) and "
                f"the file records no URDF; {why}. If you trust that description, load it "
                "yourself and pass it: Gait.load(file, robot=load_biped(description))"
            )
        for key, value in parameters.items():
            if not isinstance(value, (str, int, float, bool)) or (
                isinstance(value, float) and not math.isfinite(value)
            ):
                raise fail(f"robot_parameters.{key} is {_short(value)}, expected a number")
        if urdf is None:
            from ..exceptions import BipedKneeError
            from ..model.description import check_arguments, resolve_source

            try:
                parameters = check_arguments(name, resolve_source(name)[1], parameters)
            except BipedKneeError as exc:
                raise fail(f"robot_parameters: {exc}") from exc

    # --- scalars
    speed = number("speed", data["speed"], low=0.0)
    step_length = number("step_length", data["step_length"], low=0.0)
    period = number("period", data["period"], low=0.0, high=MAX_GAIT_PERIOD)
    cost = number("cost", data["cost"])
    free = fmt == GAIT_FORMAT and data["virtual_constraints"] is None  # a free gait
    delta = None if free and data["delta"] is None else number("delta", data["delta"])
    friction = number("friction_coefficient", data["friction_coefficient"], low=0.0)

    # --- virtual constraints (a free gait has none: the checks below then read a placeholder
    # cubic, so that this reader stays one sequence, and its mesh is checked with the metrics)
    vc = (
        _NO_VIRTUAL_CONSTRAINTS
        if free
        else mapping("virtual_constraints", data["virtual_constraints"])
    )
    for key in ("q1_start", "q1_end", "coefficients"):
        if key not in vc:
            raise fail(f"missing field virtual_constraints.{key}")
    q1_start = number("virtual_constraints.q1_start", vc["q1_start"])
    q1_end = number("virtual_constraints.q1_end", vc["q1_end"])
    if not q1_end < q1_start:
        raise fail(f"virtual_constraints: q1_end {q1_end!r} is not below q1_start {q1_start!r}")
    family, degree = vc.get("family", "cubic"), vc.get("degree", 3)
    if fmt == GAIT_FORMAT:
        for key in ("family", "degree"):
            if key not in vc:
                raise fail(f"missing field virtual_constraints.{key}")
    if family not in ("cubic", "bezier"):
        raise fail(f"virtual_constraints.family is {_short(family)}, expected 'cubic' or 'bezier'")
    expected_degrees = (3,) if family == "cubic" else BEZIER_DEGREES[1:]
    if isinstance(degree, bool) or degree not in expected_degrees:
        raise fail(
            f"virtual_constraints.degree is {_short(degree)}, expected one of {expected_degrees} "
            f"for the {family} family"
        )
    coefficients = array(
        "virtual_constraints.coefficients", vc["coefficients"], (4, int(degree) + 1)
    )
    if free:
        constraints_ = None
    elif family == "cubic":
        if vc.get("control_points") is not None:
            raise fail("virtual_constraints.control_points must be null for the cubic family")
        constraints_ = VirtualConstraints(q1_start, q1_end, coefficients)
    else:
        if "control_points" not in vc:
            raise fail("missing field virtual_constraints.control_points")
        points = array(
            "virtual_constraints.control_points", vc["control_points"], (4, int(degree) + 1)
        )
        constraints_ = VirtualConstraints.bezier(q1_start, q1_end, points)
        # the recorded powers of q1 must be the same polynomials (they are derived, for other
        # tools): compared on the step, relative to the path's size
        q = np.linspace(q1_end, q1_start, 2 * int(degree) + 1)
        powers = np.polynomial.polynomial.polyval(q, coefficients.T).T
        path = constraints_.evaluate(q)[0]
        gap = float(np.max(np.abs(powers - path)))
        if not gap <= COEFFICIENT_TOLERANCE * (1.0 + float(np.max(np.abs(path)))):
            raise fail(
                f"virtual_constraints.coefficients differ from the control points' polynomials "
                f"by {gap:.3g} rad on the step"
            )

    # --- samples
    smp = mapping("samples", data["samples"])
    missing = [k for k in SAMPLE_FIELDS if k not in smp]
    if missing:
        raise fail(f"missing field(s) {', '.join('samples.' + k for k in missing)}")
    t = array("samples.t", smp["t"], (None,))
    n = t.shape[0]
    if not 2 <= n <= MAX_GAIT_SAMPLES:
        raise fail(
            f"samples.t has {n} samples, expected 2 to {MAX_GAIT_SAMPLES} (MAX_GAIT_SAMPLES)"
        )
    if not np.all(np.diff(t) > 0):
        k = int(np.argmin(np.diff(t)))
        raise fail(f"samples.t is not increasing (t[{k}] = {t[k]!r}, t[{k + 1}] = {t[k + 1]!r})")
    if abs(t[0]) > SAMPLE_TIME_TOLERANCE * period or abs(t[-1] - period) > (
        SAMPLE_TIME_TOLERANCE * period
    ):
        raise fail(f"samples.t runs from {t[0]!r} to {t[-1]!r} s, expected 0 to period {period!r}")
    arrays = {k: array(f"samples.{k}", smp[k], (n, w)) for k, w in SAMPLE_WIDTHS.items()}
    samples = {"t": t, **arrays}

    # --- impact, metrics, options
    impact = mapping("impact", data["impact"])
    if "impulse" not in impact:
        raise fail("missing field impact.impulse")
    impulse = array("impact.impulse", impact["impulse"], (2,))
    metrics = mapping("metrics", data["metrics"])
    missing = [k for k in REQUIRED_METRICS if k not in metrics]
    if missing:
        raise fail(f"missing field(s) {', '.join('metrics.' + k for k in missing)}")
    number("metrics.delta_h", metrics["delta_h"])
    number("metrics.sigma_minus", metrics["sigma_minus"])
    for key in ("energy", "psi", "parameters"):
        for sub, value in mapping(f"metrics.{key}", metrics[key]).items():
            number(f"metrics.{key}.{sub}", value)
    for key, entry in mapping("metrics.constraints", metrics["constraints"]).items():
        entry = mapping(f"metrics.constraints.{key}", entry)
        for sub in ("margin", "scale"):
            if sub not in entry:
                raise fail(f"missing field metrics.constraints.{key}.{sub}")
        number(f"metrics.constraints.{key}.margin", entry["margin"])
        number(f"metrics.constraints.{key}.scale", entry["scale"], low=0.0)
    options = mapping("options", data["options"])
    from .floquet import floquet_record

    floquet_record(metrics, fail)
    if free:
        if delta is not None:
            raise fail(f"delta is {delta!r}, expected null for a free gait (no zero dynamics)")
        from .free_check import free_record

        free_record(metrics, fail)
    return dict(
        robot=name,
        robot_parameters=parameters,
        speed=speed,
        step_length=step_length,
        period=period,
        cost=cost,
        delta=delta,
        friction_coefficient=friction,
        virtual_constraints=constraints_,
        samples=samples,
        impulse=impulse,
        metrics=metrics,
        options=options,
        robot_urdf=urdf,
    )


#: What the reader's virtual-constraint checks read for a free gait (which has none; see
#: :func:`gait_fields`).
_NO_VIRTUAL_CONSTRAINTS = {
    "family": "cubic",
    "degree": 3,
    "q1_start": 1.0,
    "q1_end": 0.0,
    "coefficients": [[0.0] * 4] * 4,
    "control_points": None,
}


def _referenced_files(urdf: str) -> list[str]:
    """Files a URDF refers to (``<mesh filename=...>``, textures...), which building its
    geometries would read."""
    import xml.etree.ElementTree as ET

    return [e.get("filename") for e in ET.fromstring(urdf).iter() if e.get("filename")]


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return (
        "("
        + ", ".join("n" if n is None else str(n) for n in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return value
