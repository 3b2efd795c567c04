"""Analytical derivatives of the single-support dynamics and the impact against finite differences.

The reference values come from the plain model (:meth:`Biped.state`, :meth:`Biped.forward_dynamics`,
:func:`bipedknee.model.impact.impact`), differentiated by Richardson-extrapolated central
differences; the derivative code shares nothing with it but the position solve X(Theta).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_rate, random_theta, richardson_difference

from bipedknee.exceptions import InvalidInput
from bipedknee.model.impact import impact

#: Relative agreement asked of every derivative (to each output's largest derivative).
RTOL = 1e-6
STEP = 1e-3


def _jacobian_fd(f, z):
    return np.column_stack([richardson_difference(f, z, e, STEP) for e in np.eye(z.size)])


def _assert_rows_close(analytic, numeric):
    scale = np.abs(numeric).max(axis=1, keepdims=True)
    np.testing.assert_allclose(analytic, numeric, rtol=0, atol=RTOL * float(scale.max()))
    for a, n, s in zip(analytic, numeric, scale[:, 0]):
        np.testing.assert_allclose(a, n, rtol=0, atol=RTOL * max(s, 1e-3))


def _state_quantities(biped, z):
    theta, dtheta, torques = z[:5], z[5:10], z[10:]
    ddtheta = biped.forward_dynamics(theta, dtheta, torques)
    st = biped.state(theta, dtheta, ddtheta)
    foot = biped.description.legs["right"].foot
    return np.concatenate(
        [
            ddtheta,
            st.ground_reaction,
            st.actuated_velocity,
            st.point(foot),
            st.point_jacobian(foot) @ dtheta,
        ]
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_dynamics_derivatives_match_central_differences(biped, seed):
    rng = np.random.default_rng(seed)
    z = np.concatenate([random_theta(rng), random_rate(rng, 1.5), rng.uniform(-40, 40, 4)])
    d = biped.dynamics_derivatives(z[:5], z[5:10], z[10:])
    np.testing.assert_allclose(
        d.ddtheta, biped.forward_dynamics(z[:5], z[5:10], z[10:]), rtol=1e-10, atol=1e-9
    )
    analytic = np.hstack([d.d_theta, d.d_dtheta, d.d_torques])
    numeric = _jacobian_fd(lambda y: biped.forward_dynamics(y[:5], y[5:10], y[10:]), z)
    _assert_rows_close(analytic, numeric)


@pytest.mark.parametrize("seed", [3, 4])
def test_path_quantity_derivatives_match_central_differences(biped, seed):
    """Ground reaction (eq. 2), actuated velocity, swing-foot position and velocity."""
    rng = np.random.default_rng(seed)
    z = np.concatenate([random_theta(rng), random_rate(rng, 1.5), rng.uniform(-40, 40, 4)])
    p = biped.derivative_evaluator().path(z[:5], z[5:10], z[10:])
    values = np.concatenate(
        [
            p.dynamics.ddtheta,
            p.ground_reaction,
            p.actuated_velocity,
            p.swing_foot,
            p.swing_foot_velocity,
        ]
    )
    np.testing.assert_allclose(values, _state_quantities(biped, z), rtol=1e-9, atol=1e-8)
    d = p.dynamics
    analytic = np.vstack(
        [
            np.hstack([d.d_theta, d.d_dtheta, d.d_torques]),
            p.d_ground_reaction,
            p.d_actuated_velocity,
            p.d_swing_foot,
            p.d_swing_foot_velocity,
        ]
    )
    _assert_rows_close(analytic, _jacobian_fd(lambda y: _state_quantities(biped, y), z))


@pytest.mark.parametrize("seed", [5, 6])
def test_impact_derivatives_match_central_differences(biped, seed):
    rng = np.random.default_rng(seed)
    z = np.concatenate([random_theta(rng), random_rate(rng, 1.5)])

    def outputs(y):
        r = impact(biped, y[:5], y[5:])
        return np.concatenate([r.dtheta_plus, r.impulse, r.rear_foot_velocity])

    d = biped.derivative_evaluator().impact(z[:5], z[5:])
    values = np.concatenate([d.dtheta_plus, d.impulse, d.rear_foot_velocity])
    np.testing.assert_allclose(values, outputs(z), rtol=1e-10, atol=1e-10)
    analytic = np.vstack([d.d_dtheta_plus, d.d_impulse, d.d_rear_foot_velocity])
    _assert_rows_close(analytic, _jacobian_fd(outputs, z))


def test_impact_is_linear_in_the_pre_impact_rate(biped):
    """The dTheta- columns are the impact matrix itself: d(dTheta+) = D dTheta- exactly."""
    rng = np.random.default_rng(7)
    theta, rate = random_theta(rng), random_rate(rng)
    d = biped.derivative_evaluator().impact(theta, rate)
    np.testing.assert_allclose(d.d_dtheta_plus[:, 5:] @ rate, d.dtheta_plus, rtol=1e-10)
    np.testing.assert_allclose(d.d_impulse[:, 5:] @ rate, d.impulse, rtol=1e-10, atol=1e-12)


def test_bad_inputs_are_refused(revolute):
    with pytest.raises(InvalidInput, match="torques"):
        revolute.dynamics_derivatives(np.zeros(5), np.zeros(5), [1.0, np.nan, 0.0, 0.0])
    with pytest.raises(InvalidInput, match="theta"):
        revolute.dynamics_derivatives(np.zeros(4), np.zeros(5), np.zeros(4))
    with pytest.raises(InvalidInput, match="stance"):
        revolute.derivative_evaluator("middle")


@pytest.mark.parametrize("seed", [8, 9])
def test_kinematics_derivatives_match_central_differences(biped, seed):
    """Swing foot and actuated rates at a state (the collocation's points between its nodes)."""
    rng = np.random.default_rng(seed)
    z = np.concatenate([random_theta(rng), random_rate(rng, 1.5)])
    foot = biped.description.legs["right"].foot

    def outputs(y):
        st = biped.state(y[:5], y[5:])
        return np.concatenate([st.point(foot), st.actuated_velocity])

    p, d_p, omega, d_omega, _ = biped.derivative_evaluator().kinematics(z[:5], z[5:])
    np.testing.assert_allclose(np.concatenate([p, omega]), outputs(z), rtol=1e-10, atol=1e-12)
    analytic = np.vstack([np.hstack([d_p, np.zeros((2, 5))]), d_omega])
    _assert_rows_close(analytic, _jacobian_fd(outputs, z))


def test_stacked_path_and_kinematics_agree_with_the_point_by_point_ones(biped):
    """The collocation's stacked evaluations (tree coordinates from the knee maps, no Newton)
    against :meth:`path` and :meth:`kinematics` (Newton's X(Theta), checked above against finite
    differences), state by state, to 1e-9 of each quantity's largest value."""
    rng = np.random.default_rng(11)
    n = 7
    theta = np.array([random_theta(rng) for _ in range(n)])
    dtheta = np.array([random_rate(rng, 1.5) for _ in range(n)])
    torques = rng.uniform(-40, 40, (n, 4))
    ev = biped.derivative_evaluator()
    batch = ev.path_batch(theta, dtheta, torques)
    kin = ev.kinematics_batch(theta, dtheta)
    names = ("x", "ground_reaction", "d_ground_reaction", "actuated_velocity",
             "d_actuated_velocity", "swing_foot", "d_swing_foot", "swing_foot_velocity",
             "d_swing_foot_velocity")  # fmt: skip
    for i in range(n):
        p = ev.path(theta[i], dtheta[i], torques[i])
        expected = {name: getattr(p, name) for name in names}
        for name in ("ddtheta", "d_theta", "d_dtheta", "d_torques"):
            expected[name] = getattr(p.dynamics, name)
        for name, value in expected.items():
            scale = max(float(np.abs(value).max()), 1.0)
            np.testing.assert_allclose(getattr(batch, name)[i], value, rtol=0, atol=1e-9 * scale,
                                       err_msg=name)  # fmt: skip
        foot, d_foot, omega, d_omega, _ = ev.kinematics(theta[i], dtheta[i])
        for got, value in ((kin.foot, foot), (kin.d_foot, d_foot), (kin.omega, omega),
                           (kin.d_omega, d_omega)):  # fmt: skip
            np.testing.assert_allclose(
                got[i], value, rtol=0, atol=1e-9 * max(np.abs(value).max(), 1)
            )


def test_stacked_evaluations_refuse_bad_shapes(revolute):
    ev = revolute.derivative_evaluator()
    with pytest.raises(InvalidInput, match="theta"):
        ev.path_batch(np.zeros((3, 4)), np.zeros((3, 5)), np.zeros((3, 4)))
    with pytest.raises(InvalidInput, match="torques"):
        ev.path_batch(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((2, 4)))
    with pytest.raises(InvalidInput, match="dtheta"):
        ev.kinematics_batch(np.zeros((3, 5)), np.full((3, 5), np.nan))


def _previous_route(module: str = "pinocchio_path"):
    """The stacked evaluations as they were before the world-Jacobian kinematics
    (``benchmarks/pinocchio_path.py``: Pinocchio's frame queries a state) or before the
    placements were stacked (``benchmarks/world_jacobian_path.py``: Pinocchio's world Jacobian
    and frame placements a configuration, the products per state)."""
    import importlib
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    return importlib.import_module(module)


def test_stacked_evaluations_match_the_previous_route_to_round_off(biped):
    """path_batch and kinematics_batch against the route of one Pinocchio frame query a state
    and direction, to 1e-12 of each quantity's largest value (measured worst 1.1e-14)."""
    old = _previous_route()
    rng = np.random.default_rng(12)
    n = 9
    theta = np.array([random_theta(rng) for _ in range(n)])
    dtheta = np.array([random_rate(rng, 1.5) for _ in range(n)])
    torques = rng.uniform(-40, 40, (n, 4))
    ev = biped.derivative_evaluator()
    pairs = [(ev.path_batch(theta, dtheta, torques),
              old.path_batch_calls(ev, theta, dtheta, torques)),
             (ev.kinematics_batch(theta, dtheta), old.kinematics_batch_calls(ev, theta, dtheta))]  # fmt: skip
    for new, ref in pairs:
        for name in new.__dataclass_fields__:
            value = getattr(ref, name)
            scale = max(float(np.abs(value).max()), 1.0)
            np.testing.assert_allclose(getattr(new, name), value, rtol=0, atol=1e-12 * scale,
                                       err_msg=name)  # fmt: skip


def test_states_sharing_a_configuration_give_the_states_alone(biped):
    """``configuration``: several rates and torques at one configuration (in any order, one
    configuration unused) give what one row of theta a state gives."""
    rng = np.random.default_rng(13)
    configs = np.array([random_theta(rng) for _ in range(4)])
    index = np.array([2, 0, 2, 3, 0, 2, 3])
    dtheta = np.array([random_rate(rng, 1.5) for _ in index])
    torques = rng.uniform(-40, 40, (len(index), 4))
    ev = biped.derivative_evaluator()
    shared = ev.path_batch(configs, dtheta, torques, configuration=index)
    alone = ev.path_batch(configs[index], dtheta, torques)
    for name in alone.__dataclass_fields__:
        value = getattr(alone, name)
        scale = max(float(np.abs(value).max()), 1.0)
        np.testing.assert_allclose(getattr(shared, name), value, rtol=0, atol=1e-13 * scale,
                                   err_msg=name)  # fmt: skip


def test_bad_configuration_rows_are_refused(revolute):
    ev = revolute.derivative_evaluator()
    theta, dtheta, torques = np.zeros((2, 5)), np.zeros((3, 5)), np.zeros((3, 4))
    for bad in ([0, 1, 2], [0, 1], [0.0, 1.0, 1.0], [-1, 0, 1]):
        with pytest.raises(InvalidInput, match="configuration"):
            ev.path_batch(theta, dtheta, torques, configuration=np.array(bad))
    with pytest.raises(InvalidInput, match="dtheta"):
        ev.path_batch(theta, dtheta, torques)


@pytest.mark.parametrize("seed", [14, 15])
def test_stacked_placements_match_pinocchios_route_to_round_off(biped, seed):
    """path_batch, kinematics_batch and impact_batch with the planar forward kinematics stacked
    (``placements="stacked"``) against Pinocchio's calls a configuration, and path_batch and
    kinematics_batch against the route before the placements were stacked (its products per
    state), to 1e-12 of each quantity's largest value (measured worst 6e-14)."""
    rng = np.random.default_rng(seed)
    n = 7
    theta = np.array([random_theta(rng) for _ in range(n)])
    dtheta = np.array([random_rate(rng, 1.5) for _ in range(n)])
    torques = rng.uniform(-40, 40, (n, 4))
    ev = biped.derivative_evaluator()
    out = {}
    for route in ("pinocchio", "stacked"):
        ev.placements = route
        out[route] = (ev.path_batch(theta, dtheta, torques), ev.kinematics_batch(theta, dtheta),
                      ev.impact_batch(theta, dtheta))  # fmt: skip
    ev.placements = "stacked"
    world = _previous_route(module="world_jacobian_path")
    out["world"] = (world.path_batch_world(ev, theta, dtheta, torques),
                    world.kinematics_batch_world(ev, theta, dtheta), out["pinocchio"][2])  # fmt: skip
    for new, ref in [*zip(out["stacked"], out["pinocchio"]), *zip(out["stacked"], out["world"])]:
        for name in new.__dataclass_fields__:
            value = getattr(ref, name)
            scale = max(float(np.abs(value).max()), 1.0)
            np.testing.assert_allclose(getattr(new, name), value, rtol=0, atol=1e-12 * scale,
                                       err_msg=name)  # fmt: skip


@pytest.mark.parametrize("seed", [16, 17])
def test_stacked_impacts_are_the_point_by_point_ones(biped, seed):
    """impact_batch against impact (Newton's positions, Pinocchio's frame queries) state by
    state, to 1e-11 of each quantity's largest value (measured worst 1.1e-13: the knee maps'
    positions are Newton's to 2e-14 rad)."""
    rng = np.random.default_rng(seed)
    n = 5
    theta = np.array([random_theta(rng) for _ in range(n)])
    dtheta = np.array([random_rate(rng, 1.5) for _ in range(n)])
    ev = biped.derivative_evaluator()
    batch = ev.impact_batch(theta, dtheta)
    for i in range(n):
        ref, got = ev.impact(theta[i], dtheta[i]), batch.state(i)
        for name in ref.__dataclass_fields__:
            value = getattr(ref, name)
            scale = max(float(np.abs(value).max()), 1.0)
            np.testing.assert_allclose(getattr(got, name), value, rtol=0, atol=1e-11 * scale,
                                       err_msg=f"{name} of state {i}")  # fmt: skip


def test_stacked_impact_derivatives_match_central_differences(biped):
    """The stacked impact's derivatives against central differences of its own values."""
    rng = np.random.default_rng(18)
    z = np.concatenate([random_theta(rng), random_rate(rng, 1.5)])
    ev = biped.derivative_evaluator()

    def outputs(y):
        r = ev.impact_batch(y[None, :5], y[None, 5:]).state(0)
        return np.concatenate([r.dtheta_plus, r.impulse, r.rear_foot_velocity])

    d = ev.impact_batch(z[None, :5], z[None, 5:]).state(0)
    analytic = np.vstack([d.d_dtheta_plus, d.d_impulse, d.d_rear_foot_velocity])
    _assert_rows_close(analytic, _jacobian_fd(outputs, z))


def test_stacked_impacts_refuse_bad_shapes_and_an_unknown_placements_route(revolute, monkeypatch):
    ev = revolute.derivative_evaluator()
    monkeypatch.setattr(ev, "placements", "pinochio")
    with pytest.raises(InvalidInput, match="placements"):
        ev.kinematics_batch(np.zeros((2, 5)), np.zeros((2, 5)))
    monkeypatch.undo()
    with pytest.raises(InvalidInput, match="dtheta_minus"):
        ev.impact_batch(np.zeros((2, 5)), np.zeros((3, 5)))
    with pytest.raises(InvalidInput, match="theta"):
        ev.impact_batch(np.full((2, 5), np.nan), np.zeros((2, 5)))
