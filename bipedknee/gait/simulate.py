"""Full-order hybrid simulation of a gait: forward dynamics in single support, impacts, leg exchange.

An input-output linearising controller enforces the gait's virtual constraints
``y = theta_a - h(q1) -> 0`` (``ddy = -Kp y - Kd dy``), so the closed loop converges to the gait's
hybrid zero dynamics. The step-to-step multiplier of ``sigma-^2`` deviations then measures the
Poincare return map of eqs. (28)-(29): on the zero dynamics it equals ``delta^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_count, as_finite, as_positive, as_vector
from ..exceptions import InvalidInput
from ..model.biped import Biped
from ..model.impact import impact
from .fast_profile import fast_profile
from .result import Gait

#: Most steps (impacts) one simulation runs: each step takes 0.1-1 s of integration (DOP853 with
#: steps of period/600 near the impact), and the multiplier is measured within 10-30 steps; 1000
#: steps bound a call to minutes and its trajectory to a few hundred MB.
MAX_SIMULATION_STEPS = 1000


@dataclass(frozen=True)
class SimulationResult:
    """Trajectory of a hybrid simulation.

    Attributes:
        t: Time [s], (n,).
        theta: Theta along the motion (coordinates of the current stance leg) [rad], (n, 5).
        dtheta: Its rate [rad/s], (n, 5).
        step: Index of the step each sample belongs to, (n,).
        stance: Physical stance leg of each step ("left"/"right" alternating), (steps,).
        impact_times: Times of the impacts [s], (steps,).
        sigma_minus_squared: sigma-^2 just before each impact [(kg m^2/s)^2], (steps,).
        sigma_star_squared: sigma-^2 of the gait's periodic orbit.
        multipliers: Ratios of successive sigma-^2 deviations from the orbit, (steps - 1,).
        multiplier: Estimated return-map multiplier (median of the later ratios).
        delta_squared: The gait's delta^2, which the multiplier should match.
        max_output_error: Largest ``|theta_a - h(q1)|`` over the last step [rad].
        fell: Whether the simulation stopped early (q1 reversed or the swing foot never landed).
    """

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    step: np.ndarray
    stance: tuple[str, ...]
    impact_times: np.ndarray
    sigma_minus_squared: np.ndarray
    sigma_star_squared: float
    multipliers: np.ndarray
    multiplier: float
    delta_squared: float
    max_output_error: float
    fell: bool

    @property
    def converged(self) -> bool:
        """Whether sigma-^2 approached the orbit (last deviation below the first)."""
        dev = np.abs(self.sigma_minus_squared - self.sigma_star_squared)
        return bool(not self.fell and dev.size >= 2 and dev[-1] < dev[0])


def simulate(
    gait: Gait,
    steps: int = 10,
    perturbation: float = 0.05,
    state_perturbation=None,
    robot: Biped | None = None,
    gains=(1600.0, 80.0),
    rtol: float = 1e-9,
    check_robot: bool = True,
) -> SimulationResult:
    """Simulate a gait from a perturbed start for a number of steps.

    The hybrid dynamics (eq. (1) in single support under the gait's control law, the impact of
    eqs. (4)-(5)); the measured return-map multiplier of sigma^2 is the slope dP/dQ of eq. (28),
    ``delta^2`` on the zero dynamics.

    Args:
        gait: The gait.
        steps: Number of impacts to simulate, 2 to :data:`MAX_SIMULATION_STEPS`.
        perturbation: Relative change of the initial q1 rate (sigma+ scaled by 1 + perturbation).
        state_perturbation: Optional (10,) offset added to (Theta, dTheta) at the start.
        robot: The biped (default: rebuilt from the gait's record, :meth:`Gait.load_robot`).
        gains: (Kp [1/s^2], Kd [1/s]) of the output controller.
        rtol: Relative tolerance of the integrator (absolute = rtol too).
        check_robot: Check first that the gait belongs to the robot (:meth:`Gait.check_fit`:
            its recorded description, and its samples against the robot's equations of motion);
            False simulates it on another robot on purpose.

    Returns:
        The simulation result.

    Raises:
        InvalidInput: A bad argument (its name and value are in the message), or a free gait
            (``gait.family == "free"``: it has no virtual constraints to track).
        RobotMismatch: The gait does not belong to ``robot`` (with ``check_robot``).
    """
    from scipy.integrate import solve_ivp  # here: it doubles the package's import time

    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a bipedknee Gait")
    if gait.virtual_constraints is None:
        raise InvalidInput(
            "gait",
            "a free gait",
            "a virtual-constraint gait: the controller tracks virtual constraints, and the "
            "multiplier it measures is delta^2 of their hybrid zero dynamics",
        )
    steps = as_count(steps, "steps", 2, MAX_SIMULATION_STEPS, "MAX_SIMULATION_STEPS")
    expected = "a finite number in (-0.9, 0.9)"
    perturbation = as_finite(perturbation, "perturbation", expected)
    if abs(perturbation) >= 0.9:
        raise InvalidInput("perturbation", perturbation, expected)
    if state_perturbation is not None:
        state_perturbation = as_vector(state_perturbation, 10, "state_perturbation")
    try:
        kp, kd = gains
    except (TypeError, ValueError):
        raise InvalidInput("gains", gains, "two gains (Kp [1/s^2], Kd [1/s])") from None
    kp, kd = as_positive(kp, "gains[0] (Kp)"), as_positive(kd, "gains[1] (Kd)")
    rtol = as_positive(rtol, "rtol")
    if robot is not None and not isinstance(robot, Biped):
        raise InvalidInput("robot", robot, "a Biped (see bipedknee.load_biped) or None")
    if not isinstance(check_robot, bool):
        raise InvalidInput("check_robot", check_robot, "True or False")
    biped = robot if robot is not None else gait.load_robot()
    if check_robot:
        gait.check_fit(biped)
    fast = fast_profile(biped, "left")
    vc = gait.virtual_constraints
    q1_mid = 0.5 * (vc.q1_start + vc.q1_end)

    def rhs(_t, z):
        theta, dtheta = z[:5], z[5:]
        A, h, D, _, _ = fast.dynamics(theta, dtheta)
        hd, hd1, hd2 = vc.evaluate(theta[4])
        y = theta[:4] - hd
        dy = dtheta[:4] - hd1 * dtheta[4]
        H = np.hstack([np.eye(4), -hd1[:, None]])
        Ainv_D = np.linalg.solve(A, D)
        Ainv_h = np.linalg.solve(A, h)
        v = -kp * y - kd * dy
        gamma = np.linalg.solve(H @ Ainv_D, v + H @ Ainv_h + hd2 * dtheta[4] ** 2)
        return np.concatenate([dtheta, Ainv_D @ gamma - Ainv_h])

    def touchdown(_t, z):
        if z[4] > q1_mid:
            return 1.0
        return fast.dynamics(z[:5], z[5:])[3][1]

    touchdown.terminal = True
    touchdown.direction = -1

    def reversed_(_t, z):
        return z[9]  # dq1 crosses zero: the robot falls back

    reversed_.terminal = True
    reversed_.direction = 1

    theta0 = gait.samples.q[0].copy()
    dtheta0 = gait.samples.dq[0] * (1.0 + perturbation)
    z = np.concatenate([theta0, dtheta0])
    if state_perturbation is not None:
        z = z + state_perturbation
    sigma_star_sq = float(gait.metrics["sigma_minus"]) ** 2
    ts, zs, idx, impacts, sig = [], [], [], [], []
    t0, fell = 0.0, False
    stance = []
    q1_near = vc.q1_end + 0.05 * (vc.q1_start - vc.q1_end)

    def near_end(_t, z):
        return z[4] - q1_near

    near_end.terminal = True
    near_end.direction = -1
    for k in range(steps):
        stance.append("left" if k % 2 == 0 else "right")
        # coarse steps until q1 nears the end of the step, then short steps: the foot of an
        # optimal gait lands with a small downward speed and would rise again if it missed the
        # ground, so the integrator must not step over the crossing
        pieces = []
        landed = None
        for events, max_step in (
            ((near_end, reversed_), gait.period / 30),
            ((touchdown, reversed_), gait.period / 600),
        ):
            sol = solve_ivp(
                rhs,
                (t0, t0 + 5.0 * gait.period),
                z,
                method="DOP853",
                rtol=rtol,
                atol=rtol,
                events=events,
                max_step=max_step,
            )
            pieces.append((sol.t, sol.y.T))
            if sol.t_events[0].size == 0:
                break
            t0, z = float(sol.t_events[0][0]), sol.y_events[0][0]
            landed = events[0] is touchdown
        for tp, zp in pieces:
            ts.append(tp)
            zs.append(zp)
            idx.append(np.full(tp.size, k))
        if not landed:
            fell = True
            break
        res = impact(biped, z[:5], z[5:])
        sig.append(res.sigma_minus**2)
        impacts.append(t0)
        z = np.concatenate([res.theta_next, res.dtheta_next])
    t = np.concatenate(ts)
    Z = np.vstack(zs)
    sig = np.array(sig)
    dev = sig - sigma_star_sq
    ratios = dev[1:] / dev[:-1] if dev.size >= 2 else np.array([])
    later = ratios[len(ratios) // 3 :] if ratios.size else ratios
    step_index = np.concatenate(idx)
    last = Z[step_index == step_index.max()]
    hd = vc.evaluate(last[:, 4])[0]
    return SimulationResult(
        t=t,
        theta=Z[:, :5],
        dtheta=Z[:, 5:],
        step=np.concatenate(idx),
        stance=tuple(stance),
        impact_times=np.array(impacts),
        sigma_minus_squared=sig,
        sigma_star_squared=sigma_star_sq,
        multipliers=ratios,
        multiplier=float(np.median(later)) if later.size else float("nan"),
        delta_squared=float(gait.delta**2),
        max_output_error=float(np.max(np.abs(last[:, :4] - hd))) if last.size else float("nan"),
        fell=fell,
    )
