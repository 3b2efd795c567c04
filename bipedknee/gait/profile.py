"""The path profile: the seed's dynamics along a path of the independent coordinates.

:class:`PathProfile` holds the dynamics of a path split by powers of the path rate (the inputs of
the zero dynamics, eqs. 14-27); :func:`path_profile` evaluates it point by point through the
Newton reduction of :mod:`bipedknee.model.reduction` (the plain reference of the explicit
kinematics of :mod:`bipedknee.gait.fast_profile`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.reduction import Reduction

_XZ = [0, 2]
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class PathProfile:
    """Dynamics along a path ``y(s)`` of the independent coordinates, split by powers of ds/dt.

    For a motion along the path with parameter rate ``s_dot`` and acceleration ``s_ddot``
    (``dy = y' s_dot``, ``ddy = y' s_ddot + y'' s_dot^2``), the generalised forces are
    ``Q = Q1 s_ddot + Q2 s_dot^2 + G``, the CoM acceleration ``a_G = com1 s_ddot + com2 s_dot^2``,
    and the actuated-angle rates ``alpha' s_dot``. All arrays have a leading axis over the points.

    Attributes:
        x: Tree coordinates, (n, nx).
        q1_force: Q1 = A y', (n, ny).
        q2_force: Q2, velocity-quadratic forces per unit s_dot^2, (n, ny).
        gravity: G, (n, ny).
        torque_map: D_Gamma, (n, ny, 4).
        actuated_slope: d alpha / ds = D_Gamma^T y', (n, 4).
        com: CoM (x, z), (n, 2).
        com1: CoM velocity per unit s_dot (= CoM acceleration per unit s_ddot), (n, 2).
        com2: CoM acceleration per unit s_dot^2, (n, 2).
        swing_foot: Swing-foot (x, z), (n, 2).
    """

    x: np.ndarray
    q1_force: np.ndarray
    q2_force: np.ndarray
    gravity: np.ndarray
    torque_map: np.ndarray
    actuated_slope: np.ndarray
    com: np.ndarray
    com1: np.ndarray
    com2: np.ndarray
    swing_foot: np.ndarray


def path_profile(reduction: Reduction, ys, dys, ddys, swing_foot_frame: int) -> PathProfile:
    """Evaluate :class:`PathProfile` at points of a path (one Pinocchio pass per point).

    The dynamics of eq. (1) (eq. (6) on the tree for four-bar knees, loops closed by the Newton
    reduction) split by powers of the path rate: with the path parameter q1, the q1 row of
    ``Q1 = A y'`` is f(q1) of eq. (15) and that of ``Q2`` is df/dq1 of eq. (16).

    Args:
        reduction: A single-support reduction.
        ys: Points of the path, (n, ny).
        dys: First derivatives y' with respect to the path parameter, (n, ny).
        ddys: Second derivatives y'', (n, ny).
        swing_foot_frame: Frame index of the swing foot.
    """
    model, data = reduction.model, reduction.data
    n, ny = ys.shape
    nx = model.nq
    S = reduction.biped.actuator_rows(reduction.stance)
    out = {k: np.empty((n, ny)) for k in ("q1_force", "q2_force", "gravity")}
    X = np.empty((n, nx))
    D = np.empty((n, ny, S.shape[0]))
    slope = np.empty((n, S.shape[0]))
    com, com1, com2, foot = (np.empty((n, 2)) for _ in range(4))
    rhs = np.zeros((nx, ny))
    rhs[reduction.nc :] = np.eye(ny)
    zeros = np.zeros(nx)
    for i in range(n):
        x = reduction.solve(ys[i])
        reduction._kinematics(x)
        aug = np.vstack([reduction.constraint_jacobian(), reduction.rows])
        J = np.linalg.solve(aug, rhs)
        dx = J @ dys[i]
        pin.forwardKinematics(model, data, x, dx, zeros)
        drift = np.zeros(nx)
        for k, c in enumerate(reduction.constraints):
            a = pin.getFrameClassicalAcceleration(model, data, c.frame1, _LWA).linear[_XZ]
            if c.frame2 is not None:
                a = a - pin.getFrameClassicalAcceleration(model, data, c.frame2, _LWA).linear[_XZ]
            drift[2 * k : 2 * k + 2] = -a
        ddx = J @ ddys[i] + np.linalg.solve(aug, drift)
        M = pin.crba(model, data, x)
        grav = J.T @ pin.computeGeneralizedGravity(model, data, x)
        tau = J.T @ pin.rnea(model, data, x, dx, ddx)
        pin.centerOfMass(model, data, x, dx, ddx)
        X[i] = x
        out["q1_force"][i] = J.T @ (M @ dx)
        out["gravity"][i] = grav
        out["q2_force"][i] = tau - grav
        D[i] = J.T @ S.T
        slope[i] = S @ dx
        com[i] = data.com[0][_XZ]
        com1[i] = data.vcom[0][_XZ]
        com2[i] = data.acom[0][_XZ]
        foot[i] = data.oMf[swing_foot_frame].translation[_XZ]
    return PathProfile(
        X, out["q1_force"], out["q2_force"], out["gravity"], D, slope, com, com1, com2, foot
    )
