"""Solving the gait problem with SciPy, and turning its solution into a :class:`Gait`.

A :class:`~bipedknee.gait.problem.GaitProblem` is built first (robot, speed, options), then
solved by :func:`solve_problem`, which returns a :class:`Solution`: the parameters, SciPy's
result, the winning start, every start tried, the distinct optima found, timings and the
evaluation count. :func:`build_gait` turns a solution into a :class:`Gait`;
:func:`optimize_gait` does all three.

Two searches (``GaitOptions.search``):

* ``"local"`` (default): the warm start (if given), the default guess and up to
  ``restarts`` deterministic perturbations of it, stopping once two agree;
* ``"global"``: the same, then ``global_starts`` quasi-random starts spread over the whole
  parameter box (a scrambled Sobol sequence, seeded by ``global_seed``), each after a
  feasibility phase; the starts are independent and run on an executor when one is given. The
  local starts are part of it, so a global search never returns a worse optimum than the local
  one at the same point (under the same preference: feasible on the output grid first, then
  cheapest).

A Bezier problem of degree M > 3 (``GaitOptions.bezier_chain``, default) also starts, first and
beside those, from the optimum of degree M - 1 elevated exactly (``"elevated"``), which
:func:`optimize_gait` finds the same way: the chain 3 -> 4 -> ... -> M. That start is the lower
degree's gait itself, feasible at its C_W; where every start ends costlier on the output grid
(or infeasible), :func:`optimize_gait` keeps that point (``"elevated+kept"``), so the optimum
never gets worse with the degree.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from .._blas import one_blas_thread
from .._validation import as_positive, as_vector
from ..exceptions import GaitNotFound, InvalidInput
from ..model.biped import Biped, shared_biped
from . import compilation, search
from .options import MAX_NODES, GaitOptions
from .problem import GaitProblem
from .result import ACTUATORS, Gait, GaitSamples, robot_record
from .search import (  # noqa: F401  (re-exported: their old module path)
    MAX_DRAWS_PER_START,
    REPAIR_VIOLATION,
    Optima,
    Solution,
    StartOutcome,
    _confirmed,
    _continued,
    _cost,
    _cut_off,
    _feasibility_phase,
    _global_start_task,
    _minimize,
    _run_elsewhere,
    _run_start,
    buildable,
    distinct_optima,
    global_starts,
    solve_problem,
)
from .virtual_constraints import elevate_parameters, interior_names
from .warm_start import virtual_part


def build_gait(problem: GaitProblem, solution: Solution, wall_time: float = np.nan) -> Gait:
    """Evaluate a solution on the output grid and collect its samples and metrics.

    The metrics include the actuators' energy shares psi (eq. (36)) and the vertical excursion of
    the centre of mass Delta_H (eq. (37)).

    Args:
        problem: The problem that was solved.
        solution: Its solution (:func:`solve_problem`).
        wall_time: Recorded as ``metrics["wall_time"]`` [s] (default: the solution's).

    Raises:
        GaitNotFound: The solution's step cannot be built on the output grid.
    """
    opt = problem.options
    p, result, start = solution.parameters, solution.result, solution.start
    if not math.isfinite(wall_time):
        wall_time = solution.wall_time
    ev = problem.evaluate(p, nodes=opt.output_nodes)
    zd = ev.zero_dynamics
    if zd is None:
        raise GaitNotFound(
            problem.biped.name, problem.speed, f"step cannot be built: {ev.reason}", result=result
        )
    samples = GaitSamples(
        t=zd.t - zd.t[0],
        q=ev.theta,
        dq=ev.dtheta,
        ddq=ev.ddtheta,
        torque=ev.torques,
        actuated_velocity=ev.actuated_velocity,
        ground_reaction=ev.ground_reaction,
    )
    energies = dict(zip(ACTUATORS, ev.energies.tolist()))
    total = float(ev.energies.sum())
    com = ev.profile.com
    constraints = {}
    for name, spec in problem.specs.items():
        margin = ev.margins[name]
        # the worst entry: the smallest margin, or the largest equality residual (with its sign)
        value = float(margin[np.argmax(np.abs(margin))] if spec.kind == "eq" else margin.min())
        constraints[name] = {
            "margin": value,
            "scale": spec.scale,
            "unit": spec.unit,
            "type": spec.kind,
        }
    metrics = {
        **({"chain": [dict(c) for c in solution.chain]} if solution.chain else {}),
        "energy": energies,
        "psi": {k: v / total if total > 0 else 0.0 for k, v in energies.items()},
        "delta_h": float(com[:, 1].max() - com[:, 1].min()),
        "impulse_norm": float(np.linalg.norm(ev.impulse)),
        "max_torque": dict(zip(ACTUATORS, np.abs(ev.torques).max(axis=0).tolist())),
        "sigma_minus": -float(np.sqrt(max(zd.sigma_minus_squared, 0.0))),
        "q1_rate_end": ev.q1_rate_end,
        "theta_end": ev.theta_end.tolist(),
        "parameters": dict(zip(problem.parameter_names, np.asarray(p).tolist())),
        "constraints": constraints,
        "start": start,
        "wall_time": wall_time,
        "optimizer": _result_summary(result),
        "search": solution.summary(),
        "rear_foot_velocity": ev.rear_foot_velocity.tolist(),
        "landing_velocity": ev.landing_velocity.tolist(),
    }
    options = opt.to_dict()
    robot, robot_parameters, robot_urdf = robot_record(problem.biped)
    return Gait(
        robot=robot,
        robot_parameters=robot_parameters,
        robot_urdf=robot_urdf,
        speed=float(ev.speed),
        step_length=float(ev.step_length),
        period=float(ev.period),
        cost=float(ev.cost),
        delta=float(ev.delta),
        friction_coefficient=opt.friction_coefficient,
        virtual_constraints=ev.virtual_constraints,
        samples=samples,
        impulse=ev.impulse,
        metrics=metrics,
        options=options,
        result=result,
    )


def _result_summary(result: Any) -> dict[str, Any]:
    if result is None:
        return {}
    return {
        "method": "SLSQP"
        if hasattr(result, "status") and not hasattr(result, "constr")
        else "trust-constr",
        "success": bool(result.success),
        "status": int(result.status),
        "message": str(result.message),
        "nit": int(getattr(result, "nit", -1)),
        "nfev": int(getattr(result, "nfev", -1)),
    }


def optimize_gait(
    robot: Biped | str | os.PathLike = "revolute",
    speed: float = 1.0,
    x0: np.ndarray | None = None,
    executor: Any = None,
    reuse: Gait | Mapping[str, Any] | None = None,
    **options: Any,
) -> Gait:
    """The energy-optimal cyclic gait of a robot at a walking speed (seed section IV).

    Args:
        robot: A :class:`Biped` or a robot name for :func:`~bipedknee.load_biped`.
        speed: Walking speed [m/s], > 0.
        x0: Warm start (parameters of a neighbouring gait, ``gait.metrics["parameters"]``, or
            what :func:`bipedknee.gait.warm_start.warm_start` hands on for either family: a
            free gait's record starts a free problem from its trajectory too, and a
            virtual-constraint problem from the parameters it recorded). A
            dictionary is read by parameter name when it names them all; the offsets
            ``alpha{j}_{k}`` of Bezier interior control points of a gait of a lower degree are
            elevated exactly (a cubic's are 0), so its parameters start a Bezier problem
            (``bezier_degree`` 4-8) on that gait's own path.
            With ``bezier_chain`` (default), the degrees below are solved first, each from the
            same ``x0`` when it is a dictionary of a gait of that degree or lower (else from
            their default starts), and their optimum, elevated, is a start too
            (``metrics["chain"]`` records them, ``metrics["start"]`` the start that won).
        executor: Where the starts of a global search (``search="global"``) run: a
            ``concurrent.futures.Executor`` or a ``distributed.Client`` (see
            :func:`solve_problem`); ``None``: in this process.
        reuse: A gait of the same robot, speed and options found by a global search (or its
            ``metrics["search"]["global_record"]``): where its global starts ended is taken
            instead of running them again (:mod:`bipedknee.gait.search_record`; every end
            point is evaluated again, and a record of another problem is ignored).
        options: :class:`~bipedknee.gait.options.GaitOptions` fields, e.g. ``friction_coefficient=0.6``,
            ``clearance=0.02``, ``step_length=0.5``, ``method="trust-constr"``;
            ``family="free"``: the free-trajectory gait (:func:`bipedknee.gait.free.optimize_free`,
            warm-started from this function's virtual-constraint gait, which ``x0`` then starts).

    Returns:
        The gait; ``gait.is_feasible()`` holds.

    The problem is built (:class:`~bipedknee.gait.problem.GaitProblem`), solved
    (:func:`solve_problem`, on one BLAS thread) and its solution evaluated on the output grid
    (:func:`build_gait`); ``gait.metrics["search"]`` records the search (starts, distinct optima,
    evaluations, time).

    Raises:
        InvalidInput: A bad speed or option value.
        UnknownParameter: An option that does not exist.
        GaitNotFound: No gait satisfies the constraints at this speed (carries the best attempt
            and SciPy's result).
    """
    speed = as_positive(speed, "speed")
    opts = GaitOptions.from_kwargs(**options)
    if isinstance(reuse, Gait):
        reuse = (reuse.metrics.get("search") or {}).get("global_record")
    elif reuse is not None and not isinstance(reuse, Mapping):
        raise InvalidInput("reuse", reuse, "None, a Gait or a global search record (a mapping)")
    biped = robot if isinstance(robot, Biped) else shared_biped(robot)
    if opts.family == "free":  # direct collocation from the virtual-constraint optimum
        from .free import optimize_free

        return optimize_free(biped, speed, opts, x0=x0, executor=executor)
    compilation.compile_in_background()  # on a cold cache: half the kernels compile aside
    problem = GaitProblem(biped, speed, opts)
    x0 = virtual_part(x0)  # a neighbour's free gait starts from its virtual-constraint start
    given = dict(x0) if isinstance(x0, dict) else None
    if isinstance(x0, dict):
        names = problem.parameter_names
        alphas = {str(n) for n in x0 if str(n).startswith("alpha")}
        if any(alphas == set(interior_names(m)) for m in range(3, opts.bezier_degree)):
            try:  # a gait of a lower degree: its own path, elevated exactly
                x0 = elevate_parameters(x0, opts.bezier_degree)
            except InvalidInput:
                pass  # not finite numbers: the check below names x0
        if all(n in x0 or n.startswith("alpha") for n in names):
            # by name: a gait of a lower degree starts a Bezier problem on its own path (its
            # interior offsets elevated; a cubic's are 0, the cubic's control points)
            x0 = [x0.get(n, 0.0) for n in names]
        else:
            x0 = list(x0.values())
    if x0 is not None:  # (as_vector converts, and names x0 when it cannot)
        try:
            x0 = as_vector(x0, problem.size, "x0")
        except InvalidInput:
            raise InvalidInput(
                "x0", x0, f"{problem.size} finite parameters {problem.parameter_names}"
            ) from None
    elevated, chain = None, ()
    if opts.bezier_chain and opts.bezier_degree > 3:
        elevated, chain = _chain_start(problem, given, executor)
    with one_blas_thread():  # the solve holds it too; this covers the output grid and refinement
        tic = time.perf_counter()
        solution = solve_problem(
            problem,
            x0,
            warm_start=x0 is not None,
            executor=executor,
            reuse=reuse,
            elevated=elevated,
            chain=chain,
        )
        gait = build_gait(problem, solution, wall_time=time.perf_counter() - tic)
        result = solution.result
        if (
            not gait.is_feasible(opts.feasibility_tolerance)
            and problem.violation(solution.parameters) <= opts.feasibility_tolerance
        ):
            # feasible on the optimiser's nodes but not on the output grid: the nodes under-resolve
            # the step; polish on twice as many nodes from the solution found
            fine = GaitProblem(
                biped, speed, opts.with_changes(nodes=min(2 * opts.nodes, MAX_NODES))
            )
            polished = search._minimize(fine, solution.parameters, opts.method, opts.max_iterations)
            refined = replace(
                solution,
                parameters=polished.x,
                result=polished,
                start=solution.start + "+refined",
            )
            candidate = build_gait(fine, refined, wall_time=time.perf_counter() - tic)
            if candidate.is_feasible(opts.feasibility_tolerance) or (
                candidate.max_violation() < gait.max_violation()
            ):
                gait, result = candidate, polished
        if elevated is not None:
            # the chain's promise on the output grid: the degree below's gait, elevated, is a gait
            # of this degree; keep it where the search ended costlier or infeasible
            kept = build_gait(
                problem,
                replace(solution, parameters=elevated, start="elevated+kept"),
                wall_time=time.perf_counter() - tic,
            )
            tol = opts.feasibility_tolerance
            if kept.is_feasible(tol) and (not gait.is_feasible(tol) or kept.cost < gait.cost):
                run = next(s for s in solution.starts if s.name == "elevated")
                gait, result = kept, run.result
        if not gait.is_feasible(opts.feasibility_tolerance):
            worst = min(
                gait.constraint_margins.items(),
                key=lambda kv: (
                    kv[1] if gait.metrics["constraints"][kv[0]]["type"] == "ineq" else -abs(kv[1])
                ),
            )
            reason = (
                f"{result.message} (most violated: {worst[0]}, normalised margin {worst[1]:.3g})"
            )
            raise GaitNotFound(biped.name, speed, reason, best=gait, result=result)
    return gait


#: Most gaits of the degrees below that a thread keeps from its chains (``bezier_chain``): a solve
#: is deterministic, and the study's return sweeps (the same point again) or a caller going up
#: the degrees at one speed would solve the same degrees below again; 32 cover a few points of a
#: study at degree 8 and bound the memory to a few MB.
CHAIN_MEMO = 32

_CHAINS = threading.local()


def _chain_start(
    problem: GaitProblem, given: dict[str, Any] | None, executor: Any
) -> tuple[np.ndarray | None, tuple[dict[str, Any], ...]]:
    """The start of the chain of ``GaitOptions.bezier_chain`` for a problem of degree M > 3.

    The gait of degree M - 1 is optimised with the same options (:func:`optimize_gait`, so with
    its own chain below it) from ``given`` when that is a dictionary of a gait of degree M - 1
    or lower, and elevated exactly (:func:`~bipedknee.gait.virtual_constraints.elevate_parameters`).
    The outcome is kept for the same robot (the same object), speed, options and start
    (:data:`CHAIN_MEMO`).

    Returns:
        ``(elevated parameters (size,) or None where no gait of degree M - 1 was found, the
        chain's record: one entry per degree 3..M - 1)``.
    """
    opt = problem.options
    lower = opt.bezier_degree - 1
    x0 = None
    if given is not None:
        alphas = {str(n) for n in given if str(n).startswith("alpha")}
        if any(alphas == set(interior_names(m)) for m in range(3, lower + 1)):
            x0 = given
    options = opt.with_changes(bezier_degree=lower)
    try:
        start_key = None if x0 is None else tuple(sorted((str(k), float(v)) for k, v in x0.items()))
    except (TypeError, ValueError):
        start_key = ()  # not numbers: optimize_gait says what is wrong, nothing is kept
    key = (id(problem.biped), problem.speed, options, start_key)
    memo = _CHAINS.__dict__.setdefault("memo", OrderedDict())
    hit = memo.get(key)
    if hit is not None and hit[0] is problem.biped:
        memo.move_to_end(key)
        below = hit[1]
    else:
        try:
            below = optimize_gait(
                problem.biped, problem.speed, x0=x0, executor=executor, **options.to_dict()
            )
        except GaitNotFound as exc:
            below = exc
        if start_key != ():
            memo[key] = (problem.biped, below)  # the robot too: its id is not reused meanwhile
            while len(memo) > CHAIN_MEMO:
                memo.popitem(last=False)
    if isinstance(below, GaitNotFound):
        best = below.best
        record = list(best.metrics.get("chain", [])) if best is not None else []
        entry = {"degree": lower, "cost": None, "start": None, "wall_time": None}
        return None, (*record, entry)
    entry = {
        "degree": lower,
        "cost": float(below.cost),
        "start": below.metrics["start"],
        "wall_time": below.metrics["wall_time"],
    }
    values = elevate_parameters(below.metrics["parameters"], opt.bezier_degree)
    start = np.array([values[n] for n in problem.parameter_names], dtype=float)
    return start, (*below.metrics.get("chain", []), entry)
