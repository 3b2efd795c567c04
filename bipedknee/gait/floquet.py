"""The Floquet multipliers of a gait's hybrid return map under a controller.

The stability criterion delta of eq. (29) belongs to the hybrid zero dynamics of virtual
constraints: the zero dynamics' return map of sigma^2 has the multiplier ``delta^2`` (eq. 28). A
free gait has no zero dynamics, so its stability is measured on the full-order closed loop
instead: the return map ``P`` of the closed-loop hybrid system (:mod:`.closed_loop`, the
``"tracking"`` controller for a free gait) from the Poincare section just after the impact to
itself, linearised at the gait's post-impact state ``x*`` (its first sample).

**The section.** The post-impact states are those with the new swing foot (the old stance
foot) on the ground, ``g(Theta) = 0`` (g: the swing foot's height): a 9-dimensional section,
transversal to the flow (the rear foot lifts off, ``rear_foot_liftoff``). The Jacobian is taken
in an orthonormal basis of its tangent space at ``x*`` in the scaled state ``(Theta [rad],
period * dTheta [rad])``, so the section's own direction carries no multiplier. Its 9
eigenvalues are the Floquet multipliers; the orbit is exponentially stable under that controller
when the largest modulus (:attr:`FloquetResult.max_modulus`, reported as ``floquet_max``, never
as delta) is below 1.

**The derivatives.** Central differences of the simulated map with the step :data:`FLOQUET_STEP`
along each basis vector (18 simulated steps) at the integration tolerance :data:`FLOQUET_RTOL`.

**What they depend on.** The multipliers belong to the closed loop, not to the gait alone: they
change with the controller and its gains, which are recorded beside them. Under the ``"hzd"``
controller of a virtual-constraint gait, ``delta^2`` is one of them (the zero dynamics are
invariant) and the others vanish as the gains grow; under high-gain ``"tracking"`` of any gait
the largest tends to :attr:`FloquetResult.high_gain_limit`, ``(sigma+ / sigma-)^2`` of the
gait's own impact (see :mod:`.closed_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..model.biped import Biped
from ..model.impact import impact
from .closed_loop import DEFAULT_GAINS, closed_loop
from .result import Gait

#: Central-difference step in the scaled state (angles [rad], period x rates [rad]). Measured on
#: the revolute cubic gait at 1.0 m/s under the default tracking gains: the largest multipliers
#: move by 5e-6 and 5e-5 at a step of 1e-4 (truncation, of the step squared; 5e-4 at 1e-3) and
#: by 1e-7 and 1e-6 between 1e-5 and 1e-6, where the integration error (rtol 1e-10 or 1e-11
#: alike) begins to show.
FLOQUET_STEP = 1e-5

#: Integration tolerance (relative and absolute) of the simulated return map: the differences of
#: the map over :data:`FLOQUET_STEP` must stand far above the integration error.
FLOQUET_RTOL = 1e-10


@dataclass(frozen=True)
class FloquetResult:
    """The linearised return map of a gait's closed loop at its post-impact state.

    Attributes:
        multipliers: The Floquet multipliers (eigenvalues of :attr:`jacobian`), by decreasing
            modulus, (9,) complex.
        jacobian: The return map's Jacobian on the section's tangent space, in the scaled state
            (see the module), (9, 9).
        controller: The controller of the closed loop (``"hzd"`` or ``"tracking"``).
        gains: Its (Kp [1/s^2], Kd [1/s]).
        step: The central-difference step (scaled state).
        rtol: The integration tolerance.
        fixed_point_residual: ``max |P(x*) - x*|`` in the scaled state: how far the gait's
            post-impact state is from a fixed point of the closed loop (the integration error
            for a virtual-constraint gait; the collocation error for a free gait).
        section_residual: Largest component of the map's derivative across the section (the
            image of the map lies on the section: zero up to the differences' error).
        high_gain_limit: ``(sigma+ / sigma-)^2`` of the gait's own impact, which the largest
            multiplier approaches under high-gain ``"tracking"`` (not a delta: a free gait has
            no virtual constraints; for a virtual-constraint gait it equals ``delta^2``).
    """

    multipliers: np.ndarray
    jacobian: np.ndarray
    controller: str
    gains: tuple[float, float]
    step: float
    rtol: float
    fixed_point_residual: float
    section_residual: float
    high_gain_limit: float

    @property
    def max_modulus(self) -> float:
        """The largest modulus of the multipliers (``floquet_max``) [1]."""
        return float(np.abs(self.multipliers).max())

    @property
    def stable(self) -> bool:
        """Whether every multiplier lies inside the unit circle (under this controller)."""
        return self.max_modulus < 1.0

    def to_dict(self) -> dict[str, Any]:
        """The record a gait file keeps (``metrics["stability"]["floquet"]``)."""
        return {
            "max_modulus": self.max_modulus,
            "multipliers_real": self.multipliers.real.tolist(),
            "multipliers_imag": self.multipliers.imag.tolist(),
            "controller": self.controller,
            "gains": list(self.gains),
            "step": self.step,
            "rtol": self.rtol,
            "fixed_point_residual": self.fixed_point_residual,
            "section_residual": self.section_residual,
            "high_gain_limit": self.high_gain_limit,
        }


def floquet_multipliers(
    gait: Gait,
    gains=DEFAULT_GAINS,
    controller: str | None = None,
    robot: Biped | None = None,
    step: float = FLOQUET_STEP,
    rtol: float = FLOQUET_RTOL,
) -> FloquetResult:
    """The Floquet multipliers of a gait's hybrid return map under a controller (see the module).

    The full-order return map of the closed loop, whose fixed point is stable when every
    multiplier lies inside the unit circle: on the zero dynamics of virtual constraints it
    reduces to the seed's map of eq. (28), whose multiplier is delta^2 (eq. 29).

    Args:
        gait: The gait (either family).
        gains: (Kp [1/s^2], Kd [1/s]) of the controller
            (:data:`~bipedknee.gait.closed_loop.DEFAULT_GAINS`).
        controller: ``"hzd"`` or ``"tracking"`` (default: ``"hzd"`` for a virtual-constraint
            gait, ``"tracking"`` for a free gait).
        robot: The gait's robot (default: rebuilt from its record, :meth:`Gait.load_robot`; the
            caller vouches that the gait belongs to it).
        step: Central-difference step in the scaled state.
        rtol: Integration tolerance of the simulated map.

    Returns:
        The :class:`FloquetResult`; it costs 19 simulated steps (2-20 s).

    Raises:
        InvalidInput: A bad argument (:func:`~bipedknee.gait.closed_loop.closed_loop`), a step
            that is not in (0, 0.01], or a closed loop that falls within a step from the gait's
            post-impact state or from a perturbed one.
    """
    from scipy.linalg import null_space

    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a bipedknee Gait")
    if robot is not None and not isinstance(robot, Biped):
        raise InvalidInput("robot", robot, "a Biped (see bipedknee.load_biped) or None")
    step = as_positive(step, "step")
    if step > 1e-2:
        raise InvalidInput("step", step, "a central-difference step in (0, 0.01]")
    biped = robot if robot is not None else gait.load_robot()
    loop = closed_loop(gait, biped, controller, gains, rtol)
    scale = np.concatenate([np.ones(5), np.full(5, gait.period)])  # scaled = scale * state
    x_star = np.concatenate([gait.samples.q[0], gait.samples.dq[0]])

    def return_map(x: np.ndarray, what: str) -> np.ndarray:
        outcome = loop.step(x)
        if not outcome.landed:
            raise InvalidInput(
                what,
                step if what == "step" else loop.gains,
                "a closed loop that lands the swing foot within a step from the gait's "
                f"post-impact state{' perturbed by the step' if what == 'step' else ''} (it "
                f"fell under {loop.controller} with gains {loop.gains})",
            )
        return outcome.z_next * scale

    image = return_map(x_star, "gains")
    end = impact(biped, gait.samples.q[-1], gait.samples.dq[-1])
    normal = np.concatenate([biped.swing_foot(x_star[:5], x_star[5:])[2][1], np.zeros(5)])
    basis = null_space(normal[None, :])  # (10, 9), orthonormal, tangent to the section
    columns = []
    for b in basis.T:
        dx = step * b / scale
        columns.append(
            (return_map(x_star + dx, "step") - return_map(x_star - dx, "step")) / (2 * step)
        )
    full = np.array(columns).T  # (10, 9): the derivative along the tangent basis
    unit = normal / np.linalg.norm(normal)
    jacobian = basis.T @ full
    eig = np.linalg.eigvals(jacobian)
    return FloquetResult(
        multipliers=eig[np.argsort(-np.abs(eig), kind="stable")],
        jacobian=jacobian,
        controller=loop.controller,
        gains=loop.gains,
        step=step,
        rtol=loop.rtol,
        fixed_point_residual=float(np.max(np.abs(image - x_star * scale))),
        section_residual=float(np.max(np.abs(unit @ full))),
        high_gain_limit=float((end.sigma_plus / end.sigma_minus) ** 2),
    )


#: The fields of a gait file's ``metrics["stability"]["floquet"]`` (:meth:`FloquetResult.to_dict`)
#: that are numbers; a record that could not be computed holds ``max_modulus: null`` and a
#: ``reason``.
_NUMBERS = ("max_modulus", "step", "rtol", "fixed_point_residual", "section_residual",
            "high_gain_limit")  # fmt: skip


def floquet_record(metrics: Any, fail: Any) -> dict[str, Any] | None:
    """Check a gait file's ``metrics["stability"]["floquet"]``; ``None`` when it has none (an
    older file, or a gait built without it). ``fail(reason)`` makes the error."""
    from .._validation import is_finite_number

    stability = metrics.get("stability") if isinstance(metrics, dict) else None
    record = stability.get("floquet") if isinstance(stability, dict) else None
    if record is None:
        return None
    if not isinstance(record, dict):
        raise fail("metrics.stability.floquet is not a JSON object")
    if record.get("max_modulus") is None:
        if not isinstance(record.get("reason"), str):
            raise fail("metrics.stability.floquet has no max_modulus and no reason (text)")
        return record
    for key in _NUMBERS:
        if not is_finite_number(record.get(key)):
            raise fail(f"metrics.stability.floquet.{key} is {record.get(key)!r}, expected a number")
    if record.get("controller") not in ("hzd", "tracking"):
        raise fail(f"metrics.stability.floquet.controller is {record.get('controller')!r}")
    for key, size in (("gains", 2), ("multipliers_real", None), ("multipliers_imag", None)):
        value = record.get(key)
        if not (
            isinstance(value, list)
            and (size is None or len(value) == size)
            and all(is_finite_number(v) for v in value)
        ):
            raise fail(f"metrics.stability.floquet.{key} is not a list of numbers")
    if len(record["multipliers_real"]) != len(record["multipliers_imag"]):
        raise fail(
            "metrics.stability.floquet's multipliers_real and multipliers_imag differ in length"
        )
    return record


def floquet_failure(exc: Exception, gains: Any, controller: str) -> dict[str, Any]:
    """The record of a Floquet measure that could not be made (the closed loop fell)."""
    return {"max_modulus": None, "controller": controller, "gains": list(gains),
            "reason": str(exc)}  # fmt: skip
