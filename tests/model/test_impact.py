"""Impulsive impact of the swing foot (seed eqs. 3-5) and the leg exchange."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import bipedknee
from bipedknee.model.impact import impact, impact_matrices

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
XZ = [0, 2]
DTHETA = np.array([0.3, -0.5, 0.8, 0.5, -1.2])  # forward motion: q1 decreasing


def end_of_step(biped):
    """A typical configuration at the end of a step: stance leg behind (q1 = -0.25, leaning
    forward), knees slightly flexed, trunk upright, swing foot on the ground ahead; theta3 solves
    z(swing foot) = 0."""

    def configuration(theta3):
        return np.array([-0.05, 0.2, theta3, -0.1, -0.25])

    theta3 = brentq(lambda t: biped.swing_foot(configuration(t))[0][1], -0.8, -0.1, xtol=1e-15)
    return configuration(theta3)


@pytest.fixture(scope="module")
def impacts(revolute, fourbar):
    out = {}
    for biped in (revolute, fourbar):
        theta = end_of_step(biped)
        out[biped.name] = (theta, impact(biped, theta, DTHETA))
    return out


@pytest.fixture
def case(biped, impacts):
    theta, result = impacts[biped.name]
    return biped, theta, result


def test_end_of_step_state(case):
    biped, theta, _ = case
    position, velocity, _ = biped.swing_foot(theta, DTHETA)
    np.testing.assert_allclose(position[1], 0.0, atol=1e-12)
    assert 0.3 < position[0] < 0.6  # step length: swing foot ahead
    assert velocity[1] < -0.1  # the swing foot is moving down onto the ground
    hip = biped.points(theta)["hip"]
    assert 0.0 < hip[0] < position[0]  # the hip is between the feet
    assert hip[1] > 0.9


def test_landing_foot_stops(case):
    biped, theta, result = case
    np.testing.assert_allclose(result.landing_foot_velocity, 0.0, atol=1e-10)
    # recomputed from the post-impact rates with the free-base Jacobian
    _, _, J2, _ = impact_matrices(biped, theta)
    dxe_plus = np.concatenate([result.dtheta_plus, result.hip_velocity_plus])
    np.testing.assert_allclose(J2 @ dxe_plus, 0.0, atol=1e-10)


def test_angular_momentum_about_landing_foot_conserved(case):
    biped, _, result = case
    np.testing.assert_allclose(result.sigma_landing_minus, result.sigma_plus, rtol=0, atol=1e-9)
    # but it is not conserved about the old stance foot, and sigma about the stance foot is the
    # one of the single-support model
    assert abs(result.sigma_minus - result.sigma_landing_minus) > 1.0
    np.testing.assert_allclose(
        result.sigma_minus, biped.angular_momentum(result.theta, DTHETA), rtol=1e-12
    )
    np.testing.assert_allclose(result.delta, result.sigma_plus / result.sigma_minus, rtol=1e-15)
    assert 0.0 < result.delta < 1.0


def test_angular_momentum_about_landing_foot_independent(case):
    """sigma about the landing foot before and after impact, from the bodies' velocities:
    sum over links of m (r x v) + I w, with Pinocchio's spatial velocities."""
    biped, theta, result = case
    landing = biped.swing_foot(theta)[0]
    x = biped.configuration(theta)
    # the hip rates complete the tree velocity: dX = J_free (Theta rate, hip velocity)
    free = biped.reduction("free")
    for dtheta, hip_velocity, expected in (
        (result.dtheta_minus, result.hip_velocity_minus, result.sigma_landing_minus),
        (result.dtheta_plus, result.hip_velocity_plus, result.sigma_plus),
    ):
        st = free.state_from_tree(x, np.concatenate([dtheta, hip_velocity]))
        data = biped.model.createData()
        pin.forwardKinematics(biped.model, data, x, st.dx)
        sigma = 0.0
        for joint in range(1, biped.model.njoints):
            inertia = biped.model.inertias[joint]
            if inertia.mass == 0.0:
                continue
            placement = data.oMi[joint]
            v = placement.act(data.v[joint])  # spatial velocity in the world frame
            com = placement.act(inertia.lever)
            v_com = v.linear + np.cross(v.angular, com)
            omega = -v.angular[1]  # counterclockwise in the x-z view
            r = com[XZ] - landing
            u = v_com[XZ]
            sigma += inertia.mass * (r[0] * u[1] - r[1] * u[0])
            sigma += (placement.rotation @ inertia.inertia @ placement.rotation.T)[1, 1] * omega
        np.testing.assert_allclose(sigma, expected, rtol=1e-12, atol=1e-9)


def test_kinetic_energy_does_not_increase(case):
    biped, theta, result = case
    assert result.kinetic_energy_plus < result.kinetic_energy_minus
    assert result.energy_loss > 1.0
    np.testing.assert_allclose(
        result.kinetic_energy_minus, biped.kinetic_energy(theta, DTHETA), rtol=1e-12
    )
    # the post-impact energy with Pinocchio
    x = biped.configuration(theta)
    dxe = np.concatenate([result.dtheta_plus, result.hip_velocity_plus])
    dx = biped.reduction("free").state_from_tree(x, dxe).dx
    expected = pin.computeKineticEnergy(biped.model, biped.model.createData(), x, dx)
    np.testing.assert_allclose(result.kinetic_energy_plus, expected, rtol=1e-12)


def test_rear_foot_lifts_off(case):
    _, _, result = case
    assert result.rear_foot_lifts_off
    assert result.rear_foot_velocity[1] > 0.1
    assert result.impulse[1] > 0.0
    # a landing impulse of the order of m |v_foot|: tens of N s
    assert 10.0 < result.impulse[1] < 100.0


