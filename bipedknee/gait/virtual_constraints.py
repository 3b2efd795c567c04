"""Virtual constraints: actuated coordinates as polynomials of q1 (seed eqs. 11-13).

Two families (``GaitOptions.bezier_degree``):

* the seed's cubics (degree 3, the default): each actuated coordinate ``theta_j`` (j = 1..4)
  follows

      theta_j(q1) = a0 + a1 q1 + a2 q1^2 + a3 q1^3                                 (11)

  fixed by its values and slopes ``d theta_j / d q1`` at the start ``q1_start`` and the end
  ``q1_end`` of the step: the gait has no freedom inside the step;
* Bezier polynomials of degree M = 4..8 in the normalised q1,
  ``s = (q1_start - q1) / (q1_start - q1_end)`` (0 at the start, 1 at the end), the family of
  the HZD literature (Westervelt, Grizzle et al.):

      theta_j(s) = sum_k alpha_jk C(M, k) s^k (1 - s)^(M - k),   k = 0..M

  whose first two and last two control points per joint follow from the same boundary values
  and slopes (``alpha_j0 = theta_j(start)``, ``alpha_j1 = alpha_j0 + theta_j'(start) h / M`` with
  ``h = q1_end - q1_start``, and symmetrically at the end), and whose M - 3 interior control
  points are free. The cubic itself is a Bezier polynomial of every degree >= 3 (its degree-3
  control points :func:`cubic_bezier_points`, raised by :func:`elevate_degree`;
  :func:`cubic_control_points`): the optimiser's parameters are the offsets of the interior
  control points from the cubic's (:func:`bezier_control_points`), so zero offsets are the cubic
  gait.

Degree elevation is exact: the control points of degree M + 1,
``b'_i = i / (M + 1) b_{i-1} + (1 - i / (M + 1)) b_i`` (i = 0..M + 1), describe the same curve.
It keeps the first two and last two control points tied to the same boundary values and slopes,
so a gait of degree M is a gait of degree M + 1 whose offsets are :func:`elevate_offsets` of its
own (:func:`elevate_parameters`): the start of the chain of ``GaitOptions.bezier_chain``.

Velocities and accelerations follow from q1's (eqs. 12-13): ``dtheta_j = theta_j' dq1`` and
``ddtheta_j = theta_j' ddq1 + theta_j'' dq1^2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .._validation import as_vector
from ..exceptions import InvalidInput
from .options import BEZIER_DEGREES, MAX_BEZIER_DEGREE

#: The virtual-constraint families (``VirtualConstraints.family``).
FAMILIES = ("cubic", "bezier")


@dataclass(frozen=True)
class VirtualConstraints:
    """Polynomials of q1 for theta1..theta4: the seed's cubics or Bezier polynomials.

    Attributes:
        q1_start: q1 at the start of the step (just after impact) [rad].
        q1_end: q1 at the end of the step (just before impact) [rad]; ``q1_end < q1_start``.
        coefficients: Array (4, degree + 1): row j holds (a0, a1, ...) of theta_{j+1} in powers
            of q1 (for a Bezier family, derived from the control points, which are evaluated).
        family: ``"cubic"`` (eq. (11), evaluated from ``coefficients``) or ``"bezier"``.
        control_points: Bezier family: array (4, degree + 1), row j the control points
            alpha_j0..alpha_jM of theta_{j+1} in the normalised q1 [rad]; ``None`` for the cubic.
    """

    q1_start: float
    q1_end: float
    coefficients: np.ndarray | None = None
    family: str = "cubic"
    control_points: np.ndarray | None = None

    @classmethod
    def bezier(cls, q1_start, q1_end, control_points) -> VirtualConstraints:
        """Bezier polynomials of degree M (4..8) in the normalised q1 from their control points.

        Args:
            q1_start: q1 at the start [rad].
            q1_end: q1 at the end [rad]; below ``q1_start``.
            control_points: Array (4, M + 1) [rad].
        """
        return cls(float(q1_start), float(q1_end), None, "bezier", control_points)

    @property
    def degree(self) -> int:
        """Degree of the polynomials."""
        return int(np.shape(self.coefficients)[1]) - 1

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
        if self.family not in FAMILIES:
            raise InvalidInput("family", self.family, f"one of {', '.join(FAMILIES)}")
        if self.family == "cubic":
            c = np.asarray(self.coefficients, dtype=float)
            if c.shape != (4, 4) or not np.all(np.isfinite(c)):
                raise InvalidInput("coefficients", self.coefficients, "a finite (4, 4) array")
            if self.control_points is not None:
                raise InvalidInput("control_points", self.control_points, "None for a cubic")
            object.__setattr__(self, "coefficients", c)
            return
        q0, q1 = self.q1_start, self.q1_end
        if not (np.isfinite(q0) and np.isfinite(q1) and q1 < q0):
            raise InvalidInput("q1_start, q1_end", (q0, q1), "finite angles with q1_end < q1_start")
        a = np.asarray(self.control_points, dtype=float)
        degrees = BEZIER_DEGREES[1:]
        if (
            a.ndim != 2
            or a.shape[0] != 4
            or a.shape[1] - 1 not in degrees
            or not np.all(np.isfinite(a))
        ):
            raise InvalidInput(
                "control_points", self.control_points, f"a finite (4, M + 1) array, M in {degrees}"
            )
        object.__setattr__(self, "control_points", a)
        object.__setattr__(self, "coefficients", bezier_power_coefficients(q0, q1, a))

    def evaluate(self, q1):
        """Values, first and second derivatives with respect to q1 at the given q1.

        Args:
            q1: Scalar or array (n,) of q1 values [rad].

        Returns:
            ``(theta, dtheta_dq1, d2theta_dq12)``, each of shape (n, 4) (or (4,) for a scalar).
        """
        q = np.asarray(q1, dtype=float)
        scalar = q.ndim == 0
        out = self.full(np.atleast_1d(q))
        return tuple(o[0, :4] for o in out) if scalar else tuple(o[:, :4] for o in out)

    def elevated(self, degree: int) -> VirtualConstraints:
        """The same polynomials as Bezier polynomials of a higher degree (exact degree
        elevation: the curve and its derivatives are unchanged, up to rounding).

        Args:
            degree: M, from the current degree (at least 4) to
                :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE`.

        Raises:
            InvalidInput: A degree below the current one or 4, or above the bound.
        """
        low = max(self.degree, 4)
        if (
            isinstance(degree, (bool, np.bool_))
            or not isinstance(degree, (int, np.integer))
            or not low <= int(degree) <= MAX_BEZIER_DEGREE
        ):
            raise InvalidInput(
                "degree", degree, f"an integer degree in {low}..{MAX_BEZIER_DEGREE} (elevation)"
            )
        points = (
            cubic_bezier_points(self.q1_start, self.q1_end, self.coefficients)
            if self.family == "cubic"
            else self.control_points
        )
        return VirtualConstraints.bezier(
            self.q1_start, self.q1_end, elevate_degree(points, int(degree))
        )

    def full(self, q1):
        """Theta(q1) = (theta1..4, q1) and its first two q1-derivatives, shapes (n, 5)."""
        q = np.atleast_1d(np.asarray(q1, dtype=float))
        if self.family == "cubic":
            return polynomial_path(self.coefficients, q)
        return bezier_path(self.control_points, self.q1_start, self.q1_end, q)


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


def interior_names(degree: int) -> tuple[str, ...]:
    """Names of the Bezier interior control points' offsets of a degree, joint by joint:
    ``alpha{j}_{k}`` for theta_j (j = 1..4) and k = 2..M-2 (none for the cubic, M = 3)."""
    return tuple(f"alpha{j}_{k}" for j in range(1, 5) for k in range(2, int(degree) - 1))


def bernstein(degree: int, s: np.ndarray) -> np.ndarray:
    """Bernstein polynomials of a degree and their first two derivatives in s.

    Args:
        degree: M >= 0.
        s: Points, (n,) (the normalised q1 in [0, 1]).

    Returns:
        Array (3, n, M + 1): ``B_k^M(s)``, ``dB/ds`` and ``d2B/ds2`` for k = 0..M.
    """
    s = np.asarray(s, dtype=float)[:, None]
    out = np.zeros((3, s.shape[0], degree + 1))

    def basis(m: int) -> np.ndarray:
        k = np.arange(m + 1)
        binomial = np.array([comb(m, int(i)) for i in k], dtype=float)
        return binomial * s**k * (1.0 - s) ** (m - k)

    out[0] = basis(degree)
    if degree >= 1:  # dB_k^M = M (B_{k-1}^{M-1} - B_k^{M-1})
        b = basis(degree - 1)
        out[1, :, 1:] += degree * b
        out[1, :, :-1] -= degree * b
    if degree >= 2:  # d2B_k^M = M (M - 1) (B_{k-2} - 2 B_{k-1} + B_k)^{M-2}
        b = degree * (degree - 1) * basis(degree - 2)
        out[2, :, 2:] += b
        out[2, :, 1:-1] -= 2.0 * b
        out[2, :, :-2] += b
    return out


def elevate_degree(control_points, degree: int) -> np.ndarray:
    """Exact Bezier degree elevation of rows of control points to a higher degree.

    One elevation from degree m to m + 1 gives ``b'_i = i / (m + 1) b_{i-1} + (1 - i / (m + 1))
    b_i`` for i = 0..m + 1 (``b_{-1}`` and ``b_{m+1}`` are 0): the Bernstein polynomials of
    degree m are combinations of those of degree m + 1, so the curve and all its derivatives are
    unchanged; the ends and the end slopes (``m (b_1 - b_0)``) with them.

    Args:
        control_points: Array (k, m + 1) of k polynomials of degree m >= 0 (e.g. (4, M + 1)).
        degree: The degree wanted, m to :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE`.

    Returns:
        Array (k, degree + 1), a new array.

    Raises:
        InvalidInput: Not a finite 2-D array, or a degree below m or above the bound.
    """
    a = np.array(control_points, dtype=float)
    if a.ndim != 2 or a.shape[1] < 1 or not np.all(np.isfinite(a)):
        raise InvalidInput("control_points", control_points, "a finite (k, m + 1) array")
    m = a.shape[1] - 1
    if (
        isinstance(degree, (bool, np.bool_))
        or not isinstance(degree, (int, np.integer))
        or not m <= int(degree) <= MAX_BEZIER_DEGREE
    ):
        raise InvalidInput(
            "degree", degree, f"an integer degree in {m}..{MAX_BEZIER_DEGREE} (elevation)"
        )
    zeros = np.zeros((a.shape[0], 1))
    for j in range(m, int(degree)):  # from degree j to j + 1
        k = np.arange(j + 2) / (j + 1)
        padded = np.concatenate([zeros, a, zeros], axis=1)
        a = k * padded[:, :-1] + (1.0 - k) * padded[:, 1:]
    return a


def cubic_bezier_points(q1_start: float, q1_end: float, coefficients) -> np.ndarray:
    """The cubics of eq. (11), given in powers of q1, as Bezier polynomials of degree 3 in the
    normalised q1 ``s = (q1_start - q1) / (q1_start - q1_end)``, exactly.

    A cubic is fixed by its values and slopes at both ends (Hermite), and so are the control
    points of degree 3: ``y0``, ``y0 + y0' h / 3``, ``y1 - y1' h / 3``, ``y1`` with
    ``h = q1_end - q1_start`` and ``'`` the q1-derivative.

    Args:
        q1_start, q1_end: The step's ends [rad] (``s = 0`` and ``s = 1``), distinct.
        coefficients: Array (4, 4): row j holds (a0, a1, a2, a3) of theta_{j+1}.

    Returns:
        Array (4, 4) [rad].

    Raises:
        InvalidInput: Ends that are not distinct finite angles, or coefficients of another
            shape or not finite.
    """
    q0, q1 = float(q1_start), float(q1_end)
    if not np.isfinite(q0) or not np.isfinite(q1) or abs(q0 - q1) < 1e-9:
        raise InvalidInput("q1_start, q1_end", (q1_start, q1_end), "two distinct finite angles")
    c = np.asarray(coefficients, dtype=float)
    if c.shape != (4, 4) or not np.all(np.isfinite(c)):
        raise InvalidInput("coefficients", coefficients, "a finite (4, 4) array")
    theta, slope, _ = polynomial_path(c, np.array([q0, q1]))
    h = q1 - q0
    y0, y1, m0, m1 = theta[0, :4], theta[1, :4], slope[0, :4], slope[1, :4]
    return np.stack([y0, y0 + m0 * h / 3.0, y1 - m1 * h / 3.0, y1], axis=-1)


def elevate_offsets(offsets, degree: int) -> np.ndarray:
    """The interior offsets of Bezier virtual constraints of degree M, elevated to a higher degree.

    The control points of degree M are the cubic's plus the offsets on the interior points
    (:func:`bezier_control_points`); elevation is linear and the cubic's points of degree M
    elevate to the cubic's of the higher degree (:func:`cubic_control_points`), so the offsets
    elevate as control points whose first two and last two are 0, and those stay 0: the result
    is the higher degree's interior offsets of the same curve.

    Args:
        offsets: Offsets of the interior control points from the cubic's, (4, M - 3) [rad]
            ((4, 0) for the cubic itself).
        degree: The higher degree, M to :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE`.

    Returns:
        Array (4, degree - 3) [rad].
    """
    d = np.asarray(offsets, dtype=float)
    if d.ndim != 2 or d.shape[0] != 4:
        raise InvalidInput("offsets", offsets, "an array (4, M - 3)")
    zeros = np.zeros((4, 2))
    points = elevate_degree(np.concatenate([zeros, d, zeros], axis=1), degree)
    return points[:, 2:-2]


def elevate_parameters(parameters, degree: int) -> dict[str, float]:
    """A gait's parameters (by name, ``gait.metrics["parameters"]``) as those of the same gait
    with Bezier virtual constraints of a higher degree (:func:`elevate_offsets`): the boundary
    parameters are kept, the interior offsets ``alpha{j}_{k}`` replaced.

    Args:
        parameters: Mapping name -> value of a gait of degree M (3: no ``alpha`` names).
        degree: The higher degree, M to :data:`~bipedknee.gait.options.MAX_BEZIER_DEGREE`.

    Raises:
        InvalidInput: Interior offsets that are not those of one degree (``interior_names``) or
            not finite, or a degree out of range.
    """
    values = dict(parameters)
    alphas = [n for n in values if n.startswith("alpha")]
    m = 3 + len(alphas) // 4
    if set(alphas) != set(interior_names(m)):
        raise InvalidInput(
            "parameters", sorted(alphas), "the interior offsets alpha{j}_{k} of one degree"
        )
    raw = [values.pop(n) for n in interior_names(m)]
    try:
        offsets = np.array(raw, dtype=float).reshape(4, m - 3)
    except (TypeError, ValueError):
        raise InvalidInput("parameters", raw, "finite interior offsets") from None
    if not np.all(np.isfinite(offsets)):
        raise InvalidInput("parameters", raw, "finite interior offsets")
    elevated = elevate_offsets(offsets, degree)
    values.update(zip(interior_names(degree), elevated.ravel().tolist()))
    return values


def cubic_control_points(q0, q1, theta_start, slope_start, theta_end, slope_end, degree: int):
    """Control points of the cubic of eq. (11) as a Bezier polynomial of a degree >= 3.

    The cubic's own control points in the normalised q1 (``h = q1 - q0``) are ``y0``,
    ``y0 + m0 h / 3``, ``y1 - m1 h / 3`` and ``y1``; each degree elevation from m to m + 1 gives
    ``alpha'_k = k / (m + 1) alpha_{k-1} + (1 - k / (m + 1)) alpha_k``.

    Args:
        q0, q1: q1 at the start and the end [rad].
        theta_start, slope_start, theta_end, slope_end: Boundary values [rad] and slopes
            d theta / d q1, (4,) each.
        degree: M >= 3.

    Returns:
        Array (4, M + 1) [rad].
    """
    h = float(q1) - float(q0)
    y0, m0 = np.asarray(theta_start, dtype=float), np.asarray(slope_start, dtype=float)
    y1, m1 = np.asarray(theta_end, dtype=float), np.asarray(slope_end, dtype=float)
    a = np.stack([y0, y0 + m0 * h / 3.0, y1 - m1 * h / 3.0, y1], axis=-1)
    return elevate_degree(a, int(degree))


def bezier_control_points(q0, q1, theta_start, slope_start, theta_end, slope_end, offsets):
    """Control points of the Bezier family from the boundary and the interior offsets.

    The first two and last two control points of each joint follow from the boundary values and
    slopes (as those of the cubic); the interior ones are the cubic's
    (:func:`cubic_control_points`) plus ``offsets``.

    Args:
        q0, q1: q1 at the start and the end [rad].
        theta_start, slope_start, theta_end, slope_end: Boundary values [rad] and slopes, (4,).
        offsets: Offsets of the interior control points from the cubic's, (4, M - 3) [rad].

    Returns:
        Array (4, M + 1) [rad].
    """
    offsets = np.asarray(offsets, dtype=float).reshape(4, -1)
    degree = offsets.shape[1] + 3
    a = cubic_control_points(q0, q1, theta_start, slope_start, theta_end, slope_end, degree)
    a[:, 2:-2] += offsets
    return a


def bezier_path(control_points: np.ndarray, q1_start: float, q1_end: float, q1: np.ndarray):
    """Theta(q1) = (theta1..4, q1) and its first two q1-derivatives of Bezier polynomials.

    Args:
        control_points: Array (4, M + 1) [rad].
        q1_start, q1_end: The step's ends [rad] (``s = 0`` and ``s = 1``).
        q1: q1 values, (n,) [rad].

    Returns:
        ``(theta, dtheta_dq1, d2theta_dq12)``, each (n, 5).
    """
    a = np.asarray(control_points, dtype=float)
    q = np.asarray(q1, dtype=float)
    ds = 1.0 / (q1_end - q1_start)  # ds/dq1
    B = bernstein(a.shape[1] - 1, (q - q1_start) * ds)
    out = np.empty((3, q.shape[0], 5))
    out[:, :, :4] = B @ a.T
    out[1, :, :4] *= ds
    out[2, :, :4] *= ds * ds
    out[0, :, 4], out[1, :, 4], out[2, :, 4] = q, 1.0, 0.0
    return out[0], out[1], out[2]


def bezier_power_coefficients(q1_start: float, q1_end: float, control_points) -> np.ndarray:
    """Coefficients in powers of q1 of Bezier polynomials (for the record; the control points
    are what is evaluated): array (4, M + 1), row j holds (a0, a1, ..., aM) of theta_{j+1}."""
    a = np.asarray(control_points, dtype=float)
    m = a.shape[1] - 1
    # sample at M + 1 Chebyshev points of the step and solve the Vandermonde system exactly
    q = 0.5 * (q1_start + q1_end) + 0.5 * (q1_start - q1_end) * np.cos(np.pi * np.arange(m + 1) / m)
    values = bezier_path(a, q1_start, q1_end, q)[0][:, :4]
    return np.linalg.solve(np.vander(q, m + 1, increasing=True), values).T
