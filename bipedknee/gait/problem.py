"""The gait problem of the seed's section IV, built apart from its solution with SciPy.

Free parameters (the seed's reduction of its boundary parameters):

* the final configuration, through the step length ``d``, the knee angles ``theta1``, ``theta4``
  and the trunk angle ``q5`` at impact; the inverse geometric model puts the swing foot on the
  ground at ``(d, 0)``, which fixes ``q1`` and the hip angles;
* the final slopes ``d theta_j / d q1`` (j = 1..4);
* with Bezier virtual constraints of degree M (``GaitOptions.bezier_degree`` 4..8), the offsets
  ``alpha{j}_{k}`` of their interior control points k = 2..M-2 of each joint j from the cubic's
  (:func:`interior_names`).

The impact and the leg exchange then give the initial configuration and slopes (eqs. 4-5), so the
gait is cyclic by construction, and the periodic orbit has ``sigma-^2 = Phi_end / (1 - delta^2)``.
With the step length fixed by the user, ``d`` leaves the parameters. The evaluation of a step
(zero dynamics, torques, margins) is in :mod:`bipedknee.gait.evaluation`.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..model.biped import Biped
from . import constraints, kernels
from .evaluation import Evaluator, ScaledStep, StepEvaluation
from .fast_profile import fast_profile
from .options import GaitOptions
from .virtual_constraints import interior_names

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

#: Bound on the offsets of the Bezier interior control points from the cubic's [rad]: a control
#: point moves the path by at most ``max_s B_k^M(s)`` of its offset (0.375 for M = 4, 0.31 for
#: M = 6, 0.27-0.31 for M = 8), so 2 rad lets the path leave the cubic by 0.55-0.75 rad inside
#: the step, about half the hip range and beyond the knee ranges: the box does not bind any gait
#: the joint stops allow (the optima of degree 8 at 0.6-1.4 m/s have offsets of 0.83 rad at most).
BEZIER_OFFSET_BOUND = 2.0

#: Perturbation scale of the interior offsets in the restarts of :meth:`GaitProblem.initial_guess`
#: [rad] (the angles' 0.05).
BEZIER_OFFSET_PERTURBATION = 0.05


@dataclass(frozen=True)
class ConstraintSpec:
    """One constraint group (``g >= 0`` or ``g = 0``) of a problem: its declaration in
    :data:`bipedknee.gait.constraints.GROUPS` and its scale resolved for the problem.

    Attributes:
        group: The declaration (name, unit, kind, equation, doc, thresholds, reference).
        scale: Normalisation of the margins in the optimiser and in ``max_violation``
            (``group.scale_of(problem)``).
    """

    group: constraints.ConstraintGroup
    scale: float

    @property
    def name(self) -> str:
        """Group name."""
        return self.group.name

    @property
    def unit(self) -> str:
        """Unit of the margins."""
        return self.group.unit

    @property
    def kind(self) -> str:
        """``"ineq"`` or ``"eq"``."""
        return self.group.kind

    @property
    def doc(self) -> str:
        """What the constraint expresses."""
        return self.group.doc

    @property
    def equation(self) -> str:
        """The seed's equation number (``""``: none)."""
        return self.group.equation


