"""Gait results, their metrics (seed eqs. 30, 36, 37) and the gait file format.

A gait file is JSON with the layout ``bipedknee-gait/3``::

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
robot.

**A gait file is data.** It records its robot either as a built-in name (``"revolute"``,
``"fourbar"``) with its xacro arguments (``robot_urdf`` null), or, for any other robot, as the full
URDF text it was computed with (``robot`` is then only a label; a URDF that refers to a mesh or
any other file is refused when read). It never names a file: loading a gait never renders a xacro
file (a xacro file is a program) and never reads another file.
:meth:`Gait.load_robot` rebuilds the robot from that record.

The virtual constraints are the seed's cubics (``"family": "cubic"``, degree 3, evaluated from
their ``coefficients`` in powers of q1) or Bezier polynomials of degree 4-8 in the normalised q1
(``"family": "bezier"``, evaluated from their ``control_points``; ``coefficients`` then records
the same polynomials in powers of q1 for other tools). Version 2 (``bipedknee-gait/2``: the
cubics' ``coefficients`` only, no family) is still read, as cubics.

Version 1 (``bipedknee-gait/1``, no ``robot_urdf``) is still read, when its ``robot`` is a
built-in name. A version 1 file whose ``robot`` is a path (to a xacro or URDF file) is refused:
loading it used to render that file. If you trust the file it names, build the robot yourself and
pass it: ``Gait.load(path, robot=load_biped(that_path))`` (saving the result writes version 2,
with the URDF inside).

Loading checks every field (finite numbers, shapes, ``t`` increasing from 0 to ``period``,
positive period and step length) and bounds the sizes (:data:`MAX_GAIT_PERIOD`,
:data:`MAX_GAIT_SAMPLES`, :data:`MAX_GAIT_FILE_BYTES`).
"""

from __future__ import annotations

import json
import math
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write_text
from ..exceptions import GaitFileError, InvalidInput
from .options import BEZIER_DEGREES
from .virtual_constraints import VirtualConstraints

if TYPE_CHECKING:  # pragma: no cover
    from .reference import GaitCheck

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

#: Actuator names, in the order of Gamma.
ACTUATORS = ("stance_knee", "stance_hip", "swing_hip", "swing_knee")


