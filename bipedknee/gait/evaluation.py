"""Evaluation of gait steps: boundary, zero dynamics, torques and constraint margins.

Several parameter vectors are evaluated at once (the finite differences of the optimiser evaluate
a parameter vector and its perturbations together), in one pass (:func:`_run`) of arrays with a
leading axis over the steps:

1. the boundary: the final configuration by the inverse geometric model, the impact per unit
   pre-impact rate, the leg exchange and the initial state;
2. the path: the virtual constraints on the collocation nodes of every step, one Pinocchio pass
   over all their nodes (:meth:`FastSingleSupport.profile
   <bipedknee.gait.fast_profile.FastSingleSupport.profile>`), the periodic zero dynamics, the torques and
   every margin (:mod:`bipedknee.gait.kernels`).

The pass is read in two ways: :func:`evaluate_steps` builds a full :class:`StepEvaluation` of each
step, :func:`scaled_steps` only what the optimiser reads (a :class:`ScaledStep`: cost, scaled
margins, status), without building any per-step arrays. A step that spoils its batch (a knee
leaving its map, a singular matrix) is re-run alone, and a step that fails alone gives a failed
evaluation with the reason and finite violated margins, never an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..exceptions import BipedKneeError
from ..model.biped import LEG_EXCHANGE
from . import kernels
from .kernels import MARGIN_GROUPS, margin_sizes
from .profile import PathProfile, path_profile
from .virtual_constraints import VirtualConstraints
from .zero_dynamics import (
    OVERSAMPLING,
    ZeroDynamics,
    chebyshev_nodes,
    cumulative_integration_matrix,
    interpolation_matrix,
)

if TYPE_CHECKING:  # pragma: no cover
    from .problem import GaitProblem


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


class ScaledStep(NamedTuple):
    """What the optimiser reads of a step (see :meth:`GaitProblem.scaled_batch
    <bipedknee.gait.problem.GaitProblem.scaled_batch>`): the same attributes as a
    :class:`StepEvaluation`, and the same values (an immutable tuple: the optimiser makes
    thousands)."""

    parameters: np.ndarray
    ok: bool
    reason: str
    cost: float
    scaled_inequalities: np.ndarray
    scaled_equalities: np.ndarray

    @classmethod
    def of(cls, ev: StepEvaluation) -> ScaledStep:
        """The optimiser's part of a full evaluation."""
        return cls(
            ev.parameters, ev.ok, ev.reason, ev.cost, ev.scaled_inequalities, ev.scaled_equalities
        )


#: What a step that cannot be built raises (turned into a failed evaluation).
_ERRORS = (BipedKneeError, np.linalg.LinAlgError, FloatingPointError)


def _unchecked(cls, **values):
    """An instance of a frozen dataclass built without its ``__init__`` checks, for the views of
    one step into arrays that were built, and checked, for the whole batch."""
    out = object.__new__(cls)
    out.__dict__.update(values)
    return out


def evaluate_steps(problem: GaitProblem, P: np.ndarray, nodes: int) -> list[StepEvaluation]:
    """Evaluate the steps of the parameter vectors P (rows) of a problem on ``nodes`` nodes.

    This is the uncached work behind :meth:`GaitProblem.evaluate_batch
    <bipedknee.gait.problem.GaitProblem.evaluate_batch>`; it never raises for a bad step.
    """
    return _outcomes(problem, np.asarray(P, dtype=float), nodes, _step_evaluation, lambda ev: ev)


def scaled_steps(problem: GaitProblem, P: np.ndarray, nodes: int) -> list[ScaledStep]:
    """Cost, scaled margins and status of the steps of P (rows): the values of
    :func:`evaluate_steps`, without building the per-step arrays."""
    return _outcomes(problem, np.asarray(P, dtype=float), nodes, _scaled_step, ScaledStep.of)


def _outcomes(problem, P, nodes, view, of_failed) -> list:
    """Run the batch; a batch spoilt by one step is run step by step."""
    try:
        failed, path = _run(problem, P, nodes)
    except _ERRORS as exc:
        if len(P) == 1:
            reason = f"{type(exc).__name__}: {exc}"
            return [of_failed(failed_evaluation(problem, P[0], nodes, reason))]
        return [out for p in P for out in _outcomes(problem, p[None], nodes, view, of_failed)]
    out = [None] * len(P)
    for i, ev in failed.items():
        out[i] = of_failed(ev)
    if path is not None:
        for k, i in enumerate(path["rows"].tolist()):
            out[i] = view(problem, path, k, nodes)
    return out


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


