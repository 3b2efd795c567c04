"""What a gait hands on as a warm start for either family (:mod:`bipedknee.gait.warm_start`):
a virtual-constraint gait its parameters, a free gait its mesh and its virtual start, carried
to another speed and mesh."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _gaits import biped, free_problem, gait, motion_gait

import bipedknee as bk
from bipedknee.exceptions import InvalidInput
from bipedknee.gait import warm_start


# ------------------------------------------------------------------------ warm starts
def test_a_virtual_gait_hands_on_its_parameters():
    g = gait("revolute")
    start = warm_start.warm_start(g)
    assert start == list(g.metrics["parameters"].values())
    assert warm_start.warm_parameters(g) == start
    assert warm_start.virtual_part(start) is start  # unchanged for a virtual search


def test_a_free_gait_hands_on_its_mesh_and_its_virtual_start():
    g = motion_gait()
    assert g.family == "free" and g.delta is None
    start = warm_start.warm_start(g)
    assert warm_start.is_free_start(start)
    json.dumps(start)  # JSON-ready (a design row, a process pool)
    mesh = g.metrics["free_trajectory"]["mesh"]
    np.testing.assert_array_equal(start["mesh"]["q"], mesh["q"])
    assert start["period"] == g.period and start["step_length"] == g.step_length
    # the virtual-constraint gait it started from: what a virtual search takes of it
    expected = dict(gait("revolute").metrics["parameters"])
    assert start["parameters"] == expected
    assert warm_start.virtual_part(start) == expected
    assert warm_start.warm_parameters(g) == list(expected.values())


def test_carried_to_its_own_speed_and_mesh_a_free_start_is_its_decision_vector():
    """At the gait's own speed (T = d / v = T') on a mesh of as many intervals, the carried
    mesh is the recorded one at every point."""
    g = motion_gait()
    start = warm_start.free_start(warm_start.warm_start(g))
    p = free_problem(g.speed)
    z = warm_start.carried_mesh(p, start)
    u = p.unpack(z)
    np.testing.assert_allclose(u["period"], g.period, rtol=1e-12)
    np.testing.assert_allclose(u["theta"], start["q"], atol=1e-12)
    np.testing.assert_allclose(u["dtheta"], start["dq"], atol=1e-9)
    np.testing.assert_allclose(u["torque"], start["torque"], atol=1e-9)


def test_carried_to_another_speed_the_step_is_kept_and_the_rates_scale():
    """The step length d and the joint paths in normalised time are kept: T = d / v, the rates
    scale by v / v', the torques are kept, the speed row d / T - v vanishes, and on a finer
    mesh the paths are the Hermite interpolation of the recorded points."""
    g = motion_gait()
    start = warm_start.free_start(warm_start.warm_start(g))
    p = free_problem(1.2)
    u = p.unpack(warm_start.carried_mesh(p, start))
    np.testing.assert_allclose(u["period"], g.step_length / 1.2, rtol=1e-12)
    np.testing.assert_allclose(u["dtheta"], np.asarray(start["dq"]) * 1.2 / g.speed, atol=1e-9)
    np.testing.assert_allclose(u["torque"], start["torque"], atol=1e-9)
    d = p.step_length(warm_start.carried_mesh(p, start))
    np.testing.assert_allclose(d / u["period"], 1.2, rtol=1e-9)
    fine = free_problem(1.2, intervals=40)
    v = fine.unpack(warm_start.carried_mesh(fine, start))
    np.testing.assert_allclose(v["theta"][::2], start["q"], atol=1e-12)  # the old points
    # between them, the motion the record came from (the cubic gait's samples, in normalised
    # time) to the interpolation's error on 40 intervals
    cubic = gait("revolute").samples
    s = fine.mesh.fractions[1::2]
    expected = np.array([np.interp(s, cubic.t / cubic.t[-1], q) for q in cubic.q.T]).T
    assert np.max(np.abs(v["theta"][1::2] - expected)) < 2e-3


@pytest.mark.parametrize(
    ("part", "value"),
    [("mesh", None), ("t", [0.0, 1.0]), ("q", [[0.0] * 5] * 3), ("period", -1.0)],
)
def test_a_bad_free_start_is_refused_naming_its_part(part, value):
    start = warm_start.warm_start(motion_gait())
    if part in ("t", "q"):
        start["mesh"][part] = value
    else:
        start[part] = value
    with pytest.raises(InvalidInput, match=part):
        warm_start.free_start(start)
    with pytest.raises(InvalidInput, match=part):
        bk.optimize_gait(biped("revolute"), 1.0, x0=start, family="free")


def test_a_virtual_problem_started_from_a_free_gait_takes_its_virtual_start():
    """optimize_gait of the virtual family given a free gait's record starts from the
    parameters it recorded: the gait found is the cubic optimum it started from."""
    g = bk.optimize_gait(
        biped("revolute"), 1.0, x0=warm_start.warm_start(motion_gait()), restarts=0
    )
    assert g.metrics["start"] == "warm"
    np.testing.assert_allclose(g.cost, gait("revolute").cost, rtol=1e-4)
