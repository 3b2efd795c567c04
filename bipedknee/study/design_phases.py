"""The two phases of a knee design search (:mod:`.design_run`): the exploration, Sobol points of
the unit cube, and the refinement, Nelder-Mead from the best designs of distinct families, each
a thread that submits its designs to the run's workers.
"""

from __future__ import annotations

import itertools
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

import numpy as np

from .design_config import PENALTY

#: Nelder-Mead's tolerances of a refinement, in the unit cube and on the objective: 1e-3 of the
#: box is 0.08 mm across (below any manufacturing tolerance), 1e-4 of C_W is the scatter between
#: starts that reach the same gait optimum (docs/modelling.md, "return sweeps").
XATOL, FATOL = 1e-3, 1e-4


class _Stop(Exception):
    """Ends a refinement thread (the budget of this run is spent, or the run was interrupted)."""


def explore(run) -> None:
    """The exploration: each Sobol point's design, recorded at once when inadmissible, else
    submitted to the workers (every admissible design of the budget at once)."""
    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a budget not a power of two
        points = qmc.Sobol(run.space.dimension, scramble=True, seed=run.config["seed"]).random(
            run.config["designs"]
        )
    pending: dict[Future, dict[str, Any]] = {}
    settled = 0
    for index, u in enumerate(points):
        row, admissible = run.space.design_row(run.space.design(u), "explore", index)
        if row["id"] in run.done:
            settled += 1
            continue
        if not admissible:  # recorded at once, the tables once after the batch
            run.record(row, tables=False)
            settled += 1
            continue
        if not run.budget_left():
            break
        pending[run.submit(row)] = row
    with run.write_lock:
        run.write_tables()
    run.tick(settled)
    run.phase("exploration")
    while pending:
        finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in finished:
            run.finish(pending.pop(fut), fut.result())
            run.tick()
    with run.write_lock:
        run.write_tables()


def family_starts(run) -> list[dict[str, Any]]:
    """The best exploration designs, each at least ``family_separation`` from the others."""
    ok = sorted(
        (r for r in run.done.values() if r["phase"] == "explore" and r["status"] == "ok"),
        key=lambda r: r["objective"],
    )
    chosen: list[dict[str, Any]] = []
    for row in ok if run.config["refine"] else ():
        u = run.space.unit(run.geometry_of(row))
        if all(
            np.linalg.norm(u - run.space.unit(run.geometry_of(c)))
            >= run.config["family_separation"]
            for c in chosen
        ):
            chosen.append(row)
        if len(chosen) == run.config["refine"]:
            break
    return chosen


def refine(run) -> list[dict[str, Any]]:
    """The refinement: one Nelder-Mead thread per family start (:func:`family_starts`); the
    families' records."""
    starts = family_starts(run)
    run.tick(
        (run.config["refine"] - len(starts)) * run.config["refine_evaluations"]
    )  # families the exploration did not find
    if not starts:
        return []
    run.phase(f"refinement of {len(starts)} families (Nelder-Mead)")
    pool = ThreadPoolExecutor(max_workers=len(starts), thread_name_prefix="refinement")
    try:
        futures = [pool.submit(family, run, k, row) for k, row in enumerate(starts)]
        while True:  # a short timeout: Ctrl-C reaches this thread at once
            finished, running = wait(futures, timeout=0.5)
            if not running:
                break
        families = [f.result() for f in futures]
    except BaseException:
        run.stop.set()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return families


def family(run, k: int, start: dict[str, Any]) -> dict[str, Any]:
    """One refinement: Nelder-Mead in the unit cube from a family's start, each evaluation a
    design (:data:`~.design_config.PENALTY` without a score); the family's record."""
    from scipy.optimize import minimize

    u0 = np.clip(run.space.unit(run.geometry_of(start)), 0.0, 1.0)
    own = start.get("parameters") or {}
    counter = itertools.count()
    evaluations = []
    budget = run.config["refine_evaluations"]

    def objective(u: np.ndarray) -> float:
        if run.stop.is_set():
            raise _Stop
        index = next(counter)
        row, admissible = run.space.design_row(
            run.space.design(np.clip(u, 0.0, 1.0)), f"refine{k}", index
        )
        if row["id"] in run.done:
            row = run.done[row["id"]]
        elif not admissible:
            run.record(row)
        else:
            if not run.budget_left():
                raise _Stop
            row = run.finish(row, run.submit(row, own).result())
        if index < budget:
            run.tick()
        evaluations.append(row["id"])
        return float(row["objective"]) if row["status"] == "ok" else PENALTY

    dimension = run.space.dimension
    simplex = [u0]
    for i in range(dimension):
        step = np.zeros(dimension)
        step[i] = (
            run.config["simplex"] if u0[i] + run.config["simplex"] <= 1 else -run.config["simplex"]
        )
        simplex.append(u0 + step)
    try:
        minimize(
            objective,
            u0,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * dimension,
            options={
                "maxfev": budget,
                "initial_simplex": np.array(simplex),
                "xatol": XATOL,
                "fatol": FATOL,
            },
        )
    except _Stop:
        pass
    run.tick(max(0, budget - len(evaluations)))
    scored = [run.done[i] for i in evaluations if i in run.done and run.done[i]["status"] == "ok"]
    best = min(scored, key=lambda r: r["objective"]) if scored else start
    return {
        "family": k,
        "start": start["id"],
        "start_objective": start["objective"],
        "best": best["id"],
        "best_objective": best["objective"],
        "evaluations": len(evaluations),
        "designs": list(dict.fromkeys([start["id"], *evaluations])),
    }
