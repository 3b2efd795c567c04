"""Four-bar knee (seed section III-B): loop closure, bar kinematics, eq. (10) and the polycentric
centre of rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import random_rate, random_theta, richardson_difference

import bipedknee
from bipedknee.model import fourbar as fb

FLEXION_RANGE = np.linspace(0.0, -1.4, 15)

# eq. (10) of the seed, written out: rows (theta1, theta2, theta3, theta4, q1, q_g11, q_g12,
# q_g21, q_g22), columns (Gamma1, ..., Gamma4)
EQ10 = np.array(
    [
        [1, 0, 0, 1],
        [0, 1, 0, -1],
        [0, 0, 1, 1],
        [0, 0, 0, 0],
        [-1, 0, 0, -1],
        [0, 0, 0, 0],
        [1, 0, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0, 1],
    ],
    dtype=float,
)


def _knee_configurations():
    """Stance knee over the flexion range, then the swing knee over the same range."""
    out = []
    for value in FLEXION_RANGE:
        out.append(np.array([value, 0.2, -0.1, -0.3, -0.1]))
        out.append(np.array([-0.3, 0.1, 0.2, value, 0.15]))
    return out


def _frame_positions(biped, x, names):
    data = biped.model.createData()
    pin.framesForwardKinematics(biped.model, data, x)
    return {n: data.oMf[biped.model.getFrameId(n)].translation[[0, 2]].copy() for n in names}


# --------------------------------------------------------------------------- loop closure
def test_loop_closure_over_knee_range(fourbar):
    frames = [f"{s}_{n}" for s in ("left", "right") for n in ("bar_b_tip", "thigh_pivot_b")]
    for theta in _knee_configurations():
        residual = fb.seed_closure_residual(fourbar, theta)
        assert residual.shape == (4,)
        assert np.max(np.abs(residual)) < 1e-10
        st = fourbar.state(theta)
        p = _frame_positions(fourbar, st.x, frames)
        for side in ("left", "right"):
            gap = np.linalg.norm(p[f"{side}_bar_b_tip"] - p[f"{side}_thigh_pivot_b"])
            assert gap < 1e-10
        np.testing.assert_allclose(fourbar.theta_rows() @ st.x, theta, rtol=0, atol=1e-12)


def test_seed_closure_equations_detect_open_loop(fourbar):
    """The seed's equations are not trivially zero: perturbing a bar angle breaks them."""
    theta = np.array([-0.6, 0.2, -0.1, -0.3, -0.1])
    full = fourbar.tree_coordinates(theta)[0]
    t1, t2, t3, t4, q1, qg11, qg12, qg21, qg22 = full
    fourbar_geometry = fourbar.description.closures[0].four_bar
    la, lb, lc, ld = (fourbar_geometry[k] for k in ("l_a", "l_b", "l_c", "l_d"))
    q2 = q1 - t1
    # written with the seed's notation and the reconstruction's offsets beta_a = 0, beta_c = pi
    lc_x, lc_z = lc * np.cos(q2 + np.pi), lc * np.sin(q2 + np.pi)
    first = -la * np.cos(q1) - lb * np.sin(qg11) + lc_x + ld * np.sin(qg12)
    second = -la * np.sin(q1) + lb * np.cos(qg11) + lc_z - ld * np.cos(qg12)
    np.testing.assert_allclose([first, second], 0.0, atol=1e-12)
    qg11 += 0.01
    first = -la * np.cos(q1) - lb * np.sin(qg11) + lc_x + ld * np.sin(qg12)
    assert abs(first) > 1e-4


def test_loop_closure_with_offset_angles():
    """A reconstruction variant (beta_a != 0) still closes the seed's equations with offsets."""
    variant = bipedknee.load_biped("fourbar", beta_a=0.1)
    assert variant.description.closures[0].four_bar["beta_a"] == pytest.approx(0.1)
    for theta in ([0.0, 0.0, 0.0, 0.0, 0.0], [-0.8, 0.2, -0.1, -0.5, 0.1]):
        assert np.max(np.abs(fb.seed_closure_residual(variant, theta))) < 1e-10


