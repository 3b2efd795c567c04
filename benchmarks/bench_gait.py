"""Speed of the gait optimisation (issue targets: revolute gait <= 0.25 s, four-bar <= 0.75 s,
one evaluation <= 2x the Pinocchio calls it needs). Prints its figures; asserts nothing.

Three evaluation times are printed: one evaluation alone as the optimiser asks for it (objective,
inequalities and equalities at a new point: what a line-search step costs), one evaluation inside a
finite-difference batch (``GaitProblem.finite_differences``: the parameter vector and its
perturbations evaluated together, which is how about 9 of every 10 steps of an SLSQP run are
evaluated), and one full evaluation (a ``StepEvaluation`` with all its arrays, which the optimiser
does not build). The floor is the Pinocchio calls one evaluation makes, timed alone in a loop on the
same configurations, in the same round as the evaluations.

``--row-interval K`` hands SLSQP the minima of runs of K check points (``GaitOptions.row_interval``;
0, the default, every margin).

Usage: python benchmarks/bench_gait.py [--runs N] [--rounds R] [--speed V] [--row-interval K]
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import time

import numpy as np
import pinocchio as pin

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import solve_problem

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def pinocchio_floor(problem: GaitProblem, p: np.ndarray, repeats: int = 30) -> float:
    """Time of the Pinocchio calls one evaluation makes, alone [s]: those of the path profile (5
    kinematic calls per node and two batched inverse dynamics, FastSingleSupport.tree_calls) and
    of the impact (4 calls, FastSingleSupport.impact_calls); the leg shapes of the inverse
    geometric model are interpolated (FastSingleSupport.leg_hips), with no call."""
    ev = problem.evaluate(p)
    fast = problem.fast
    model, data = fast.model, fast.data
    X = ev.profile.x.copy()
    X[:, :2] = 0.0
    dX = np.random.default_rng(0).normal(size=X.shape)
    sf, wf = fast.stance_foot, fast.swing_foot
    x_end = fast.configuration(ev.theta_end)
    pool = pin.ModelPool(model, 1)
    XT, dXT, zT = X.T.copy(), dX.T.copy(), np.zeros_like(dX.T)
    best = np.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        for x, dx in zip(X, dX):
            pin.computeJointJacobiansTimeVariation(model, data, x, dx)
            pin.jacobianCenterOfMass(model, data, False)
            pin.getFrameJacobian(model, data, sf, _LWA)
            pin.getFrameJacobian(model, data, wf, _LWA)
            pin.getFrameJacobianTimeVariation(model, data, sf, _LWA)
        pin.rneaInParallel(1, pool, XT, dXT, dXT)
        pin.rneaInParallel(1, pool, XT, zT, dXT)
        pin.crba(model, data, x_end)  # impact matrices
        pin.computeJointJacobians(model, data, x_end)
        pin.getFrameJacobian(model, data, sf, _LWA)
        pin.getFrameJacobian(model, data, wf, _LWA)
        best = min(best, time.perf_counter() - tic)
    return best


def _best_time(run, p: np.ndarray, repeats: int, per: int = 1) -> float:
    """Best of repeats of ``run(q)`` at fresh points q next to p (defeating the caches), divided
    by ``per`` [s]."""
    best = np.inf
    for _ in range(repeats):
        q = p + 1e-9 * next(_FRESH)
        tic = time.perf_counter()
        run(q)
        best = min(best, (time.perf_counter() - tic) / per)
    return best


def single_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 10) -> float:
    """One evaluation of the cost and all constraints, alone, as the optimiser asks for it
    (objective, inequalities, equalities) [s] (best of repeats)."""

    def run(q):
        problem.objective(q)
        problem.inequalities(q)
        problem.equalities(q)

    return _best_time(run, p, repeats)


def full_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 10) -> float:
    """One full evaluation (a StepEvaluation with every per-node array), alone [s]."""
    return _best_time(problem.evaluate, p, repeats)


def batched_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 5) -> float:
    """One evaluation inside a finite-difference batch (size + 1 evaluations) [s]."""

    def run(q):
        problem.finite_differences(q, lambda ev: ev.scaled_inequalities)

    return _best_time(run, p, repeats, per=problem.size + 1)


_FRESH = itertools.count(1)


def paired_figures(problem: GaitProblem, p: np.ndarray, rounds: int = 10) -> dict[str, float]:
    """Medians over rounds of the floor, the three evaluation times and their ratios to the floor.

    Each round times the floor and the evaluations back to back (best of 20 calls each, 10
    batches), so that the ratios compare like with like: this machine's speed drifts by 10-50 %
    between seconds.
    """
    rows = []
    for _ in range(rounds):
        floor = pinocchio_floor(problem, p, repeats=20)
        alone = single_evaluation_time(problem, p, repeats=20)
        batched = batched_evaluation_time(problem, p, repeats=10)
        full = full_evaluation_time(problem, p, repeats=20)
        rows.append((floor, alone, batched, full, alone / floor, batched / floor))
    names = ("floor", "alone", "batched", "full", "alone_ratio", "batched_ratio")
    return {n: statistics.median(col) for n, col in zip(names, zip(*rows))}


def optimisation_figures(
    robot: str, speed: float, runs: int, row_interval: int = 0
) -> dict[str, float]:
    """Median time of one optimisation from the default guess, its range, SLSQP's function
    evaluations, the steps evaluated in all (finite differences included) and the cost."""
    times, nfev, steps = [], [], []
    gait = None
    for _ in range(runs):
        biped = bk.load_biped(robot)  # cold start: knee maps and caches rebuilt
        problem = GaitProblem(biped, speed, bk.GaitOptions(row_interval=row_interval))
        tic = time.perf_counter()
        solution = solve_problem(problem)  # on one BLAS thread, as every caller
        times.append(time.perf_counter() - tic)
        nfev.append(solution.result.nfev)
        steps.append(solution.evaluations)
        if gait is None:
            gait = bk.optimize_gait(biped, speed, row_interval=row_interval)
    return {
        "median": statistics.median(times),
        "min": min(times),
        "max": max(times),
        "nfev": statistics.median(nfev),
        "steps": statistics.median(steps),
        "cost": gait.cost,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5, help="optimisations per robot")
    parser.add_argument("--rounds", type=int, default=10, help="paired evaluation rounds")
    parser.add_argument("--speed", type=float, default=1.0)
    parser.add_argument("--row-interval", type=int, default=0, help="GaitOptions.row_interval")
    args = parser.parse_args()
    print(
        f"bipedknee {bk.__version__}, Pinocchio {pin.__version__}, speed {args.speed} m/s, "
        f"row_interval {args.row_interval}, load average {os.getloadavg()[0]:.1f}"
    )
    print(
        f"{'robot':<10}{'floor':>7}{'alone':>7}{'batched':>8}{'full':>7}{'ratio':>12}"
        f"{'optimise [s]':>14}{'range [s]':>13}{'nfev':>6}{'steps':>7}"
        f"{'C_W [J/m]':>11}"
    )
    for robot in ("revolute", "fourbar"):
        problem = GaitProblem(bk.load_biped(robot), args.speed)
        e = paired_figures(problem, problem.initial_guess(), args.rounds)
        o = optimisation_figures(robot, args.speed, args.runs, args.row_interval)
        ratio = f"{e['alone_ratio']:.2f} / {e['batched_ratio']:.2f}"
        print(
            f"{robot:<10}{e['floor'] * 1e3:>7.3f}{e['alone'] * 1e3:>7.3f}"
            f"{e['batched'] * 1e3:>8.3f}{e['full'] * 1e3:>7.3f}{ratio:>12}"
            f"{o['median']:>14.3f}{o['min']:>7.3f}-{o['max']:.3f}{o['nfev']:>6.0f}"
            f"{o['steps']:>7.0f}{o['cost']:>11.3f}"
        )
    print(
        "floor, alone, batched, full: [ms], medians over paired rounds; ratio: alone / batched"
        " evaluation over the floor;\nfull: a StepEvaluation with its arrays; optimise: median"
        " over the runs;\nsteps: steps evaluated by one optimisation (finite differences and the"
        " final checks on the 81-node output grid included)"
    )


if __name__ == "__main__":
    main()
