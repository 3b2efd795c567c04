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
        self._pool = pin.ModelPool(self.model, 1)  # for the batched inverse dynamics
        self.stance = stance
        s, o = biped.stance_legs(stance)
        self.maps = [KneeMap(biped, s), KneeMap(biped, o)]
        self.knee_index = [self.maps[0].joints, self.maps[1].joints]
        E = biped.theta_rows(stance)
        nx = self.model.nq
        self.nx = nx
        # X(Theta) = Theta A_y + sum over knees of k(theta) A_k: the knee joints k(theta) from the
        # maps, every other angle linear in Theta and the knee joints (pseudo-inverse of the
        # Theta rows of E, Theta = E X); the base translation stays 0
        knee_cols = self.knee_index[0] + self.knee_index[1]
        others = [i for i in range(2, nx) if i not in knee_cols]
        P = np.linalg.pinv(E[:, others])
        A_y = np.zeros((5, nx))
        A_y[:, others] = P.T
        A_k = np.zeros((len(knee_cols), nx))
        A_k[np.arange(len(knee_cols)), knee_cols] = 1.0
        A_k[:, others] = -(P @ E[:, knee_cols]).T
        self._nonlinear = []  # (map, Theta column, rows of A_k)
        start = 0
        for knee_map, col in zip(self.maps, (0, 3)):
            rows = A_k[start : start + len(knee_map.joints)]
            start += len(knee_map.joints)
            if knee_map.linear:  # a revolute knee: its joint is sign * theta, fold it into A_y
                A_y[col] += knee_map.sign * rows[0]
            else:
                self._nonlinear.append((knee_map, col, rows))
        self._A_y = A_y
        self.S = biped.actuator_rows(stance)
        legs = biped.description.legs
        self.stance_foot = biped.frame_id(legs[s].foot)
        self.swing_foot = biped.frame_id(legs[o].foot)
        self.nx = nx

    def _angles(self, ys, dys=None):
        """Angle coordinates X[2:] (base xz left at 0), their Jacobians J (n, nx, 5) and the
        knee part of the drift (n, nx), for points ys (n, 5) and path slopes dys."""
        n = ys.shape[0]
        X = ys @ self._A_y
        J = np.repeat(self._A_y.T[None], n, axis=0)
        B = np.zeros((n, self.nx))
        for knee_map, col, A in self._nonlinear:
            v, d1, d2 = knee_map.evaluate(ys[:, col])
            X += v @ A
            J[:, :, col] += d1 @ A
            if dys is not None:
                B += (d2 * dys[:, col, None] ** 2) @ A
        return X, J, B

    def configuration(self, theta) -> np.ndarray:
        """Tree coordinates X of the configuration Theta (stance foot at the origin).

        Args:
            theta: Configuration (5,), or several (B, 5) [rad].

        Returns:
            X, (nx,) or (B, nx).
        """
        theta = np.asarray(theta, dtype=float)
        X, _, _ = self._angles(np.atleast_2d(theta))
        model, data, sf = self.model, self.data, self.stance_foot
        for x in X:
            pin.forwardKinematics(model, data, x)
            x[:2] = -pin.updateFramePlacement(model, data, sf).translation[_XZ]
        return X[0] if theta.ndim == 1 else X

    def profile(self, ys: np.ndarray, dys: np.ndarray, ddys: np.ndarray) -> PathProfile:
        """Path profile (see :class:`~bipedknee.reduction.PathProfile`) at points of a path.

        The base of the tree is a pure translation (two prismatic joints along the world axes),
        which changes neither the velocity-quadratic forces nor the classical accelerations of
        points (Galilean invariance: the Christoffel symbols with a base index vanish because
        the mass matrix does not depend on the base position). So every Pinocchio call runs with
        the base at rest at the origin, on velocities and accelerations computed for all points at
        once, and the base's own motion, fixed by the pinned stance foot, is added afterwards
        through the base columns of the mass matrix, ``M[:, base] = m J_com^T``. The kinematics
        run point by point (a loop of Pinocchio calls only), the two inverse dynamics of all
        points in one ``rneaInParallel`` call each; gravity is ``m g J_com,z^T`` and the CoM
        velocity and acceleration per unit path rate come from the same quantities.
        """
        model, data = self.model, self.data
        m, g = self.biped.mass, self.biped.gravity
        X, J, B = self._angles(ys, dys)
        # angle rows of dX and ddX for every point at once, base rows 0 (base at rest)
        DX = np.einsum("nij,nj->ni", J, dys)
        DDX = np.einsum("nij,nj->ni", J, ddys) + B
        sf, wf = self.stance_foot, self.swing_foot
        jcom, com, jfoot, pstance, pswing, afoot = ([] for _ in range(6))
        coms = data.com
        for x, dx, ddx in zip(X, DX, DDX):
            jcom.append(pin.jacobianCenterOfMass(model, data, x, False))  # placements, data.J
            com.append(coms[0].copy())
            jfoot.append(pin.getFrameJacobian(model, data, sf, _LWA))
            pstance.append(pin.updateFramePlacement(model, data, sf).translation)
            pswing.append(pin.updateFramePlacement(model, data, wf).translation)
            pin.forwardKinematics(model, data, x, dx, ddx)
            afoot.append(pin.getFrameClassicalAcceleration(model, data, sf, _LWA).linear)
        # the two inverse dynamics of every point in one call each (a loop in C++)
        tau = pin.rneaInParallel(1, self._pool, X.T, DX.T, DDX.T).T
        mdx = pin.rneaInParallel(1, self._pool, X.T, np.zeros_like(DX.T), DX.T).T
        Jc = np.array(jcom)[:, _XZ]  # (n, 2, nx); its base columns are the identity
        JF = np.array(jfoot)[:, _XZ, 2:]
        base = -np.array(pstance)[:, _XZ]
        # the stance foot stays put: base velocity and acceleration cancel the foot's
        vb = -np.einsum("nij,nj->ni", JF, DX[:, 2:])
        ab = -np.array(afoot)[:, _XZ]
        DX[:, :2] = vb
        J[:, :2] = -np.einsum("nij,njk->nik", JF, J[:, 2:])
        grav = m * g * Jc[:, 1]
        tau = tau + m * np.einsum("nki,nk->ni", Jc, ab)  # M ddX + C dX + g
        Mdx = mdx - grav + m * np.einsum("nki,nk->ni", Jc, vb)  # M dX
        X[:, :2] = base
        Jt = J.transpose(0, 2, 1)
        G = np.einsum("nji,ni->nj", Jt, grav)
        Q1 = np.einsum("nji,ni->nj", Jt, Mdx)
        Q2 = np.einsum("nji,ni->nj", Jt, tau) - G
        D = Jt @ self.S.T
        slope = DX @ self.S.T  # actuated-angle rates per unit path rate
        com1 = np.einsum("nki,ni->nk", Jc, DX)
        com2 = (tau[:, :2] - grav[:, :2]) / m
        com = np.array(com)[:, _XZ] + base
        swing = np.array(pswing)[:, _XZ] + base
        return PathProfile(X, Q1, Q2, G, D, slope, com, com1, com2, swing)

    def impact_matrices(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Extended mass matrix and foot Jacobians of eq. (3) in ``X_e = (Theta, x_h, z_h)``.

        Args:
            theta: Configuration at impact (5,), or several (B, 5) [rad].

        Returns:
            ``(A_e (7, 7), J_R1 (2, 7) stance foot, J_R2 (2, 7) swing foot, X)``, each with a
            leading axis (B) for several configurations.
        """
        theta = np.asarray(theta, dtype=float)
        X, J, _ = self._angles(np.atleast_2d(theta))
        nb = X.shape[0]
        Je = np.zeros((nb, self.nx, 7))
        Je[:, 2:, :5] = J[:, 2:]
        Je[:, 0, 5] = Je[:, 1, 6] = 1.0
        model, data = self.model, self.data
        M, J1, J2 = np.empty((nb, self.nx, self.nx)), [], []
        for x, Mi in zip(X, M):
            Mi[:] = pin.crba(model, data, x)
            pin.computeJointJacobians(model, data, x)
            x[:2] = -pin.updateFramePlacement(model, data, self.stance_foot).translation[_XZ]
            J1.append(pin.getFrameJacobian(model, data, self.stance_foot, _LWA))
            J2.append(pin.getFrameJacobian(model, data, self.swing_foot, _LWA))
        # crba fills the whole symmetric matrix in Pinocchio >= 3 (library-facts.md)
        Jet = np.swapaxes(Je, 1, 2)
        out = (Jet @ M @ Je, np.array(J1)[:, _XZ] @ Je, np.array(J2)[:, _XZ] @ Je, X)
        return tuple(o[0] for o in out) if theta.ndim == 1 else out

    def hip_position(self, theta) -> np.ndarray:
        """Hip position (x, z) relative to the stance foot [m], (2,) or (B, 2)."""
        return self.configuration(theta)[..., :2]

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
