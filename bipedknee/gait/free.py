"""Solving the free-trajectory gait problem with IPOPT, and checking the solution between its points.

The problem is :class:`~bipedknee.gait.collocation.FreeGaitProblem`; it starts from a
virtual-constraint gait at the same speed (:func:`initial_guess`): every such gait is a feasible
point of the free problem, so the free optimum costs at most its C_W.

**Solver.** IPOPT through ``cyipopt`` (``pip install "bipedknee[free]"``, the ``cyipopt-wheels``
manylinux wheel with IPOPT bundled): an interior-point method for large sparse NLPs that takes
the problem's exact sparse Jacobian (analytical derivatives of the dynamics and the impact,
:mod:`bipedknee.model.derivatives`), with a limited-memory quasi-Newton Hessian (the dynamics'
second derivatives are not available). SciPy's SLSQP, which the virtual-constraint problem
uses, factors dense matrices of the problem's size (about 1500 x 2500 here) at every iteration.

**The check between the points** (:func:`integrate_intervals`): the solved torques (the quadratic
of each interval through its three points) drive the reduced dynamics from each interval's first
point over the interval (SciPy ``solve_ivp``, DOP853); the state miss at the interval's end, the
C_W of the integrated motion and every path constraint on the integrated motion at
``check_points`` equally spaced times are reported beside the collocated ones. A whole-step
open-loop integration would diverge on an unstable gait and is not the check.

**Stability.** The criterion delta of eq. (29) is a property of the hybrid zero dynamics of
virtual constraints; a free gait has none, so no delta is reported for it (``None``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import as_count, as_positive
from ..exceptions import GaitNotFound, InvalidInput
from .collocation import FreeGaitProblem
from .constraints import clearance_floor
from .options import CLEARANCE_SPANS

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

#: Relative and absolute tolerances of the per-interval integration (DOP853): far below the
#: collocation error they measure.
INTEGRATION_RTOL = 1e-10
INTEGRATION_ATOL = 1e-10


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


@dataclass(frozen=True)
class IntervalCheck:
    """The solved torques integrated over each interval from its first point.

    Attributes:
        state_miss: Largest ``|x(t_k+1) - x_k+1|`` over the intervals, for Theta [rad] and
            dTheta [rad/s]: (theta_miss, rate_miss).
        interval_misses: Per interval, the largest |miss| of Theta and dTheta, (N, 2).
        integrated_cost: C_W of the integrated motion (the torques' quadratics) [J/m].
        collocated_cost: C_W at the points (Simpson's rule) [J/m].
        t: The check times [s], (check_points,).
        theta: Theta of the integrated motion at t [rad], (check_points, 5).
        dtheta: dTheta at t [rad/s], (check_points, 5).
        torque: Gamma at t [N m], (check_points, 4).
        margins: Worst margin of each path constraint on the integrated motion, normalised by
            its scale (>= 0 when it holds): friction, clearance, joint_limits, motor_template.
    """

    state_miss: tuple[float, float]
    interval_misses: np.ndarray
    integrated_cost: float
    collocated_cost: float
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    torque: np.ndarray
    margins: dict[str, float] = field(default_factory=dict)

    @property
    def cost_difference(self) -> float:
        """Relative difference of the integrated and the collocated C_W [1]."""
        return abs(self.integrated_cost - self.collocated_cost) / self.collocated_cost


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
) -> FreeSolution:
    """Solve the free-gait NLP with IPOPT from ``z0``.

    Args:
        problem: The problem.
        z0: Starting point (:func:`initial_guess`).
        max_iterations: IPOPT's iteration limit, 1 to :data:`MAX_SOLVER_ITERATIONS`.
        tolerance: IPOPT's ``tol`` (> 0).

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
    cl, cu = problem.constraint_bounds()
    nlp = cyipopt.Problem(n=problem.n, m=problem.m, problem_obj=problem, lb=lb, ub=ub, cl=cl, cu=cu)
    settings = {
        "hessian_approximation": "limited-memory",
        "tol": tolerance,
        "constr_viol_tol": CONSTRAINT_TOLERANCE,
        "acceptable_tol": 10 * tolerance,
        "max_iter": max_iterations,
        "print_level": 0,
        "sb": "yes",
        "mu_strategy": "adaptive",
    }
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
        iterations=int(getattr(nlp, "info", {}).get("iter_count", -1))
        if isinstance(getattr(nlp, "info", None), dict)
        else -1,
        wall_time=wall,
    )


def integrate_intervals(
    problem: FreeGaitProblem, z: np.ndarray, check_points: int | None = None
) -> IntervalCheck:
    """Integrate the solved torques over each interval from its first point (see the module).

    Args:
        problem: The problem.
        z: A decision vector (a solution).
        check_points: Equally spaced times of the path constraints' check (default
            ``options.check_points``, 161).
    """
    from scipy.integrate import solve_ivp

    opt = problem.options
    m = opt.check_points if check_points is None else as_count(
        check_points, "check_points", 5, 20001, "MAX_CHECK_POINTS")  # fmt: skip
    u = problem.unpack(z)
    N, T = problem.mesh.intervals, u["period"]
    h = T / N
    biped = problem.biped
    S = biped.actuator_rows(problem.stance)

    def torque_at(k, s):
        ga, gm, gc = u["torque"][2 * k], u["torque"][2 * k + 1], u["torque"][2 * k + 2]
        return ga * (1 - s) * (1 - 2 * s) + gm * 4 * s * (1 - s) + gc * s * (2 * s - 1)

    def rhs(t, y, k):
        gam = torque_at(k, t / h)
        st = biped.state(y[:5], y[5:10], stance=problem.stance)
        dd = st.forward_dynamics(gam)
        power = np.abs(gam * (S @ st.dx)).sum()
        return np.concatenate([y[5:10], dd, [power]])

    misses = np.empty((N, 2))
    energy = 0.0
    times = np.linspace(0.0, T, m)
    theta = np.empty((m, 5))
    dtheta = np.empty((m, 5))
    torque = np.empty((m, 4))
    which = np.minimum((times / h).astype(int), N - 1)
    for k in range(N):
        y0 = np.concatenate([u["theta"][2 * k], u["dtheta"][2 * k], [0.0]])
        sol = solve_ivp(rhs, (0.0, h), y0, method="DOP853", rtol=INTEGRATION_RTOL,
                        atol=INTEGRATION_ATOL, dense_output=True, args=(k,))  # fmt: skip
        end = sol.y[:, -1]
        misses[k, 0] = np.max(np.abs(end[:5] - u["theta"][2 * k + 2]))
        misses[k, 1] = np.max(np.abs(end[5:10] - u["dtheta"][2 * k + 2]))
        energy += end[10]
        inside = which == k
        local = times[inside] - k * h
        y = sol.sol(local)
        theta[inside] = y[:5].T
        dtheta[inside] = y[5:10].T
        torque[inside] = np.array([torque_at(k, s) for s in local / h])
    d = float(biped.state(u["theta"][-1]).point(problem.derivatives.biped.description.legs[
        biped.stance_legs(problem.stance)[1]].foot)[0])  # fmt: skip
    margins = path_margins(problem, theta, dtheta, torque, d)
    return IntervalCheck(
        state_miss=(float(misses[:, 0].max()), float(misses[:, 1].max())),
        interval_misses=misses,
        integrated_cost=float(energy / d),
        collocated_cost=problem.collocated_cost(z),
        t=times,
        theta=theta,
        dtheta=dtheta,
        torque=torque,
        margins=margins,
    )


def path_margins(problem: FreeGaitProblem, theta, dtheta, torque, step_length: float) -> dict:
    """Worst normalised margin of each path constraint along a sampled motion (>= 0: holds).

    Recomputed from the samples with the plain model (:meth:`Biped.state`), independently of the
    collocation's rows: friction (eq. 33), clearance (eq. 35, the inner samples), joint stops and
    motor template.
    """
    opt, biped = problem.options, problem.biped
    swing = biped.description.legs[biped.stance_legs(problem.stance)[1]].foot
    friction, foot, omega = [], [], []
    for th, dth, gam in zip(theta, dtheta, torque):
        dd = biped.forward_dynamics(th, dth, gam, stance=problem.stance)
        st = biped.state(th, dth, dd, stance=problem.stance)
        R = st.ground_reaction
        friction.append(opt.friction_coefficient * R[1] - abs(R[0]))
        foot.append(st.point(swing))
        omega.append(st.actuated_velocity)
    foot, omega = np.array(foot), np.array(omega)
    start = CLEARANCE_SPANS[opt.clearance_span]
    clear = foot[1:-1, 1] - clearance_floor(foot[1:-1, 0], step_length, opt.clearance, start)
    centre, radius = 0.5 * (problem.upper + problem.lower), 0.5 * (problem.upper - problem.lower)
    limits = radius - np.abs(np.asarray(theta)[:, :4] - centre)
    out = {
        "friction": float(np.min(friction)) / problem.scales["friction"],
        "clearance": float(np.min(clear)) / problem.scales["clearance"],
        "joint_limits": float(np.min(limits)) / problem.scales["joint_limits"],
    }
    if opt.motor_constraint:
        motor = opt.motor.max_torque(np.abs(omega)) - np.abs(torque)
        out["motor_template"] = float(np.min(motor)) / problem.scales["motor_template"]
    return out


def optimize_free_gait(
    biped: Any, speed: float, options: Any, warm_start: Any
) -> tuple[FreeGaitProblem, FreeSolution, IntervalCheck]:
    """The free-trajectory gait from a virtual-constraint gait at the same speed.

    Args:
        biped: The robot.
        speed: Walking speed [m/s].
        options: :class:`~bipedknee.gait.options.GaitOptions` (``family`` is not read).
        warm_start: A feasible virtual-constraint gait at ``speed``.

    Returns:
        The problem, its solution and the check between the points.

    Raises:
        GaitNotFound: IPOPT did not converge to a feasible point.
    """
    problem = FreeGaitProblem(biped, speed, options)
    z0 = initial_guess(problem, warm_start)
    solution = solve_free_problem(problem, z0, max_iterations=MAX_SOLVER_ITERATIONS)
    if solution.status not in (0, 1) or not solution.violation <= options.feasibility_tolerance:
        raise GaitNotFound(
            biped.name,
            speed,
            f"IPOPT: {solution.message} (status {solution.status}, violation "
            f"{solution.violation:.3g})",
            result=solution,
        )
    check = integrate_intervals(problem, solution.z)
    if not math.isfinite(check.integrated_cost):
        raise GaitNotFound(
            biped.name, speed, "the integrated motion is not finite", result=solution
        )
    return problem, solution, check
