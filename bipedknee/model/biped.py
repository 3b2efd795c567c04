"""Planar biped on Pinocchio, in the seed's coordinates (section III).

The URDF tree (rooted at the trunk) is mounted on a free planar base made of three separate joints
(prismatic x, prismatic z, revolute about -y) placed at the hip, so the tree coordinates are
``X = (x_h, z_h, q5, joint angles...)``. Every phase of the seed is this tree with holonomic
constraints:

* single support: the stance foot is pinned at the origin, and the four-bar loops are closed;
* the seed's 9-coordinate tree model of eq. (6): the stance foot is pinned, the loops are open;
* impact (eqs. 3-5): the base is free, the loops are closed, the landing foot receives an impulse.

Each phase is a :class:`~bipedknee.model.reduction.Reduction` from ``X`` to independent coordinates that
are linear functions ``E X`` of the tree coordinates (the seed's Theta are sums of joint angles).

Coordinates (fixed for every API): x forward, z up; absolute link angles q1 (stance shin), q2 (stance
thigh), q3 (swing thigh), q4 (swing shin), q5 (trunk) measured from the upward vertical,
counterclockwise positive; ``Theta = (theta1, theta2, theta3, theta4, q1)`` with
``theta1 = q1 - q2``, ``theta2 = q5 - q2``, ``theta3 = q5 - q3``, ``theta4 = q4 - q3``.

The module is one concept, the :class:`Biped` (its phases, the dynamics of eqs. 1-3 and 6-10,
their derivatives and the points of the legs, about 500 lines of one class), with its loading
(:func:`load_biped`, :func:`shared_biped`) and summary (:func:`describe`); hence its length,
above the package's 600 lines.
"""

from __future__ import annotations

import functools
import json
import os
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .._validation import as_vector
from ..exceptions import AssemblyError, DescriptionError, FrameNotFound, InvalidInput
from .description import (
    ROBOT_FILES,
    RobotDescription,
    check_arguments,
    load_description,
    resolve_source,
)
from .reduction import Constraint, Reduction, SupportState
from .urdf_check import check_urdf

#: Standard gravity used by every model [m/s^2].
GRAVITY = 9.81

#: Names of the seed's generalised coordinates, in order.
THETA_NAMES = ("theta1", "theta2", "theta3", "theta4", "q1")

#: Leg exchange at impact: Theta_new = LEG_EXCHANGE @ Theta_old (theta1 <-> theta4, theta2 <->
#: theta3, new q1 = old q4 = q1 - theta1 + theta2 - theta3 + theta4).
LEG_EXCHANGE = np.array(
    [
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [-1.0, 1.0, -1.0, 1.0, 1.0],
    ]
)

_OTHER = {"left": "right", "right": "left"}

#: Largest loop-closure gap accepted at a description's declared reference configuration [m]. The
#: xacro files write the reference with about 15 digits, so an assembled loop closes to 1e-12 m or
#: better; 1 micrometre is far above that rounding and far below any geometric mistake (a wrong
#: assembly branch opens the loop by centimetres).
REFERENCE_CLOSURE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class JointLimits:
    """Joint stops in the seed's coordinates.

    Attributes:
        lower: Lower bounds of (theta1, theta2, theta3, theta4) [rad].
        upper: Upper bounds [rad].
    """

    lower: np.ndarray
    upper: np.ndarray


