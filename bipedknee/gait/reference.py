"""The oracle: a plain NumPy + Pinocchio evaluation of a gait step (seed section IV).

It shares no compiled (Numba) code with the production route of
:meth:`GaitProblem.evaluate <bipedknee.gait.problem.GaitProblem.evaluate>`, and computes every
quantity its own way, one step at a time:

* the boundary: the final configuration by a Newton solve on the single-support reduction (the
  swing foot on the ground at ``(d, 0)``), the impact by :func:`bipedknee.model.impact.impact`
  on the free-base reduction (eqs. 3-5), the leg exchange;
* the virtual constraints (eqs. 11-13) on Chebyshev nodes: the cubics, or Bezier polynomials
  whose control points it builds its own way (the cubic's by collocation, the ends' from the
  boundary slopes) and evaluates by the Bernstein sums of the control points and of their
  differences (:func:`bezier_reference`);
* the path profile by the Newton reduction (:func:`~bipedknee.gait.profile.path_profile`, one
  Pinocchio pass per node), the periodic zero dynamics (eqs. 14-29,
  :func:`~bipedknee.gait.zero_dynamics.zero_dynamics`), the torques by ``numpy.linalg.solve``,
  the ground reaction (eq. 2) and the actuator energies (eq. 30);
* the margins of every constraint group by its plain NumPy reference
  (:mod:`bipedknee.gait.constraints`), at the check points through the nodes' interpolant: each
  path quantity of the registry from the node values of the same name (the path profile's
  fields, and the torques, rates, reaction, Theta, f and sigma^2 computed here).

Its numerical guards are the registry's (the stand-ins of the q1 rate where the periodic orbit
does not exist, the smallest decrease of q1 over a step), as the production route's.

It is slow (milliseconds per node) and meant for tests and for :meth:`Gait.check
<bipedknee.gait.result.Gait.check>`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from math import comb
from typing import TYPE_CHECKING

import numpy as np

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..model.biped import LEG_EXCHANGE
from ..model.impact import impact
from . import constraints
from .constraints import MIN_Q1_SPAN, SURROGATE_F_FLOOR, SURROGATE_SIGMA2_FLOOR, StepQuantities
from .profile import path_profile
from .virtual_constraints import hermite_coefficients, polynomial_path
from .zero_dynamics import (
    integrate,
    integrate_abs,
    integrate_cumulative,
    interpolation_matrix,
    q1_grid,
    zero_dynamics,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..model.biped import Biped
    from .problem import GaitProblem


def path_quantities(nodes: dict[str, np.ndarray], L: np.ndarray) -> dict[str, np.ndarray]:
    """The registry's path quantities (:data:`~bipedknee.gait.constraints.PATH_QUANTITIES`) at
    the check points: each node array of the same name through the interpolation matrix L
    (those of ``nodes`` that are path quantities)."""
    return {name: L @ nodes[name] for name in constraints.PATH_QUANTITIES if name in nodes}


@dataclass(frozen=True)
class ReferenceStep:
    """A step evaluated by the oracle (:func:`evaluate`).

    Node arrays run over the n Chebyshev nodes of the step, from its start to its end.

    Attributes:
        parameters: The parameter vector.
        ok: Whether the step is a valid periodic step (boundary built, orbit exists, finite
            margins); feasibility is :attr:`violation` against a tolerance.
        reason: Why not, when not ok.
        cost: C_W of eq. (30) [J/m].
        delta: sigma+ / sigma- of eq. (29) from f and the impact's velocities [1].
        impact_delta: The same ratio from the impact's angular momenta (a check of eq. 29).
        period: Step duration T [s].
        speed: d / T [m/s].
        step_length: d [m].
        theta_start, theta_end: Theta after and before the impacts, (5,) [rad].
        post_impact_rate: dTheta+ after the leg exchange per unit ``dq1- = -1 rad/s``, (5,).
        coefficients: The cubics of eq. (11) through the boundary, (4, 4) (for a Bezier family,
            the cubic that zero offsets give).
        q1, theta, dtheta, ddtheta: Nodes of q1 (n,) [rad] and Theta, its rates, (n, 5).
        f, phi, sigma_squared: f (eq. 15), Phi (eq. 21), sigma^2 at the nodes (n,).
        torques, actuated_velocity, ground_reaction: At the nodes, (n, 4), (n, 4), (n, 2).
        com, swing_foot: Centre of mass and swing foot (x, z) at the nodes, (n, 2) [m].
        energies: Actuator energies over the step, (4,) [J].
        impulse, rear_foot_velocity, landing_velocity: Impact quantities, (2,) each.
        quantities: What the margins read, at the check points.
        margins: Margins of every group {name: (size,)} [group unit].
        scaled: The margins divided by their group's scale.
        control_points: Bezier family: the control points (4, M + 1) [rad]; None for the cubic.
    """

    parameters: np.ndarray
    ok: bool
    reason: str
    cost: float
    delta: float
    impact_delta: float
    period: float
    speed: float
    step_length: float
    theta_start: np.ndarray
    theta_end: np.ndarray
    post_impact_rate: np.ndarray
    coefficients: np.ndarray
    q1: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    f: np.ndarray
    phi: np.ndarray
    sigma_squared: np.ndarray
    torques: np.ndarray
    actuated_velocity: np.ndarray
    ground_reaction: np.ndarray
    com: np.ndarray
    swing_foot: np.ndarray
    energies: np.ndarray
    impulse: np.ndarray
    rear_foot_velocity: np.ndarray
    landing_velocity: np.ndarray
    quantities: StepQuantities
    margins: dict[str, np.ndarray]
    scaled: dict[str, np.ndarray]
    control_points: np.ndarray | None = None

    @property
    def violation(self) -> float:
        """Largest normalised violation (:func:`~bipedknee.gait.constraints.max_violation`)."""
        kinds = {g.name: g.kind for g in constraints.GROUPS}
        ineq = [v for k, v in self.scaled.items() if kinds[k] == "ineq"]
        eq = [v for k, v in self.scaled.items() if kinds[k] == "eq"]
        return constraints.max_violation(np.concatenate(ineq), np.concatenate(eq))


def final_configuration(biped: Biped, d: float, knees, q5: float, stance: str = "left"):
    """Theta at impact with both feet on the ground, the swing foot at ``(d, 0)``.

    The inverse geometric model of the seed's section IV-A, solved by Newton's method on
    ``(q1, theta3)`` with ``theta2 = q5 - q1 + theta1`` (so that the trunk angle is q5), from legs
    leaning symmetrically about the hip, through the single-support reduction (loops closed).

    Args:
        biped: The robot.
        d: Step length [m].
        knees: (theta1, theta4) [rad].
        q5: Trunk angle [rad].
        stance: Stance leg.

    Raises:
        InvalidInput: No configuration with the hip above the feet was found.
    """
    theta1, theta4 = (float(k) for k in knees)
    hip = biped.description.hip
    length = float(np.linalg.norm(biped.state([theta1, 0, 0, theta4, 0], stance=stance).point(hip)))
    lean = np.arcsin(min(0.5 * d / length, 0.95))
    u = np.array([-lean, q5 + theta4 - lean])  # (q1, theta3): both shins lean from the hip

    def theta_of(u):
        return np.array([theta1, q5 - u[0] + theta1, u[1], theta4, u[0]])

    for _ in range(60):
        position, _, J = biped.swing_foot(theta_of(u), stance=stance)
        r = position - np.array([d, 0.0])
        if np.max(np.abs(r)) < 1e-14:
            break
        step = np.linalg.solve(np.column_stack([J[:, 4] - J[:, 1], J[:, 2]]), r)
        u = u - step * min(1.0, 0.3 / max(np.max(np.abs(step)), 1e-300))
    theta = theta_of(u)
    position = biped.swing_foot(theta, stance=stance)[0]
    if (
        np.max(np.abs(position - [d, 0.0])) > 1e-11
        or biped.state(theta, stance=stance).point(hip)[1] <= 0.0
    ):
        raise InvalidInput("step_length", d, "a step both legs reach with the hip above the feet")
    return theta


def evaluate(problem: GaitProblem, p, nodes: int | None = None) -> ReferenceStep:
    """Evaluate the step of a parameter vector with the oracle.

    The boundary (inverse geometric model, :func:`final_configuration`; the impact and the leg
    exchange, eqs. 3-5), the cubic virtual constraints through it (eqs. 11-13), the path profile
    by the Newton reduction, then :func:`_dynamics`: zero dynamics (eqs. 14-29), torques (eq. 1),
    ground reaction (eq. 2), C_W (eq. 30) and every margin (eqs. 31-35 and the project's groups).

    Args:
        problem: The gait problem (robot, speed, options).
        p: Parameter vector (``problem.parameter_names``).
        nodes: Chebyshev nodes of the step (default ``options.nodes``).

    Raises:
        InvalidInput: The parameters have the wrong size, or the step cannot be built (the legs
            cannot reach, q1 does not decrease over the step).
    """
    p = np.asarray(p, dtype=float)
    if p.shape != (problem.size,) or not np.isfinite(p).all():
        raise InvalidInput(
            "parameters", p, f"{problem.size} finite values {problem.parameter_names}"
        )
    n = int(nodes or problem.options.nodes)
    biped, stance = problem.biped, problem.stance
    d, knees, q5, slope_end = problem.unpack(p)
    theta_end = final_configuration(biped, d, knees, q5, stance)
    # impact per unit pre-impact rate dq1- = -1 rad/s (eqs. 4-5), then the leg exchange
    dtheta_minus = -np.append(slope_end, 1.0)
    hit = impact(biped, theta_end, dtheta_minus, stance=stance)
    landing_unit = biped.swing_foot(theta_end, dtheta_minus, stance=stance)[1]
    theta_start = LEG_EXCHANGE @ theta_end
    w = LEG_EXCHANGE @ hit.dtheta_plus
    q1s, q1e = theta_start[4], theta_end[4]
    if not q1s - q1e > MIN_Q1_SPAN:
        raise InvalidInput("parameters", p, f"a step over which q1 decreases ({q1s} -> {q1e})")
    slope_start = w[:4] / w[4]
    coefficients = hermite_coefficients(
        q1s, q1e, theta_start[:4], slope_start, theta_end[:4], slope_end
    )
    q1 = q1_grid(q1s, q1e, n)
    control_points = None
    if problem.degree == 3:
        th, d1, d2 = polynomial_path(coefficients, q1)
    else:
        control_points = bezier_reference_points(
            coefficients, q1s, q1e, theta_start[:4], slope_start, theta_end[:4], slope_end,
            problem.offsets(p),
        )  # fmt: skip
        th, d1, d2 = bezier_reference(control_points, q1s, q1e, q1)
    swing_frame = biped.frame_id(biped.description.legs[biped.stance_legs(stance)[1]].foot)
    prof = path_profile(biped.reduction("single_support", stance), th, d1, d2, swing_frame)
    step = _dynamics(
        problem, p, d, theta_start, theta_end, w, coefficients, q1, th, d1, d2, prof,
        (hit.impulse, hit.rear_foot_velocity, landing_unit, hit.delta),
    )  # fmt: skip
    return replace(step, control_points=control_points)


def bezier_reference_points(coefficients, q1s, q1e, y0, m0, y1, m1, offsets) -> np.ndarray:
    """The control points (4, M + 1) of a step's Bezier virtual constraints, the oracle's way.

    The interior ones: the cubic's (the Bernstein interpolant of degree M of the cubic
    ``coefficients`` at M + 1 equally spaced points of the step, exact since the cubic is a
    polynomial of degree M) plus the offsets (4, M - 3); the first two and last two: the boundary
    values and the values less/plus the slopes times ``(q1e - q1s) / M``.
    """
    offsets = np.asarray(offsets, dtype=float)
    m = offsets.shape[1] + 3
    s = np.linspace(0.0, 1.0, m + 1)
    q = q1s + s * (q1e - q1s)
    values = sum(coefficients[:, k][None, :] * q[:, None] ** k for k in range(4))  # (M + 1, 4)
    basis = np.array([[comb(m, k) * x**k * (1 - x) ** (m - k) for k in range(m + 1)] for x in s])
    points = np.linalg.solve(basis, values).T
    h = (q1e - q1s) / m
    points[:, 0], points[:, 1] = y0, y0 + np.asarray(m0) * h
    points[:, -1], points[:, -2] = y1, y1 - np.asarray(m1) * h
    points[:, 2:-2] += offsets
    return points


def bezier_reference(points, q1s, q1e, q1):
    """Theta(q1) and its two q1-derivatives, (n, 5) each (the Bezier family of eq. (11), the
    factors of eqs. (12)-(13)), of Bezier polynomials with control
    points (4, M + 1): the Bernstein sums of the points and of their first and second
    differences (``dtheta/ds = M sum (a_{k+1} - a_k) B_k^{M-1}``)."""
    m = points.shape[1] - 1
    ds = 1.0 / (q1e - q1s)
    s = (np.asarray(q1, dtype=float) - q1s) * ds

    def bsum(a):
        k = a.shape[1] - 1
        return sum(comb(k, i) * np.outer(s**i * (1 - s) ** (k - i), a[:, i]) for i in range(k + 1))

    first = np.diff(points, axis=1)
    out = [bsum(points), m * bsum(first) * ds, m * (m - 1) * bsum(np.diff(first, axis=1)) * ds**2]
    full = [np.column_stack([o, c]) for o, c in zip(out, (q1, np.ones_like(s), np.zeros_like(s)))]
    return tuple(full)


def _dynamics(problem, p, d, theta_start, theta_end, w, coefficients, q1, th, d1, d2, prof, hit):
    """Zero dynamics, Theta's rates (eqs. 12-13), torques, energies and margins of a step.

    delta of eq. (29) from f (eqs. 14-15); Phi and sigma^2 (eqs. 20-21) and the periodic
    sigma-^2 by :func:`~bipedknee.gait.zero_dynamics.zero_dynamics`; dq1 (eq. 24) and ddq1
    (eq. 27); the torques solve the four actuated rows of eq. (1); the reaction is eq. (2); the
    energies integrate ``|Gamma alpha'|`` over q1 (eq. 30); the margins are those of
    :mod:`~bipedknee.gait.constraints` at the check points through the nodes' interpolant.
    """
    biped = problem.biped
    m, g = biped.mass, biped.gravity
    q1s, q1e = q1[0], q1[-1]
    f = prof.q1_force[:, 4]
    # eq. (29) from eq. (14): sigma+ = f_start dq1+, sigma- = f_end dq1-, dq1- = -1 rad/s
    delta = -f[0] * w[4] / f[-1]
    zd = zero_dynamics(prof, q1, delta, m, g)
    f_safe = np.maximum(f, SURROGATE_F_FLOOR)
    rate = -np.sqrt(np.maximum(zd.sigma_squared, SURROGATE_SIGMA2_FLOOR)) / f_safe  # eq. (24)
    acc = -(prof.q2_force[:, 4] * rate**2 + prof.gravity[:, 4]) / f_safe  # eq. (27)
    # torques: the four actuated rows of eq. (1), D_Gamma Gamma = A ddTheta + C dTheta + G
    forces = prof.q1_force * acc[:, None] + prof.q2_force * rate[:, None] ** 2 + prof.gravity
    torques = np.linalg.solve(prof.torque_map[:, :4, :], forces[:, :4, None])[..., 0]
    actuated = prof.actuated_slope * rate[:, None]
    reaction = m * (prof.com1 * acc[:, None] + prof.com2 * rate[:, None] ** 2)  # eq. (2)
    reaction[:, 1] += m * g
    energies = integrate_abs(torques * prof.actuated_slope, q1s, q1e)  # eq. (30)
    period = float(integrate(1.0 / np.abs(rate), q1s, q1e))
    impulse_unit, rear_unit, landing_unit, impact_delta = hit
    scale = abs(rate[-1])  # the impact is linear in the pre-impact rate
    L = interpolation_matrix(len(q1), problem.options.check_points)
    # the node values of the path quantities: the profile's by their names, and those computed here
    nodes = {field.name: getattr(prof, field.name) for field in fields(prof)}
    nodes.update(
        torques=torques, actuated_velocity=actuated, ground_reaction=reaction, theta=th[:, :4],
        f=f, sigma_squared=zd.sigma_squared,
    )  # fmt: skip
    quantities = StepQuantities(
        **path_quantities(nodes, L),
        q1_start=float(q1s),
        q1_end=float(q1e),
        post_impact_rate=float(w[4]),
        impulse=impulse_unit * scale,
        step_length=float(d),
        rear_foot_velocity=rear_unit * scale,
        landing_velocity=landing_unit * scale,
        delta=float(delta),
        speed=d / period,
    )
    margins = constraints.reference_margins(quantities, problem)
    scaled = {name: v / constraints.group(name).scale_of(problem) for name, v in margins.items()}
    bad = [name for name, v in margins.items() if not np.isfinite(v).all()]
    reason = (
        f"non-finite values in constraint {bad[0]}"
        if bad
        else ""
        if zd.exists
        else "no periodic orbit (sigma^2 <= 0 or f <= 0 somewhere)"
    )
    return ReferenceStep(
        parameters=p, ok=not reason, reason=reason,
        cost=float(energies.sum() / d), delta=float(delta), impact_delta=float(impact_delta),
        period=period, speed=float(d / period), step_length=float(d),
        theta_start=theta_start, theta_end=theta_end, post_impact_rate=w,
        coefficients=coefficients, q1=q1, theta=th, dtheta=d1 * rate[:, None],
        ddtheta=d1 * acc[:, None] + d2 * rate[:, None] ** 2,
        f=f, phi=zd.phi, sigma_squared=zd.sigma_squared, torques=torques,
        actuated_velocity=actuated, ground_reaction=reaction, com=prof.com,
        swing_foot=prof.swing_foot, energies=energies, impulse=quantities.impulse,
        rear_foot_velocity=quantities.rear_foot_velocity,
        landing_velocity=quantities.landing_velocity,
        quantities=quantities, margins=margins, scaled=scaled,
    )  # fmt: skip


def evaluate_many(problem: GaitProblem, P, nodes: int | None = None) -> list[ReferenceStep]:
    """:func:`evaluate` for the rows of P, one after the other.

    Raises:
        InvalidInput: A row cannot be built (see :func:`evaluate`).
    """
    return [evaluate(problem, p, nodes) for p in np.atleast_2d(np.asarray(P, dtype=float))]


@dataclass(frozen=True)
class GaitCheck:
    """The outcome of :meth:`Gait.check <bipedknee.gait.result.Gait.check>`.

    Attributes:
        ok: Whether the gait passes: its cost, delta, step length and period and its samples
            are the oracle's (within ``tolerance``), the margins recomputed from them agree with
            the stored ones and are feasible.
        reason: Why not, when not ok.
        worst: Worst normalised margin of each group recomputed from the samples (the smallest
            margin; for an equality, the largest residual with its sign).
        stored: The same, as stored in the gait's metrics.
        disagreement: Largest ``|worst - stored|`` over the groups (normalised).
        worst_group: The group where it occurs.
        sample_disagreement: Largest difference between a sample array and the oracle's, relative
            to the largest value of that array.
        worst_samples: The array where it occurs.
        max_violation: Largest normalised violation of the recomputed margins.
    """

    ok: bool
    reason: str
    worst: dict[str, float]
    stored: dict[str, float]
    disagreement: float
    worst_group: str
    sample_disagreement: float
    worst_samples: str
    max_violation: float


def _worst(values: np.ndarray, kind: str) -> float:
    """The worst entry: the smallest margin, or the largest residual with its sign."""
    return float(values[np.argmax(np.abs(values))] if kind == "eq" else values.min())


def check_gait(gait, biped: Biped, tolerance: float = 1e-6, speed: float | None = None):
    """Recompute every margin of a gait from its samples and parameters through the oracle, and
    its cost (eq. 30), delta (eq. 29), step length and period.

    Args:
        gait: A :class:`~bipedknee.gait.result.Gait`.
        biped: Its robot (:meth:`Gait.load_robot <bipedknee.gait.result.Gait.load_robot>`).
        tolerance: Largest normalised disagreement accepted between the recomputed and the
            stored margins, and between the samples and the oracle's.
        speed: The walking speed the gait was optimised for [m/s]; a gait records d / T, so by
            default it is read back as ``gait.speed`` minus the stored speed residual.

    Returns:
        A :class:`GaitCheck`.
    """
    from ..model.biped import Biped
    from .options import GaitOptions
    from .problem import GaitProblem

    if not isinstance(biped, Biped):
        raise InvalidInput("robot", biped, "a Biped (see Gait.load_robot)")
    tolerance = as_positive(tolerance, "tolerance")
    stored_entries = gait.metrics["constraints"]
    if speed is None:
        speed = gait.speed - stored_entries["speed"]["margin"]
    options = GaitOptions.from_kwargs(**dict(gait.options))
    problem = GaitProblem(biped, speed, options)
    p = np.array([gait.metrics["parameters"][name] for name in problem.parameter_names])
    samples = gait.samples
    oracle = evaluate(problem, p, nodes=len(samples.t))
    # the samples against the oracle's, array by array
    expected = {
        "t": integrate_cumulative(1.0 / oracle.dtheta[:, 4], oracle.q1[0], oracle.q1[-1]),
        "q": oracle.theta,
        "dq": oracle.dtheta,
        "ddq": oracle.ddtheta,
        "torque": oracle.torques,
        "actuated_velocity": oracle.actuated_velocity,
        "ground_reaction": oracle.ground_reaction,
    }
    differences = {
        name: float(
            np.max(np.abs(getattr(samples, name) - value)) / max(np.max(np.abs(value)), 1e-12)
        )
        for name, value in expected.items()
    }
    worst_samples = max(differences, key=differences.get)
    # the margins from the samples: path quantities at the check points through their interpolant
    L = interpolation_matrix(len(samples.t), options.check_points)
    swing = np.array([biped.swing_foot(q, stance=problem.stance)[0] for q in samples.q])
    sigma = oracle.f * samples.dq[:, 4]  # eq. (14)
    # what the samples give; the other quantities (f, the impact's velocities) are the oracle's
    nodes = {
        "sigma_squared": sigma**2, "ground_reaction": samples.ground_reaction, "swing_foot": swing,
        "theta": samples.q[:, :4], "torques": samples.torque,
        "actuated_velocity": samples.actuated_velocity,
    }  # fmt: skip
    quantities = replace(
        oracle.quantities,
        **path_quantities(nodes, L),
        q1_start=float(samples.q[0, 4]),
        q1_end=float(samples.q[-1, 4]),
        impulse=np.asarray(gait.impulse, dtype=float),
        step_length=float(gait.step_length),
        delta=float(gait.delta),
        speed=float(gait.step_length / samples.t[-1]),
    )
    margins = constraints.reference_margins(quantities, problem)
    groups = {name: constraints.group(name) for name in margins}
    scaled = {name: margins[name] / g.scale_of(problem) for name, g in groups.items()}
    worst = {name: _worst(scaled[name], g.kind) for name, g in groups.items()}
    stored = {
        name: stored_entries[name]["margin"] / stored_entries[name]["scale"]
        for name in worst
        if name in stored_entries
    }
    gaps = {
        name: float(np.nan_to_num(abs(worst[name] - stored[name]), nan=np.inf))
        if name in stored
        else np.inf
        for name in worst
    }
    worst_group = max(gaps, key=gaps.get)
    ineq = [scaled[n] for n, g in groups.items() if g.kind == "ineq"]
    eq = [scaled[n] for n, g in groups.items() if g.kind == "eq"]
    violation = constraints.max_violation(np.concatenate(ineq), np.concatenate(eq))
    # the step's numbers against the oracle's (the cost of eq. 30, delta of eq. 29, d and T)
    scalars = {
        name: abs(float(getattr(gait, name)) - value) / max(abs(value), 1e-12)
        for name, value in (
            ("cost", oracle.cost),
            ("delta", oracle.delta),
            ("step_length", oracle.step_length),
            ("period", oracle.period),
        )
    }
    worst_scalar = max(scalars, key=lambda name: np.nan_to_num(scalars[name], nan=np.inf))
    reason = ""
    if not scalars[worst_scalar] <= tolerance:
        reason = (
            f"its {worst_scalar} {float(getattr(gait, worst_scalar)):.9g} is not the oracle's "
            f"(relative difference {scalars[worst_scalar]:.3g})"
        )
    elif differences[worst_samples] > tolerance:
        reason = (
            f"samples {worst_samples} differ from the oracle's by {differences[worst_samples]:.3g} "
            f"of their largest value"
        )
    elif not gaps[worst_group] <= tolerance:
        reason = (
            f"constraint {worst_group}: recomputed margin {worst[worst_group]:.6g}, stored "
            f"{stored.get(worst_group, np.nan):.6g} (normalised)"
        )
    elif not constraints.is_feasible(
        np.concatenate(ineq), np.concatenate(eq), options.feasibility_tolerance
    ):
        reason = f"infeasible: largest normalised violation {violation:.3g}"
    return GaitCheck(
        ok=not reason, reason=reason, worst=worst, stored=stored,
        disagreement=float(gaps[worst_group]), worst_group=worst_group,
        sample_disagreement=differences[worst_samples], worst_samples=worst_samples,
        max_violation=violation,
    )  # fmt: skip
