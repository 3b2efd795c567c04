"""Solving the gait problem with SciPy, and turning its solution into a :class:`Gait`."""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import numpy as np
from scipy import optimize as sciopt

from .._blas import one_blas_thread
from .._validation import as_positive, as_vector
from ..exceptions import GaitNotFound, InvalidInput
from ..model.biped import Biped, load_biped
from . import compilation
from .options import MAX_NODES, GaitOptions
from .problem import GaitProblem
from .result import ACTUATORS, Gait, GaitSamples, robot_record


def _minimize(problem: GaitProblem, x0: np.ndarray, method: str, max_iterations: int):
    bounds = problem.bounds()
    if method == "SLSQP":
        constraints = [
            {"type": "ineq", "fun": problem.inequalities, "jac": problem.inequality_jacobian},
            {"type": "eq", "fun": problem.equalities, "jac": problem.equality_jacobian},
        ]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return sciopt.minimize(
                problem.objective,
                x0,
                jac=problem.objective_gradient,
                method="SLSQP",
                bounds=bounds,
                constraints=constraints,
                options={"maxiter": max_iterations, "ftol": problem.options.tolerance},
            )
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


def solve_problem(
    problem: GaitProblem, x0: np.ndarray | None = None, warm_start: bool = False
) -> tuple[np.ndarray, Any, str]:
    """Solve a gait problem from several starts, with a feasibility phase, keeping the best.

    The starts are the warm start (if given), the default initial guess and deterministic
    perturbations of it. The first one is always tried; up to ``options.restarts`` more follow,
    stopping early once the two cheapest feasible results agree within
    ``options.restart_tolerance`` (the optimum has been reached from two starts); further starts
    are tried only while no feasible gait is found. A run that the iteration limit stops at a
    cost below every feasible result so far is continued once, after a feasibility phase from
    where it stopped.

    Args:
        problem: The problem.
        x0: Starting parameters (default: :meth:`GaitProblem.initial_guess`).
        warm_start: ``x0`` comes from a neighbouring gait: try it before the default guess.

    Returns:
        ``(parameters, scipy_result, start)`` of the best feasible solution, where ``start``
        names the start that won; if none is feasible, the least-violating one.
    """
    opt = problem.options
    starts: list[tuple[str, np.ndarray]] = []
    if x0 is not None:
        starts.append(("warm" if warm_start else "given", np.asarray(x0, dtype=float)))
    starts.append(("default", problem.initial_guess()))
    starts += [(f"restart{k}", problem.initial_guess(k)) for k in range(1, opt.restarts + 2)]
    best = None
    costs: list[float] = []  # of the feasible results
    tol = opt.feasibility_tolerance
    for index, (name, start) in enumerate(starts):
        if costs and (index > opt.restarts or _confirmed(costs, opt.restart_tolerance)):
            break
        if problem.violation(start) > 0.5:
            start = _feasibility_phase(problem, start)
        result = _minimize(problem, start, opt.method, opt.max_iterations)
        if _cut_off(result, opt.method) and (not costs or problem.objective(result.x) < min(costs)):
            # stopped by the iteration limit short of an optimum cheaper than any found so far
            # (SLSQP creeping along active constraints just outside the tolerance: the warm start
            # of the revolute robot at 0.4 m/s): restore feasibility where it stopped, run again
            repaired = _feasibility_phase(problem, result.x)
            result = _continued(
                result, _minimize(problem, repaired, opt.method, opt.max_iterations)
            )
        p = result.x
        violation = problem.violation(p)
        feasible = violation <= tol and problem.scaled(p).ok
        if feasible:
            costs.append(problem.objective(p))
        # prefer results that also hold on the output grid (no refinement needed)
        final = feasible and problem.violation(p, opt.output_nodes) <= tol
        score = (0 if final else 1 if feasible else 2, costs[-1] if feasible else violation)
        if best is None or score < best[0]:
            best = (score, p, result, name)
    return best[1], best[2], best[3]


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


def build_gait(
    problem: GaitProblem,
    p: np.ndarray,
    result: Any = None,
    start: str = "",
    wall_time: float = np.nan,
) -> Gait:
    """Evaluate a solution on the output grid and collect its samples and metrics."""
    opt = problem.options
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
    **options: Any,
) -> Gait:
    """The energy-optimal cyclic gait of a robot at a walking speed (seed section IV).

    Args:
        robot: A :class:`Biped` or a robot name for :func:`~bipedknee.load_biped`.
        speed: Walking speed [m/s], > 0.
        x0: Warm start (parameters of a neighbouring gait, ``gait.metrics["parameters"]``).
        options: :class:`~bipedknee.gait.options.GaitOptions` fields, e.g. ``friction_coefficient=0.6``,
            ``clearance=0.02``, ``step_length=0.5``, ``method="trust-constr"``.

    Returns:
        The gait; ``gait.is_feasible()`` holds.

    BLAS runs on one thread while the gait is solved (:func:`bipedknee._blas.one_blas_thread`):
    the problem's matrices are small, and the API, the command line and the study's workers then
    run at the same speed and give the same numbers.

    Raises:
        InvalidInput: A bad speed or option value.
        UnknownParameter: An option that does not exist.
        GaitNotFound: No gait satisfies the constraints at this speed (carries the best attempt
            and SciPy's result).
    """
    speed = as_positive(speed, "speed")
    opts = GaitOptions.from_kwargs(**options)
    biped = robot if isinstance(robot, Biped) else load_biped(robot)
    if isinstance(x0, dict):
        x0 = np.array(list(x0.values()), dtype=float)
    compilation.compile_in_background()  # on a cold cache: half the kernels compile aside
    problem = GaitProblem(biped, speed, opts)
    if x0 is not None:
        try:
            x0 = as_vector(x0, problem.size, "x0")
        except InvalidInput:
            raise InvalidInput(
                "x0", x0, f"{problem.size} finite parameters {problem.parameter_names}"
            ) from None
    with one_blas_thread():
        tic = time.perf_counter()
        p, result, start = solve_problem(problem, x0, warm_start=x0 is not None)
        gait = build_gait(problem, p, result, start, wall_time=time.perf_counter() - tic)
        if (
            not gait.is_feasible(opts.feasibility_tolerance)
            and problem.violation(p) <= opts.feasibility_tolerance
        ):
            # feasible on the optimiser's nodes but not on the output grid: the nodes under-resolve
            # the step; polish on twice as many nodes from the solution found
            fine = GaitProblem(
                biped, speed, opts.with_changes(nodes=min(2 * opts.nodes, MAX_NODES))
            )
            polished = _minimize(fine, p, opts.method, opts.max_iterations)
            candidate = build_gait(
                fine, polished.x, polished, start + "+refined", wall_time=time.perf_counter() - tic
            )
            if candidate.is_feasible(opts.feasibility_tolerance) or (
                candidate.max_violation() < gait.max_violation()
            ):
                gait, result = candidate, polished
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