class Biped:
    """A planar biped: Pinocchio models and the seed's dynamics in single support and at impact.

    Build one with :func:`load_biped`. All methods take the stance leg as ``stance`` ("left" by
    default); the robot is symmetric, so the seed's leg 1 is the stance leg.

    Attributes:
        name: Robot name.
        description: The parsed description (URDF text and semantics).
        model: Pinocchio model of the tree on the free planar base.
        is_closed_loop: Whether the description declares loop closures (four-bar knees).
        mass: Total mass [kg].
        gravity: Gravity acceleration [m/s^2].
        user_arguments: Xacro arguments given to :func:`load_biped` (saved in gait files).
    """

    def __init__(self, description: RobotDescription):
        self.name = description.name
        self.description = description
        # before urdfdom, which prints to stderr and drops (or keeps) what it cannot use
        check_urdf(description.urdf, description.source)
        try:
            tree = pin.buildModelFromXML(description.urdf)
        except Exception as exc:  # Pinocchio raises bare ValueError/RuntimeError
            raise DescriptionError(
                f"Pinocchio cannot parse the URDF: {exc}", description.source
            ) from exc
        self.model = _mount_on_planar_base(tree, description)
        self.model.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
        self.data = self.model.createData()
        self.gravity = GRAVITY
        self.mass = float(sum(inertia.mass for inertia in self.model.inertias))
        self.is_closed_loop = bool(description.closures)
        self.nx = self.model.nq
        self._frame_ids: dict[str, int] = {}
        self._check_planar()
        self._angle_rows = {link: self._absolute_angle_row(link) for link in self._angle_links()}
        self._reductions: dict[tuple[str, str], Reduction] = {}
        self.x_reference = self._reference_configuration()
        self._check_reference_closes()
        self.user_arguments: dict[str, Any] = {}

    @classmethod
    def from_urdf(cls, urdf: str, name: str | None = None) -> Biped:
        """A biped from URDF text that carries a ``<bipedknee>`` element (no xacro runs).

        This is how a gait file's recorded description is rebuilt: URDF is data, parsed by
        Pinocchio and by bipedknee's own reader, never rendered.

        Args:
            urdf: The URDF text.
            name: Robot name (default: the URDF's ``<robot name>``).

        Raises:
            DescriptionError: The text is not a bipedknee URDF.
            UnphysicalDescription: A mass, inertia, origin or limit no physical robot has, or a
                value urdfdom would not read (the error names the link or joint and the value).
            AssemblyError: A loop does not close at its declared reference.
        """
        from .description import parse_semantics

        if not isinstance(urdf, str):
            raise InvalidInput("urdf", urdf, "URDF text (a str)")
        return cls(parse_semantics(urdf, name=name))

    # ------------------------------------------------------------------ names and frames
    def frame_id(self, name: str) -> int:
        """Index of a frame of the Pinocchio model.

        Raises:
            FrameNotFound: No frame has that name (the error lists the valid ones).
        """
        if name not in self._frame_ids:
            if not self.model.existFrame(name):
                raise FrameNotFound(name, sorted({f.name for f in self.model.frames}))
            ids = [i for i, f in enumerate(self.model.frames) if f.name == name]
            types = {i: self.model.frames[i].type for i in ids}
            preferred = [i for i in ids if types[i] in (pin.FrameType.OP_FRAME, pin.FrameType.BODY)]
            self._frame_ids[name] = (preferred or ids)[0]
        return self._frame_ids[name]

    @property
    def point_names(self) -> tuple[str, ...]:
        """Named points of :meth:`points`: feet, knee points, hip, trunk top."""
        legs = self.description.legs
        names = [self.description.hip, self.description.trunk_top]
        for side in ("left", "right"):
            names += [legs[side].foot, f"{side}_knee_point"]
        return tuple(n for n in names if self.model.existFrame(n))

    def joint_index(self, joint: str) -> int:
        """Index in ``X`` of a one-dof joint of the tree."""
        if not self.model.existJointName(joint):
            raise FrameNotFound(joint, list(self.model.names))
        return self.model.joints[self.model.getJointId(joint)].idx_q

    def stance_legs(self, stance: str) -> tuple[str, str]:
        """(stance side, swing side) for a stance leg name."""
        if stance not in _OTHER:
            raise InvalidInput("stance", stance, "'left' or 'right'")
        return stance, _OTHER[stance]

    # ------------------------------------------------------------------ coordinate maps
    def theta_rows(self, stance: str = "left") -> np.ndarray:
        """Matrix E with ``Theta = E @ X`` (5 x nx)."""
        s, o = self.stance_legs(stance)
        legs, a = self.description.legs, self._angle_rows
        trunk = a[self.description.trunk]
        return np.array(
            [
                a[legs[s].shin] - a[legs[s].thigh],
                trunk - a[legs[s].thigh],
                trunk - a[legs[o].thigh],
                a[legs[o].shin] - a[legs[o].thigh],
                a[legs[s].shin],
            ]
        )

    def bar_rows(self, stance: str = "left") -> np.ndarray:
        """Rows of the absolute bar angles (q_g11, q_g12, q_g21, q_g22) of eq. (6) (4 x nx)."""
        if not self.is_closed_loop:
            return np.zeros((0, self.nx))
        rows = []
        for side in self.stance_legs(stance):
            closure = self._closure_of(side)
            bar_b = self.model.frames[self.frame_id(closure.frame1)].parentJoint
            rows.append(self._joint_angle_row(bar_b))
            rows.append(
                self._joint_angle_row(
                    self.model.getJointId(self.description.legs[side].knee_actuator)
                )
            )
        return np.array(rows)

    def actuator_rows(self, stance: str = "left") -> np.ndarray:
        """Matrix S with actuated angles ``(alpha1|theta1, theta2, theta3, alpha2|theta4) = S @ X``
        (for four-bar knees alpha1 and alpha2 of eqs. (7)-(9))."""
        s, o = self.stance_legs(stance)
        E = self.theta_rows(stance)
        legs = self.description.legs
        knee = [self._actuator_row(legs[side].knee_actuator) for side in (s, o)]
        return np.array([knee[0], E[1], E[2], knee[1]])

    def absolute_angles(self, x: np.ndarray) -> dict[str, float]:
        """Absolute angle of every link used by the seed's coordinates [rad]."""
        return {link: float(row @ x) for link, row in self._angle_rows.items()}

    # ------------------------------------------------------------------ reductions
    def reduction(self, phase: str = "single_support", stance: str = "left") -> Reduction:
        """The constrained reduction of a phase.

        Args:
            phase: ``"single_support"`` (stance foot pinned, loops closed, Theta), ``"tree"`` (stance
                foot pinned, loops open, the 9 coordinates of eq. 6) or ``"free"`` (loops closed,
                base free: ``(Theta, x_h, z_h)`` as in eq. 3).
            stance: Stance leg.
        """
        key = (phase, stance)
        if key not in self._reductions:
            self._reductions[key] = self._build_reduction(phase, stance)
        return self._reductions[key]

    def _build_reduction(self, phase: str, stance: str) -> Reduction:
        s, _ = self.stance_legs(stance)
        E = self.theta_rows(stance)
        foot = Constraint(f"{s}_foot_pin", self.frame_id(self.description.legs[s].foot), None)
        loops = [
            Constraint(c.name, self.frame_id(c.frame1), self.frame_id(c.frame2))
            for c in self.description.closures
        ]
        if phase == "single_support":
            return Reduction(self, E, [foot, *loops], THETA_NAMES, stance)
        if phase == "tree":
            names = THETA_NAMES + ("q_g11", "q_g12", "q_g21", "q_g22")[: 2 * len(loops)]
            return Reduction(self, np.vstack([E, self.bar_rows(stance)]), [foot], names, stance)
        if phase == "free":
            rows = np.zeros((2, self.nx))
            rows[0, 0] = rows[1, 1] = 1.0
            return Reduction(
                self, np.vstack([E, rows]), loops, THETA_NAMES + ("x_h", "z_h"), stance
            )
        raise InvalidInput("phase", phase, "'single_support', 'tree' or 'free'")

    # ------------------------------------------------------------------ single-support API
    def state(self, theta, dtheta=None, ddtheta=None, stance: str = "left") -> SupportState:
        """Every single-support quantity at one state, computed once (see :class:`SupportState`).

        Args:
            theta: Theta [rad], shape (5,).
            dtheta: Its rate [rad/s] (zeros by default).
            ddtheta: Its second derivative [rad/s^2] (zeros by default).
            stance: Stance leg.
        """
        return self.reduction("single_support", stance).state(theta, dtheta, ddtheta)

    def configuration(self, theta, stance: str = "left") -> np.ndarray:
        """Tree coordinates X of a single-support configuration (loops solved) [m, rad]."""
        return self.reduction("single_support", stance).solve(theta)

    def mass_matrix(self, theta, stance: str = "left") -> np.ndarray:
        """Inertia matrix A(Theta_a) of eq. (1), 5 x 5 [kg m^2]."""
        return self.state(theta, stance=stance).mass_matrix

    def coriolis_matrix(self, theta, dtheta, stance: str = "left") -> np.ndarray:
        """Coriolis and centrifugal matrix C(Theta, dTheta) of eq. (1), with dA/dt - 2C skew."""
        return self.state(theta, dtheta, stance=stance).coriolis_matrix()

    def gravity_vector(self, theta, stance: str = "left") -> np.ndarray:
        """Gravity forces G(Theta) of eq. (1) [N m]."""
        return self.state(theta, stance=stance).gravity

    def torque_map(self, theta, stance: str = "left") -> np.ndarray:
        """D_Gamma of eq. (1): generalised forces per actuator torque, 5 x 4 (constant for revolute
        knees; for four-bar knees reduced from eq. (10) through the loop closures)."""
        return self.state(theta, stance=stance).torque_map

    def inverse_dynamics(self, theta, dtheta, ddtheta, stance: str = "left") -> np.ndarray:
        """Generalised forces Q = A ddTheta + C dTheta + G of eq. (1) that realise a motion, (5,)
        [N m]."""
        return self.state(theta, dtheta, ddtheta, stance=stance).generalized_forces

    def actuator_torques(
        self, theta, dtheta, ddtheta, stance: str = "left"
    ) -> tuple[np.ndarray, float]:
        """Motor torques Gamma that realise a motion, and the unactuated residual.

        Returns:
            ``(Gamma [N m] shape (4,), residual)`` where the residual is the generalised force on q1
            that the motors cannot produce (zero along a feasible single-support motion).
        """
        return self.state(theta, dtheta, ddtheta, stance=stance).actuator_torques()

    def forward_dynamics(self, theta, dtheta, torques, stance: str = "left") -> np.ndarray:
        """ddTheta under motor torques Gamma (4 values [N m]) in single support [rad/s^2]: eq. (1),
        for four-bar knees eq. (6) on the tree with its loops closed."""
        torques = as_vector(torques, 4, "torques")
        return self.state(theta, dtheta, stance=stance).forward_dynamics(torques)

    def dynamics_derivatives(self, theta, dtheta, torques, stance: str = "left"):
        """ddTheta = f(Theta, dTheta, Gamma) in single support and its analytical derivatives.

        From Pinocchio's RNEA and kinematics derivatives, mapped through the reduction to Theta
        and the loop closures (:mod:`bipedknee.model.derivatives`).

        Args:
            theta: Theta [rad], (5,).
            dtheta: dTheta [rad/s], (5,).
            torques: Motor torques Gamma [N m], (4,).
            stance: Stance leg.

        Returns:
            A :class:`~bipedknee.model.derivatives.DynamicsDerivatives`.
        """
        return self.derivative_evaluator(stance).forward_dynamics(theta, dtheta, torques)

    def derivative_evaluator(self, stance: str = "left"):
        """The :class:`~bipedknee.model.derivatives.DerivativeEvaluator` of a stance leg (path
        quantities and the impact with their derivatives), made once."""
        from .derivatives import DerivativeEvaluator

        self.stance_legs(stance)
        cache = self.__dict__.setdefault("_derivative_evaluators", {})
        if stance not in cache:
            cache[stance] = DerivativeEvaluator(self, stance)
        return cache[stance]

    def center_of_mass(self, theta, dtheta=None, ddtheta=None, stance: str = "left"):
        """CoM position, velocity and acceleration (x, z) [m, m/s, m/s^2]."""
        st = self.state(theta, dtheta, ddtheta, stance=stance)
        return st.com, st.com_velocity, st.com_acceleration

    def points(self, theta, stance: str = "left") -> dict[str, np.ndarray]:
        """Positions (x, z) of the named points (feet, knee points, hip, trunk top) [m]."""
        return self.state(theta, stance=stance).points()

    def swing_foot(self, theta, dtheta=None, stance: str = "left"):
        """Swing-foot position (x, z) [m], velocity [m/s] and Jacobian J_R2 (2 x 5)."""
        st = self.state(theta, dtheta, stance=stance)
        jac = st.point_jacobian(self.description.legs[_OTHER[stance]].foot)
        return st.point(self.description.legs[_OTHER[stance]].foot), jac @ st.dtheta, jac

    def angular_momentum(self, theta, dtheta, stance: str = "left") -> float:
        """Angular momentum sigma about the stance foot, counterclockwise positive [kg m^2/s]
        (``sigma = f(q1) dq1`` along a path, eq. (14))."""
        return self.state(theta, dtheta, stance=stance).angular_momentum

    def kinetic_energy(self, theta, dtheta, stance: str = "left") -> float:
        """Kinetic energy [J]."""
        return self.state(theta, dtheta, stance=stance).kinetic_energy

    def potential_energy(self, theta, stance: str = "left") -> float:
        """Potential energy m g z_G, zero at the stance-foot height [J]."""
        return self.state(theta, stance=stance).potential_energy

    def ground_reaction(self, theta, dtheta, ddtheta, stance: str = "left") -> np.ndarray:
        """Ground reaction R1 = m (a_G + g) on the stance foot of eq. (2), (Rx, Rz) [N]."""
        return self.state(theta, dtheta, ddtheta, stance=stance).ground_reaction

    def joint_limits(self) -> JointLimits:
        """Joint stops on (theta1, theta2, theta3, theta4) [rad] from the description."""
        legs = self.description.legs
        hip = self.model.upperPositionLimit[self.joint_index(_hip_joint(self, "left"))]
        return JointLimits(
            lower=np.array([legs["left"].knee_lower, -hip, -hip, legs["right"].knee_lower]),
            upper=np.array([legs["left"].knee_upper, hip, hip, legs["right"].knee_upper]),
        )

    # ------------------------------------------------------------------ four-bar (eq. 6)
    def tree_coordinates(self, theta, dtheta=None, ddtheta=None, stance: str = "left"):
        """The seed's 9 tree coordinates of eq. (6) (Theta and the bar angles q_g) and their rates.

        For a revolute-knee robot this is Theta itself.
        """
        st = self.state(theta, dtheta, ddtheta, stance=stance)
        rows = np.vstack([self.theta_rows(stance), self.bar_rows(stance)])
        return rows @ st.x, rows @ st.dx, rows @ st.ddx

    # ------------------------------------------------------------------ Pinocchio habits
    @functools.cached_property
    def visual_model(self) -> pin.GeometryModel:
        """Pinocchio geometry model of the URDF's ``<visual>`` elements, on :attr:`model`.

        Built with ``pin.buildGeomFromUrdfString`` from the URDF primitives (boxes, cylinders,
        spheres; no mesh files), URDF colours kept. Built once and shared: copy it
        (``.copy()``) before changing it.
        """
        return self._geometry_model(pin.GeometryType.VISUAL)

    @functools.cached_property
    def collision_model(self) -> pin.GeometryModel:
        """Pinocchio geometry model of the URDF's ``<collision>`` elements, on :attr:`model`.

        The shipped descriptions declare no ``<collision>`` element (the study needs no
        collision checking: the feet are points and the clearance is a constraint); for them,
        and for any description without one, the visual primitives stand in, as
        ``pin.buildGeomFromUrdfString`` would read them as collisions.
        """
        collision = self._geometry_model(pin.GeometryType.COLLISION)
        if collision.ngeoms == 0:
            collision = self.visual_model.copy()
        return collision

    def _geometry_model(self, kind: pin.GeometryType) -> pin.GeometryModel:
        try:
            return pin.buildGeomFromUrdfString(self.model, self.description.urdf, kind)
        except Exception as exc:  # Pinocchio raises bare ValueError/RuntimeError
            raise DescriptionError(
                f"Pinocchio cannot build the {kind.name.lower()} geometries: {exc}",
                self.description.source,
            ) from exc

    def neutral(self) -> np.ndarray:
        """Tree coordinates X of standing straight: ``Theta = 0``, loops closed [m, rad].

        Every link upright, the left (stance) foot at the origin, both feet on the ground, the
        hip at the height of the straight leg (shin plus thigh, plus the four-bar's offset
        ``l_e`` between its knee points: 0.998 m for both shipped robots). This is
        ``configuration(np.zeros(5))``; it differs from ``pin.neutral(model)``, which puts the
        hip (the base) at the origin and leaves the four-bar loops open.
        """
        return self.configuration(np.zeros(5))

    @property
    def q0(self) -> np.ndarray:
        """The neutral configuration :meth:`neutral` (a new array each time) [m, rad]."""
        return self.neutral()

    def robot_wrapper(self):
        """A ``pinocchio.RobotWrapper`` of this biped: :attr:`model`, :attr:`collision_model`,
        :attr:`visual_model`, with ``q0`` the neutral configuration :meth:`neutral`.

        The wrapper shares the models (not :attr:`data`: it creates its own), so its
        visualizers and algorithms see the same robot. The four-bar loops are not part of it:
        close them with :meth:`configuration` (or the reductions) before displaying.
        """
        from pinocchio.robot_wrapper import RobotWrapper

        wrapper = RobotWrapper(self.model, self.collision_model, self.visual_model)
        wrapper.q0 = self.neutral()
        return wrapper

    # ------------------------------------------------------------------ helpers
    def _angle_links(self) -> list[str]:
        d = self.description
        links = [d.trunk]
        for side in ("left", "right"):
            links += [d.legs[side].thigh, d.legs[side].shin]
        return links

    def _closure_of(self, side: str):
        for closure in self.description.closures:
            if closure.name.startswith(side):
                return closure
        raise DescriptionError(f"no loop closure for the {side} leg", self.description.source)

    def _joint_sign(self, joint_id: int) -> float:
        joint = self.model.joints[joint_id]
        name = joint.shortname()
        if name == "JointModelRevoluteUnaligned":
            axis = np.asarray(joint.extract().axis).ravel()
            if abs(abs(axis[1]) - 1.0) > 1e-9:
                raise DescriptionError(
                    f"joint {self.model.names[joint_id]} is not sagittal (axis {axis})"
                )
            return -float(np.sign(axis[1]))
        if name == "JointModelRY":
            return -1.0
        if name in ("JointModelPX", "JointModelPZ"):
            return 0.0
        raise DescriptionError(
            f"joint {self.model.names[joint_id]} of type {name} is not a planar revolute joint",
            self.description.source,
        )

    def _joint_angle_row(self, joint_id: int) -> np.ndarray:
        row = np.zeros(self.nx)
        for j in self.model.supports[joint_id]:
            if j == 0:
                continue
            row[self.model.joints[j].idx_q] = self._joint_sign(j)
        return row

    def _absolute_angle_row(self, link: str) -> np.ndarray:
        if not self.model.existBodyName(link):
            raise FrameNotFound(
                link, [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
            )
        return self._joint_angle_row(self.model.frames[self.model.getBodyId(link)].parentJoint)

    def _actuator_row(self, joint: str) -> np.ndarray:
        row = np.zeros(self.nx)
        jid = self.model.getJointId(joint)
        if jid >= self.model.njoints:
            raise FrameNotFound(joint, list(self.model.names))
        row[self.model.joints[jid].idx_q] = self._joint_sign(jid)
        return row

    def _check_planar(self) -> None:
        for jid in range(4, self.model.njoints):
            self._joint_sign(jid)
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.zeros(self.model.nq))
        for frame in self.model.frames:
            rotation = data.oMf[self.model.getFrameId(frame.name, frame.type)].rotation
            if not np.allclose(rotation, np.eye(3), atol=1e-9):
                raise DescriptionError(
                    f"frame {frame.name} is rotated at the zero configuration; bipedknee needs every "
                    "link frame aligned with the world when all joint angles are zero",
                    self.description.source,
                )

    def _check_reference_closes(self) -> None:
        """Every loop closes at the reference (else the geometry does not assemble as declared)."""
        if not self.description.closures:
            return
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.x_reference)
        for closure in self.description.closures:
            a = data.oMf[self.frame_id(closure.frame1)].translation[[0, 2]]
            b = data.oMf[self.frame_id(closure.frame2)].translation[[0, 2]]
            gap = float(np.linalg.norm(a - b))
            if not gap <= REFERENCE_CLOSURE_TOLERANCE:
                raise AssemblyError(
                    f"loop {closure.name!r} does not close at the reference configuration its "
                    f"description declares (gap {gap * 1000:.3g} mm, tolerance "
                    f"{REFERENCE_CLOSURE_TOLERANCE * 1000:g} mm): the geometry does not assemble",
                    dict(closure.reference),
                    gap,
                )

    def _reference_configuration(self) -> np.ndarray:
        x = np.zeros(self.nx)
        for closure in self.description.closures:
            for joint, value in closure.reference.items():
                x[self.joint_index(joint)] = value
        return x

    def __repr__(self) -> str:
        kind = "four-bar knees" if self.is_closed_loop else "revolute knees"
        return f"Biped({self.name!r}, {kind}, mass={self.mass:.2f} kg, nx={self.nx})"


