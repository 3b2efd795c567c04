"""Virtual constraints: actuated coordinates as cubic polynomials of q1 (seed eqs. 11-13).

Each actuated coordinate ``theta_j`` (j = 1..4) follows

    theta_j(q1) = a0 + a1 q1 + a2 q1^2 + a3 q1^3                                   (11)

fixed by its values and slopes ``d theta_j / d q1`` at the start ``q1_start`` and the end
``q1_end`` of the step. Velocities and accelerations follow from q1's (eqs. 12-13):
``dtheta_j = theta_j' dq1`` and ``ddtheta_j = theta_j' ddq1 + theta_j'' dq1^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_vector
from ..exceptions import InvalidInput


@dataclass(frozen=True)
class VirtualConstraints:
    """Cubic polynomials of q1 for theta1..theta4.

    Attributes:
        q1_start: q1 at the start of the step (just after impact) [rad].
        q1_end: q1 at the end of the step (just before impact) [rad]; ``q1_end < q1_start``.
        coefficients: Array (4, 4): row j holds (a0, a1, a2, a3) of theta_{j+1} in powers of q1.
    """

    q1_start: float
    q1_end: float
    coefficients: np.ndarray

    @classmethod
    def from_boundary(cls, q1_start, q1_end, theta_start, slope_start, theta_end, slope_end):
        """Cubic Hermite interpolation of the boundary values and slopes (eq. (11)).

        Args:
            q1_start: q1 at the start [rad].
            q1_end: q1 at the end [rad]; must differ from ``q1_start``.
            theta_start: theta1..4 at the start [rad].
            slope_start: d theta / d q1 at the start.
            theta_end: theta1..4 at the end [rad].
            slope_end: d theta / d q1 at the end.
        """
        q0, q1 = float(q1_start), float(q1_end)
        if not np.isfinite(q0) or not np.isfinite(q1) or abs(q0 - q1) < 1e-9:
            raise InvalidInput("q1_start, q1_end", (q1_start, q1_end), "two distinct finite angles")
        values = [
            as_vector(v, 4, n)
            for v, n in (
                (theta_start, "theta_start"),
                (slope_start, "slope_start"),
                (theta_end, "theta_end"),
                (slope_end, "slope_end"),
            )
        ]
        coefficients = hermite_coefficients(q0, q1, *values)
        return cls(q0, q1, coefficients)

    def __post_init__(self):
        c = np.asarray(self.coefficients, dtype=float)
        if c.shape != (4, 4) or not np.all(np.isfinite(c)):
            raise InvalidInput("coefficients", self.coefficients, "a finite (4, 4) array")
        object.__setattr__(self, "coefficients", c)

    def evaluate(self, q1):
        """Values, first and second derivatives with respect to q1 at the given q1.

        Args:
            q1: Scalar or array (n,) of q1 values [rad].

        Returns:
            ``(theta, dtheta_dq1, d2theta_dq12)``, each of shape (n, 4) (or (4,) for a scalar).
        """
        q = np.asarray(q1, dtype=float)
        scalar = q.ndim == 0
        out = polynomial_path(self.coefficients, np.atleast_1d(q))
        return tuple(o[0, :4] for o in out) if scalar else tuple(o[:, :4] for o in out)

    def full(self, q1):
        """Theta(q1) = (theta1..4, q1) and its first two q1-derivatives, shapes (n, 5)."""
        return polynomial_path(self.coefficients, np.atleast_1d(np.asarray(q1, dtype=float)))


def hermite_coefficients(q0, q1, theta_start, slope_start, theta_end, slope_end) -> np.ndarray:
    """Coefficients (a0..a3) of the cubics of eq. (11) through boundary values and slopes, for
    many steps.

    Args:
        q0: q1 at the start, shape (...) [rad].
        q1: q1 at the end, shape (...) [rad].
        theta_start: Values at the start, (..., 4) [rad].
        slope_start: Slopes at the start, (..., 4).
        theta_end: Values at the end, (..., 4) [rad].
        slope_end: Slopes at the end, (..., 4).

    Returns:
        Array (..., 4, 4): row j holds (a0, a1, a2, a3) of theta_{j+1}.
    """
    q0 = np.asarray(q0, dtype=float)[..., None]
    h = np.asarray(q1, dtype=float)[..., None] - q0
    y0, m0 = np.asarray(theta_start, dtype=float), np.asarray(slope_start, dtype=float)
    y1, m1 = np.asarray(theta_end, dtype=float), np.asarray(slope_end, dtype=float)
    # Hermite cubic in powers of u = q - q0 ...
    secant = (y1 - y0) / h
    c2 = (3.0 * secant - 2.0 * m0 - m1) / h
    c3 = (m0 + m1 - 2.0 * secant) / h**2
    # ... shifted to powers of q
    return np.stack(
        [
            y0 - q0 * (m0 - q0 * (c2 - q0 * c3)),
            m0 - q0 * (2.0 * c2 - 3.0 * q0 * c3),
            c2 - 3.0 * q0 * c3,
            c3,
        ],
        axis=-1,
    )


def polynomial_path(coefficients: np.ndarray, q1: np.ndarray):
    """Theta(q1) = (theta1..4, q1) and its first two q1-derivatives, for many steps (eq. (11),
    and the factors of dq1 and ddq1 in eqs. (12)-(13)).

    Args:
        coefficients: Array (..., 4, 4) of :func:`hermite_coefficients`.
        q1: q1 values, (..., n) [rad].

    Returns:
        ``(theta, dtheta_dq1, d2theta_dq12)``, each (..., n, 5).
    """
    a = np.asarray(coefficients)[..., None, :, :]  # (..., 1, 4 coordinates, 4 powers)
    q = np.asarray(q1, dtype=float)
    out = np.empty((3, *q.shape, 5))
    qc = q[..., None]
    # Horner's scheme for the values and both derivatives
    out[0, ..., :4] = a[..., 0] + qc * (a[..., 1] + qc * (a[..., 2] + qc * a[..., 3]))
    out[1, ..., :4] = a[..., 1] + qc * (2.0 * a[..., 2] + qc * 3.0 * a[..., 3])
    out[2, ..., :4] = 2.0 * a[..., 2] + 6.0 * qc * a[..., 3]
    out[0, ..., 4], out[1, ..., 4], out[2, ..., 4] = q, 1.0, 0.0
    return out[0], out[1], out[2]
