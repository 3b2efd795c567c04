"""Virtual constraints: cubic polynomials of q1 (eqs. 11-13) and Bezier polynomials."""

from math import comb

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.gait.virtual_constraints import (
    bernstein,
    bezier_control_points,
    cubic_control_points,
)


def random_constraints(seed: int) -> bk.VirtualConstraints:
    rng = np.random.default_rng(seed)
    return bk.VirtualConstraints.from_boundary(
        0.3, -0.25, rng.normal(size=4), rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_boundary_values_and_slopes(seed):
    rng = np.random.default_rng(seed)
    th0, s0, th1, s1 = (rng.normal(size=4) for _ in range(4))
    vc = bk.VirtualConstraints.from_boundary(0.3, -0.25, th0, s0, th1, s1)
    v, d, _ = vc.evaluate(0.3)
    np.testing.assert_allclose(v, th0, atol=1e-12)
    np.testing.assert_allclose(d, s0, atol=1e-12)
    v, d, _ = vc.evaluate(-0.25)
    np.testing.assert_allclose(v, th1, atol=1e-12)
    np.testing.assert_allclose(d, s1, atol=1e-12)


def test_coefficients_are_powers_of_q1():
    vc = random_constraints(3)
    q = np.linspace(-0.25, 0.3, 7)
    a = vc.coefficients
    expected = (
        a[:, 0] + a[:, 1] * q[:, None] + a[:, 2] * q[:, None] ** 2 + a[:, 3] * q[:, None] ** 3
    )
    np.testing.assert_allclose(vc.evaluate(q)[0], expected, atol=1e-12)


def test_derivatives_match_finite_differences():
    vc = random_constraints(4)
    q, h = np.linspace(-0.2, 0.25, 9), 1e-6
    v, d1, d2 = vc.evaluate(q)
    np.testing.assert_allclose(
        d1, (vc.evaluate(q + h)[0] - vc.evaluate(q - h)[0]) / (2 * h), atol=1e-7
    )
    np.testing.assert_allclose(
        d2, (vc.evaluate(q + h)[1] - vc.evaluate(q - h)[1]) / (2 * h), atol=1e-6
    )


def test_full_appends_q1():
    vc = random_constraints(5)
    th, d1, d2 = vc.full([0.1, 0.0])
    np.testing.assert_allclose(th[:, 4], [0.1, 0.0])
    np.testing.assert_allclose(d1[:, 4], 1.0)
    np.testing.assert_allclose(d2[:, 4], 0.0)


def test_bad_input():
    with pytest.raises(bk.InvalidInput):
        bk.VirtualConstraints.from_boundary(
            0.1, 0.1, np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
        )
    with pytest.raises(bk.InvalidInput) as info:
        bk.VirtualConstraints.from_boundary(
            0.1, 0.0, np.zeros(3), np.zeros(4), np.zeros(4), np.zeros(4)
        )
    assert info.value.name == "theta_start"
    with pytest.raises(bk.InvalidInput):
        bk.VirtualConstraints(0.1, 0.0, np.full((4, 4), np.nan))


# ---------------------------------------------------------------------- Bezier family


def boundary(seed: int):
    rng = np.random.default_rng(seed)
    return 0.3, -0.25, *(rng.normal(size=4) for _ in range(4))


@pytest.mark.parametrize("degree", [4, 5, 6])
def test_bezier_meets_the_boundary_values_and_slopes(degree):
    q0, q1, y0, m0, y1, m1 = boundary(degree)
    offsets = np.random.default_rng(10 + degree).normal(size=(4, degree - 3))
    vc = bk.VirtualConstraints.bezier(
        q0, q1, bezier_control_points(q0, q1, y0, m0, y1, m1, offsets)
    )
    assert vc.family == "bezier" and vc.degree == degree
    for q, y, m in ((q0, y0, m0), (q1, y1, m1)):
        v, d, _ = vc.evaluate(q)
        np.testing.assert_allclose(v, y, atol=1e-12)
        np.testing.assert_allclose(d, m, atol=1e-11)


@pytest.mark.parametrize("degree", [3, 4, 5, 6])
def test_the_cubic_is_a_bezier_of_every_degree(degree):
    q0, q1, y0, m0, y1, m1 = boundary(20 + degree)
    cubic = bk.VirtualConstraints.from_boundary(q0, q1, y0, m0, y1, m1)
    points = cubic_control_points(q0, q1, y0, m0, y1, m1, degree)
    q = np.linspace(q1, q0, 11)
    s = (q - q0) / (q1 - q0)
    by_hand = sum(comb(degree, k) * np.outer(s**k * (1 - s) ** (degree - k), points[:, k])
                  for k in range(degree + 1))  # fmt: skip
    np.testing.assert_allclose(by_hand, cubic.evaluate(q)[0], atol=1e-12)
    if degree > 3:
        zero = bezier_control_points(q0, q1, y0, m0, y1, m1, np.zeros((4, degree - 3)))
        vc = bk.VirtualConstraints.bezier(q0, q1, zero)
        for a, b in zip(vc.evaluate(q), cubic.evaluate(q)):
            np.testing.assert_allclose(a, b, atol=1e-11)


@pytest.mark.parametrize("degree", [4, 6])
def test_bezier_derivatives_and_power_coefficients(degree):
    q0, q1, y0, m0, y1, m1 = boundary(30 + degree)
    offsets = np.random.default_rng(degree).normal(size=(4, degree - 3))
    vc = bk.VirtualConstraints.bezier(
        q0, q1, bezier_control_points(q0, q1, y0, m0, y1, m1, offsets)
    )
    q, h = np.linspace(-0.2, 0.25, 9), 1e-6
    _, d1, d2 = vc.evaluate(q)
    np.testing.assert_allclose(d1, (vc.evaluate(q + h)[0] - vc.evaluate(q - h)[0]) / (2 * h),
                               atol=1e-6)  # fmt: skip
    np.testing.assert_allclose(d2, (vc.evaluate(q + h)[1] - vc.evaluate(q - h)[1]) / (2 * h),
                               atol=1e-5)  # fmt: skip
    a = vc.coefficients
    assert a.shape == (4, degree + 1)
    powers = sum(a[:, k] * q[:, None] ** k for k in range(degree + 1))
    np.testing.assert_allclose(powers, vc.evaluate(q)[0], atol=1e-10)


def test_bernstein_basis():
    s = np.linspace(0, 1, 7)
    B = bernstein(5, s)
    np.testing.assert_allclose(B[0].sum(axis=1), 1.0, atol=1e-14)  # a partition of unity
    np.testing.assert_allclose(B[1].sum(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(B[0][:, 2], 10 * s**2 * (1 - s) ** 3, atol=1e-14)
    np.testing.assert_allclose(B[1][:, 2], 10 * (2 * s * (1 - s) ** 3 - 3 * s**2 * (1 - s) ** 2),
                               atol=1e-12)  # fmt: skip


def test_bad_bezier_input():
    with pytest.raises(bk.InvalidInput, match="control_points"):
        bk.VirtualConstraints.bezier(0.3, -0.2, np.zeros((4, 4)))  # degree 3 is the cubic
    with pytest.raises(bk.InvalidInput, match="control_points"):
        bk.VirtualConstraints.bezier(0.3, -0.2, np.full((4, 6), np.nan))
    with pytest.raises(bk.InvalidInput, match="q1"):
        bk.VirtualConstraints.bezier(-0.2, 0.3, np.zeros((4, 6)))
    with pytest.raises(bk.InvalidInput, match="family"):
        bk.VirtualConstraints(0.3, -0.2, np.zeros((4, 4)), family="spline")
