"""Solving the free-trajectory gait problem with IPOPT, and checking the solution between its points.

The problem is :class:`~bipedknee.gait.collocation.FreeGaitProblem`; it starts from a
virtual-constraint gait at the same speed (:func:`initial_guess`): every such gait is a feasible
point of the free problem, so the free optimum costs at most its C_W.

**Solver.** IPOPT through ``cyipopt`` (``pip install "bipedknee[free]"``, the ``cyipopt-wheels``
manylinux wheel with IPOPT bundled): an interior-point method for large sparse NLPs that takes
the problem's exact sparse Jacobian (analytical derivatives of the dynamics and the impact,
:mod:`bipedknee.model.derivatives`) and the exact Hessian of its Lagrangian
(:mod:`bipedknee.gait.collocation_hessian`), so that it takes Newton steps; IPOPT's
limited-memory quasi-Newton Hessian is the other route (``GaitOptions.free_hessian``). SciPy's
SLSQP, which the virtual-constraint problem uses, factors dense matrices of the problem's size
(about 1500 x 2500 here) at every iteration.

**The check between the points** (:func:`~bipedknee.gait.free_check.integrate_intervals`): the solved torques (the quadratic
of each interval through its three points) drive the reduced dynamics from each interval's first
point over the interval (SciPy ``solve_ivp``, DOP853); the state miss at the interval's end, the
C_W of the integrated motion and every path constraint on the integrated motion at
``check_points`` equally spaced times are reported beside the collocated ones. A whole-step
open-loop integration would diverge on an unstable gait and is not the check.

**The cost that cannot be gamed** (:func:`solve_free`). C_W is the composite Simpson rule on
eighths of each interval along the scheme's interpolants, and the objective adds the torque-rate
term ``rho / d int |dGamma/dt|^2 dt``. Without the term the optimiser games even that
quadrature: measured on the revolute robot at 1.0 m/s, 20 intervals, from rho = 1e-5 down by
decades, the collocated and the integrated C_W are 30.77 / 30.78, 27.40 / 27.52 (1e-6),
25.25 / 26.59 (1e-7: 5 % apart, and the integrated motion dips 0.1 mm below the clearance) and
23.58 / 28.84 J/m (1e-8: 22 % apart), the torques growing where the joint rates nearly vanish.
So the first solve uses ``torque_rate_weight``, and a continuation divides it by
:data:`WEIGHT_FACTOR` from the previous solution for as long as the per-interval integration
passes its check (:func:`rejection`: ``free_cost_tolerance`` between the integrated and the
collocated C_W, the state misses, every path constraint on the integrated motion) and the
integrated C_W falls; then the mesh is doubled at the kept weight (:func:`refined_guess`), and on
the finer mesh the continuation is tried again from that weight: the gaming is a property of the
mesh (on 40 intervals a weight refused on 20 may pass), so weight and mesh are converged together
(:func:`run_free`, ``free_alternate``). It ends when neither the last doubling nor the lower
weights after it change the integrated C_W by more than ``free_refine_tolerance``, or on a limit,
and records which (:class:`FreeStop`, ``metrics["free_trajectory"]["stop"]``). The reported C_W
is always the integrated motion's, the collocated one beside it, and every solve is recorded
(``metrics["free_trajectory"]["stages"]``).

**Stability.** The criterion delta of eq. (29) is a property of the hybrid zero dynamics of
virtual constraints; a free gait has none, so no delta is reported for it (``None``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .._validation import as_count, as_positive
from ..exceptions import GaitNotFound, InvalidInput
from .collocation import (
    FreeGaitProblem,
    _hermite_slopes,
    _hermite_weights,
    _quadratic_weights,
)
from .free_check import (  # noqa: F401  (re-exported: their old module path)
    INTEGRATION_ATOL,
    INTEGRATION_RTOL,
    NO_DELTA,
    SCHEME,
    IntervalCheck,
    _constraint_entries,
    build_free_gait,
    check_free_gait,
    free_record,
    impact_margins,
    integrate_intervals,
    path_margins,
    torque_on_interval,
)

_INSTALL_HINT = (
    'the free-trajectory gait needs IPOPT through cyipopt: pip install "bipedknee[free]" '
    "(the cyipopt-wheels wheel bundles IPOPT)"
)

#: IPOPT's tolerance on the scaled KKT conditions (its ``tol``): the objective is C_W / (0.01 m g)
#: of order 1-10, so 1e-6 is far below the 0.5 % mesh error.
SOLVER_TOLERANCE = 1e-6

#: IPOPT's tolerance on the scaled constraint violation (``constr_viol_tol``): the rows are
#: normalised by their groups' scales (1e-6 of 1 cm of clearance is 10 nanometres).
CONSTRAINT_TOLERANCE = 1e-7

#: Most IPOPT iterations of one solve (a limited-memory Hessian needs more than Newton's).
MAX_SOLVER_ITERATIONS = 3000

#: IPOPT's options, silent (the Hessian is ``GaitOptions.free_hessian``'s).
IPOPT_OPTIONS = {"print_level": 0, "sb": "yes"}

#: The barrier strategy of each Hessian route. Newton steps: Fiacco-McCormick's monotone
#: barrier from ``mu_init = 1e-3`` (the warm start is feasible to 1e-2 of the scaled rows), measured
#: on the revolute robot at 1.0 m/s, 20 intervals, from the cubic gait: 53 iterations against 115
#: with the adaptive barrier, 71 from IPOPT's default ``mu_init = 0.1``; 1e-4 stopped in another
#: local optimum (C_W 30.77 against 30.68 J/m). The limited-memory route keeps the adaptive barrier
#: (monotone measured slower there: 11-19 s against 7-9 s on a quiet machine).
ROUTE_IPOPT_OPTIONS = {
    "exact": {"hessian_approximation": "exact", "mu_strategy": "monotone", "mu_init": 1e-3},
    "limited-memory": {"hessian_approximation": "limited-memory", "mu_strategy": "adaptive"},
}


class _FirstOrder:
    """A problem's first-order callbacks alone: IPOPT reads a ``hessian`` attribute as the
    exact Hessian, so the limited-memory route hands it this view."""

    def __init__(self, problem: FreeGaitProblem):
        self.objective = problem.objective
        self.gradient = problem.gradient
        self.constraints = problem.constraints
        self.jacobian = problem.jacobian
        self.jacobianstructure = problem.jacobianstructure
        self.intermediate = problem.intermediate


@dataclass(frozen=True)
class FreeSolution:
    """A solved free-gait problem.

    Attributes:
        z: The decision vector.
        cost: Collocated C_W (Simpson's rule at the points) [J/m].
        objective: C_W and the torque-rate term [J/m].
        violation: Largest scaled constraint violation.
        status: IPOPT's status (0: solved, 1: solved to acceptable level).
        message: IPOPT's message.
        iterations: IPOPT's iterations.
        wall_time: Time of the solve [s].
    """

    z: np.ndarray
    cost: float
    objective: float
    violation: float
    status: int
    message: str
    iterations: int
    wall_time: float


def _cyipopt():
    try:
        import cyipopt
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ImportError(_INSTALL_HINT) from exc
    return cyipopt


def initial_guess(problem: FreeGaitProblem, gait: Any) -> np.ndarray:
    """The decision vector of a virtual-constraint gait's motion on the problem's mesh.

    The gait's samples (just after an impact to just before the next) are interpolated at the
    mesh's times: Theta and dTheta by cubic Hermite splines on their rates, the torques by a
    cubic spline, the power bounds at ``|Gamma omega|`` of the interpolated state.

    Args:
        problem: The free problem.
        gait: A :class:`~bipedknee.gait.result.Gait` of the same robot.

    Raises:
        InvalidInput: ``gait`` is not a Gait with samples.
    """
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    samples = getattr(gait, "samples", None)
    if samples is None or not hasattr(samples, "t"):
        raise InvalidInput("gait", type(gait).__name__, "a Gait (its samples start the problem)")
    t, T = samples.t, float(gait.period)
    times = problem.mesh.fractions * T
    theta = CubicHermiteSpline(t, samples.q, samples.dq)(times)
    dtheta = CubicHermiteSpline(t, samples.dq, samples.ddq)(times)
    torque = CubicSpline(t, samples.torque)(times)
    power = np.empty_like(torque)
    for i in range(problem.mesh.points):
        omega = problem.biped.state(theta[i], dtheta[i]).actuated_velocity
        power[i] = np.abs(torque[i] * omega)
    return problem.pack(theta, dtheta, torque, power, T)


def solve_free_problem(
    problem: FreeGaitProblem,
    z0: np.ndarray,
    max_iterations: int = MAX_SOLVER_ITERATIONS,
    tolerance: float = SOLVER_TOLERANCE,
    ipopt_options: dict[str, Any] | None = None,
) -> FreeSolution:
    """Solve the free-gait NLP with IPOPT from ``z0``.

    Args:
        problem: The problem.
        z0: Starting point (:func:`initial_guess`).
        max_iterations: IPOPT's iteration limit, 1 to :data:`MAX_SOLVER_ITERATIONS`.
        tolerance: IPOPT's ``tol`` (> 0).
        ipopt_options: Further IPOPT options over :data:`IPOPT_OPTIONS` (names and values as
            IPOPT's documentation gives them).

    Raises:
        InvalidInput: A bad starting point or setting.
        ImportError: cyipopt is not installed (with the install hint).
    """
    cyipopt = _cyipopt()
    max_iterations = as_count(max_iterations, "max_iterations", 1, MAX_SOLVER_ITERATIONS,
                              "MAX_SOLVER_ITERATIONS")  # fmt: skip
    tolerance = as_positive(tolerance, "tolerance")
    z0 = np.asarray(z0, dtype=float)
    if z0.shape != (problem.n,) or not np.all(np.isfinite(z0)):
        raise InvalidInput("z0", z0.shape, f"{problem.n} finite variables")
    lb, ub = problem.bounds()
    z0 = np.clip(z0, lb, ub)
    problem.jacobian(z0)  # fixes the structure
    exact = problem.options.free_hessian == "exact"
    if exact and problem._hessian_structure is None:
        problem.hessian(z0, np.zeros(problem.m), 1.0)  # fixes the Hessian's structure
    cl, cu = problem.constraint_bounds()
    callbacks = problem if exact else _FirstOrder(problem)
    nlp = cyipopt.Problem(n=problem.n, m=problem.m, problem_obj=callbacks, lb=lb, ub=ub, cl=cl,
                          cu=cu)  # fmt: skip
    settings = {
        **IPOPT_OPTIONS,
        **ROUTE_IPOPT_OPTIONS[problem.options.free_hessian],
        "tol": tolerance,
        "constr_viol_tol": CONSTRAINT_TOLERANCE,
        "acceptable_tol": 10 * tolerance,
        "max_iter": max_iterations,
        **(ipopt_options or {}),
    }
    problem.iterations = 0
    for key, value in settings.items():
        nlp.add_option(key, value)
    tic = time.perf_counter()
    z, info = nlp.solve(z0)
    wall = time.perf_counter() - tic
    return FreeSolution(
        z=np.asarray(z, dtype=float),
        cost=problem.collocated_cost(z),
        objective=float(info["obj_val"]) * problem.cost_scale,
        violation=problem.violation(z),
        status=int(info["status"]),
        message=str(info["status_msg"], "utf-8", "replace")
        if isinstance(info["status_msg"], bytes)
        else str(info["status_msg"]),
        iterations=problem.iterations,
        wall_time=wall,
    )


#: IPOPT's options of the weight continuation's solves, by Hessian route: each starts from the
#: previous solution, so the barrier starts small and the variables are not pushed off their
#: bounds. Newton steps from ``mu_init = 1e-4`` (measured at 1.0 m/s, 20 intervals, the 1e-6
#: solve from the 1e-5 one: revolute 73 iterations against 109 from 1e-5, four-bar 52 against
#: 75, the same optimum within 0.1 % of C_W); the limited-memory route from 1e-5.
CONTINUATION_IPOPT_OPTIONS = {
    "exact": {"mu_init": 1e-4, "bound_push": 1e-6, "bound_frac": 1e-6},
    "limited-memory": {"mu_init": 1e-5, "bound_push": 1e-6, "bound_frac": 1e-6},
}

#: Factor by which the weight continuation divides the torque-rate weight at each solve: a
#: decade, so that each solve starts close to its optimum (the previous one) and the default 1e-5
#: reaches 1e-8 in three solves.
WEIGHT_FACTOR = 10.0


@dataclass(frozen=True)
class FreeStage:
    """One IPOPT solve of a free gait (the weight continuation and the mesh refinement).

    Attributes:
        intervals: Collocation intervals.
        torque_rate_weight: Weight rho of the torque-rate term [s/(N m)].
        collocated_cost: Collocated C_W [J/m].
        integrated_cost: C_W of the per-interval integration [J/m].
        objective: C_W and the torque-rate term [J/m].
        iterations: IPOPT's iterations.
        wall_time: Time of the solve and its check [s].
        theta_miss: Largest state miss of the integration at the next point, Theta [rad].
        rate_miss: The same for dTheta [rad/s].
        kept: Whether the solution passed its check and became the free gait's current one.
        reason: Why it was not kept ("" when kept).
        phase: :data:`PHASES`: ``"first"`` (the first solve), ``"weight"`` (a lower weight on
            the same mesh) or ``"mesh"`` (the doubled mesh at the same weight).
        cpu_time: CPU time of this process for the solve and its check [s] (NaN when the
            solve was made elsewhere, e.g. the first solve of several starts).
    """

    intervals: int
    torque_rate_weight: float
    collocated_cost: float
    integrated_cost: float
    objective: float
    iterations: int
    wall_time: float
    theta_miss: float
    rate_miss: float
    kept: bool
    reason: str
    phase: str = "first"
    cpu_time: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: None if isinstance(v, float) and not math.isfinite(v) else v
                for k, v in out.items()}  # fmt: skip


#: Phases of a :class:`FreeStage`.
PHASES = ("first", "weight", "mesh")

#: What ended a free solve's continuation (:attr:`FreeStop.criterion`): ``"converged"``, the
#: last doubling of the mesh and the lower weights tried on the new mesh changed the integrated
#: C_W by at most ``free_refine_tolerance``; ``"max_intervals"``, the next doubling would pass
#: ``free_max_intervals`` while the last one (or the weights after it) still changed C_W by more;
#: ``"mesh_refused"``, the solve on the doubled mesh failed its check; ``"no_refinement"``,
#: ``free_refine`` is False (the mesh is not checked).
STOP_CRITERIA = ("converged", "max_intervals", "mesh_refused", "no_refinement")

#: Why the weight continuation ended on the last mesh it ran on (:attr:`FreeStop.weight`; the
#: first mesh when ``free_alternate`` is False): ``"refused"``,
#: the next lower weight failed its check (or raised C_W); ``"converged"``, the last lower weight
#: changed C_W by at most ``free_refine_tolerance``; ``"min_weight"``, the next one would pass
#: ``free_min_torque_rate_weight``; ``"off"``, ``free_weight_continuation`` is False.
WEIGHT_ENDS = ("refused", "converged", "min_weight", "off")


@dataclass(frozen=True)
class FreeStop:
    """What ended a free gait's weight continuation and mesh refinement: how converged it is.

    Attributes:
        criterion: :data:`STOP_CRITERIA`, the criterion or limit that ended the whole solve.
        weight: :data:`WEIGHT_ENDS`, why the weight continuation ended on the last mesh it ran
            on.
        mesh_change: Relative change of the integrated C_W at the last doubling of the mesh
            [1] (NaN without one).
        weight_change: Relative change of the integrated C_W made by the lower weights of the
            last mesh, from the weight it was reached at [1] (0 when none was kept there, or
            with ``free_alternate`` False after a doubling).
        detail: The same in words, with the refusal's reason if any.
    """

    criterion: str
    weight: str
    mesh_change: float
    weight_change: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: None if isinstance(v, float) and not math.isfinite(v) else v
                for k, v in out.items()}  # fmt: skip


@dataclass(frozen=True)
class FreeRun:
    """The outcome of :func:`run_free`.

    Attributes:
        problem: The kept solve's problem (its mesh and weight are the free gait's).
        solution: Its solution.
        check: Its per-interval integration.
        stages: Every solve, in order (:class:`FreeStage`).
        stop: What ended the solve (:class:`FreeStop`).
    """

    problem: FreeGaitProblem
    solution: FreeSolution
    check: IntervalCheck
    stages: tuple[FreeStage, ...]
    stop: FreeStop


def rejection(problem: FreeGaitProblem, solution: FreeSolution, check: IntervalCheck | None) -> str:
    """Why a solved free problem is not a gait ("" when it is): IPOPT's status, the scaled
    violation of the rows, the per-interval integration (state miss, C_W gap) and every path
    constraint on the integrated motion, against the options' tolerances."""
    opt = problem.options
    if solution.status not in (0, 1):
        return f"IPOPT: {solution.message} (status {solution.status})"
    if not solution.violation <= opt.feasibility_tolerance:
        return f"scaled violation of the rows {solution.violation:.3g}"
    if check is None:
        return "no integration check"
    if not check.state_miss[0] <= opt.free_theta_tolerance:
        return (f"integration misses the next point by {check.state_miss[0]:.3g} rad "
                f"(free_theta_tolerance {opt.free_theta_tolerance:g})")  # fmt: skip
    if not check.state_miss[1] <= opt.free_rate_tolerance:
        return (f"integration misses the next point by {check.state_miss[1]:.3g} rad/s "
                f"(free_rate_tolerance {opt.free_rate_tolerance:g})")  # fmt: skip
    if not check.cost_difference <= opt.free_cost_tolerance:
        return (f"integrated C_W {check.integrated_cost:.4g} J/m is {100 * check.cost_difference:.2f} "
                f"% from the collocated {check.collocated_cost:.4g} (free_cost_tolerance "
                f"{opt.free_cost_tolerance:g})")  # fmt: skip
    name, worst = min(check.margins.items(), key=lambda kv: kv[1])
    if not worst >= -opt.feasibility_tolerance:
        return f"the integrated motion violates {name} (normalised margin {worst:.3g})"
    return ""


def refined_guess(coarse: FreeGaitProblem, z: np.ndarray, fine: FreeGaitProblem) -> np.ndarray:
    """A solution of ``coarse`` on the mesh of ``fine`` (twice the intervals), by the scheme's
    own interpolants: each coarse interval's Hermite cubic for the state and its quadratic for
    the torques at the quarters of the interval (its midpoint is the coarse midpoint)."""
    N = coarse.mesh.intervals
    if fine.mesh.intervals != 2 * N:
        raise InvalidInput("fine", fine.mesh.intervals, f"a mesh of {2 * N} intervals")
    u = coarse.unpack(z)
    T = u["period"]
    h = T / N
    th, dth, gam = u["theta"], u["dtheta"], u["torque"]
    n = fine.mesh.points
    theta, dtheta, torque = np.empty((n, 5)), np.empty((n, 5)), np.empty((n, 4))
    theta[0::4], dtheta[0::4], torque[0::4] = th[0::2], dth[0::2], gam[0::2]
    theta[2::4], dtheta[2::4], torque[2::4] = th[1::2], dth[1::2], gam[1::2]
    a, c = slice(0, -1, 2), slice(2, None, 2)
    for offset, s in ((1, 0.25), (3, 0.75)):
        w, dw = _hermite_weights(s), _hermite_slopes(s)
        theta[offset::4] = w[0] * th[a] + w[1] * h * dth[a] + w[2] * th[c] + w[3] * h * dth[c]
        dtheta[offset::4] = ((dw[0] * th[a] + dw[2] * th[c]) / h + dw[1] * dth[a]
                             + dw[3] * dth[c])  # fmt: skip
        torque[offset::4] = _quadratic_weights(s) @ np.stack([gam[a], gam[1::2], gam[c]], axis=1)
    omega = fine.derivatives.kinematics_batch(theta, dtheta).omega
    return fine.pack(theta, dtheta, torque, np.abs(torque * omega), T)


def run_free(biped: Any, speed: float, options: Any, warm: Any, first: Any = None) -> FreeRun:
    """The free problem solved from a virtual-constraint gait, weight and mesh converged
    together (see :class:`~bipedknee.gait.options.GaitOptions`, ``free_weight_continuation``,
    ``free_refine`` and ``free_alternate``).

    A first solve with ``torque_rate_weight`` on ``free_intervals`` intervals; then, on each
    mesh, the weight continuation (the weight divided by :data:`WEIGHT_FACTOR` from the kept
    solution until a solve is refused, C_W changes by at most ``free_refine_tolerance`` or the
    next weight would pass ``free_min_torque_rate_weight``), and the mesh doubled at the kept
    weight (:func:`refined_guess`); on the doubled mesh the continuation again from the kept
    weight (with ``free_alternate``), since a weight refused on a coarse mesh for gaming its
    quadrature may pass on a finer one. It ends when neither the last doubling nor a lower weight
    on the new mesh changed the integrated C_W by more than ``free_refine_tolerance``, or on a
    limit (:data:`STOP_CRITERIA`). Every solve is checked by
    :func:`~bipedknee.gait.free_check.integrate_intervals` and kept only when it passes
    (:func:`rejection`) and, within the continuation, lowers the integrated C_W.

    Args:
        biped: The robot.
        speed: Walking speed [m/s].
        options: The gait options (family "free").
        warm: The virtual-constraint gait at the same speed (the first solve's start).
        first: ``(problem, solution)`` of a first solve already made (e.g. the best of several
            starts, :func:`bipedknee.gait.warm_start.solve_free_starts`): it is checked and
            continued instead of solving from ``warm``.

    Raises:
        GaitNotFound: The first solve fails its check (its solution is the exception's result).
    """
    opt = options
    tol = opt.free_refine_tolerance
    stages: list[FreeStage] = []

    def attempt(problem, z0, phase, ipopt_options=None, solved=None):
        tic, cpu = time.perf_counter(), time.process_time()
        solution = solved or solve_free_problem(problem, z0, ipopt_options=ipopt_options)
        check = None
        if solution.status in (0, 1):
            try:
                check = integrate_intervals(problem, solution.z)
            except GaitNotFound:
                check = None
        reason = rejection(problem, solution, check)
        stage = FreeStage(
            intervals=problem.mesh.intervals,
            torque_rate_weight=problem.options.torque_rate_weight,
            collocated_cost=solution.cost,
            integrated_cost=math.nan if check is None else check.integrated_cost,
            objective=solution.objective,
            iterations=solution.iterations,
            wall_time=time.perf_counter() - tic + (solved.wall_time if solved else 0.0),
            theta_miss=math.nan if check is None else check.state_miss[0],
            rate_miss=math.nan if check is None else check.state_miss[1],
            kept=not reason,
            reason=reason,
            phase=phase,
            cpu_time=math.nan if solved else time.process_time() - cpu,
        )
        return solution, check, stage

    if first is None:
        problem = FreeGaitProblem(biped, speed, opt)
        solution, check, stage = attempt(problem, initial_guess(problem, warm), "first")
    else:
        problem, solution = first
        solution, check, stage = attempt(problem, None, "first", solved=solution)
    stages.append(stage)
    if not stage.kept:
        raise GaitNotFound(biped.name, speed, stage.reason, result=solution)
    best = (problem, solution, check)

    def lower_weight() -> tuple[str, float, str]:
        """The weight continuation on the kept solve's mesh: why it ended, the relative change
        of the integrated C_W it made, and the refusal's reason ("" if none)."""
        nonlocal best
        start = best[2].integrated_cost
        while True:
            rho = best[0].options.torque_rate_weight
            if not (rho > 0 and rho / WEIGHT_FACTOR >= opt.free_min_torque_rate_weight):
                return "min_weight", abs(start - best[2].integrated_cost) / start, ""
            trial = FreeGaitProblem(
                biped, speed, best[0].options.with_changes(torque_rate_weight=rho / WEIGHT_FACTOR)
            )
            solution, check, stage = attempt(
                trial, best[1].z, "weight", CONTINUATION_IPOPT_OPTIONS[opt.free_hessian]
            )
            previous = best[2].integrated_cost
            if stage.kept and not check.integrated_cost <= previous:
                stage = replace(
                    stage, kept=False, reason=f"integrated C_W above the kept {previous:.6g}"
                )
            stages.append(stage)
            if not stage.kept:
                return "refused", abs(start - previous) / start, stage.reason
            best = (trial, solution, check)
            if abs(previous - check.integrated_cost) <= tol * previous:
                return "converged", abs(start - check.integrated_cost) / start, ""

    weight, weight_change, refusal = "off", 0.0, ""
    if opt.free_weight_continuation:
        weight, weight_change, refusal = lower_weight()
    mesh_change = math.nan
    while True:
        N = best[0].mesh.intervals
        if not opt.free_refine:
            criterion, detail = "no_refinement", "free_refine is False: the mesh is not checked"
            break
        if 2 * N > opt.free_max_intervals:
            criterion = "max_intervals"
            detail = (f"a doubling to {2 * N} intervals would pass free_max_intervals "
                      f"{opt.free_max_intervals}")  # fmt: skip
            break
        coarse = best[0]
        fine = FreeGaitProblem(biped, speed, coarse.options.with_changes(free_intervals=2 * N))
        solution, check, stage = attempt(fine, refined_guess(coarse, best[1].z, fine), "mesh")
        stages.append(stage)
        if not stage.kept:
            criterion = "mesh_refused"
            detail = f"the solve on {2 * N} intervals was refused: {stage.reason}"
            break
        previous = best[2].integrated_cost
        best = (fine, solution, check)
        mesh_change = abs(previous - check.integrated_cost) / previous
        weight_change = 0.0
        if opt.free_weight_continuation and opt.free_alternate:
            weight, weight_change, refusal = lower_weight()
        if mesh_change <= tol and weight_change <= tol:
            criterion = "converged"
            detail = (f"the doubling to {2 * N} intervals changed C_W by {100 * mesh_change:.3g} %"
                      f" and the lower weights after it by {100 * weight_change:.3g} % "
                      f"(free_refine_tolerance {100 * tol:g} %)")  # fmt: skip
            break
    kept = best[0].options.torque_rate_weight
    detail += f"; weight {kept:g} on {best[0].mesh.intervals} intervals, continuation {weight}"
    if refusal:
        detail += f" ({kept / WEIGHT_FACTOR:g} refused: {refusal})"
    stop = FreeStop(criterion, weight, mesh_change, weight_change, detail)
    return FreeRun(*best, stages=tuple(stages), stop=stop)


def solve_free(biped: Any, speed: float, options: Any, warm: Any, first: Any = None):
    """:func:`run_free` as a tuple.

    Returns:
        ``(problem, solution, check, stages)``: the kept solve's problem, solution and check, and
        every solve (:class:`FreeStage`) in order (a list).

    Raises:
        GaitNotFound: The first solve fails its check (its solution is the exception's result).
    """
    run = run_free(biped, speed, options, warm, first=first)
    return run.problem, run.solution, run.check, list(run.stages)


def _refuse_infeasible(biped: Any, speed: float, gait: Any, solution: Any, tolerance: float):
    """Raise :class:`GaitNotFound` (with ``gait`` as its best) when the integrated motion of a
    free gait violates a constraint by more than ``tolerance``."""
    if not gait.is_feasible(tolerance):
        worst = min(gait.constraint_margins.items(), key=lambda kv: kv[1])
        raise GaitNotFound(
            biped.name,
            speed,
            f"the integrated motion violates {worst[0]} (normalised margin {worst[1]:.3g})",
            best=gait,
            result=solution,
        )


def optimize_free(
    biped: Any, speed: float, options: Any, x0: Any = None, executor: Any = None
) -> Any:
    """The free-trajectory gait of ``optimize_gait(robot, speed, family="free")``.

    First the best virtual-constraint gait at the same speed and options (``bezier_degree``,
    the seed's cubic by default; ``x0`` and ``executor`` go to its search), then the free
    problem from it (:func:`initial_guess`), solved by IPOPT, checked between its points and
    built into a :class:`~bipedknee.gait.result.Gait`. An ``x0`` that is a neighbour's free
    gait (:func:`bipedknee.gait.warm_start.warm_start`) starts the virtual-constraint search
    from its parameters and IPOPT from its trajectory too; the cheaper feasible gait wins
    (:func:`bipedknee.gait.warm_start.solve_free_starts`).

    Raises:
        GaitNotFound: No virtual-constraint gait to start from, IPOPT did not converge, or the
            integrated motion violates a constraint (the gait is the exception's ``best``).
    """
    from .solve import optimize_gait
    from .warm_start import free_start, solve_free_starts, virtual_part

    tic = time.perf_counter()
    given = free_start(x0)  # a neighbour's free gait (bipedknee.gait.warm_start), or None
    virtual = {**options.to_dict(), "family": "virtual"}
    warm = optimize_gait(biped, speed, x0=virtual_part(x0), executor=executor, **virtual)
    problem = FreeGaitProblem(biped, speed, options)
    first, solution = solve_free_starts(problem, warm, given, tic)
    if first is None:
        raise GaitNotFound(
            biped.name,
            speed,
            f"IPOPT: {solution.message} (status {solution.status}, scaled violation "
            f"{solution.violation:.3g})",
            result=solution,
        )
    _refuse_infeasible(biped, speed, first, solution, options.feasibility_tolerance)
    # the first solve's winner, then the weight continuation and the mesh refinement from it
    run = run_free(biped, speed, options, warm, first=(problem, solution))
    problem, solution = run.problem, run.solution
    gait = build_free_gait(problem, solution, warm, wall_time=time.perf_counter() - tic,
                           stages=run.stages, options=options)  # fmt: skip
    gait.metrics["free_trajectory"]["stop"] = run.stop.to_dict()
    gait.metrics["start"] = first.metrics["start"]
    gait.metrics["free_trajectory"]["start_costs"] = first.metrics["free_trajectory"]["start_costs"]
    gait.metrics["free_trajectory"]["hessian"] = options.free_hessian
    _refuse_infeasible(biped, speed, gait, solution, options.feasibility_tolerance)
    return gait


#: Scheme name recorded in a free gait's ``metrics["free_trajectory"]``.
