"""Zero dynamics of a step under virtual constraints (seed eqs. 14-29).

Along the virtual constraints ``Theta(q1)`` the angular momentum about the stance foot is
``sigma = f(q1) dq1`` with ``f = A_5 Theta'`` (eq. 15), and gravity alone changes it:
``d sigma/dt = -m g x_G`` (eq. 17), so ``sigma^2(q1) = sigma+^2 + Phi(q1)`` with

    Phi(q1) = -2 m g int_{q1_start}^{q1} x_G f dq1                                  (20-21)

The impact maps ``sigma-`` to ``sigma+ = delta sigma-``, with delta depending only on the
configuration and slopes at impact, so the periodic orbit has ``sigma-^2 = Phi_end / (1 - delta^2)``
(eqs. 28-29, solved in closed form). ``dq1`` follows from sigma and ``ddq1`` from the unactuated
fifth row of the dynamics (eqs. 24-27); the torques from inverse dynamics.

Integrals over q1 use Chebyshev-Gauss-Lobatto nodes and spectral (Clenshaw-Curtis) cumulative
integration, accurate to near machine precision for the smooth integrands of a step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as cheb

from .profile import PathProfile


@lru_cache(maxsize=16)
def chebyshev_nodes(n: int) -> np.ndarray:
    """Chebyshev-Gauss-Lobatto nodes on [-1, 1], from +1 down to -1 (n >= 3)."""
    return np.cos(np.pi * np.arange(n) / (n - 1))


@lru_cache(maxsize=16)
def cumulative_integration_matrix(n: int) -> np.ndarray:
    """Matrix W with ``(W g)_j = int_{+1}^{s_j} g(s) ds`` for values g at :func:`chebyshev_nodes`."""
    s = chebyshev_nodes(n)
    vander = cheb.chebvander(s, n - 1)
    coefficients = np.linalg.inv(vander)  # values -> Chebyshev coefficients
    W = np.empty((n, n))
    for k in range(n):
        integral = cheb.chebint(coefficients[:, k], lbnd=1.0)
        W[:, k] = cheb.chebval(s, integral)
    return W


@lru_cache(maxsize=32)
def interpolation_matrix(n: int, m: int) -> np.ndarray:
    """Matrix mapping values at n Chebyshev-Lobatto nodes to m equally spaced points of [-1, 1]
    (from +1 down to -1), by the nodes' interpolating polynomial (barycentric formula)."""
    s = chebyshev_nodes(n)
    t = np.linspace(1.0, -1.0, m)
    w = (-1.0) ** np.arange(n)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = t[:, None] - s[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-14)
    diff[exact] = 1.0
    L = w / diff
    L /= L.sum(axis=1, keepdims=True)
    rows = np.where(exact.any(axis=1))[0]
    for r in rows:
        L[r] = exact[r].astype(float)
    return L


def q1_grid(q1_start: float, q1_end: float, n: int) -> np.ndarray:
    """q1 at the Chebyshev nodes of the step, from q1_start down to q1_end [rad]."""
    s = chebyshev_nodes(n)
    return q1_end + 0.5 * (s + 1.0) * (q1_start - q1_end)


def integrate_cumulative(values: np.ndarray, q1_start, q1_end) -> np.ndarray:
    """``int_{q1_start}^{q1_j} values dq1`` at each node (values at :func:`q1_grid` nodes): the
    integral of eq. (20).

    Args:
        values: Values at the nodes, node axis last: (n,) or (..., n) for many steps.
        q1_start: q1 at the start [rad], scalar or (...).
        q1_end: q1 at the end [rad], scalar or (...).
    """
    W = cumulative_integration_matrix(values.shape[-1])
    return 0.5 * np.asarray(q1_start - q1_end)[..., None] * (values @ W.T)


def integrate(values: np.ndarray, q1_start, q1_end):
    """``int |dq1|`` of values over the whole step (positive measure), Clenshaw-Curtis.

    Node axis last, as in :func:`integrate_cumulative`.
    """
    W = cumulative_integration_matrix(values.shape[-1])
    return -0.5 * np.asarray(q1_start - q1_end) * (values @ W[-1])


#: Refinement of the uniform grid of :func:`integrate_abs` (the compiled evaluation uses it too).
OVERSAMPLING = 20