def _constants(problem: GaitProblem, nodes: int) -> tuple:
    """The fixed arrays of :func:`kernels.step_margins <bipedknee.gait.kernels.step_margins>` for a
    problem on ``nodes`` nodes (cached on the problem)."""
    cache = problem._kernel_constants
    if nodes not in cache:
        opt, motor = problem.options, problem.options.motor
        points = problem.dense_points(nodes)
        sizes = margin_sizes(points)
        # inequalities first, then equalities: the optimiser's two vectors are slices of one row
        names = [n for n, spec in problem.specs.items() if spec.kind != "eq"]
        names += [n for n, spec in problem.specs.items() if spec.kind == "eq"]
        ends = np.cumsum([sizes[n] for n in names])
        starts = dict(zip(names, ends - [sizes[n] for n in names]))
        # where each group of the kernel's margins goes in the problem's row (-1: absent)
        offsets = np.array([starts.get(g, -1) for g in MARGIN_GROUPS], dtype=np.int64)
        scales = np.repeat([problem.specs[n].scale for n in names], [sizes[n] for n in names])
        inequalities = sum(sizes[n] for n in names if problem.specs[n].kind != "eq")
        centre = 0.5 * (problem.upper + problem.lower)
        radius = 0.5 * (problem.upper - problem.lower)
        settings = [
            opt.friction_coefficient,
            opt.min_step_angle,
            opt.min_q1_rate,
            opt.min_landing_speed,
            opt.max_delta or 0.0,
            opt.clearance,
            problem.speed,
        ]
        cache[nodes] = (
            chebyshev_nodes(nodes),
            (
                cumulative_integration_matrix(nodes),
                interpolation_matrix(nodes, points),
                interpolation_matrix(nodes, OVERSAMPLING * nodes + 1),
                np.array([centre, radius], dtype=float),
                np.array([motor.stall_torque, motor.stall_torque / motor.no_load_speed]),
                np.array(settings, dtype=float),
                offsets,
                1.0 / scales.astype(float),
            ),
            [(n, starts[n], end) for n, end in zip(names, ends)],
            inequalities,
        )
    return cache[nodes]


def _run(problem: GaitProblem, P: np.ndarray, nodes: int):
    """The batch: ``(failed steps {row: StepEvaluation}, path arrays of the others (a dict with
    their ``rows``) or None)``."""
    finite = np.isfinite(P).all(axis=1)
    clean = finite.all()
    geometry = P
    if not clean:  # rows with non-finite values fail below; finite stand-ins meanwhile
        stand_in = P[finite][0] if finite.any() else problem.initial_guess()
        geometry = np.where(finite[:, None], P, stand_in)
    d, knees, q5, slope_end = problem.unpack_many(geometry)
    theta_end, reach, (lower, upper) = problem.final_configurations(d, knees, q5)
    if not clean:
        reach &= finite
    if reach.all():
        operators, index = problem.impact_operators(theta_end)
    else:  # no operator (index -1) where the legs cannot reach
        index = np.full(len(P), -1)
        operators = np.zeros((1, 13, 5))
        if reach.any():
            operators, index[reach] = problem.impact_operators(theta_end[reach])
    # C-contiguous arrays at every kernel call: the kernels then run the one compiled version the
    # fast lane runs too (a strided column would compile each of them once more, about 4 s)
    slope_end = np.ascontiguousarray(slope_end)
    d = np.ascontiguousarray(d)
    impact, theta_start, w, slope_start = kernels.boundary(
        theta_end, slope_end, operators, index, LEG_EXCHANGE
    )
    good = reach & (theta_start[:, 4] - theta_end[:, 4] > 1e-3)
    failed = {}
    if not good.all():
        failed = _failed_boundaries(
            problem, P, nodes, ~finite, ~reach, ~good, d, (lower, upper), theta_start, theta_end, w
        )
    if not good.any():
        return failed, None
    rows = np.arange(len(P)) if not failed else np.flatnonzero(good)
    arrays = (d, theta_start, theta_end, w, slope_start, slope_end, impact)
    if failed:
        arrays = tuple(a[rows] for a in arrays)
    return failed, _path(problem, P[rows], rows, *arrays, nodes)