def _hip_joint(biped: Biped, side: str) -> str:
    thigh = biped.description.legs[side].thigh
    return biped.model.names[biped.model.frames[biped.model.getBodyId(thigh)].parentJoint]


def _mount_on_planar_base(tree: pin.Model, description: RobotDescription) -> pin.Model:
    """The tree on three separate planar base joints located at the hip frame.

    Separate joints, not a composite joint: Pinocchio 4.1 gets the Coriolis matrix of a composite
    root joint wrong.
    """
    base = pin.Model()
    jx = base.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
    jz = base.addJoint(jx, pin.JointModelPZ(), pin.SE3.Identity(), "base_z")
    axis = np.array([0.0, -1.0, 0.0])
    jp = base.addJoint(jz, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "base_pitch")
    base_frame = base.addFrame(pin.Frame("base", jp, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    if not tree.existFrame(description.hip):
        raise FrameNotFound(description.hip, [f.name for f in tree.frames])
    hip_in_tree = tree.frames[tree.getFrameId(description.hip)].placement
    if tree.frames[tree.getFrameId(description.hip)].parentJoint != 0:
        raise DescriptionError(
            "the hip frame must be fixed to the trunk (the URDF root)", description.source
        )
    return pin.appendModel(base, tree, base_frame, hip_in_tree.inverse())


def load_biped(robot: str | os.PathLike = "revolute", **arguments: Any) -> Biped:
    """Load a biped.

    A xacro file is a program: xacro evaluates the ``${...}`` expressions it holds, and that
    evaluator can be escaped to run any command. ``load_biped(path)`` renders the file you name,
    so only pass a xacro file you would run. Gait files never lead here with a path: they record
    a built-in name and its arguments, or the URDF text (see :meth:`bipedknee.Gait.load_robot`).
    Xacro *arguments* are safe: they stay literal.

    Args:
        robot: ``"revolute"`` (single-axis knees), ``"fourbar"`` (four-bar knees), or the path of a
            xacro/URDF file that carries a ``<bipedknee>`` element (see ``robots/README.md``).
        arguments: Xacro arguments of the description, e.g. ``shin_length=0.5`` [m]: Python or
            NumPy numbers (0-d arrays too) or their text, converted once here. ``knee_assembly``
            is +1 or -1, ``knee_lower < knee_upper`` [rad], lengths and masses are positive.

    Returns:
        The biped.

    Raises:
        InvalidInput: ``robot`` is not a name or path, or an argument has a wrong value.
        UnknownParameter: An argument the description does not declare.
        RobotNotFound: An unknown robot name.
        DescriptionError: The description cannot be built (e.g. a four-bar that cannot
            assemble at extension).
        UnphysicalDescription: A URDF (a file, or the xacro's output) with a mass, inertia,
            origin or limit no physical robot has, naming the link or joint and the value
            (:func:`bipedknee.model.urdf_check.check_urdf`).
        AssemblyError: A loop does not close at the description's reference configuration.

    Examples:
        >>> biped = load_biped("fourbar")
        >>> round(biped.mass, 2)
        66.51
    """
    name, path = resolve_source(robot)
    if path.suffix == ".xacro":
        arguments = check_arguments(name, path, arguments)
    biped = Biped(load_description(robot, **arguments))
    biped.user_arguments = dict(arguments)  # what reproduces this robot: load_biped(name, **these)
    return biped


#: Robots :func:`shared_biped` keeps per thread, least recently used first out (a design
#: search's workers see hundreds of robots; each Biped holds a few hundred kB).
MAX_SHARED_BIPEDS = 16

_SHARED = threading.local()


def shared_biped(robot: str | os.PathLike, arguments: Mapping[str, Any] | None = None) -> Biped:
    """A robot built once per thread and kept: what :func:`load_biped` gives, without
    reading, parsing and building it again on every call.

    ``optimize_gait("revolute", ...)`` and the study's workers call this, so that a gait by name
    costs what a gait by :class:`Biped` object costs once the robot is warm. A Biped holds
    Pinocchio data (scratch space), which threads must not share: each thread has its own. A
    user's xacro or URDF file is kept by its path, modification time and size (an edited file
    is read again; an edit of a file it includes is not seen); arguments that are not plain JSON values (NumPy arrays, NaN) are never
    kept: they give a new :func:`load_biped` each call, which checks them.

    Args:
        robot: A built-in robot name (``"revolute"``, ``"fourbar"``) or a path.
        arguments: Xacro arguments, as for :func:`load_biped`.

    Returns:
        The biped. Callers share it: do not change it.
    """
    arguments = dict(arguments or {})
    try:
        key = (robot, json.dumps(arguments, sort_keys=True, allow_nan=False))
    except (TypeError, ValueError):  # NumPy arrays, NaN: built each time (and checked there)
        return load_biped(robot, **arguments)
    if not (isinstance(robot, str) and robot in ROBOT_FILES):
        _, path = resolve_source(robot)
        try:
            stat = path.stat()
        except OSError:
            return load_biped(robot, **arguments)
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, key[1])
    cache = _SHARED.__dict__.setdefault("bipeds", OrderedDict())
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    biped = load_biped(robot, **arguments)
    cache[key] = biped
    while len(cache) > MAX_SHARED_BIPEDS:
        cache.popitem(last=False)
    return biped


def describe(biped: Biped) -> Mapping[str, Any]:
    """Summary of a biped's properties (used by the command line)."""
    st = biped.state(np.zeros(5))
    pts = st.points()
    return {
        "name": biped.name,
        "knees": "four-bar" if biped.is_closed_loop else "revolute",
        "mass_kg": biped.mass,
        "standing_height_m": float(pts[biped.description.trunk_top][1]),
        "hip_height_m": float(pts[biped.description.hip][1]),
        "com_height_m": float(st.com[1]),
        "tree_coordinates": biped.nx,
        "loop_closures": [c.name for c in biped.description.closures],
    }
