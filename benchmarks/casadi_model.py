"""The seed's dynamics of a planar biped in CasADi SX, from the link parameters of its model.

A benchmark helper of the CasADi peer (``casadi_peer.py``), not part of bipedknee:

* :class:`PlanarTree`: the link parameters of the robot's Pinocchio tree (joint placements,
  masses, centres of mass, inertias about y, named frames), read once; its forward kinematics in
  the tree coordinates ``X = (x_h, z_h, q5, joint angles...)`` as SX expressions;
* :class:`SymbolicBiped`: the seed's coordinates ``Theta = (theta1..theta4, q1)`` (section III):
  single support with the stance foot pinned at the origin, the free base ``(Theta, x_h, z_h)``
  of the impact (eq. 3), a four-bar knee's inner joints in closed form from its knee angle (the
  loop closes where two circles meet); the tree's dynamics by Newton-Euler, reduced to Theta by
  ``J = dX/dTheta`` (eq. 1: ``A ddTheta + C dTheta + G = D_Gamma Gamma``, and eqs. 6-10 for the
  four-bar's tree); the impact of eqs. (4)-(5); the inverse geometric model in closed form.

``tests/test_benchmarks_peer.py`` checks A, C, G, the configurations, the inverse geometric
model and the impact against the library's :class:`bipedknee.Biped` at random configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


# ---------------------------------------------------------------------- the robot's tree
@dataclass(frozen=True)
class PlanarTree:
    """The link parameters of a planar biped's Pinocchio tree (every joint in the x-z plane).

    Attributes:
        kinds: Per joint 1..njoints-1: ``"px"``, ``"pz"`` (the base) or ``"rev"``.
        parents: Parent joint of each joint (0: the world).
        index: Coordinate index of each joint in the tree coordinates X.
        signs: +1 or -1: a positive coordinate turns the child counterclockwise (axis -y) or not.
        placements: Joint origin (x, z) in the parent's frame [m].
        masses: Mass of the body of each joint [kg].
        levers: Its centre of mass (x, z) in the joint's frame [m].
        inertias: Its inertia about the y axis at the centre of mass [kg m^2].
        frames: Named frames: ``name -> (joint, (x, z) in the joint's frame)``.
    """

    kinds: tuple[str, ...]
    parents: tuple[int, ...]
    index: tuple[int, ...]
    signs: tuple[float, ...]
    placements: np.ndarray
    masses: np.ndarray
    levers: np.ndarray
    inertias: np.ndarray
    frames: dict

    @classmethod
    def from_biped(cls, biped) -> PlanarTree:
        """Read the link parameters of a :class:`bipedknee.Biped`'s Pinocchio model."""
        model = biped.model
        kinds, parents, index, signs, place, masses, levers, inertias = ([] for _ in range(8))
        for j in range(1, model.njoints):
            joint, placement, body = model.joints[j], model.jointPlacements[j], model.inertias[j]
            if not np.allclose(placement.rotation, np.eye(3)):
                raise ValueError(f"joint {model.names[j]}: rotated placement, not a planar tree")
            name = joint.shortname()
            if name == "JointModelRevoluteUnaligned":
                axis = np.asarray(joint.extract().axis).ravel()
                kinds.append("rev")
                signs.append(-float(np.sign(axis[1])))
            else:
                kinds.append({"JointModelPX": "px", "JointModelPZ": "pz"}[name])
                signs.append(1.0)
            parents.append(int(model.parents[j]))
            index.append(int(joint.idx_q))
            place.append(placement.translation[[0, 2]])
            masses.append(body.mass)
            levers.append(np.asarray(body.lever)[[0, 2]])
            inertias.append(body.inertia[1, 1])
        frames = {
            f.name: (int(f.parentJoint), f.placement.translation[[0, 2]].copy())
            for f in model.frames
        }
        return cls(
            tuple(kinds), tuple(parents), tuple(index), tuple(signs), np.array(place),
            np.array(masses), np.array(levers), np.array(inertias), frames,
        )  # fmt: skip

    def forward(self, X):
        """Angle and origin of every joint's frame and the centre of mass of its body at X.

        Returns:
            ``(angles, origins, coms)``, lists over joints 1..njoints-1 (SX scalars and (2,)
            vectors); a joint's frame turns by ``R(angle)``, counterclockwise in (x, z).
        """
        angles, origins, coms = [], [], []
        for k, kind in enumerate(self.kinds):
            p = self.parents[k] - 1
            phi, o = (0.0, ca.SX.zeros(2)) if p < 0 else (angles[p], origins[p])
            origin = o + rotate(phi, self.placements[k])
            q = X[self.index[k]]
            if kind == "px":
                origin = origin + rotate(phi, [q, 0.0])
            elif kind == "pz":
                origin = origin + rotate(phi, [0.0, q])
            else:
                phi = phi + self.signs[k] * q
            angles.append(phi)
            origins.append(origin)
            coms.append(origin + rotate(phi, self.levers[k]))
        return angles, origins, coms

    def point(self, frame: str, angles, origins):
        """Position (x, z) of a named frame from :meth:`forward`'s angles and origins."""
        joint, offset = self.frames[frame]
        return origins[joint - 1] + rotate(angles[joint - 1], offset)


def rotate(phi, v):
    """``R(phi) v`` in the x-z plane (counterclockwise seen with x to the right, z up)."""
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


def angle_between(a, b):
    """The angle turning the direction of a onto that of b [rad]."""
    return ca.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])


