"""What a gait hands on as the start of a neighbouring solve, for either family of gaits.

A study walks along the speed axis and starts each point from its neighbour's gait; its return
sweeps do it again from the other side, and a design search starts each design from the
reference robots' gaits. What a gait can hand on depends on its family
(:func:`warm_start`):

* a virtual-constraint gait: its parameters (``metrics["parameters"]``, in the problem's order),
  the ``x0`` that :func:`~bipedknee.gait.solve.optimize_gait` takes;
* a free-trajectory gait, whose decision variables are its trajectories, not a parameter
  vector of virtual constraints: a *free start* record (:data:`FREE_START`), its collocation
  mesh (joint angles, rates, torques and power bounds at the mesh times, with its period and
  step length) and the parameters of the virtual-constraint gait it started from.

``optimize_gait(robot, speed, family="free", x0=record)`` starts the virtual-constraint search
from the record's parameters (as a study of the virtual family starts it from its neighbour's),
and IPOPT from two points (:func:`~bipedknee.gait.free.optimize_free`): the virtual-constraint
gait at this speed, which bounds the free optimum by its C_W, and the neighbour's trajectory
carried to this speed (:func:`carried_mesh`: the same step length and joint paths in normalised
time, the period set by the new speed); the cheaper feasible gait wins and its
``metrics["start"]`` says which. A virtual-constraint problem given a free start takes its
parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..exceptions import InvalidInput

#: The ``"family"`` tag of a free start record (a mapping with ``"mesh"``, ``"period"``,
#: ``"step_length"`` and ``"parameters"``, as :func:`warm_start` makes it).
FREE_START = "free"

#: Name of the start from the virtual-constraint gait at the same speed (a free gait's
#: ``metrics["start"]``).
VIRTUAL_START = "virtual-constraint gait"

#: Name of the start from a neighbour's free gait carried to this speed.
NEIGHBOUR_START = "neighbour's free gait"


def warm_start(gait: Any) -> list[float] | dict[str, Any] | None:
    """The warm start a gait gives the solve of a neighbouring point (see the module).

    Args:
        gait: A :class:`~bipedknee.gait.result.Gait`.

    Returns:
        A virtual-constraint gait's parameters (a list, in the problem's order); a free gait's
        free start record (JSON-ready: lists of numbers); ``None`` when a free gait's record
        cannot be read.
    """
    if getattr(gait, "virtual_constraints", None) is not None:
        return [float(v) for v in gait.metrics["parameters"].values()]
    from .free_check import free_record

    try:
        t, q, dq, torque, power = free_record(
            dict(gait.metrics), lambda reason: InvalidInput("gait", "metrics", reason)
        )
    except (InvalidInput, TypeError):
        return None
    record = gait.metrics["free_trajectory"]
    parameters = record.get("warm_start_parameters")
    if not (
        isinstance(parameters, Mapping)
        and all(_is_number(v) for v in parameters.values())
        and parameters
    ):
        parameters = None
    return {
        "family": FREE_START,
        "speed": float(gait.speed),
        "period": float(gait.period),
        "step_length": float(gait.step_length),
        "mesh": {
            "t": t.tolist(),
            "q": q.tolist(),
            "dq": dq.tolist(),
            "torque": torque.tolist(),
            "power": power.tolist(),
        },
        "parameters": None
        if parameters is None
        else {str(k): float(v) for k, v in parameters.items()},
    }


def warm_parameters(gait: Any) -> list[float]:
    """A gait's start for a virtual-constraint search, as a list of parameters: a
    virtual-constraint gait's own; a free gait's, those of the virtual-constraint gait it
    started from (its free start's, empty when it recorded none). For callers that keep warm
    starts as lists of numbers (a design search's rows); a free problem given them starts from
    the virtual-constraint gait they lead to."""
    start = warm_start(gait)
    if start is None or isinstance(start, list):
        return start or []
    return [float(v) for v in (start["parameters"] or {}).values()]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def is_free_start(x0: Any) -> bool:
    """Whether ``x0`` is a free start record (a mapping tagged ``"family": "free"``)."""
    return isinstance(x0, Mapping) and x0.get("family") == FREE_START


def free_start(x0: Any) -> dict[str, Any] | None:
    """A free start record, checked: its mesh as arrays, its period and step length as floats.

    Args:
        x0: What :func:`warm_start` returns for a free gait, or anything else.

    Returns:
        ``None`` when ``x0`` is not a free start record; else ``{"t", "q", "dq", "torque",
        "power"}`` arrays, ``"period"`` [s], ``"step_length"`` [m] and ``"parameters"`` (a
        mapping of the virtual-constraint gait's parameters, or ``None``).

    Raises:
        InvalidInput: A record tagged free whose mesh, period or step length is not one (the
            message names the part).
    """
    if not is_free_start(x0):
        return None
    mesh = x0.get("mesh")
    if not isinstance(mesh, Mapping):
        raise InvalidInput("x0", "free start", "a mapping 'mesh' of the neighbour's free gait")
    out: dict[str, Any] = {}
    try:
        t = np.asarray(mesh.get("t"), dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput("x0.mesh.t", mesh.get("t"), "mesh times [s]") from None
    n = t.size
    if t.ndim != 1 or n < 3 or n % 2 == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InvalidInput("x0.mesh.t", t.shape, "2 N + 1 increasing finite mesh times [s]")
    out["t"] = t
    for key, width in (("q", 5), ("dq", 5), ("torque", 4), ("power", 4)):
        try:
            a = np.asarray(mesh.get(key), dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"x0.mesh.{key}", "not numbers", f"({n}, {width}) numbers") from None
        if a.shape != (n, width) or not np.all(np.isfinite(a)):
            raise InvalidInput(f"x0.mesh.{key}", a.shape, f"({n}, {width}) finite numbers")
        out[key] = a
    for key, unit in (("period", "s"), ("step_length", "m")):
        value = x0.get(key)
        if not _is_number(value) or value <= 0:
            raise InvalidInput(f"x0.{key}", value, f"a positive number [{unit}]")
        out[key] = float(value)
    parameters = x0.get("parameters")
    out["parameters"] = dict(parameters) if isinstance(parameters, Mapping) else None
    return out


def virtual_part(x0: Any) -> Any:
    """What a virtual-constraint search takes of ``x0``: a free start's parameters (``None``
    when it has none), anything else unchanged."""
    if not is_free_start(x0):
        return x0
    parameters = x0.get("parameters")
    return dict(parameters) if isinstance(parameters, Mapping) and parameters else None


def carried_mesh(problem: Any, start: Mapping[str, Any]) -> np.ndarray:
    """A neighbour's free gait carried to a free problem's speed and mesh: a decision vector.

    The neighbour's step length d and joint paths in normalised time s = t / T' are kept; the
    period becomes T = d / v at the problem's speed v, so the rates scale by T' / T; the torques
    are kept and the power bounds set to ``|Gamma omega|`` of the carried state. The parts are
    interpolated at the problem's mesh fractions: Theta by cubic Hermite splines on its rates,
    dTheta and Gamma by cubic splines (on a mesh of as many intervals, the points themselves).

    Args:
        problem: The :class:`~bipedknee.gait.collocation.FreeGaitProblem`.
        start: A free start checked by :func:`free_start`.

    Returns:
        The decision vector, (problem.n,).
    """
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    old_period = float(start["t"][-1])
    s_old = start["t"] / old_period
    period = start["step_length"] / problem.speed
    s = problem.mesh.fractions
    dq = start["dq"] * (old_period / period)
    theta = CubicHermiteSpline(s_old, start["q"], dq * period)(s)
    dtheta = CubicSpline(s_old, dq)(s)
    torque = CubicSpline(s_old, start["torque"])(s)
    power = np.empty_like(torque)
    for i in range(problem.mesh.points):
        omega = problem.biped.state(theta[i], dtheta[i], stance=problem.stance).actuated_velocity
        power[i] = np.abs(torque[i] * omega)
    return problem.pack(theta, dtheta, torque, power, period)


def solve_free_starts(problem: Any, warm: Any, given: Mapping[str, Any] | None, tic: float):
    """Solve a free problem from its starts and build the cheapest feasible gait.

    The starts: :data:`VIRTUAL_START`, the virtual-constraint gait ``warm`` at the problem's
    speed (:func:`~bipedknee.gait.free.initial_guess`), then, when ``given``,
    :data:`NEIGHBOUR_START`, the neighbour's free gait carried here (:func:`carried_mesh`). Each
    start that IPOPT solves (status 0 or 1, the scaled violation within the problem's
    ``feasibility_tolerance``) is built into a gait (:func:`~bipedknee.gait.free_check.build_free_gait`,
    the per-interval integration); the cheapest gait feasible on its integrated motion wins,
    else the least violating built one (which the caller refuses). The gait's
    ``metrics["start"]`` names its start, ``metrics["free_trajectory"]["start_costs"]`` holds
    each start's C_W (``None``: not solved, or infeasible).

    Args:
        problem: The :class:`~bipedknee.gait.collocation.FreeGaitProblem`.
        warm: The virtual-constraint gait at the same speed.
        given: A neighbour's free start checked by :func:`free_start`, or ``None``.
        tic: :func:`time.perf_counter` at the start of the whole solve (the gait's wall time).

    Returns:
        ``(gait, solution)``: the gait (``None`` when no start was solved) and its IPOPT solution
        (the first start's when none was solved).
    """
    import time

    from .free import build_free_gait, initial_guess, solve_free_problem

    tolerance = problem.options.feasibility_tolerance
    starts = [(VIRTUAL_START, initial_guess(problem, warm))]
    if given is not None:
        starts.append((NEIGHBOUR_START, carried_mesh(problem, given)))
    built, costs, first = [], {}, None
    for name, z0 in starts:
        solution = solve_free_problem(problem, z0)
        first = first or solution
        costs[name] = None
        if solution.status not in (0, 1) or not solution.violation <= tolerance:
            continue
        gait = build_free_gait(problem, solution, warm, wall_time=time.perf_counter() - tic)
        if gait.is_feasible(tolerance):
            costs[name] = float(gait.cost)
        built.append((name, gait, solution))
    if not built:
        return None, first

    def preference(entry: tuple[str, Any, Any]) -> tuple[int, float]:
        gait = entry[1]
        return (0, gait.cost) if gait.is_feasible(tolerance) else (1, gait.max_violation())

    name, gait, solution = min(built, key=preference)  # the first of equals: the virtual start
    gait.metrics["start"] = name
    gait.metrics["free_trajectory"]["start_costs"] = costs
    gait.metrics["wall_time"] = float(time.perf_counter() - tic)
    return gait, solution
