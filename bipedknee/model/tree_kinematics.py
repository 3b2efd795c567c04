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

**The world Jacobian and the points without Pinocchio** (:meth:`TreeKinematics.placements`).
On such a tree the placements are planar too: a body's pose is an angle phi about y and an
origin o in (x, z), ``o_i = o_parent + R(phi_parent) t_i`` with the joint placement's translation
t_i and angle beta_i (``phi_i = phi_parent + beta_i``, then ``+ sigma q_i`` for a revolute joint
about ``sigma e_y``, ``o_i += R(phi_i) a q_i`` for a prismatic one along a), a frame's position
``o_parent + R(phi_parent) t_f``, and the world Jacobian's columns ``(v, omega) = (-sigma P o_i,
sigma)`` (revolute) or ``(R(phi_i) a, 0)`` (prismatic), ``R(phi) r = (c r_x + s r_z, -s r_x + c
r_z)``. Stacked over the configurations these are a few NumPy operations a joint, where
Pinocchio's ``computeJointJacobians`` and the frame placements cost a Python call each per
configuration (held to Pinocchio's to round-off, ``tests/model/test_tree_kinematics.py``).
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
        self._planar = _planar_tree(model)

    @property
    def planar_placements(self) -> bool:
        """Whether :meth:`placements` can compute the model's placements (its joints are
        prismatic in (x, z) or revolute about y, every placement a rotation about y)."""
        return self._planar is not None

    def placements(self, X: np.ndarray, frames) -> tuple[np.ndarray, np.ndarray]:
        """The world Jacobian and the frames' positions at n configurations, stacked (the
        planar forward kinematics of the module's docstring; Pinocchio's ``data.J`` after
        ``computeJointJacobians`` and ``data.oMf[f].translation`` to round-off).

        Args:
            X: Configurations, (n, nq) (nq = nv on these trees).
            frames: Frame ids, (F,).

        Returns:
            ``(S, points)``: the world Jacobians (n, 6, nv) (rows 1, 3 and 5 zero) and the
            frames' (x, z) positions [m], (n, F, 2).

        Raises:
            InvalidInput: A model :meth:`planar_placements` refuses.
        """
        if self._planar is None:
            raise InvalidInput(
                "model", "joints", "prismatic joints in (x, z) and revolute ones about y"
            )
        joints, frame_data = self._planar
        X = np.asarray(X, dtype=float)
        n = X.shape[0]
        njoints = len(joints) + 1
        phi = np.zeros((njoints, n))
        ox = np.zeros((njoints, n))
        oz = np.zeros((njoints, n))
        S = np.zeros((n, 6, self.nv))
        for j, (parent, beta, tx, tz, iq, iv, sigma, ax, az) in enumerate(joints, start=1):
            c, s = np.cos(phi[parent]), np.sin(phi[parent])
            x = ox[parent] + c * tx + s * tz
            z = oz[parent] - s * tx + c * tz
            angle = phi[parent] + beta
            q = X[:, iq]
            if sigma:  # revolute about sigma e_y: v = -sigma P o, P o = (o_z, -o_x)
                S[:, 0, iv], S[:, 2, iv], S[:, 4, iv] = -sigma * z, sigma * x, sigma
                phi[j] = angle + sigma * q
            else:  # prismatic along (ax, az) in the joint's frame
                ca, sa = np.cos(angle), np.sin(angle)
                vx, vz = ca * ax + sa * az, -sa * ax + ca * az
                S[:, 0, iv], S[:, 2, iv] = vx, vz
                x, z = x + vx * q, z + vz * q
                phi[j] = angle
            ox[j], oz[j] = x, z
        points = np.empty((n, len(frames), 2))
        for f, frame in enumerate(frames):
            parent, tx, tz = frame_data[frame]
            c, s = np.cos(phi[parent]), np.sin(phi[parent])
            points[:, f, 0] = ox[parent] + c * tx + s * tz
            points[:, f, 1] = oz[parent] - s * tx + c * tz
        return S, points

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

    def acceleration(self, S, p, carried, u, directions, c=None, dv_s=None):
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
            dv_s: :meth:`column_variations` along the directions when already computed,
                (P, k, 2, nv) (they depend on the configuration only, so states sharing one
                share them).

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
        if dv_s is None:
            dv_s = self.column_variations(S[:, None], directions)  # (P, k, 2, nv)
        _, Vw = self.twists(S, u)  # (P, nv)
        Wv = (dv_s * u[:, None, None]) @ self.support.T
        t = Vw[:, None, None] * _perp(dv_s) - S[:, None, None, 4] * _perp(Wv)  # (P, k, 2, nv)
        # contracted with a_j u_j: (P, k, 2, nv) @ (P, 1, nv, F) -> (P, k, 2, F) -> (P, F, 2, k)
        T = (t @ np.swapaxes(wu, 1, 2)[:, None]).transpose(0, 3, 2, 1)
        b_su = B_e @ np.swapaxes(directions, 1, 2)[:, None]  # B(s, u), (P, F, 2, k)
        return a, da_du, T + wbar * _perp(b_su)


def _about_y(rotation) -> float | None:
    """The angle beta of a rotation about y (``R = [[c, 0, s], [0, 1, 0], [-s, 0, c]]``), or None
    for another rotation."""
    R = np.asarray(rotation, dtype=float)
    beta = float(np.arctan2(R[0, 2], R[0, 0]))
    c, s = np.cos(beta), np.sin(beta)
    expected = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return beta if np.abs(R - expected).max() <= PLANAR_TOLERANCE else None


#: Pinocchio's joints of the planar placements: ``name -> (sigma, axis)``, sigma the revolute
#: joint's sign about y (0 for a prismatic joint) and axis the prismatic one's (x, z) direction.
_PLANAR_JOINTS = {
    "JointModelPX": (0.0, (1.0, 0.0)),
    "JointModelPZ": (0.0, (0.0, 1.0)),
    "JointModelRY": (1.0, (0.0, 0.0)),
}


def _planar_tree(model):
    """Each joint's ``(parent, beta, t_x, t_z, idx_q, idx_v, sigma, a_x, a_z)`` and each
    frame's ``(parent joint, t_x, t_z)``, or None when a joint or a placement is not planar."""
    joints = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        name = joint.shortname()
        if name in _PLANAR_JOINTS:
            sigma, (ax, az) = _PLANAR_JOINTS[name]
        else:
            axis = np.asarray(getattr(joint.extract(), "axis", np.full(3, np.nan)), dtype=float)
            if name == "JointModelRevoluteUnaligned" and np.allclose(
                np.abs(axis), (0.0, 1.0, 0.0), rtol=0.0, atol=PLANAR_TOLERANCE
            ):
                sigma, ax, az = float(np.sign(axis[1])), 0.0, 0.0
            elif name == "JointModelPrismaticUnaligned" and abs(axis[1]) <= PLANAR_TOLERANCE:
                sigma, ax, az = 0.0, float(axis[0]), float(axis[2])
            else:
                return None
        placement = model.jointPlacements[j]
        beta = _about_y(placement.rotation)
        t = placement.translation
        if beta is None or abs(t[1]) > PLANAR_TOLERANCE:
            return None
        joints.append((int(model.parents[j]), beta, float(t[0]), float(t[2]), joint.idx_q,
                       joint.idx_v, sigma, ax, az))  # fmt: skip
    frames = {}
    for f, frame in enumerate(model.frames):
        t = frame.placement.translation
        frames[f] = (int(frame.parentJoint), float(t[0]), float(t[2]))
    return joints, frames
