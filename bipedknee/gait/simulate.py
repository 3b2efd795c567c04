"""Full-order hybrid simulation of a gait under a controller: single support, impacts, leg exchange.

The controller (:mod:`bipedknee.gait.closed_loop`) is, by default, the input-output linearising
controller of the gait's virtual constraints (``"hzd"``), under which the closed loop converges
to the gait's hybrid zero dynamics and the step-to-step ratio of ``sigma-^2`` deviations measures
the Poincare return map of eqs. (28)-(29): on the zero dynamics it equals ``delta^2``. A free
gait, which has no virtual constraints, is simulated under the ``"tracking"`` controller (its
torques as feed-forward and a PD on the error to its motion, indexed by q1); its return map is
measured by :func:`bipedknee.gait.floquet.floquet_multipliers`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_count, as_finite, as_vector
from ..exceptions import InvalidInput
from ..model.biped import Biped
from .closed_loop import DEFAULT_GAINS, closed_loop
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
        multiplier: Estimated return-map multiplier (median of the later ratios): ``delta^2``
            under the ``"hzd"`` controller; under ``"tracking"`` the ratio of one coordinate's
            deviations, the dominant Floquet multiplier only when that is real and alone.
        delta_squared: The gait's delta^2, which the multiplier matches under ``"hzd"``; ``None``
            for a free gait (no zero dynamics, no delta).
        max_output_error: Largest controller output ``|theta_a - theta_a*(q1)|`` over the last
            step [rad].
        fell: Whether the simulation stopped early (q1 reversed or the swing foot never landed).
        controller: The controller (``"hzd"`` or ``"tracking"``).
        gains: Its (Kp [1/s^2], Kd [1/s]).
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
    delta_squared: float | None
    max_output_error: float
    fell: bool
    controller: str = "hzd"
    gains: tuple[float, float] = DEFAULT_GAINS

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
    gains=DEFAULT_GAINS,
    rtol: float = 1e-9,
    check_robot: bool = True,
    controller: str | None = None,
) -> SimulationResult:
    """Simulate a gait from a perturbed start for a number of steps.

    The hybrid dynamics (eq. (1) in single support under the controller, the impact of
    eqs. (4)-(5)); under the ``"hzd"`` controller the measured return-map multiplier of sigma^2
    is the slope dP/dQ of eq. (28), ``delta^2`` on the zero dynamics.

    Args:
        gait: The gait (a free gait too, under the ``"tracking"`` controller).
        steps: Number of impacts to simulate, 2 to :data:`MAX_SIMULATION_STEPS`.
        perturbation: Relative change of the initial rates (sigma+ scaled by 1 + perturbation).
        state_perturbation: Optional (10,) offset added to (Theta, dTheta) at the start.
        robot: The biped (default: rebuilt from the gait's record, :meth:`Gait.load_robot`).
        gains: (Kp [1/s^2], Kd [1/s]) of the controller's output error
            (:data:`~bipedknee.gait.closed_loop.DEFAULT_GAINS`).
        rtol: Relative tolerance of the integrator (absolute = rtol too).
        check_robot: Check first that the gait belongs to the robot (:meth:`Gait.check_fit`:
            its recorded description, and its samples against the robot's equations of motion);
            False simulates it on another robot on purpose.
        controller: ``"hzd"`` or ``"tracking"`` (:mod:`bipedknee.gait.closed_loop`); default
            ``"hzd"`` for a virtual-constraint gait and ``"tracking"`` for a free gait.

    Returns:
        The simulation result.

    Raises:
        InvalidInput: A bad argument (its name and value are in the message), or the ``"hzd"``
            controller for a free gait (it has no virtual constraints to track).
        RobotMismatch: The gait does not belong to ``robot`` (with ``check_robot``).
    """
    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a bipedknee Gait")
    steps = as_count(steps, "steps", 2, MAX_SIMULATION_STEPS, "MAX_SIMULATION_STEPS")
    expected = "a finite number in (-0.9, 0.9)"
    perturbation = as_finite(perturbation, "perturbation", expected)
    if abs(perturbation) >= 0.9:
        raise InvalidInput("perturbation", perturbation, expected)
    if state_perturbation is not None:
        state_perturbation = as_vector(state_perturbation, 10, "state_perturbation")
    if robot is not None and not isinstance(robot, Biped):
        raise InvalidInput("robot", robot, "a Biped (see bipedknee.load_biped) or None")
    if not isinstance(check_robot, bool):
        raise InvalidInput("check_robot", check_robot, "True or False")
    biped = robot if robot is not None else gait.load_robot()
    loop = closed_loop(gait, biped, controller, gains, rtol)
    if check_robot:
        gait.check_fit(biped)

    z = np.concatenate([gait.samples.q[0], gait.samples.dq[0] * (1.0 + perturbation)])
    if state_perturbation is not None:
        z = z + state_perturbation
    sigma_star_sq = float(gait.metrics["sigma_minus"]) ** 2
    ts, zs, idx, impacts, sig, stance = [], [], [], [], [], []
    t0, fell = 0.0, False
    for k in range(steps):
        stance.append("left" if k % 2 == 0 else "right")
        step = loop.step(z, t0)
        ts.append(step.t)
        zs.append(step.z)
        idx.append(np.full(step.t.size, k))
        if not step.landed:
            fell = True
            break
        sig.append(step.impact.sigma_minus**2)
        impacts.append(step.t_end)
        t0, z = step.t_end, step.z_next
    t = np.concatenate(ts)
    Z = np.vstack(zs)
    sig = np.array(sig)
    dev = sig - sigma_star_sq
    ratios = dev[1:] / dev[:-1] if dev.size >= 2 else np.array([])
    later = ratios[len(ratios) // 3 :] if ratios.size else ratios
    step_index = np.concatenate(idx)
    last = Z[step_index == step_index.max()]
    return SimulationResult(
        t=t,
        theta=Z[:, :5],
        dtheta=Z[:, 5:],
        step=step_index,
        stance=tuple(stance),
        impact_times=np.array(impacts),
        sigma_minus_squared=sig,
        sigma_star_squared=sigma_star_sq,
        multipliers=ratios,
        multiplier=float(np.median(later)) if later.size else float("nan"),
        delta_squared=None if gait.delta is None else float(gait.delta**2),
        max_output_error=float(np.max(np.abs(loop.output_error(last[:, :5]))))
        if last.size
        else float("nan"),
        fell=fell,
        controller=loop.controller,
        gains=loop.gains,
    )