# --------------------------------------------------------------------------- bar kinematics
def test_bar_velocities_and_accelerations(fourbar):
    rng = np.random.default_rng(20)
    for _ in range(4):
        theta, dtheta, ddtheta = random_theta(rng), random_rate(rng, 2.0), random_rate(rng, 5.0)
        full, dfull, ddfull = fourbar.tree_coordinates(theta, dtheta, ddtheta)
        assert full.shape == dfull.shape == ddfull.shape == (9,)
        np.testing.assert_allclose(full[:5], theta, atol=1e-12)
        np.testing.assert_allclose(dfull[:5], dtheta, atol=1e-12)
        np.testing.assert_allclose(ddfull[:5], ddtheta, atol=1e-12)

        def along(t, theta=theta, dtheta=dtheta, ddtheta=ddtheta):
            # the coordinates along Theta(t) = theta + t dtheta + t^2/2 ddtheta
            t = float(np.squeeze(t))
            return fourbar.tree_coordinates(
                theta + t * dtheta + 0.5 * t * t * ddtheta, dtheta + t * ddtheta, ddtheta
            )

        def position(t, along=along):
            return along(t)[0]

        def velocity(t, along=along):
            return along(t)[1]

        zero, one = np.zeros(1), np.ones(1)
        np.testing.assert_allclose(
            dfull, richardson_difference(position, zero, one, 1e-3), rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(
            ddfull, richardson_difference(velocity, zero, one, 1e-3), rtol=0, atol=1e-8
        )
        h = 1e-4  # second-order central difference of the positions
        second = (position(h) - 2.0 * position(0.0) + position(-h)) / h**2
        np.testing.assert_allclose(ddfull, second, rtol=0, atol=1e-5)
        # the bars really move relative to the links (they are not rigidly attached)
        assert np.max(np.abs(dfull[5:])) > 0.1


def test_revolute_tree_coordinates_are_theta(revolute):
    theta, dtheta = np.array([-0.4, 0.1, -0.2, -0.3, 0.05]), np.arange(5.0)
    full, dfull, ddfull = revolute.tree_coordinates(theta, dtheta)
    np.testing.assert_allclose(full, theta, atol=1e-12)
    np.testing.assert_allclose(dfull, dtheta, atol=1e-12)
    np.testing.assert_allclose(ddfull, 0.0, atol=1e-12)


# --------------------------------------------------------------------------- D_Gamma
def test_eq10_from_virtual_work():
    """eq. (10) from the virtual work of the motors, eqs. (7)-(9): the actuated displacements
    (delta alpha1, delta theta2, delta theta3, delta alpha2) are linear in the tree coordinates
    and D_Gamma is the transpose of their Jacobian."""
    index = dict(zip(["t1", "t2", "t3", "t4", "q1", "qg11", "qg12", "qg21", "qg22"], range(9)))

    def row(**coefficients):
        out = np.zeros(9)
        for key, value in coefficients.items():
            out[index[key]] = value
        return out

    alpha1 = row(t1=1, q1=-1, qg12=1)  # eq. (7)
    alpha2 = row(t1=1, q1=-1, t2=-1, t3=1, qg22=1)  # eq. (9)
    actuated = np.array([alpha1, row(t2=1), row(t3=1), alpha2])
    np.testing.assert_array_equal(actuated.T, EQ10)
    np.testing.assert_array_equal(fb.SEED_TORQUE_MAP, EQ10)


def test_tree_torque_map_is_eq10(fourbar):
    rng = np.random.default_rng(21)
    for theta in [np.zeros(5)] + [random_theta(rng) for _ in range(3)]:
        np.testing.assert_allclose(fb.tree_torque_map(fourbar, theta), EQ10, rtol=0, atol=1e-10)


def test_actuated_angles_in_the_model(fourbar):
    """eqs. (7)-(9) hold for the joint positions of the Pinocchio tree: alpha1 is the bar d joint
    angle at the stance thigh, alpha2 at the swing thigh."""
    model = fourbar.model
    rng = np.random.default_rng(22)
    for _ in range(3):
        theta = random_theta(rng)
        full = fourbar.tree_coordinates(theta)[0]
        x = fourbar.configuration(theta)
        t1, t2, t3, t4, q1, qg11, qg12, qg21, qg22 = full
        q4 = q1 - t1 + t2 - t3 + t4
        alpha1 = x[model.joints[model.getJointId("left_bar_d_joint")].idx_q]
        alpha2 = x[model.joints[model.getJointId("right_bar_d_joint")].idx_q]
        np.testing.assert_allclose(alpha1, t1 - q1 + qg12, atol=1e-12)  # eq. (7)
        np.testing.assert_allclose(alpha2, t4 - q4 + qg22, atol=1e-12)  # eq. (8)
        np.testing.assert_allclose(alpha2, t1 - q1 - t2 + t3 + qg22, atol=1e-12)  # eq. (9)
        np.testing.assert_allclose(EQ10.T @ full, [alpha1, t2, t3, alpha2], atol=1e-12)


def test_reduced_torque_map_power(fourbar):
    """The 5x4 D_Gamma is J^T D_Gamma(tree) with J = d(tree coordinates)/dTheta, and motor power
    Gamma . d(actuated angles)/dt equals the generalised power (D_Gamma Gamma) . dTheta."""
    rng = np.random.default_rng(23)
    for _ in range(4):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        gamma = rng.uniform(-50.0, 50.0, size=4)
        D = fourbar.torque_map(theta)
        assert D.shape == (5, 4)
        jac = np.column_stack(
            [
                richardson_difference(lambda t: fourbar.tree_coordinates(t)[0], theta, e, 1e-3)
                for e in np.eye(5)
            ]
        )
        np.testing.assert_allclose(D, jac.T @ EQ10, rtol=0, atol=1e-9)
        st = fourbar.state(theta, dtheta)
        dfull = fourbar.tree_coordinates(theta, dtheta)[1]
        actuated_velocity = EQ10.T @ dfull
        np.testing.assert_allclose(st.actuated_velocity, actuated_velocity, atol=1e-12)
        np.testing.assert_allclose(
            gamma @ actuated_velocity, (D @ gamma) @ dtheta, rtol=1e-12, atol=1e-9
        )
        # the knee motor does not drive theta1 one to one (the four-bar ratio)
        assert abs(D[0, 0] - 1.0) > 0.05


# --------------------------------------------------------------------------- centre of rotation
def test_center_moves_with_flexion(fourbar):
    centres = fb.center_over_flexion(fourbar, [0.0, 0.5, 1.0])
    assert centres.shape == (3, 2)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.linalg.norm(centres[i] - centres[j]) > 0.005
    # the centre stays near the knee (within the size of the mechanism)
    assert np.max(np.linalg.norm(centres, axis=1)) < 0.06


def test_revolute_center_is_knee_point(revolute):
    centres = fb.center_over_flexion(revolute, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(centres, 0.0, atol=1e-9)
    theta = np.array([-0.7, 0.2, -0.1, -0.4, 0.1])
    for side in ("left", "right"):
        world, shin = fb.instantaneous_center(revolute, theta, side=side)
        np.testing.assert_allclose(world, revolute.points(theta)[f"{side}_knee_point"], atol=1e-9)
        np.testing.assert_allclose(shin, 0.0, atol=1e-9)


def _line_intersection(a1, a2, b1, b2):
    """Intersection of line (a1, a2) with line (b1, b2)."""
    da, db = a2 - a1, b2 - b1
    s = np.linalg.solve(np.column_stack([da, -db]), b1 - a1)
    return a1 + s[0] * da


def test_center_is_intersection_of_bar_lines(fourbar):
    names = ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d", "knee_point")
    rng = np.random.default_rng(24)
    for theta in [np.zeros(5)] + [random_theta(rng) for _ in range(3)]:
        st = fourbar.state(theta)
        p = _frame_positions(fourbar, st.x, [f"{s}_{n}" for s in ("left", "right") for n in names])
        angles = fourbar.absolute_angles(st.x)
        for side in ("left", "right"):
            p1, p2, p3, p4, knee = (p[f"{side}_{n}"] for n in names)
            expected = _line_intersection(p2, p3, p1, p4)
            world, shin = fb.instantaneous_center(fourbar, theta, side=side)
            np.testing.assert_allclose(world, expected, rtol=0, atol=1e-10)
            # in the shin frame, relative to the knee point
            q = angles[f"{side}_shin"]
            rotation = np.array([[np.cos(q), -np.sin(q)], [np.sin(q), np.cos(q)]])
            np.testing.assert_allclose(shin, rotation.T @ (expected - knee), atol=1e-10)


def test_center_over_flexion_is_stance_knee_centre(fourbar):
    flexion = [0.2, 0.9]
    centres = fb.center_over_flexion(fourbar, flexion)
    for phi, centre in zip(flexion, centres):
        _, shin = fb.instantaneous_center(fourbar, np.array([-phi, 0.3, -0.2, -0.5, 0.1]))
        # the centre in the shin frame depends only on the knee angle
        np.testing.assert_allclose(centre, shin, atol=1e-10)


# --------------------------------------------------------------------------- singularities
def test_knee_not_singular_over_range(fourbar):
    for value in np.linspace(0.05, -1.3, 28):
        for theta in (
            np.array([value, 0.1, -0.1, -0.3, 0.0]),
            np.array([-0.3, 0.1, -0.1, value, 0.0]),
        ):
            st = fourbar.state(theta)
            assert np.isfinite(st.condition_number)
            assert st.condition_number < 1e8
            assert np.max(np.abs(fb.seed_closure_residual(fourbar, theta))) < 1e-10


def test_knee_toggle_is_reported(fourbar):
    """Past the toggle position of the bars (theta1 about -2.78 rad) the loop cannot close."""
    with pytest.raises((bipedknee.AssemblyError, bipedknee.SingularConfiguration)):
        fourbar.state(np.array([-2.9, 0.0, 0.0, 0.0, 0.0]))


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call",
    [
        lambda b: fb.seed_closure_residual(b, np.zeros(5)),
        lambda b: fb.tree_torque_map(b, np.zeros(5)),
    ],
)
def test_four_bar_functions_reject_revolute(revolute, call):
    with pytest.raises(bipedknee.InvalidInput) as info:
        call(revolute)
    assert info.value.name == "biped"


def test_four_bar_bad_arguments(fourbar):
    with pytest.raises(bipedknee.InvalidInput) as info:
        fb.instantaneous_center(fourbar, np.zeros(5), side="middle")
    assert info.value.name == "side"
    with pytest.raises(bipedknee.InvalidInput) as info:
        fb.center_over_flexion(fourbar, [0.1, np.nan])
    assert info.value.name == "flexion"
    with pytest.raises(bipedknee.InvalidInput) as info:
        fb.seed_closure_residual(fourbar, np.zeros(3))
    assert info.value.name == "theta"
