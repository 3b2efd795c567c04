"""The gait (:mod:`bipedknee.gait.result`): its metrics against the samples, feasibility, summary."""

import dataclasses

import numpy as np
import pytest
from _gaits import gait

import bipedknee as bk


def test_self_checks():
    g = gait("revolute")
    assert g.max_violation() <= 1e-3 and g.is_feasible()
    assert set(g.constraint_margins) >= {"friction", "clearance", "speed"}
    assert g.check(g.load_robot()).ok


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_the_metrics_agree_with_the_samples(robot):
    """C_W (eq. 30) is the actuator energy per step length; psi (eq. 36) its shares; the energies
    are integrals of |Gamma_i alpha_i dot| over the samples (trapezoids of the 2 ms grid)."""
    g = gait(robot)
    energies = g.energies
    assert sum(energies.values()) / g.step_length == pytest.approx(g.cost, rel=1e-12)
    assert g.psi == pytest.approx({k: v / sum(energies.values()) for k, v in energies.items()})
    quadrature = np.trapezoid(np.abs(g.samples.power), g.samples.t, axis=0)
    np.testing.assert_allclose(list(energies.values()), quadrature, rtol=5e-3)
    assert list(energies) == list(bk.ACTUATORS)
    assert g.impulse_norm == pytest.approx(float(np.hypot(*g.impulse)), rel=1e-15)
    assert g.speed == pytest.approx(g.step_length / g.period, rel=1e-6)
    assert g.family == "cubic"


def test_a_violated_margin_makes_the_gait_infeasible():
    """The worst normalised violation is read from the stored margins: a friction margin of
    of -5 scales is a violation of 5."""
    g = gait("revolute")
    constraints = {k: dict(v) for k, v in g.metrics["constraints"].items()}
    constraints["friction"]["margin"] = -5.0 * constraints["friction"]["scale"]
    worse = dataclasses.replace(g, metrics={**g.metrics, "constraints": constraints})
    assert worse.max_violation() == pytest.approx(5.0)
    assert worse.constraint_margins["friction"] == pytest.approx(-5.0)
    assert not worse.is_feasible() and g.is_feasible()


def test_the_summary_prints_the_metrics():
    g = gait("revolute")
    text = g.summary()
    assert f"C_W              {g.cost:.3f} J/m" in text
    assert f"step length      {g.step_length:.4f} m" in text
    assert f"Delta_H          {g.delta_h * 1000:.2f} mm" in text
    assert ("(stable)" in text) == (abs(g.delta) < 1)
    assert "virtual constr.  cubic, degree 3" in text


def test_gaits_compare_by_their_file_record():
    g = gait("revolute")
    assert g == dataclasses.replace(g, result="another optimiser record")  # not in the file
    assert g != dataclasses.replace(g, cost=g.cost + 1e-9)
    with pytest.raises(TypeError):
        hash(g)
