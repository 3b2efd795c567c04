"""Gait results, their metrics (seed eqs. 30, 36, 37) and the gait file format.

A gait file is JSON with the layout ``bipedknee-gait/1``::

    {"format": "bipedknee-gait/1", "robot": name, "robot_parameters": {xacro arguments},
     "speed": m/s, "step_length": m, "period": s, "cost": C_W in J/m, "delta": float,
     "friction_coefficient": float,
     "virtual_constraints": {"q1_start": rad, "q1_end": rad,
                             "coefficients": [[a0, a1, a2, a3] for theta1..theta4]},
     "samples": {"t": [...], "q": [[theta1, theta2, theta3, theta4, q1], ...], "dq": [...],
                 "ddq": [...], "torque": [[Gamma1..Gamma4], ...],
                 "actuated_velocity": [[4 values], ...], "ground_reaction": [[Rx, Rz], ...]},
     "impact": {"impulse": [Ix, Iz]}, "metrics": {...}, "options": {...}}

Samples run from just after one impact to just before the next, inclusive, in time order, in the
seed's coordinates. ``actuated_velocity`` is (alpha1dot, theta2dot, theta3dot, alpha2dot) for the
four-bar robot and the theta rates for the revolute robot.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .description import atomic_write_text
from .exceptions import GaitFileError
from .trajectory import VirtualConstraints

#: Format tag of gait files written by this version.
GAIT_FORMAT = "bipedknee-gait/1"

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
        robot: Robot name.
        robot_parameters: Xacro arguments the robot was built with.
        speed: Walking speed = step length / period [m/s].
        step_length: Distance between the feet at impact [m].
        period: Step duration [s].
        cost: C_W of eq. (30), actuator energy per distance [J/m].
        delta: Impact ratio sigma+/sigma- (eq. 29); the orbit is stable when ``|delta| < 1``.
        friction_coefficient: Friction coefficient used by the constraints.
        virtual_constraints: The cubic polynomials of q1.
        samples: Time samples of the step.
        impulse: Impulsive reaction (Ix, Iz) on the landing foot [N s].
        metrics: Energies, psi (eq. 36), Delta_H (eq. 37), constraint margins, optimiser summary.
        options: Gait options used.
        result: SciPy's ``OptimizeResult`` (not saved to files).
    """

    robot: str
    robot_parameters: Mapping[str, Any]
    speed: float
    step_length: float
    period: float
    cost: float
    delta: float
    friction_coefficient: float
    virtual_constraints: VirtualConstraints
    samples: GaitSamples
    impulse: np.ndarray
    metrics: Mapping[str, Any]
    options: Mapping[str, Any]
    result: Any = field(default=None, compare=False, repr=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Gait):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ checks
    @property
    def constraint_margins(self) -> dict[str, float]:
        """Smallest margin of each constraint, normalised by its scale (>= 0 when satisfied)."""
        return {k: v["margin"] / v["scale"] for k, v in self.metrics["constraints"].items()}

    def max_violation(self) -> float:
        """Largest normalised constraint violation (0 when every constraint holds)."""
        worst = 0.0
        for entry in self.metrics["constraints"].values():
            margin = entry["margin"] / entry["scale"]
            if entry.get("type", "ineq") == "eq":
                worst = max(worst, abs(margin))
            else:
                worst = max(worst, -margin)
        return worst

    def is_feasible(self, tol: float = 1e-3) -> bool:
        """Whether every constraint holds within ``tol`` (normalised) and the orbit exists."""
        return bool(self.max_violation() <= tol and np.isfinite(self.cost))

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

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The gait as the JSON-ready dictionary of the file format."""
        s = self.samples
        vc = self.virtual_constraints
        return {
            "format": GAIT_FORMAT,
            "robot": self.robot,
            "robot_parameters": dict(self.robot_parameters),
            "speed": float(self.speed),
            "step_length": float(self.step_length),
            "period": float(self.period),
            "cost": float(self.cost),
            "delta": float(self.delta),
            "friction_coefficient": float(self.friction_coefficient),
            "virtual_constraints": {
                "q1_start": float(vc.q1_start),
                "q1_end": float(vc.q1_end),
                "coefficients": vc.coefficients.tolist(),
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
        """Write the gait file atomically (JSON, format ``bipedknee-gait/1``)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        atomic_write_text(path, text + "\n")
        return path

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: Any = "<dict>") -> Gait:
        """Build a gait from the file dictionary.

        Raises:
            GaitFileError: Another format version or missing/invalid fields.
        """
        if not isinstance(data, Mapping):
            raise GaitFileError(path, "top level is not a JSON object")
        fmt = data.get("format")
        if fmt != GAIT_FORMAT:
            raise GaitFileError(path, f"format {fmt!r} is not supported (expected {GAIT_FORMAT!r})")
        try:
            vc = data["virtual_constraints"]
            smp = data["samples"]
            samples = GaitSamples(
                **{k: np.asarray(smp[k], dtype=float) for k in GaitSamples.__dataclass_fields__}
            )
            gait = cls(
                robot=str(data["robot"]),
                robot_parameters=dict(data["robot_parameters"]),
                speed=float(data["speed"]),
                step_length=float(data["step_length"]),
                period=float(data["period"]),
                cost=float(data["cost"]),
                delta=float(data["delta"]),
                friction_coefficient=float(data["friction_coefficient"]),
                virtual_constraints=VirtualConstraints(
                    float(vc["q1_start"]), float(vc["q1_end"]), np.asarray(vc["coefficients"])
                ),
                samples=samples,
                impulse=np.asarray(data["impact"]["impulse"], dtype=float),
                metrics=dict(data["metrics"]),
                options=dict(data["options"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise GaitFileError(path, f"invalid gait file: {type(exc).__name__}: {exc}") from exc
        n = samples.t.shape[0]
        shapes = {
            "q": (n, 5),
            "dq": (n, 5),
            "ddq": (n, 5),
            "torque": (n, 4),
            "actuated_velocity": (n, 4),
            "ground_reaction": (n, 2),
        }
        for key, shape in shapes.items():
            if getattr(samples, key).shape != shape:
                raise GaitFileError(
                    path, f"samples.{key} has shape {getattr(samples, key).shape}, expected {shape}"
                )
        if gait.impulse.shape != (2,):
            raise GaitFileError(path, "impact.impulse must hold 2 numbers")
        return gait

    @classmethod
    def load(cls, path: str | os.PathLike) -> Gait:
        """Read a gait file.

        Raises:
            GaitFileError: The file is missing, not JSON, or of another format version.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise GaitFileError(path, f"cannot read: {exc.strerror or exc}") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GaitFileError(path, f"not valid JSON ({exc})") from exc
        return cls.from_dict(data, path)

    def summary(self) -> str:
        """A one-screen text summary."""
        lines = [
            f"robot            {self.robot}",
            f"speed            {self.speed:.4f} m/s",
            f"step length      {self.step_length:.4f} m",
            f"period           {self.period:.4f} s",
            f"C_W              {self.cost:.3f} J/m",
            f"delta            {self.delta:.4f} ({'stable' if abs(self.delta) < 1 else 'unstable'})",
            f"Delta_H          {self.delta_h * 1000:.2f} mm",
            f"impulse norm     {self.impulse_norm:.3f} N s",
            "psi              " + ", ".join(f"{k} {v:.3f}" for k, v in self.psi.items()),
            f"max violation    {self.max_violation():.2e}",
            f"feasible         {self.is_feasible()}",
        ]
        return "\n".join(lines)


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
