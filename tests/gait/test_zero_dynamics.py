"""Quadrature and interpolation on Chebyshev nodes used by the zero dynamics."""

import numpy as np
import pytest

from bipedknee.gait.zero_dynamics import (
    chebyshev_nodes,
    cumulative_integration_matrix,
    integrate,
    integrate_abs,
    interpolation_matrix,
    q1_grid,
)


@pytest.mark.parametrize("n", [9, 24])
def test_cumulative_integration_is_exact_for_polynomials(n):
    s = chebyshev_nodes(n)
    W = cumulative_integration_matrix(n)
    for k in range(n - 1):
        exact = (s ** (k + 1) - 1.0) / (k + 1)  # int_1^s t^k dt
        np.testing.assert_allclose(W @ s**k, exact, atol=1e-12)


def test_integration_over_q1():
    q1s, q1e = 0.3, -0.2
    q = q1_grid(q1s, q1e, 24)
    assert q[0] == pytest.approx(q1s) and q[-1] == pytest.approx(q1e)
    # int over the step of cos(q) |dq1| = sin(q1s) - sin(q1e)
    assert integrate(np.cos(q), q1s, q1e) == pytest.approx(np.sin(q1s) - np.sin(q1e), abs=1e-13)


def test_interpolation_matrix_reproduces_smooth_functions():
    n, m = 24, 49
    s = chebyshev_nodes(n)
    t = np.linspace(1.0, -1.0, m)
    L = interpolation_matrix(n, m)
    np.testing.assert_allclose(L @ np.exp(s), np.exp(t), atol=1e-13)
    np.testing.assert_allclose(L.sum(axis=1), 1.0, atol=1e-13)


def test_integrate_abs_matches_analytic():
    q1s, q1e = 2.0, -1.0
    q = q1_grid(q1s, q1e, 24)
    values = np.stack([np.sin(q), q - 0.5], axis=1)
    # int_{-1}^{2} |sin q| dq = (1 - cos 1) + (1 - cos 2);  int |q - 0.5| dq = 2 * 1.5^2 / 2
    expected = [(1 - np.cos(1.0)) + (1 - np.cos(2.0)), 2.25]
    np.testing.assert_allclose(integrate_abs(values, q1s, q1e), expected, rtol=2e-5)


def test_integrate_abs_is_smooth_in_a_parameter():
    # int_{-1}^{2} |q - a| dq = ((2 - a)^2 + (a + 1)^2) / 2: derivative 2a - 1, continuous
    q1s, q1e = 2.0, -1.0
    q = q1_grid(q1s, q1e, 24)
    h = 1e-6
    for a in (-0.3, 0.25, 1.1):
        f = [integrate_abs((q - b)[:, None], q1s, q1e)[0] for b in (a - h, a, a + h)]
        assert f[1] == pytest.approx(((2 - a) ** 2 + (a + 1) ** 2) / 2, rel=1e-12)
        assert (f[2] - f[0]) / (2 * h) == pytest.approx(2 * a - 1, abs=1e-6)
    # a root crossing a grid point does not make the derivative jump (the plain trapezoidal rule
    # of |v| would): one-sided differences agree at a grid point
    grid = np.linspace(q1e, q1s, 20 * 24 + 1)
    a = grid[200]
    left = (
        integrate_abs((q - a)[:, None], q1s, q1e)[0]
        - integrate_abs((q - a + h)[:, None], q1s, q1e)[0]
    ) / h
    right = (
        integrate_abs((q - a - h)[:, None], q1s, q1e)[0]
        - integrate_abs((q - a)[:, None], q1s, q1e)[0]
    ) / h
    assert left == pytest.approx(right, abs=1e-5)
