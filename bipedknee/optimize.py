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
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from .exceptions import BipedKneeError, InvalidInput
from .impact import impact, impulsive_response
from .model import LEG_EXCHANGE, Biped
from .options import GaitOptions
from .reduction import PathProfile, path_profile
from .trajectory import VirtualConstraints, hermite_coefficients, polynomial_path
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
    scaled_inequalities: np.ndarray | None = None
    scaled_equalities: np.ndarray | None = None


class _Boundary(NamedTuple):
    """The boundary of one step, per unit pre-impact rate ``dq1- = -1 rad/s``."""

    parameters: np.ndarray
    step_length: float
    theta_end: np.ndarray
    theta_start: np.ndarray
    post_impact_rate: np.ndarray
    slope_start: np.ndarray
    slope_end: np.ndarray
    impulse: np.ndarray
    rear_foot_velocity: np.ndarray
    landing_velocity: np.ndarray


#: What a step that cannot be built raises (turned into a failed evaluation).
_ERRORS = (BipedKneeError, np.linalg.LinAlgError, FloatingPointError)


def _unchecked(cls, **values):
    """An instance of a frozen dataclass built without its ``__init__`` checks, for the views of
    one step into arrays that were built, and checked, for the whole batch."""
    out = object.__new__(cls)
    out.__dict__.update(values)
    return out