class GaitProblem:
    """The parametric optimisation problem of one robot at one walking speed.

    Args:
        biped: The robot.
        speed: Walking speed [m/s].
        options: Gait options.
        stance: Stance leg of the seed's coordinates.

    Steps are evaluated by the one route of :mod:`bipedknee.gait.evaluation`, on the explicit
    kinematics of :class:`~bipedknee.gait.fast_profile.FastSingleSupport`.
    """

    def __init__(
        self,
        biped: Biped,
        speed: float,
        options: GaitOptions | None = None,
        stance: str = "left",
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
        self.fast = fast_profile(biped, stance)
        self.swing_foot_frame = biped.frame_id(biped.description.legs[self.swing].foot)
        m, g = biped.mass, biped.gravity
        self.weight = m * g
        #: C_W in the scaled objective is divided by 1 % of the weight: values of order 1-10 over
        #: the study's speeds, so that SLSQP's one tolerance (``options.tolerance``, its ftol)
        #: means the same on the objective and on the normalised constraints
        self.cost_scale = 0.01 * self.weight
        self.fixed_step = self.options.step_length
        #: Degree of the virtual constraints (3: the seed's cubic; 4-8: Bezier).
        self.degree = self.options.bezier_degree
        self.parameter_names = tuple(
            n for n in PARAMETER_NAMES if not (n == "step_length" and self.fixed_step is not None)
        ) + interior_names(self.degree)
        #: The constraint groups of the problem (:mod:`bipedknee.gait.constraints`), by name, with
        #: their scales resolved for this problem.
        self.specs = OrderedDict(
            (g.name, ConstraintSpec(g, g.scale_of(self)))
            for g in constraints.groups_of(self.options)
        )
        self._cache: OrderedDict[bytes, StepEvaluation] = OrderedDict()
        self._scaled_cache: OrderedDict[bytes, ScaledStep] = OrderedDict()
        self._jac_cache: dict[bytes, tuple] = {}
        self._rows = _row_blocks(self.options) if self.options.row_interval else None
        #: The evaluation of the problem's steps (it owns the kernels' constants).
        self.evaluator = Evaluator(self)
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
        offset = (-BEZIER_OFFSET_BOUND, BEZIER_OFFSET_BOUND)
        return [
            b.get(n, offset if n.startswith("alpha") else (-15.0, 15.0))
            for n in self.parameter_names
        ]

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
        values.update(dict.fromkeys(interior_names(self.degree), 0.0))
        p = np.array([values[n] for n in self.parameter_names])
        if variant:
            rng = np.random.default_rng(1000 + variant)
            scale = np.array(
                [
                    0.04
                    if n == "step_length"
                    else BEZIER_OFFSET_PERTURBATION
                    if n.startswith("alpha")
                    else 0.05
                    if not n.startswith("slope")
                    else 0.5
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
        col = {n: i for i, n in enumerate(self.parameter_names)}
        d = P[:, col["step_length"]] if "step_length" in col else np.full(len(P), self.fixed_step)
        knees = P[:, [col["theta1_end"], col["theta4_end"]]]
        slopes = P[:, [col[f"slope{j}_end"] for j in range(1, 5)]]
        return d, knees, P[:, col["q5_end"]], slopes

    def offsets(self, p: np.ndarray) -> np.ndarray:
        """Offsets of the Bezier interior control points from the cubic's, (4, M - 3) [rad]
        ((4, 0) for the cubic)."""
        col = {n: i for i, n in enumerate(self.parameter_names)}
        p = np.asarray(p, dtype=float)
        return p[[col[n] for n in interior_names(self.degree)]].reshape(4, self.degree - 3)

    # ------------------------------------------------------------------ geometry
    def final_configuration(self, d: float, knees: np.ndarray, q5: float) -> np.ndarray:
        """Inverse geometric model: Theta at impact with the swing foot at (d, 0).

        Raises:
            InvalidInput: The legs cannot reach both feet (d outside ``[|L1 - L4|, L1 + L4]``).
        """
        d = np.array([d], dtype=float)
        theta, reach, (lo, hi) = self.final_configurations(d, np.reshape(knees, (1, 2)), [q5])
        if not reach[0]:
            raise InvalidInput("step_length", d[0], f"a length in ({lo[0]:.3f}, {hi[0]:.3f}) m")
        return theta[0]

    def final_configurations(self, d: np.ndarray, knees: np.ndarray, q5: np.ndarray):
        """:meth:`final_configuration` for several steps: ``(theta (B, 5), reachable (B,), (lower
        (B,), upper (B,)))``, where the step lengths d must lie in (lower, upper) [m]."""
        hip = self.fast.leg_hips(np.asarray(knees, dtype=float).ravel())
        theta, reach, lower, upper = kernels.inverse_geometry(
            hip,
            np.ascontiguousarray(d, dtype=float),  # C-contiguous: one compiled version
            np.ascontiguousarray(knees, dtype=float),
            np.ascontiguousarray(q5, dtype=float),
        )
        return theta, reach, (lower, upper)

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

        All steps are evaluated together: one Pinocchio pass over all their nodes, and compiled
        array kernels over all steps (:mod:`bipedknee.gait.evaluation`).
        """
        return self._cached(self._cache, self.evaluator.full, P, nodes)

    def scaled_batch(self, P, nodes: int | None = None) -> list[ScaledStep]:
        """What the optimiser reads of the steps of P (rows): cost, scaled margins and status.

        The same values as :meth:`evaluate_batch`, without building each step's arrays (the
        objective, the constraints and their finite differences are computed this way).
        """
        return self._cached(self._scaled_cache, self.evaluator.scaled, P, nodes)

    def _cached(self, cache: OrderedDict, compute, P, nodes: int | None) -> list:
        P = np.asarray(P, dtype=float)
        if P.ndim == 1:
            P = P[None]
        if P.ndim != 2 or P.shape[1] != self.size:
            raise InvalidInput(
                "parameters", P.shape, f"vectors of {self.size} values {self.parameter_names}"
            )
        suffix = self._key_suffix(nodes)
        keys = [p.tobytes() + suffix for p in P]
        out = [cache.get(k) for k in keys]
        todo = [i for i, ev in enumerate(out) if ev is None]
        if todo:
            self.evaluations += len(todo)
            rows = P if len(todo) == len(P) else P[todo]
            for i, ev in zip(todo, compute(rows, nodes or self.options.nodes)):
                out[i] = cache[keys[i]] = ev
            while len(cache) > 128:
                cache.popitem(last=False)
        return out

    def _key_suffix(self, nodes: int | None) -> bytes:
        """The node count's part of a cache key."""
        return int(nodes or self.options.nodes).to_bytes(4, "little")  # not % 256: 272 is not 16

    # ------------------------------------------------------------------ scaled problem
    def objective(self, p) -> float:
        """Scaled objective C_W / (0.01 m g) (a step that cannot be built costs 1000)."""
        return self._objective_value(self.scaled(p))

    def scaled(self, p, nodes: int | None = None) -> ScaledStep:
        """What the optimiser reads of the step of p (:meth:`scaled_batch`)."""
        p = np.asarray(p, dtype=float)
        hit = self._scaled_cache.get(p.tobytes() + self._key_suffix(nodes))
        return hit if hit is not None else self.scaled_batch(p[None], nodes)[0]

    def _objective_value(self, ev: StepEvaluation | ScaledStep) -> float:
        return ev.cost / self.cost_scale if math.isfinite(ev.cost) else 1000.0

    def inequalities(self, p) -> np.ndarray:
        """Scaled inequality margins (>= 0 when satisfied)."""
        return self.scaled(p).scaled_inequalities.copy()

    def equalities(self, p) -> np.ndarray:
        """Scaled equality residuals."""
        return self.scaled(p).scaled_equalities.copy()

    def violation(self, p, nodes: int | None = None) -> float:
        """Largest scaled constraint violation at p (on ``nodes`` nodes, default the
        optimiser's): :func:`bipedknee.gait.constraints.max_violation` of the step's row (the
        route hands the optimiser finite margins only, so this is never NaN)."""
        ev = self.scaled(p, nodes)
        return constraints.max_violation(ev.scaled_inequalities, ev.scaled_equalities)

    def finite_differences(self, p, measure) -> tuple[np.ndarray, np.ndarray]:
        """Value and forward-difference Jacobian of ``measure(step) -> (m,) array`` at p.

        The perturbed parameter vectors (relative steps of 1e-6, pointing inside the bounds) are
        evaluated as one batch (:meth:`scaled_batch`); ``measure`` reads a :class:`ScaledStep
        <bipedknee.gait.evaluation.ScaledStep>` (cost, ok, reason and the scaled margins).

        Returns:
            ``(value (m,), jacobian (m, size))``.
        """
        p = np.asarray(p, dtype=float)
        hi = np.array(self.bounds())[:, 1]
        steps = 1e-6 * np.maximum(1.0, np.abs(p))
        steps = np.where(p + steps > hi, -steps, steps)
        values = np.array(
            [measure(ev) for ev in self.scaled_batch(np.vstack([p, p + np.diag(steps)]))]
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
            ni = self.scaled(p).scaled_inequalities.size
            if len(self._jac_cache) > 8:
                self._jac_cache.clear()
            # contiguous copies: SciPy's SLSQP misreads strided views of one array
            self._jac_cache[key] = tuple(
                np.ascontiguousarray(j) for j in (jac[0], jac[1 : 1 + ni], jac[1 + ni :])
            )
        return self._jac_cache[key]

    def optimizer_rows(self, p) -> np.ndarray:
        """The inequality rows handed to SLSQP at p (``GaitOptions.row_interval``), (r,) int.

        Every margin of a boundary group, and of each path curve (one group's margins of one
        joint along the check points) the smallest in each run of ``row_interval`` consecutive
        check points at p, in row order; every row when ``row_interval`` is 0. The rows' smallest
        value is the smallest margin of the whole row.
        """
        if self._rows is None:
            return np.arange(self.layout.inequalities)
        always, blocks = self._rows
        row = self.scaled(p).scaled_inequalities
        padded = np.append(row, np.inf)[blocks]  # the blocks' padding points at the inf
        chosen = blocks[np.arange(len(blocks)), np.argmin(padded, axis=1)]
        return np.sort(np.concatenate([always, chosen]))

    def optimizer_inequalities(self, p) -> np.ndarray:
        """The scaled inequality margins of :meth:`optimizer_rows` at p."""
        return self.inequalities(p)[self.optimizer_rows(p)]

    def optimizer_inequality_jacobian(self, p) -> np.ndarray:
        """Forward-difference Jacobian of the rows of :meth:`optimizer_rows` chosen at p (each
        row the gradient of the margin it is at p)."""
        return np.ascontiguousarray(self.inequality_jacobian(p)[self.optimizer_rows(p)])

    @property
    def layout(self) -> constraints.Layout:
        """Where each group's margins sit in the row (:func:`bipedknee.gait.constraints.layout`)."""
        return constraints.layout(self.options, self.options.check_points)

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


def _row_blocks(options: GaitOptions) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the boundary groups' margins, and the runs of ``options.row_interval`` check
    points of every path curve as a padded (blocks, row_interval) matrix of rows (padding: the
    number of inequalities, one past their end) for :meth:`GaitProblem.optimizer_rows`.

    A path group has ``size(m + 1) - size(m) = w`` margins more per check point (1, or 4 for
    the joints' groups, point-major); its curve j is its margins ``j, j + w, j + 2 w, ...``.
    """
    layout = constraints.layout(options, options.check_points)
    m, k = layout.points, options.row_interval
    always: list[int] = []
    blocks: list[np.ndarray] = []
    for group, start, stop in layout.entries:
        if group.kind != "ineq":
            continue
        width = group.size(m + 1) - group.size(m)
        if width == 0:
            always += range(start, stop)
            continue
        for j in range(width):
            curve = np.arange(start + j, stop, width)
            for first in range(0, curve.size, k):
                block = np.full(k, layout.inequalities, dtype=np.int64)  # the padding
                part = curve[first : first + k]
                block[: part.size] = part
                blocks.append(block)
    return np.array(always, dtype=np.int64), np.array(blocks, dtype=np.int64).reshape(-1, k)
