"""Evaluation of gait steps: boundary, zero dynamics, torques and constraint margins.

A step is evaluated in two stages, each for several parameter vectors at once (the finite
differences of the optimiser evaluate a parameter vector and its perturbations together):

1. the boundary (:func:`_boundaries`): the final configuration by the inverse geometric model, the
   impact per unit pre-impact rate, the leg exchange and the initial state;
2. the path (:func:`_along_path`): the virtual constraints on the collocation nodes of every step,
   one Pinocchio pass over all their nodes (:meth:`FastSingleSupport.profile
   <bipedknee.fastpath.FastSingleSupport.profile>`), the periodic zero dynamics, the torques and
   every margin, as arrays with a leading axis over the steps.

A step that spoils its batch (a knee leaving its map, a singular matrix) is re-run alone, and a
step that fails alone gives a failed :class:`StepEvaluation` with the reason and finite violated
margins, never an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .exceptions import BipedKneeError
from .model import LEG_EXCHANGE
from .reduction import PathProfile, path_profile
from .trajectory import VirtualConstraints, hermite_coefficients, polynomial_path
from .zero_dynamics import (
    ZeroDynamics,
    integrate,
    integrate_abs,
    interpolation_matrix,
    q1_grid,
    zero_dynamics,
)

if TYPE_CHECKING:  # pragma: no cover
    from .optimize import GaitProblem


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


def evaluate_steps(problem: GaitProblem, P: np.ndarray, nodes: int) -> list[StepEvaluation]:
    """Evaluate the steps of the parameter vectors P (rows) of a problem on ``nodes`` nodes.

    This is the uncached work behind :meth:`GaitProblem.evaluate_batch
    <bipedknee.optimize.GaitProblem.evaluate_batch>`; it never raises for a bad step.
    """
    starts = _batched(problem, _boundaries, list(P), nodes)
    index = [i for i, s in enumerate(starts) if isinstance(s, _Boundary)]
    out = list(starts)
    evs = _batched(problem, _along_path, [starts[i] for i in index], nodes)
    for i, ev in zip(index, evs):
        out[i] = ev
    return out


def _batched(problem: GaitProblem, stage, items: list, nodes: int) -> list:
    """Run a stage on all steps at once; if one step spoils the batch (a knee leaving its map,
    a singular matrix), run it step by step, and a step that fails alone fails with the
    reason."""
    if not items:
        return []
    try:
        return stage(problem, items, nodes)
    except _ERRORS as exc:
        if len(items) == 1:
            p = items[0].parameters if isinstance(items[0], _Boundary) else items[0]
            return [failed_evaluation(problem, p, nodes, f"{type(exc).__name__}: {exc}")]
        return [out for item in items for out in _batched(problem, stage, [item], nodes)]


def failed_evaluation(problem: GaitProblem, p, nodes: int, reason: str, **values) -> StepEvaluation:
    """A failed evaluation: the reason, the given fields and margins of -1 (scaled) on every
    constraint."""
    ev = StepEvaluation(parameters=p, ok=False, reason=reason, **values)
    ev.margins = failed_margins(problem, nodes)
    return _with_scaled(problem, ev)


def _with_scaled(problem: GaitProblem, ev: StepEvaluation) -> StepEvaluation:
    """Fill the scaled margins the optimiser sees from ``ev.margins``."""
    for kind, attr in (("ineq", "scaled_inequalities"), ("eq", "scaled_equalities")):
        scaled = [ev.margins[n] / s.scale for n, s in problem.specs.items() if s.kind == kind]
        setattr(ev, attr, np.concatenate(scaled))
    return ev


def _boundaries(problem: GaitProblem, P: list[np.ndarray], nodes: int) -> list:
    """The boundary of each step: configuration and slopes at both ends, and the impact per
    unit ``dq1-`` (a :class:`_Boundary`), or a failed :class:`StepEvaluation`."""
    P = np.array(P)
    finite = np.isfinite(P).all(axis=1)
    # rows with non-finite values fail below; give the geometry finite stand-ins meanwhile
    stand_in = P[finite][0] if finite.any() else problem.initial_guess()
    d, knees, q5, slope_end = problem.unpack_many(np.where(finite[:, None], P, stand_in))
    theta_end, reach, (lower, upper) = problem.final_configurations(d, knees, q5)
    reach &= finite
    dtheta = -np.concatenate([slope_end, np.ones((len(P), 1))], axis=1)  # dq1- = -1 rad/s
    impact = np.full((len(P), 13), np.nan)
    if reach.any():
        impact[reach] = problem.impact_many(theta_end[reach], dtheta[reach])
    theta_start = theta_end @ LEG_EXCHANGE.T
    w = impact[:, 2:7] @ LEG_EXCHANGE.T
    out = []
    for b, p in enumerate(P):
        if not finite[b]:
            out.append(failed_evaluation(problem, p, nodes, f"non-finite parameters {p.tolist()}"))
            continue
        if not reach[b]:
            reason = (
                f"InvalidInput: step_length = {d[b]!r} is not valid: expected a length in "
                f"({lower[b]:.3f}, {upper[b]:.3f}) m"
            )
            out.append(failed_evaluation(problem, p, nodes, reason))
            continue
        q1s, q1e = theta_start[b, 4], theta_end[b, 4]
        if not q1s - q1e > 1e-3:
            ev = failed_evaluation(
                problem,
                p,
                nodes,
                f"q1 does not decrease over the step ({q1s:.3f} -> {q1e:.3f})",
                step_length=float(d[b]),
                theta_end=theta_end[b],
                theta_start=theta_start[b],
                post_impact_rate=w[b],
            )
            ev.margins["step_angle"] = np.array([q1s - q1e - problem.options.min_step_angle])
            out.append(_with_scaled(problem, ev))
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
            )
        )
    return out


def _along_path(problem: GaitProblem, steps: list[_Boundary], nodes: int) -> list[StepEvaluation]:
    """Zero dynamics, torques and margins of several steps at once (arrays (B, n, ...))."""
    biped, opt = problem.biped, problem.options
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
    if problem.fast is not None:
        prof = problem.fast.profile(*flat)
    else:
        prof = path_profile(problem.reduction, *flat, problem.swing_foot_frame)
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
    L = interpolation_matrix(nodes, problem.dense_points(nodes))
    tq, aq, rq, footq = (L @ a for a in (torques, alpha_rate, reaction, prof.swing_foot))
    fq, sq = f @ L.T, sigma_sq @ L.T
    thq = L @ th[..., :4]  # exact: the nodes' interpolant of a cubic is the cubic
    motor = opt.motor
    k = motor.stall_torque / motor.no_load_speed
    # |Gamma| + k |w| <= stall torque, |x - c| <= r and mu Rz >= |Rx| are written with abs():
    # the kinks lie where these constraints are far from active, so SLSQP is not disturbed
    centre, radius = 0.5 * (problem.upper + problem.lower), 0.5 * (problem.upper - problem.lower)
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
        "clearance": footq[:, 1:-1, 1] - problem.clearance_floor(footq[:, 1:-1, 0], d[:, None]),
        "rear_foot_liftoff": rear[:, 1:] - 1e-3,
        "landing_velocity": -landing[:, 1:] - opt.min_landing_speed,
        "joint_limits": (radius - np.abs(thq - centre)).reshape(nb, -1),
        "motor_template": (motor.stall_torque - np.abs(tq) - k * np.abs(aq)).reshape(nb, -1),
        "max_delta": np.where(np.isfinite(delta), (opt.max_delta or 0.0) - np.abs(delta), -1.0)[
            :, None
        ],
        "speed": (d / period - problem.speed)[:, None],
    }
    names = list(problem.specs)
    sizes = [margins[n].shape[1] for n in names]
    stacked = np.concatenate([margins[n] for n in names], axis=1)
    finite = np.isfinite(stacked)
    scales = np.repeat([problem.specs[n].scale for n in names], sizes)
    stacked = np.where(finite, stacked, -scales)  # never hand NaN to the optimiser
    scaled = stacked / scales
    equality = np.repeat([problem.specs[n].kind == "eq" for n in names], sizes)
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
            out.append(failed_evaluation(problem, s.parameters, nodes, reason))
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


def failed_margins(problem: GaitProblem, nodes: int) -> dict[str, np.ndarray]:
    """Margins of -1 (scaled) with the sizes of a problem's constraint groups."""
    m = problem.dense_points(nodes)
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
    return {name: -spec.scale * np.ones(sizes[name]) for name, spec in problem.specs.items()}
