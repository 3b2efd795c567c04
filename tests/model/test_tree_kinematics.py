"""The stacked tree kinematics against Pinocchio's own frame queries and against differences.

The references are Pinocchio's ``getFrameJacobian`` and ``getFrameJacobianTimeVariation`` in
LOCAL_WORLD_ALIGNED, its LOCAL frame acceleration derivatives (through
:func:`~bipedknee.model.derivatives._classical_acceleration_derivatives`, itself held to central
differences in :mod:`test_derivatives`), and Richardson differences of the module's own
acceleration along the rates and a configuration direction. Random tree configurations (the
kinematics needs no closed loop), every frame that a joint moves, both robots; the (x, z) rows.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import richardson_difference

from bipedknee.exceptions import InvalidInput
from bipedknee.model.derivatives import _classical_acceleration_derivatives
from bipedknee.model.tree_kinematics import TreeKinematics

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = [0, 2]

#: Agreement with Pinocchio [m, m/s, m/s^2 for unit rates]: the same quantities by other
#: products, so round-off (entries of order one; measured worst 7e-15).
ATOL = 1e-12


def _states(biped, seed: int, count: int = 3):
    """Random tree configurations and rates, the world Jacobians and every moved frame."""
    model = biped.model
    data = model.createData()
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (count, model.nq))
    U = rng.standard_normal((count, model.nv))
    frames = [f for f in range(len(model.frames)) if model.frames[f].parentJoint > 0]
    S = np.empty((count, 6, model.nv))
    points = np.empty((count, len(frames), 2))
    for i in range(count):
        pin.computeJointJacobians(model, data, X[i])
        pin.updateFramePlacements(model, data)
        S[i] = data.J
        points[i] = [data.oMf[f].translation[[0, 2]] for f in frames]
    return model, data, X, U, S, points, frames, rng


@pytest.mark.parametrize("seed", [0, 1])
def test_point_jacobians_and_their_variations_are_pinocchios(biped, seed):
    model, data, X, U, S, points, frames, _ = _states(biped, seed)
    tree = TreeKinematics(model)
    carried = np.array([tree.carried_by(f) for f in frames])
    jac = tree.point_jacobian(S[:, None], points, carried)
    var = tree.point_variation(S[:, None], points, carried, U[:, None])
    for i in range(len(X)):
        pin.computeJointJacobiansTimeVariation(model, data, X[i], U[i])
        pin.updateFramePlacements(model, data)
        for f, frame in enumerate(frames):
            np.testing.assert_allclose(
                jac[i, f], pin.getFrameJacobian(model, data, frame, _LWA)[_XZ], rtol=0, atol=ATOL
            )
            np.testing.assert_allclose(
                var[i, f],
                pin.getFrameJacobianTimeVariation(model, data, frame, _LWA)[_XZ],
                rtol=0,
                atol=ATOL,
            )


@pytest.mark.parametrize("seed", [2, 3])
def test_classical_accelerations_and_their_derivatives_are_pinocchios(biped, seed):
    model, data, X, U, S, points, frames, rng = _states(biped, seed)
    tree = TreeKinematics(model)
    carried = np.array([tree.carried_by(f) for f in frames])
    directions = rng.standard_normal((len(X), 4, model.nv))
    a, da_du, da_ds = tree.acceleration(S, points, carried, U, directions)
    zero = np.zeros(model.nv)
    for i in range(len(X)):
        pin.computeForwardKinematicsDerivatives(model, data, X[i], U[i], zero)
        pin.forwardKinematics(model, data, X[i], U[i], zero)
        pin.updateFramePlacements(model, data)
        for f, frame in enumerate(frames):
            acc, dq, dv = _classical_acceleration_derivatives(model, data, frame)
            np.testing.assert_allclose(a[i, f], acc, rtol=0, atol=ATOL)
            np.testing.assert_allclose(da_du[i, f], dv, rtol=0, atol=ATOL)
            np.testing.assert_allclose(da_ds[i, f], dq @ directions[i].T, rtol=0, atol=ATOL)


def test_acceleration_derivatives_match_differences_of_the_acceleration(biped):
    """The derivatives against Richardson differences of the module's own ``a``: along the
    rates directly, along a configuration direction through Pinocchio's world Jacobian at the
    moved configurations."""
    model, data, X, U, S, points, frames, rng = _states(biped, 4, count=1)
    tree = TreeKinematics(model)
    carried = np.array([tree.carried_by(f) for f in frames])
    s = rng.standard_normal(model.nv)
    _, da_du, da_ds = tree.acceleration(S, points, carried, U, s[None, None])

    def at(x, u):
        pin.computeJointJacobians(model, data, x)
        pin.updateFramePlacements(model, data)
        p = np.array([[data.oMf[f].translation[[0, 2]] for f in frames]])
        return tree.acceleration(data.J[None].copy(), p, carried, u[None], s[None, None])[0][0]

    along_s = richardson_difference(lambda x: at(x, U[0]), X[0], s, 1e-3)
    scale = max(np.abs(along_s).max(), 1.0)
    np.testing.assert_allclose(da_ds[0, :, :, 0], along_s, rtol=0, atol=1e-9 * scale)
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = 1.0
        along_u = richardson_difference(lambda u: at(X[0], u), U[0], e, 1e-3)
        np.testing.assert_allclose(da_du[0, :, :, k], along_u, rtol=0, atol=1e-9 * scale)


def test_carried_by_names_the_joints_that_move_a_frame(revolute):
    model = revolute.model
    tree = TreeKinematics(model)
    for f, frame in enumerate(model.frames):
        joint = frame.parentJoint
        expected = np.zeros(model.nv)
        for j in model.supports[joint]:
            if j > 0:
                expected[model.joints[j].idx_v] = 1.0
        np.testing.assert_array_equal(tree.carried_by(f), expected)
    assert tree.carried_by(0).sum() == 0  # the universe's frame


def test_joints_of_several_coordinates_and_models_out_of_the_plane_are_refused():
    with pytest.raises(InvalidInput, match="one velocity coordinate"):
        TreeKinematics(pin.buildSampleModelHumanoid())  # a free-flyer root
    model = pin.Model()
    hip = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hip")
    model.addJoint(hip, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0, 0, -0.5])), "ab")
    with pytest.raises(InvalidInput, match="plane"):
        TreeKinematics(model)
    planar = pin.Model()
    hip = planar.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hip")
    planar.addJoint(hip, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0.1, -0.5])), "knee")
    assert TreeKinematics(planar).support.tolist() == [[1.0, 0.0], [1.0, 1.0]]


@pytest.mark.parametrize("seed", [2, 3])
def test_planar_placements_are_pinocchios(biped, seed):
    """The stacked planar forward kinematics: the world Jacobian and every frame's position
    against Pinocchio's ``computeJointJacobians`` and frame placements at random
    configurations (measured worst 7e-16)."""
    model, data, X, _, S, points, frames, _ = _states(biped, seed, count=4)
    tree = TreeKinematics(model)
    assert tree.planar_placements
    S_new, points_new = tree.placements(X, frames)
    np.testing.assert_allclose(S_new, S, rtol=0, atol=ATOL)
    np.testing.assert_allclose(points_new, points, rtol=0, atol=ATOL)


def test_planar_placements_follow_rotated_placements_and_unaligned_axes():
    """A tree with a placement rotated about y, a revolute joint about -y and a prismatic joint
    along an axis in the plane: the placements are Pinocchio's; a placement rotated out of the
    plane leaves the stacked placements refused (Pinocchio's route is then taken)."""
    model = pin.Model()
    rot = pin.utils.rotate("y", 0.4)
    base = model.addJoint(0, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
                          pin.SE3.Identity(), "slide")  # fmt: skip
    hip = model.addJoint(base, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])),
                         pin.SE3(rot, np.array([0.1, 0.0, 0.2])), "hip")  # fmt: skip
    knee = model.addJoint(hip, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, -0.5])),
                          "knee")  # fmt: skip
    foot = model.addFrame(pin.Frame("foot", knee, pin.SE3(rot.T, np.array([0.05, 0.0, -0.4])),
                                    pin.FrameType.OP_FRAME))  # fmt: skip
    data = model.createData()
    tree = TreeKinematics(model)
    X = np.random.default_rng(4).uniform(-1.0, 1.0, (3, model.nq))
    S, points = tree.placements(X, [foot])
    for i in range(3):
        pin.computeJointJacobians(model, data, X[i])
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(S[i], data.J, rtol=0, atol=ATOL)
        np.testing.assert_allclose(points[i, 0], data.oMf[foot].translation[_XZ], rtol=0,
                                   atol=ATOL)  # fmt: skip
    # a placement turned upside down about x: the motion stays in the plane (the knee turns
    # about -y), but the placement is no rotation about y, so the stacked route is refused
    odd = pin.Model()
    hip = odd.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hip")
    odd.addJoint(hip, pin.JointModelRY(), pin.SE3(pin.utils.rotate("x", np.pi), np.zeros(3)),
                 "knee")  # fmt: skip
    assert not TreeKinematics(odd).planar_placements
    with pytest.raises(InvalidInput, match="revolute"):
        TreeKinematics(odd).placements(np.zeros((1, 2)), [])
