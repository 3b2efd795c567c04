"""Analytical derivatives of the single-support dynamics and of the impact, in the seed's Theta.

The reduced dynamics of :mod:`bipedknee.model.reduction` live on the tree: ``X(Theta)`` solves the
constraints ``c(X) = 0`` (stance foot pinned, four-bar loops closed) with ``E X = Theta``, and

    dX = J dTheta,   ddX = J ddTheta + b,   r = J^T (tau(X, dX, ddX) - S^T Gamma) = 0

is eq. (1) (``tau`` is Pinocchio's RNEA; ``J^T`` removes the constraint forces since ``K J = 0``).
Every derivative below is the chain rule through that construction, from Pinocchio's analytical
derivatives (``computeRNEADerivatives``, ``computeForwardKinematicsDerivatives``,
``computeJointJacobiansTimeVariation``, ``computeGeneralizedGravityDerivatives``) on the tree of
separate base joints (a composite root joint would give wrong RNEA derivatives in Pinocchio 4.1):

* ``dJ/dTheta_k = -[K; E]^-1 [dK_k; 0] J`` with ``dK_k = dK/dX . J_k``, the time variation of the
  constraint Jacobians at the velocity ``J_k`` (the k-th column of J);
* ``[K; E] b = [-a(X, dX); 0]`` with ``a`` the classical acceleration of the constraint points at
  ``ddX = 0``, differentiated through ``a``'s partial derivatives and ``dK_k``;
* ``ddTheta = f(Theta, dTheta, Gamma)`` solves ``r = 0``, so ``df = -A^-1 dr`` (``A = J^T M J``).

The ground reaction on the stance foot is ``tau[0:2]`` (the prismatic base rows: ``m (a_G + g)``
of eq. 2), the actuated velocity ``S J dTheta``; the impact (eqs. 3-5) is differentiated through
its linear system ``[A_e, -J_R2^T; J_R2, 0] [dX_e+; I] = [A_e dX_e-; 0]``.

The module is longer than the package's other modules because it is one chain rule: the
point-by-point derivatives and their batched forms over a collocation mesh share every
intermediate (J, its variations, the frame accelerations) and are checked against each other.
The batched forms (``path_batch``, ``kinematics_batch``, ``impact_batch``) take the kinematic
intermediates (the point Jacobians, their variations along J's columns, the constraint points'
accelerations and their derivatives) from the world Jacobian stacked (:mod:`.tree_kinematics`),
the world Jacobian itself and the frames' positions from the planar forward kinematics stacked
(:data:`PLACEMENTS`); the point-by-point ones from Pinocchio's frame queries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..exceptions import InvalidInput
from .tree_kinematics import TreeKinematics

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = [0, 2]


@dataclass(frozen=True)
class DynamicsDerivatives:
    """Forward dynamics ``ddTheta = f(Theta, dTheta, Gamma)`` in single support and its derivatives.

    Attributes:
        ddtheta: ddTheta [rad/s^2], (5,).
        d_theta: d ddTheta / d Theta [1/s^2], (5, 5).
        d_dtheta: d ddTheta / d dTheta [1/s], (5, 5).
        d_torques: d ddTheta / d Gamma [rad/(s^2 N m)], (5, 4).
    """

    ddtheta: np.ndarray
    d_theta: np.ndarray
    d_dtheta: np.ndarray
    d_torques: np.ndarray


@dataclass(frozen=True)
class PathDerivatives:
    """Every single-support quantity a collocation point reads, with its derivatives.

    Derivatives are with respect to the point's ``z = (Theta, dTheta, Gamma)`` (14 columns).

    Attributes:
        x: Tree coordinates [m, rad].
        dynamics: The forward dynamics and its derivatives.
        ground_reaction: Stance-foot reaction (Rx, Rz) of eq. (2) [N], (2,).
        d_ground_reaction: Its derivative, (2, 14).
        actuated_velocity: Rates of the actuated angles [rad/s], (4,).
        d_actuated_velocity: Its derivative, (4, 14).
        swing_foot: Swing-foot position (x, z) [m], (2,).
        d_swing_foot: Its derivative, (2, 14).
        swing_foot_velocity: Swing-foot velocity (x, z) [m/s], (2,).
        d_swing_foot_velocity: Its derivative, (2, 14).
    """

    x: np.ndarray
    dynamics: DynamicsDerivatives
    ground_reaction: np.ndarray
    d_ground_reaction: np.ndarray
    actuated_velocity: np.ndarray
    d_actuated_velocity: np.ndarray
    swing_foot: np.ndarray
    d_swing_foot: np.ndarray
    swing_foot_velocity: np.ndarray
    d_swing_foot_velocity: np.ndarray


@dataclass(frozen=True)
class ImpactDerivatives:
    """The impact of eqs. (3)-(5) from ``(Theta, dTheta-)`` and its derivatives (10 columns).

    Attributes:
        dtheta_plus: Theta rate just after the impact, pre-impact labels [rad/s], (5,).
        d_dtheta_plus: Its derivative with respect to ``(Theta, dTheta-)``, (5, 10).
        impulse: Impulse (Ix, Iz) on the landing foot [N s], (2,).
        d_impulse: Its derivative, (2, 10).
        rear_foot_velocity: Velocity of the old stance foot after the impact [m/s], (2,).
        d_rear_foot_velocity: Its derivative, (2, 10).
    """

    dtheta_plus: np.ndarray
    d_dtheta_plus: np.ndarray
    impulse: np.ndarray
    d_impulse: np.ndarray
    rear_foot_velocity: np.ndarray
    d_rear_foot_velocity: np.ndarray


@dataclass(frozen=True)
class BatchPath:
    """:class:`PathDerivatives` at n states, stacked (derivatives with respect to each state's
    ``(Theta, dTheta, Gamma)``, 14 columns).

    Attributes:
        x: Tree coordinates [m, rad], (n, nx).
        ddtheta: ddTheta [rad/s^2], (n, 5).
        d_theta: d ddTheta / d Theta [1/s^2], (n, 5, 5).
        d_dtheta: d ddTheta / d dTheta [1/s], (n, 5, 5).
        d_torques: d ddTheta / d Gamma [rad/(s^2 N m)], (n, 5, 4).
        ground_reaction: Stance-foot reaction (Rx, Rz) of eq. (2) [N], (n, 2).
        d_ground_reaction: Its derivative, (n, 2, 14).
        actuated_velocity: Rates of the actuated angles [rad/s], (n, 4).
        d_actuated_velocity: Its derivative, (n, 4, 14).
        swing_foot: Swing-foot position (x, z) [m], (n, 2).
        d_swing_foot: Its derivative, (n, 2, 14).
        swing_foot_velocity: Swing-foot velocity (x, z) [m/s], (n, 2).
        d_swing_foot_velocity: Its derivative, (n, 2, 14).
    """

    x: np.ndarray
    ddtheta: np.ndarray
    d_theta: np.ndarray
    d_dtheta: np.ndarray
    d_torques: np.ndarray
    ground_reaction: np.ndarray
    d_ground_reaction: np.ndarray
    actuated_velocity: np.ndarray
    d_actuated_velocity: np.ndarray
    swing_foot: np.ndarray
    d_swing_foot: np.ndarray
    swing_foot_velocity: np.ndarray
    d_swing_foot_velocity: np.ndarray


@dataclass(frozen=True)
class BatchKinematics:
    """Swing foot and actuated rates at n states with their derivatives (for the collocation's
    points between its nodes).

    Attributes:
        foot: Swing-foot position (x, z) relative to the stance foot [m], (n, 2).
        d_foot: Its derivative with respect to Theta [m/rad], (n, 2, 5).
        omega: Rates of the actuated angles [rad/s], (n, 4).
        d_omega: Their derivative with respect to ``(Theta, dTheta)``, (n, 4, 10).
    """

    foot: np.ndarray
    d_foot: np.ndarray
    omega: np.ndarray
    d_omega: np.ndarray


@dataclass(frozen=True)
class BatchImpact:
    """:class:`ImpactDerivatives` at n states, stacked (derivatives with respect to each state's
    ``(Theta, dTheta-)``, 10 columns).

    Attributes:
        dtheta_plus: Theta rates just after the impacts [rad/s], (n, 5).
        d_dtheta_plus: Their derivatives, (n, 5, 10).
        impulse: Impulses (Ix, Iz) on the landing foot [N s], (n, 2).
        d_impulse: Their derivatives, (n, 2, 10).
        rear_foot_velocity: Velocities of the old stance foot after the impacts [m/s], (n, 2).
        d_rear_foot_velocity: Their derivatives, (n, 2, 10).
    """

    dtheta_plus: np.ndarray
    d_dtheta_plus: np.ndarray
    impulse: np.ndarray
    d_impulse: np.ndarray
    rear_foot_velocity: np.ndarray
    d_rear_foot_velocity: np.ndarray

    def state(self, i: int) -> ImpactDerivatives:
        """The impact of state i."""
        return ImpactDerivatives(
            self.dtheta_plus[i], self.d_dtheta_plus[i], self.impulse[i], self.d_impulse[i],
            self.rear_foot_velocity[i], self.d_rear_foot_velocity[i],
        )  # fmt: skip


def _stacked_directions(tree, red, S, points, carried, frames, extra):
    """A reduction's J = [K; E]^-1 [0; I] and its variations along J's columns, stacked over
    C configurations from their world Jacobians (:mod:`.tree_kinematics`).

    Args:
        tree: The model's :class:`~bipedknee.model.tree_kinematics.TreeKinematics`.
        red: The reduction (its constraints' frames, signs +1 and -1, and its rows E).
        S: World Jacobians, (C, 6, nv).
        points: (x, z) of every frame asked [m], (C, F, 2).
        carried: :meth:`~bipedknee.model.tree_kinematics.TreeKinematics.carried_by` of each, (F, nv).
        frames: Column of ``points`` of each frame id.
        extra: Frame ids whose Jacobians and variations are returned besides the constraints'.

    Returns:
        ``(J, dJ, Jx, dx)``: J (C, nv, n), ``dJ[:, k] = dJ/dy_k`` (C, n, nv, n), the extra
        frames' Jacobians (C, E, 2, nv) and their variations along J's columns (C, n, E, 2, nv).
    """
    C, nv, nc, n = S.shape[0], S.shape[2], red.nc, red.n
    ids, rows, signs = _constraint_frames(red)
    nf = len(ids)
    cols = [frames[f] for f in ids + list(extra)]
    p, car = points[:, cols], carried[cols]
    Jp = tree.point_jacobian(S[:, None], p, car)  # (C, nf + E, 2, nv)
    rowsum = np.zeros((nc // 2, nf))
    rowsum[rows, np.arange(nf)] = signs
    aug = np.empty((C, nv, nv))
    aug[:, :nc] = np.einsum("jf,cfrv->cjrv", rowsum, Jp[:, :nf]).reshape(C, nc, nv)
    aug[:, nc:] = red.rows
    inv = np.linalg.inv(aug)
    J, K = inv[:, :, nc:].copy(), inv[:, :, :nc].copy()
    Jcols = np.swapaxes(J, 1, 2)  # (C, n, nv)
    dP = tree.point_variation(S[:, None, None], p[:, None], car, Jcols[:, :, None],
                              c=Jp[:, None])  # fmt: skip
    if nc:
        dK = np.einsum("jf,ckfrv->ckjrv", rowsum, dP[:, :, :nf]).reshape(C, n, nc, nv)
        dJ = -K[:, None] @ (dK @ J[:, None])
    else:
        dJ = np.zeros((C, n, nv, n))
    return J, dJ, Jp[:, nf:], dP[:, :, nf:]


class ExplicitAngles:
    """The tree angles ``X[2:]`` as explicit functions of Theta, with no Newton iterations.

    A knee is a one-degree-of-freedom mechanism, so the tree joints inside it are functions of its
    knee angle alone (:class:`~bipedknee.model.knee_maps.KneeMap`, Chebyshev series with their
    first two derivatives); every other tree angle is linear in Theta and the knee joints (the
    pseudo-inverse of the Theta rows ``E`` on them). The base translation ``X[:2]`` is left at 0.

    Args:
        biped: The biped.
        stance: Stance leg.
    """

    def __init__(self, biped, stance: str = "left"):
        from .knee_maps import KneeMap

        nx = biped.model.nq
        s, o = biped.stance_legs(stance)
        maps = [KneeMap(biped, s), KneeMap(biped, o)]
        E = biped.theta_rows(stance)
        knee_cols = list(maps[0].joints) + list(maps[1].joints)
        others = [i for i in range(2, nx) if i not in knee_cols]
        P = np.linalg.pinv(E[:, others])
        A_y = np.zeros((5, nx))
        A_y[:, others] = P.T
        A_k = np.zeros((len(knee_cols), nx))
        A_k[np.arange(len(knee_cols)), knee_cols] = 1.0
        A_k[:, others] = -(P @ E[:, knee_cols]).T
        self.knees = []  # (map, Theta column, rows of X moved by the knee's joints)
        start = 0
        for knee_map, col in zip(maps, (0, 3)):
            rows = A_k[start : start + len(knee_map.joints)]
            start += len(knee_map.joints)
            if knee_map.linear:  # a revolute knee: its joint is sign * theta
                A_y[col] += knee_map.sign * rows[0]
            else:
                self.knees.append((knee_map, col, rows))
        self.A_y = A_y

    def evaluate(self, theta: np.ndarray, dtheta: np.ndarray):
        """X (base at 0), ``J = dX/dTheta`` and ``d(J dTheta)/dTheta`` at n states.

        Args:
            theta: Theta [rad], (n, 5).
            dtheta: dTheta [rad/s], (n, 5).

        Returns:
            ``(X, J, dJv)``: (n, nx), (n, nx, 5), (n, nx, 5).
        """
        n = theta.shape[0]
        X = theta @ self.A_y
        J = np.broadcast_to(self.A_y.T, (n, *self.A_y.T.shape)).copy()
        dJv = np.zeros_like(J)
        for knee_map, col, rows in self.knees:
            k, dk, ddk = knee_map.evaluate(theta[:, col])
            X += k @ rows
            J[:, :, col] += dk @ rows
            dJv[:, :, col] = (ddk * dtheta[:, col : col + 1]) @ rows
        return X, J, dJv


def _states(value, name: str) -> np.ndarray:
    """A finite (n, 5) array of states."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 2 or a.shape[1] != 5 or not np.all(np.isfinite(a)):
        raise InvalidInput(name, getattr(a, "shape", value), "a finite (n, 5) array")
    return a


def _constraint_frames(red) -> tuple[list[int], list[int], list[float]]:
    """The frames of a reduction's constraints (a loop's two frames with signs +1 and -1, a
    pinned foot's one with +1), each with its constraint's row and its sign."""
    ids, rows, signs = [], [], []
    for j, c in enumerate(red.constraints):
        for frame, sign in ((c.frame1, 1.0), (c.frame2, -1.0)):
            if frame is not None:
                ids.append(frame)
                rows.append(j)
                signs.append(sign)
    return ids, rows, signs


def _paired_states(theta, rates, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Theta and rates ``name`` as two finite (n, 5) arrays of the same shape."""
    theta, rates = _states(theta, "theta"), _states(rates, name)
    if theta.shape != rates.shape:
        raise InvalidInput(name, rates.shape, f"the shape of theta, {theta.shape}")
    return theta, rates


class _Directions:
    """A reduction's Jacobian J at X and its derivatives along its own columns."""

    def __init__(self, reduction, x: np.ndarray, data, frames: tuple[int, ...]):
        model = reduction.model
        self.reduction = reduction
        n, nc = reduction.n, reduction.nc
        reduction._kinematics(x)
        K = reduction.constraint_jacobian()
        self.aug = np.vstack([K, reduction.rows])
        rhs = np.zeros((model.nv, n))
        rhs[nc:] = np.eye(n)
        self.J = np.linalg.solve(self.aug, rhs)
        self.frame_jacobians = {}
        pin.computeJointJacobians(model, data, x)
        pin.updateFramePlacements(model, data)
        for f in frames:
            self.frame_jacobians[f] = pin.getFrameJacobian(model, data, f, _LWA)[_XZ].copy()
        self.positions = {f: data.oMf[f].translation[_XZ].copy() for f in frames}
        # dK_k and the frames' dJf_k: time variations at the velocity J_k
        self.dK = np.empty((n, nc, model.nv))
        self.dF = {f: np.empty((n, 2, model.nv)) for f in frames}
        for k in range(n):
            pin.computeJointJacobiansTimeVariation(model, data, x, self.J[:, k])
            pin.updateFramePlacements(model, data)
            for i, c in enumerate(reduction.constraints):
                d = pin.getFrameJacobianTimeVariation(model, data, c.frame1, _LWA)[_XZ]
                if c.frame2 is not None:
                    d = d - pin.getFrameJacobianTimeVariation(model, data, c.frame2, _LWA)[_XZ]
                self.dK[k, 2 * i : 2 * i + 2] = d
            for f in frames:
                self.dF[f][k] = pin.getFrameJacobianTimeVariation(model, data, f, _LWA)[_XZ]
        # dJ_k = -aug^-1 [dK_k J; 0], stacked (n, nv, n)
        top = np.zeros((n, model.nv, n))
        top[:, :nc] = self.dK @ self.J
        self.dJ = -np.linalg.solve(self.aug[None], top)


def _drift_derivatives(reduction, x, dx, dirs: _Directions, data):
    """Drift b (ddX = J ddy + b) and its derivatives along y_k (holding dy) and dy.

    Returns:
        ``(b, db_dy, db_ddy)``: (nv,), (nv, n), (nv, n).
    """
    model = reduction.model
    nv, nc, n = model.nv, reduction.nc, reduction.n
    zero = np.zeros(nv)
    pin.computeForwardKinematicsDerivatives(model, data, x, dx, zero)
    pin.forwardKinematics(model, data, x, dx, zero)
    pin.updateFramePlacements(model, data)
    a = np.empty(nc)
    da_dx = np.empty((nc, nv))
    da_dv = np.empty((nc, nv))
    for i, c in enumerate(reduction.constraints):
        pairs = [(c.frame1, 1.0)] + ([(c.frame2, -1.0)] if c.frame2 is not None else [])
        rows = slice(2 * i, 2 * i + 2)
        a[rows] = 0.0
        da_dx[rows] = 0.0
        da_dv[rows] = 0.0
        for frame, sign in pairs:
            acc, dq, dv = _classical_acceleration_derivatives(model, data, frame)
            a[rows] += sign * acc
            da_dx[rows] += sign * dq
            da_dv[rows] += sign * dv
    rhs = np.zeros(nv)
    rhs[:nc] = -a
    b = np.linalg.solve(dirs.aug, rhs)
    # along y_k (dy held): dX moves by dJ_k dy
    dy = reduction.rows @ dx  # E J = I
    ddx_k = dirs.dJ @ dy  # (n, nv): d(dX)/dy_k
    rhs_k = np.zeros((n, nv))
    rhs_k[:, :nc] = -(da_dx @ dirs.J).T - ddx_k @ da_dv.T - dirs.dK @ b
    db_dy = np.linalg.solve(dirs.aug, rhs_k.T)
    rhs_v = np.zeros((nv, n))
    rhs_v[:nc] = -da_dv @ dirs.J
    db_ddy = np.linalg.solve(dirs.aug, rhs_v)
    return b, db_dy, db_ddy


def _classical_acceleration_derivatives(model, data, frame: int):
    """Classical acceleration (x, z) of a frame origin at ddX = 0 and its partial derivatives
    with respect to X and dX, after ``computeForwardKinematicsDerivatives``,
    ``forwardKinematics`` and ``updateFramePlacements``.

    Computed in the LOCAL frame, ``c = a_lin + omega x v_lin``, then rotated to the world:
    ``d(R c)/dq_j = R (dc/dq_j + omega_j x c)`` with ``omega_j`` the local angular Jacobian
    column. Pinocchio 4.1's LOCAL_WORLD_ALIGNED acceleration derivatives with respect to q were
    measured wrong here (errors of order 1 against central differences); the LOCAL ones are
    right to 1e-10.
    """
    local = pin.ReferenceFrame.LOCAL
    v_dq, a_dq, a_dv, _ = pin.getFrameAccelerationDerivatives(model, data, frame, local)
    vel = pin.getFrameVelocity(model, data, frame, local)
    acc = pin.getFrameAcceleration(model, data, frame, local)
    J = pin.getFrameJacobian(model, data, frame, local)
    R = data.oMf[frame].rotation
    v, w = vel.linear, vel.angular
    c = acc.linear + _cross(w, v)
    dq = a_dq[:3] + _cross(v_dq[3:], v) + _cross(w, v_dq[:3]) + _cross(J[3:], c)
    dv = a_dv[:3] + _cross(J[3:], v) + _cross(w, J[:3])
    return (R @ c)[_XZ], (R @ dq)[_XZ], (R @ dv)[_XZ]


def _acceleration_parts(model, data, frame: int) -> np.ndarray:
    """What :func:`_classical_acceleration_derivatives` reads of a frame, packed in one (6, 4 nv + 5)
    array: the LOCAL velocity derivative with respect to q, the acceleration derivatives with
    respect to q and v, the LOCAL Jacobian, then the velocity, the acceleration and the rotation
    (columns 4 nv .. 4 nv + 4)."""
    local = pin.ReferenceFrame.LOCAL
    nv = model.nv
    v_dq, a_dq, a_dv, _ = pin.getFrameAccelerationDerivatives(model, data, frame, local)
    out = np.empty((6, 4 * nv + 5))
    out[:, :nv], out[:, nv : 2 * nv], out[:, 2 * nv : 3 * nv] = v_dq, a_dq, a_dv
    out[:, 3 * nv : 4 * nv] = pin.getFrameJacobian(model, data, frame, local)
    out[:, 4 * nv] = pin.getFrameVelocity(model, data, frame, local).vector
    out[:, 4 * nv + 1] = pin.getFrameAcceleration(model, data, frame, local).vector
    out[:3, 4 * nv + 2 :] = data.oMf[frame].rotation
    out[3:, 4 * nv + 2 :] = 0.0
    return out


def _classical_acceleration_stacked(raw: np.ndarray, nv: int):
    """:func:`_classical_acceleration_derivatives` on stacked :func:`_acceleration_parts`
    (..., 6, 4 nv + 5): the classical accelerations (..., 2) and their derivatives with respect
    to X and dX (..., 2, nv), in the world's (x, z)."""
    v_dq, a_dq, a_dv = raw[..., :nv], raw[..., nv : 2 * nv], raw[..., 2 * nv : 3 * nv]
    J = raw[..., 3 * nv : 4 * nv]
    v, w = raw[..., :3, 4 * nv], raw[..., 3:, 4 * nv]
    acc = raw[..., :3, 4 * nv + 1]
    R = raw[..., :3, 4 * nv + 2 :]
    c = acc + _cross_stacked(w, v, axis=-1)
    vc, wc, cc = v[..., None], w[..., None], c[..., None]
    dq = (a_dq[..., :3, :] + _cross_stacked(v_dq[..., 3:, :], vc)
          + _cross_stacked(wc, v_dq[..., :3, :]) + _cross_stacked(J[..., 3:, :], cc))  # fmt: skip
    dv = a_dv[..., :3, :] + _cross_stacked(J[..., 3:, :], vc) + _cross_stacked(wc, J[..., :3, :])
    Rxz = R[..., _XZ, :]
    return (Rxz @ cc)[..., 0], Rxz @ dq, Rxz @ dv


def _cross_stacked(a: np.ndarray, b: np.ndarray, axis: int = -2) -> np.ndarray:
    """Cross products along ``axis`` of stacked 3-vectors: -1 for (..., 3) vectors, -2 for the
    columns of (..., 3, k) arrays (broadcast between a and b)."""
    a0, a1, a2 = (np.take(a, i, axis=axis) for i in range(3))
    b0, b1, b2 = (np.take(b, i, axis=axis) for i in range(3))
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=axis)


def _position(reduction, theta: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
    """X(Theta): Newton's method from ``guess`` when it converges on the reference's assembly
    branch (a collocation point moves little between evaluations), else the reduction's full
    solve (:meth:`~bipedknee.model.reduction.Reduction.solve`, with its continuation)."""
    if guess is not None and reduction._branch_reference is not None:
        x, ok = reduction._newton(np.asarray(guess, dtype=float), theta)
        if ok and reduction.branch_signs() == reduction._branch_reference:
            return x
    return reduction.solve(theta, guess)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors or of the columns of (3, k) arrays (``np.cross`` costs ten
    times more on these small arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


#: The routes of the batched forms' placements (``DerivativeEvaluator.placements``): the
#: planar forward kinematics stacked with NumPy (with :meth:`DerivativeEvaluator.impact_batch`,
#: one free-problem Hessian of 20 intervals 1.30-1.34x less CPU, ``benchmarks/bench_hessian.py``,
#: ``docs/performance.md``) or Pinocchio's ``computeJointJacobians`` and frame placements a
#: configuration (the same figures to 1e-13, ``tests/model/test_derivatives.py``).
PLACEMENTS = ("stacked", "pinocchio")


class DerivativeEvaluator:
    """Derivatives of the single-support dynamics and of the impact of one biped and stance leg.

    Holds its own Pinocchio data (the biped's reductions keep theirs).

    Args:
        biped: The biped.
        stance: Stance leg.
    """

    def __init__(self, biped, stance: str = "left"):
        self.biped = biped
        self.stance = stance
        self.support = biped.reduction("single_support", stance)
        self.free = biped.reduction("free", stance)
        self.model = biped.model
        self.data = self.model.createData()
        s, o = biped.stance_legs(stance)
        legs = biped.description.legs
        self.stance_foot = biped.frame_id(legs[s].foot)
        self.swing_foot = biped.frame_id(legs[o].foot)
        self.S = biped.actuator_rows(stance)
        self._explicit: ExplicitAngles | None = None
        self._tree: TreeKinematics | None = None
        #: The batched forms' world Jacobians and frame positions (:data:`PLACEMENTS`):
        #: ``"stacked"`` (the planar forward kinematics of :meth:`TreeKinematics.placements`,
        #: Pinocchio's route on a model it refuses) or ``"pinocchio"`` (a Python call per
        #: configuration, the reference).
        self.placements = "stacked"

    def path(self, theta, dtheta, torques, guess: np.ndarray | None = None) -> PathDerivatives:
        """Forward dynamics, ground reaction, actuated velocity and swing foot with derivatives.

        Args:
            theta: Theta [rad], (5,).
            dtheta: dTheta [rad/s], (5,).
            torques: Gamma [N m], (4,).
            guess: Tree coordinates near the solution of ``X(Theta)`` (Newton's first start).
        """
        theta = as_vector(theta, 5, "theta")
        dtheta = as_vector(dtheta, 5, "dtheta")
        torques = as_vector(torques, 4, "torques")
        model, data, red = self.model, self.data, self.support
        x = _position(red, theta, guess)
        dirs = _Directions(red, x, data, (self.swing_foot,))
        J, dJ = dirs.J, dirs.dJ
        dx = J @ dtheta
        b, db_dy, db_ddy = _drift_derivatives(red, x, dx, dirs, data)
        M = pin.crba(model, data, x).copy()
        A = J.T @ M @ J
        h = pin.nonLinearEffects(model, data, x, dx)
        gen = self.S.T @ torques
        ddtheta = np.linalg.solve(A, J.T @ (gen - h - M @ b))
        ddx = J @ ddtheta + b
        tau = pin.rnea(model, data, x, dx, ddx).copy()
        t_q, t_v, _ = (m.copy() for m in pin.computeRNEADerivatives(model, data, x, dx, ddx))
        # partial derivatives of the residual r = J^T (tau - S^T Gamma) at fixed ddTheta
        d_dx = dJ @ dtheta  # (5, nv): d(dX)/dTheta_k
        d_ddx = dJ @ ddtheta + db_dy.T  # (5, nv): d(ddX)/dTheta_k at fixed ddTheta
        dtau_k = (t_q @ J).T + d_dx @ t_v.T + d_ddx @ M.T  # (5, nv)
        r_theta = np.einsum("kvn,v->nk", dJ, tau - gen) + J.T @ dtau_k.T
        r_dtheta = J.T @ (t_v @ J + M @ db_ddy)
        r_torques = -J.T @ self.S.T
        A_inv = np.linalg.inv(A)
        f_theta = -A_inv @ r_theta
        f_dtheta = -A_inv @ r_dtheta
        f_torques = -A_inv @ r_torques
        dynamics = DynamicsDerivatives(ddtheta, f_theta, f_dtheta, f_torques)
        # total derivatives of the tree accelerations, then of tau (the base rows: R)
        ddx_z = np.hstack([d_ddx.T + J @ f_theta, db_ddy + J @ f_dtheta, J @ f_torques])
        dx_z = np.hstack([d_dx.T, J, np.zeros((model.nv, 4))])
        x_z = np.hstack([J, np.zeros((model.nv, 9))])
        dtau_z = t_q @ x_z + t_v @ dx_z + M @ ddx_z
        omega = self.S @ dx
        d_omega = self.S @ dx_z
        Jf = dirs.frame_jacobians[self.swing_foot]
        foot_v = Jf @ dx
        d_foot_v = np.hstack([(dirs.dF[self.swing_foot] @ dx).T + Jf @ d_dx.T,
                              Jf @ J, np.zeros((2, 4))])  # fmt: skip
        return PathDerivatives(
            x=x,
            dynamics=dynamics,
            ground_reaction=tau[:2],
            d_ground_reaction=dtau_z[:2],
            actuated_velocity=omega,
            d_actuated_velocity=d_omega,
            swing_foot=dirs.positions[self.swing_foot],
            d_swing_foot=Jf @ x_z,
            swing_foot_velocity=foot_v,
            d_swing_foot_velocity=d_foot_v,
        )

    def kinematics(self, theta, dtheta, guess: np.ndarray | None = None):
        """Swing-foot position and actuated velocity at ``(Theta, dTheta)``, with derivatives.

        Returns:
            ``(foot, d_foot, omega, d_omega, x)``: the swing foot (x, z) [m] and its derivative
            with respect to Theta (2 x 5); the actuated rates [rad/s] and their derivative with
            respect to ``(Theta, dTheta)`` (4 x 10); the tree coordinates.
        """
        theta = as_vector(theta, 5, "theta")
        dtheta = as_vector(dtheta, 5, "dtheta")
        red = self.support
        x = _position(red, theta, guess)
        dirs = _Directions(red, x, self.data, (self.swing_foot,))
        F = dirs.frame_jacobians[self.swing_foot]
        omega = self.S @ dirs.J @ dtheta
        d_omega = np.hstack([self.S @ (dirs.dJ @ dtheta).T, self.S @ dirs.J])
        return dirs.positions[self.swing_foot], F @ dirs.J, omega, d_omega, x

    def _batch_maps(self) -> tuple[ExplicitAngles, TreeKinematics]:
        """The knee maps' explicit tree angles and the planar tree kinematics of the batched
        forms, made on first use."""
        if self._explicit is None:
            self._explicit = ExplicitAngles(self.biped, self.stance)
        if self._tree is None:
            self._tree = TreeKinematics(self.model)
        return self._explicit, self._tree

    def path_batch(self, theta, dtheta, torques, configuration=None) -> BatchPath:
        """:meth:`path` at n states at once: the same chain rule, every matrix product and solve
        stacked over the states.

        The tree coordinates come from the knee maps (:class:`ExplicitAngles`) and the pinned
        stance foot, not from Newton's method. Pinocchio is called in a loop over the distinct
        configurations (the mass matrix; the world Jacobian and the frame placements too on the
        ``"pinocchio"`` route of :attr:`placements`) and over the states (the nonlinear
        effects, the RNEA derivatives); the constraint and foot Jacobians, their variations
        along J's columns and the classical accelerations of the constraint points with their
        derivatives come from the world Jacobian stacked
        (:mod:`~bipedknee.model.tree_kinematics`), and what depends on the configuration alone
        (J, its variations, ``A = J^T M J`` and its inverse) is formed once a configuration.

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
        self._batch_maps()
        model, data, red, tree = self.model, self.data, self.support, self._tree
        nv, nc, C = model.nv, red.nc, theta.shape[0]
        Xc = self._explicit.evaluate(theta, np.zeros_like(theta))[0]
        # the constraint frames (a loop's two frames with signs +1 and -1) and their rows, then
        # the swing foot
        frames, frame_rows, signs = _constraint_frames(red)
        nf = len(frames)
        frames.append(self.swing_foot)
        carried = np.array([tree.carried_by(f) for f in frames])  # (F, nv)
        # per configuration: tree positions (the stance foot pinned), world Jacobian, points,
        # mass matrix
        S, points = self._placements(Xc, frames, pinned=True)
        Mc = np.empty((C, nv, nv))
        for i in range(C):
            Mc[i] = pin.crba(model, data, Xc[i])
        # Jacobians of the points, the constraints' K (x, z rows) and J = [K; E]^-1 [0; I]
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
        dvc = tree.column_variations(S[:, None], Jcols)  # (C, 5, 2, nv): dS_j(J_k)
        dP = tree.point_variation(S[:, None, None], points[:, None], carried, Jcols[:, :, None],
                                  dS=dvc[:, :, None], c=Jp[:, None])  # fmt: skip
        dKc = np.einsum("jf,ckfrv->ckjrv", rowsum, dP[:, :, :nf]).reshape(C, 5, nc, nv)
        # dJ_k = -aug^-1 [dK_k J; 0], (C, 5, nv, 5)
        dJc = -Kc[:, None] @ (dKc @ Jc[:, None])
        # A = J^T M J, its inverse and d ddTheta / d Gamma depend on the configuration only
        JtC = Jc.transpose(0, 2, 1)
        Ac = JtC @ Mc @ Jc
        Ainv_c = np.linalg.inv(Ac)
        f_torques_c = -Ainv_c @ (-JtC @ self.S.T)
        # to the states
        X, J, dJ, Kinv, M = Xc[index], Jc[index], dJc[index], Kc[index], Mc[index]
        dK, Jf, dF = dKc[index], Jp[index, nf], dP[index, :, nf]
        foot = points[index, nf]
        dx = np.einsum("pvn,pn->pv", J, dtheta)
        # the classical accelerations of the constraint points at ddX = 0 and their derivatives
        # along the rates and along J's columns (dTheta held)
        acc, acc_v, acc_k = tree.acceleration(S[index], points[index, :nf], carried[:nf], dx,
                                              Jcols[index], Jp[index, :nf], dv_s=dvc[index])  # fmt: skip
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
        A = Ac[index]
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
        tq_J, tv_J = t_q @ J, t_v @ J
        tv_dx = t_v @ d_dx.transpose(0, 2, 1)
        dtau_k = tq_J + tv_dx + M @ d_ddx.transpose(0, 2, 1)
        r_theta = np.einsum("pkvn,pv->pnk", dJ, tau - gen) + Jt @ dtau_k
        r_dtheta = Jt @ (tv_J + M @ db_ddy)
        A_inv = Ainv_c[index]
        f_theta, f_dtheta, f_torques = -A_inv @ r_theta, -A_inv @ r_dtheta, f_torques_c[index]
        # total derivatives of the tree accelerations, then of tau's base rows (R): the
        # products with X's and dX's derivatives are those above
        ddx_z = np.concatenate(
            [d_ddx.transpose(0, 2, 1) + J @ f_theta, db_ddy + J @ f_dtheta,
             (Jc @ f_torques_c)[index]], axis=2
        )  # fmt: skip
        dx_z = np.concatenate([d_dx.transpose(0, 2, 1), J, np.zeros((P, nv, 4))], axis=2)
        x_z = np.concatenate([J, np.zeros((P, nv, 9))], axis=2)
        dtau_z = M[:, :2] @ ddx_z
        dtau_z[..., :5] += tq_J[:, :2] + tv_dx[:, :2]
        dtau_z[..., 5:10] += tv_J[:, :2]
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

    def kinematics_batch(self, theta, dtheta) -> BatchKinematics:
        """:meth:`kinematics` at many states at once, with no Newton iterations.

        The tree angles are explicit functions of Theta (:class:`ExplicitAngles`, the knee maps of
        :mod:`bipedknee.model.knee_maps`); the swing foot relative to the pinned stance foot is
        ``p_swing(X) - p_stance(X)`` with the base at the origin (the base is a pure translation,
        which cancels); the world Jacobian and the feet's positions come from the planar
        forward kinematics stacked (:attr:`placements`), the feet's Jacobians from the world
        Jacobian (:mod:`~bipedknee.model.tree_kinematics`): no Pinocchio call a state.

        Args:
            theta: Theta [rad], (n, 5).
            dtheta: dTheta [rad/s], (n, 5).

        Raises:
            InvalidInput: Not two finite (n, 5) arrays.
            AssemblyError: A knee angle outside its knee map's range.
        """
        theta, dtheta = _paired_states(theta, dtheta, "dtheta")
        explicit, tree = self._batch_maps()
        X, J, dJv = explicit.evaluate(theta, dtheta)
        frames = (self.swing_foot, self.stance_foot)
        S, points = self._placements(X, frames)
        carried = np.array([tree.carried_by(f) for f in frames])
        jac = tree.point_jacobian(S[:, None], points, carried)  # (n, 2 feet, 2, nv)
        foot = points[:, 0] - points[:, 1]
        d_foot = (jac[:, 0] - jac[:, 1]) @ J
        SJ = self.S @ J  # (n, 4, 5)
        omega = np.einsum("nij,nj->ni", SJ, dtheta)
        d_omega = np.concatenate([self.S @ dJv, SJ], axis=2)
        return BatchKinematics(foot, d_foot, omega, d_omega)

    def impact_batch(self, theta, dtheta_minus) -> BatchImpact:
        """:meth:`impact` at n states at once: the same linear system and its derivatives,
        stacked over the states.

        The tree coordinates come from the knee maps and the pinned stance foot (as in
        :meth:`path_batch`), the reductions' Jacobians, the feet's and their variations from the
        world Jacobian (:mod:`~bipedknee.model.tree_kinematics`); Pinocchio is called a state
        for the mass matrix and ``d(M(X) w)/dX`` (the RNEA derivatives at zero rates less the
        gravity's).

        Args:
            theta: Configurations at impact [rad], (n, 5).
            dtheta_minus: Theta rates just before the impacts [rad/s], (n, 5).

        Raises:
            InvalidInput: Not two finite (n, 5) arrays.
            AssemblyError: A knee angle outside its knee map's range.
        """
        theta, dtheta = _paired_states(theta, dtheta_minus, "dtheta_minus")
        self._batch_maps()
        model, data, tree = self.model, self.data, self._tree
        P, nv = theta.shape[0], model.nv
        X = self._explicit.evaluate(theta, np.zeros_like(theta))[0]
        ids = []
        for red in (self.support, self.free):
            for c in red.constraints:
                ids += [f for f in (c.frame1, c.frame2) if f is not None]
        ids = list(dict.fromkeys(ids + [self.stance_foot, self.swing_foot]))
        frames = {f: i for i, f in enumerate(ids)}
        S, points = self._placements(X, ids, pinned=True)
        carried = np.array([tree.carried_by(f) for f in ids])
        sJ, sdJ, _, _ = _stacked_directions(tree, self.support, S, points, carried, frames, ())
        feet = (self.stance_foot, self.swing_foot)
        Je, fdJ, Jf, dF = _stacked_directions(tree, self.free, S, points, carried, frames, feet)
        M = np.empty((P, nv, nv))
        for i in range(P):
            M[i] = pin.crba(model, data, X[i])
        JeT = np.swapaxes(Je, 1, 2)
        Ae = JeT @ M @ Je  # (P, 7, 7)
        F1, F2 = Jf[:, 0], Jf[:, 1]
        J1, J2 = F1 @ Je, F2 @ Je  # (P, 2, 7)
        u = np.concatenate([dtheta, np.einsum("pvn,pn->pv", sJ[:, :2], dtheta)], axis=1)
        W = np.zeros((P, 9, 9))
        W[:, :7, :7] = Ae
        W[:, :7, 7:] = -np.swapaxes(J2, 1, 2)
        W[:, 7:, :7] = J2
        rhs = np.zeros((P, 9))
        rhs[:, :7] = np.einsum("pij,pj->pi", Ae, u)
        y = np.linalg.solve(W, rhs[..., None])[..., 0]
        v_plus, impulse = y[:, :7], y[:, 7:]
        # d(A_e w)/dTheta_k for w = u - v_plus
        w = u - v_plus
        wt = np.einsum("pvi,pi->pv", Je, w)
        zero = np.zeros(nv)
        dMw = np.empty((P, nv, nv))
        for i in range(P):
            dMw[i] = pin.computeRNEADerivatives(model, data, X[i], zero, wt[i])[0]
            dMw[i] -= pin.computeGeneralizedGravityDerivatives(model, data, X[i])
        n = 5
        dJk = fdJ[:, :n]  # (P, 5, nv, 7): along the Theta columns
        Mwt = np.einsum("pvw,pw->pv", M, wt)
        dJw = np.einsum("pkvi,pi->pvk", dJk, w)  # (P, nv, 5)
        dAw = (np.einsum("pkvi,pv->pik", dJk, Mwt) + JeT @ (dMw @ Je[:, :, :n])
               + JeT @ (M @ dJw))  # fmt: skip
        dJ2 = dF[:, :n, 1] @ Je[:, None] + F2[:, None] @ dJk  # (P, 5, 2, 7)
        dJ1 = dF[:, :n, 0] @ Je[:, None] + F1[:, None] @ dJk
        du_theta = np.zeros((P, 7, n))
        du_theta[:, 5:] = np.einsum("pkvn,pn->pvk", sdJ[:, :, :2], dtheta)
        du_dtheta = np.concatenate([np.broadcast_to(np.eye(5), (P, 5, 5)), sJ[:, :2]], axis=1)
        rhs_z = np.zeros((P, 9, 10))
        rhs_z[:, :7, :n] = dAw + np.einsum("pkiv,pi->pvk", dJ2, impulse) + Ae @ du_theta
        rhs_z[:, 7:, :n] = -np.einsum("pkiv,pv->pik", dJ2, v_plus)
        rhs_z[:, :7, n:] = Ae @ du_dtheta
        dy = np.linalg.solve(W, rhs_z)
        rear = np.einsum("piv,pv->pi", J1, v_plus)
        d_rear = J1 @ dy[:, :7]
        d_rear[:, :, :n] += np.einsum("pkiv,pv->pik", dJ1, v_plus)
        return BatchImpact(
            dtheta_plus=v_plus[:, :5],
            d_dtheta_plus=dy[:, :5],
            impulse=impulse,
            d_impulse=dy[:, 7:],
            rear_foot_velocity=rear,
            d_rear_foot_velocity=d_rear,
        )

    def _placements(self, X: np.ndarray, frames, pinned: bool = False):
        """The world Jacobians and the frames' (x, z) positions at n configurations, (n, 6, nv)
        and (n, F, 2), by :attr:`placements`'s route.

        Args:
            X: Tree coordinates, (n, nx); with ``pinned``, their base rows are overwritten
                (in place) to put the stance foot at the origin first.
            frames: Frame ids.
            pinned: Pin the stance foot at the origin (``X[:, :2]`` the base translation).

        Raises:
            InvalidInput: :attr:`placements` not one of :data:`PLACEMENTS`.
        """
        tree = self._tree
        if self.placements not in PLACEMENTS:
            raise InvalidInput("placements", self.placements, f"one of {', '.join(PLACEMENTS)}")
        if self.placements == "stacked" and tree.planar_placements:
            if pinned:  # the base is a pure translation (x, z): the stance foot moves with it
                X[:, :2] = -tree.placements(X, (self.stance_foot,))[1][:, 0]
            return tree.placements(X, frames)
        model, data = self.model, self.data
        n = X.shape[0]
        S = np.empty((n, 6, model.nv))
        points = np.empty((n, len(frames), 3))
        for i in range(n):
            if pinned:
                pin.forwardKinematics(model, data, X[i])
                X[i, :2] = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
            pin.computeJointJacobians(model, data, X[i])
            S[i] = data.J
            for f, frame in enumerate(frames):
                points[i, f] = pin.updateFramePlacement(model, data, frame).translation
        return S, points[:, :, _XZ]

    def forward_dynamics(self, theta, dtheta, torques) -> DynamicsDerivatives:
        """ddTheta = f(Theta, dTheta, Gamma) in single support and its derivatives."""
        return self.path(theta, dtheta, torques).dynamics

    def impact(self, theta, dtheta_minus) -> ImpactDerivatives:
        """The impact of the swing foot at ``(Theta, dTheta-)`` and its derivatives.

        Args:
            theta: Configuration at impact [rad], (5,).
            dtheta_minus: Theta rate just before the impact [rad/s], (5,).
        """
        theta = as_vector(theta, 5, "theta")
        dtheta = as_vector(dtheta_minus, 5, "dtheta_minus")
        model, data = self.model, self.data
        x = self.support.solve(theta)
        ss = _Directions(self.support, x, data, ())
        fr = _Directions(self.free, x, data, (self.stance_foot, self.swing_foot))
        Je = fr.J
        M = pin.crba(model, data, x).copy()
        Ae = Je.T @ M @ Je
        F2 = fr.frame_jacobians[self.swing_foot]
        F1 = fr.frame_jacobians[self.stance_foot]
        J2, J1 = F2 @ Je, F1 @ Je
        u = np.concatenate([dtheta, ss.J[:2] @ dtheta])  # (Theta, hip) rates before impact
        W = np.zeros((9, 9))
        W[:7, :7] = Ae
        W[:7, 7:] = -J2.T
        W[7:, :7] = J2
        rhs = np.concatenate([Ae @ u, np.zeros(2)])
        y = np.linalg.solve(W, rhs)
        v_plus, impulse = y[:7], y[7:]
        # d(A_e w)/dTheta_k for w = u - v_plus
        w = u - v_plus
        wt = Je @ w
        zero = np.zeros(model.nv)
        dMw = pin.computeRNEADerivatives(model, data, x, zero, wt)[0].copy()
        dMw -= pin.computeGeneralizedGravityDerivatives(model, data, x)
        n = 5
        dAw = np.empty((7, n))
        dJ2 = np.empty((n, 2, 7))
        dJ1 = np.empty((n, 2, 7))
        for k in range(n):
            dAw[:, k] = (fr.dJ[k].T @ M @ wt + Je.T @ (dMw @ Je[:, k])
                         + Je.T @ M @ (fr.dJ[k] @ w))  # fmt: skip
            dJ2[k] = fr.dF[self.swing_foot][k] @ Je + F2 @ fr.dJ[k]
            dJ1[k] = fr.dF[self.stance_foot][k] @ Je + F1 @ fr.dJ[k]
        du_theta = np.zeros((7, n))
        du_theta[5:] = (ss.dJ[:, :2] @ dtheta).T
        du_dtheta = np.vstack([np.eye(5), ss.J[:2]])
        rhs_theta = np.zeros((9, n))
        rhs_theta[:7] = dAw + np.einsum("kiv,i->vk", dJ2, impulse) + Ae @ du_theta
        rhs_theta[7:] = -(dJ2 @ v_plus).T
        rhs_dtheta = np.zeros((9, 5))
        rhs_dtheta[:7] = Ae @ du_dtheta
        dy = np.linalg.solve(W, np.hstack([rhs_theta, rhs_dtheta]))
        rear = J1 @ v_plus
        d_rear = J1 @ dy[:7] + np.hstack([(dJ1 @ v_plus).T, np.zeros((2, 5))])
        return ImpactDerivatives(
            dtheta_plus=v_plus[:5],
            d_dtheta_plus=dy[:5],
            impulse=impulse,
            d_impulse=dy[7:],
            rear_foot_velocity=rear,
            d_rear_foot_velocity=d_rear,
        )
