"""Hybrid simulation: the measured Poincare multiplier matches delta^2 (eqs. 28-29)."""

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_simulation_converges_with_multiplier_delta_squared(robot):
    g = gait(robot)
    rng = np.random.default_rng(7)
    kick = np.concatenate([np.zeros(5), 0.05 * rng.standard_normal(5)])  # off the zero dynamics
    res = bk.simulate(g, steps=6, perturbation=0.05, state_perturbation=kick, robot=biped(robot))
    assert not res.fell
    assert res.converged
    assert abs(res.multiplier - g.delta**2) < 0.05
    assert res.max_output_error < 1e-6  # the controller has brought the outputs to zero
    # the step duration approaches the gait period as sigma^2 returns to the orbit
    periods = np.diff(res.impact_times)
    assert abs(periods[-1] - g.period) < abs(periods[0] - g.period)


def test_unperturbed_simulation_stays_on_the_gait():
    g = gait("revolute")
    res = bk.simulate(g, steps=3, perturbation=0.0, robot=biped("revolute"))
    np.testing.assert_allclose(res.sigma_minus_squared, res.sigma_star_squared, rtol=1e-5)
    np.testing.assert_allclose(np.diff(res.impact_times), g.period, rtol=1e-5)


def test_bad_input():
    with pytest.raises(bk.InvalidInput):
        bk.simulate("gait.json")
    with pytest.raises(bk.InvalidInput):
        bk.simulate(gait("revolute"), steps=1)
    with pytest.raises(bk.InvalidInput):
        bk.simulate(gait("revolute"), perturbation=float("nan"))
