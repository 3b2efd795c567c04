"""The search of the gait problem with SciPy: its starts, their optima and the :class:`Solution`.

:func:`solve_problem` solves a :class:`~bipedknee.gait.problem.GaitProblem` and returns a
:class:`Solution`: the parameters, SciPy's result, the winning start, every start tried
(:class:`StartOutcome`), the distinct optima found (:class:`Optima`), timings and the
evaluation count. The global starts (:func:`global_starts`) run here or one task each on an
executor (:func:`_global_start_task`, importable by this module's path for the workers).
:mod:`bipedknee.gait.solve` turns a solution into a gait (``build_gait``, ``optimize_gait``);
the searches themselves (``GaitOptions.search``) are described there.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize as sciopt

from .._blas import one_blas_thread
from .._validation import as_vector
from ..exceptions import InvalidInput
from ..model.biped import Biped, load_biped
from . import search_record
from .options import GaitOptions
from .problem import GaitProblem
from .result import robot_record


@dataclass(frozen=True, eq=False)
class StartOutcome:
    """One start of a search and where its optimisation ended.

    Attributes:
        name: ``"elevated"`` (the optimum of the degree below, elevated), ``"warm"``,
            ``"given"``, ``"default"``, ``"restartK"`` or ``"sobolK"`` (the K-th point of the
            global search's Sobol sequence, from 0).
        start: The start's parameters (before any feasibility phase).
        parameters: Where the optimisation ended.
        cost: C_W at the end point [J/m] (``inf`` if its step cannot be built).
        violation: Largest normalised constraint violation at the end point, optimiser's nodes.
        feasible: The end point satisfies every constraint on the optimiser's nodes within
            ``feasibility_tolerance``.
        final: Feasible on the output grid too (no refinement needed).
        converged: SciPy reported success (an optimum, not the iteration limit).
        status: SciPy's status code of the (last) run.
        iterations: SciPy's iterations, both runs of a continued start included.
        evaluations: Steps evaluated for this start (finite differences included).
        wall_time: Duration of this start, feasibility phase included [s].
    """

    name: str
    start: np.ndarray
    parameters: np.ndarray
    cost: float
    violation: float
    feasible: bool
    final: bool
    converged: bool
    status: int
    iterations: int
    evaluations: int
    wall_time: float
    result: Any = field(default=None, repr=False)

    @property
    def score(self) -> tuple[int, float]:
        """The preference of a search: feasible on the output grid, then feasible, then the
        least violating; among equals the cheapest."""
        if self.feasible:
            return (0 if self.final else 1, self.cost)
        return (2, self.violation)


@dataclass(frozen=True)
class Optima:
    """The distinct feasible optima that a search reached.

    An optimum is the end point of a start that is feasible and where SciPy reported success (not
    stopped by the iteration limit). Two optima are the same optimum when their C_W differ by at most
    ``tolerance`` (relative to the cheaper): the feasible costs, sorted, are grouped from the
    cheapest, and a cost opens a new optimum when it exceeds the first cost of the current one by
    more than ``tolerance`` times that cost.

    Attributes:
        count: Number of distinct optima (0: no start converged to a feasible point).
        costs: C_W of each distinct optimum, cheapest first [J/m].
        hits: How many starts reached each optimum.
        cost_spread: Costliest minus cheapest distinct optimum, relative to the cheapest [1].
        parameter_distance: Largest distance from the cheapest optimum's parameters to another
            optimum's, each parameter divided by the width of its box [1] (0 for one optimum).
        tolerance: The relative tolerance that tells optima apart (``optima_tolerance``).
    """

    count: int
    costs: tuple[float, ...]
    hits: tuple[int, ...]
    cost_spread: float
    parameter_distance: float
    tolerance: float


@dataclass(frozen=True, eq=False)
class Solution:
    """What :func:`solve_problem` found.

    Attributes:
        parameters: The best start's end point (read-only).
        result: SciPy's ``OptimizeResult`` of the best start.
        start: Name of the start that won (see :class:`StartOutcome`).
        starts: Every start tried, in the order they were tried.
        optima: The distinct feasible optima among them.
        search: ``"local"`` or ``"global"``.
        feasible: The best start is feasible on the optimiser's nodes.
        wall_time: Duration of the whole search [s].
        evaluations: Steps evaluated by every start in all (finite differences included), the
            draws of the global starts included.
        draws: Sobol points drawn to find the global starts (0 for a local search).
        global_record: Where each global start ended, for a later solve of the same problem
            (:mod:`bipedknee.gait.search_record`; ``None`` for a local search).
        reused: Global starts taken from a record instead of run (0: all were run).
        chain: The degrees below of the chain of ``GaitOptions.bezier_chain``, lowest first:
            ``{"degree", "cost" (None: no gait), "start", "wall_time"}`` each; empty when the
            problem had no elevated start.
    """

    parameters: np.ndarray
    result: Any = field(repr=False)
    start: str
    starts: tuple[StartOutcome, ...]
    optima: Optima
    search: str
    feasible: bool
    wall_time: float
    evaluations: int
    draws: int = 0
    global_record: Mapping[str, Any] | None = field(default=None, repr=False)
    reused: int = 0
    chain: tuple[dict[str, Any], ...] = ()

    def summary(self) -> dict[str, Any]:
        """JSON-ready record of the search (``gait.metrics["search"]``)."""
        return {
            "mode": self.search,
            "starts": len(self.starts),
            "feasible_starts": sum(s.feasible for s in self.starts),
            "converged_feasible_starts": sum(s.feasible and s.converged for s in self.starts),
            "distinct_optima": self.optima.count,
            "optima_costs": list(self.optima.costs),
            "optima_hits": list(self.optima.hits),
            "cost_spread": self.optima.cost_spread,
            "parameter_distance": self.optima.parameter_distance,
            "optima_tolerance": self.optima.tolerance,
            "evaluations": self.evaluations,
            "sobol_points_drawn": self.draws,
            "search_time": self.wall_time,
            "start_costs": {s.name: s.cost if s.feasible else None for s in self.starts},
            **(
                {"reused_global_starts": self.reused, "global_record": self.global_record}
                if self.global_record is not None
                else {}
            ),
        }


#: Largest normalised violation of a local start from which the optimiser starts directly;
#: beyond it a feasibility phase comes first (SLSQP wanders from far outside the feasible set).
#: Global starts always have the phase: a point drawn anywhere in the box is rarely near it.
REPAIR_VIOLATION = 0.5


def _minimize(problem: GaitProblem, x0: np.ndarray, method: str, max_iterations: int):
    """One run of SciPy's optimiser from x0.

    SLSQP is handed the inequality rows of :meth:`GaitProblem.optimizer_rows` (every margin, or
    with ``GaitOptions.row_interval`` the minima of runs of check points): a reduced run that
    ends short of an optimum, or infeasible on the optimiser's nodes, is run again from x0 with
    every margin, and that run's result is returned (its iterations and evaluations counting
    both runs).
    """
    if method == "SLSQP":
        result = _slsqp(problem, x0, max_iterations, reduced=problem.options.row_interval > 0)
        if problem.options.row_interval > 0 and not (
            result.success and problem.violation(result.x) <= problem.options.feasibility_tolerance
        ):
            result = _continued(result, _slsqp(problem, x0, max_iterations, reduced=False))
        return result
    bounds = problem.bounds()
    constraints = [
        sciopt.NonlinearConstraint(
            problem.inequalities, 0.0, np.inf, jac=problem.inequality_jacobian
        ),
        sciopt.NonlinearConstraint(problem.equalities, 0.0, 0.0, jac=problem.equality_jacobian),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sciopt.minimize(
            problem.objective,
            x0,
            jac=problem.objective_gradient,
            method="trust-constr",
            bounds=sciopt.Bounds(*np.array(bounds).T),
            constraints=constraints,
            options={
                "maxiter": 5 * max_iterations,
                "gtol": problem.options.tolerance,
                "xtol": 1e-10,
            },
        )


def _slsqp(problem: GaitProblem, x0: np.ndarray, max_iterations: int, reduced: bool):
    """SciPy's SLSQP from x0, handed the rows of :meth:`GaitProblem.optimizer_rows` (reduced) or
    every margin."""
    if reduced:
        ineq = {
            "type": "ineq",
            "fun": problem.optimizer_inequalities,
            "jac": problem.optimizer_inequality_jacobian,
        }
    else:
        ineq = {"type": "ineq", "fun": problem.inequalities, "jac": problem.inequality_jacobian}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return sciopt.minimize(
            problem.objective,
            x0,
            jac=problem.objective_gradient,
            method="SLSQP",
            bounds=problem.bounds(),
            constraints=[
                ineq,
                {"type": "eq", "fun": problem.equalities, "jac": problem.equality_jacobian},
            ],
            options={"maxiter": max_iterations, "ftol": problem.options.tolerance},
        )


def _feasibility_phase(problem: GaitProblem, x0: np.ndarray) -> np.ndarray:
    """Minimise the squared scaled violations from x0 (a start the optimiser can work from)."""

    def measure(ev):
        return np.concatenate([np.minimum(ev.scaled_inequalities, 0.0), ev.scaled_equalities])

    lo, hi = np.array(problem.bounds()).T
    result = sciopt.least_squares(
        lambda p: measure(problem.scaled(p)),
        np.clip(x0, lo, hi),
        jac=lambda p: problem.finite_differences(p, measure)[1],
        bounds=(lo, hi),
        max_nfev=60,
    )
    return result.x


def _run_start(
    problem: GaitProblem,
    name: str,
    start: np.ndarray,
    best_cost: float = math.inf,
    repair: bool | None = None,
) -> StartOutcome:
    """Optimise from one start.

    Args:
        problem: The problem.
        name: The start's name.
        start: Its parameters.
        best_cost: C_W of the cheapest feasible result so far [J/m]: a run that the iteration
            limit stops at a cost below it is continued once, after a feasibility phase from where
            it stopped (``inf``: whenever the limit stops it).
        repair: Run a feasibility phase first (``None``: if the start violates a constraint by
            more than :data:`REPAIR_VIOLATION`).
    """
    opt = problem.options
    tic, evaluations = time.perf_counter(), problem.evaluations
    x = np.asarray(start, dtype=float)
    if repair or (repair is None and problem.violation(x) > REPAIR_VIOLATION):
        x = _feasibility_phase(problem, x)
    result = _minimize(problem, x, opt.method, opt.max_iterations)
    if _cut_off(result, opt.method) and (
        best_cost == math.inf or _cost(problem, result.x) < best_cost
    ):
        # stopped by the iteration limit short of an optimum cheaper than any found so far
        # (SLSQP creeping along active constraints just outside the tolerance: the warm start
        # of the revolute robot at 0.4 m/s): restore feasibility where it stopped, run again
        repaired = _feasibility_phase(problem, result.x)
        result = _continued(result, _minimize(problem, repaired, opt.method, opt.max_iterations))
    p = np.array(result.x, dtype=float)
    p.setflags(write=False)
    tol = opt.feasibility_tolerance
    violation = problem.violation(p)
    feasible = bool(violation <= tol and problem.scaled(p).ok)
    final = feasible and problem.violation(p, opt.output_nodes) <= tol
    return StartOutcome(
        name=name,
        start=np.asarray(start, dtype=float),
        parameters=p,
        cost=_cost(problem, p),
        violation=violation,
        feasible=feasible,
        final=final,
        converged=bool(result.success),
        status=int(result.status),
        iterations=int(getattr(result, "nit", -1)),
        evaluations=problem.evaluations - evaluations,
        wall_time=time.perf_counter() - tic,
        result=result,
    )


def _cost(problem: GaitProblem, p: np.ndarray) -> float:
    """C_W at p [J/m], ``inf`` where the step cannot be built."""
    cost = problem.scaled(p).cost
    return float(cost) if math.isfinite(cost) else math.inf


#: Most Sobol points a global search draws per start it needs: points whose step cannot be built
#: are drawn again (measured at 0.6 m/s: 2 % of the box for the revolute robot, 59 % for the
#: four-bar, whose knee maps end at the knee stops); 64 bounds the draws of a box where almost
#: nothing can be built to seconds of evaluation.
MAX_DRAWS_PER_START = 64


def global_starts(problem: GaitProblem) -> tuple[list[tuple[str, np.ndarray]], int]:
    """The quasi-random starts of the global search.

    The points of a scrambled Sobol sequence (seed ``options.global_seed``) scaled to the
    parameter box, in their order, keeping the first ``options.global_starts`` whose step can be
    built (:func:`buildable`): at the others the evaluation fails and every margin is the same
    constant, which gives a feasibility phase nothing to follow. At most
    :data:`MAX_DRAWS_PER_START` points per start are drawn; fewer starts come back if that is
    not enough.

    Returns:
        ``([("sobol0", p0), ("sobol1", p1), ...], points drawn)``, each start strictly inside
        the box; ``sobolK`` is the K-th point drawn.
    """
    from scipy.stats import qmc

    opt = problem.options
    lo, hi = np.array(problem.bounds(), dtype=float).T
    sampler = qmc.Sobol(problem.size, scramble=True, seed=opt.global_seed)
    named: list[tuple[str, np.ndarray]] = []
    drawn, limit = 0, MAX_DRAWS_PER_START * opt.global_starts
    while len(named) < opt.global_starts and drawn < limit:
        block = min(max(opt.global_starts, 64), limit - drawn)
        with warnings.catch_warnings():
            # balance properties need a power of two; any budget is still a valid design
            warnings.simplefilter("ignore", UserWarning)
            points = np.clip(qmc.scale(sampler.random(block), lo, hi), lo + 1e-6, hi - 1e-6)
        steps = problem.scaled_batch(points)
        for k, (point, step) in enumerate(zip(points, steps)):
            if buildable(step) and len(named) < opt.global_starts:
                named.append((f"sobol{drawn + k}", point))
        drawn += block
    return named, drawn


def buildable(step: Any) -> bool:
    """Whether a step could be built: its evaluation did not fail (a failed evaluation has every
    scaled margin at -1, whatever the parameters: a knee left the range of the knee maps, a loop
    could not close, the torque map was singular)."""
    return not (np.all(step.scaled_inequalities == -1.0) and np.all(step.scaled_equalities == -1.0))


def distinct_optima(
    outcomes: Sequence[StartOutcome], bounds: Sequence[tuple[float, float]], tolerance: float
) -> Optima:
    """Group the feasible end points of a search into distinct optima (see :class:`Optima`).

    Args:
        outcomes: The starts of a search.
        bounds: The parameter box (to normalise parameter distances).
        tolerance: Relative C_W difference beyond which two optima are distinct [1].
    """
    feasible = sorted((s for s in outcomes if s.feasible and s.converged), key=lambda s: s.cost)
    groups: list[list[StartOutcome]] = []
    for s in feasible:
        if groups and s.cost - groups[-1][0].cost <= tolerance * abs(groups[-1][0].cost):
            groups[-1].append(s)
        else:
            groups.append([s])
    if not groups:
        return Optima(0, (), (), math.nan, math.nan, tolerance)
    lo, hi = np.array(bounds, dtype=float).T
    best = groups[0][0].parameters
    distance = max(float(np.linalg.norm((g[0].parameters - best) / (hi - lo))) for g in groups)
    first = groups[0][0].cost
    return Optima(
        count=len(groups),
        costs=tuple(g[0].cost for g in groups),
        hits=tuple(len(g) for g in groups),
        cost_spread=(groups[-1][0].cost - first) / first if first > 0 else math.nan,
        parameter_distance=distance,
        tolerance=tolerance,
    )


def solve_problem(
    problem: GaitProblem,
    x0: np.ndarray | None = None,
    warm_start: bool = False,
    executor: Any = None,
    reuse: Mapping[str, Any] | None = None,
    elevated: np.ndarray | None = None,
    chain: Sequence[dict[str, Any]] = (),
) -> Solution:
    """Solve a gait problem from several starts, with a feasibility phase, keeping the best.

    The local starts are the warm start (if given), the default initial guess and deterministic
    perturbations of it. The first one is always tried; up to ``options.restarts`` more follow,
    stopping early once the two cheapest feasible results agree within
    ``options.restart_tolerance`` (the optimum has been reached from two starts); further starts
    are tried only while no feasible gait is found. A run that the iteration limit stops at a
    cost below every feasible result so far is continued once, after a feasibility phase from
    where it stopped. With ``options.search == "global"``, the :func:`global_starts` follow
    (each with a feasibility phase first, each continued once if the limit stops it).

    BLAS runs on one thread for the whole solve (:func:`bipedknee._blas.one_blas_thread`): the
    problem's matrices are small, and every caller (the API, the command line, the study's
    workers, the benchmarks) then runs at the same speed and gets the same numbers.

    Args:
        problem: The problem.
        x0: Starting parameters (default: :meth:`GaitProblem.initial_guess`).
        warm_start: ``x0`` comes from a neighbouring gait: try it before the default guess.
        executor: Where the global starts run: a ``concurrent.futures.Executor`` or a
            ``distributed.Client`` (not shut down here); ``None`` runs them here, one after the
            other. The local starts always run here. The result is the same either way.
        reuse: The record of an earlier global search (``gait.metrics["search"]["global_record"]``):
            where its starts ended is taken instead of running them when it belongs to this
            very problem (:func:`bipedknee.gait.search_record.reuse`, which evaluates every end
            point again); otherwise ignored. The result is the same either way.
        elevated: The optimum of the degree below, elevated to this problem's degree
            (:func:`~bipedknee.gait.virtual_constraints.elevate_parameters`): always tried,
            first, outside the restarts' count.
        chain: The record of the degrees below (:attr:`Solution.chain`).

    Returns:
        The solution: the best feasible start (preferring one that is also feasible on the output
        grid) or, if none is feasible, the least-violating one.

    Raises:
        InvalidInput: Not a problem, an ``x0`` of the wrong size or not finite, or an executor
            that is neither.
    """
    if not isinstance(problem, GaitProblem):
        raise InvalidInput("problem", problem, "a GaitProblem")
    if executor is not None and not (
        callable(getattr(executor, "submit", None))
        or callable(getattr(executor, "get_executor", None))
    ):
        raise InvalidInput(
            "executor", executor, "None, a concurrent.futures.Executor or a distributed.Client"
        )
    opt = problem.options
    tic, evaluations = time.perf_counter(), problem.evaluations
    starts: list[tuple[str, np.ndarray]] = []
    if x0 is not None:
        x0 = as_vector(x0, problem.size, "x0")
        starts.append(("warm" if warm_start else "given", x0))
    starts.append(("default", problem.initial_guess()))
    starts += [(f"restart{k}", problem.initial_guess(k)) for k in range(1, opt.restarts + 2)]
    outcomes: list[StartOutcome] = []
    draws = reused = 0
    record = None
    extra = 0  # evaluations of the global starts run elsewhere
    with one_blas_thread():
        if elevated is not None:
            elevated = as_vector(elevated, problem.size, "elevated")
            outcomes.append(_run_start(problem, "elevated", elevated))
        for index, (name, start) in enumerate(starts):
            costs = [s.cost for s in outcomes if s.feasible]
            if costs and (index > opt.restarts or _confirmed(costs, opt.restart_tolerance)):
                break
            outcomes.append(_run_start(problem, name, start, min(costs, default=math.inf)))
        if opt.search == "global":
            known = None if reuse is None else search_record.reuse(problem, reuse)
            if known is not None:
                found, draws = known
                reused = len(found)
            else:
                named, draws = global_starts(problem)
                if executor is None:
                    found = [_run_start(problem, n, s, repair=True) for n, s in named]
                else:
                    found = _run_elsewhere(problem, named, executor)
                    extra = sum(s.evaluations for s in found)
            outcomes += found
            record = search_record.make_record(problem, found, draws)
    best = min(outcomes, key=lambda s: s.score)  # the first of equals: the order of the starts
    return Solution(
        parameters=best.parameters,
        result=best.result,
        start=best.name,
        starts=tuple(outcomes),
        optima=distinct_optima(outcomes, problem.bounds(), opt.optima_tolerance),
        search=opt.search,
        feasible=best.feasible,
        wall_time=time.perf_counter() - tic,
        evaluations=problem.evaluations - evaluations + extra,
        draws=draws,
        global_record=record,
        reused=reused,
        chain=tuple(dict(c) for c in chain),
    )


def _run_elsewhere(
    problem: GaitProblem, named: list[tuple[str, np.ndarray]], executor: Any
) -> list[StartOutcome]:
    """Run global starts on an executor (one task each), in their order."""
    if callable(getattr(executor, "get_executor", None)):  # a distributed.Client
        executor = executor.get_executor(pure=False)
    record = robot_record(problem.biped)
    futures = [
        executor.submit(
            _global_start_task, record, problem.speed, problem.options, problem.stance, n, s
        )
        for n, s in named
    ]
    return [f.result() for f in futures]


_WORKER = threading.local()


def _global_start_task(
    record: tuple[str, dict[str, Any], str | None],
    speed: float,
    options: GaitOptions,
    stance: str,
    name: str,
    start: np.ndarray,
) -> StartOutcome:
    """One global start in a worker: the problem is rebuilt from the robot's record (once per
    worker thread: a Biped holds Pinocchio scratch data that threads must not share)."""
    key = (record[0], tuple(sorted(record[1].items())), record[2], speed, options, stance)
    problems = _WORKER.__dict__.setdefault("problems", {})
    if key not in problems:
        robot, parameters, urdf = record
        biped = (
            Biped.from_urdf(urdf, name=robot)
            if urdf is not None
            else load_biped(robot, **parameters)
        )
        problems.clear()
        problems[key] = GaitProblem(biped, speed, options, stance=stance)
    with one_blas_thread():
        return _run_start(problems[key], name, start, repair=True)


def _cut_off(result: Any, method: str) -> bool:
    """Whether SciPy stopped a run at its iteration limit (SLSQP status 9, trust-constr 0)."""
    return int(result.status) == (9 if method == "SLSQP" else 0)


def _continued(first: Any, second: Any) -> Any:
    """The result of a run continued from ``first``'s end point, counting both runs' work."""
    for name in ("nit", "nfev", "njev"):
        if name in first and name in second:
            second[name] += first[name]
    return second


def _confirmed(costs: list[float], tolerance: float) -> bool:
    """Whether the two cheapest costs agree within a relative tolerance."""
    if len(costs) < 2:
        return False
    first, second = sorted(costs)[:2]
    return second - first <= tolerance * abs(first)
