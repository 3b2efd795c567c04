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

Only trees of one-degree-of-freedom joints (every joint of the bipeds: prismatic base rows and
revolute joints) are handled; :class:`TreeKinematics` refuses others.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of stacked 3-vectors along the last axis (broadcast)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _motion_cross(v1, w1, v2, w2) -> tuple[np.ndarray, np.ndarray]:
    """``(v1, w1) x (v2, w2)`` of stacked twists (linear, angular), (..., 3) each."""
    return _cross(w1, v2) + _cross(v1, w2), _cross(w1, w2)


class TreeKinematics:
    """The support sets of a Pinocchio model of one-dof joints and the kinematics above.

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
        """``V_j(u)`` of every joint's body, linear and angular, (..., nv, 3) each.

        Args:
            S: World Jacobians, (..., 6, nv).
            u: Rates, (..., nv) (broadcast against S's leading axes).
        """
        Su = S * u[..., None, :]  # (..., 6, nv): column i times u_i
        V = np.einsum("ji,...ci->...jc", self.support, Su)
        return V[..., :3], V[..., 3:]

    def column_variations(self, S: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``dS_j(u) = V_j(u) x S_j``, linear and angular, (..., nv, 3) each."""
        Vv, Vw = self.twists(S, u)
        Sv, Sw = np.swapaxes(S[..., :3, :], -1, -2), np.swapaxes(S[..., 3:, :], -1, -2)
        return _motion_cross(Vv, Vw, Sv, Sw)

    @staticmethod
    def point_jacobian(S: np.ndarray, p: np.ndarray, carried: np.ndarray) -> np.ndarray:
        """LOCAL_WORLD_ALIGNED linear Jacobian ``c`` of a point p [m], (..., 3, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The point in the world [m], (..., 3).
            carried: :meth:`carried_by` of the point's frame, (nv,).
        """
        Sv, Sw = np.swapaxes(S[..., :3, :], -1, -2), np.swapaxes(S[..., 3:, :], -1, -2)
        c = Sv + _cross(Sw, p[..., None, :])  # (..., nv, 3)
        return np.swapaxes(c * carried[..., :, None], -1, -2)

    def point_variation(self, S, p, carried, u, dS=None) -> np.ndarray:
        """The time variation ``dc(u)`` of :meth:`point_jacobian` at the rates u, (..., 3, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The point [m], (..., 3).
            carried: :meth:`carried_by`, (nv,).
            u: Rates, (..., nv).
            dS: :meth:`column_variations` at u when already computed.
        """
        dv, dw = self.column_variations(S, u) if dS is None else dS
        c = self.point_jacobian(S, p, carried)
        pdot = np.einsum("...cj,...j->...c", c, u)
        Sw = np.swapaxes(S[..., 3:, :], -1, -2)
        d = dv + _cross(dw, p[..., None, :]) + _cross(Sw, pdot[..., None, :])
        return np.swapaxes(d * carried[..., :, None], -1, -2)

    def acceleration(self, S, p, carried, u, directions):
        """Classical acceleration of the point at zero joint accelerations, ``a = dc(u) u``, and
        its derivatives along the rates and along configuration directions (u held).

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

        Returns:
            ``(a, da_du, da_ds)``: (P, F, 3), (P, F, 3, nv) and (P, F, 3, k).
        """
        Sv, Sw = np.swapaxes(S[:, :3], 1, 2), np.swapaxes(S[:, 3:], 1, 2)  # (P, nv, 3)
        dS_u = self.column_variations(S, u)  # (P, nv, 3) twice
        c = self.point_jacobian(S[:, None], p, carried)  # (P, F, 3, nv)
        pdot_u = np.einsum("pfcj,pj->pfc", c, u)
        dc_u = self.point_variation(S[:, None], p, carried, u[:, None],
                                    (dS_u[0][:, None], dS_u[1][:, None]))  # fmt: skip
        a = np.einsum("pfcj,pj->pfc", dc_u, u)
        wu = carried[None] * u[:, None]  # (P, F, nv): a_j u_j
        wbar = np.einsum("pfj,pjc->pfc", wu, Sw)
        Y = np.einsum("ji,pfj,pcj->pfic", self.support, wu, S)  # (P, F, nv, 6)
        Yv, Yw = _motion_cross(Sv[:, None], Sw[:, None], Y[..., :3], Y[..., 3:])
        B_e = Yv + _cross(Yw, p[:, :, None]) + _cross(wbar[:, :, None], np.swapaxes(c, 2, 3))
        B_e = np.swapaxes(B_e, 2, 3)  # (P, F, 3, nv): column i is B(e_i, u)
        da_du = B_e + dc_u
        # along s
        s = directions
        dSs_v, dSs_w = self.column_variations(S[:, None], s)  # (P, k, nv, 3)
        Vv, Vw = self.twists(S, u)  # (P, nv, 3)
        Wv = np.einsum("ji,pkic,pi->pkjc", self.support, dSs_v, u)
        Ww = np.einsum("ji,pkic,pi->pkjc", self.support, dSs_w, u)
        t1v, t1w = _motion_cross(Wv, Ww, Sv[:, None], Sw[:, None])
        t2v, t2w = _motion_cross(Vv[:, None], Vw[:, None], dSs_v, dSs_w)
        Tv = np.einsum("pkjc,pfj->pfkc", t1v + t2v, wu)  # (P, F, k, 3)
        Tw = np.einsum("pkjc,pfj->pfkc", t1w + t2w, wu)
        Om_u = np.einsum("pfj,pjc->pfc", wu, dS_u[1])  # (P, F, 3)
        Om_s = np.einsum("pfj,pkjc->pfkc", wu, dSs_w)  # (P, F, k, 3)
        pdot_s = np.einsum("pfcj,pkj->pfkc", c, s)
        b_su = np.einsum("pfcj,pkj->pfkc", B_e, s)  # B(s, u)
        da_ds = (Tv + _cross(Tw, p[:, :, None]) + _cross(Om_u[:, :, None], pdot_s)
                 + _cross(Om_s, pdot_u[:, :, None]) + _cross(wbar[:, :, None], b_su))  # fmt: skip
        return a, da_du, np.swapaxes(da_ds, 2, 3)