# ---------------------------------------------------------------------- the seed's model
class SymbolicBiped:
    """The seed's dynamics of a planar biped in CasADi SX (see the module docstring).

    Args:
        biped: A :class:`bipedknee.Biped` (its link parameters and coordinate rows are read).
        stance: The stance leg.
    """

    def __init__(self, biped, stance: str = "left"):
        self.tree = PlanarTree.from_biped(biped)
        self.mass, self.gravity = float(biped.mass), float(biped.gravity)
        legs, model = biped.description.legs, biped.model
        s, o = biped.stance_legs(stance)
        self.feet = (legs[s].foot, legs[o].foot)
        self.E = biped.theta_rows(stance)  # Theta = E X (angles only: no base translation)
        self.S = biped.actuator_rows(stance)  # actuated angles = S X
        self.nx = self.E.shape[1]
        #: per four-bar knee: (its row of Theta, {"actuator", "shin", "bar"}: coordinates of X,
        #: the closure's frames on bar b and on the thigh)
        self.knees = []
        for row, side in ((0, s), (3, o)):
            closure = next((c for c in biped.description.closures if c.name.startswith(side)), None)
            if closure is not None:
                joint = {
                    "actuator": model.getJointId(legs[side].knee_actuator),
                    "shin": model.frames[model.getBodyId(legs[side].shin)].parentJoint,
                    "bar": model.frames[model.getFrameId(closure.frame1)].parentJoint,
                }
                self.knees.append(
                    (row, {n: model.joints[j].idx_q for n, j in joint.items()},
                     closure.frame1, closure.frame2)
                )  # fmt: skip
        inner = {i for _, joints, _, _ in self.knees for i in joints.values()}
        self._free = [i for i in range(2, self.nx) if i not in inner]
        self._rows = [r for r in range(5) if r not in {k[0] for k in self.knees}]
        # the angles outside the knees from the other rows of Theta: a constant square matrix
        self._solve = np.linalg.inv(self.E[np.ix_(self._rows, self._free)])
        reference = biped.x_reference
        self._branches = [1.0] * len(self.knees)
        self._branches = [self._branch(k, reference) for k in range(len(self.knees))]

    # ------------------------------------------------------------------ configurations
    def knee_joints(self, k: int, knee, branch: float | None = None):
        """A four-bar knee's joints (actuator, shin, bar) for its knee angle, in closed form.

        The shin turns by the knee angle theta relative to the thigh; the actuator (bar d),
        hinged on the thigh at P4, carries the shin's joint (u in its frame); the shin carries
        bar b's joint (t), whose tip closes the loop on the thigh's pivot. In the thigh's frame,
        with the actuator's angle a: ``|K + R(a) u| = l`` with ``K = P4 + R(theta) t - pivot``
        and l bar b's length, that is ``A cos a + B sin a = C``: two circles that meet at
        ``a = atan2(B, A) + branch acos(C / |(A, B)|)``; bar b then turns its tip onto the pivot.

        Returns:
            The three coordinates of X (actuator, shin, bar) [rad].
        """
        tree = self.tree
        _, joints, frame1, frame2 = self.knees[k]
        where = {tree.index[j]: j for j in range(len(tree.kinds))}
        ja, js, jb = (where[joints[n]] for n in ("actuator", "shin", "bar"))
        (on_bar, tip), (on_thigh, pivot) = tree.frames[frame1], tree.frames[frame2]
        if on_bar != jb + 1 or on_thigh != tree.parents[ja]:
            raise ValueError("a four-bar knee whose loop is not bar b's tip on the thigh")
        P4, u, t = tree.placements[ja], tree.placements[js], tree.placements[jb]
        K = ca.DM(P4) + rotate(knee, t) - ca.DM(pivot)
        A = K[0] * u[0] + K[1] * u[1]
        B = K[1] * u[0] - K[0] * u[1]
        C = 0.5 * (float(tip @ tip) - (K[0] ** 2 + K[1] ** 2) - float(u @ u))
        branch = self._branches[k] if branch is None else branch
        a = ca.atan2(B, A) + branch * ca.acos(C / ca.sqrt(A**2 + B**2))
        P2 = ca.DM(P4) + rotate(a, u) + rotate(knee, t)  # bar b's joint in the thigh's frame
        b = angle_between(rotate(knee, tip), ca.DM(pivot) - P2)  # bar b relative to the shin
        signs = tree.signs
        return a / signs[ja], (knee - a) / signs[js], b / signs[jb]

    def _branch(self, k: int, reference: np.ndarray) -> float:
        """The assembly branch (+1 or -1) of a knee: the one of the description's reference."""
        _, joints, _, _ = self.knees[k]
        knee = float(self.E[self.knees[k][0]] @ reference)
        for branch in (1.0, -1.0):
            a = float(ca.DM(self.knee_joints(k, knee, branch=branch)[0]))
            if abs(a - reference[joints["actuator"]]) < 1e-6:
                return branch
        raise ValueError(f"knee {k}: no closed-form branch reaches the reference configuration")

    def tree_angles(self, theta):
        """The angle coordinates X[2:] of a configuration Theta, loops closed, (nx - 2,)."""
        X = [None] * self.nx
        for k, (row, joints, _, _) in enumerate(self.knees):
            for name, value in zip(("actuator", "shin", "bar"), self.knee_joints(k, theta[row])):
                X[joints[name]] = value
        rhs = ca.vertcat(*[theta[r] for r in self._rows])
        for i, value in enumerate(X):
            if value is not None:
                rhs = rhs - ca.DM(self.E[self._rows, i]) * value
        values = ca.mtimes(ca.DM(self._solve), rhs)
        for n, i in enumerate(self._free):
            X[i] = values[n]
        return ca.vertcat(*X[2:])

    def support(self, theta):
        """Tree coordinates X of single support: stance foot pinned at the origin."""
        angles = self.tree_angles(theta)
        X0 = ca.vertcat(0.0, 0.0, angles)
        a, o, _ = self.tree.forward(X0)
        foot = self.tree.point(self.feet[0], a, o)  # the base is at the hip
        return ca.vertcat(-foot, angles)

    def free(self, xe):
        """Tree coordinates X of the free base, ``xe = (Theta, x_h, z_h)`` (eq. 3)."""
        return ca.vertcat(xe[5], xe[6], self.tree_angles(xe[:5]))

    # ------------------------------------------------------------------ dynamics
    def tree_dynamics(self) -> ca.Function:
        """The tree's dynamics in its coordinates X (no loops, base free), by Newton-Euler.

        ``tree(X, dX, a) -> (M(X) a + c(X, dX), M(X), G(X), com, com acceleration, feet)``: with
        each body's centre-of-mass Jacobian Jc and angle row Jw (angles are sums of joint
        coordinates), ``M a + c = sum m Jc^T (Jc a + dJc dX) + I Jw^T Jw a``, ``M = sum m Jc^T Jc
        + I Jw^T Jw``, G the gradient of ``m g z``; the centre of mass (x, z) and its
        acceleration ``Jcom a + dJcom dX``; the stance and swing feet (x, z).
        """
        if hasattr(self, "_tree"):
            return self._tree
        tree = self.tree
        X, dX, a = (ca.SX.sym(n, self.nx) for n in ("X", "dX", "a"))
        angles, origins, coms = tree.forward(X)
        forces, M = ca.SX.zeros(self.nx), ca.SX.zeros(self.nx, self.nx)
        V, com = 0.0, ca.SX.zeros(2)
        for k, (m, inertia) in enumerate(zip(tree.masses, tree.inertias)):
            if m == 0.0:
                continue
            Jc, Jw = ca.jacobian(coms[k], X), ca.jacobian(angles[k], X)
            drift = ca.jtimes(ca.mtimes(Jc, dX), X, dX)
            forces += m * ca.mtimes(Jc.T, ca.mtimes(Jc, a) + drift)
            forces += inertia * ca.mtimes(Jw.T, ca.mtimes(Jw, a))
            M += m * ca.mtimes(Jc.T, Jc) + inertia * ca.mtimes(Jw.T, Jw)
            V += m * self.gravity * coms[k][1]
            com += m * coms[k]
        com = com / self.mass
        Jcom = ca.jacobian(com, X)
        acceleration = ca.mtimes(Jcom, a) + ca.jtimes(ca.mtimes(Jcom, dX), X, dX)
        feet = [tree.point(f, angles, origins) for f in self.feet]
        self._tree = ca.Function(
            "tree", [X, dX, a], [forces, M, ca.gradient(V, X), com, acceleration, *feet]
        )
        return self._tree

    def path(self) -> ca.Function:
        """The dynamics of single support along a path ``Theta(s)``, by powers of ``ds/dt``.

        Single support is the tree with ``X = X(Theta)`` (:meth:`support`), ``J = dX/dTheta``:
        the reduced dynamics are ``J^T`` times the tree's at ``dX = J dy``, ``ddX = J ddy + dJ
        dy``.

        Returns:
            ``path(y, dy, ddy) -> (Q1 = A dy, Q2 = A ddy + C(y, dy) dy, G, D_Gamma, dalpha, com,
            com1, com2, swing foot)``: the inputs of eqs. (14)-(27), with ``D_Gamma = (S J)^T``
            (eq. 10 for the four-bar) and the centre of mass's velocity and acceleration per unit
            ``ds/dt`` and ``(ds/dt)^2``.
        """
        if hasattr(self, "_path"):
            return self._path
        y, dy, ddy = (ca.SX.sym(n, 5) for n in ("y", "dy", "ddy"))
        tree = self.tree_dynamics()
        X = self.support(y)
        J = ca.jacobian(X, y)
        dX = ca.mtimes(J, dy)
        ddX = ca.mtimes(J, ddy) + ca.jtimes(dX, y, dy)
        first, _, GX, com, _, _, foot = tree(X, ca.SX.zeros(self.nx), dX)  # M J dy
        second, _, _, _, com_acc, _, _ = tree(X, dX, ddX)  # M ddX + c(X, dX)
        Dalpha = ca.mtimes(ca.DM(self.S), J)
        self._path = ca.Function(
            "path", [y, dy, ddy],
            [ca.mtimes(J.T, first), ca.mtimes(J.T, second), ca.mtimes(J.T, GX), Dalpha.T,
             ca.mtimes(Dalpha, dy), com, ca.jtimes(com, y, dy), com_acc, foot],
        )  # fmt: skip
        return self._path

    def abc(self) -> ca.Function:
        """``abc(theta, dtheta) -> (A, C, G)`` of eq. (1): ``A = dQ1/ddy`` of :meth:`path`, C by
        the Christoffel symbols of A(Theta) (``dA/dt - 2 C`` skew-symmetric), G."""
        y, dy = ca.SX.sym("y", 5), ca.SX.sym("dy", 5)
        Q1, _, G, *_ = self.path()(y, dy, ca.SX.zeros(5))
        A = ca.jacobian(Q1, dy)
        N = ca.jacobian(ca.mtimes(A, dy), y)  # N_kj = sum_i dA_ki/dq_j dq_i
        C = 0.5 * (ca.jtimes(A, y, dy) + N - N.T)
        return ca.Function("abc", [y, dy], [A, C, G])

    def impact(self):
        """``impact(theta, dtheta-) -> (dtheta+, impulse, rear foot velocity, landing foot
        velocity)`` of eqs. (4)-(5) on the free base, ``A_e (dX+ - dX-) = J_2^T I``, ``J_2 dX+ =
        0``, with ``A_e = Je^T M Je`` (``Je = dX/dXe``) and the feet's Jacobians ``J_k Je``."""
        theta, dtheta = ca.SX.sym("theta", 5), ca.SX.sym("dtheta", 5)
        xe = ca.SX.sym("xe", 7)
        X = self.free(xe)
        Je = ca.jacobian(X, xe)
        hip = self.support(theta)[:2]
        at = ca.vertcat(theta, hip)
        Xs = ca.SX.sym("Xs", self.nx)
        _, M, _, _, _, f1, f2 = self.tree_dynamics()(Xs, ca.SX.zeros(self.nx), ca.SX.zeros(self.nx))
        J1, J2 = ca.jacobian(f1, Xs), ca.jacobian(f2, Xs)
        Je = ca.substitute(Je, xe, at)
        X_at = ca.substitute(X, xe, at)
        M, J1, J2 = (ca.substitute(E, Xs, X_at) for E in (M, J1, J2))
        A = ca.mtimes([Je.T, M, Je])
        J1, J2 = ca.mtimes(J1, Je), ca.mtimes(J2, Je)
        dx_minus = ca.vertcat(dtheta, ca.mtimes(ca.jacobian(hip, theta), dtheta))
        AiJt = ca.solve(A, J2.T)
        impulse = -ca.solve(ca.mtimes(J2, AiJt), ca.mtimes(J2, dx_minus))
        dx_plus = dx_minus + ca.mtimes(AiJt, impulse)
        landing = ca.mtimes(J2, dx_minus)
        return ca.Function(
            "impact", [theta, dtheta],
            [dx_plus[:5], impulse, ca.mtimes(J1, dx_plus), landing],
        )  # fmt: skip

    def final_configuration(self, d, knee1, knee4, q5):
        """Theta at impact with the swing foot on the ground at (d, 0), in closed form.

        The hip is where the legs' two circles about the feet meet above the ground: each leg
        from its foot to the hip is a rigid segment once its knee angle is known, of length L1
        and L4; ``x_h = (d^2 + L1^2 - L4^2) / (2 d)``, ``z_h = sqrt(L1^2 - x_h^2)``. The shins'
        absolute angles turn the legs onto the hip, then ``theta2 = q5 - q2``, ``theta3 = q5 -
        q3``.
        """
        zero = ca.SX(0.0)
        v1 = self.support(ca.vertcat(knee1, zero, zero, zero, zero))[:2]  # hip less foot, q1 = 0
        v4 = self.swing_leg(knee4)
        L1, L4 = ca.norm_2(v1), ca.norm_2(v4)
        xh = (d**2 + L1**2 - L4**2) / (2.0 * d)
        hip = ca.vertcat(xh, ca.sqrt(L1**2 - xh**2))
        q1 = angle_between(v1, hip)
        q4 = angle_between(v4, hip - ca.vertcat(d, 0.0))
        q2, q3 = q1 - knee1, q4 - knee4
        return ca.vertcat(knee1, q5 - q2, q5 - q3, knee4, q1)

    def swing_leg(self, knee4):
        """Hip less swing foot with the swing shin upright and the swing knee at knee4 [m]."""
        zero = ca.SX(0.0)
        theta = ca.vertcat(zero, zero, knee4, knee4, zero)  # q1 = q2 = q5 = 0, q3 = -knee4
        X = ca.vertcat(0.0, 0.0, self.tree_angles(theta))
        angles, origins, _ = self.tree.forward(X)
        return -self.tree.point(self.feet[1], angles, origins)
