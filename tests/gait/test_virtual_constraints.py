"""Virtual constraints: cubic polynomials of q1 (eqs. 11-13) and Bezier polynomials."""

from math import comb

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.gait.virtual_constraints import (
    bernstein,
    bezier_control_points,
    cubic_bezier_points,
    cubic_control_points,
    elevate_degree,
    elevate_offsets,
    elevate_parameters,
    interior_names,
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


@pytest.mark.parametrize("degree", [4, 5, 6, 7, 8])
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


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7, 8])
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


@pytest.mark.parametrize("degree", [4, 6, 8])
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


# ---------------------------------------------------------------------- degree elevation


def by_hand(points: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A Bezier curve and its first two s-derivatives by plain Bernstein sums of its control
    points and of their first and second differences (independent of the library)."""
    m = points.shape[1] - 1

    def bsum(a, k):
        if k < 0:
            return np.zeros((s.size, a.shape[0]))
        return sum(comb(k, i) * np.outer(s**i * (1 - s) ** (k - i), a[:, i]) for i in range(k + 1))

    first, second = np.diff(points, axis=1), np.diff(points, n=2, axis=1)
    return bsum(points, m), m * bsum(first, m - 1), m * (m - 1) * bsum(second, m - 2)


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7, 8])
def test_degree_elevation_is_exact(degree):
    rng = np.random.default_rng(100 + degree)
    points = rng.normal(size=(4, degree + 1))
    s = np.linspace(0.0, 1.0, 1001)
    curve = by_hand(points, s)
    for higher in range(degree, 9):
        elevated = elevate_degree(points, higher)
        assert elevated.shape == (4, higher + 1)
        # the ends and the end slopes are kept, as the Bezier family's boundary needs
        np.testing.assert_allclose(elevated[:, [0, -1]], points[:, [0, -1]], atol=1e-15)
        for a, b in zip(by_hand(elevated, s), curve):  # value, first and second derivative
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        if higher < 8:  # one step at a time is the same as all at once
            np.testing.assert_allclose(elevate_degree(elevated, higher + 1),
                                       elevate_degree(points, higher + 1), atol=1e-14)  # fmt: skip
    # one elevation by the formula b'_i = i/(M+1) b_{i-1} + (1 - i/(M+1)) b_i, written out
    once = elevate_degree(points, degree + 1) if degree < 8 else None
    if once is not None:
        m = degree
        for i in range(1, m + 1):
            expected = i / (m + 1) * points[:, i - 1] + (1 - i / (m + 1)) * points[:, i]
            np.testing.assert_allclose(once[:, i], expected, atol=1e-15)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_cubic_of_eq_11_converts_exactly(seed):
    q0, q1, y0, m0, y1, m1 = boundary(40 + seed)
    cubic = bk.VirtualConstraints.from_boundary(q0, q1, y0, m0, y1, m1)
    points = cubic_bezier_points(q0, q1, cubic.coefficients)
    # the Bernstein interpolant of degree 3 through 4 points of the cubic (independent route)
    s4 = np.linspace(0.0, 1.0, 4)
    basis = np.array([[comb(3, k) * x**k * (1 - x) ** (3 - k) for k in range(4)] for x in s4])
    values = cubic.evaluate(q0 + s4 * (q1 - q0))[0]
    np.testing.assert_allclose(points, np.linalg.solve(basis, values).T, atol=1e-12)
    np.testing.assert_allclose(points, cubic_control_points(q0, q1, y0, m0, y1, m1, 3),
                               atol=1e-12)  # fmt: skip
    q = np.linspace(q1, q0, 1001)
    reference = cubic.evaluate(q)
    for degree in range(4, 9):
        vc = cubic.elevated(degree)
        assert vc.family == "bezier" and vc.degree == degree
        for a, b in zip(vc.evaluate(q), reference):  # in q1: values, slopes, curvatures
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        # and on again: a Bezier of degree 4..7 elevated keeps its curve
        if degree < 8:
            for a, b in zip(vc.elevated(degree + 1).evaluate(q), vc.evaluate(q)):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7])
def test_elevated_offsets_are_the_same_curve(degree):
    q0, q1, y0, m0, y1, m1 = boundary(50 + degree)
    rng = np.random.default_rng(60 + degree)
    offsets = 0.3 * rng.normal(size=(4, degree - 3))
    points = bezier_control_points(q0, q1, y0, m0, y1, m1, offsets)
    q = np.linspace(q1, q0, 501)
    reference = (
        bk.VirtualConstraints.bezier(q0, q1, points)
        if degree > 3
        else bk.VirtualConstraints.from_boundary(q0, q1, y0, m0, y1, m1)
    ).evaluate(q)
    for higher in range(max(degree, 4), 9):
        elevated = elevate_offsets(offsets, higher)
        assert elevated.shape == (4, higher - 3)
        vc = bk.VirtualConstraints.bezier(
            q0, q1, bezier_control_points(q0, q1, y0, m0, y1, m1, elevated)
        )
        for a, b in zip(vc.evaluate(q), reference):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)
    # by name: the boundary parameters are kept, the offsets renamed and elevated
    names = interior_names(degree)
    parameters = {"step_length": 0.4, "slope1_end": -0.5, **dict(zip(names, offsets.ravel()))}
    up = elevate_parameters(parameters, 8)
    assert up["step_length"] == 0.4 and up["slope1_end"] == -0.5
    assert [n for n in up if n.startswith("alpha")] == list(interior_names(8))
    np.testing.assert_allclose(
        np.array([up[n] for n in interior_names(8)]).reshape(4, 5), elevate_offsets(offsets, 8)
    )


def test_bad_elevation_input():
    points = np.zeros((4, 6))
    for bad in (4, 9, 6.0, True, None):
        with pytest.raises(bk.InvalidInput, match="degree"):
            elevate_degree(points, bad)
    with pytest.raises(bk.InvalidInput, match="control_points"):
        elevate_degree(np.full((4, 6), np.nan), 6)
    with pytest.raises(bk.InvalidInput, match="control_points"):
        elevate_degree(np.zeros(6), 6)
    with pytest.raises(bk.InvalidInput, match="degree"):
        bk.VirtualConstraints.bezier(0.3, -0.2, np.zeros((4, 7))).elevated(5)
    with pytest.raises(bk.InvalidInput, match="degree"):
        random_constraints(1).elevated(9)
    with pytest.raises(bk.InvalidInput, match="coefficients"):
        cubic_bezier_points(0.3, -0.2, np.zeros((4, 5)))
    with pytest.raises(bk.InvalidInput, match="q1"):
        cubic_bezier_points(0.3, 0.3, np.zeros((4, 4)))
    with pytest.raises(bk.InvalidInput, match="parameters"):  # offsets of no one degree
        elevate_parameters({"alpha1_2": 0.1, "alpha2_2": 0.1}, 6)
    with pytest.raises(bk.InvalidInput, match="parameters"):
        elevate_parameters(dict.fromkeys(interior_names(4), np.nan), 6)
    with pytest.raises(bk.InvalidInput, match="parameters"):
        elevate_parameters(dict.fromkeys(interior_names(4), "a lot"), 6)
    with pytest.raises(bk.InvalidInput, match="degree"):  # lower than the parameters'
        elevate_parameters(dict.fromkeys(interior_names(6), 0.0), 5)
