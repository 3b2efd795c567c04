"""The Floquet multipliers of a gait's closed loop: the return map's fixed point, the multipliers
against the hybrid zero dynamics' delta^2 (eqs. 28-29), their finite differences, and a free
gait's record in its file and summary."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest
from _gaits import biped, gait, motion_gait

import bipedknee as bk
from bipedknee.exceptions import GaitFileError, InvalidInput
from bipedknee.gait.closed_loop import DEFAULT_GAINS, closed_loop
from bipedknee.gait.floquet import FLOQUET_STEP, floquet_multipliers

ROBOTS = ["revolute", "fourbar"]

#: Gains at which the tracking controller holds the motion on the gait's path: a natural frequency
#: of 200 rad/s, five times the default's.
HIGH_GAINS = (4e4, 400.0)


def start(g: bk.Gait) -> np.ndarray:
    """The gait's post-impact state (Theta, dTheta)."""
    return np.concatenate([g.samples.q[0], g.samples.dq[0]])


@cache
def multipliers(robot: str, family: str, controller: str, gains=DEFAULT_GAINS, step=FLOQUET_STEP):
    g = gait(robot) if family == "cubic" else motion_gait(robot)
    return floquet_multipliers(g, gains, controller, robot=biped(robot), step=step)


@cache
def free_gait(robot: str) -> bk.Gait:
    """The free gait at 1.0 m/s on one IPOPT solve of 20 intervals (its record is under test here,
    not its convergence: tests/gait/test_free.py)."""
    return bk.optimize_gait(
        biped(robot), 1.0, family="free", free_refine=False, free_weight_continuation=False
    )


# --------------------------------------------------------------------------- the fixed point
@pytest.mark.parametrize("robot", ROBOTS)
def test_the_gaits_post_impact_state_returns_to_itself(robot):
    """One closed-loop step from the gait's post-impact state, through the touchdown event and
    the impact with the leg exchange, lands on that state again: within the integration's
    tolerance for a virtual-constraint gait under either controller (measured 2-3e-11 under
    "hzd", 2e-9 under "tracking", whose reference is interpolated from the 161 samples), and
    within its accumulated collocation misses for a free gait (the motion gait: measured 1.2e-3
    and 0.8e-3 against per-interval misses of 3.7e-3 and 2.2e-3 rad/s on 20 intervals)."""
    b, g = biped(robot), gait(robot)
    rtol = 1e-10
    for controller, tol in (("hzd", 1e3 * rtol), ("tracking", 1e-7)):
        step = closed_loop(g, b, controller, rtol=rtol).step(start(g))
        assert step.landed
        assert np.max(np.abs(step.z_next - start(g))) < tol, controller
        assert step.t_end == pytest.approx(g.period, abs=1e3 * rtol)
    m = motion_gait(robot)
    record = m.metrics["free_trajectory"]
    accumulated = record["intervals"] * max(record["state_miss"].values())
    step = closed_loop(m, b, "tracking", rtol=rtol).step(start(m))
    assert step.landed
    residual = np.max(np.abs(step.z_next - start(m)))
    assert residual < accumulated
    assert residual > 1e3 * rtol  # the free record is not an exact orbit: the bound is not idle


