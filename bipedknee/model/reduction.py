"""Holonomic constraints on the planar tree, reduced to independent coordinates.

A :class:`Reduction` describes one phase of the seed's model: the tree coordinates ``X`` of the
free planar base model, point constraints ``c(X) = 0`` (a pinned foot, a cut loop closed in the
sagittal plane), and independent coordinates ``y = E X`` (linear in ``X``). With
``K = dc/dX``, the square matrix ``[K; E]`` maps ``dX`` to ``(0, dy)``, so

    dX = J dy,   ddX = J ddy + b,   J = [K; E]^-1 [0; I],   b = -[K; E]^-1 [dK dX; 0],

and the reduced dynamics are ``A = J^T M J``, ``C = J^T (C_X J + M dJ/dt)``, ``G = J^T g``
(``C`` keeps ``dA/dt - 2C`` skew-symmetric). Pinocchio computes ``M``, ``C_X``, ``g``, the
constraint Jacobians ``K`` and their time derivatives.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..exceptions import AssemblyError, InvalidInput, SingularConfiguration

if TYPE_CHECKING:  # pragma: no cover
    from .biped import Biped

_XZ = [0, 2]

#: Largest |coordinate| a position solve accepts [rad] (or [m] for the base of the free phase):
#: two turns. Every walking configuration lies within half a turn, and the continuation from the
#: reference takes a Newton solve every 0.05 rad, so an angle of 1e17 would loop ~1e18 times; an
#: angle past two turns is a unit mistake (degrees) or garbage, refused rather than looped over.
MAX_ANGLE = 4.0 * np.pi

#: Step of the continuation from the reference configuration along a straight line in the
#: independent coordinates [rad]: small enough that each Newton solve starts within its basin
#: (the four-bar's knee map is strongly nonlinear near flexion).
CONTINUATION_STEP = 0.05

#: Largest residual [m, rad] at which Newton's method counts as converged; it then takes one more
#: step, so that the result is at machine precision whatever the start (quadratic convergence:
#: a residual of 1e-12 becomes about 1e-24, below rounding) and X(y) does not depend on the
#: history of warm starts, which finite differences of the dynamics rely on.
NEWTON_TOLERANCE = 1e-12

#: Residual [m, rad] at which Newton's method stops at once: rounding of the positions of a 1.6 m
#: robot (about 2e-16 m per operation) leaves nothing to gain below it.
MACHINE_RESIDUAL = 1e-15

#: Residual [m, rad] accepted when the iterations run out before :data:`NEWTON_TOLERANCE`: a
#: position 1e-10 m off is far below any effect on the dynamics, while a solve that stalls above
#: it has left the branch or the workspace.
ACCEPTED_RESIDUAL = 1e-10

#: Iterations of one Newton solve: from a start within :data:`CONTINUATION_STEP` a solve takes 3-5;
#: 30 leaves room for the damped steps of a distant start before the continuation takes over.
NEWTON_ITERATIONS = 30

#: Largest Newton step per coordinate [rad or m]: a larger step is scaled down to it (damping far
#: from the solution, where the linearisation of the loop closure does not hold).
MAX_NEWTON_STEP = 1.0

#: Largest distance [rad] from the last solved coordinates at which the last solution starts the
#: next solve: within it the last solution is on the same assembly branch and closer than the
#: reference.
WARM_START_RADIUS = 0.5

#: Largest condition number of ``[K; E]`` at a state: beyond it the independent coordinates no
#: longer determine the motion (a singular four-bar), and the reduced dynamics would amplify
#: rounding by more than 1e10 (keeping 6 of 16 digits).
MAX_CONDITION = 1e10

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Constraint:
    """A sagittal point constraint: frame1 on frame2, or frame1 pinned at the origin.

    Attributes:
        name: Constraint name.
        frame1: Pinocchio frame index.
        frame2: Second frame index, or ``None`` for a frame pinned at the world origin.
    """

    name: str
    frame1: int
    frame2: int | None


class Reduction:
    """Constraints on the tree and the independent coordinates of one phase.

    Args:
        biped: The biped.
        rows: Matrix E (n x nx) of the independent coordinates ``y = E X``.
        constraints: Point constraints (2 rows each).
        names: Names of the independent coordinates.
        stance: Stance leg (selects the actuator rows of the torque map).
    """

    def __init__(
        self,
        biped: Biped,
        rows: np.ndarray,
        constraints: Sequence[Constraint],
        names: Sequence[str],
        stance: str = "left",
    ):
        self.biped = biped
        self.stance = stance
        self.model = biped.model
        self.data = self.model.createData()
        self.rows = np.asarray(rows, dtype=float)
        self.constraints = tuple(constraints)
        self.names = tuple(names)
        self.n = self.rows.shape[0]
        self.nc = 2 * len(self.constraints)
        if self.rows.ndim != 2 or self.rows.shape[1] != self.model.nq:
            raise InvalidInput("rows", self.rows.shape, f"a matrix of {self.model.nq} columns")
        if self.n + self.nc != self.model.nq:
            raise InvalidInput(
                "rows",
                self.rows.shape,
                f"{self.model.nq - self.nc} rows: with {self.nc} constraint rows, one per tree "
                f"coordinate ({self.model.nq})",
            )
        if len(self.names) != self.n:
            raise InvalidInput("names", self.names, f"{self.n} names, one per row of E")
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._branch_reference = None
        self.tolerance = NEWTON_TOLERANCE

    # ------------------------------------------------------------------ kinematics
    def _kinematics(self, x: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, x)
        pin.updateFramePlacements(self.model, self.data)

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Constraint residual c(X) (2 per constraint) [m], after :meth:`_kinematics`."""
        out = np.empty(self.nc)
        for i, c in enumerate(self.constraints):
            p = self.data.oMf[c.frame1].translation[_XZ]
            if c.frame2 is not None:
                p = p - self.data.oMf[c.frame2].translation[_XZ]
            out[2 * i : 2 * i + 2] = p
        return out

    def constraint_jacobian(self) -> np.ndarray:
        """K = dc/dX (nc x nx), after :meth:`_kinematics`."""
        K = np.empty((self.nc, self.model.nv))
        for i, c in enumerate(self.constraints):
            J = pin.getFrameJacobian(self.model, self.data, c.frame1, _LWA)[_XZ]
            if c.frame2 is not None:
                J = J - pin.getFrameJacobian(self.model, self.data, c.frame2, _LWA)[_XZ]
            K[2 * i : 2 * i + 2] = J
        return K

    def branch_signs(self) -> tuple[int, ...]:
        """Assembly branch of each four-bar loop (+1/-1), after :meth:`_kinematics`.

        The two assemblies of a four-bar with given shin and thigh poses are mirror images about
        the line of the circle centres P2 and P1 - (P4 - P3); the sign of the cross product of
        that line with P3 - P2 tells them apart and changes only through a singularity.
        """
        signs = []
        for closure in self.biped.description.closures:
            fb = closure.four_bar
            if not fb:
                continue
            p = {
                key: self.data.oMf[self.biped.frame_id(fb[key])].translation[_XZ]
                for key in ("shin_front", "shin_back", "thigh_b", "thigh_d")
            }
            line = p["shin_front"] - p["shin_back"] - (p["thigh_d"] - p["thigh_b"])
            arm = p["thigh_b"] - p["shin_back"]
            signs.append(int(np.sign(line[0] * arm[1] - line[1] * arm[0])))
        return tuple(signs)

    # ------------------------------------------------------------------ position
    def solve(self, y, guess: np.ndarray | None = None) -> np.ndarray:
        """Tree coordinates X with ``E X = y`` and every constraint satisfied.

        Newton's method from ``guess`` (or the last solution, or the description's assembled
        reference); if it fails or lands on the other assembly branch, a continuation from the
        reference configuration.

        Raises:
            InvalidInput: ``y`` has the wrong shape, is not finite, or has an entry beyond
                :data:`MAX_ANGLE`.
            AssemblyError: No assembled configuration exists (or none was found) at ``y``.
        """
        name = "theta" if self.n == 5 else "coordinates"
        y = as_vector(y, self.n, name)
        if np.max(np.abs(y)) > MAX_ANGLE:
            raise InvalidInput(
                name, y, f"angles within +-{MAX_ANGLE:.4f} rad (two turns, MAX_ANGLE)"
            )
        if self._branch_reference is None:
            self._kinematics(self.biped.x_reference)
            self._branch_reference = self.branch_signs()
        starts = []
        if guess is not None:
            starts.append(np.asarray(guess, dtype=float))
        if self._last is not None and np.max(np.abs(self._last[0] - y)) < WARM_START_RADIUS:
            starts.append(self._last[1])
        starts.append(self._from_reference(y))
        for start in starts:
            x, ok = self._newton(start, y)
            if ok and self.branch_signs() == self._branch_reference:
                self._last = (y.copy(), x.copy())
                return x
        x, ok, residual = self._continuation(y)
        if not ok:
            raise AssemblyError(
                "Newton's method did not converge on the requested branch", y, residual
            )
        self._last = (y.copy(), x.copy())
        return x

    def _from_reference(self, y: np.ndarray) -> np.ndarray:
        x = self.biped.x_reference.copy()
        # least-norm correction of the reference so that E X = y exactly
        x += np.linalg.lstsq(self.rows, y - self.rows @ x, rcond=None)[0]
        return x

    def _newton(self, x: np.ndarray, y: np.ndarray, iterations: int = NEWTON_ITERATIONS):
        """Newton's method on ``(c(X), E X - y) = 0``.

        Once the residual is below the tolerance one more step is taken (see
        :data:`NEWTON_TOLERANCE`).
        """
        x = x.copy()
        converged = False
        for _ in range(iterations):
            self._kinematics(x)
            r = np.concatenate([self.residual(x), self.rows @ x - y])
            if converged or np.max(np.abs(r)) < MACHINE_RESIDUAL:
                return x, True
            converged = np.max(np.abs(r)) < self.tolerance
            M = np.vstack([self.constraint_jacobian(), self.rows])
            try:
                step = np.linalg.solve(M, r)
            except np.linalg.LinAlgError:
                return x, False
            if not np.all(np.isfinite(step)):
                return x, False
            if np.max(np.abs(step)) > MAX_NEWTON_STEP:  # damped far from the solution
                step *= MAX_NEWTON_STEP / np.max(np.abs(step))
            x -= step
        self._kinematics(x)
        r = np.concatenate([self.residual(x), self.rows @ x - y])
        return x, bool(np.max(np.abs(r)) < ACCEPTED_RESIDUAL)

    def _continuation(self, y: np.ndarray):
        x = self.biped.x_reference.copy()
        y0 = self.rows @ x
        steps = int(np.ceil(np.max(np.abs(y - y0)) / CONTINUATION_STEP)) + 1
        for k in range(1, steps + 1):
            x, ok = self._newton(x, y0 + (y - y0) * k / steps)
            if not ok or self.branch_signs() != self._branch_reference:
                self._kinematics(x)
                return x, False, float(np.linalg.norm(self.residual(x)))
        return x, True, 0.0

    # ------------------------------------------------------------------ states
    def state(self, y, dy=None, ddy=None) -> SupportState:
        """All quantities of the phase at ``(y, dy, ddy)`` (the loops are solved first)."""
        x = self.solve(y)
        dy = np.zeros(self.n) if dy is None else as_vector(dy, self.n, "dtheta")
        ddy = np.zeros(self.n) if ddy is None else as_vector(ddy, self.n, "ddtheta")
        return SupportState(self, x, self.rows @ x, dy, ddy)

    def state_from_tree(self, x, dy, ddy=None) -> SupportState:
        """Quantities at tree coordinates ``x`` that already satisfy the constraints."""
        x = np.asarray(x, dtype=float)
        ddy = np.zeros(self.n) if ddy is None else np.asarray(ddy, dtype=float)
        return SupportState(self, x, self.rows @ x, np.asarray(dy, dtype=float), ddy)


