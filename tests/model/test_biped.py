"""Single-support dynamics of bipedknee.model.biped (eqs. 1-2) against independent computations."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import central_difference, random_rate, random_theta, richardson_difference
from scipy.integrate import solve_ivp

import bipedknee

G0 = 9.81
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
XZ = [0, 2]


def _tree_constraints(biped, x, dx, stance="left"):
    """Constraint Jacobian (stance-foot pin and the loop closures, xz rows) and its drift
    dK/dt dX, written directly on the Pinocchio model."""
    model = biped.model
    data = model.createData()
    pin.forwardKinematics(model, data, x, dx, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, x)
    pin.updateFramePlacements(model, data)
    pairs = [(f"{stance}_foot", None)]
    if biped.is_closed_loop:
        pairs += [(f"{s}_bar_b_tip", f"{s}_thigh_pivot_b") for s in ("left", "right")]
    rows, drift = [], []
    for first, second in pairs:
        jac = pin.getFrameJacobian(model, data, model.getFrameId(first), LWA)[XZ]
        acc = pin.getFrameClassicalAcceleration(model, data, model.getFrameId(first), LWA).linear
        acc = acc[XZ]
        if second is not None:
            jac = jac - pin.getFrameJacobian(model, data, model.getFrameId(second), LWA)[XZ]
            acc2 = pin.getFrameClassicalAcceleration(model, data, model.getFrameId(second), LWA)
            acc = acc - acc2.linear[XZ]
        rows.append(jac)
        drift.append(acc)
    return np.vstack(rows), np.concatenate(drift)


def _tree_torques(biped, gamma, stance="left"):
    """Joint torques of the motors in the tree: knees (revolute knee joint, or bar d at the thigh
    for the four-bar knee: alpha = q_g12 - q2) and hips; theta2 = q5 - q2 is minus the hip joint
    angle (the thigh is the hip joint's child)."""
    model = biped.model
    swing = "right" if stance == "left" else "left"
    knee = "knee" if not biped.is_closed_loop else "bar_d_joint"
    tau = np.zeros(model.nv)

    def add(joint, value):
        tau[model.joints[model.getJointId(joint)].idx_v] += value

    add(f"{stance}_{knee}", gamma[0])
    add(f"{stance}_hip", -gamma[1])
    add(f"{swing}_hip", -gamma[2])
    add(f"{swing}_{knee}", gamma[3])
    return tau


# --------------------------------------------------------------------------- inertia matrix
def test_mass_matrix_symmetric_positive_definite(biped):
    rng = np.random.default_rng(1)
    for _ in range(6):
        A = biped.mass_matrix(random_theta(rng))
        assert A.shape == (5, 5)
        np.testing.assert_allclose(A, A.T, rtol=0, atol=1e-12)
        eigenvalues = np.linalg.eigvalsh(A)
        assert eigenvalues.min() > 1e-3
        # the largest inertia, about the foot, is of order m h^2 (about 66.5 kg x 1.1^2 m^2 + ...)
        assert 50.0 < eigenvalues.max() < 300.0


def test_mass_matrix_independent_of_q1(biped):
    rng = np.random.default_rng(2)
    for _ in range(4):
        theta = random_theta(rng)
        A = biped.mass_matrix(theta)
        for q1 in (-0.4, 0.0, 0.37, 1.2):
            other = theta.copy()
            other[4] = q1
            np.testing.assert_allclose(biped.mass_matrix(other), A, rtol=0, atol=1e-10)
        # while the gravity forces do depend on q1
        shifted = theta.copy()
        shifted[4] += 0.3
        assert np.max(np.abs(biped.gravity_vector(shifted) - biped.gravity_vector(theta))) > 1.0


def test_mass_matrix_same_for_either_stance_leg(biped):
    """The robot is left/right symmetric, so A does not depend on which leg is leg 1."""
    rng = np.random.default_rng(21)
    theta = random_theta(rng)
    np.testing.assert_allclose(
        biped.mass_matrix(theta, stance="right"), biped.mass_matrix(theta), rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(
        biped.gravity_vector(theta, stance="right"), biped.gravity_vector(theta), atol=1e-9
    )


def test_angular_momentum_and_kinetic_energy(biped):
    rng = np.random.default_rng(3)
    for _ in range(5):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        st = biped.state(theta, dtheta)
        A = st.mass_matrix
        # q1 is the absolute angle of the whole robot about the pinned foot: the last row of A
        # gives the angular momentum about the foot (computed from the centroidal momentum)
        np.testing.assert_allclose(
            biped.angular_momentum(theta, dtheta), A[4] @ dtheta, rtol=1e-12, atol=1e-9
        )
        # tree velocity by finite differences of the solved configuration
        dx_fd = richardson_difference(biped.configuration, theta, dtheta, 1e-3)
        np.testing.assert_allclose(st.dx, dx_fd, rtol=0, atol=1e-9)
        data = biped.model.createData()
        expected = pin.computeKineticEnergy(biped.model, data, st.x, st.dx)
        np.testing.assert_allclose(0.5 * dtheta @ A @ dtheta, expected, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(biped.kinetic_energy(theta, dtheta), expected, rtol=1e-12)
        data = biped.model.createData()
        expected_fd = pin.computeKineticEnergy(biped.model, data, st.x, dx_fd)
        np.testing.assert_allclose(biped.kinetic_energy(theta, dtheta), expected_fd, rtol=1e-8)


# --------------------------------------------------------------------------- C and G
def test_coriolis_skew_symmetry(biped):
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(4):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        dA = central_difference(biped.mass_matrix, theta, dtheta, h)
        C = biped.coriolis_matrix(theta, dtheta)
        N = dA - 2.0 * C
        scale = np.max(np.abs(biped.mass_matrix(theta)))
        np.testing.assert_allclose(N + N.T, 0.0, rtol=0, atol=1e-7 * scale)
        # the same with a more accurate derivative of A, and dA/dt = C + C^T
        dA = richardson_difference(biped.mass_matrix, theta, dtheta, 1e-3)
        np.testing.assert_allclose(dA, C + C.T, rtol=0, atol=1e-10 * scale)
        # not trivially: the Coriolis matrix itself is far from zero and from skew
        assert np.max(np.abs(C)) > 1.0
        assert np.max(np.abs(N)) > 1.0


def test_coriolis_and_gravity_are_inverse_dynamics_at_rest_acceleration(biped):
    rng = np.random.default_rng(5)
    for _ in range(4):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        C = biped.coriolis_matrix(theta, dtheta)
        G = biped.gravity_vector(theta)
        Q = biped.inverse_dynamics(theta, dtheta, np.zeros(5))
        np.testing.assert_allclose(C @ dtheta + G, Q, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(
            biped.inverse_dynamics(theta, np.zeros(5), np.zeros(5)), G, rtol=1e-12, atol=1e-9
        )


def test_inverse_dynamics_is_lagrange_equation(biped):
    """Q = A ddTheta + C dTheta + G for arbitrary accelerations."""
    rng = np.random.default_rng(51)
    theta, dtheta, ddtheta = random_theta(rng), random_rate(rng, 2.0), random_rate(rng, 5.0)
    A = biped.mass_matrix(theta)
    C = biped.coriolis_matrix(theta, dtheta)
    G = biped.gravity_vector(theta)
    np.testing.assert_allclose(
        biped.inverse_dynamics(theta, dtheta, ddtheta),
        A @ ddtheta + C @ dtheta + G,
        rtol=1e-10,
        atol=1e-8,
    )


def test_gravity_is_gradient_of_potential_energy(biped):
    rng = np.random.default_rng(6)
    for _ in range(3):
        theta = random_theta(rng)
        grad = np.array(
            [richardson_difference(biped.potential_energy, theta, e, 1e-3) for e in np.eye(5)]
        )
        np.testing.assert_allclose(biped.gravity_vector(theta), grad, rtol=0, atol=1e-7)


# --------------------------------------------------------------------------- forward dynamics
def test_forward_then_actuator_torques(biped):
    rng = np.random.default_rng(7)
    for _ in range(5):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        gamma = rng.uniform(-60.0, 60.0, size=4)
        ddtheta = biped.forward_dynamics(theta, dtheta, gamma)
        got, residual = biped.actuator_torques(theta, dtheta, ddtheta)
        np.testing.assert_allclose(got, gamma, rtol=0, atol=1e-8)
        assert abs(residual) < 1e-8
        D = biped.torque_map(theta)
        np.testing.assert_allclose(
            biped.inverse_dynamics(theta, dtheta, ddtheta), D @ gamma, rtol=0, atol=1e-8
        )
        # an acceleration that the motors cannot produce leaves a residual on q1
        ddtheta_bad = ddtheta + np.array([0.0, 0.0, 0.0, 0.0, 1.0])
        _, residual_bad = biped.actuator_torques(theta, dtheta, ddtheta_bad)
        assert abs(residual_bad) > 1.0


def test_torque_map_revolute_is_constant(revolute):
    rng = np.random.default_rng(8)
    expected = np.vstack([np.eye(4), np.zeros((1, 4))])  # eq. (1): zeros and units
    for _ in range(3):
        np.testing.assert_allclose(revolute.torque_map(random_theta(rng)), expected, atol=1e-12)


def test_forward_dynamics_matches_constrained_tree_dynamics(biped):
    """ddTheta against Pinocchio's KKT forward dynamics of the tree with the stance foot pinned
    and the loops closed (pin.forwardDynamics with an explicit constraint Jacobian); the
    multiplier of the foot constraint is the ground reaction R1."""
    rng = np.random.default_rng(9)
    E = biped.theta_rows()
    for _ in range(3):
        theta, dtheta = random_theta(rng), random_rate(rng, 1.5)
        gamma = rng.uniform(-60.0, 60.0, size=4)
        ddtheta = biped.forward_dynamics(theta, dtheta, gamma)
        st = biped.state(theta, dtheta, ddtheta)
        K, drift = _tree_constraints(biped, st.x, st.dx)
        data = biped.model.createData()
        ddx = pin.forwardDynamics(
            biped.model, data, st.x, st.dx, _tree_torques(biped, gamma), K, drift, 0.0
        )
        np.testing.assert_allclose(E @ ddx, ddtheta, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(st.ddx, ddx, rtol=1e-9, atol=1e-8)
        reaction = data.lambda_c[:2].copy()
        np.testing.assert_allclose(
            biped.ground_reaction(theta, dtheta, ddtheta), reaction, rtol=1e-9, atol=1e-7
        )
        # eq. (2) with the CoM acceleration of Pinocchio
        data = biped.model.createData()
        pin.centerOfMass(biped.model, data, st.x, st.dx, ddx)
        expected = biped.mass * (data.acom[0][XZ] + np.array([0.0, G0]))
        np.testing.assert_allclose(reaction, expected, rtol=1e-9, atol=1e-7)


# --------------------------------------------------------------------------- energy
def _passive_energy_drift(biped, y0, horizon):
    def rhs(t, y):
        return np.concatenate([y[5:], biped.forward_dynamics(y[:5], y[5:], np.zeros(4))])

    def energy(y):
        return biped.kinetic_energy(y[:5], y[5:]) + biped.potential_energy(y[:5])

    sol = solve_ivp(
        rhs,
        (0.0, horizon),
        y0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        t_eval=np.linspace(0.0, horizon, 11),
    )
    assert sol.status == 0, sol.message
    assert sol.t[-1] == pytest.approx(horizon)
    energies = np.array([energy(y) for y in sol.y.T])
    kinetic = np.array([biped.kinetic_energy(y[:5], y[5:]) for y in sol.y.T])
    return energies, kinetic, sol


def test_passive_motion_conserves_energy_hanging(biped):
    """1 s of passive motion (zero torques) around the hanging equilibrium (foot pinned above,
    every link hanging down: q1 = pi, theta3 = pi); the motion stays inside the four-bar range."""
    y0 = np.array([-0.2, 0.1, np.pi - 0.1, -0.3, np.pi + 0.05, 0.1, -0.1, 0.1, 0.1, -0.1])
    energies, kinetic, sol = _passive_energy_drift(biped, y0, 1.0)
    np.testing.assert_allclose(energies, energies[0], rtol=1e-6, atol=0)
    # the motion is not trivial: tens of joules are exchanged between kinetic and potential
    assert kinetic.max() - kinetic.min() > 10.0
    assert np.max(np.abs(energies - energies[0])) < 1e-6 * (kinetic.max() - kinetic.min())
    assert np.ptp(sol.y[0]) > 0.2  # the knee moves


def test_passive_motion_conserves_energy_falling(revolute):
    """1 s of passive fall from a walking-like posture (the revolute robot collapses: fine)."""
    y0 = np.array([-0.2, 0.1, -0.1, -0.3, 0.05, 0.1, -0.1, 0.1, 0.1, -0.1])
    energies, kinetic, _ = _passive_energy_drift(revolute, y0, 1.0)
    np.testing.assert_allclose(energies, energies[0], rtol=1e-6, atol=0)
    assert kinetic.max() > 100.0


def test_passive_motion_conserves_energy_falling_fourbar(fourbar):
    """The four-bar robot collapses too, and its knee reaches the toggle position of the bars
    (theta1 about -2.78 rad) after about 0.53 s; the first 0.35 s conserve energy."""
    y0 = np.array([-0.2, 0.1, -0.1, -0.3, 0.05, 0.1, -0.1, 0.1, 0.1, -0.1])
    energies, kinetic, _ = _passive_energy_drift(fourbar, y0, 0.35)
    np.testing.assert_allclose(energies, energies[0], rtol=1e-6, atol=0)
    assert kinetic.max() > 5.0


# --------------------------------------------------------------------------- hand-written model
# Revolute robot, seed section II, written independently in absolute angles q = (q1, ..., q5):
# link upward axis u(q) = (-sin q, cos q), stance foot pinned at the origin.
M1, M2, M5 = 3.48, 8.1, 43.35
L1, L2 = 0.501, 0.497
S1, S2, S5 = 0.215, 0.215, 0.386
I1, I2, I5 = 0.058, 0.145, 2.137


def _u(q):
    return np.array([-np.sin(q), np.cos(q)])


def _du(q):
    return np.array([-np.cos(q), -np.sin(q)])


# (mass, inertia, link index of the angle, [(coefficient, link index) of the CoM position])
# indices: 0 = q1 stance shin, 1 = q2 stance thigh, 2 = q3 swing thigh, 3 = q4 swing shin, 4 = q5
_LINKS = [
    (M1, I1, 0, [(L1 - S1, 0)]),  # stance shin, CoM 0.286 above the foot
    (M2, I2, 1, [(L1, 0), (L2 - S2, 1)]),  # stance thigh, CoM 0.215 below the hip
    (M5, I5, 4, [(L1, 0), (L2, 1), (S5, 4)]),  # trunk, CoM 0.386 above the hip
    (M2, I2, 2, [(L1, 0), (L2, 1), (-S2, 2)]),  # swing thigh, hip - s3 u(q3)
    (M1, I1, 3, [(L1, 0), (L2, 1), (-L2, 2), (-S1, 3)]),  # swing shin, knee - s4 u(q4)
]

# q = T Theta with q1 = q1, q2 = q1 - theta1, q5 = q2 + theta2, q3 = q5 - theta3, q4 = q3 + theta4
_T = np.array(
    [
        [0, 0, 0, 0, 1],
        [-1, 0, 0, 0, 1],
        [-1, 1, -1, 0, 1],
        [-1, 1, -1, 1, 1],
        [-1, 1, 0, 0, 1],
    ],
    dtype=float,
)


def _hand_model(theta):
    q = _T @ theta
    M = np.zeros((5, 5))
    dV = np.zeros(5)
    V = 0.0
    for mass, inertia, angle, terms in _LINKS:
        J = np.zeros((2, 5))
        position = np.zeros(2)
        for coefficient, k in terms:
            position += coefficient * _u(q[k])
            J[:, k] += coefficient * _du(q[k])
        e = np.zeros(5)
        e[angle] = 1.0
        M += mass * J.T @ J + inertia * np.outer(e, e)
        V += mass * G0 * position[1]
        dV += mass * G0 * J[1]
    return _T.T @ M @ _T, _T.T @ dV, V, q


def test_revolute_matches_hand_written_lagrangian(revolute):
    rng = np.random.default_rng(10)
    for _ in range(6):
        theta = random_theta(rng)
        A, G, V, q = _hand_model(theta)
        np.testing.assert_allclose(revolute.mass_matrix(theta), A, rtol=0, atol=1e-10)
        np.testing.assert_allclose(revolute.gravity_vector(theta), G, rtol=0, atol=1e-10)
        np.testing.assert_allclose(revolute.potential_energy(theta), V, rtol=1e-12, atol=1e-10)
        angles = revolute.absolute_angles(revolute.configuration(theta))
        expected = dict(zip(["left_shin", "left_thigh", "right_thigh", "right_shin", "trunk"], q))
        for link, value in expected.items():
            np.testing.assert_allclose(angles[link], value, rtol=0, atol=1e-12)
        # positions of the named points
        points = revolute.points(theta)
        knee = L1 * _u(q[0])
        hip = knee + L2 * _u(q[1])
        swing_knee = hip - L2 * _u(q[2])
        np.testing.assert_allclose(points["left_knee_point"], knee, atol=1e-12)
        np.testing.assert_allclose(points["hip"], hip, atol=1e-12)
        np.testing.assert_allclose(points["trunk_top"], hip + 0.625 * _u(q[4]), atol=1e-12)
        np.testing.assert_allclose(points["right_knee_point"], swing_knee, atol=1e-12)
        np.testing.assert_allclose(points["right_foot"], swing_knee - L1 * _u(q[3]), atol=1e-12)


# --------------------------------------------------------------------------- kinematics
def test_swing_foot_jacobian_and_velocity(biped):
    rng = np.random.default_rng(12)

    def foot(theta):
        return biped.swing_foot(theta)[0]

    for _ in range(3):
        theta, dtheta = random_theta(rng), random_rate(rng, 2.0)
        position, velocity, jac = biped.swing_foot(theta, dtheta)
        np.testing.assert_allclose(position, biped.points(theta)["right_foot"], atol=1e-14)
        jac_fd = np.column_stack([richardson_difference(foot, theta, e, 1e-3) for e in np.eye(5)])
        np.testing.assert_allclose(jac, jac_fd, rtol=0, atol=1e-10)
        np.testing.assert_allclose(velocity, jac_fd @ dtheta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(velocity, jac @ dtheta, rtol=0, atol=1e-13)
        # the stance foot stays pinned at the origin
        np.testing.assert_allclose(biped.points(theta)["left_foot"], [0.0, 0.0], atol=1e-12)


def test_centre_of_mass_velocity_and_acceleration(biped):
    rng = np.random.default_rng(13)
    for _ in range(3):
        theta, dtheta, ddtheta = random_theta(rng), random_rate(rng, 2.0), random_rate(rng, 4.0)
        com, vcom, acom = biped.center_of_mass(theta, dtheta, ddtheta)

        def com_at(t, theta=theta, dtheta=dtheta, ddtheta=ddtheta):
            t = float(np.squeeze(t))
            return biped.center_of_mass(theta + t * dtheta + 0.5 * t * t * ddtheta)[0]

        vcom_fd = richardson_difference(com_at, np.zeros(1), np.ones(1), 1e-3)
        np.testing.assert_allclose(vcom, vcom_fd, rtol=0, atol=1e-9)
        h = 1e-4
        second = (com_at(h) - 2.0 * com_at(0.0) + com_at(-h)) / h**2
        np.testing.assert_allclose(acom, second, atol=2e-5)
        np.testing.assert_allclose(
            biped.ground_reaction(theta, dtheta, ddtheta),
            biped.mass * (second + np.array([0.0, G0])),
            atol=2e-3,
        )


def test_ground_reaction_is_momentum_rate(biped):
    """R1 = d(linear momentum)/dt - m g, from Pinocchio's centroidal momentum rate and from the
    base (hip translation) rows of the tree's inverse dynamics."""
    rng = np.random.default_rng(14)
    for _ in range(3):
        theta, dtheta, ddtheta = random_theta(rng), random_rate(rng, 2.0), random_rate(rng, 4.0)
        st = biped.state(theta, dtheta, ddtheta)
        data = biped.model.createData()
        pin.computeCentroidalMomentumTimeVariation(biped.model, data, st.x, st.dx, st.ddx)
        dh = data.dhg.linear[XZ]
        expected = dh + biped.mass * np.array([0.0, G0])
        reaction = biped.ground_reaction(theta, dtheta, ddtheta)
        np.testing.assert_allclose(reaction, expected, rtol=1e-10, atol=1e-8)
        tau = pin.rnea(biped.model, biped.model.createData(), st.x, st.dx, st.ddx)
        np.testing.assert_allclose(reaction, tau[:2], rtol=1e-10, atol=1e-8)
        # at rest the foot carries the weight
    np.testing.assert_allclose(
        biped.ground_reaction(theta, np.zeros(5), np.zeros(5)), [0.0, 66.51 * G0], atol=1e-9
    )


def test_potential_energy(biped):
    rng = np.random.default_rng(15)
    for _ in range(3):
        theta = random_theta(rng)
        st = biped.state(theta)
        data = biped.model.createData()
        expected = pin.computePotentialEnergy(biped.model, data, st.x)
        np.testing.assert_allclose(biped.potential_energy(theta), expected, rtol=1e-12)
        z = biped.center_of_mass(theta)[0][1]
        np.testing.assert_allclose(biped.potential_energy(theta), 66.51 * G0 * z, rtol=1e-12)


def test_points_at_standing(biped):
    points = biped.points(np.zeros(5))
    assert set(points) == {
        "hip",
        "trunk_top",
        "left_foot",
        "right_foot",
        "left_knee_point",
        "right_knee_point",
    }
    np.testing.assert_allclose(points["left_foot"], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(points["hip"], [0.0, 0.998], atol=1e-12)


def test_leaning_moves_points(biped):
    """q1 turns the whole robot about the foot: points rotate by q1 (counterclockwise)."""
    rng = np.random.default_rng(16)
    theta = random_theta(rng)
    turned = theta.copy()
    turned[4] += 0.3
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s], [s, c]])
    a, b = biped.points(theta), biped.points(turned)
    for name in a:
        np.testing.assert_allclose(b[name], R @ a[name], atol=1e-12, err_msg=name)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call, name",
    [
        (lambda b: b.mass_matrix(np.zeros(4)), "theta"),
        (lambda b: b.mass_matrix([0.0, 0.0, np.nan, 0.0, 0.0]), "theta"),
        (lambda b: b.mass_matrix([0.0, 0.0, np.inf, 0.0, 0.0]), "theta"),
        (lambda b: b.mass_matrix("abcde"), "theta"),
        (lambda b: b.mass_matrix(["a", 0, 0, 0, 0]), "theta"),
        (lambda b: b.mass_matrix(np.zeros((5, 1))), "theta"),
        (lambda b: b.coriolis_matrix(np.zeros(5), np.zeros(6)), "dtheta"),
        (lambda b: b.inverse_dynamics(np.zeros(5), np.zeros(5), [np.nan] * 5), "ddtheta"),
        (lambda b: b.forward_dynamics(np.zeros(5), np.zeros(5), np.zeros(5)), "torques"),
        (lambda b: b.forward_dynamics(np.zeros(5), np.zeros(5), [None] * 4), "torques"),
        (lambda b: b.mass_matrix(np.zeros(5), stance="middle"), "stance"),
        (lambda b: b.points(np.zeros(5), stance="middle"), "stance"),
        (lambda b: b.reduction("double_support"), "phase"),
    ],
)
def test_invalid_input(biped, call, name):
    with pytest.raises(bipedknee.InvalidInput) as info:
        call(biped)
    assert info.value.name == name
    assert isinstance(info.value, ValueError)


def test_unknown_frame(biped):
    with pytest.raises(bipedknee.FrameNotFound) as info:
        biped.frame_id("left_ankle")
    assert info.value.name == "left_ankle"
    assert "left_foot" in info.value.valid and "trunk_top" in info.value.valid
    with pytest.raises(bipedknee.FrameNotFound):
        biped.state(np.zeros(5)).point("left_ankle")
    with pytest.raises(bipedknee.FrameNotFound):
        biped.joint_index("left_ankle")


# --------------------------------------------------------------------------- solver accuracy
def test_configuration_accuracy_after_tiny_step(biped):
    """A solve warm-started about 1e-6 away is as accurate as a cold one: Newton's method of the
    loop closure does not stop on a residual below 1e-12 after one step (that leaves a ~7e-13 m
    error), so X(Theta) does not depend on the call history and finite differences hold."""
    rng = np.random.default_rng(0)
    theta, direction = random_theta(rng), rng.uniform(-2.0, 2.0, size=5)
    h = 1e-6
    biped.points(theta)  # the previous solve is the warm start of the next one
    near = biped.points(theta + h * direction)
    # the stance foot is pinned at the origin: machine precision is expected
    assert np.max(np.abs(near["left_foot"])) < 1e-14
    # and the swing-foot velocity matches a plain central difference
    _, velocity, _ = biped.swing_foot(theta, direction)
    fd = central_difference(lambda t: biped.swing_foot(t)[0], theta, direction, h)
    np.testing.assert_allclose(velocity, fd, rtol=0, atol=1e-8)


# --------------------------------------------------------------------------- kept robots
def test_a_robot_by_name_is_built_once_per_thread(monkeypatch):
    import threading

    from bipedknee.model import biped as module

    monkeypatch.setattr(module, "_SHARED", threading.local())
    first = module.shared_biped("fourbar")
    assert module.shared_biped("fourbar") is first
    assert module.shared_biped("fourbar", {"l_b": 0.031}) is not first
    other = []
    thread = threading.Thread(target=lambda: other.append(module.shared_biped("fourbar")))
    thread.start()
    thread.join(60)
    assert other and other[0] is not first  # a Biped holds Pinocchio scratch data
    # the same robot as load_biped's
    fresh = bipedknee.load_biped("fourbar")
    assert first.description.urdf == fresh.description.urdf and first.mass == fresh.mass
    # NumPy values are not kept but still work, NaN is refused by load_biped
    assert module.shared_biped("revolute", {"shin_length": np.array(0.52)}).mass > 0
    with pytest.raises(bipedknee.InvalidInput):
        module.shared_biped("revolute", {"shin_length": float("nan")})


def test_a_kept_robot_file_is_read_again_when_it_changes(tmp_path, monkeypatch):
    import os
    import threading

    from bipedknee.model import biped as module

    monkeypatch.setattr(module, "_SHARED", threading.local())
    path = tmp_path / "mine.urdf"
    text = bipedknee.load_biped("revolute").description.urdf
    path.write_text(text)
    first = module.shared_biped(path)
    assert module.shared_biped(str(path)) is first
    heavier = text.replace('<mass value="43.35"/>', '<mass value="44.35"/>', 1)
    assert heavier != text
    path.write_text(heavier)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10**9))
    second = module.shared_biped(path)
    assert second is not first
    np.testing.assert_allclose(second.mass - first.mass, 1.0, atol=1e-12)


def test_kept_robots_are_bounded(monkeypatch):
    import threading

    from bipedknee.model import biped as module

    monkeypatch.setattr(module, "_SHARED", threading.local())
    monkeypatch.setattr(module, "MAX_SHARED_BIPEDS", 2)
    a = module.shared_biped("revolute", {"shin_length": 0.50})
    module.shared_biped("revolute", {"shin_length": 0.51})
    module.shared_biped("revolute", {"shin_length": 0.52})
    assert len(module._SHARED.bipeds) == 2
    assert module.shared_biped("revolute", {"shin_length": 0.50}) is not a
