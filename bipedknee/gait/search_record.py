"""The global search's starts kept in a gait's record, and their reuse by a later solve.

The global starts of a problem (:func:`bipedknee.gait.search.global_starts`) depend only on the
problem: the robot, the speed, the stance leg and the gait options, the local starts' own options
(``restarts``, ``restart_tolerance``) aside, since each global start runs on its own. A second
solve of the same problem (a study's return sweep re-solving a point from its neighbour's gait)
would run the same 64 optimisations to the same end points. Instead, a global search records
where each of its starts ended (``gait.metrics["search"]["global_starts"]``), and a solve given
that record (``optimize_gait(..., reuse=gait)``) takes those end points in place of running them.

A record is data from a file: it is used only when its problem key (a SHA-256 of what the
starts depend on) is the solve's own and every field has its type and size, and it is never
believed beyond what cannot be recomputed: the end points' C_W, violations, feasibility and
feasibility on the output grid are evaluated again from their parameters (one evaluation each, a
few milliseconds for all, against seconds for the optimisations). What is taken from the record
is where each start ended and SciPy's report of it (converged, status, iterations). A record that
fails any check is ignored and the starts run as before.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .problem import GaitProblem
from .result import robot_record

#: Version of the record's layout.
RECORD_VERSION = 1

#: Options that do not change what a global start does (they steer the local starts only).
LOCAL_ONLY_OPTIONS = ("restarts", "restart_tolerance")


def problem_key(problem: GaitProblem) -> str:
    """SHA-256 of what the global starts of ``problem`` depend on."""
    options = {k: v for k, v in problem.options.to_dict().items() if k not in LOCAL_ONLY_OPTIONS}
    text = json.dumps(
        [list(robot_record(problem.biped)), repr(float(problem.speed)), problem.stance, options],
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def make_record(problem: GaitProblem, outcomes: Sequence[Any], draws: int) -> dict[str, Any]:
    """The JSON-ready record of a global search's starts (``StartOutcome`` objects named
    ``sobolK``, in their order)."""
    entries = []
    for s in outcomes:
        if not s.name.startswith("sobol"):
            continue
        result = s.result
        entries.append(
            {
                "name": s.name,
                "start": np.asarray(s.start, dtype=float).tolist(),
                "parameters": np.asarray(s.parameters, dtype=float).tolist(),
                "converged": bool(s.converged),
                "status": int(s.status),
                "iterations": int(s.iterations),
                "message": str(getattr(result, "message", "")) if result is not None else "",
                "nfev": int(getattr(result, "nfev", -1)) if result is not None else -1,
            }
        )
    return {
        "version": RECORD_VERSION,
        "key": problem_key(problem),
        "draws": int(draws),
        "starts": entries,
    }


def reuse(problem: GaitProblem, record: Any) -> tuple[list[Any], int] | None:
    """The global starts' outcomes from a record, re-evaluated on ``problem``, and the points
    drawn to find them; ``None`` when the record does not belong to this problem or is not
    well formed (the starts then run)."""
    from scipy.optimize import OptimizeResult

    from .search import StartOutcome, _cost

    if not isinstance(record, Mapping) or record.get("version") != RECORD_VERSION:
        return None
    if record.get("key") != problem_key(problem):
        return None
    draws, entries = record.get("draws"), record.get("starts")
    limit = problem.options.global_starts
    if not _count(draws) or not isinstance(entries, list) or not 0 < len(entries) <= limit:
        return None
    names = [e.get("name") if isinstance(e, Mapping) else None for e in entries]
    if len(set(names)) != len(names):
        return None
    parsed = [_entry(e, problem.size) for e in entries]
    if any(p is None for p in parsed):
        return None
    lo, hi = np.array(problem.bounds(), dtype=float).T
    tol = problem.options.feasibility_tolerance
    outcomes = []
    for name, start, p, converged, status, iterations, message, nfev in parsed:
        if np.any(p < lo) or np.any(p > hi):
            return None
        p.setflags(write=False)
        violation = problem.violation(p)
        feasible = bool(violation <= tol and problem.scaled(p).ok)
        final = feasible and problem.violation(p, problem.options.output_nodes) <= tol
        result = OptimizeResult(
            x=p, success=converged, status=status, message=message, nit=iterations, nfev=nfev
        )
        outcomes.append(
            StartOutcome(
                name=name,
                start=start,
                parameters=p,
                cost=_cost(problem, p),
                violation=violation,
                feasible=feasible,
                final=final,
                converged=converged,
                status=status,
                iterations=iterations,
                evaluations=0,  # nothing was optimised now
                wall_time=0.0,
                result=result,
            )
        )
    return outcomes, int(draws)


def _count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**31


def _entry(entry: Any, size: int) -> tuple | None:
    """One start of a record, checked, or None."""
    if not isinstance(entry, Mapping):
        return None
    name = entry.get("name")
    if not (isinstance(name, str) and name.startswith("sobol") and name[5:].isdigit()):
        return None
    if len(name) > 16:
        return None
    vectors = []
    for field in ("start", "parameters"):
        value = entry.get(field)
        if not (isinstance(value, list) and len(value) == size):
            return None
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return None
        vector = np.array(value, dtype=float)
        if not np.all(np.isfinite(vector)):
            return None
        vectors.append(vector)
    converged, message = entry.get("converged"), entry.get("message")
    status, iterations, nfev = entry.get("status"), entry.get("iterations"), entry.get("nfev")
    if not isinstance(converged, bool) or not isinstance(message, str) or len(message) > 1000:
        return None
    for number in (status, iterations, nfev):
        if not (isinstance(number, int) and not isinstance(number, bool)):
            return None
        if not math.isfinite(number) or abs(number) >= 2**31:
            return None
    return (name, vectors[0], vectors[1], converged, status, iterations, message, nfev)