class SupportState:
    """Every quantity of a constrained phase at one state, computed lazily and once.

    Attributes:
        x, dx, ddx: Tree coordinates and their rates [m, rad, /s, /s^2].
        theta, dtheta, ddtheta: Independent coordinates and their rates.
        jacobian: J = dX/dy.
        drift: b with ddX = J ddy + b.
    """

    def __init__(self, reduction: Reduction, x, y, dy, ddy):
        self.reduction = reduction
        self.biped = reduction.biped
        model, data = reduction.model, reduction.data
        self.model, self.data = model, data
        self.x, self.theta, self.dtheta, self.ddtheta = x, y, dy, ddy
        reduction._kinematics(x)
        self._K = reduction.constraint_jacobian()
        self._aug = np.vstack([self._K, reduction.rows])
        cond = np.linalg.cond(self._aug)
        if not np.isfinite(cond) or cond > MAX_CONDITION:
            raise SingularConfiguration(y, cond)
        rhs = np.zeros((model.nv, reduction.n))
        rhs[reduction.nc :] = np.eye(reduction.n)
        self.jacobian = np.linalg.solve(self._aug, rhs)
        self.dx = self.jacobian @ dy
        # classical acceleration drift of the constraint points at zero ddX
        pin.forwardKinematics(model, data, x, self.dx, np.zeros(model.nv))
        drift = np.zeros(model.nv)
        for i, c in enumerate(reduction.constraints):
            a = pin.getFrameClassicalAcceleration(model, data, c.frame1, _LWA).linear[_XZ]
            if c.frame2 is not None:
                a = a - pin.getFrameClassicalAcceleration(model, data, c.frame2, _LWA).linear[_XZ]
            drift[2 * i : 2 * i + 2] = -a
        self.drift = np.linalg.solve(self._aug, drift)
        self.ddx = self.jacobian @ ddy + self.drift
        self.condition_number = float(cond)

    # ------------------------------------------------------------------ dynamics
    @cached_property
    def tree_mass_matrix(self) -> np.ndarray:
        return pin.crba(self.model, self.data, self.x).copy()

    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """A = J^T M J of eq. (1) [kg m^2 (and kg, kg m for translations)]."""
        J = self.jacobian
        A = J.T @ self.tree_mass_matrix @ J
        return 0.5 * (A + A.T)

    @cached_property
    def nonlinear_effects(self) -> np.ndarray:
        """C dy + G = J^T (M b + C_X dX + g_X)."""
        nle = pin.nonLinearEffects(self.model, self.data, self.x, self.dx)
        return self.jacobian.T @ (self.tree_mass_matrix @ self.drift + nle)

    @cached_property
    def gravity(self) -> np.ndarray:
        """G = J^T g_X [N m]."""
        return self.jacobian.T @ pin.computeGeneralizedGravity(self.model, self.data, self.x)

    def constraint_jacobian_derivative(self) -> np.ndarray:
        """dK/dt (nc x nx) [exact time derivative of the LOCAL_WORLD_ALIGNED Jacobians]."""
        model, data = self.model, self.data
        pin.computeJointJacobiansTimeVariation(model, data, self.x, self.dx)
        pin.updateFramePlacements(model, data)
        dK = np.empty_like(self._K)
        for i, c in enumerate(self.reduction.constraints):
            d = pin.getFrameJacobianTimeVariation(model, data, c.frame1, _LWA)[_XZ]
            if c.frame2 is not None:
                d = d - pin.getFrameJacobianTimeVariation(model, data, c.frame2, _LWA)[_XZ]
            dK[2 * i : 2 * i + 2] = d
        return dK

    def jacobian_derivative(self) -> np.ndarray:
        """dJ/dt = -[K; E]^-1 [dK/dt; 0] J."""
        rhs = np.zeros_like(self._aug)
        rhs[: self.reduction.nc] = self.constraint_jacobian_derivative()
        return -np.linalg.solve(self._aug, rhs @ self.jacobian)

    def coriolis_matrix(self) -> np.ndarray:
        """C with C dy + G = nonlinear effects and dA/dt - 2C skew-symmetric."""
        M = self.tree_mass_matrix
        CX = pin.computeCoriolisMatrix(self.model, self.data, self.x, self.dx).copy()
        J = self.jacobian
        return J.T @ (CX @ J + M @ self.jacobian_derivative())

    @cached_property
    def generalized_forces(self) -> np.ndarray:
        """Q = A ddy + C dy + G = J^T rnea(X, dX, ddX), the left side of eq. (1) [N m]."""
        tau = pin.rnea(self.model, self.data, self.x, self.dx, self.ddx)
        return self.jacobian.T @ tau

    @cached_property
    def torque_map(self) -> np.ndarray:
        """D_Gamma = J^T S^T of eq. (1): generalised forces per motor torque (n x 4); eq. (10) in
        the tree coordinates of a four-bar robot."""
        S = self.biped.actuator_rows(self._stance)
        return self.jacobian.T @ S.T

    @cached_property
    def actuated_velocity(self) -> np.ndarray:
        """Rates of the actuated angles (alpha1|theta1, theta2, theta3, alpha2|theta4) [rad/s]
        (alpha1, alpha2 of eqs. (7)-(9) for four-bar knees)."""
        return self.biped.actuator_rows(self._stance) @ self.dx

    def actuator_torques(self) -> tuple[np.ndarray, float]:
        """Motor torques Gamma matching the first four generalised forces, and the residual on the
        unactuated coordinate q1 [N m]."""
        D = self.torque_map
        Q = self.generalized_forces
        gamma = np.linalg.solve(D[:4], Q[:4])
        return gamma, float(Q[4] - D[4] @ gamma)

    def forward_dynamics(self, torques: np.ndarray) -> np.ndarray:
        """ddy = A^-1 (D_Gamma Gamma - C dy - G), eq. (1) solved for the accelerations."""
        return np.linalg.solve(self.mass_matrix, self.torque_map @ torques - self.nonlinear_effects)

    # ------------------------------------------------------------------ mechanics
    @cached_property
    def _com(self):
        pin.centerOfMass(self.model, self.data, self.x, self.dx, self.ddx)
        return (
            self.data.com[0][_XZ].copy(),
            self.data.vcom[0][_XZ].copy(),
            self.data.acom[0][_XZ].copy(),
        )

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (x, z) [m]."""
        return self._com[0]

    @property
    def com_velocity(self) -> np.ndarray:
        """Centre-of-mass velocity [m/s]."""
        return self._com[1]

    @property
    def com_acceleration(self) -> np.ndarray:
        """Centre-of-mass acceleration [m/s^2]."""
        return self._com[2]

    @cached_property
    def ground_reaction(self) -> np.ndarray:
        """Ground reaction on the stance foot, eq. (2): m (a_G + (0, g)) [N]."""
        return self.biped.mass * (self.com_acceleration + np.array([0.0, self.biped.gravity]))

    def angular_momentum_about(self, point: np.ndarray) -> float:
        """Angular momentum about a point (x, z) of the plane, counterclockwise positive."""
        hg = pin.computeCentroidalMomentum(self.model, self.data, self.x, self.dx)
        c = self.data.com[0]
        r = c - np.array([point[0], c[1], point[1]])
        moment = hg.angular + np.cross(r, hg.linear)
        return float(-moment[1])

    @cached_property
    def angular_momentum(self) -> float:
        """Angular momentum sigma about the stance foot (the origin) [kg m^2/s], eq. (14)."""
        return self.angular_momentum_about(np.zeros(2))

    @cached_property
    def kinetic_energy(self) -> float:
        """Kinetic energy 1/2 dy^T A dy [J]."""
        return float(0.5 * self.dtheta @ self.mass_matrix @ self.dtheta)

    @cached_property
    def potential_energy(self) -> float:
        """Potential energy m g z_G [J]."""
        return float(self.biped.mass * self.biped.gravity * self.com[1])

    def point(self, frame: str) -> np.ndarray:
        """Position (x, z) of a frame [m]."""
        self.reduction._kinematics(self.x)
        return self.data.oMf[self.biped.frame_id(frame)].translation[_XZ].copy()

    def points(self) -> dict[str, np.ndarray]:
        """Positions (x, z) of the biped's named points [m]."""
        self.reduction._kinematics(self.x)
        return {
            name: self.data.oMf[self.biped.frame_id(name)].translation[_XZ].copy()
            for name in self.biped.point_names
        }

    def point_jacobian(self, frame: str) -> np.ndarray:
        """Jacobian of a frame's (x, z) position with respect to y (2 x n)."""
        self.reduction._kinematics(self.x)
        J = pin.getFrameJacobian(self.model, self.data, self.biped.frame_id(frame), _LWA)[_XZ]
        return J @ self.jacobian

    @property
    def _stance(self) -> str:
        return self.reduction.stance