# --------------------------------------------------------------------------- against delta^2
@pytest.mark.parametrize("robot", ROBOTS)
def test_hzd_multipliers_are_delta_squared_and_the_transversal_ones_vanish(robot):
    """Under the "hzd" controller the zero dynamics are invariant through the impact, so the
    full-order return map has the zero dynamics' multiplier delta^2 of eq. (29) among its nine;
    at high gains the eight transversal ones are near zero (measured 1e-8)."""
    g = gait(robot)
    r = multipliers(robot, "cubic", "hzd", (1e4, 200.0))
    assert r.multipliers.shape == (9,)
    assert r.max_modulus == pytest.approx(g.delta**2, abs=1e-6)
    assert abs(r.multipliers[0].imag) < 1e-9
    assert np.all(np.abs(r.multipliers[1:]) < 1e-4)
    assert r.high_gain_limit == pytest.approx(g.delta**2, rel=1e-9)
    assert r.stable and r.fixed_point_residual < 1e-8
    assert r.section_residual < 1e-6  # the map's image lies on the post-impact section


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracking_multipliers_tend_to_delta_squared_as_the_gains_grow(robot):
    """The tracking controller (the gait's torques plus a PD, no cancellation of the dynamics)
    holds the motion near the virtual constraints as the gains grow, and its largest multiplier
    tends to delta^2 as 1/Kp (measured 0.128 and 0.0065 from delta^2 at Kp 1600 and 40000 on the
    revolute robot, 0.139 and 0.0070 on the four-bar)."""
    d2 = gait(robot).delta ** 2
    low = multipliers(robot, "cubic", "tracking")
    high = multipliers(robot, "cubic", "tracking", HIGH_GAINS)
    assert abs(high.max_modulus - d2) < 0.01
    ratio = HIGH_GAINS[0] / DEFAULT_GAINS[0]  # 25
    assert abs(high.max_modulus - d2) < 2 * abs(low.max_modulus - d2) / ratio
    assert abs(low.max_modulus - d2) > 0.1 * abs(high.max_modulus - d2) * ratio


def test_the_multipliers_do_not_depend_on_the_difference_step():
    """Central differences at a quarter of the step give the same multipliers (measured within
    1e-6 for the first two, 0.720568 and 0.005837; at ten times the step the truncation error,
    of the step squared, moves them by 5e-6 and 5e-5)."""
    a = multipliers("revolute", "cubic", "tracking")
    b = multipliers("revolute", "cubic", "tracking", DEFAULT_GAINS, FLOQUET_STEP / 4)
    np.testing.assert_allclose(b.multipliers[:2], a.multipliers[:2], atol=1e-5)
    assert np.all(np.abs(b.multipliers[2:]) < 1e-4) and np.all(np.abs(a.multipliers[2:]) < 1e-4)
    np.testing.assert_allclose(b.jacobian, a.jacobian, atol=1e-4 * np.abs(a.jacobian).max())


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_free_motions_high_gain_limit_is_its_own_impacts_momentum_ratio(robot):
    """A free gait (the cubic gait's motion on the 20-interval mesh) under high-gain tracking:
    its largest multiplier nears (sigma+/sigma-)^2 of its own impact, recomputed here from its
    last sample with the plain impact model."""
    b, m = biped(robot), motion_gait(robot)
    r = multipliers(robot, "free", "tracking", HIGH_GAINS)
    end = bk.impact(b, m.samples.q[-1], m.samples.dq[-1])
    limit = (end.sigma_plus / end.sigma_minus) ** 2
    assert r.high_gain_limit == pytest.approx(limit, rel=1e-12)
    assert abs(r.max_modulus - limit) < 0.01
    assert r.controller == "tracking" and r.gains == HIGH_GAINS


