"""The stacked path and kinematics evaluations as they were before :mod:`bipedknee.model.tree_kinematics`: the
Pinocchio calls of every state in a Python loop (``computeJointJacobiansTimeVariation`` and the
frame queries along each column of J, ``computeForwardKinematicsDerivatives`` and the frame
acceleration derivatives a state), one configuration a state.

Kept verbatim as the peer of ``DerivativeEvaluator.path_batch`` for ``bench_hessian.py`` (old
against new, side by side) and as a second reference in ``tests/model/test_derivatives.py``.
Call them as ``path_batch_calls(evaluator, theta, dtheta, torques, configuration)`` and
``kinematics_batch_calls(evaluator, theta, dtheta)`` (the foot Jacobians from
``getFrameJacobian`` a state); ``impact_batch_calls(evaluator, theta, dtheta_minus)`` is the
impacts before ``DerivativeEvaluator.impact_batch`` (one point-by-point impact a state).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bipedknee.exceptions import InvalidInput
from bipedknee.model.derivatives import (
    _LWA,
    _XZ,
    BatchImpact,
    BatchKinematics,
    BatchPath,
    ExplicitAngles,
    _acceleration_parts,
    _classical_acceleration_stacked,
    _states,
)


def path_batch_calls(self, theta, dtheta, torques, configuration=None) -> BatchPath:
    """:meth:`path` at n states at once: the same chain rule, the Pinocchio calls in a loop
    over the states and every matrix product and solve stacked over them.

    The tree coordinates come from the knee maps (:class:`ExplicitAngles`) and the pinned
    stance foot, not from Newton's method.

    Args:
        theta: Theta [rad], (n, 5).
        dtheta: dTheta [rad/s], (n, 5).
        torques: Gamma [N m], (n, 4).

    Raises:
        InvalidInput: Not finite arrays of matching shapes.
        AssemblyError: A knee angle outside its knee map's range.
    """
    if configuration is not None:  # one configuration a state, as this route always did
        theta = np.asarray(theta, dtype=float)[np.asarray(configuration)]
    theta, dtheta = _states(theta, "theta"), _states(dtheta, "dtheta")
    torques = np.asarray(torques, dtype=float)
    if dtheta.shape != theta.shape or torques.shape != (theta.shape[0], 4):
        raise InvalidInput("dtheta, torques", (dtheta.shape, torques.shape),
                           f"({theta.shape[0]}, 5) and ({theta.shape[0]}, 4) arrays")  # fmt: skip
    if not np.all(np.isfinite(torques)):
        raise InvalidInput("torques", torques.shape, "finite torques")
    if self._explicit is None:
        self._explicit = ExplicitAngles(self.biped, self.stance)
    model, data, red = self.model, self.data, self.support
    nv, nc, P = model.nv, red.nc, theta.shape[0]
    constraints = red.constraints
    X = self._explicit.evaluate(theta, dtheta)[0]
    E = red.rows
    # tree positions, constraint Jacobian K, the swing foot and its Jacobian
    aug = np.empty((P, nv, nv))
    aug[:, nc:] = E
    Jf = np.empty((P, 2, nv))
    foot = np.empty((P, 2))
    for i in range(P):
        pin.forwardKinematics(model, data, X[i])
        X[i, :2] = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
        pin.computeJointJacobians(model, data, X[i])
        pin.updateFramePlacements(model, data)
        for j, c in enumerate(constraints):
            K = pin.getFrameJacobian(model, data, c.frame1, _LWA)[_XZ]
            if c.frame2 is not None:
                K = K - pin.getFrameJacobian(model, data, c.frame2, _LWA)[_XZ]
            aug[i, 2 * j : 2 * j + 2] = K
        Jf[i] = pin.getFrameJacobian(model, data, self.swing_foot, _LWA)[_XZ]
        foot[i] = data.oMf[self.swing_foot].translation[_XZ]
    rhs = np.zeros((nv, 5))
    rhs[nc:] = np.eye(5)
    J = np.linalg.solve(aug, np.broadcast_to(rhs, (P, nv, 5)))
    dx = np.einsum("pvn,pn->pv", J, dtheta)
    # along each column J_k: the time variations dK_k, dF_k; then the drift's partial
    # derivatives, the mass matrix and the nonlinear effects
    dK = np.empty((P, 5, nc, nv))
    dF = np.empty((P, 5, 2, nv))
    a = np.zeros((P, nc))
    da_dx = np.zeros((P, nc, nv))
    da_dv = np.zeros((P, nc, nv))
    M = np.empty((P, nv, nv))
    h = np.empty((P, nv))
    zero = np.zeros(nv)
    # the constraint frames (a loop's two frames with signs +1 and -1) and their rows
    pair_frames, pair_rows, pair_signs = [], [], []
    for j, c in enumerate(constraints):
        for frame, sign in ((c.frame1, 1.0), (c.frame2, -1.0)):
            if frame is not None:
                pair_frames.append(frame)
                pair_rows.append(j)
                pair_signs.append(sign)
    raw = np.empty((P, len(pair_frames), 6, 4 * nv + 5), dtype=float)
    for i in range(P):
        x = X[i]
        for k in range(5):
            pin.computeJointJacobiansTimeVariation(model, data, x, J[i, :, k])
            for j, c in enumerate(constraints):
                d = pin.getFrameJacobianTimeVariation(model, data, c.frame1, _LWA)[_XZ]
                if c.frame2 is not None:
                    d = d - pin.getFrameJacobianTimeVariation(model, data, c.frame2, _LWA)[_XZ]
                dK[i, k, 2 * j : 2 * j + 2] = d
            dF[i, k] = pin.getFrameJacobianTimeVariation(model, data, self.swing_foot, _LWA)[_XZ]
        pin.computeForwardKinematicsDerivatives(model, data, x, dx[i], zero)
        pin.forwardKinematics(model, data, x, dx[i], zero)
        pin.updateFramePlacements(model, data)
        for f, frame in enumerate(pair_frames):
            raw[i, f] = _acceleration_parts(model, data, frame)
        M[i] = pin.crba(model, data, x)
        h[i] = pin.nonLinearEffects(model, data, x, dx[i])
    acc, dq, dv = _classical_acceleration_stacked(raw, nv)  # (P, frames, 2[, nv])
    signs = np.array(pair_signs)
    for f, j in enumerate(pair_rows):
        rows = slice(2 * j, 2 * j + 2)
        a[:, rows] += signs[f] * acc[:, f]
        da_dx[:, rows] += signs[f] * dq[:, f]
        da_dv[:, rows] += signs[f] * dv[:, f]
    # dJ_k = -aug^-1 [dK_k J; 0], (P, 5, nv, 5)
    top = np.zeros((P, 5, nv, 5))
    top[:, :, :nc] = dK @ J[:, None]
    dJ = -np.linalg.solve(aug[:, None], top)
    # the drift b (ddX = J ddTheta + b) and its derivatives along Theta_k and dTheta
    rhs = np.zeros((P, nv, 1))
    rhs[:, :nc, 0] = -a
    b = np.linalg.solve(aug, rhs)[..., 0]
    d_dx = np.einsum("pkvn,pn->pkv", dJ, dtheta)  # d(dX)/dTheta_k
    rhs_k = np.zeros((P, nv, 5))
    rhs_k[:, :nc] = -(
        da_dx @ J + np.einsum("pkv,pcv->pck", d_dx, da_dv) + np.einsum("pkcv,pv->pck", dK, b)
    )
    db_dy = np.linalg.solve(aug, rhs_k)
    rhs_v = np.zeros((P, nv, 5))
    rhs_v[:, :nc] = -da_dv @ J
    db_ddy = np.linalg.solve(aug, rhs_v)
    # the forward dynamics of eq. (1)
    Jt = J.transpose(0, 2, 1)
    A = Jt @ M @ J
    gen = torques @ self.S
    force = gen - h - np.einsum("pvw,pw->pv", M, b)
    ddtheta = np.linalg.solve(A, np.einsum("pnv,pv->pn", Jt, force)[..., None])[..., 0]
    ddx = np.einsum("pvn,pn->pv", J, ddtheta) + b
    tau = np.einsum("pvw,pw->pv", M, ddx) + h
    t_q = np.empty((P, nv, nv))
    t_v = np.empty((P, nv, nv))
    for i in range(P):
        dq_, dv_, _ = pin.computeRNEADerivatives(model, data, X[i], dx[i], ddx[i])
        t_q[i], t_v[i] = dq_, dv_
    # partial derivatives of the residual r = J^T (tau - S^T Gamma) at fixed ddTheta
    d_ddx = np.einsum("pkvn,pn->pkv", dJ, ddtheta) + db_dy.transpose(0, 2, 1)
    dtau_k = t_q @ J + t_v @ d_dx.transpose(0, 2, 1) + M @ d_ddx.transpose(0, 2, 1)
    r_theta = np.einsum("pkvn,pv->pnk", dJ, tau - gen) + Jt @ dtau_k
    r_dtheta = Jt @ (t_v @ J + M @ db_ddy)
    r_torques = -Jt @ self.S.T
    A_inv = np.linalg.inv(A)
    f_theta, f_dtheta, f_torques = -A_inv @ r_theta, -A_inv @ r_dtheta, -A_inv @ r_torques
    # total derivatives of the tree accelerations, then of tau (the base rows: R)
    ddx_z = np.concatenate(
        [d_ddx.transpose(0, 2, 1) + J @ f_theta, db_ddy + J @ f_dtheta, J @ f_torques], axis=2
    )
    dx_z = np.concatenate([d_dx.transpose(0, 2, 1), J, np.zeros((P, nv, 4))], axis=2)
    x_z = np.concatenate([J, np.zeros((P, nv, 9))], axis=2)
    dtau_z = t_q @ x_z + t_v @ dx_z + M @ ddx_z
    d_foot_v = np.concatenate(
        [
            np.einsum("pkcv,pv->pck", dF, dx) + Jf @ d_dx.transpose(0, 2, 1),
            Jf @ J,
            np.zeros((P, 2, 4)),
        ],
        axis=2,
    )
    return BatchPath(
        x=X,
        ddtheta=ddtheta,
        d_theta=f_theta,
        d_dtheta=f_dtheta,
        d_torques=f_torques,
        ground_reaction=tau[:, :2],
        d_ground_reaction=dtau_z[:, :2],
        actuated_velocity=dx @ self.S.T,
        d_actuated_velocity=self.S @ dx_z,
        swing_foot=foot,
        d_swing_foot=Jf @ x_z,
        swing_foot_velocity=np.einsum("pcv,pv->pc", Jf, dx),
        d_swing_foot_velocity=d_foot_v,
    )


def kinematics_batch_calls(self, theta, dtheta) -> BatchKinematics:
    """:meth:`kinematics` at many states at once, with no Newton iterations.

    The tree angles are explicit functions of Theta (:class:`ExplicitAngles`, the knee maps of
    :mod:`bipedknee.model.knee_maps`); the swing foot relative to the pinned stance foot is
    ``p_swing(X) - p_stance(X)`` with the base at the origin (the base is a pure translation,
    which cancels), so each state costs two Pinocchio calls.

    Args:
        theta: Theta [rad], (n, 5).
        dtheta: dTheta [rad/s], (n, 5).

    Raises:
        InvalidInput: Not two finite (n, 5) arrays.
        AssemblyError: A knee angle outside its knee map's range.
    """
    theta, dtheta = _states(theta, "theta"), _states(dtheta, "dtheta")
    if theta.shape != dtheta.shape:
        raise InvalidInput("dtheta", dtheta.shape, f"the shape of theta, {theta.shape}")
    if self._explicit is None:
        self._explicit = ExplicitAngles(self.biped, self.stance)
    X, J, dJv = self._explicit.evaluate(theta, dtheta)
    model, data = self.model, self.data
    n = theta.shape[0]
    foot = np.empty((n, 2))
    d_foot = np.empty((n, 2, 5))
    for i in range(n):
        pin.computeJointJacobians(model, data, X[i])
        pin.updateFramePlacements(model, data)
        foot[i] = (data.oMf[self.swing_foot].translation - data.oMf[self.stance_foot].translation)[
            _XZ
        ]
        relative = (pin.getFrameJacobian(model, data, self.swing_foot, _LWA)
                    - pin.getFrameJacobian(model, data, self.stance_foot, _LWA))[_XZ]  # fmt: skip
        d_foot[i] = relative @ J[i]
    SJ = self.S @ J  # (n, 4, 5)
    omega = np.einsum("nij,nj->ni", SJ, dtheta)
    d_omega = np.concatenate([self.S @ dJv, SJ], axis=2)
    return BatchKinematics(foot, d_foot, omega, d_omega)


def impact_batch_calls(self, theta, dtheta_minus) -> BatchImpact:
    """``DerivativeEvaluator.impact_batch`` as it was before the batched impacts: one
    point-by-point ``impact`` a state (Newton's position, Pinocchio's frame queries), stacked."""
    states = [self.impact(t, d) for t, d in zip(theta, dtheta_minus)]
    return BatchImpact(*(np.array([getattr(s, f) for s in states])
                         for f in BatchImpact.__dataclass_fields__))  # fmt: skip