def integrate_abs(
    values: np.ndarray, q1_start, q1_end, oversampling: int = OVERSAMPLING
) -> np.ndarray:
    """``int |v| |dq1|`` over the step for smooth v given at the nodes (each column separately):
    with ``v = Gamma_i alpha_i'``, the actuator energies of C_W, eq. (30).

    The nodes' interpolant of v (spectrally accurate) is sampled on a uniform grid
    ``oversampling`` times finer, and integrated piecewise linearly: the trapezoidal rule where v
    keeps its sign, the exact integral of ``|linear|``, ``h (a^2 + b^2) / (2 (|a| + |b|))``, in a
    cell where it changes sign. The result is O(h^2) accurate and, unlike the trapezoidal rule of
    ``|v|``, continuously differentiable in the gait parameters when a root of v crosses a grid
    point, which the optimiser's finite-difference gradients need (SLSQP's line search stalled
    on the kinks).

    Args:
        values: Values at the nodes, (n, k), or (..., n, k) for many steps.
        q1_start: q1 at the start [rad], scalar or (...).
        q1_end: q1 at the end [rad], scalar or (...).
        oversampling: Refinement of the uniform grid.

    Returns:
        The integrals, (k,) or (..., k).
    """
    n, k = values.shape[-2:]
    m = oversampling * n + 1
    # one matrix product for all steps and columns: nodes first, everything else flattened
    batch = values.shape[:-2]
    columns = np.moveaxis(values, -2, 0).reshape(n, -1)
    fine = interpolation_matrix(n, m) @ columns
    a, b = np.abs(fine[:-1]), np.abs(fine[1:])
    total = a + b
    crossing = fine[:-1] * fine[1:] < 0
    if crossing.any():
        total = np.where(crossing, (a * a + b * b) / np.where(crossing, total, 1.0), total)
    h = np.abs(np.asarray(q1_start - q1_end, dtype=float)) / (m - 1)
    return 0.5 * h[..., None] * total.sum(axis=0).reshape(*batch, k)


@dataclass(frozen=True)
class ZeroDynamics:
    """The periodic motion along a step's virtual constraints.

    Attributes:
        q1: Grid of q1, from start to end [rad].
        f: f(q1) of eq. (15) [kg m^2].
        phi: Phi(q1) of eq. (21) [(kg m^2/s)^2].
        delta: sigma+ / sigma- of the impact (eq. 29).
        sigma_minus_squared: sigma-^2 of the periodic orbit [(kg m^2/s)^2] (negative: no orbit).
        sigma_squared: sigma^2(q1) along the step.
        dq1: q1 rate [rad/s] (NaN where sigma^2 <= 0).
        ddq1: q1 acceleration [rad/s^2].
        t: Time from the start of the step [s].
        period: Duration of the step [s].
    """

    q1: np.ndarray
    f: np.ndarray
    phi: np.ndarray
    delta: float
    sigma_minus_squared: float
    sigma_squared: np.ndarray
    dq1: np.ndarray
    ddq1: np.ndarray
    t: np.ndarray
    period: float

    @property
    def exists(self) -> bool:
        """Whether the periodic orbit exists (sigma^2 > 0 all along, f > 0)."""
        return bool(np.all(self.sigma_squared > 0) and np.all(self.f > 0))


def zero_dynamics(
    profile: PathProfile, q1: np.ndarray, delta, mass: float, gravity: float
) -> ZeroDynamics:
    """Periodic zero dynamics on a grid (see the module docstring).

    ``sigma = f dq1`` (eq. (14)) with f the q1 row of ``Q1`` (eq. 15); gravity alone changes sigma
    (eq. (17)), so ``d sigma^2/dq1 = -2 m g x_G f`` (eqs. (18)-(19)) and Phi is its integral
    (eqs. (20)-(21)); ``dq1 = -sqrt(sigma^2) / f`` (eqs. (22)-(24)) and ``ddq1`` from the q1 row
    of the dynamics (eqs. (25)-(27)); the periodic ``sigma-^2 = Phi_end / (1 - delta^2)`` is the
    fixed point of the return map (eq. (28)) with delta of eq. (29).

    Every argument may carry a leading axis over several steps (profile arrays (B, n, ...), q1
    (B, n), delta (B,)); the result's arrays then carry it too.

    Args:
        profile: Path profile at the grid, the path parameter being q1.
        q1: The grid (:func:`q1_grid`).
        delta: Impact ratio sigma+/sigma-.
        mass: Total mass [kg].
        gravity: Gravity [m/s^2].
    """
    q1_start, q1_end = q1[..., 0], q1[..., -1]
    f = profile.q1_force[..., 4]
    phi = integrate_cumulative(-2.0 * mass * gravity * profile.com[..., 0] * f, q1_start, q1_end)
    delta = np.asarray(delta, dtype=float)
    one_minus = 1.0 - delta**2
    # no periodic orbit when delta^2 = 1: a finite negative value keeps the margins finite
    regular = np.abs(one_minus) > 1e-12
    sigma_minus_sq = np.where(regular, phi[..., -1] / np.where(regular, one_minus, 1.0), -1e9)
    sigma_sq = (delta**2 * sigma_minus_sq)[..., None] + phi
    with np.errstate(invalid="ignore", divide="ignore"):
        dq1 = np.where(sigma_sq > 0, -np.sqrt(np.maximum(sigma_sq, 0.0)) / f, np.nan)
        ddq1 = -(profile.q2_force[..., 4] * dq1**2 + profile.gravity[..., 4]) / f
        t = integrate_cumulative(1.0 / dq1, q1_start, q1_end)
    scalar = delta.ndim == 0
    return ZeroDynamics(
        q1=q1,
        f=f,
        phi=phi,
        delta=float(delta) if scalar else delta,
        sigma_minus_squared=float(sigma_minus_sq) if scalar else sigma_minus_sq,
        sigma_squared=sigma_sq,
        dq1=dq1,
        ddq1=ddq1,
        t=t,
        period=float(t[-1]) if scalar else t[..., -1],
    )