@dataclass(frozen=True)
class GaitSamples:
    """Time samples of one step, just after an impact to just before the next (inclusive).

    Attributes:
        t: Time [s], shape (n,).
        q: Theta [rad], (n, 5).
        dq: Theta rate [rad/s], (n, 5).
        ddq: Theta acceleration [rad/s^2], (n, 5).
        torque: Motor torques Gamma [N m], (n, 4).
        actuated_velocity: Rates of the actuated angles [rad/s], (n, 4).
        ground_reaction: Stance-foot reaction (Rx, Rz) [N], (n, 2).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    torque: np.ndarray
    actuated_velocity: np.ndarray
    ground_reaction: np.ndarray

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GaitSamples):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in self.__dataclass_fields__
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def power(self) -> np.ndarray:
        """Mechanical power of each actuator Gamma_i * alpha_i dot [W], (n, 4)."""
        return self.torque * self.actuated_velocity


@dataclass(frozen=True)
class Gait:
    """An energy-optimal cyclic gait and everything measured on it.

    Attributes:
        robot: Robot name: a built-in name when ``robot_urdf`` is ``None``, else a label.
        robot_parameters: Xacro arguments the robot was built with.
        speed: Walking speed = step length / period [m/s].
        step_length: Distance between the feet at impact [m].
        period: Step duration [s].
        cost: C_W of eq. (30), actuator energy per distance [J/m].
        delta: Impact ratio sigma+/sigma- (eq. 29); the orbit is stable when ``|delta| < 1``.
            ``None`` for a free gait (``family == "free"``): delta belongs to the hybrid zero
            dynamics of virtual constraints, which a free gait has not.
        friction_coefficient: Friction coefficient used by the constraints.
        virtual_constraints: The polynomials of q1 the joints follow (the seed's cubics or
            Bezier polynomials, ``GaitOptions.bezier_degree``); ``None`` for a free gait, whose
            collocation mesh is ``metrics["free_trajectory"]`` (:mod:`bipedknee.gait.free`).
        samples: Time samples of the step.
        impulse: Impulsive reaction (Ix, Iz) on the landing foot [N s].
        metrics: Energies, psi (eq. 36), Delta_H (eq. 37), constraint margins, optimiser summary.
        options: Gait options used.
        robot_urdf: The URDF text of the robot (with its ``<bipedknee>`` element) when it is not a
            built-in robot, else ``None``; see :meth:`load_robot`.
        result: SciPy's ``OptimizeResult`` (not saved to files).
    """

    robot: str
    robot_parameters: Mapping[str, Any]
    speed: float
    step_length: float
    period: float
    cost: float
    delta: float | None
    friction_coefficient: float
    virtual_constraints: VirtualConstraints | None
    samples: GaitSamples
    impulse: np.ndarray
    metrics: Mapping[str, Any]
    options: Mapping[str, Any]
    robot_urdf: str | None = field(default=None, repr=False)
    result: Any = field(default=None, compare=False, repr=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Gait):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    @property
    def family(self) -> str:
        """``"free"`` for a free-trajectory gait, else the virtual constraints' family."""
        return "free" if self.virtual_constraints is None else self.virtual_constraints.family

    # ------------------------------------------------------------------ checks
    @property
    def constraint_margins(self) -> dict[str, float]:
        """Smallest margin of each constraint, normalised by its scale (>= 0 when satisfied)."""
        return {k: v["margin"] / v["scale"] for k, v in self.metrics["constraints"].items()}

    def max_violation(self) -> float:
        """Largest normalised constraint violation (0 when every constraint holds, NaN when a
        stored margin is not finite), by :func:`bipedknee.gait.constraints.max_violation`."""
        from .constraints import max_violation

        return max_violation(*self._scaled_margins())

    def is_feasible(self, tol: float = 1e-3) -> bool:
        """Whether every constraint holds within ``tol`` (normalised) and the orbit exists
        (:func:`bipedknee.gait.constraints.is_feasible`, the one definition of feasible)."""
        from .constraints import is_feasible

        return bool(is_feasible(*self._scaled_margins(), tol) and np.isfinite(self.cost))

    def _scaled_margins(self) -> tuple[list[float], list[float]]:
        """The stored worst margins divided by their scales: (inequalities, equalities)."""
        entries = self.metrics["constraints"].values()
        scaled = [(e.get("type", "ineq"), e["margin"] / e["scale"]) for e in entries]
        return [v for k, v in scaled if k != "eq"], [v for k, v in scaled if k == "eq"]

    def check(self, biped: Any, tolerance: float = 1e-6, speed: float | None = None) -> GaitCheck:
        """Recompute every margin from the gait's samples and parameters through the oracle.

        The self-check that does not trust the stored margins: the oracle
        (:mod:`bipedknee.gait.reference`, NumPy and Pinocchio, no compiled code) evaluates the
        recorded parameters on as many nodes as the gait has samples; the samples must be its
        samples, and the margins recomputed from the samples (torques, joint rates, reaction,
        configurations, the swing foot by forward kinematics of ``q``, sigma = f dq1 of eq. 14)
        must agree with the stored ones and be feasible (``options["feasibility_tolerance"]``).

        Args:
            biped: The gait's robot (:meth:`load_robot`).
            tolerance: Largest normalised disagreement accepted (margins against the stored ones,
                relative to each group's scale; samples against the oracle's, relative to each
                array's largest value).
            speed: The walking speed the gait was optimised for [m/s] (default: ``speed`` less
                the stored residual of the speed equality; a gait records d / T).

        Returns:
            A :class:`~bipedknee.gait.reference.GaitCheck` (``ok``, ``reason``, worst margins).

        Raises:
            InvalidInput: ``biped`` is not a Biped, or ``tolerance`` is not positive.
        """
        if self.virtual_constraints is None:  # a free gait: no parameters for the oracle
            from .free import check_free_gait

            return check_free_gait(self, biped, tolerance, speed)
        from .reference import check_gait

        return check_gait(self, biped, tolerance, speed)

    def check_fit(self, biped: Any, tolerance: float | None = None) -> GaitCheck:
        """Check that this gait belongs to a robot before it is shown or simulated on it.

        Its recorded description must be the robot's, and its samples must satisfy the robot's
        equations of motion: the oracle of :meth:`check` recomputes the step on ``biped`` and the
        samples must agree within ``tolerance`` (see :mod:`bipedknee.gait.fit`).

        Args:
            biped: The robot.
            tolerance: Largest normalised difference of the samples [1] (default
                :data:`~bipedknee.gait.fit.FIT_TOLERANCE`).

        Returns:
            The oracle's :class:`~bipedknee.gait.reference.GaitCheck`.

        Raises:
            RobotMismatch: The description or the dynamics check failed (its ``check`` says
                which).
            InvalidInput: ``biped`` is not a Biped, or ``tolerance`` is not positive.
        """
        from .fit import FIT_TOLERANCE, check_fit

        return check_fit(self, biped, FIT_TOLERANCE if tolerance is None else tolerance)

    @property
    def energies(self) -> dict[str, float]:
        """Energy of each actuator over the step, integral of ``|Gamma_i alpha_i dot| dt`` [J]."""
        return dict(self.metrics["energy"])

    @property
    def psi(self) -> dict[str, float]:
        """Share psi_i of each actuator in the step's actuator energy (eq. 36)."""
        return dict(self.metrics["psi"])

    @property
    def delta_h(self) -> float:
        """Vertical excursion of the centre of mass, max z_G - min z_G (eq. 37) [m]."""
        return float(self.metrics["delta_h"])

    @property
    def impulse_norm(self) -> float:
        """Norm of the impact impulse [N s]."""
        return float(np.linalg.norm(self.impulse))

    # ------------------------------------------------------------------ robot
    def load_robot(self, **overrides: Any):
        """The :class:`~bipedknee.model.biped.Biped` this gait was computed for, rebuilt from its record.

        A built-in robot is loaded by name with the recorded xacro arguments (``overrides``
        replace some of them); another robot is rebuilt from the recorded URDF text by
        :meth:`Biped.from_urdf <bipedknee.model.biped.Biped.from_urdf>`. No file named by the gait is
        read and no xacro file other than the installed built-in ones is rendered.

        Args:
            overrides: Xacro arguments over the recorded ones (built-in robots only).

        Raises:
            GaitFileError: The gait names a robot that is not built in and records no URDF.
            UnknownParameter: ``overrides`` for a robot recorded as URDF text (it has no xacro
                arguments) or not declared by the built-in robot.
        """
        from ..exceptions import UnknownParameter
        from ..model.biped import Biped, load_biped
        from ..model.description import ROBOT_FILES

        if self.robot_urdf is not None:
            if overrides:
                raise UnknownParameter(
                    next(iter(overrides)), (), context=f"the URDF recorded for {self.robot!r}"
                )
            return Biped.from_urdf(self.robot_urdf, name=self.robot)
        if not isinstance(self.robot, str) or self.robot not in ROBOT_FILES:
            raise GaitFileError(
                "<gait>",
                f"robot {self.robot!r} is not a built-in robot ({', '.join(sorted(ROBOT_FILES))}) "
                "and the gait records no URDF; a gait never names a file to load (a xacro file "
                "is a program): build the robot with load_biped(path) and pass it as robot=",
            )
        return load_biped(self.robot, **{**dict(self.robot_parameters), **overrides})

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The gait as the JSON-ready dictionary of the file format."""
        s = self.samples
        vc = self.virtual_constraints
        return {
            "format": GAIT_FORMAT,
            "robot": self.robot,
            "robot_parameters": _jsonable(dict(self.robot_parameters)),
            "robot_urdf": self.robot_urdf,
            "speed": float(self.speed),
            "step_length": float(self.step_length),
            "period": float(self.period),
            "cost": float(self.cost),
            "delta": None if self.delta is None else float(self.delta),
            "friction_coefficient": float(self.friction_coefficient),
            "virtual_constraints": None
            if vc is None
            else {
                "family": vc.family,
                "degree": vc.degree,
                "q1_start": float(vc.q1_start),
                "q1_end": float(vc.q1_end),
                "coefficients": vc.coefficients.tolist(),
                "control_points": (
                    None if vc.control_points is None else vc.control_points.tolist()
                ),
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
            "impact": {"impulse": [float(v) for v in self.impulse]},
            "metrics": _jsonable(self.metrics),
            "options": _jsonable(self.options),
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gait file atomically (JSON, format ``bipedknee-gait/3``)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        atomic_write_text(path, text + "\n")
        return path

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        path: Any = "<dict>",
        robot: Any = None,
        check_robot: bool = True,
    ) -> Gait:
        """Build a gait from the file dictionary, checking every field.

        Args:
            data: The dictionary (``bipedknee-gait/3``, ``/2`` or ``/1``).
            path: Where it came from, for the error messages.
            robot: A :class:`~bipedknee.model.biped.Biped` that this gait belongs to; its record
                (built-in name and arguments, or URDF text) replaces the file's. This is how a
                version 1 file that names its robot by a path is read (see the module docstring).
            check_robot: With ``robot``: check that the gait belongs to it first
                (:meth:`check_fit`: the file's recorded description, unless it is a version 1
                path, and the samples against the robot's dynamics). False takes the gait as
                the robot's without a check.

        Raises:
            GaitFileError: Another format version, a missing field, a value that is not finite,
                of the wrong shape or out of its bounds, or a robot recorded by path.
            RobotMismatch: The gait does not belong to ``robot`` (with ``check_robot``).
        """
        gait = _read_gait(cls, data, path, robot)
        if robot is not None:
            if not isinstance(check_robot, bool):
                raise InvalidInput("check_robot", check_robot, "True or False")
            if check_robot:
                _check_file_record(data, robot, path)
                from .fit import check_fit

                check_fit(gait, robot, description=False)  # the record was just replaced
        return gait

    @classmethod
    def load(cls, path: str | os.PathLike, robot: Any = None, check_robot: bool = True) -> Gait:
        """Read a gait file.

        Args:
            path: The file.
            robot: A :class:`~bipedknee.model.biped.Biped` that replaces the file's robot record (see
                :meth:`from_dict`).
            check_robot: With ``robot``: check that the gait belongs to it (see
                :meth:`from_dict`; the oracle's step adds 0.05-0.15 s to the load).

        Raises:
            GaitFileError: The file is missing, too large, not JSON, of another format version,
                or holds an invalid field (see :meth:`from_dict`).
            RobotMismatch: The gait does not belong to ``robot`` (with ``check_robot``).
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
        return cls.from_dict(data, path, robot=robot, check_robot=check_robot)

    def summary(self) -> str:
        """A one-screen text summary."""
        lines = [
            f"robot            {self.robot}",
            f"speed            {self.speed:.4f} m/s",
            f"step length      {self.step_length:.4f} m",
            f"period           {self.period:.4f} s",
            f"C_W              {self.cost:.3f} J/m",
            f"delta            {self.delta:.4f} ({'stable' if abs(self.delta) < 1 else 'unstable'})"
            if self.delta is not None
            else "delta            none (a free gait has no hybrid zero dynamics)",
            f"Delta_H          {self.delta_h * 1000:.2f} mm",
            f"impulse norm     {self.impulse_norm:.3f} N s",
            "psi              " + ", ".join(f"{k} {v:.3f}" for k, v in self.psi.items()),
            f"max violation    {self.max_violation():.2e}",
            f"feasible         {self.is_feasible()}",
            f"virtual constr.  {self.virtual_constraints.family}, degree "
            f"{self.virtual_constraints.degree}"
            if self.virtual_constraints is not None
            else f"family           free ({self.metrics['free_trajectory']['scheme']}, "
            f"{self.metrics['free_trajectory']['intervals']} intervals)",
        ]
        chain = self.metrics.get("chain")
        if isinstance(chain, list) and chain and all(isinstance(c, Mapping) for c in chain):
            costs = [c.get("cost") for c in chain] + [self.cost]
            lines.append(
                f"chain            degree {chain[0].get('degree')} -> "
                f"{self.virtual_constraints.degree}: "
                + ", ".join("-" if not isinstance(c, (int, float)) else f"{c:.2f}" for c in costs)
                + f" J/m; start {self.metrics.get('start')}"
            )
        search = self.metrics.get("search")
        if isinstance(search, Mapping) and "distinct_optima" in search:
            costs = search.get("optima_costs") or []
            span = f" ({min(costs):.2f}-{max(costs):.2f} J/m)" if len(costs) > 1 else ""
            lines.append(
                f"search           {search.get('mode')}, {search.get('starts')} starts, "
                f"{search['distinct_optima']} distinct optima{span}"
            )
        return "\n".join(lines)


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


def _check_file_record(data: Mapping[str, Any], biped: Any, path: Any) -> None:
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


def _read_gait(cls: type, data: Any, path: Any, robot: Any) -> Gait:
    """The checks of :meth:`Gait.from_dict`."""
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
    missing = [k for k in GaitSamples.__dataclass_fields__ if k not in smp]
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
    widths = {"q": 5, "dq": 5, "ddq": 5, "torque": 4, "actuated_velocity": 4, "ground_reaction": 2}
    arrays = {k: array(f"samples.{k}", smp[k], (n, w)) for k, w in widths.items()}
    samples = GaitSamples(t=t, **arrays)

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
    if free:
        if delta is not None:
            raise fail(f"delta is {delta!r}, expected null for a free gait (no zero dynamics)")
        from .free import free_record

        free_record(metrics, fail)
    return cls(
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
#: :func:`_read_gait`).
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