def _failed_boundaries(
    problem, P, nodes, nonfinite, unreachable, bad, d, bounds, theta_start, theta_end, w
) -> dict:
    """Failed evaluations {row: StepEvaluation} of the steps whose boundary cannot be built: the
    rows ``bad``, for non-finite parameters, legs that cannot reach both feet (step lengths
    outside ``bounds``) or q1 not decreasing over the step."""
    failed = {}
    q1s, q1e = theta_start[:, 4], theta_end[:, 4]
    for b in np.flatnonzero(bad).tolist():
        p = P[b]
        if nonfinite[b]:
            failed[b] = failed_evaluation(problem, p, nodes, f"non-finite parameters {p.tolist()}")
        elif unreachable[b]:
            lower, upper = bounds[0][b], bounds[1][b]
            reason = (
                f"InvalidInput: step_length = {float(d[b])!r} is not valid: expected a length in "
                f"({lower:.3f}, {upper:.3f}) m"
            )
            failed[b] = failed_evaluation(problem, p, nodes, reason)
        else:
            ev = failed_evaluation(
                problem,
                p,
                nodes,
                f"q1 does not decrease over the step ({q1s[b]:.3f} -> {q1e[b]:.3f})",
                step_length=float(d[b]),
                theta_end=theta_end[b],
                theta_start=theta_start[b],
                post_impact_rate=w[b],
            )
            ev.margins["step_angle"] = np.array([q1s[b] - q1e[b] - problem.options.min_step_angle])
            failed[b] = _with_scaled(problem, ev)
    return failed


def _path(problem, P, rows, d, theta_start, theta_end, w, slope_start, slope_end, impact, nodes):
    """Virtual constraints, one Pinocchio pass over the nodes of every step, and the compiled
    :func:`kernels.step_margins <bipedknee.gait.kernels.step_margins>`, for the steps ``rows``."""
    biped = problem.biped
    s_nodes, fixed, layout, inequalities = _constants(problem, nodes)
    contiguous = np.ascontiguousarray  # one compiled version of each kernel, see _run
    q1s, q1e = contiguous(theta_start[:, 4]), contiguous(theta_end[:, 4])
    ends = tuple(
        contiguous(a) for a in (theta_start[:, :4], slope_start, theta_end[:, :4], slope_end)
    )
    if problem.fast is not None:
        coefficients, q1, th, d1, d2, *tree = problem.fast.path(q1s, q1e, *ends, s_nodes)
        prof = problem.fast._tree_profile(*tree)
    else:
        coefficients, q1, th, d1, d2 = kernels.hermite_path(q1s, q1e, *ends, s_nodes)
        flat = [a.reshape(len(rows) * nodes, 5) for a in (th, d1, d2)]
        prof = path_profile(problem.reduction, *flat, problem.swing_foot_frame)
    values = kernels.step_margins(
        prof.q1_force, prof.q2_force, prof.gravity, prof.torque_map, prof.actuated_slope,
        prof.com, prof.com1, prof.com2, prof.swing_foot, th, d1, d2,
        theta_start, theta_end, w, d, impact, biped.mass, biped.gravity, *fixed,
    )  # fmt: skip
    node_scalars, node_vectors, step_values, stacked, scaled, flags = values
    return dict(
        rows=rows,
        parameters=P,
        nodes=nodes,
        d=d,
        theta_start=theta_start,
        theta_end=theta_end,
        w=w,
        q1=q1,
        coefficients=coefficients,
        th=th,
        profile=prof,
        layout=layout,
        inequalities=inequalities,
        node_scalars=node_scalars,
        node_vectors=node_vectors,
        step_values=step_values,
        stacked=stacked,
        scaled=scaled,
        flags=flags,
    )


def _status(path: dict, k: int) -> tuple[bool, str, bool]:
    """``(ok, reason, fatal)`` of step k of a path; a fatal step is a failed evaluation."""
    return status_of(path["flags"][k], path["layout"])


