"""Fast single-support kinematics for the optimiser: explicit X(Theta), no Newton iterations.

A knee (revolute or four-bar) is a one-degree-of-freedom mechanism, so the tree joints inside a
knee are functions of its knee angle ``theta = q_shin - q_thigh`` alone. :class:`KneeMap` samples
the loop-closure solution (Newton, :class:`~bipedknee.reduction.Reduction`) at Chebyshev nodes of
the knee range once per robot and interpolates it with its first two derivatives (spectral
accuracy, checked against Newton in the tests). With the knee joints known, the trunk and hip
joints follow linearly from Theta, and the base from the pinned stance foot, so

* ``X(Theta)`` costs one forward kinematics,
* ``J = dX/dTheta`` and the drift ``b`` cost one Jacobian and one classical acceleration,

and the dynamics are Pinocchio's (RNEA, gravity, centre of mass) on the tree, reduced by ``J``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.polynomial import chebyshev as cheb

from .exceptions import AssemblyError
from .reduction import PathProfile

if TYPE_CHECKING:  # pragma: no cover
    from .model import Biped

_XZ = [0, 2]
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class KneeMap:
    """Tree joints of one knee as functions of its knee angle theta [rad].

    Args:
        biped: The biped.
        side: Leg.
        degree: Chebyshev degree of the interpolation.
        margin: Extension of the sampled range beyond the knee stops [rad].
    """

    def __init__(self, biped: Biped, side: str, degree: int = 48, margin: float = 0.15):
        legs = biped.description.legs
        leg = legs[side]
        model = biped.model
        thigh_joint = model.frames[model.getBodyId(leg.thigh)].parentJoint
        shin_joint = model.frames[model.getBodyId(leg.shin)].parentJoint
        # joints strictly inside the knee: subtree of the thigh joint, minus the thigh joint
        subtree = [j for j in model.subtrees[thigh_joint] if j != thigh_joint]
        self.joints = [model.joints[j].idx_q for j in subtree]
        self.side = side
        self.lower = leg.knee_lower - margin
        self.upper = leg.knee_upper + margin
        self.linear = not biped.is_closed_loop
        if self.linear:
            # revolute knee: the only knee joint is theta itself (sign from the joint axis)
            self.sign = biped._joint_sign(shin_joint)
            self.coefficients = None
            return
        stance = side
        reduction = biped.reduction("single_support", stance)
        nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))  # Chebyshev-Gauss
        knees = self.lower + 0.5 * (nodes + 1.0) * (self.upper - self.lower)
        order = np.argsort(-knees)  # from extension towards flexion, for warm starts
        values = np.empty((knees.size, len(self.joints)))
        for i in order:
            x = reduction.solve(np.array([knees[i], 0.0, 0.0, 0.0, 0.0]))
            values[i] = x[self.joints]
        self.coefficients = cheb.chebfit(nodes, values, degree)
        scale = 2.0 / (self.upper - self.lower)
        d1 = cheb.chebder(self.coefficients, 1) * scale
        d2 = cheb.chebder(self.coefficients, 2) * scale**2
        pad = np.zeros_like(self.coefficients)
        # columns: values, first and second derivatives of every knee joint, in one matrix so that
        # one evaluation of the Chebyshev basis T_k(s) = cos(k arccos s) serves all of them
        self._stacked = np.hstack([self.coefficients, _padded(d1, pad), _padded(d2, pad)])
        self._orders = np.arange(degree + 1)

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knee joint values and their first and second theta-derivatives, each (n, joints)."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        if self.linear:
            ones = np.ones((theta.size, 1))
            return self.sign * theta[:, None], self.sign * ones, 0.0 * ones
        s = (2.0 * theta - self.lower - self.upper) / (self.upper - self.lower)
        if np.any(np.abs(s) > 1.0 + 1e-12) or not np.all(np.isfinite(s)):
            bad = theta[~(np.abs(s) <= 1.0 + 1e-12)]
            raise AssemblyError(
                f"knee angle {bad[0]:.4f} rad of the {self.side} leg is outside the interpolated "
                f"range [{self.lower:.3f}, {self.upper:.3f}] rad (the knee stops plus a margin)",
                theta=bad,
            )
        basis = np.cos(np.arccos(np.clip(s, -1.0, 1.0))[:, None] * self._orders[None, :])
        out = basis @ self._stacked
        k = len(self.joints)
        return out[:, :k], out[:, k : 2 * k], out[:, 2 * k :]


def _padded(coefficients: np.ndarray, like: np.ndarray) -> np.ndarray:
    out = np.zeros_like(like)
    out[: coefficients.shape[0]] = coefficients
    return out


class FastSingleSupport:
    """Explicit single-support kinematics and path profiles of a biped (see module docstring).

    Args:
        biped: The biped.
        stance: Stance leg.
    """

    def __init__(self, biped: Biped, stance: str = "left"):
        self.biped = biped
        self.model = biped.model
        self.data = self.model.createData()
        self.stance = stance
        s, o = biped.stance_legs(stance)
        self.maps = [KneeMap(biped, s), KneeMap(biped, o)]
        self.knee_index = [self.maps[0].joints, self.maps[1].joints]
        E = biped.theta_rows(stance)
        nx = self.model.nq
        knee_cols = self.knee_index[0] + self.knee_index[1]
        self.others = [i for i in range(2, nx) if i not in knee_cols]
        self.E_knee = E[:, knee_cols]
        self.E_other_pinv = np.linalg.pinv(E[:, self.others])
        self.knee_cols = knee_cols
        self.S = biped.actuator_rows(stance)
        legs = biped.description.legs
        self.stance_foot = biped.frame_id(legs[s].foot)
        self.swing_foot = biped.frame_id(legs[o].foot)
        self.nx = nx

    def _angles(self, ys, dys=None):
        """Angle coordinates X[2:] (base xz left at 0), their Jacobians J (n, nx, 5) and the
        knee part of the drift (n, nx), for points ys (n, 5) and path slopes dys."""
        n = ys.shape[0]
        nx = self.nx
        X = np.zeros((n, nx))
        J = np.zeros((n, nx, 5))
        B = np.zeros((n, nx))
        for leg, col in ((0, 0), (1, 3)):
            v, d1, d2 = self.maps[leg].evaluate(ys[:, col])
            idx = self.knee_index[leg]
            X[:, idx] = v
            J[:, idx, col] = d1
            if dys is not None:
                B[:, idx] = d2 * dys[:, col, None] ** 2
        kc, oc = self.knee_cols, self.others
        P, Ek = self.E_other_pinv, self.E_knee
        X[:, oc] = (ys - X[:, kc] @ Ek.T) @ P.T
        J[:, oc] = P[None] - np.einsum("ij,njk->nik", P @ Ek, J[:, kc])
        B[:, oc] = -B[:, kc] @ (P @ Ek).T
        return X, J, B

    def configuration(self, theta) -> np.ndarray:
        """Tree coordinates X of the configuration Theta (stance foot at the origin)."""
        X, _, _ = self._angles(np.atleast_2d(np.asarray(theta, dtype=float)))
        x = X[0]
        pin.framesForwardKinematics(self.model, self.data, x)
        x[:2] = -self.data.oMf[self.stance_foot].translation[_XZ]
        return x

    def profile(self, ys: np.ndarray, dys: np.ndarray, ddys: np.ndarray) -> PathProfile:
        """Path profile (see :class:`~bipedknee.reduction.PathProfile`) at points of a path.

        Every quantity used is invariant under a translation of the base except positions, so
        the Pinocchio calls run with the base at the origin and positions are shifted after.
        """
        model, data = self.model, self.data
        n, nx = ys.shape[0], self.nx
        X, J, B = self._angles(ys, dys)
        # angle rows of dX and ddX for every node at once; the base rows follow from the pinned
        # stance foot inside the loop (they need its Jacobian JF and acceleration drift)
        DX = np.einsum("nij,nj->ni", J, dys)
        DDX = np.einsum("nij,nj->ni", J, ddys) + B
        JF = np.empty((n, 2, nx - 2))
        grav, tau, mdx = (np.empty((n, nx)) for _ in range(3))
        com, com1, com2, foot, base = (np.empty((n, 2)) for _ in range(5))
        zeros = np.zeros(nx)
        sf, wf = self.stance_foot, self.swing_foot
        for i in range(n):
            x, dx, ddx, jf = X[i], DX[i], DDX[i], JF[i]
            pin.computeJointJacobians(model, data, x)
            jf[:] = pin.getFrameJacobian(model, data, sf, _LWA)[0:3:2, 2:]
            base[i] = -pin.updateFramePlacement(model, data, sf).translation[::2]
            foot[i] = pin.updateFramePlacement(model, data, wf).translation[::2]
            dx[:2] = -jf @ dx[2:]
            pin.forwardKinematics(model, data, x, dx, zeros)
            drift = pin.getFrameClassicalAcceleration(model, data, sf, _LWA).linear[::2]
            ddx[:2] = -(jf @ ddx[2:] + drift)
            grav[i] = pin.computeGeneralizedGravity(model, data, x)
            tau[i] = pin.rnea(model, data, x, dx, ddx)
            mdx[i] = pin.rnea(model, data, x, zeros, dx)
            pin.centerOfMass(model, data, x, dx, ddx)
            com[i] = data.com[0][::2]
            com1[i] = data.vcom[0][::2]
            com2[i] = data.acom[0][::2]
        J[:, :2] = -np.einsum("nij,njk->nik", JF, J[:, 2:])
        X[:, :2] = base
        G = np.einsum("nij,ni->nj", J, grav)
        Q1 = np.einsum("nij,ni->nj", J, mdx) - G
        Q2 = np.einsum("nij,ni->nj", J, tau) - G
        D = np.einsum("nij,kj->nik", J.transpose(0, 2, 1), self.S)
        slope = DX @ self.S.T  # actuated-angle rates per unit path rate
        return PathProfile(X, Q1, Q2, G, D, slope, com + base, com1, com2, foot + base)

    def impact_matrices(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Extended mass matrix and foot Jacobians of eq. (3) in ``X_e = (Theta, x_h, z_h)``.

        Returns:
            ``(A_e (7, 7), J_R1 (2, 7) stance foot, J_R2 (2, 7) swing foot, X)``.
        """
        theta = np.asarray(theta, dtype=float)
        X, J, _ = self._angles(theta[None])
        x = X[0]
        Je = np.zeros((self.nx, 7))
        Je[2:, :5] = J[0, 2:]
        Je[0, 5] = Je[1, 6] = 1.0
        model, data = self.model, self.data
        M = pin.crba(model, data, x)
        pin.computeJointJacobians(model, data, x)
        x[:2] = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
        J1 = pin.getFrameJacobian(model, data, self.stance_foot, _LWA)[_XZ] @ Je
        J2 = pin.getFrameJacobian(model, data, self.swing_foot, _LWA)[_XZ] @ Je
        return Je.T @ M @ Je, J1, J2, x

    def hip_position(self, theta) -> np.ndarray:
        """Hip position (x, z) relative to the stance foot [m]."""
        return self.configuration(theta)[:2]

    def dynamics(self, theta, dtheta):
        """Single-support dynamics at a state: ``(A, h, D_Gamma, swing-foot (x, z), its velocity)``.

        ``A ddTheta + h = D_Gamma Gamma`` with ``h = C dTheta + G``.
        """
        model, data = self.model, self.data
        theta = np.asarray(theta, dtype=float)
        dtheta = np.asarray(dtheta, dtype=float)
        X, J, B = self._angles(theta[None], dtheta[None])
        x, J, b = X[0], J[0], B[0]
        pin.computeJointJacobians(model, data, x)
        Jf = pin.getFrameJacobian(model, data, self.stance_foot, _LWA)[_XZ, 2:]
        base = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
        J[:2] = -Jf @ J[2:]
        Jw = pin.getFrameJacobian(model, data, self.swing_foot, _LWA)[_XZ] @ J
        foot = pin.updateFramePlacement(model, data, self.swing_foot).translation[_XZ] + base
        dx = J @ dtheta
        pin.forwardKinematics(model, data, x, dx, np.zeros(self.nx))
        drift = pin.getFrameClassicalAcceleration(model, data, self.stance_foot, _LWA).linear[_XZ]
        b[:2] = -(Jf @ b[2:] + drift)
        M = pin.crba(model, data, x)
        h = J.T @ pin.rnea(model, data, x, dx, b)
        return J.T @ M @ J, h, J.T @ self.S.T, foot, Jw @ dtheta
