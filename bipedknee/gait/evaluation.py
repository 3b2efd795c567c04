"""Evaluation of gait steps: boundary, zero dynamics, torques and constraint margins.

The one route of every evaluation, for the optimiser and for the output grid alike: several
parameter vectors at once (the finite differences of the optimiser evaluate a parameter vector
and its perturbations together), through three fused compiled calls (:mod:`bipedknee.gait.kernels.lane`)
around the two loops of Pinocchio calls of the fast single-support kinematics
(:meth:`FastSingleSupport.impact_calls <bipedknee.gait.fast_profile.FastSingleSupport.impact_calls>` and
:meth:`~bipedknee.gait.fast_profile.FastSingleSupport.tree_calls`):

1. :func:`~bipedknee.gait.kernels.lane_start`: the final configuration by the inverse geometric model
   and the tree angles of the distinct ones;
2. :func:`~bipedknee.gait.kernels.lane_path`: the impact per unit pre-impact rate, the leg exchange,
   the initial state and the virtual constraints with their tree angles on the nodes;
3. :func:`~bipedknee.gait.kernels.lane_margins`: the path profile, the periodic zero dynamics, the
   torques and every margin, of which it returns what the optimiser reads (cost, scaled margins
   and flags: a :class:`ScaledStep`); a full :class:`StepEvaluation` makes its two calls
   (:func:`~bipedknee.gait.kernels.profile_post` and :func:`~bipedknee.gait.kernels.step_margins`) apart,
   to keep every per-node array.

Every step reports its own status (:class:`~bipedknee.gait.kernels.layout.Status` and the flags of
:func:`~bipedknee.gait.kernels.step_margins`): a step that cannot be built (a parameter that is not
finite, legs that cannot reach, a knee outside its map, a singular impact, q1 not decreasing)
gives a failed evaluation with the reason and finite violated margins, never an exception, and
the other steps of its batch are evaluated as if it were not there. The :class:`Evaluator` of a
problem owns every constant the kernels read.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..exceptions import AssemblyError
from ..model.biped import LEG_EXCHANGE
from . import constraints, kernels
from .kernels.boundary import SLOPE_RATE_GUARD
from .kernels.layout import (
    MARGIN_GROUPS,
    NODE_SCALARS,
    NODE_VECTORS,
    STEP_VALUES,
    End,
    Flag,
    NodeVector,
    PathColumn,
    Status,
    StepValue,
)
from .profile import PathProfile
from .virtual_constraints import (
    VirtualConstraints,
    bernstein,
    bezier_control_points,
    interior_names,
)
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


def _unchecked(cls, **values):
    """An instance of a frozen dataclass built without its ``__init__`` checks, for the views of
    one step into arrays that were built, and checked, for the whole batch."""
    out = object.__new__(cls)
    out.__dict__.update(values)
    return out


class _Constants(NamedTuple):
    """The fixed arguments of the kernels for one problem on one number of nodes."""

    start: tuple  # of lane_start, after P: columns, fixed step, leg-shape table
    angles: tuple  # the tree angles (A_y and the knee tables)
    path: tuple  # of lane_path, after the impact calls: leg exchange, nodes, Bezier basis, angles
    robot: tuple  # mass, gravity, actuator rows
    grids: tuple  # W, L, Lf
    margins: tuple  # limits, settings, offsets, inverse scales
    layout: tuple  # (name, start, end) of each group in the row of margins
    inequalities: int  # margins of the row before the equalities


#: ``exact_hips`` of :func:`~bipedknee.gait.kernels.lane_start` when none is given.
_NO_HIPS = np.empty((0, 2))
_OK, _LEG_TABLE = int(Status.OK), int(Status.LEG_TABLE)
_DEFINED, _EXISTS = int(Flag.DELTA_DEFINED), int(Flag.ORBIT_EXISTS)
_SINGULAR, _BAD = int(Flag.TORQUE_MAP_SINGULAR), int(Flag.BAD_MARGIN)


class Evaluator:
    """The evaluation of a problem's steps (see the module docstring).

    Reads only the problem's public description: the robot and its fast single-support
    kinematics, the stance, the speed, the options, the parameter names and the constraint
    groups (``problem.specs``).

    Args:
        problem: The gait problem.
    """

    def __init__(self, problem: GaitProblem):
        self.problem = problem
        self.fast = problem.fast
        self._constants: dict[int, _Constants] = {}

    # ------------------------------------------------------------------ constants
    def constants(self, nodes: int) -> _Constants:
        """The kernels' fixed arguments on ``nodes`` nodes (built once per node count)."""
        if nodes not in self._constants:
            self._constants[nodes] = self._build_constants(nodes)
        return self._constants[nodes]

    def _build_constants(self, nodes: int) -> _Constants:
        problem, fast, biped = self.problem, self.fast, self.problem.biped
        points = problem.options.check_points
        # the registry's row: inequalities first, then equalities (the optimiser's two vectors
        # are slices of one row)
        row = constraints.layout(problem.options, points)
        offsets = row.offsets(MARGIN_GROUPS)
        scales = row.scales(problem)
        settings = constraints.settings_of(problem)
        index = {n: i for i, n in enumerate(problem.parameter_names)}
        columns = [index.get("step_length", -1), index["theta1_end"], index["theta4_end"]]
        columns += [index["q5_end"]] + [index[f"slope{j}_end"] for j in range(1, 5)]
        columns += [index[n] for n in interior_names(problem.degree)]
        fixed_step = np.nan if problem.fixed_step is None else float(problem.fixed_step)
        centre = 0.5 * (problem.upper + problem.lower)
        radius = 0.5 * (problem.upper - problem.lower)
        angles = fast.angle_tables
        return _Constants(
            start=(np.array(columns, dtype=np.int64), fixed_step, *fast.leg_table),
            angles=angles,
            path=(
                LEG_EXCHANGE,
                chebyshev_nodes(nodes),
                interior_basis(problem.degree, nodes),
                *angles,
            ),  # fmt: skip
            robot=(biped.mass, biped.gravity, fast.S),
            grids=(
                cumulative_integration_matrix(nodes),
                interpolation_matrix(nodes, points),
                interpolation_matrix(nodes, OVERSAMPLING * nodes + 1),
            ),
            margins=(
                np.array([centre, radius], dtype=float),
                settings,
                offsets,
                1.0 / scales,
            ),
            layout=tuple((g.name, start, stop) for g, start, stop in row.entries),
            inequalities=row.inequalities,
        )

    # ------------------------------------------------------------------ the route
    def scaled(self, P: np.ndarray, nodes: int) -> list[ScaledStep]:
        """Cost, scaled margins and status of the steps of P (rows) on ``nodes`` nodes."""
        return self._run(P, nodes, full=False)

    def full(self, P: np.ndarray, nodes: int) -> list[StepEvaluation]:
        """Full evaluations of the steps of P (rows) on ``nodes`` nodes."""
        return self._run(P, nodes, full=True)

    def _run(self, P: np.ndarray, nodes: int, full: bool) -> list:
        P = np.ascontiguousarray(P, dtype=float)  # one compiled layout of the kernels
        if not P.flags.writeable:  # a read-only array (a gait's parameters) is another type
            P = P.copy()
        fast, c = self.fast, self.constants(nodes)
        status, ends, index, X_end, J_end = kernels.lane_start(P, *c.start, _NO_HIPS, *c.angles)
        codes = status.tolist()  # plain integers: a NumPy comparison with an enum costs 3 us
        reasons: dict[int, str] = {}
        if _LEG_TABLE in codes:
            status, ends, index, X_end, J_end = self._exact_hips(P, c, status, reasons)
            codes = status.tolist()
        rows, path, bad_node = [], None, None
        if _OK in codes:
            rows, bad_node, path, X, J, DX, DDX = kernels.lane_path(
                status, ends, index, J_end, *fast.impact_calls(X_end), *c.path
            )
            codes = status.tolist()  # completed by lane_path
        out: list = [None] * len(P)
        if len(rows):
            tree = fast.tree_calls(X, DX, DDX)
            args = (X, J, DX, DDX, *tree, *c.robot, rows, ends, path, *c.grids, *c.margins)
            if full:  # lane_margins in two calls, to keep every array
                profile = kernels.profile_post(X, J, DX, DDX, *tree, *c.robot)
                values = kernels.step_margins(
                    profile, path, ends[rows], *c.robot[:2], c.grids, *c.margins
                )
                for k, b in enumerate(rows.tolist()):
                    if codes[b] == _OK:
                        out[b] = self._evaluation(P[b], nodes, k, ends[b], path, X, profile, values)
            else:
                cost, scaled, flags = kernels.lane_margins(*args)
                ni, problem = c.inequalities, self.problem
                for k, (b, f, cb) in enumerate(zip(rows.tolist(), flags.tolist(), cost.tolist())):
                    if codes[b] != _OK:
                        continue
                    ok, reason, fatal = status_of(f, c.layout)
                    if fatal:
                        out[b] = ScaledStep.of(failed_evaluation(problem, P[b], nodes, reason))
                    else:
                        row = scaled[k]
                        out[b] = ScaledStep(P[b], ok, reason, cb, row[:ni], row[ni:])
        for b, code in enumerate(codes):
            if code != _OK:
                ev = self._failed(
                    b, P[b], nodes, code, ends[b], reasons.get(b), path, rows, bad_node
                )
                out[b] = ev if full else ScaledStep.of(ev)
        return out

    def _exact_hips(self, P, c: _Constants, status, reasons: dict):
        """:func:`~bipedknee.gait.kernels.lane_start` again with the exact hips (the kinematics) of
        the steps whose knees lie outside the leg-shape interpolant; ``reasons`` receives the
        failure of a step whose kinematics cannot be assembled there."""
        d, knees, q5, _ = self.problem.unpack_many(P)
        exact = np.full((2 * len(P), 2), np.nan)
        for b in np.flatnonzero(status == Status.LEG_TABLE).tolist():
            theta = np.zeros((2, 5))
            theta[:, 0] = knees[b]
            try:
                exact[2 * b : 2 * b + 2] = self.fast.hip_position(theta)
            except AssemblyError as exc:
                reasons[b] = f"AssemblyError: {exc}"
        return kernels.lane_start(P, *c.start, exact, *c.angles)

    def _failed(self, b, p, nodes, code, end, reason, path, rows, bad_node) -> StepEvaluation:
        """The failed evaluation of a step stopped with status ``code`` before its margins."""
        problem = self.problem
        theta_end = end[End.THETA_END : End.THETA_END + 5]
        if code == Status.NOT_FINITE:
            reason = f"non-finite parameters {p.tolist()}"
        elif code == Status.UNREACHABLE:
            d, lower, upper = end[End.D], end[End.REACH_LOWER], end[End.REACH_UPPER]
            reason = (
                f"InvalidInput: step_length = {float(d)!r} is not valid: expected a length in "
                f"({lower:.3f}, {upper:.3f}) m"
            )
        elif code == Status.KNEE_MAP_END:
            reason = self._knee_error(theta_end)
        elif code == Status.SINGULAR_IMPACT:
            reason = (
                f"LinAlgError: singular impact system at Theta = {theta_end.tolist()} (eqs. 4-5)"
            )
        elif code == Status.KNEE_MAP_PATH:
            k, node = int(np.searchsorted(rows, b)), int(bad_node[b])
            reason = self._knee_error(path[k, node, PathColumn.THETA : PathColumn.THETA + 5])
        elif code == Status.Q1_NOT_DECREASING:
            theta_start = end[End.THETA_START : End.THETA_START + 5]
            q1s, q1e = theta_start[4], theta_end[4]
            ev = failed_evaluation(
                problem,
                p,
                nodes,
                f"q1 does not decrease over the step ({q1s:.3f} -> {q1e:.3f})",
                step_length=float(end[End.D]),
                theta_end=theta_end.copy(),
                theta_start=theta_start.copy(),
                post_impact_rate=end[End.W : End.W + 5].copy(),
            )
            ev.margins["step_angle"] = constraints.step_angle_margin(
                q1s, q1e, problem.options.min_step_angle
            )
            return _with_scaled(problem, ev)
        return failed_evaluation(problem, p, nodes, reason or "")

    def _virtual_constraints(self, end, theta_start, theta_end) -> VirtualConstraints:
        """The virtual constraints of a step whose path was built, from its boundary ``end``."""
        degree = self.problem.degree
        if degree == 3:
            return _unchecked(
                VirtualConstraints,
                q1_start=float(theta_start[4]),
                q1_end=float(theta_end[4]),
                coefficients=end[End.COEFFICIENTS : End.COEFFICIENTS + 16].reshape(4, 4).copy(),
                family="cubic",
                control_points=None,
            )
        w = end[End.W : End.W + 5]
        slope_start = w[:4] / w[4] if abs(w[4]) > SLOPE_RATE_GUARD else np.zeros(4)
        offsets = end[End.OFFSETS : End.OFFSETS + 4 * (degree - 3)]
        points = bezier_control_points(
            theta_start[4], theta_end[4], theta_start[:4], slope_start, theta_end[:4],
            end[End.SLOPE_END : End.SLOPE_END + 4], offsets,
        )  # fmt: skip
        return VirtualConstraints.bezier(theta_start[4], theta_end[4], points)

    def _knee_error(self, theta: np.ndarray) -> str:
        """The error of the knee maps at a configuration outside them."""
        try:
            self.fast.configuration(theta)
        except AssemblyError as exc:
            return f"AssemblyError: {exc}"
        return "AssemblyError: a knee angle lies outside its knee map"  # pragma: no cover

    def _evaluation(self, p, nodes, k, end, path, X, profile, values) -> StepEvaluation:
        """The full evaluation of the k-th step evaluated (its boundary ``end``)."""
        node_scalars, node_vectors, step_values, stacked, scaled, flags = values
        c = self.constants(nodes)
        ok, reason, fatal = status_of(flags[k].tolist(), c.layout)
        if fatal:
            return failed_evaluation(self.problem, p, nodes, reason)
        n = nodes
        nodal = dict(zip(NODE_SCALARS, node_scalars[k].T.copy()))
        vectors = {
            name: node_vectors[k, :, getattr(NodeVector, name.upper()) :][:, :width].copy()
            for name, width in NODE_VECTORS.items()
        }
        step = {}
        for name, width in STEP_VALUES.items():
            i = getattr(StepValue, name.upper())
            step[name] = float(step_values[k, i]) if width == 1 else step_values[k, i : i + width]
        row, ni = stacked[k], c.inequalities
        rows = slice(k * n, (k + 1) * n)
        prof = _unchecked(
            PathProfile, **{f: a[rows] for f, a in zip(_PROFILE_FIELDS, (X, *profile))}
        )
        zd = _unchecked(
            ZeroDynamics,
            q1=path[k, :, PathColumn.THETA + 4].copy(),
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
        theta_start = end[End.THETA_START : End.THETA_START + 5].copy()
        theta_end = end[End.THETA_END : End.THETA_END + 5].copy()
        return StepEvaluation(
            parameters=p,
            ok=ok,
            reason=reason,
            cost=step["cost"],
            step_length=float(end[End.D]),
            period=step["period"],
            speed=step["speed"],
            delta=step["delta"],
            theta_end=theta_end,
            theta_start=theta_start,
            virtual_constraints=self._virtual_constraints(end, theta_start, theta_end),
            post_impact_rate=end[End.W : End.W + 5].copy(),
            q1_rate_end=float(nodal["dq1"][-1]),
            profile=prof,
            zero_dynamics=zd,
            theta=path[k, :, PathColumn.THETA : PathColumn.THETA + 5].copy(),
            dtheta=vectors["dtheta"],
            ddtheta=vectors["ddtheta"],
            torques=vectors["torques"],
            actuated_velocity=vectors["actuated_velocity"],
            ground_reaction=vectors["ground_reaction"],
            energies=step["energies"].copy(),
            impulse=step["impulse"].copy(),
            rear_foot_velocity=step["rear"].copy(),
            landing_velocity=step["landing"].copy(),
            margins={name: row[i:j] for name, i, j in c.layout},
            scaled_inequalities=scaled[k, :ni],
            scaled_equalities=scaled[k, ni:],
        )


#: The fields of a :class:`~bipedknee.gait.profile.PathProfile`: the tree points, then the outputs of
#: :func:`~bipedknee.gait.kernels.profile_post` in order.
_PROFILE_FIELDS = tuple(f.name for f in fields(PathProfile))


def interior_basis(degree: int, nodes: int) -> np.ndarray:
    """The interior Bernstein polynomials of degree ``degree`` and their first two derivatives at
    the Chebyshev nodes of a step, in the normalised q1 (``basis`` of
    :func:`~bipedknee.gait.kernels.bezier_offsets`): (3, nodes, degree - 3), empty for the cubic.

    The nodes of :func:`~bipedknee.gait.zero_dynamics.chebyshev_nodes` run from the start (+1)
    to the end (-1), at ``s = (1 - node) / 2`` of the step whatever its ends.
    """
    s = 0.5 * (1.0 - chebyshev_nodes(nodes))
    return np.ascontiguousarray(bernstein(degree, s)[:, :, 2 : degree - 1])


def status_of(flags, layout) -> tuple[bool, str, bool]:
    """``(ok, reason, fatal)`` of a step from its flags of :func:`kernels.step_margins
    <bipedknee.gait.kernels.step_margins>` (a list, by :class:`~bipedknee.gait.kernels.layout.Flag`) and
    the problem's margin ``layout`` (name, start, end); a fatal step is a failed evaluation."""
    defined, exists = flags[_DEFINED], flags[_EXISTS]
    singular, bad = flags[_SINGULAR], flags[_BAD]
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


def failed_margins(problem: GaitProblem, nodes: int) -> dict[str, np.ndarray]:
    """Margins of -1 (scaled) with the sizes of a problem's constraint groups."""
    sizes = constraints.sizes(problem.options, problem.options.check_points)
    return {name: -spec.scale * np.ones(sizes[name]) for name, spec in problem.specs.items()}
