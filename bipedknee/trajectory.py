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

from .exceptions import InvalidInput
from .validation import as_vector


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
        """Cubic Hermite interpolation of the boundary values and slopes.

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
        # rows: value and slope at q0, value and slope at q1, for the monomials 1, q, q^2, q^3
        V = np.array(
            [
                [1.0, q0, q0**2, q0**3],
                [0.0, 1.0, 2 * q0, 3 * q0**2],
                [1.0, q1, q1**2, q1**3],
                [0.0, 1.0, 2 * q1, 3 * q1**2],
            ]
        )
        rhs = np.vstack(values)  # (4 conditions, 4 coordinates)
        coefficients = np.linalg.solve(V, rhs).T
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
        q = np.atleast_1d(q)
        a = self.coefficients
        powers = q[:, None] ** np.arange(4.0)  # 1, q, q^2, q^3
        value = powers @ a.T
        first = powers[:, :3] @ (a[:, 1:] * np.array([1.0, 2.0, 3.0])).T
        second = powers[:, :2] @ (a[:, 2:] * np.array([2.0, 6.0])).T
        out = (value, first, second)
        return tuple(o[0] for o in out) if scalar else out

    def full(self, q1):
        """Theta(q1) = (theta1..4, q1) and its first two q1-derivatives, shapes (n, 5)."""
        q = np.atleast_1d(np.asarray(q1, dtype=float))
        th, d1, d2 = self.evaluate(q)
        ones, zeros = np.ones((q.size, 1)), np.zeros((q.size, 1))
        return np.hstack([th, q[:, None]]), np.hstack([d1, ones]), np.hstack([d2, zeros])