def _take(batch, b: int):
    """Step b of a frozen dataclass of arrays with a leading axis over steps."""
    return _unchecked(type(batch), **{name: value[b] for name, value in vars(batch).items()})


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
        self.fast = biped.fast_path(stance) if fast else None
        self.swing_foot_frame = biped.frame_id(biped.description.legs[self.swing].foot)
        m, g = biped.mass, biped.gravity
        self.weight = m * g
        #: C_W in the scaled objective is divided by 1 % of the weight: values of order 1-10 over
        #: the study's speeds, so that SLSQP's one tolerance (``options.tolerance``, its ftol)
        #: means the same on the objective and on the normalised constraints
        self.cost_scale = 0.01 * self.weight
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
        d, knees, q5, slopes = self.unpack_many(np.asarray(p, dtype=float)[None])
        return float(d[0]), knees[0], float(q5[0]), slopes[0]

    def unpack_many(self, P: np.ndarray):
        """:meth:`unpack` for the rows of P: arrays (B,), (B, 2), (B,), (B, 4)."""
        col = dict(zip(self.parameter_names, P.T))
        d = col["step_length"] if self.fixed_step is None else np.full(len(P), self.fixed_step)
        knees = np.stack([col["theta1_end"], col["theta4_end"]], axis=-1)
        slopes = np.stack([col[f"slope{j}_end"] for j in range(1, 5)], axis=-1)
        return d, knees, col["q5_end"], slopes

    # ------------------------------------------------------------------ geometry
    def leg_shape(self, knee: float) -> tuple[float, float]:
        """Foot-to-hip distance L [m] and its angle psi from the shin axis [rad] at a knee angle."""
        L, psi = self.leg_shapes(np.array([knee], dtype=float))
        return float(L[0]), float(psi[0])

    def leg_shapes(self, knees: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`leg_shape` at several knee angles (B,): arrays L (B,) [m], psi (B,) [rad]."""
        theta = np.zeros((knees.size, 5))
        theta[:, 0] = knees
        if self.fast is not None:
            hip = self.fast.hip_position(theta)
        else:
            point = self.biped.description.hip
            hip = np.array([self.biped.state(t, stance=self.stance).point(point) for t in theta])
        return np.hypot(hip[:, 0], hip[:, 1]), np.arctan2(-hip[:, 0], hip[:, 1])

    def final_configuration(self, d: float, knees: np.ndarray, q5: float) -> np.ndarray:
        """Inverse geometric model: Theta at impact with the swing foot at (d, 0).

        Raises:
            InvalidInput: The legs cannot reach both feet (d outside [|L1 - L4|, L1 + L4]).
        """
        d = np.array([d], dtype=float)
        theta, reach, (lo, hi) = self.final_configurations(d, np.reshape(knees, (1, 2)), [q5])
        if not reach[0]:
            raise InvalidInput("step_length", d[0], f"a length in ({lo[0]:.3f}, {hi[0]:.3f}) m")
        return theta[0]

    def final_configurations(self, d: np.ndarray, knees: np.ndarray, q5: np.ndarray):
        """:meth:`final_configuration` for several steps: ``(theta (B, 5), reachable (B,), (lower
        (B,), upper (B,)))``, where the step lengths d must lie in (lower, upper) [m]."""
        L, psi = self.leg_shapes(knees.ravel())
        L1, L4, psi1, psi4 = L[0::2], L[1::2], psi[0::2], psi[1::2]
        lower, upper = np.abs(L1 - L4), L1 + L4
        reach = (lower < d) & (d < upper)
        hx = (L1**2 - L4**2 + d**2) / (2 * d)
        hz = np.sqrt(np.maximum(L1**2 - hx**2, 0.0))
        q1 = np.arctan2(-hx, hz) - psi1
        q4 = np.arctan2(-(hx - d), hz) - psi4
        q2, q3 = q1 - knees[:, 0], q4 - knees[:, 1]
        theta = np.stack([knees[:, 0], q5 - q2, q5 - q3, knees[:, 1], q1], axis=-1)
        return theta, reach, (lower, upper)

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
        return self.evaluate_batch(np.asarray(p, dtype=float)[None], nodes)[0]

    def evaluate_batch(self, P, nodes: int | None = None) -> list[StepEvaluation]:
        """:meth:`evaluate` for several parameter vectors (rows of P) at once.

        The boundary of each step (inverse geometric model, impact) is computed one by one, the
        path of all steps together: one Pinocchio pass over all their nodes, and array
        operations over all steps. This is how the finite-difference Jacobians run.
        """
        P = np.atleast_2d(np.asarray(P, dtype=float))
        if P.ndim != 2 or P.shape[1] != self.size:
            raise InvalidInput(
                "parameters", P.shape, f"vectors of {self.size} values {self.parameter_names}"
            )
        nodes = nodes or self.options.nodes
        keys = [p.tobytes() + bytes([nodes % 256]) for p in P]
        out = [self._cache.get(k) for k in keys]
        todo = [i for i, ev in enumerate(out) if ev is None]
        if todo:
            self.evaluations += len(todo)
            for i, ev in zip(todo, self._evaluate_many(P[todo], nodes)):
                out[i] = self._cache[keys[i]] = ev
            while len(self._cache) > 128:
                self._cache.popitem(last=False)
        return out

    def _evaluate_many(self, P: np.ndarray, nodes: int) -> list[StepEvaluation]:
        starts = self._batched(self._boundaries, list(P), nodes)
        index = [i for i, s in enumerate(starts) if isinstance(s, _Boundary)]
        out = list(starts)
        evs = self._batched(self._along_path, [starts[i] for i in index], nodes)
        for i, ev in zip(index, evs):
            out[i] = ev
        return out

    def _batched(self, stage, items: list, nodes: int) -> list:
        """Run a stage on all steps at once; if one step spoils the batch (a knee leaving its map,
        a singular matrix), run it step by step, and a step that fails alone fails with the
        reason."""
        if not items:
            return []
        try:
            return stage(items, nodes)
        except _ERRORS as exc:
            if len(items) == 1:
                p = items[0].parameters if isinstance(items[0], _Boundary) else items[0]
                return [self._failed(p, nodes, f"{type(exc).__name__}: {exc}")]
            return [out for item in items for out in self._batched(stage, [item], nodes)]

    def _failed(self, p, nodes: int, reason: str, **fields) -> StepEvaluation:
        ev = StepEvaluation(parameters=p, ok=False, reason=reason, **fields)
        ev.margins = self._failed_margins(nodes)
        return self._with_scaled(ev)

    def _with_scaled(self, ev: StepEvaluation) -> StepEvaluation:
        """Fill the scaled margins the optimiser sees from ``ev.margins``."""
        for kind, attr in (("ineq", "scaled_inequalities"), ("eq", "scaled_equalities")):
            scaled = [ev.margins[n] / s.scale for n, s in self.specs.items() if s.kind == kind]
            setattr(ev, attr, np.concatenate(scaled))
        return ev

    def _boundaries(self, P: list[np.ndarray], nodes: int) -> list:
        """The boundary of each step: configuration and slopes at both ends, and the impact per
        unit ``dq1-`` (a :class:`_Boundary`), or a failed :class:`StepEvaluation`."""
        P = np.array(P)
        finite = np.isfinite(P).all(axis=1)
        # rows with non-finite values fail below; give the geometry finite stand-ins meanwhile
        stand_in = P[finite][0] if finite.any() else self.initial_guess()
        d, knees, q5, slope_end = self.unpack_many(np.where(finite[:, None], P, stand_in))
        theta_end, reach, (lower, upper) = self.final_configurations(d, knees, q5)
        reach &= finite
        dtheta = -np.concatenate([slope_end, np.ones((len(P), 1))], axis=1)  # dq1- = -1 rad/s
        impact = np.full((len(P), 13), np.nan)
        if reach.any():
            impact[reach] = self.impact_many(theta_end[reach], dtheta[reach])
        theta_start = theta_end @ LEG_EXCHANGE.T
        w = impact[:, 2:7] @ LEG_EXCHANGE.T
        out = []
        for b, p in enumerate(P):
            if not finite[b]:
                out.append(self._failed(p, nodes, f"non-finite parameters {p.tolist()}"))
                continue
            if not reach[b]:
                reason = (
                    f"InvalidInput: step_length = {d[b]!r} is not valid: expected a length in "
                    f"({lower[b]:.3f}, {upper[b]:.3f}) m"
                )
                out.append(self._failed(p, nodes, reason))
                continue
            q1s, q1e = theta_start[b, 4], theta_end[b, 4]
            if not q1s - q1e > 1e-3:
                ev = self._failed(
                    p,
                    nodes,
                    f"q1 does not decrease over the step ({q1s:.3f} -> {q1e:.3f})",
                    step_length=float(d[b]),
                    theta_end=theta_end[b],
                    theta_start=theta_start[b],
                    post_impact_rate=w[b],
                )
                ev.margins["step_angle"] = np.array([q1s - q1e - self.options.min_step_angle])
                out.append(self._with_scaled(ev))
                continue
            slope_start = w[b, :4] / w[b, 4] if abs(w[b, 4]) > 1e-9 else np.zeros(4)
            i = impact[b]
            out.append(
                _Boundary(
                    p,
                    float(d[b]),
                    theta_end[b],
                    theta_start[b],
                    w[b],
                    slope_start,
                    slope_end[b],
                    i[:2],
                    i[9:11],
                    i[11:],
                )  # fmt: skip
            )
        return out

    def _along_path(self, steps: list[_Boundary], nodes: int) -> list[StepEvaluation]:
        """Zero dynamics, torques and margins of several steps at once (arrays (B, n, ...))."""
        biped, opt = self.biped, self.options
        m, g, mu = biped.mass, biped.gravity, opt.friction_coefficient
        nb = len(steps)
        d = np.array([s.step_length for s in steps])
        theta_start = np.array([s.theta_start for s in steps])
        theta_end = np.array([s.theta_end for s in steps])
        w = np.array([s.post_impact_rate for s in steps])
        q1s, q1e = theta_start[:, 4], theta_end[:, 4]
        coefficients = hermite_coefficients(
            q1s,
            q1e,
            theta_start[:, :4],
            np.array([s.slope_start for s in steps]),
            theta_end[:, :4],
            np.array([s.slope_end for s in steps]),
        )
        q1 = q1_grid(q1s[:, None], q1e[:, None], nodes)
        th, d1, d2 = polynomial_path(coefficients, q1)
        flat = [a.reshape(nb * nodes, 5) for a in (th, d1, d2)]
        if self.fast is not None:
            prof = self.fast.profile(*flat)
        else:
            prof = path_profile(self.reduction, *flat, self.swing_foot_frame)
        prof = PathProfile(
            **{
                f.name: (a := getattr(prof, f.name)).reshape(nb, nodes, *a.shape[1:])
                for f in fields(prof)
            }
        )
        f = prof.q1_force[..., 4]
        f_end = f[:, -1]
        defined = np.abs(f_end) > 1e-9
        # dq1 = -1 before impact: sigma+ / sigma- = f_start dq1+ / (f_end dq1-)
        delta = np.where(defined, f[:, 0] * -w[:, 4] / np.where(defined, f_end, 1.0), np.inf)
        zd = zero_dynamics(prof, q1, np.where(defined, delta, 0.0), m, g)
        # finite surrogates where the orbit does not exist, so that margins stay finite
        f_safe = np.where(f > 1e-3, f, 1e-3)
        sigma_sq = zd.sigma_squared
        dq1 = -np.sqrt(np.maximum(sigma_sq, 1e-6)) / f_safe
        ddq1 = -(prof.q2_force[..., 4] * dq1**2 + prof.gravity[..., 4]) / f_safe
        Q = prof.q1_force * ddq1[..., None] + prof.q2_force * dq1[..., None] ** 2 + prof.gravity
        torques = np.linalg.solve(prof.torque_map[..., :4, :], Q[..., :4, None])[..., 0]
        alpha_rate = prof.actuated_slope * dq1[..., None]
        reaction = m * (prof.com1 * ddq1[..., None] + prof.com2 * dq1[..., None] ** 2)
        reaction[..., 1] += m * g
        energies = integrate_abs(torques * prof.actuated_slope, q1s, q1e)
        period = integrate(1.0 / np.abs(dq1), q1s, q1e)
        rate_end = np.abs(dq1[:, -1])[:, None]
        impulse = np.array([s.impulse for s in steps]) * rate_end
        rear = np.array([s.rear_foot_velocity for s in steps]) * rate_end
        landing = np.array([s.landing_velocity for s in steps]) * rate_end
        # ---- margins (>= 0 satisfied), physical units, on a dense grid: every path quantity is
        # smooth in q1, so its interpolant through the nodes is spectrally accurate between them
        L = interpolation_matrix(nodes, self.dense_points(nodes))
        tq, aq, rq, footq = (L @ a for a in (torques, alpha_rate, reaction, prof.swing_foot))
        fq, sq = f @ L.T, sigma_sq @ L.T
        thq = L @ th[..., :4]  # exact: the nodes' interpolant of a cubic is the cubic
        motor = opt.motor
        k = motor.stall_torque / motor.no_load_speed
        # |Gamma| + k |w| <= stall torque, |x - c| <= r and mu Rz >= |Rx| are written with abs():
        # the kinks lie where these constraints are far from active, so SLSQP is not disturbed
        centre, radius = 0.5 * (self.upper + self.lower), 0.5 * (self.upper - self.lower)
        safe_rate = np.where(np.abs(w[:, 4]) > 1e-6, -w[:, 4], 1e-6)
        margins = {
            "step_angle": (q1s - q1e - opt.min_step_angle)[:, None],
            "post_impact_rate": (safe_rate - 0.05)[:, None],
            "f_positive": fq - 0.1,
            "q1_rate": sq - (opt.min_q1_rate * np.maximum(fq, 1e-3)) ** 2,
            "friction": mu * rq[..., 1] - np.abs(rq[..., 0]),
            "impulse_friction": np.stack(
                [mu * impulse[:, 1] - impulse[:, 0], mu * impulse[:, 1] + impulse[:, 0]], -1
            ),
            "clearance": footq[:, 1:-1, 1] - self.clearance_floor(footq[:, 1:-1, 0], d[:, None]),
            "rear_foot_liftoff": rear[:, 1:] - 1e-3,
            "landing_velocity": -landing[:, 1:] - opt.min_landing_speed,
            "joint_limits": (radius - np.abs(thq - centre)).reshape(nb, -1),
            "motor_template": (motor.stall_torque - np.abs(tq) - k * np.abs(aq)).reshape(nb, -1),
            "max_delta": (opt.max_delta or 0.0) - np.where(np.isfinite(delta), np.abs(delta), 1.0),
            "speed": (d / period - self.speed)[:, None],
        }
        margins["max_delta"] = margins["max_delta"][:, None]
        names = list(self.specs)
        sizes = [margins[n].shape[1] for n in names]
        stacked = np.concatenate([margins[n] for n in names], axis=1)
        finite = np.isfinite(stacked)
        scales = np.repeat([self.specs[n].scale for n in names], sizes)
        stacked = np.where(finite, stacked, -scales)  # never hand NaN to the optimiser
        scaled = stacked / scales
        equality = np.repeat([self.specs[n].kind == "eq" for n in names], sizes)
        scaled_ineq, scaled_eq = scaled[:, ~equality], scaled[:, equality]
        ends = np.cumsum(sizes)
        layout = list(zip(names, ends - sizes, ends))
        exists = (sigma_sq > 0).all(axis=1) & (f > 0).all(axis=1)
        dtheta = d1 * dq1[..., None]
        ddtheta = d1 * ddq1[..., None] + d2 * dq1[..., None] ** 2
        cost, speed = energies.sum(axis=1) / d, d / period
        out = []
        for b, s in enumerate(steps):
            if not defined[b]:
                reason = "f(q1_end) = 0: the impact ratio delta is undefined"
                out.append(self._failed(s.parameters, nodes, reason))
                continue
            row = stacked[b]
            ev = StepEvaluation(
                parameters=s.parameters,
                ok=True,
                cost=float(cost[b]),
                step_length=float(d[b]),
                period=float(period[b]),
                speed=float(speed[b]),
                delta=float(delta[b]),
                theta_end=s.theta_end,
                theta_start=s.theta_start,
                virtual_constraints=_unchecked(
                    VirtualConstraints,
                    q1_start=float(q1s[b]),
                    q1_end=float(q1e[b]),
                    coefficients=coefficients[b],
                ),
                post_impact_rate=s.post_impact_rate,
                q1_rate_end=float(dq1[b, -1]),
                profile=_take(prof, b),
                zero_dynamics=_take(zd, b),
                theta=th[b],
                dtheta=dtheta[b],
                ddtheta=ddtheta[b],
                torques=torques[b],
                actuated_velocity=alpha_rate[b],
                ground_reaction=reaction[b],
                energies=energies[b],
                impulse=impulse[b],
                rear_foot_velocity=rear[b],
                landing_velocity=landing[b],
                margins={name: row[i:j] for name, i, j in layout},
                scaled_inequalities=scaled_ineq[b],
                scaled_equalities=scaled_eq[b],
            )
            if not finite[b].all():
                bad = next(name for name, i, j in layout if not finite[b, i:j].all())
                ev.ok, ev.reason = False, f"non-finite values in constraint {bad}"
            elif not exists[b]:
                ev.ok, ev.reason = False, "no periodic orbit (sigma^2 <= 0 or f <= 0 somewhere)"
            out.append(ev)
        return out

    def impact(self, theta: np.ndarray, dtheta: np.ndarray):
        """Impact (eqs. 4-5): landing impulse, post-impact ``dX_e``, rear-foot velocity after and
        landing-foot velocity before the impact."""
        out = self.impact_many(np.asarray(theta)[None], np.asarray(dtheta)[None])[0]
        return out[:2], out[2:9], out[9:11], out[11:]

    def impact_many(self, theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
        """:meth:`impact` for several states (B, 5): rows (B, 13) holding the impulse, dX_e+, the
        rear-foot velocity after and the landing-foot velocity before the impact."""
        if self.fast is None:
            rows = []
            for th, dth in zip(theta, dtheta):
                res = impact(self.biped, th, dth, stance=self.stance)
                swing = self.biped.swing_foot(th, dth, stance=self.stance)[1]
                rows.append(
                    np.concatenate(
                        [
                            res.impulse,
                            res.dtheta_plus,
                            res.hip_velocity_plus,
                            res.rear_foot_velocity,
                            swing,
                        ]
                    )  # fmt: skip
                )
            return np.array(rows)
        # the impact is linear in the pre-impact rate: one operator (13, 5) per configuration
        unique, inverse = np.unique(theta, axis=0, return_inverse=True)
        A, J1, J2, _ = self.fast.impact_matrices(unique)
        # single support: the stance foot is still, J_R1 dX_e = 0, and J_R1 is the identity on
        # the hip coordinates, so the hip velocity is -J_R1[:, :5] dTheta
        E = np.concatenate([np.broadcast_to(np.eye(5), (len(unique), 5, 5)), -J1[:, :, :5]], 1)
        impulse, plus = impulsive_response(A, J2, E)
        operator = np.concatenate([impulse, plus, J1 @ plus, J2 @ E], axis=1)
        return (operator[inverse.ravel()] @ dtheta[..., None])[..., 0]

    def dense_points(self, nodes: int) -> int:
        """Number of equally spaced points of the step where path constraints are checked.

        The same points whatever the number of nodes (``options.check_points``), so that a step
        feasible for the optimiser is feasible on the output grid up to interpolation error.
        """
        return self.options.check_points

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
        """Scaled objective C_W / (0.01 m g) (a step that cannot be built costs 1000)."""
        return self._objective_value(self.evaluate(p))

    def _objective_value(self, ev: StepEvaluation) -> float:
        return ev.cost / self.cost_scale if np.isfinite(ev.cost) else 1000.0

    def inequalities(self, p) -> np.ndarray:
        """Scaled inequality margins (>= 0 when satisfied)."""
        return self.evaluate(p).scaled_inequalities.copy()

    def equalities(self, p) -> np.ndarray:
        """Scaled equality residuals."""
        return self.evaluate(p).scaled_equalities.copy()

    def violation(self, p, nodes: int | None = None) -> float:
        """Largest scaled constraint violation at p (on ``nodes`` nodes, default the
        optimiser's)."""
        ev = self.evaluate(p, nodes)
        ineq, eq = ev.scaled_inequalities, ev.scaled_equalities
        return float(max(0.0, -ineq.min(initial=0.0), np.abs(eq).max(initial=0.0)))

    def finite_differences(self, p, measure) -> tuple[np.ndarray, np.ndarray]:
        """Value and forward-difference Jacobian of ``measure(evaluation) -> (m,) array`` at p.

        The perturbed parameter vectors (relative steps of 1e-6, pointing inside the bounds) are
        evaluated as one batch (:meth:`evaluate_batch`).

        Returns:
            ``(value (m,), jacobian (m, size))``.
        """
        p = np.asarray(p, dtype=float)
        hi = np.array(self.bounds())[:, 1]
        steps = 1e-6 * np.maximum(1.0, np.abs(p))
        steps = np.where(p + steps > hi, -steps, steps)
        values = np.array(
            [measure(ev) for ev in self.evaluate_batch(np.vstack([p, p + np.diag(steps)]))]
        )
        return values[0], ((values[1:] - values[0]) / steps[:, None]).T

    def _jacobians(self, p):
        p = np.asarray(p, dtype=float)
        key = p.tobytes()
        if key not in self._jac_cache:
            _, jac = self.finite_differences(
                p,
                lambda ev: np.concatenate(
                    [[self._objective_value(ev)], ev.scaled_inequalities, ev.scaled_equalities]
                ),
            )
            ni = self.evaluate(p).scaled_inequalities.size
            if len(self._jac_cache) > 8:
                self._jac_cache.clear()
            # contiguous copies: SciPy's SLSQP misreads strided views of one array
            self._jac_cache[key] = tuple(
                np.ascontiguousarray(j) for j in (jac[0], jac[1 : 1 + ni], jac[1 + ni :])
            )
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
