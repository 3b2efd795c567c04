"""The reduction to independent coordinates (:mod:`bipedknee.model.reduction`): Newton's solve of
the loop closures against a direct solve, its quadratic convergence, the velocity and
acceleration maps against finite differences of the solved positions, and its input checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize
from helpers import random_rate, random_theta

import bipedknee as bk
from bipedknee.model.reduction import (
    MAX_ANGLE,
    NEWTON_TOLERANCE,
    Constraint,
    Reduction,
)


def _constraints_and_rows(reduction: Reduction, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(c(X), E X - y), written here from Pinocchio's frame placements alone."""
    model = reduction.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, x)
    out = []
    for c in reduction.constraints:
        p = data.oMf[c.frame1].translation[[0, 2]]
        if c.frame2 is not None:
            p = p - data.oMf[c.frame2].translation[[0, 2]]
        out.append(p)
    return np.concatenate([*out, reduction.rows @ x - y])


THETA = np.array([-0.4, 0.2, -0.15, -0.6, 0.1])


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_the_solve_matches_a_direct_solve_of_the_closure(robot):
    """Newton's solve and SciPy's hybrid root finder, started from the assembled reference,
    land on the same tree coordinates, every constraint closed to rounding."""
    biped = bk.load_biped(robot)
    reduction = biped.reduction("single_support")
    x = reduction.solve(THETA)
    direct = scipy.optimize.root(
        lambda v: _constraints_and_rows(reduction, v, THETA),
        biped.x_reference,
        method="hybr",
        options={"xtol": 1e-13},
    )  # it may report slow progress once at rounding: its own residual is what counts
    assert np.max(np.abs(_constraints_and_rows(reduction, direct.x, THETA))) < 1e-12
    np.testing.assert_allclose(x, direct.x, atol=1e-10)
    assert np.max(np.abs(_constraints_and_rows(reduction, x, THETA))) < 1e-13
    np.testing.assert_allclose(reduction.rows @ x, THETA, atol=1e-15)


def test_newton_converges_quadratically_on_the_four_bar_loops():
    """From a start 1e-2 off the solution, each Newton step squares the residual (up to a
    constant) until rounding: r_{k+1} <= 50 r_k^2."""
    reduction = bk.load_biped("fourbar").reduction("single_support")
    solution = reduction.solve(THETA)
    start = solution + 1e-2 * np.random.default_rng(3).standard_normal(solution.size)
    residuals = []
    for steps in range(1, 5):
        x, _ = reduction._newton(start, THETA, iterations=steps)
        residuals.append(float(np.max(np.abs(_constraints_and_rows(reduction, x, THETA)))))
    assert residuals[0] < 1e-3
    for before, after in zip(residuals, residuals[1:]):
        if before < 1e-14:  # rounding reached
            break
        assert after <= 50.0 * before**2 + 1e-15, residuals
    assert residuals[-1] < NEWTON_TOLERANCE


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_velocity_and_acceleration_maps_are_the_derivatives_of_the_positions(robot):
    """dX = J dy and ddX = J ddy + b: the first and second time derivatives of X(y(t)) along
    y(t) = y + t dy + t^2 ddy / 2, by central differences of solved positions."""
    biped = bk.load_biped(robot)
    reduction = biped.reduction("single_support")
    rng = np.random.default_rng(7)
    y, dy, ddy = random_theta(rng), random_rate(rng), random_rate(rng, 2.0)
    state = reduction.state(y, dy, ddy)
    h = 1e-4

    def x_at(t):
        return reduction.solve(y + t * dy + 0.5 * t**2 * ddy)

    x_plus, x_zero, x_minus = x_at(h), x_at(0.0), x_at(-h)
    np.testing.assert_allclose(state.dx, (x_plus - x_minus) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(state.ddx, (x_plus - 2 * x_zero + x_minus) / h**2, atol=2e-4)
    reduction._kinematics(state.x)  # the solves above moved the shared kinematics
    K = reduction.constraint_jacobian()
    np.testing.assert_allclose(K @ state.jacobian, 0.0, atol=1e-12)  # the constraints hold
    np.testing.assert_allclose(reduction.rows @ state.jacobian, np.eye(5), atol=1e-12)


def test_the_reduced_coriolis_matrix_keeps_the_skew_symmetry():
    """dA/dt - 2C is skew-symmetric (the reduced dynamics stay passive); dA/dt by central
    differences of A along the motion."""
    biped = bk.load_biped("fourbar")
    reduction = biped.reduction("single_support")
    rng = np.random.default_rng(11)
    y, dy = random_theta(rng), random_rate(rng)
    C = reduction.state(y, dy).coriolis_matrix()
    h = 1e-5
    dA = (reduction.state(y + h * dy).mass_matrix - reduction.state(y - h * dy).mass_matrix) / (
        2 * h
    )
    N = dA - 2 * C
    np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * np.max(np.abs(dA)))


def test_bad_coordinates_are_refused_by_name():
    reduction = bk.load_biped("revolute").reduction("single_support")
    with pytest.raises(bk.InvalidInput) as info:
        reduction.solve(np.zeros(4))
    assert info.value.name == "theta"
    with pytest.raises(bk.InvalidInput, match="MAX_ANGLE"):
        reduction.solve(np.array([0.0, 0.0, 0.0, 0.0, 1.01 * MAX_ANGLE]))
    with pytest.raises(bk.InvalidInput) as info:
        reduction.solve(np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    assert info.value.name == "theta"


def test_a_reduction_whose_rows_do_not_complete_the_constraints_is_refused():
    """5 coordinates and 2 constraint rows make 7 tree coordinates; 4 rows do not."""
    biped = bk.load_biped("revolute")
    foot = Constraint("foot", biped.frame_id(biped.description.legs["left"].foot), None)
    E = biped.theta_rows("left")
    assert Reduction(biped, E, [foot], bk.THETA_NAMES).n == 5
    with pytest.raises(bk.InvalidInput) as info:
        Reduction(biped, E[:4], [foot], bk.THETA_NAMES[:4])
    assert info.value.name == "rows" and "5 rows" in str(info.value)
    with pytest.raises(bk.InvalidInput) as info:
        Reduction(biped, E, [foot], bk.THETA_NAMES[:3])
    assert info.value.name == "names"


def test_a_four_bar_that_cannot_close_is_an_assembly_error():
    """Hyperextending the knee by 3 rad puts the pivots farther apart than the bars reach."""
    reduction = bk.load_biped("fourbar").reduction("single_support")
    with pytest.raises(bk.AssemblyError):
        reduction.solve(np.array([3.0, 0.0, 0.0, 0.0, 0.0]))
