"""The gait problem of the seed's section IV, built apart from its solution with SciPy.

Free parameters (the seed's reduction of its boundary parameters):

* the final configuration, through the step length ``d``, the knee angles ``theta1``, ``theta4``
  and the trunk angle ``q5`` at impact; the inverse geometric model puts the swing foot on the
  ground at ``(d, 0)``, which fixes ``q1`` and the hip angles;
* the final slopes ``d theta_j / d q1`` (j = 1..4).

The impact and the leg exchange then give the initial configuration and slopes (eqs. 4-5), so the
gait is cyclic by construction, and the periodic orbit has ``sigma-^2 = Phi_end / (1 - delta^2)``.
With the step length fixed by the user, ``d`` leaves the parameters.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .exceptions import BipedKneeError, InvalidInput
from .fastpath import FastSingleSupport
from .impact import impact, impulsive_response
from .model import LEG_EXCHANGE, Biped
from .options import GaitOptions
from .reduction import PathProfile, path_profile
from .trajectory import VirtualConstraints
from .validation import as_positive
from .zero_dynamics import (
    ZeroDynamics,
    integrate,
    integrate_abs,
    interpolation_matrix,
    q1_grid,
    zero_dynamics,
)

#: Names of the free parameters (``step_length`` is dropped when it is fixed).
PARAMETER_NAMES = (
    "step_length",
    "theta1_end",
    "theta4_end",
    "q5_end",
    "slope1_end",
    "slope2_end",
    "slope3_end",
    "slope4_end",
)


@dataclass(frozen=True)
class ConstraintSpec:
    """One group of constraints ``g >= 0`` (or ``g = 0``).

    Attributes:
        name: Group name.
        unit: Unit of the margins.
        scale: Normalisation of the margins in the optimiser and in ``max_violation``.
        kind: ``"ineq"`` or ``"eq"``.
        doc: What the constraint expresses (equation of the seed).
    """

    name: str
    unit: str
    scale: float
    kind: str = "ineq"
    doc: str = ""


@dataclass
class StepEvaluation:
    """Everything computed for one parameter vector (see :meth:`GaitProblem.evaluate`)."""

    parameters: np.ndarray
    ok: bool
    reason: str = ""
    cost: float = np.nan
    step_length: float = np.nan
    period: float = np.nan
    speed: float = np.nan
    delta: float = np.nan
    theta_end: np.ndarray | None = None
    theta_start: np.ndarray | None = None
    virtual_constraints: VirtualConstraints | None = None
    post_impact_rate: np.ndarray | None = None
    q1_rate_end: float = np.nan
    profile: PathProfile | None = None
    zero_dynamics: ZeroDynamics | None = None
    theta: np.ndarray | None = None
    dtheta: np.ndarray | None = None
    ddtheta: np.ndarray | None = None
    torques: np.ndarray | None = None
    actuated_velocity: np.ndarray | None = None
    ground_reaction: np.ndarray | None = None
    energies: np.ndarray | None = None
    impulse: np.ndarray | None = None
    rear_foot_velocity: np.ndarray | None = None
    landing_velocity: np.ndarray | None = None
    margins: dict[str, np.ndarray] = field(default_factory=dict)


class GaitProblem:
    """The parametric optimisation problem of one robot at one walking speed.

    Args:
        biped: The robot.
        speed: Walking speed [m/s].
        options: Gait options.
        stance: Stance leg of the seed's coordinates.
        fast: Use :class:`~bipedknee.fastpath.FastSingleSupport` (explicit kinematics); ``False``
            uses the Newton-based reference implementation (slower, for cross-checks).
    """

    def __init__(
        self,
        biped: Biped,
        speed: float,
        options: GaitOptions | None = None,
        stance: str = "left",
        fast: bool = True,
    ):
        if not isinstance(biped, Biped):
            raise InvalidInput("robot", biped, "a Biped (see bipedknee.load_biped)")
        self.biped = biped
        self.speed = as_positive(speed, "speed")
        self.options = options or GaitOptions()
        self.stance = stance
        self.swing = biped.stance_legs(stance)[1]
        self.limits = biped.joint_limits()
        hip = self.options.hip_range
        self.lower = np.array([self.limits.lower[0], -hip, -hip, self.limits.lower[3]])
        self.upper = np.array([self.limits.upper[0], hip, hip, self.limits.upper[3]])
        self.reduction = biped.reduction("single_support", stance)
        self.fast = FastSingleSupport(biped, stance) if fast else None
        self.swing_foot_frame = biped.frame_id(biped.description.legs[self.swing].foot)
        m, g = biped.mass, biped.gravity
        self.weight = m * g
        self.fixed_step = self.options.step_length
        self.parameter_names = tuple(
            n for n in PARAMETER_NAMES if not (n == "step_length" and self.fixed_step is not None)
        )
        self.specs = OrderedDict(
            (s.name, s)
            for s in [
                ConstraintSpec("step_angle", "rad", 0.1, doc="q1 decreases over the step"),
                ConstraintSpec("post_impact_rate", "1", 0.1, doc="dq1 < 0 after impact"),
                ConstraintSpec("f_positive", "kg m^2", 10.0, doc="f(q1) > 0, eq. (32)"),
                ConstraintSpec("q1_rate", "(kg m^2/s)^2", 2500.0, doc="dq1 exists, eq. (31)"),
                ConstraintSpec("friction", "N", self.weight, doc="friction cone, eq. (33)"),
                ConstraintSpec("impulse_friction", "N s", 10.0, doc="impulse cone, eq. (34)"),
                ConstraintSpec("clearance", "m", 0.01, doc="swing foot above eq. (35)"),
                ConstraintSpec("rear_foot_liftoff", "m/s", 0.1, doc="rear foot lifts off"),
                ConstraintSpec(
                    "landing_velocity",
                    "m/s",
                    0.1,
                    doc="swing foot strikes the ground (transversal impact)",
                ),
                ConstraintSpec("joint_limits", "rad", 0.1, doc="joint stops"),
                ConstraintSpec(
                    "motor_template",
                    "N m",
                    self.options.motor.stall_torque,
                    doc="torque-speed template",
                ),
                ConstraintSpec("max_delta", "1", 0.1, doc="optional delta bound"),
                ConstraintSpec("speed", "m/s", 0.1, kind="eq", doc="d / T = speed"),
            ]
            if not (s.name == "max_delta" and self.options.max_delta is None)
        )
        self._cache: OrderedDict[bytes, StepEvaluation] = OrderedDict()
        self._jac_cache: dict[bytes, tuple] = {}
        self._geometry_cache: dict[bytes, Any] = {}
        self.evaluations = 0

    # ------------------------------------------------------------------ parameters
    @property
    def size(self) -> int:
        """Number of free parameters."""
        return len(self.parameter_names)

    def bounds(self) -> list[tuple[float, float]]:
        """Box bounds of the parameters."""
        b = {
            "step_length": (0.1, 1.2),
            "theta1_end": (self.lower[0], self.upper[0]),
            "theta4_end": (self.lower[3], self.upper[3]),
            "q5_end": (-0.6, 0.6),
        }
        return [b.get(n, (-15.0, 15.0)) for n in self.parameter_names]

    def initial_guess(self, variant: int = 0) -> np.ndarray:
        """A starting point that works for both robots over 0.4-1.4 m/s.

        Read off optima of both robots found from cruder starts (robots/README.md, "initial
        guess"): short steps of about 0.4 m, a flexed stance knee and a nearly straight swing knee
        at impact, a trunk leaning forward more at higher speed, and the swing leg still
        extending when it lands. ``variant`` > 0 gives deterministic perturbations for restarts.
        """
        v = self.speed
        d = (
            self.fixed_step
            if self.fixed_step is not None
            else float(np.clip(0.3 + 0.1 * v, 0.3, 0.45))
        )
        knee_upper = min(self.upper[0], self.upper[3])
        values = {
            "step_length": d,
            "theta1_end": min(-0.18, knee_upper - 0.05),
            "theta4_end": min(-0.04, knee_upper - 0.02),
            "q5_end": -0.02 - 0.12 * v,
            "slope1_end": -0.45,
            "slope2_end": -2.3,
            "slope3_end": -3.0,
            "slope4_end": -6.4,
        }
        p = np.array([values[n] for n in self.parameter_names])
        if variant:
            rng = np.random.default_rng(1000 + variant)
            scale = np.array(
                [
                    0.04 if n == "step_length" else 0.05 if not n.startswith("slope") else 0.5
                    for n in self.parameter_names
                ]
            )
            p = p + scale * rng.standard_normal(p.size)
        lo, hi = np.array(self.bounds()).T
        return np.clip(p, lo + 1e-6, hi - 1e-6)

    def unpack(self, p: np.ndarray) -> tuple[float, np.ndarray, float, np.ndarray]:
        """(step length [m], (theta1, theta4) at impact [rad], q5 at impact [rad], slopes (4,))."""
        values = dict(zip(self.parameter_names, p))
        d = self.fixed_step if self.fixed_step is not None else values["step_length"]
        slopes = np.array([values[f"slope{j}_end"] for j in range(1, 5)])
        return (
            float(d),
            np.array([values["theta1_end"], values["theta4_end"]]),
            float(values["q5_end"]),
            slopes,
        )

    # ------------------------------------------------------------------ geometry
    def leg_shape(self, knee: float) -> tuple[float, float]:
        """Foot-to-hip distance L [m] and its angle psi from the shin axis [rad] at a knee angle."""
        theta = np.array([knee, 0.0, 0.0, 0.0, 0.0])
        if self.fast is not None:
            hip = self.fast.hip_position(theta)
        else:
            hip = self.biped.state(theta, stance=self.stance).point(self.biped.description.hip)
        return float(np.hypot(*hip)), float(np.arctan2(-hip[0], hip[1]))

    def final_configuration(self, d: float, knees: np.ndarray, q5: float) -> np.ndarray:
        """Inverse geometric model: Theta at impact with the swing foot at (d, 0).

        Raises:
            InvalidInput: The legs cannot reach both feet (d outside [|L1 - L4|, L1 + L4]).
        """
        key = np.array([d, knees[0], knees[1], q5]).tobytes()
        if key not in self._geometry_cache:
            self._remember(key, self._final_configuration(d, knees, q5))
        return self._geometry_cache[key].copy()

    def _final_configuration(self, d: float, knees: np.ndarray, q5: float) -> np.ndarray:
        L1, psi1 = self.leg_shape(knees[0])
        L4, psi4 = self.leg_shape(knees[1])
        if not abs(L1 - L4) < d < L1 + L4:
            raise InvalidInput(
                "step_length", d, f"a length in ({abs(L1 - L4):.3f}, {L1 + L4:.3f}) m"
            )
        hx = (L1**2 - L4**2 + d**2) / (2 * d)
        hz = np.sqrt(L1**2 - hx**2)
        q1 = np.arctan2(-hx, hz) - psi1
        q4 = np.arctan2(-(hx - d), hz) - psi4
        q2, q3 = q1 - knees[0], q4 - knees[1]
        return np.array([knees[0], q5 - q2, q5 - q3, knees[1], q1])

    def clearance_floor(self, x: np.ndarray, d: float) -> np.ndarray:
        """Lowest allowed swing-foot height at horizontal position x (eq. 35) [m].

        The quartic with ``z = 0`` and ``dz/dx = 0`` at both ends of the swing foot's travel, from
        the rear foot at ``-d`` to the landing point ``+d``, and ``z = h`` midway; zero outside.
        """
        h = self.options.clearance
        u = (x + d) / (2 * d)  # 0 at lift-off, 1 at landing
        z = 16.0 * h * u**2 * (1 - u) ** 2
        return np.where((u > 0) & (u < 1), z, 0.0)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, p, nodes: int | None = None) -> StepEvaluation:
        """Evaluate the step of a parameter vector: trajectory, zero dynamics, torques, margins.

        Never raises for a parameter vector inside the bounds: a step that cannot be built (no
        inverse geometric model, a loop that cannot assemble) gives ``ok=False`` with the reason
        and margins of -1 (scaled) on every constraint.
        """
        p = np.asarray(p, dtype=float)
        nodes = nodes or self.options.nodes
        key = p.tobytes() + bytes([nodes % 256])
        if key in self._cache:
            return self._cache[key]
        self.evaluations += 1
        try:
            ev = self._evaluate(p, nodes)
        except (BipedKneeError, np.linalg.LinAlgError, FloatingPointError) as exc:
            ev = StepEvaluation(parameters=p, ok=False, reason=f"{type(exc).__name__}: {exc}")
            ev.margins = self._failed_margins(nodes)
        self._cache[key] = ev
        if len(self._cache) > 64:
            self._cache.popitem(last=False)
        return ev

    def _evaluate(self, p: np.ndarray, nodes: int) -> StepEvaluation:
        biped, opt = self.biped, self.options
        m, g, mu = biped.mass, biped.gravity, opt.friction_coefficient
        d, knees, q5, slope_end = self.unpack(p)
        theta_end = self.final_configuration(d, knees, q5)
        dtheta_unit = -np.append(slope_end, 1.0)  # dq1 = -1 rad/s just before impact
        impulse_unit, dxe_plus, rear_unit, landing_unit = self.impact(theta_end, dtheta_unit)
        theta_start = LEG_EXCHANGE @ theta_end
        w = LEG_EXCHANGE @ dxe_plus[:5]
        rate_ratio = -w[4]  # dq1+ / dq1- (> 0 for q1 to keep decreasing)
        safe_rate = rate_ratio if abs(rate_ratio) > 1e-6 else 1e-6
        slope_start = w[:4] / w[4] if abs(w[4]) > 1e-9 else np.zeros(4)
        q1s, q1e = float(theta_start[4]), float(theta_end[4])
        ev = StepEvaluation(
            parameters=p,
            ok=True,
            step_length=d,
            theta_end=theta_end,
            theta_start=theta_start,
            post_impact_rate=w,
        )
        if not q1s - q1e > 1e-3:
            ev.ok, ev.reason = False, f"q1 does not decrease over the step ({q1s:.3f} -> {q1e:.3f})"
            ev.margins = self._failed_margins(nodes)
            ev.margins["step_angle"] = np.array([q1s - q1e - opt.min_step_angle])
            return ev
        vc = VirtualConstraints.from_boundary(
            q1s, q1e, theta_start[:4], slope_start, theta_end[:4], slope_end
        )
        q1 = q1_grid(q1s, q1e, nodes)
        th, d1, d2 = vc.full(q1)
        if self.fast is not None:
            prof = self.fast.profile(th, d1, d2)
        else:
            prof = path_profile(self.reduction, th, d1, d2, self.swing_foot_frame)
        f = prof.q1_force[:, 4]
        f_end, f_start = f[-1], f[0]
        delta = float(f_start * w[4] / (f_end * dtheta_unit[4])) if abs(f_end) > 1e-9 else np.inf
        if not np.isfinite(delta):
            ev.ok, ev.reason = False, "f(q1_end) = 0: the impact ratio delta is undefined"
            ev.margins = self._failed_margins(nodes)
            return ev
        zd = zero_dynamics(prof, q1, delta, m, g)
        # finite surrogates where the orbit does not exist, so that margins stay finite
        f_safe = np.where(f > 1e-3, f, 1e-3)
        sigma_sq = zd.sigma_squared
        dq1 = -np.sqrt(np.maximum(sigma_sq, 1e-6)) / f_safe
        ddq1 = -(prof.q2_force[:, 4] * dq1**2 + prof.gravity[:, 4]) / f_safe
        Q = prof.q1_force * ddq1[:, None] + prof.q2_force * dq1[:, None] ** 2 + prof.gravity
        torques = np.linalg.solve(prof.torque_map[:, :4, :], Q[:, :4, None])[:, :, 0]
        alpha_rate = prof.actuated_slope * dq1[:, None]
        reaction = m * (prof.com1 * ddq1[:, None] + prof.com2 * dq1[:, None] ** 2)
        reaction[:, 1] += m * g
        energies = integrate_abs(torques * prof.actuated_slope, q1s, q1e)
        period = float(integrate(1.0 / np.abs(dq1), q1s, q1e))
        q1_rate_end = float(dq1[-1])
        impulse = impulse_unit * abs(q1_rate_end)
        rear_velocity = rear_unit * abs(q1_rate_end)
        landing_velocity = landing_unit * abs(q1_rate_end)
        ev.cost = float(energies.sum() / d)
        ev.period, ev.speed, ev.delta = period, d / period, delta
        ev.virtual_constraints, ev.q1_rate_end = vc, q1_rate_end
        ev.profile, ev.zero_dynamics = prof, zd
        ev.theta = th
        ev.dtheta = d1 * dq1[:, None]
        ev.ddtheta = d1 * ddq1[:, None] + d2 * dq1[:, None] ** 2
        ev.torques, ev.actuated_velocity, ev.ground_reaction = torques, alpha_rate, reaction
        ev.energies, ev.impulse, ev.rear_foot_velocity = energies, impulse, rear_velocity
        ev.landing_velocity = landing_velocity
        if not zd.exists:
            ev.ok, ev.reason = False, "no periodic orbit (sigma^2 <= 0 or f <= 0 somewhere)"
        # ---- margins (>= 0 satisfied), physical units, on a dense grid: every path quantity is
        # smooth in q1, so its interpolant through the nodes is spectrally accurate between them
        L = interpolation_matrix(nodes, self.dense_points(nodes))
        tq, fq, sq = L @ torques, L @ f, L @ sigma_sq
        aq, rq, footq = L @ alpha_rate, L @ reaction, L @ prof.swing_foot
        thq = vc.evaluate(q1e + 0.5 * (np.linspace(1.0, -1.0, L.shape[0]) + 1.0) * (q1s - q1e))[0]
        motor = opt.motor
        k = motor.stall_torque / motor.no_load_speed
        # |Gamma| + k |w| <= stall torque, |x - c| <= r and mu Rz >= |Rx| are written with abs():
        # the kinks lie where these constraints are far from active, so SLSQP is not disturbed
        template = (motor.stall_torque - np.abs(tq) - k * np.abs(aq)).ravel()
        centre, radius = 0.5 * (self.upper + self.lower), 0.5 * (self.upper - self.lower)
        margins = {
            "step_angle": np.array([q1s - q1e - opt.min_step_angle]),
            "post_impact_rate": np.array([safe_rate - 0.05]),
            "f_positive": fq - 0.1,
            "q1_rate": sq - (opt.min_q1_rate * np.maximum(fq, 1e-3)) ** 2,
            "friction": mu * rq[:, 1] - np.abs(rq[:, 0]),
            "impulse_friction": np.array(
                [mu * impulse[1] - impulse[0], mu * impulse[1] + impulse[0]]
            ),
            "clearance": footq[1:-1, 1] - self.clearance_floor(footq[1:-1, 0], d),
            "rear_foot_liftoff": np.array([rear_velocity[1] - 1e-3]),
            "landing_velocity": np.array([-landing_velocity[1] - opt.min_landing_speed]),
            "joint_limits": (radius - np.abs(thq - centre)).ravel(),
            "motor_template": template,
            "speed": np.array([d / period - self.speed]),
        }
        if "max_delta" in self.specs:
            margins["max_delta"] = np.array(
                [opt.max_delta - abs(delta) if np.isfinite(delta) else -1.0]
            )
        for name, values in margins.items():  # never hand NaN to the optimiser
            bad = ~np.isfinite(values)
            if bad.any():
                values[bad] = -self.specs[name].scale
                ev.ok, ev.reason = False, f"non-finite values in constraint {name}"
        ev.margins = margins
        return ev

    def impact(self, theta: np.ndarray, dtheta: np.ndarray):
        """Impact (eqs. 4-5): landing impulse, post-impact ``dX_e``, rear-foot velocity after and
        landing-foot velocity before the impact."""
        if self.fast is not None:
            A, J1, J2 = self._impact_matrices(theta)
            # single support: the stance foot is still, J_R1 dX_e = 0, and J_R1 is the identity on
            # the hip coordinates, so the hip velocity is -J_R1[:, :5] dTheta
            dxe = np.concatenate([dtheta, -J1[:, :5] @ dtheta])
            impulse, dxe_plus = impulsive_response(A, J2, dxe)
            return impulse, dxe_plus, J1 @ dxe_plus, J2 @ dxe

        res = impact(self.biped, theta, dtheta, stance=self.stance)
        swing = self.biped.swing_foot(theta, dtheta, stance=self.stance)[1]
        dxe_plus = np.concatenate([res.dtheta_plus, res.hip_velocity_plus])
        return res.impulse, dxe_plus, res.rear_foot_velocity, swing

    def _impact_matrices(self, theta: np.ndarray):
        """A_e, J_R1 and J_R2 at a configuration (cached: the finite differences over the slopes
        share the configuration)."""
        key = theta.tobytes()
        cached = self._geometry_cache.get(key)
        if cached is None:
            cached = self.fast.impact_matrices(theta)[:3]
            self._remember(key, cached)
        return cached

    def _remember(self, key: bytes, value) -> None:
        if len(self._geometry_cache) > 256:
            self._geometry_cache.clear()
        self._geometry_cache[key] = value

    @staticmethod
    def dense_points(nodes: int) -> int:
        """Number of equally spaced points where path constraints are checked."""
        return 2 * nodes + 1

    def _failed_margins(self, nodes: int) -> dict[str, np.ndarray]:
        m = self.dense_points(nodes)
        sizes = {
            "step_angle": 1,
            "post_impact_rate": 1,
            "f_positive": m,
            "q1_rate": m,
            "friction": m,
            "impulse_friction": 2,
            "clearance": m - 2,
            "rear_foot_liftoff": 1,
            "landing_velocity": 1,
            "joint_limits": 4 * m,
            "motor_template": 4 * m,
            "speed": 1,
            "max_delta": 1,
        }
        return {name: -spec.scale * np.ones(sizes[name]) for name, spec in self.specs.items()}

    # ------------------------------------------------------------------ scaled problem
    def objective(self, p) -> float:
        """Scaled objective C_W / (m g) (a failed step costs 10)."""
        ev = self.evaluate(p)
        return ev.cost / self.weight if np.isfinite(ev.cost) else 10.0

    def inequalities(self, p) -> np.ndarray:
        """Scaled inequality margins (>= 0 when satisfied)."""
        ev = self.evaluate(p)
        return np.concatenate(
            [ev.margins[n] / s.scale for n, s in self.specs.items() if s.kind == "ineq"]
        )

    def equalities(self, p) -> np.ndarray:
        """Scaled equality residuals."""
        ev = self.evaluate(p)
        return np.concatenate(
            [ev.margins[n] / s.scale for n, s in self.specs.items() if s.kind == "eq"]
        )

    def violation(self, p) -> float:
        """Largest scaled constraint violation at p."""
        ineq, eq = self.inequalities(p), self.equalities(p)
        return float(max(0.0, -ineq.min(initial=0.0), np.abs(eq).max(initial=0.0)))

    def _jacobians(self, p):
        p = np.asarray(p, dtype=float)
        key = p.tobytes()
        if key not in self._jac_cache:
            f0, g0, h0 = self.objective(p), self.inequalities(p), self.equalities(p)
            lo, hi = np.array(self.bounds()).T
            df, dg, dh = np.empty(p.size), np.empty((g0.size, p.size)), np.empty((h0.size, p.size))
            for i in range(p.size):
                step = 1e-6 * max(1.0, abs(p[i]))
                if p[i] + step > hi[i]:
                    step = -step
                q = p.copy()
                q[i] += step
                df[i] = (self.objective(q) - f0) / step
                dg[:, i] = (self.inequalities(q) - g0) / step
                dh[:, i] = (self.equalities(q) - h0) / step
            if len(self._jac_cache) > 8:
                self._jac_cache.clear()
            self._jac_cache[key] = (df, dg, dh)
        return self._jac_cache[key]

    def objective_gradient(self, p) -> np.ndarray:
        """Forward-difference gradient of :meth:`objective`."""
        return self._jacobians(p)[0]

    def inequality_jacobian(self, p) -> np.ndarray:
        """Forward-difference Jacobian of :meth:`inequalities`."""
        return self._jacobians(p)[1]

    def equality_jacobian(self, p) -> np.ndarray:
        """Forward-difference Jacobian of :meth:`equalities`."""
        return self._jacobians(p)[2]

    def describe(self) -> dict[str, Any]:
        """Summary of the problem (parameters, bounds, constraint groups)."""
        return {
            "robot": self.biped.name,
            "speed": self.speed,
            "parameters": list(self.parameter_names),
            "bounds": self.bounds(),
            "constraints": {
                n: {"unit": s.unit, "scale": s.scale, "type": s.kind, "doc": s.doc}
                for n, s in self.specs.items()
            },
        }
