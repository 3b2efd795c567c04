"""Hybrid simulation: the measured Poincare multiplier matches delta^2 (eqs. 28-29); a free gait
under the tracking controller."""

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.gait.closed_loop import closed_loop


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
    with pytest.raises(bk.InvalidInput, match="controller"):
        bk.simulate(gait("revolute"), controller="pid")
    with pytest.raises(bk.InvalidInput, match="Kp"):
        bk.simulate(gait("revolute"), gains=(0.0, 80.0))


def test_a_free_gait_runs_under_the_tracking_controller():
    """A free gait (the cubic gait's motion on the 20-interval mesh) has no virtual constraints:
    it is simulated under the tracking controller, whose sigma-^2 deviations shrink step by step
    as the gait's returns do under the "hzd" one (the ratio: its dominant Floquet multiplier,
    0.72 at the default gains, tests/gait/test_floquet.py)."""
    from _gaits import motion_gait

    m = motion_gait("revolute")
    res = bk.simulate(m, steps=4, perturbation=0.02, robot=biped("revolute"))
    assert res.controller == "tracking" and res.gains == (1600.0, 80.0)
    assert res.delta_squared is None  # no delta for a free gait
    assert not res.fell and res.converged
    assert 0.6 < res.multiplier < 0.8
    # the output error each impact leaves (the pre-impact state is off the gait's path) shrinks
    # with the deviation from step to step (measured 7.4e-3 in the second step, 3.4e-3 in the
    # fourth)
    loop = closed_loop(m, biped("revolute"), "tracking")
    second = np.abs(loop.output_error(res.theta[res.step == 1])).max()
    assert res.max_output_error < 0.6 * second
    with pytest.raises(bk.InvalidInput, match="free gait"):
        bk.simulate(m, controller="hzd", robot=biped("revolute"))


def test_the_tracking_controller_keeps_a_virtual_constraint_gait_on_its_orbit():
    g = gait("fourbar")
    res = bk.simulate(g, steps=2, perturbation=0.0, robot=biped("fourbar"), controller="tracking")
    np.testing.assert_allclose(res.sigma_minus_squared, res.sigma_star_squared, rtol=1e-7)
    np.testing.assert_allclose(np.diff(res.impact_times), g.period, rtol=1e-7)
    assert res.max_output_error < 1e-7