# --------------------------------------------------------------------------- a free gait
@pytest.mark.slow  # one IPOPT solve (10-90 s) and the multipliers (5-20 s)
def test_a_free_gait_records_its_multipliers_in_its_file_and_summary(tmp_path):
    b, g = biped("revolute"), free_gait("revolute")
    assert g.delta is None and g.metrics["stability"]["delta"] is None
    record = g.floquet
    assert record["controller"] == "tracking" and record["gains"] == list(DEFAULT_GAINS)
    values = np.array(record["multipliers_real"]) + 1j * np.array(record["multipliers_imag"])
    assert values.shape == (9,) and np.all(np.isfinite(values))
    assert g.floquet_max == pytest.approx(np.abs(values).max(), rel=1e-15)
    assert 0 < g.floquet_max < 1  # stable under the default tracking gains
    # the simulated closed loop from a perturbed start: successive sigma-^2 deviations shrink by
    # the dominant multiplier (real, the next ones below 1e-2)
    assert np.all(np.abs(values[1:]) < 1e-2) and abs(values[0].imag) < 1e-9
    sim = bk.simulate(g, steps=6, perturbation=0.02, robot=b)
    assert sim.controller == "tracking" and sim.delta_squared is None and not sim.fell
    assert sim.multiplier == pytest.approx(g.floquet_max, abs=0.02)
    # saved and loaded with the gait, shown in its summary beside "delta none"
    loaded = bk.Gait.load(g.save(tmp_path / "free.json"))
    assert loaded == g and loaded.floquet_max == g.floquet_max
    summary = loaded.summary()
    assert f"floquet max      {g.floquet_max:.4f} (stable under tracking" in summary
    assert "delta            none" in summary
    data = json.loads((tmp_path / "free.json").read_text())
    old = json.loads(json.dumps(data))
    del old["metrics"]["stability"]["floquet"]  # a file written before the record: it loads
    assert bk.Gait.from_dict(old).floquet_max is None
    assert "floquet" not in bk.Gait.from_dict(old).summary()
    bad = json.loads(json.dumps(data))
    bad["metrics"]["stability"]["floquet"]["max_modulus"] = "0.5"
    with pytest.raises(GaitFileError, match="floquet.max_modulus"):
        bk.Gait.from_dict(bad)
    bad = json.loads(json.dumps(data))
    bad["metrics"]["stability"]["floquet"]["multipliers_imag"] = [0.0]
    with pytest.raises(GaitFileError, match="multipliers"):
        bk.Gait.from_dict(bad)
    # the study's row: its own column, beside an empty delta; backed by the gait file
    from bipedknee.study import backing, claims, rows

    row = rows.gait_row(g, "revolute", 1.0, 0.0)
    assert row["floquet_max"] == g.floquet_max and row["delta"] is None
    assert backing.gait_numbers(loaded)["floquet_max"] == g.floquet_max
    assert rows.gait_row(gait("revolute"), "revolute", 1.0, 0.0)["floquet_max"] is None
    assert "floquet_max" in claims.NOT_DEFINED


def test_bad_input():
    g = gait("revolute")
    with pytest.raises(InvalidInput, match="gait"):
        floquet_multipliers("gait.json")
    with pytest.raises(InvalidInput, match="step"):
        floquet_multipliers(g, step=0.1, robot=biped("revolute"))
    with pytest.raises(InvalidInput, match="gains"):
        floquet_multipliers(g, gains=(1.0,), robot=biped("revolute"))
    with pytest.raises(InvalidInput, match="controller"):
        floquet_multipliers(g, controller="lqr", robot=biped("revolute"))
    with pytest.raises(InvalidInput, match="free gait"):
        floquet_multipliers(motion_gait("revolute"), controller="hzd", robot=biped("revolute"))


def test_a_closed_loop_that_falls_is_recorded_as_not_measured(monkeypatch):
    """The builder's record when the multipliers cannot be measured: no number, the reason; the
    file loads and the summary says so."""
    from bipedknee.gait import floquet, free_check

    def falls(*args, **kwargs):
        raise InvalidInput("gains", DEFAULT_GAINS, "a closed loop that lands the swing foot")

    monkeypatch.setattr(floquet, "floquet_multipliers", falls)
    m = motion_gait("revolute")
    record = free_check.stability_record(m, biped("revolute"))
    assert record["max_modulus"] is None and "lands the swing foot" in record["reason"]
    data = m.to_dict()
    data["metrics"]["stability"]["floquet"] = record
    g = bk.Gait.from_dict(json.loads(json.dumps(data)))
    assert g.floquet_max is None
    assert "floquet max      not measured: invalid gains" in g.summary()
    del data["metrics"]["stability"]["floquet"]["reason"]
    with pytest.raises(GaitFileError, match="reason"):
        bk.Gait.from_dict(json.loads(json.dumps(data)))
