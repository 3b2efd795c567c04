"""Point Jacobians, their time variations and the points' classical accelerations on a planar
tree of one-degree-of-freedom joints, stacked over many configurations and velocities with NumPy.

Pinocchio gives the world Jacobian ``S`` of a configuration (``computeJointJacobians``, then
``data.J``: column j is joint j's unit twist ``(v_j, w_j)`` in the world, ``v_j`` the velocity of
the body point at the world origin). Everything a collocation point reads of the kinematics
follows from ``S``, the tree's support sets and the points' positions by motion cross products,
``(v, w) x (v', w') = (w x v' + v x w', w x w')``. In the sagittal plane (x, z) every angular
velocity is along y, ``w = omega e_y``, and ``e_y x r = P r = (r_z, -r_x)``; the products reduce
to ``(v, omega) x (v', omega') = (omega P v' - omega' P v, 0)``:

* the twist of joint j's body at the rates u, ``V_j(u) = sum_{i supports j} S_i u_i``, and the
  variation of a column along u (``q' = u``), ``dS_j(u) = V_j(u) x S_j``, a pure translation;
* a point p carried by body b: its LOCAL_WORLD_ALIGNED linear Jacobian
  ``c_j = v_j + omega_j P p`` (j supporting b), its velocity ``p'(u) = c u``, the time variation
  ``dc_j(u) = dv_j(u) + omega_j P p'(u)`` (Pinocchio's ``getFrameJacobianTimeVariation`` in
  LOCAL_WORLD_ALIGNED, measured to be this exact time derivative,
  ``tests/model/test_tree_kinematics.py``);
* the classical acceleration at zero joint accelerations ``a(u) = dc(u) u``, bilinear
  ``B(u, w) = dc(u) w``, and its derivatives: along the rates ``da/du_i = B(e_i, u) + dc_i(u)``,
  along a configuration direction s (u held) ``da.s = sum_j (d dc_j(u) / ds) u_j``, the second
  variation ``d dc_j(u)/ds = -omega_j P W_j + Omega_j(u) P dv_j(s) + omega_j P B(s, u)`` with
  ``W_j = sum_{i supports j} dv_i(s) u_i`` and ``Omega_j(u)`` the angular rate of ``V_j(u)``.

Each configuration then costs Pinocchio one ``computeJointJacobians`` (and the frame placements
for the points' positions) instead of one ``computeJointJacobiansTimeVariation`` and one frame
query per direction and point, and ``computeForwardKinematicsDerivatives`` with its frame queries
per velocity: the Python call overhead, not Pinocchio's work, was the cost
(docs/performance.md).

The products are stacked ones of small matrices (a few rows each): one product of all the rows
would be large enough for a threaded BLAS to start its threads, and the free problem's solves run
without a one-thread limit (measured on the shared 2 cores: twice the time of the four-bar's
Hessian).

Only planar trees of one-degree-of-freedom joints (the bipeds': prismatic x and z base rows,
revolute joints about y) are handled; :class:`TreeKinematics` refuses others.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput

#: Largest out-of-plane entry of a world Jacobian column (the y row of v, the x and z rows of
#: omega) for a model to count as planar: round-off of the placements' rotations.
PLANAR_TOLERANCE = 1e-12


def _perp(r: np.ndarray) -> np.ndarray:
    """``e_y x r`` in the (x, z) rows of stacked vectors, (..., 2, n) -> (..., 2, n)."""
    return np.stack([r[..., 1, :], -r[..., 0, :]], axis=-2)


class TreeKinematics:
    """The support sets of a planar Pinocchio model of one-dof joints and the kinematics above.

    Vectors of the joints' columns are stacked as (..., 2, nv) arrays (the x and z rows); a world
    Jacobian ``S`` is Pinocchio's (..., 6, nv).

    Args:
        model: A Pinocchio model whose joints each have one velocity coordinate and move in the
            (x, z) plane.

    Raises:
        InvalidInput: A joint with another number of velocity coordinates, or a model that is not
            planar in (x, z) (checked at random configurations).
    """

    def __init__(self, model):
        import pinocchio as pin

        nv = model.nv
        column = {}
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nv != 1:
                raise InvalidInput("model", joint.shortname(), "joints of one velocity coordinate")
            column[j] = joint.idx_v
        data = model.createData()
        rng = np.random.default_rng(0)
        for _ in range(3):
            q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
            q = q if np.all(np.isfinite(q)) else rng.uniform(-1, 1, model.nq)
            pin.computeJointJacobians(model, data, q)
            out = float(np.abs(data.J[[1, 3, 5]]).max(initial=0.0))
            if out > PLANAR_TOLERANCE:
                raise InvalidInput("model", out, "a model moving in the (x, z) plane")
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
        """``V_j(u)`` of every joint's body: (x, z) velocities (..., 2, nv) and angular rates
        about y (..., nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            u: Rates, (..., nv) (broadcast against S's leading axes).
        """
        V = (S[..., (0, 2, 4), :] * u[..., None, :]) @ self.support.T
        return V[..., :2, :], V[..., 2, :]

    def column_variations(self, S: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``dS_j(u) = V_j(u) x S_j``, a translation in (x, z), (..., 2, nv)."""
        Vv, Vw = self.twists(S, u)
        return Vw[..., None, :] * _perp(S[..., (0, 2), :]) - S[..., None, 4, :] * _perp(Vv)

    @staticmethod
    def point_jacobian(S: np.ndarray, p: np.ndarray, carried: np.ndarray) -> np.ndarray:
        """LOCAL_WORLD_ALIGNED linear Jacobian ``c`` of points p, (x, z) rows, (..., 2, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The points' (x, z) in the world [m], (..., 2).
            carried: :meth:`carried_by` of the points' frames, (..., nv) (broadcast against
                p's leading axes).
        """
        c = S[..., (0, 2), :] + S[..., None, 4, :] * _perp(p[..., :, None])
        return c * carried[..., None, :]

    def point_variation(self, S, p, carried, u, dS=None, c=None) -> np.ndarray:
        """The time variation ``dc(u)`` of :meth:`point_jacobian` at the rates u, (..., 2, nv).

        Args:
            S: World Jacobians, (..., 6, nv).
            p: The points' (x, z) [m], (..., 2).
            carried: :meth:`carried_by`, (..., nv).
            u: Rates, (..., nv).
            dS: :meth:`column_variations` at u when already computed.
            c: :meth:`point_jacobian` when already computed.
        """
        dv = self.column_variations(S, u) if dS is None else dS
        if c is None:
            c = self.point_jacobian(S, p, carried)
        pdot = c @ u[..., :, None]  # (..., 2, 1)
        return (dv + S[..., None, 4, :] * _perp(pdot)) * carried[..., None, :]

    def acceleration(self, S, p, carried, u, directions, c=None):
        """Classical acceleration of the points at zero joint accelerations, ``a = dc(u) u``,
        and its derivatives along the rates and along configuration directions (u held).

        ``B(e_i, u) = omega_i P Y_i - Yomega_i P v_i + wbar P c_i`` with
        ``Y_i = sum_{j carried by i} a_j u_j S_j`` (velocity and angular rate Yomega) and
        ``wbar = sum_j a_j u_j omega_j`` (``a_j`` the point's :meth:`carried_by`); along s, the
        second variation of the module's docstring contracted with ``a_j u_j``.

        Args:
            S: World Jacobians, (P, 6, nv).
            p: The points' (x, z) [m], (P, F, 2).
            carried: :meth:`carried_by` of each point, (F, nv).
            u: Rates, (P, nv).
            directions: Configuration directions s, (P, k, nv).
            c: :meth:`point_jacobian` of the points when already computed, (P, F, 2, nv).

        Returns:
            ``(a, da_du, da_ds)``: (P, F, 2), (P, F, 2, nv) and (P, F, 2, k).
        """
        Sv, Sw = S[:, None, (0, 2)], S[:, None, None, 4]  # (P, 1, 2, nv), (P, 1, 1, nv)
        if c is None:
            c = self.point_jacobian(S[:, None], p, carried)  # (P, F, 2, nv)
        dv_u = self.column_variations(S, u)[:, None]  # (P, 1, 2, nv)
        ux = u[:, None, :, None]
        dc_u = self.point_variation(S[:, None], p, carried, u[:, None], dv_u, c)
        a = (dc_u @ ux)[..., 0]
        wu = carried[None] * u[:, None]  # (P, F, nv): a_j u_j
        wbar = np.einsum("pj,pfj->pf", S[:, 4], wu)[..., None, None]  # (P, F, 1, 1)
        # Y[..., r, i] = sum_j support[j, i] wu_j S[r, j]
        Y = (S[:, None, (0, 2, 4)] * wu[:, :, None]) @ self.support  # (P, F, 3, nv)
        B_e = Sw * _perp(Y[..., :2, :]) - Y[..., None, 2, :] * _perp(Sv) + wbar * _perp(c)
        da_du = B_e + dc_u
        # along s
        dv_s = self.column_variations(S[:, None], directions)  # (P, k, 2, nv)
        _, Vw = self.twists(S, u)  # (P, nv)
        Wv = (dv_s * u[:, None, None]) @ self.support.T
        t = Vw[:, None, None] * _perp(dv_s) - S[:, None, None, 4] * _perp(Wv)  # (P, k, 2, nv)
        # contracted with a_j u_j: (P, k, 2, nv) @ (P, 1, nv, F) -> (P, k, 2, F) -> (P, F, 2, k)
        T = (t @ np.swapaxes(wu, 1, 2)[:, None]).transpose(0, 3, 2, 1)
        b_su = B_e @ np.swapaxes(directions, 1, 2)[:, None]  # B(s, u), (P, F, 2, k)
        return a, da_du, T + wbar * _perp(b_su)
