"""Point Jacobians, their time variations and the points' classical accelerations on a tree of
one-degree-of-freedom joints, stacked over many configurations and velocities with NumPy.

Pinocchio gives the world Jacobian ``S`` of a configuration (``computeJointJacobians``, then
``data.J``: column j is joint j's unit twist ``(v_j, w_j)`` in the world, ``v_j`` the velocity of
the body point at the world origin). Everything a collocation point reads of the kinematics
follows from ``S``, the tree's support sets and the points' positions by motion cross products,
``(v, w) x (v', w') = (w x v' + v x w', w x w')``:

* the twist of joint j's body at the rates u, ``V_j(u) = sum_{i supports j} S_i u_i``, and the
  variation of a column along u (``q' = u``), ``dS_j(u) = V_j(u) x S_j``;
* a point p carried by body b: its LOCAL_WORLD_ALIGNED linear Jacobian
  ``c_j = v_j + w_j x p`` (j supporting b), its velocity ``p'(u) = c u``, the time variation
  ``dc_j(u) = dv_j(u) + dw_j(u) x p + w_j x p'(u)`` (Pinocchio's
  ``getFrameJacobianTimeVariation`` in LOCAL_WORLD_ALIGNED, measured to be this exact time
  derivative, :mod:`tests.model.test_tree_kinematics`);
* the classical acceleration at zero joint accelerations ``a(u) = dc(u) u`` and its derivatives:
  along the rates ``da/du_i = dc(e_i) u + dc_i(u)``, along a configuration direction s (u held)
  ``da.s = sum_j (d dc_j(u) / ds) u_j`` with the second variation
  ``d dc_j(u)/ds = [W_j x S_j + V_j(u) x dS_j(s)]_v + [...]_w x p + dw_j(u) x p'(s)
  + dw_j(s) x p'(u) + w_j x dc(s) u`` and ``W_j = sum_{i supports j} dS_i(s) u_i``.

Each configuration then costs Pinocchio one ``computeJointJacobians`` (and the frame placements
for the points' positions) instead of one ``computeJointJacobiansTimeVariation`` and one frame
query per direction and point, and ``computeForwardKinematicsDerivatives`` with its frame queries
per velocity: the Python call overhead, not Pinocchio's work, was the cost
(docs/performance.md).

The products are stacked ones of small matrices (a few rows each): one product of all the rows
would be large enough for a threaded BLAS to start its threads, and the free problem's solves run
without a one-thread limit (measured on the shared 2 cores: twice the time of the four-bar's
Hessian).

Only trees of one-degree-of-freedom joints (every joint of the bipeds: prismatic base rows and
revolute joints) are handled; :class:`TreeKinematics` refuses others.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of stacked 3-vectors along the second-to-last axis, (..., 3, n) arrays
    (broadcast): the columns of a against those of b."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-2)


def _motion_cross(v1, w1, v2, w2) -> tuple[np.ndarray, np.ndarray]:
    """``(v1, w1) x (v2, w2)`` of stacked twists (linear, angular), (..., 3, n) each."""
    return _cross(w1, v2) + _cross(v1, w2), _cross(w1, w2)


class TreeKinematics:
    """The support sets of a Pinocchio model of one-dof joints and the kinematics above.

    Vectors of the joints' columns are stacked as (..., 3, nv) arrays (x, y, z rows).

    Args:
        model: A Pinocchio model whose joints each have one velocity coordinate.

    Raises:
        InvalidInput: A joint with another number of velocity coordinates.
    """

    def __init__(self, model):
        nv = model.nv
        column = {}
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nv != 1:
                raise InvalidInput("model", joint.shortname(), "joints of one velocity coordinate")
            column[j] = joint.idx_v
        self.nv = nv
        # support[j, i] = 1 when the joint of column i carries the body of column j's joint
        support = np.zeros((nv, nv))
        for j, cj in column.items():
            for i in model.supports[j]:
                if i > 0:
                    support[cj, column[i]] = 1.0
        self.support = support
        self._column = column
        self._model = model

    def carried_by(self, frame: int) -> np.ndarray:
        """The columns that move a frame's origin, (nv,) of 0 and 1."""
        parent = self._model.frames[frame].parentJoint
        return self.support[self._column[parent]].copy() if parent > 0 else np.zeros(self.nv)

    def twists(self, S: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``V_j(u)`` of every joint's body, linear and angular, (..., 3, nv) each.

        Args:
            S: World Jacobians, (..., 6, nv).
            u: Rates, (..., nv) (broadcast against S's leading axes).
        """
        V = (S * u[..., None, :]) @ self.support.T
        return V[..., :3, :], V[..., 3:, :]

    def column_variations(self, S: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``dS_j(u) = V_j(u) x S_j``, linear and angular, (..., 3, nv) each."""
        Vv, Vw = self.twists(S, u)
        return _motion_cross(Vv, Vw, S[..., :3, :], S[..., 3:, :])

    @staticmethod
    def point_jacobian(S: np.ndarray, p: np.ndarray, carried: np.ndarray) -> np.ndarray:
        """LOCAL_WORLD_ALIGNED linear Jacobian ``c`` of points p [m], (..., 3, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The points in the world [m], (..., 3).
            carried: :meth:`carried_by` of the points' frames, (..., nv) (broadcast against
                p's leading axes).
        """
        return (S[..., :3, :] + _cross(S[..., 3:, :], p[..., :, None])) * carried[..., None, :]

    def point_variation(self, S, p, carried, u, dS=None, c=None) -> np.ndarray:
        """The time variation ``dc(u)`` of :meth:`point_jacobian` at the rates u, (..., 3, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The points [m], (..., 3).
            carried: :meth:`carried_by`, (..., nv).
            u: Rates, (..., nv).
            dS: :meth:`column_variations` at u when already computed.
            c: :meth:`point_jacobian` when already computed.
        """
        dv, dw = self.column_variations(S, u) if dS is None else dS
        if c is None:
            c = self.point_jacobian(S, p, carried)
        pdot = c @ u[..., :, None]  # (..., 3, 1)
        d = dv + _cross(dw, p[..., :, None]) + _cross(S[..., 3:, :], pdot)
        return d * carried[..., None, :]

    def acceleration(self, S, p, carried, u, directions, c=None):
        """Classical acceleration of the points at zero joint accelerations, ``a = dc(u) u``,
        and its derivatives along the rates and along configuration directions (u held).

        With ``B(u, w) = dc(u) w`` (linear in each argument), ``a = B(u, u)``,
        ``da/du_i = B(e_i, u) + dc_i(u)`` and ``B(e_i, u) = [S_i x Y_i]_v + [S_i x Y_i]_w x p +
        wbar x c_i`` with ``Y_i = sum_{j carried by i} a_j u_j S_j`` and ``wbar = sum_j a_j u_j
        w_j`` (``a_j`` the point's :meth:`carried_by`); along s, the second variation of the
        module's docstring contracted with ``a_j u_j`` before its cross products, its last
        term ``w_j x dc(s) u`` summing to ``wbar x B(s, u)``.

        Args:
            S: World Jacobians, (P, 6, nv).
            p: The points [m], (P, F, 3).
            carried: :meth:`carried_by` of each point, (F, nv).
            u: Rates, (P, nv).
            directions: Configuration directions s, (P, k, nv).
            c: :meth:`point_jacobian` of the points when already computed, (P, F, 3, nv).

        Returns:
            ``(a, da_du, da_ds)``: (P, F, 3), (P, F, 3, nv) and (P, F, 3, k).
        """
        Sv, Sw = S[:, None, :3], S[:, None, 3:]  # (P, 1, 3, nv)
        dS_u = self.column_variations(S, u)  # (P, 3, nv) twice
        if c is None:
            c = self.point_jacobian(S[:, None], p, carried)  # (P, F, 3, nv)
        ux = u[:, None, :, None]
        pdot_u = (c @ ux)[..., 0]  # (P, F, 3)
        dc_u = self.point_variation(S[:, None], p, carried, u[:, None],
                                    (dS_u[0][:, None], dS_u[1][:, None]), c)  # fmt: skip
        a = (dc_u @ ux)[..., 0]
        wu = carried[None] * u[:, None]  # (P, F, nv): a_j u_j
        wbar = Sw @ wu[..., None]  # (P, F, 3, 1)
        # Y[..., c, i] = sum_j support[j, i] wu_j S[c, j]
        Y = (S[:, None] * wu[:, :, None]) @ self.support  # (P, F, 6, nv)
        Yv, Yw = _motion_cross(Sv, Sw, Y[..., :3, :], Y[..., 3:, :])
        B_e = Yv + _cross(Yw, p[..., None]) + _cross(wbar, c)  # column i: B(e_i, u)
        da_du = B_e + dc_u
        # along s
        dSs_v, dSs_w = self.column_variations(S[:, None], directions)  # (P, k, 3, nv)
        Vv, Vw = self.twists(S, u)  # (P, 3, nv)
        uk = u[:, None, None]
        Wv = (dSs_v * uk) @ self.support.T  # W_j = sum_{i supports j} dS_i(s) u_i
        Ww = (dSs_w * uk) @ self.support.T
        t1v, t1w = _motion_cross(Wv, Ww, S[:, None, :3], S[:, None, 3:])
        t2v, t2w = _motion_cross(Vv[:, None], Vw[:, None], dSs_v, dSs_w)
        # contracted with a_j u_j: (P, k, 3, nv) @ (P, 1, nv, F) -> (P, k, 3, F) -> (P, F, 3, k)
        wuT = np.swapaxes(wu, 1, 2)[:, None]
        Tv = ((t1v + t2v) @ wuT).transpose(0, 3, 2, 1)
        Tw = ((t1w + t2w) @ wuT).transpose(0, 3, 2, 1)
        Om_u = dS_u[1][:, None] @ wu[..., None]  # (P, F, 3, 1)
        Om_s = (dSs_w @ wuT).transpose(0, 3, 2, 1)  # (P, F, 3, k)
        s = np.swapaxes(directions, 1, 2)[:, None]  # (P, 1, nv, k)
        pdot_s = c @ s  # (P, F, 3, k)
        b_su = B_e @ s  # B(s, u)
        da_ds = (Tv + _cross(Tw, p[..., None]) + _cross(Om_u, pdot_s)
                 + _cross(Om_s, pdot_u[..., None]) + _cross(wbar, b_su))  # fmt: skip
        return a, da_du, da_ds
