"""Impulsive impact of the swing foot and the leg exchange (seed eqs. 3-5).

The impact is solved on the free-base model (separate prismatic x, prismatic z and revolute base
joints) with the loop closures kept, in the coordinates ``X_e = (Theta, x_h, z_h)`` of eq. (3):

    A_e (dX_e+ - dX_e-) = J_R2^T I_R,     J_R2 dX_e+ = 0,

where ``J_R2`` is the Jacobian of the landing (swing) foot. The rear foot then has to lift off
(vertical velocity > 0 and no impulse on it), which :class:`ImpactResult` reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_vector
from .biped import LEG_EXCHANGE, Biped


@dataclass(frozen=True)
class ImpactResult:
    """State of the biped around an impact.

    Attributes:
        theta: Configuration at impact (pre-impact labels) [rad].
        dtheta_minus: Theta rate just before impact [rad/s].
        dtheta_plus: Theta rate just after impact, pre-impact labels [rad/s].
        hip_velocity_minus: Hip velocity (x, z) before impact [m/s].
        hip_velocity_plus: Hip velocity after impact [m/s].
        impulse: Impulsive ground reaction (I_x, I_z) on the landing foot [N s].
        landing_foot_velocity: Landing-foot velocity after impact (zero) [m/s].
        rear_foot_velocity: Rear-foot (old stance foot) velocity after impact [m/s].
        sigma_minus: Angular momentum about the old stance foot before impact [kg m^2/s].
        sigma_plus: Angular momentum about the landing foot after impact [kg m^2/s].
        sigma_landing_minus: Angular momentum about the landing foot before impact [kg m^2/s].
        kinetic_energy_minus: Kinetic energy before impact [J].
        kinetic_energy_plus: Kinetic energy after impact [J].
        theta_next: Configuration after the leg exchange (new stance leg is leg 1) [rad].
        dtheta_next: Theta rate after the leg exchange [rad/s].
    """

    theta: np.ndarray
    dtheta_minus: np.ndarray
    dtheta_plus: np.ndarray
    hip_velocity_minus: np.ndarray
    hip_velocity_plus: np.ndarray
    impulse: np.ndarray
    landing_foot_velocity: np.ndarray
    rear_foot_velocity: np.ndarray
    sigma_minus: float
    sigma_plus: float
    sigma_landing_minus: float
    kinetic_energy_minus: float
    kinetic_energy_plus: float
    theta_next: np.ndarray
    dtheta_next: np.ndarray

    @property
    def delta(self) -> float:
        """Momentum ratio sigma+ / sigma- of the seed's eq. (29)."""
        return self.sigma_plus / self.sigma_minus

    @property
    def rear_foot_lifts_off(self) -> bool:
        """Whether the rear foot leaves the ground after impact (upward velocity)."""
        return bool(self.rear_foot_velocity[1] > 0.0)

    @property
    def energy_loss(self) -> float:
        """Kinetic energy dissipated by the impact [J] (non-negative)."""
        return self.kinetic_energy_minus - self.kinetic_energy_plus


def impulsive_response(A: np.ndarray, J: np.ndarray, dq_minus: np.ndarray):
    """Solve eqs. (4)-(5): ``A (dq+ - dq-) = J^T I``, ``J dq+ = 0``.

    Args:
        A: Mass matrix of the free-base coordinates, (n, n) or (B, n, n) for several.
        J: Jacobian of the landing point, (2, n) or (B, 2, n).
        dq_minus: Velocity before impact, (n,), or (n, k) (k velocities at once), or (B, n, k).

    Returns:
        ``(I, dq+)``: the impulse on the landing point [N s] and the velocity after impact.
    """
    A_inv_Jt = np.linalg.solve(A, np.swapaxes(J, -1, -2))
    impulse = -np.linalg.solve(J @ A_inv_Jt, J @ dq_minus)
    return impulse, dq_minus + A_inv_Jt @ impulse


def impact_matrices(biped: Biped, theta, stance: str = "left"):
    """Extended mass matrix A_e and foot Jacobians of eq. (3) at a configuration.

    Returns:
        ``(A_e, J_R1, J_R2, x_tree)`` with A_e (7 x 7) in ``(Theta, x_h, z_h)``, J_R1 (2 x 7) the
        stance-foot and J_R2 the swing-foot Jacobian, and the tree coordinates.
    """
    theta = as_vector(theta, 5, "theta")
    support = biped.state(theta, stance=stance)
    s, o = biped.stance_legs(stance)
    free = biped.reduction("free", stance).state_from_tree(support.x, np.zeros(7))
    legs = biped.description.legs
    return (
        free.mass_matrix,
        free.point_jacobian(legs[s].foot),
        free.point_jacobian(legs[o].foot),
        support.x,
    )


def impact(biped: Biped, theta, dtheta, stance: str = "left") -> ImpactResult:
    """Impact of the swing foot from single support, and the leg exchange (eqs. 4-5).

    Args:
        biped: The biped.
        theta: Configuration at impact (swing foot on the ground) [rad].
        dtheta: Theta rate just before impact [rad/s].
        stance: Stance leg before impact.

    Returns:
        The impact result; ``theta_next``/``dtheta_next`` start the next step.
    """
    theta = as_vector(theta, 5, "theta")
    dtheta = as_vector(dtheta, 5, "dtheta")
    support = biped.state(theta, dtheta, stance=stance)
    s, o = biped.stance_legs(stance)
    legs = biped.description.legs
    free_reduction = biped.reduction("free", stance)
    dxe_minus = np.concatenate([dtheta, support.dx[:2]])
    free = free_reduction.state_from_tree(support.x, dxe_minus)
    A = free.mass_matrix
    J1 = free.point_jacobian(legs[s].foot)
    J2 = free.point_jacobian(legs[o].foot)
    impulse, dxe_plus = impulsive_response(A, J2, dxe_minus)
    after = free_reduction.state_from_tree(support.x, dxe_plus)
    landing = support.point(legs[o].foot)
    return ImpactResult(
        theta=theta,
        dtheta_minus=dtheta,
        dtheta_plus=dxe_plus[:5],
        hip_velocity_minus=dxe_minus[5:],
        hip_velocity_plus=dxe_plus[5:],
        impulse=impulse,
        landing_foot_velocity=J2 @ dxe_plus,
        rear_foot_velocity=J1 @ dxe_plus,
        sigma_minus=support.angular_momentum,
        sigma_plus=after.angular_momentum_about(landing),
        sigma_landing_minus=free.angular_momentum_about(landing),
        kinetic_energy_minus=float(0.5 * dxe_minus @ A @ dxe_minus),
        kinetic_energy_plus=float(0.5 * dxe_plus @ A @ dxe_plus),
        theta_next=LEG_EXCHANGE @ theta,
        dtheta_next=LEG_EXCHANGE @ dxe_plus[:5],
    )
