"""Fast single-support kinematics for the optimiser: explicit X(Theta), no Newton iterations.

A knee (revolute or four-bar) is a one-degree-of-freedom mechanism, so the tree joints inside a
knee are functions of its knee angle ``theta = q_shin - q_thigh`` alone. :class:`KneeMap` samples
the loop-closure solution (Newton, :class:`~bipedknee.model.reduction.Reduction`) at Chebyshev nodes of
the knee range once per robot and interpolates it with its first two derivatives (spectral
accuracy, checked against Newton in the tests). With the knee joints known, the trunk and hip
joints follow linearly from Theta, and the base from the pinned stance foot, so

* ``X(Theta)`` and ``J = dX/dTheta`` cost no Pinocchio call (compiled, :mod:`bipedknee.gait.kernels`),
* the pinned stance foot costs its Jacobian and the Jacobian's time variation,

and the dynamics are Pinocchio's (RNEA, gravity, centre of mass) on the tree, reduced by ``J``.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.polynomial import chebyshev as cheb

from ..model.knee_maps import KneeMap
from . import kernels
from .profile import PathProfile

if TYPE_CHECKING:  # pragma: no cover
    from ..model.biped import Biped

_XZ = [0, 2]
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _knee_tables(nonlinear: list, nx: int) -> tuple:
    """The knee maps as the arrays :func:`kernels.angles <bipedknee.gait.kernels.angles>` reads:
    stacked Chebyshev coefficients, joint counts, ranges, Theta columns and rows of X."""
    kmax = max([len(m.joints) for m, _, _ in nonlinear], default=1)
    ncoef = max([m._stacked.shape[0] for m, _, _ in nonlinear], default=1)
    cheb_ = np.zeros((len(nonlinear), ncoef, 3 * kmax))
    rows = np.zeros((len(nonlinear), kmax, nx))
    for i, (knee_map, _, A) in enumerate(nonlinear):
        k = len(knee_map.joints)
        stacked = knee_map._stacked
        for part in range(3):  # values, first and second derivatives: k columns each
            cheb_[i, : stacked.shape[0], part * k : (part + 1) * k] = stacked[
                :, part * k : (part + 1) * k
            ]
        rows[i, :k] = A
    counts = np.array([len(m.joints) for m, _, _ in nonlinear], dtype=np.int64)
    bounds = np.array([[m.lower, m.upper] for m, _, _ in nonlinear], dtype=float).reshape(-1, 2)
    cols = np.array([c for _, c, _ in nonlinear], dtype=np.int64)
    return cheb_, counts, bounds, cols, rows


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
        self._knee_tables = _knee_tables(self._nonlinear, nx)
        #: The tree angles as :func:`kernels.angles <bipedknee.gait.kernels.angles>` reads them:
        #: ``(A_y, cheb, counts, bounds, cols, A_k)``.
        self.angle_tables = (A_y, *self._knee_tables)
        self.S = biped.actuator_rows(stance)
        legs = biped.description.legs
        self.stance_foot = biped.frame_id(legs[s].foot)
        self.swing_foot = biped.frame_id(legs[o].foot)
        self.nx = nx
        self._leg_table = self._leg_shape_table(self.maps[0])
        #: The leg-shape interpolant ``(coefficients, lower, upper)`` of :meth:`leg_hips`.
        self.leg_table = self._leg_table

    def _leg_shape_table(self, knee_map: KneeMap, degree: int = 48) -> tuple:
        """Chebyshev interpolant of :meth:`hip_position` with the shin vertical, as a function of
        the knee angle over the knee map's range: ``(coefficients (degree + 1, 2), lower,
        upper)``. Sampled once (exact kinematics at Chebyshev-Gauss nodes); the leg shape is an
        analytic function of the knee angle, so the interpolant is exact to rounding (checked in
        the tests)."""
        nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
        theta = np.zeros((nodes.size, 5))
        theta[:, 0] = knee_map.lower + 0.5 * (nodes + 1.0) * (knee_map.upper - knee_map.lower)
        hips = self.configuration(theta)[:, :2]
        return cheb.chebfit(nodes, hips, degree), knee_map.lower, knee_map.upper

    def leg_hips(self, knees) -> np.ndarray:
        """Hip (x, z) relative to the foot of a leg with its shin vertical at knee angles (B,) [m]:
        the leg-shape interpolant inside the knee map's range, exact kinematics
        (:meth:`hip_position`) outside it."""
        knees = np.ascontiguousarray(knees, dtype=float).ravel()
        hips, bad = kernels.chebyshev_series(knees, *self._leg_table)
        if not bad.any():
            return hips
        theta = np.zeros((knees.size, 5))
        theta[:, 0] = knees
        return self.hip_position(theta)

    def _angles(self, ys, dys=None, ddys=None):
        """Angle coordinates X[2:] (base xz left at 0), their Jacobians J (n, nx, 5) and the
        path velocities and accelerations DX = J y', DDX = J y'' + knee drift (n, nx), for points
        ys (n, 5) and path derivatives dys, ddys (zero when omitted): :func:`kernels.angles
        <bipedknee.gait.kernels.angles>` on this robot's knee maps.

        Raises:
            AssemblyError: A knee angle lies outside its interpolated range.
        """
        ys = np.ascontiguousarray(ys, dtype=float)
        zeros = None if dys is not None and ddys is not None else np.zeros(ys.shape)
        dys = zeros if dys is None else np.ascontiguousarray(dys, dtype=float)
        ddys = zeros if ddys is None else np.ascontiguousarray(ddys, dtype=float)
        X, J, DX, DDX, bad = kernels.angles(ys, dys, ddys, *self.angle_tables)
        if bad.any():
            first = int(np.argmax(bad))
            for knee_map, col, _ in self._nonlinear:
                knee_map.evaluate(ys[first : first + 1, col])  # raises AssemblyError: the range
        return X, J, DX, DDX

    def configuration(self, theta) -> np.ndarray:
        """Tree coordinates X of the configuration Theta (stance foot at the origin).

        Args:
            theta: Configuration (5,), or several (B, 5) [rad].

        Returns:
            X, (nx,) or (B, nx).
        """
        theta = np.asarray(theta, dtype=float)
        X = self._place_base(self._angles(np.atleast_2d(theta))[0])
        return X[0] if theta.ndim == 1 else X

    def _place_base(self, X: np.ndarray) -> np.ndarray:
        """Set the base rows of the tree points X (N, nx) in place so that the stance foot is at
        the origin; returns X."""
        model, data, sf = self.model, self.data, self.stance_foot
        for x in X:
            pin.forwardKinematics(model, data, x)
            x[:2] = -pin.updateFramePlacement(model, data, sf).translation[_XZ]
        return X

    def profile(self, ys: np.ndarray, dys: np.ndarray, ddys: np.ndarray) -> PathProfile:
        """Path profile (see :class:`~bipedknee.gait.profile.PathProfile`) at points of a path:
        the dynamics of eq. (1), for four-bar knees of eq. (6) with the loops closed.

        The base of the tree is a pure translation (two prismatic joints along the world axes),
        which changes neither the velocity-quadratic forces nor the classical accelerations of
        points (Galilean invariance: the Christoffel symbols with a base index vanish because
        the mass matrix does not depend on the base position). So every Pinocchio call runs with
        the base at rest at the origin, on velocities and accelerations computed for all points at
        once, and the base's own motion, fixed by the pinned stance foot, is added afterwards
        through the base columns of the mass matrix, ``M[:, base] = m J_com^T``. The kinematics
        run point by point (a loop of Pinocchio calls only), the two inverse dynamics of all
        points in one ``rneaInParallel`` call each; gravity is ``m g J_com,z^T`` and the CoM
        velocity and acceleration per unit path rate come from the same quantities. The positions
        of the base, the CoM and the swing foot need no placement: q1 at fixed (theta1..theta4)
        turns the whole robot about the stance foot, at the origin, so ``(x, z) = (dz/dq1,
        -dx/dq1)`` of each, from its Jacobian. Every call of the loop returns an array: five per
        point (joint Jacobians and their time variation, CoM Jacobian, the two feet's Jacobians
        and the stance foot's time variation).
        """
        return self._tree_profile(*self._angles(ys, dys, ddys))

    def _tree_profile(self, X, J, DX, DDX) -> PathProfile:
        """:meth:`profile` from the tree angles of :meth:`_angles` (completed in place)."""
        out = kernels.profile_post(
            X, J, DX, DDX, *self.tree_calls(X, DX, DDX), self.biped.mass, self.biped.gravity, self.S
        )
        return PathProfile(X, *out)

    def tree_calls(self, X, DX, DDX) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Pinocchio calls of a path profile at tree points X (N, nx), base at rest:
        ``(rnea(X, DX, DDX), rnea(X, 0, DX), frames)``, where ``frames`` (N, 21, nx) stacks by
        rows the CoM Jacobian (3 rows), the stance-foot and swing-foot Jacobians and the
        stance-foot Jacobian's time variation along DX (6 rows each), as
        :func:`kernels.profile_post <bipedknee.gait.kernels.profile_post>` reads them."""
        model, data = self.model, self.data
        sf, wf = self.stance_foot, self.swing_foot
        rows = []
        add = rows.extend
        # local names: this loop is most of the Python time of an evaluation; every call returns
        # an array (no Motion or SE3 object to read an attribute of)
        variation, com_jacobian = pin.computeJointJacobiansTimeVariation, pin.jacobianCenterOfMass
        frame_jacobian, frame_variation = pin.getFrameJacobian, pin.getFrameJacobianTimeVariation
        for x, dx in zip(X, DX):
            variation(model, data, x, dx)  # placements, data.J and data.dJ
            add(
                (
                    com_jacobian(model, data, False),  # from the placements above
                    frame_jacobian(model, data, sf, _LWA),
                    frame_jacobian(model, data, wf, _LWA),
                    frame_variation(model, data, sf, _LWA),
                )
            )
        # the two inverse dynamics of every point in one call each (a loop in C++)
        tau = pin.rneaInParallel(1, self._pool, X.T, DX.T, DDX.T).T
        mdx = pin.rneaInParallel(1, self._pool, X.T, np.zeros(DX.shape).T, DX.T).T
        return tau, mdx, np.concatenate(rows).reshape(len(X), 21, self.nx)

    def impact_operators(self, theta: np.ndarray) -> np.ndarray:
        """Impact per unit pre-impact rate at configurations (U, 5) (:func:`kernels.impact_operators
        <bipedknee.gait.kernels.impact_operators>`): operators (U, 13, 5) from dTheta- to the impulse,
        dX_e+, the rear-foot velocity after and the landing-foot velocity before the impact."""
        theta = np.ascontiguousarray(theta, dtype=float)
        X, J, _, _ = self._angles(theta)
        operators, ok = kernels.impact_operators(J, *self.impact_calls(X))
        if not ok.all():
            raise np.linalg.LinAlgError(
                f"singular impact system at Theta = {theta[~ok][0].tolist()} (eqs. 4-5)"
            )
        return operators

    def impact_calls(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Pinocchio calls of the impact at tree points X (U, nx): ``(mass matrices (U, nx,
        nx), stance-foot and swing-foot Jacobians (U, 6, nx))``, as :func:`kernels.impact_operators
        <bipedknee.gait.kernels.impact_operators>` reads them (none depends on the base position);
        ``A_e`` and ``J_R`` of eq. (3) follow from them."""
        model, data = self.model, self.data
        M, J1, J2 = np.empty((len(X), self.nx, self.nx)), [], []
        for x, Mi in zip(X, M):
            Mi[:] = pin.crba(model, data, x)  # the whole symmetric matrix (library-facts.md)
            pin.computeJointJacobians(model, data, x)
            J1.append(pin.getFrameJacobian(model, data, self.stance_foot, _LWA))
            J2.append(pin.getFrameJacobian(model, data, self.swing_foot, _LWA))
        return M, np.array(J1), np.array(J2)

    def hip_position(self, theta) -> np.ndarray:
        """Hip position (x, z) relative to the stance foot [m], (2,) or (B, 2)."""
        return self.configuration(theta)[..., :2]

    def dynamics(self, theta, dtheta):
        """Single-support dynamics at a state: ``(A, h, D_Gamma, swing-foot (x, z), its velocity)``.

        ``A ddTheta + h = D_Gamma Gamma`` (eq. (1)) with ``h = C dTheta + G``.
        """
        model, data = self.model, self.data
        theta = np.asarray(theta, dtype=float)
        dtheta = np.asarray(dtheta, dtype=float)
        X, J, _, B = self._angles(theta[None], dtheta[None])  # B: the drift (ddTheta = 0)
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


#: The explicit kinematics of each loaded robot and stance leg, built once (the knee maps take
#: Newton solves) and dropped with the robot.
_BUILT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def fast_profile(biped: Biped, stance: str = "left") -> FastSingleSupport:
    """The explicit single-support kinematics of a robot's stance leg, built once per robot.

    Args:
        biped: The robot.
        stance: Stance leg (``"left"`` or ``"right"``).
    """
    built = _BUILT.setdefault(biped, {})
    if stance not in built:
        built[stance] = FastSingleSupport(biped, stance)
    return built[stance]