def status_of(flags: np.ndarray, layout: list) -> tuple[bool, str, bool]:
    """``(ok, reason, fatal)`` of a step from its flags of :func:`kernels.step_margins
    <bipedknee.gait.kernels.step_margins>` and the problem's margin ``layout`` (name, start, end)."""
    defined, exists, singular, bad = flags.tolist()
    if not defined:
        return False, "f(q1_end) = 0: the impact ratio delta is undefined", True
    if singular:
        return False, "LinAlgError: the torque map D_Gamma is singular on the path", True
    if bad >= 0:
        name = next(name for name, i, j in layout if i <= bad < j)
        return False, f"non-finite values in constraint {name}", False
    if not exists:
        return False, "no periodic orbit (sigma^2 <= 0 or f <= 0 somewhere)", False
    return True, "", False


_COST = kernels.STEP_VALUES.index("cost")
_NODE_VECTORS = tuple(kernels.NODE_VECTORS.items())
_STEP_VECTORS = tuple(kernels.STEP_VECTORS.items())


def _scaled_step(problem: GaitProblem, path: dict, k: int, nodes: int) -> ScaledStep:
    ok, reason, fatal = _status(path, k)
    if fatal:
        return ScaledStep.of(failed_evaluation(problem, path["parameters"][k], nodes, reason))
    row, ni = path["scaled"][k], path["inequalities"]
    cost = float(path["step_values"][k, _COST])
    return ScaledStep(path["parameters"][k], ok, reason, cost, row[:ni], row[ni:])


def _step_evaluation(problem: GaitProblem, path: dict, k: int, nodes: int) -> StepEvaluation:
    ok, reason, fatal = _status(path, k)
    p = path["parameters"][k]
    if fatal:
        return failed_evaluation(problem, p, nodes, reason)
    n = path["nodes"]
    nodal = dict(zip(kernels.NODE_SCALARS, path["node_scalars"][k].T.copy()))
    vectors = {name: path["node_vectors"][k, :, i:j].copy() for name, (i, j) in _NODE_VECTORS}
    step = dict(zip(kernels.STEP_VALUES, path["step_values"][k].tolist()))
    per_step = {name: path["step_values"][k, i:j].copy() for name, (i, j) in _STEP_VECTORS}
    row, ni = path["stacked"][k], path["inequalities"]
    prof = path["profile"]
    profile = _unchecked(
        PathProfile, **{f.name: getattr(prof, f.name)[k * n : (k + 1) * n] for f in fields(prof)}
    )
    zd = _unchecked(
        ZeroDynamics,
        q1=path["q1"][k],
        f=nodal["f"],
        phi=nodal["phi"],
        delta=step["delta_orbit"],
        sigma_minus_squared=step["sigma_minus_squared"],
        sigma_squared=nodal["sigma_squared"],
        dq1=nodal["dq1_orbit"],
        ddq1=nodal["ddq1_orbit"],
        t=nodal["t"],
        period=step["period_orbit"],
    )
    theta_start, theta_end = path["theta_start"][k], path["theta_end"][k]
    return StepEvaluation(
        parameters=p,
        ok=ok,
        reason=reason,
        cost=step["cost"],
        step_length=float(path["d"][k]),
        period=step["period"],
        speed=step["speed"],
        delta=step["delta"],
        theta_end=theta_end,
        theta_start=theta_start,
        virtual_constraints=_unchecked(
            VirtualConstraints,
            q1_start=float(theta_start[4]),
            q1_end=float(theta_end[4]),
            coefficients=path["coefficients"][k],
        ),
        post_impact_rate=path["w"][k],
        q1_rate_end=float(nodal["dq1"][-1]),
        profile=profile,
        zero_dynamics=zd,
        theta=path["th"][k],
        dtheta=vectors["dtheta"],
        ddtheta=vectors["ddtheta"],
        torques=vectors["torques"],
        actuated_velocity=vectors["actuated_velocity"],
        ground_reaction=vectors["ground_reaction"],
        energies=per_step["energies"],
        impulse=per_step["impulse"],
        rear_foot_velocity=per_step["rear"],
        landing_velocity=per_step["landing"],
        margins={name: row[i:j] for name, i, j in path["layout"]},
        scaled_inequalities=path["scaled"][k, :ni],
        scaled_equalities=path["scaled"][k, ni:],
    )


def failed_margins(problem: GaitProblem, nodes: int) -> dict[str, np.ndarray]:
    """Margins of -1 (scaled) with the sizes of a problem's constraint groups."""
    sizes = margin_sizes(problem.dense_points(nodes))
    return {name: -spec.scale * np.ones(sizes[name]) for name, spec in problem.specs.items()}
