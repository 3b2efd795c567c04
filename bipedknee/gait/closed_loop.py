"""The closed loop of a gait: a controller in single support, and one step of the hybrid map.

Two controllers close the loop around a gait's periodic motion, both indexed by the stance-leg
angle q1 (the seed's phase variable, eqs. 11-13), so that the closed loop is autonomous: a robot
pushed ahead of or behind the gait's schedule is driven to the posture that belongs to its own
stance-leg angle, not to the clock, and its return map through the impact is that of an
autonomous hybrid system.

* ``"hzd"`` (virtual-constraint gaits): input-output linearisation of the virtual constraints
  ``y = theta_a - h(q1)``, ``ddy = -Kp y - Kd dy``. The surface ``y = dy = 0`` is invariant and
  the closed loop converges to the gait's hybrid zero dynamics, whose return map of sigma^2 has
  the multiplier ``delta^2`` (eqs. 28-29).
* ``"tracking"`` (any gait; the only one for a free gait): the gait's own torques as feed-forward
  plus a PD on the actuated coordinates' error to the gait's motion, both read at the current
  q1 (:class:`PhaseReference`):
  ``Gamma = Gamma*(q1) + (H A^-1 D_Gamma)^-1 (-Kp e - Kd de)``, ``e = theta_a - theta_a*(q1)``,
  ``de = dtheta_a - theta_a*'(q1) dq1``, ``H = [I, -theta_a*'(q1)]``. The PD acts through the
  decoupling matrix of the outputs, so that its gains are those of the ``"hzd"`` controller
  ([1/s^2], [1/s]) on either robot: on the gait both controllers apply the gait's torques; off it
  the tracking controller adds the PD to the gait's torques where the ``"hzd"`` one cancels the
  dynamics, and the surface ``e = de = 0`` is not invariant. At high gains the motion is held
  near ``theta_a = theta_a*(q1)``, a path of q1 whose zero dynamics is closed through the impact
  (the impact is linear in the rates), so the return map tends to that path's zero dynamics:
  one multiplier tends to ``(sigma+ / sigma-)^2`` of the gait's own impact, the others to zero.

A step runs from a post-impact state to the swing foot's touchdown (the event of its height
crossing zero downwards past the middle of the q1 span), then the impact with the leg exchange
of eqs. (4)-(5) (:func:`bipedknee.model.impact.impact`) gives the next post-impact state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..model.biped import Biped
from ..model.impact import ImpactResult, impact
from .fast_profile import fast_profile
from .result import Gait

#: The controllers of :func:`closed_loop` (see the module).
CONTROLLERS = ("hzd", "tracking")

#: Default (Kp [1/s^2], Kd [1/s]) of both controllers: a critically damped output error
#: (Kd^2 = 4 Kp) of natural frequency 40 rad/s, a time constant of 25 ms, about a twentieth of a
#: step at 1.0 m/s (0.5-0.6 s): the error an impact leaves decays within the step, and the
#: integration stays non-stiff at DOP853's tolerances.
DEFAULT_GAINS = (1600.0, 80.0)

#: Fraction of the q1 span before its end at which a step switches from coarse integration steps
#: (period / :data:`COARSE_STEPS`) to short ones (period / :data:`FINE_STEPS`): the foot of an
#: optimal gait lands with a small downward speed and would rise again if it missed the ground,
#: so the integrator must not step over the crossing.
NEAR_END = 0.05
COARSE_STEPS = 30
FINE_STEPS = 600

#: Degree of the splines of :class:`PhaseReference`. Quintic: smooth enough (C4) for the
#: integrator to keep long steps. A free gait's samples, each interval integrated from its own
#: mesh point, jump there by the collocation's miss (1e-7 rad, 1e-5 rad/s at 80 intervals); the
#: Hermite cubics through the samples and their rates follow the jumps, and a step took 480
#: integration steps and 1000 evaluations with half of them rejected, against 230 with quintics
#: (revolute free gait at 1.0 m/s, rtol 1e-10), at the same distance of the closed loop's
#: return from the gait's post-impact state (4e-5).
REFERENCE_DEGREE = 5

#: Longest step [periods] before a step that has not landed counts as a fall.
MAX_STEP_PERIODS = 5.0


@dataclass(frozen=True)
class PhaseReference:
    """A gait's actuated coordinates and torques as functions of its stance-leg angle q1.

    Interpolating splines of degree :data:`REFERENCE_DEGREE` through the gait's samples in
    ``s = q1_start - q1`` (strictly increasing along the step): ``theta_a*(q1)``, its slope
    ``dtheta_a*/dq1`` (the spline's derivative) and ``Gamma*(q1)``; beyond the step's span they
    extend their end polynomials.

    Attributes:
        q1_start: q1 just after the impact [rad].
        q1_end: q1 just before the next impact [rad].
    """

    q1_start: float
    q1_end: float
    _theta: Any
    _slope: Any
    _torque: Any

    def evaluate(self, q1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta_a*(q1) [rad], dtheta_a*/dq1 [1], Gamma*(q1) [N m])``, each (4,)."""
        s = self.q1_start - q1
        return self._theta(s), -self._slope(s), self._torque(s)


def phase_reference(gait: Gait) -> PhaseReference:
    """The :class:`PhaseReference` of a gait from its samples.

    Raises:
        InvalidInput: q1 does not decrease strictly over the gait's samples (it is then not a
            phase of the step).
    """
    from scipy.interpolate import make_interp_spline

    q, dq = gait.samples.q, gait.samples.dq
    s = q[0, 4] - q[:, 4]
    if not (np.all(np.diff(s) > 0) and np.all(dq[:, 4] < 0)):
        raise InvalidInput(
            "gait",
            f"q1 from {q[0, 4]:.4g} to {q[-1, 4]:.4g} rad, rate {dq[:, 4].min():.3g}.."
            f"{dq[:, 4].max():.3g} rad/s",
            "a gait whose stance-leg angle q1 decreases strictly over the step (the phase of the "
            "tracking controller)",
        )
    if s.size <= REFERENCE_DEGREE:
        raise InvalidInput("gait", f"{s.size} samples", f"more than {REFERENCE_DEGREE} samples")
    theta = make_interp_spline(s, q[:, :4], k=REFERENCE_DEGREE, axis=0)
    return PhaseReference(
        q1_start=float(q[0, 4]),
        q1_end=float(q[-1, 4]),
        _theta=theta,
        _slope=theta.derivative(),
        _torque=make_interp_spline(s, gait.samples.torque, k=REFERENCE_DEGREE, axis=0),
    )


@dataclass(frozen=True)
class Step:
    """One simulated step of the closed loop.

    Attributes:
        t: Times of the integrated samples [s], (n,).
        z: The state (Theta [rad], dTheta [rad/s]) at t, (n, 10).
        landed: Whether the swing foot touched down (else q1 reversed or the step outlasted
            :data:`MAX_STEP_PERIODS` periods: a fall).
        t_end: Time of the touchdown (of the last sample when not landed) [s].
        impact: The impact at touchdown (``None`` when not landed).
        z_next: The post-impact state after the leg exchange (``None`` when not landed), (10,).
    """

    t: np.ndarray
    z: np.ndarray
    landed: bool
    t_end: float
    impact: ImpactResult | None
    z_next: np.ndarray | None


@dataclass(frozen=True)
class ClosedLoop:
    """A gait, its robot and the controller that closes the loop around it (:func:`closed_loop`).

    Attributes:
        gait: The gait.
        biped: Its robot.
        controller: ``"hzd"`` or ``"tracking"`` (see the module).
        gains: (Kp [1/s^2], Kd [1/s]).
        rtol: Relative and absolute tolerance of the integration (DOP853).
    """

    gait: Gait
    biped: Biped
    controller: str
    gains: tuple[float, float]
    rtol: float
    _reference: Any

    def output_error(self, theta: np.ndarray) -> np.ndarray:
        """The controller's output ``theta_a - theta_a*(q1)`` [rad] of states (n, 5), (n, 4)."""
        theta = np.atleast_2d(theta)
        if self.controller == "hzd":
            return theta[:, :4] - self._reference.evaluate(theta[:, 4])[0]
        return np.array([th[:4] - self._reference.evaluate(th[4])[0] for th in theta])

    def rhs(self, _t: float, z: np.ndarray) -> np.ndarray:
        """d(Theta, dTheta)/dt in single support under the controller."""
        theta, dtheta = z[:5], z[5:]
        kp, kd = self.gains
        A, h, D, _, _ = fast_profile(self.biped, "left").dynamics(theta, dtheta)
        Ainv_D = np.linalg.solve(A, D)
        Ainv_h = np.linalg.solve(A, h)
        if self.controller == "hzd":
            hd, hd1, hd2 = self._reference.evaluate(theta[4])
        else:
            hd, hd1, feed_forward = self._reference.evaluate(theta[4])
        y = theta[:4] - hd
        dy = dtheta[:4] - hd1 * dtheta[4]
        H = np.hstack([np.eye(4), -hd1[:, None]])
        v = -kp * y - kd * dy
        if self.controller == "hzd":
            gamma = np.linalg.solve(H @ Ainv_D, v + H @ Ainv_h + hd2 * dtheta[4] ** 2)
        else:
            gamma = feed_forward + np.linalg.solve(H @ Ainv_D, v)
        return np.concatenate([dtheta, Ainv_D @ gamma - Ainv_h])

    def step(self, z0: np.ndarray, t0: float = 0.0) -> Step:
        """Simulate one step from the state ``z0`` (Theta, dTheta) at time ``t0`` [s] to the
        touchdown, and apply the impact with the leg exchange."""
        from scipy.integrate import solve_ivp  # here: it doubles the package's import time

        fast = fast_profile(self.biped, "left")
        q1_start, q1_end = self._span
        q1_mid = 0.5 * (q1_start + q1_end)
        q1_near = q1_end + NEAR_END * (q1_start - q1_end)
        period = self.gait.period

        def near_end(_t, z):
            return z[4] - q1_near

        def touchdown(_t, z):
            if z[4] > q1_mid:
                return 1.0
            return fast.dynamics(z[:5], z[5:])[3][1]

        def reversed_(_t, z):
            return z[9]  # dq1 crosses zero: the robot falls back

        near_end.terminal = touchdown.terminal = reversed_.terminal = True
        near_end.direction = touchdown.direction = -1
        reversed_.direction = 1
        ts, zs = [], []
        z, t, landed = np.asarray(z0, dtype=float), float(t0), False
        t_stop = t0 + MAX_STEP_PERIODS * period
        for events, steps in (((near_end, reversed_), COARSE_STEPS),
                              ((touchdown, reversed_), FINE_STEPS)):  # fmt: skip
            sol = solve_ivp(self.rhs, (t, t_stop), z, method="DOP853", rtol=self.rtol,
                            atol=self.rtol, events=events, max_step=period / steps)  # fmt: skip
            ts.append(sol.t)
            zs.append(sol.y.T)
            if sol.t_events[0].size == 0:
                break
            t, z = float(sol.t_events[0][0]), sol.y_events[0][0]
            landed = events[0] is touchdown
        if not landed:
            return Step(np.concatenate(ts), np.vstack(zs), False, float(ts[-1][-1]), None, None)
        res = impact(self.biped, z[:5], z[5:])
        return Step(np.concatenate(ts), np.vstack(zs), True, t, res,
                    np.concatenate([res.theta_next, res.dtheta_next]))  # fmt: skip

    @property
    def _span(self) -> tuple[float, float]:
        ref = self._reference
        return float(ref.q1_start), float(ref.q1_end)


def closed_loop(
    gait: Gait,
    biped: Biped,
    controller: str | None = None,
    gains=DEFAULT_GAINS,
    rtol: float = 1e-9,
) -> ClosedLoop:
    """The closed loop of a gait under a controller (see the module).

    Args:
        gait: The gait.
        biped: Its robot (the caller checks that the gait belongs to it).
        controller: ``"hzd"`` (virtual-constraint gaits only) or ``"tracking"``; default
            ``"hzd"`` for a virtual-constraint gait, ``"tracking"`` for a free gait.
        gains: (Kp [1/s^2], Kd [1/s]) of the controller's output error.
        rtol: Relative (and absolute) tolerance of the integration.

    Raises:
        InvalidInput: An unknown controller, ``"hzd"`` for a free gait, gains that are not two
            positive numbers, a tolerance that is not positive, or a gait whose q1 is not a
            phase (``"tracking"``, :func:`phase_reference`).
    """
    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a bipedknee Gait")
    if not isinstance(biped, Biped):
        raise InvalidInput("robot", biped, "a Biped (see bipedknee.load_biped)")
    if controller is None:
        controller = "hzd" if gait.virtual_constraints is not None else "tracking"
    if controller not in CONTROLLERS:
        raise InvalidInput("controller", controller, f"one of {', '.join(CONTROLLERS)}")
    if controller == "hzd" and gait.virtual_constraints is None:
        raise InvalidInput(
            "controller",
            controller,
            "'tracking' for a free gait: the 'hzd' controller tracks virtual constraints, which a "
            "free gait has not",
        )
    try:
        kp, kd = gains
    except (TypeError, ValueError):
        raise InvalidInput("gains", gains, "two gains (Kp [1/s^2], Kd [1/s])") from None
    kp, kd = as_positive(kp, "gains[0] (Kp)"), as_positive(kd, "gains[1] (Kd)")
    rtol = as_positive(rtol, "rtol")
    reference = gait.virtual_constraints if controller == "hzd" else phase_reference(gait)
    return ClosedLoop(gait, biped, controller, (kp, kd), rtol, reference)
