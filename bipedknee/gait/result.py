"""A gait: the result of a gait optimisation, its metrics (seed eqs. 30, 36, 37), its check.

:class:`Gait` holds one step of a cyclic gait (its samples, virtual constraints, impact and the
metrics measured on it), checks it against the oracle (:meth:`Gait.check`) and against the robot
it is shown on (:meth:`Gait.check_fit`), and prints its summary. Its file format
(``bipedknee-gait/3``) is :mod:`bipedknee.gait.gait_file`, whose constants and
:func:`~bipedknee.gait.gait_file.robot_record` this module re-exports.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import GaitFileError, InvalidInput
from .gait_file import (
    COEFFICIENT_TOLERANCE,
    GAIT_FORMAT,
    GAIT_FORMATS_READ,
    MAX_GAIT_FILE_BYTES,
    MAX_GAIT_PERIOD,
    MAX_GAIT_SAMPLES,
    REQUIRED_METRICS,
    SAMPLE_TIME_TOLERANCE,
    check_file_record,
    gait_fields,
    gait_to_dict,
    read_gait_file,
    robot_record,
    write_gait_file,
)
from .virtual_constraints import VirtualConstraints

if TYPE_CHECKING:  # pragma: no cover
    from .reference import GaitCheck

__all__ = [
    "ACTUATORS",
    "COEFFICIENT_TOLERANCE",
    "GAIT_FORMAT",
    "GAIT_FORMATS_READ",
    "MAX_GAIT_FILE_BYTES",
    "MAX_GAIT_PERIOD",
    "MAX_GAIT_SAMPLES",
    "REQUIRED_METRICS",
    "SAMPLE_TIME_TOLERANCE",
    "Gait",
    "GaitSamples",
    "robot_record",
]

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
            from .free_check import check_free_gait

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
    def floquet(self) -> Mapping[str, Any] | None:
        """The recorded Floquet measure of the gait's closed loop (``metrics["stability"]
        ["floquet"]``, :func:`bipedknee.gait.floquet.floquet_multipliers`: its ``max_modulus``,
        multipliers, controller and gains), or ``None`` when the gait has none (a
        virtual-constraint gait, whose stability is :attr:`delta`, or a file written without)."""
        stability = self.metrics.get("stability")
        record = stability.get("floquet") if isinstance(stability, Mapping) else None
        return record if isinstance(record, Mapping) else None

    @property
    def floquet_max(self) -> float | None:
        """The largest modulus of the recorded Floquet multipliers (:attr:`floquet`) [1], or
        ``None``; the orbit is stable under the recorded controller when it is below 1."""
        record = self.floquet
        value = None if record is None else record.get("max_modulus")
        return None if value is None else float(value)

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
        """The gait as the JSON-ready dictionary of the file format
        (:func:`~bipedknee.gait.gait_file.gait_to_dict`)."""
        return gait_to_dict(self)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the gait file atomically (JSON, format ``bipedknee-gait/3``)."""
        return write_gait_file(self, path)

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
                version 1 file that names its robot by a path is read (see
                :mod:`~bipedknee.gait.gait_file`).
            check_robot: With ``robot``: check that the gait belongs to it first
                (:meth:`check_fit`: the file's recorded description, unless it is a version 1
                path, and the samples against the robot's dynamics). False takes the gait as
                the robot's without a check.

        Raises:
            GaitFileError: Another format version, a missing field, a value that is not finite,
                of the wrong shape or out of its bounds, or a robot recorded by path.
            RobotMismatch: The gait does not belong to ``robot`` (with ``check_robot``).
        """
        fields = gait_fields(data, path, robot)
        gait = cls(**{**fields, "samples": GaitSamples(**fields["samples"])})
        if robot is not None:
            if not isinstance(check_robot, bool):
                raise InvalidInput("check_robot", check_robot, "True or False")
            if check_robot:
                check_file_record(data, robot, path)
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
        return cls.from_dict(read_gait_file(path), path, robot=robot, check_robot=check_robot)

    def _floquet_lines(self) -> list[str]:
        """The summary's line of the Floquet measure (a free gait's stability), if recorded."""
        record = self.floquet
        if record is None:
            return []
        if record.get("max_modulus") is None:
            return [f"floquet max      not measured: {record.get('reason')}"]
        kp, kd = record["gains"]
        verdict = "stable" if record["max_modulus"] < 1 else "unstable"
        return [
            f"floquet max      {record['max_modulus']:.4f} ({verdict} under {record['controller']}"
            f" control, Kp {kp:g} 1/s^2, Kd {kd:g} 1/s; high-gain limit "
            f"{record['high_gain_limit']:.4f})"
        ]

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
            *self._floquet_lines(),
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
