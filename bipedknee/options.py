"""Options of the gait optimisation, with their documented defaults.

The seed (section IV-B) lists the constraints but gives none of their values; the defaults below
are this project's choices, each with its reason, and every one can be changed by the user.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from .exceptions import InvalidInput, UnknownParameter


@dataclass(frozen=True)
class MotorTemplate:
    """Torque-speed template of a motor and gearbox: ``|Gamma| <= stall_torque (1 - |w| / no_load_speed)``.

    The linear characteristic of a DC motor seen through its gearbox. Defaults: 250 N m at stall
    and 15 rad/s without load, about twice the peak knee and hip torques and speeds of human
    walking for a 67 kg body, so the template is reachable but not tight.

    Attributes:
        stall_torque: Torque at zero speed [N m].
        no_load_speed: Speed at zero torque [rad/s].
    """

    stall_torque: float = 250.0
    no_load_speed: float = 15.0

    def max_torque(self, speed: np.ndarray) -> np.ndarray:
        """Largest torque available at a joint speed [N m]."""
        return self.stall_torque * (1.0 - np.abs(speed) / self.no_load_speed)


@dataclass(frozen=True)
class GaitOptions:
    """Options of :func:`~bipedknee.optimize.optimize_gait`.

    Attributes:
        friction_coefficient: Coulomb friction at the feet, eqs. (33)-(34); 0.7 is rubber on dry
            concrete, a common value for walking robots.
        clearance: Height h of the swing-foot clearance quartic at mid-swing, eq. (35) [m]. 3 cm:
            a point foot without an ankle needs a margin above ground irregularities; human toe
            clearance is 1-2 cm with a much longer foot.
        step_length: Fix the step length [m] (``None``: free, the optimiser chooses it).
        max_delta: Optional upper bound on delta (``None``: unconstrained, as in the seed, which
            reports delta rather than constraining it).
        stance_knee_range, hip_range: Joint stops come from the robot description (knee stops)
            and from ``hip_range`` [rad] on theta2 and theta3 (``|theta| <= hip_range``).
        motor: Motor torque-speed template, applied to every actuator.
        min_landing_speed: Smallest downward speed of the swing foot at impact [m/s]: the foot must
            strike the ground, not graze it (a transversal impact, which the hybrid model and a
            real foot need); 5 cm/s.
        min_q1_rate: Smallest ``|dq1|`` allowed along the step, margin of eq. (31) [rad/s].
        min_step_angle: Smallest decrease of q1 over a step [rad].
        nodes: Chebyshev nodes of the step used by the optimiser; 16: the margins agree with an
            81-node evaluation to 5e-6 of their scales and C_W to 5e-6 (measured at 0.6 m/s,
            both robots), far below the tolerances; 12 nodes would be 1e-4.
        output_nodes: Nodes of the final gait's samples and metrics.
        check_points: Equally spaced points of the step where the path constraints (friction,
            clearance, joint stops, motor template, eqs. 31-32) are checked, by the optimiser and
            on the output grid alike: 161, a point every 0.6 % of the step.
        method: ``"SLSQP"`` (the seed's SQP) or ``"trust-constr"``.
        max_iterations: Iteration limit of the optimiser per start; 100: runs that have not
            converged by then have reached their cost and only polish (measured at 0.4 m/s).
        tolerance: Optimiser tolerance (SLSQP ftol) on the scaled objective C_W / (0.01 m g) and on
            the normalised constraints alike; 1e-4, ten times below ``feasibility_tolerance``:
            C_W changes by at most 0.015 % against 1e-7 (both robots at 0.6, 1.0 and 1.4 m/s).
        feasibility_tolerance: Largest normalised constraint violation accepted on the output grid
            (1e-3: 10 micrometres of clearance, 0.66 N of friction margin, 0.25 N m of torque).
        restarts: Deterministic restarts (the default guess after a warm start, then perturbed
            initial guesses) tried after the first start.
        restart_tolerance: The restarts stop as soon as the two cheapest feasible starts agree on
            C_W within this relative difference (the best one has been found twice); 0.5 %, well
            below the differences the study reports. 0 runs every restart.
    """

    friction_coefficient: float = 0.7
    clearance: float = 0.03
    step_length: float | None = None
    max_delta: float | None = None
    hip_range: float = 1.2
    motor: MotorTemplate = MotorTemplate()
    min_landing_speed: float = 0.05
    min_q1_rate: float = 0.05
    min_step_angle: float = 0.05
    nodes: int = 16
    output_nodes: int = 81
    check_points: int = 161
    method: str = "SLSQP"
    max_iterations: int = 100
    tolerance: float = 1e-4
    feasibility_tolerance: float = 1e-3
    restarts: int = 0
    restart_tolerance: float = 0.005

    def __post_init__(self):
        positive = (
            "friction_coefficient",
            "hip_range",
            "min_landing_speed",
            "min_q1_rate",
            "min_step_angle",
            "tolerance",
            "feasibility_tolerance",
        )
        for name in positive:
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not np.isfinite(value)
                or value <= 0
            ):
                raise InvalidInput(name, value, "a finite positive number")
        if not np.isfinite(self.clearance) or self.clearance < 0:
            raise InvalidInput("clearance", self.clearance, "a finite number >= 0 [m]")
        if self.step_length is not None and (
            not np.isfinite(self.step_length) or self.step_length <= 0
        ):
            raise InvalidInput("step_length", self.step_length, "None or a positive length [m]")
        if self.max_delta is not None and (not np.isfinite(self.max_delta) or self.max_delta <= 0):
            raise InvalidInput("max_delta", self.max_delta, "None or a positive number")
        if self.method not in ("SLSQP", "trust-constr"):
            raise InvalidInput("method", self.method, "'SLSQP' or 'trust-constr'")
        for name in ("nodes", "output_nodes", "check_points", "max_iterations"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 5:
                raise InvalidInput(name, value, "an integer >= 5")
        if not isinstance(self.restarts, (int, np.integer)) or self.restarts < 0:
            raise InvalidInput("restarts", self.restarts, "an integer >= 0")
        if (
            isinstance(self.restart_tolerance, bool)
            or not isinstance(self.restart_tolerance, (int, float))
            or not self.restart_tolerance >= 0
            or not np.isfinite(self.restart_tolerance)
        ):
            raise InvalidInput("restart_tolerance", self.restart_tolerance, "a finite number >= 0")
        if isinstance(self.motor, Mapping):
            object.__setattr__(self, "motor", MotorTemplate(**self.motor))
        if self.motor.stall_torque <= 0 or self.motor.no_load_speed <= 0:
            raise InvalidInput("motor", self.motor, "positive stall torque and no-load speed")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> GaitOptions:
        """Options from keyword arguments; unknown names raise :class:`UnknownParameter`."""
        names = {f.name for f in fields(cls)}
        for key in kwargs:
            if key not in names:
                raise UnknownParameter(key, names, context="optimize_gait")
        return cls(**kwargs)

    def with_changes(self, **kwargs: Any) -> GaitOptions:
        """A copy with some options changed."""
        return replace(self, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        return asdict(self)