def test_pre_impact_hip_velocity(case):
    biped, theta, result = case
    st = biped.state(theta, DTHETA)
    data = biped.model.createData()
    pin.forwardKinematics(biped.model, data, st.x, st.dx)
    pin.updateFramePlacements(biped.model, data)
    hip = pin.getFrameVelocity(biped.model, data, biped.model.getFrameId("hip"), LWA).linear[XZ]
    np.testing.assert_allclose(result.hip_velocity_minus, hip, atol=1e-12)
    np.testing.assert_allclose(result.dtheta_minus, DTHETA, atol=0)


def _constraint_jacobian(biped, x):
    """Landing (right) foot xz rows and, for the four-bar, the loop-closure xz rows."""
    model = biped.model
    data = model.createData()
    pin.computeJointJacobians(model, data, x)
    pin.updateFramePlacements(model, data)

    def jac(name):
        return pin.getFrameJacobian(model, data, model.getFrameId(name), LWA)[XZ]

    rows = [jac("right_foot")]
    if biped.is_closed_loop:
        for side in ("left", "right"):
            rows.append(jac(f"{side}_bar_b_tip") - jac(f"{side}_thigh_pivot_b"))
    return np.vstack(rows)


def test_impulse_matches_pinocchio(case):
    biped, theta, result = case
    st = biped.state(theta, DTHETA)
    J = _constraint_jacobian(biped, st.x)
    data = biped.model.createData()
    v_plus = pin.impulseDynamics(biped.model, data, st.x, st.dx, J, 0.0, 1e-12).copy()
    impulse = data.impulse_c.copy()
    # Pinocchio: M (v+ - v-) = J^T impulse
    M = pin.crba(biped.model, biped.model.createData(), st.x)
    np.testing.assert_allclose(M @ (v_plus - st.dx), J.T @ impulse, atol=1e-8)
    np.testing.assert_allclose(J @ v_plus, 0.0, atol=1e-9)
    np.testing.assert_allclose(result.impulse, impulse[:2], rtol=1e-7, atol=1e-7)
    E = biped.theta_rows()
    np.testing.assert_allclose(result.dtheta_plus, E @ v_plus, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(result.hip_velocity_plus, v_plus[:2], rtol=1e-7, atol=1e-7)
    # the rear foot velocity after impact
    data = biped.model.createData()
    pin.forwardKinematics(biped.model, data, st.x, v_plus)
    pin.updateFramePlacements(biped.model, data)
    rear = pin.getFrameVelocity(biped.model, data, biped.model.getFrameId("left_foot"), LWA)
    np.testing.assert_allclose(result.rear_foot_velocity, rear.linear[XZ], atol=1e-7)


def test_leg_exchange_matrix(biped):
    """LEG_EXCHANGE relabels the legs: theta1 <-> theta4, theta2 <-> theta3, new q1 = old q4."""
    rng = np.random.default_rng(30)
    theta = rng.uniform(-0.5, 0.5, size=5)
    new = bipedknee.LEG_EXCHANGE @ theta
    np.testing.assert_allclose(new[:4], theta[[3, 2, 1, 0]], atol=0)
    q4 = biped.absolute_angles(biped.configuration(theta))["right_shin"]
    np.testing.assert_allclose(new[4], q4, atol=1e-12)
    # exchanging twice returns to the start
    np.testing.assert_allclose(bipedknee.LEG_EXCHANGE @ new, theta, atol=1e-15)


def test_leg_exchange_points(case):
    biped, theta, result = case
    old = biped.points(theta)
    swing_foot = old["right_foot"]
    new = biped.points(result.theta_next)
    swap = {"left": "right", "right": "left"}
    for name, position in new.items():
        side = name.split("_")[0]
        old_name = swap[side] + name[len(side) :] if side in swap else name
        np.testing.assert_allclose(
            position, old[old_name] - swing_foot, rtol=0, atol=1e-10, err_msg=name
        )
    # the same configuration described with the right leg as the stance leg
    same = biped.points(result.theta_next, stance="right")
    for name in ("hip", "trunk_top", "left_foot", "right_foot"):
        np.testing.assert_allclose(same[name], old[name] - swing_foot, atol=1e-10, err_msg=name)


def test_leg_exchange_velocities(case):
    biped, theta, result = case
    np.testing.assert_allclose(result.dtheta_next, bipedknee.LEG_EXCHANGE @ result.dtheta_plus)
    # the new stance foot is at rest and the new angular momentum about it is sigma+
    _, velocity, _ = biped.swing_foot(result.theta_next, result.dtheta_next)
    np.testing.assert_allclose(velocity, result.rear_foot_velocity, atol=1e-9)
    np.testing.assert_allclose(
        biped.angular_momentum(result.theta_next, result.dtheta_next),
        result.sigma_plus,
        rtol=1e-10,
        atol=1e-9,
    )
    np.testing.assert_allclose(
        biped.kinetic_energy(result.theta_next, result.dtheta_next),
        result.kinetic_energy_plus,
        rtol=1e-10,
    )


def test_impact_bad_input(biped):
    theta = np.zeros(5)
    with pytest.raises(bipedknee.InvalidInput) as info:
        impact(biped, theta, np.zeros(4))
    assert info.value.name == "dtheta"
    with pytest.raises(bipedknee.InvalidInput) as info:
        impact(biped, [np.nan] * 5, np.zeros(5))
    assert info.value.name == "theta"
    with pytest.raises(bipedknee.InvalidInput) as info:
        impact(biped, theta, np.zeros(5), stance="middle")
    assert info.value.name == "stance"
