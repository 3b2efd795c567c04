"""Virtual constraints: cubic polynomials of q1 (eqs. 11-13)."""

import numpy as np
import pytest

import bipedknee as bk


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
