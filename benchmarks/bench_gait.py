"""Speed of the gait optimisation (issue targets: revolute gait <= 0.25 s, four-bar <= 0.75 s,
one evaluation <= 2x the Pinocchio calls it needs). Prints its figures; asserts nothing.

Two evaluation times are printed: one evaluation alone (what a line-search step costs), and one
evaluation inside a finite-difference batch (``GaitProblem.finite_differences``: the parameter
vector and its perturbations evaluated together, which is how 8 of every 9-10 evaluations of an
SLSQP run are made). The floor is the Pinocchio calls one evaluation makes, timed alone in a loop
on the same configurations.

Usage: python benchmarks/bench_gait.py [--runs N] [--speed V]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

import bipedknee as bk
from bipedknee.optimize import GaitProblem

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def pinocchio_floor(problem: GaitProblem, p: np.ndarray, repeats: int = 30) -> float:
    """Time of the Pinocchio calls one evaluation makes, alone [s]: the path profile (6 kinematic
    calls per node and two batched inverse dynamics, see FastSingleSupport.profile), the two leg
    shapes of the inverse geometric model and the impact matrices."""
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
            pin.jacobianCenterOfMass(model, data, x, False)
            pin.getFrameJacobian(model, data, sf, _LWA)
            pin.updateFramePlacement(model, data, sf)
            pin.updateFramePlacement(model, data, wf)
            pin.forwardKinematics(model, data, x, dx, dx)
            pin.getFrameClassicalAcceleration(model, data, sf, _LWA)
        pin.rneaInParallel(1, pool, XT, dXT, dXT)
        pin.rneaInParallel(1, pool, XT, zT, dXT)
        for _ in range(2):  # leg shapes
            pin.forwardKinematics(model, data, x_end)
            pin.updateFramePlacement(model, data, sf)
        pin.crba(model, data, x_end)  # impact matrices
        pin.computeJointJacobians(model, data, x_end)
        pin.updateFramePlacement(model, data, sf)
        pin.getFrameJacobian(model, data, sf, _LWA)
        pin.getFrameJacobian(model, data, wf, _LWA)
        best = min(best, time.perf_counter() - tic)
    return best


def single_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 50) -> float:
    """One evaluation of the cost and all constraints, alone, as the optimiser asks for it
    (objective, inequalities, equalities) [s] (best of repeats)."""
    best = np.inf
    for k in range(repeats):
        q = p + 1e-9 * (k + 1)  # defeat the cache
        tic = time.perf_counter()
        problem.objective(q)
        problem.inequalities(q)
        problem.equalities(q)
        best = min(best, time.perf_counter() - tic)
    return best


def full_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 50) -> float:
    """One full evaluation (a StepEvaluation with every per-node array), alone [s]."""
    best = np.inf
    for k in range(repeats):
        q = p + 1e-9 * (k + 1)
        tic = time.perf_counter()
        problem.evaluate(q)
        best = min(best, time.perf_counter() - tic)
    return best


def batched_evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 30) -> float:
    """One evaluation inside a finite-difference batch (size + 1 evaluations) [s]."""
    best = np.inf
    for k in range(repeats):
        q = p + 1e-9 * (k + 1)
        tic = time.perf_counter()
        problem.finite_differences(q, lambda ev: ev.scaled_inequalities)
        best = min(best, (time.perf_counter() - tic) / (problem.size + 1))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5, help="optimisations per robot")
    parser.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, Pinocchio {pin.__version__}, speed {args.speed} m/s")
    print(
        f"{'robot':<10}{'alone [ms]':>11}{'batched [ms]':>13}{'full [ms]':>10}{'floor [ms]':>11}"
        f"{'ratio':>14}"
        f"{'optimise [s]':>14}{'range [s]':>13}{'evals':>7}{'C_W [J/m]':>11}"
    )
    for robot in ("revolute", "fourbar"):
        biped = bk.load_biped(robot)
        problem = GaitProblem(biped, args.speed)
        p0 = problem.initial_guess()
        t_single = single_evaluation_time(problem, p0)
        t_batch = batched_evaluation_time(problem, p0)
        t_full = full_evaluation_time(problem, p0)
        t_floor = pinocchio_floor(problem, p0)
        times, counts = [], []
        gait = None
        for _ in range(args.runs):
            biped = bk.load_biped(robot)  # cold start: knee maps and caches rebuilt
            tic = time.perf_counter()
            gait = bk.optimize_gait(biped, args.speed)
            times.append(time.perf_counter() - tic)
            counts.append(gait.metrics["optimizer"]["nfev"])
        ratio = f"{t_single / t_floor:.1f} / {t_batch / t_floor:.1f}"
        spread = f"{min(times):.3f}-{max(times):.3f}"
        print(
            f"{robot:<10}{t_single * 1e3:>11.3f}{t_batch * 1e3:>13.3f}{t_full * 1e3:>10.3f}"
            f"{t_floor * 1e3:>11.3f}"
            f"{ratio:>14}{statistics.median(times):>14.3f}{spread:>13}"
            f"{statistics.median(counts):>7.0f}{gait.cost:>11.3f}"
        )
    print(
        "ratio: alone / batched evaluation over the floor; full: a StepEvaluation with its arrays;"
        " optimise: median over the runs"
    )


if __name__ == "__main__":
    main()
