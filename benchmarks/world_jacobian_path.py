"""The stacked path and kinematics evaluations as they were before the planar placements:
the world Jacobian and the frames' positions from Pinocchio a configuration
(``forwardKinematics``, the stance foot's placement, ``computeJointJacobians``, the frame
placements), the mass matrix a configuration, everything else stacked
(:mod:`bipedknee.model.tree_kinematics`), and the products per state.

Kept verbatim as the ``calls`` route of ``bench_hessian.py`` (the route before the placements
were stacked and the impacts batched, side by side with the library's). Call them as
``path_batch_world(evaluator, theta, dtheta, torques, configuration)`` and
``kinematics_batch_world(evaluator, theta, dtheta)``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bipedknee.exceptions import InvalidInput
from bipedknee.model.derivatives import (
    _XZ,
    BatchKinematics,
    BatchPath,
    ExplicitAngles,
    _states,
)
from bipedknee.model.tree_kinematics import TreeKinematics


def path_batch_world(self, theta, dtheta, torques, configuration=None) -> BatchPath:
    """:meth:`path` at n states at once: the same chain rule, every matrix product and solve
    stacked over the states.

    The tree coordinates come from the knee maps (:class:`ExplicitAngles`) and the pinned
    stance foot, not from Newton's method. Pinocchio is called in a loop over the distinct
    configurations (the world Jacobian, the frame placements, the mass matrix) and over the
    states (the nonlinear effects, the RNEA derivatives); the constraint and foot
    Jacobians, their variations along J's columns and the classical accelerations of the
    constraint points with their derivatives come from the world Jacobian stacked
    (:mod:`~bipedknee.model.tree_kinematics`).

    Args:
        theta: Theta [rad], (n, 5); with ``configuration``, the m distinct configurations
            of the states, (m, 5).
        dtheta: dTheta [rad/s], (n, 5).
        torques: Gamma [N m], (n, 4).
        configuration: For each state, its row of ``theta``, (n,) integers in [0, m)
            (states of one configuration and several rates or torques share its
            configuration work); None: one row of ``theta`` a state.

    Raises:
        InvalidInput: Not finite arrays of matching shapes, or configuration rows outside
            ``theta``.
        AssemblyError: A knee angle outside its knee map's range.
    """
    theta, dtheta = _states(theta, "theta"), _states(dtheta, "dtheta")
    torques = np.asarray(torques, dtype=float)
    P = dtheta.shape[0]
    if configuration is None:
        if theta.shape[0] != P:
            raise InvalidInput("dtheta", dtheta.shape, f"the shape of theta, {theta.shape}")
        index = np.arange(P)
    else:
        index = np.asarray(configuration)
        if (index.shape != (P,) or not np.issubdtype(index.dtype, np.integer)
                or (P and (index.min() < 0 or index.max() >= theta.shape[0]))):  # fmt: skip
            raise InvalidInput("configuration", index.shape,
                               f"({P},) integer rows of theta's {theta.shape[0]}")  # fmt: skip
    if torques.shape != (P, 4):
        raise InvalidInput("dtheta, torques", (dtheta.shape, torques.shape),
                           f"({P}, 5) and ({P}, 4) arrays")  # fmt: skip
    if not np.all(np.isfinite(torques)):
        raise InvalidInput("torques", torques.shape, "finite torques")
    if self._explicit is None:
        self._explicit = ExplicitAngles(self.biped, self.stance)
    if self._tree is None:
        self._tree = TreeKinematics(self.model)
    model, data, red, tree = self.model, self.data, self.support, self._tree
    nv, nc, C = model.nv, red.nc, theta.shape[0]
    Xc = self._explicit.evaluate(theta, np.zeros_like(theta))[0]
    # the constraint frames (a loop's two frames with signs +1 and -1) and their rows, then
    # the swing foot
    frames, frame_rows, signs = [], [], []
    for j, c in enumerate(red.constraints):
        for frame, sign in ((c.frame1, 1.0), (c.frame2, -1.0)):
            if frame is not None:
                frames.append(frame)
                frame_rows.append(j)
                signs.append(sign)
    nf = len(frames)
    frames.append(self.swing_foot)
    carried = np.array([tree.carried_by(f) for f in frames])  # (F, nv)
    # per configuration: tree positions (the stance foot pinned), world Jacobian, points,
    # mass matrix
    S = np.empty((C, 6, nv))
    points = np.empty((C, len(frames), 3))
    Mc = np.empty((C, nv, nv))
    for i in range(C):
        pin.forwardKinematics(model, data, Xc[i])
        Xc[i, :2] = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
        pin.computeJointJacobians(model, data, Xc[i])
        pin.updateFramePlacements(model, data)
        S[i] = data.J
        for f, frame in enumerate(frames):
            points[i, f] = data.oMf[frame].translation
        Mc[i] = pin.crba(model, data, Xc[i])
    # Jacobians of the points, the constraints' K (x, z rows) and J = [K; E]^-1 [0; I]
    points = points[:, :, _XZ]
    Jp = tree.point_jacobian(S[:, None], points, carried)  # (C, F, 2, nv)
    rowsum = np.zeros((nc // 2, nf))
    rowsum[frame_rows, np.arange(nf)] = signs
    augc = np.empty((C, nv, nv))
    augc[:, :nc] = np.einsum("jf,cfrv->cjrv", rowsum, Jp[:, :nf]).reshape(C, nc, nv)
    augc[:, nc:] = red.rows
    # [K; E]^-1 once a configuration: its last 5 columns are J, its first nc columns map
    # the constraint rows (every right-hand side below is zero in the E rows)
    inv = np.linalg.inv(augc)
    Jc, Kc = inv[:, :, nc:].copy(), inv[:, :, :nc].copy()
    # the points' Jacobian variations along J's columns: dK_k, dF_k, (C, 5, ., nv)
    Jcols = np.swapaxes(Jc, 1, 2)  # (C, 5, nv)
    dP = tree.point_variation(S[:, None, None], points[:, None], carried, Jcols[:, :, None],
                              c=Jp[:, None])  # fmt: skip
    dKc = np.einsum("jf,ckfrv->ckjrv", rowsum, dP[:, :, :nf]).reshape(C, 5, nc, nv)
    # dJ_k = -aug^-1 [dK_k J; 0], (C, 5, nv, 5)
    dJc = -Kc[:, None] @ (dKc @ Jc[:, None])
    # to the states
    X, J, dJ, Kinv, M = Xc[index], Jc[index], dJc[index], Kc[index], Mc[index]
    dK, Jf, dF = dKc[index], Jp[index, nf], dP[index, :, nf]
    foot = points[index, nf]
    dx = np.einsum("pvn,pn->pv", J, dtheta)
    # the classical accelerations of the constraint points at ddX = 0 and their derivatives
    # along the rates and along J's columns (dTheta held)
    acc, acc_v, acc_k = tree.acceleration(S[index], points[index, :nf], carried[:nf], dx,
                                          Jcols[index], Jp[index, :nf])  # fmt: skip
    a = np.einsum("jf,pfr->pjr", rowsum, acc).reshape(P, nc)
    da_dv = np.einsum("jf,pfrv->pjrv", rowsum, acc_v).reshape(P, nc, nv)
    da_k = np.einsum("jf,pfrk->pjrk", rowsum, acc_k).reshape(P, nc, 5)
    h = np.empty((P, nv))
    for i in range(P):
        h[i] = pin.nonLinearEffects(model, data, X[i], dx[i])
    # the drift b (ddX = J ddTheta + b) and its derivatives along Theta_k and dTheta
    b = -(Kinv @ a[..., None])[..., 0]
    d_dx = np.einsum("pkvn,pn->pkv", dJ, dtheta)  # d(dX)/dTheta_k
    db_dy = -Kinv @ (da_k + da_dv @ np.swapaxes(d_dx, 1, 2) + (dK @ b[:, None, :, None])[
        ..., 0].transpose(0, 2, 1))  # fmt: skip
    db_ddy = -Kinv @ (da_dv @ J)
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


def kinematics_batch_world(self, theta, dtheta) -> BatchKinematics:
    """:meth:`kinematics` at many states at once, with no Newton iterations.

    The tree angles are explicit functions of Theta (:class:`ExplicitAngles`, the knee maps of
    :mod:`bipedknee.model.knee_maps`); the swing foot relative to the pinned stance foot is
    ``p_swing(X) - p_stance(X)`` with the base at the origin (the base is a pure translation,
    which cancels); each state costs Pinocchio the world Jacobian and the two feet's
    placements, the feet's Jacobians coming from the world Jacobian
    (:mod:`~bipedknee.model.tree_kinematics`).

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
    if self._tree is None:
        self._tree = TreeKinematics(self.model)
    model, data, tree = self.model, self.data, self._tree
    n = theta.shape[0]
    frames = (self.swing_foot, self.stance_foot)
    S = np.empty((n, 6, model.nv))
    points = np.empty((n, 2, 3))
    for i in range(n):
        pin.computeJointJacobians(model, data, X[i])
        S[i] = data.J
        for f, frame in enumerate(frames):
            points[i, f] = pin.updateFramePlacement(model, data, frame).translation
    carried = np.array([tree.carried_by(f) for f in frames])
    points = points[:, :, _XZ]
    jac = tree.point_jacobian(S[:, None], points, carried)  # (n, 2 feet, 2, nv)
    foot = points[:, 0] - points[:, 1]
    d_foot = (jac[:, 0] - jac[:, 1]) @ J
    SJ = self.S @ J  # (n, 4, 5)
    omega = np.einsum("nij,nj->ni", SJ, dtheta)
    d_omega = np.concatenate([self.S @ dJv, SJ], axis=2)
    return BatchKinematics(foot, d_foot, omega, d_omega)
