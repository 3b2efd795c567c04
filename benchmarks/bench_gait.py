"""Speed of the gait optimisation (issue targets: revolute gait <= 0.25 s, four-bar <= 0.75 s,
one evaluation <= 2x the Pinocchio calls it needs). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_gait.py [--runs N]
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


def pinocchio_floor(problem: GaitProblem, p: np.ndarray, repeats: int = 50) -> float:
    """Time of the Pinocchio calls one evaluation makes, alone in a loop [s]."""
    ev = problem.evaluate(p)
    fast = problem.fast
    model, data = fast.model, fast.data
    X = ev.profile.x.copy()
    X[:, :2] = 0.0
    dX = np.random.default_rng(0).normal(size=X.shape)
    zeros = np.zeros(model.nv)
    sf, wf = fast.stance_foot, fast.swing_foot
    best = np.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        for x, dx in zip(X, dX):
            pin.computeJointJacobians(model, data, x)
            pin.getFrameJacobian(model, data, sf, _LWA)
            pin.updateFramePlacement(model, data, sf)
            pin.updateFramePlacement(model, data, wf)
            pin.forwardKinematics(model, data, x, dx, zeros)
            pin.getFrameClassicalAcceleration(model, data, sf, _LWA)
            pin.computeGeneralizedGravity(model, data, x)
            pin.rnea(model, data, x, dx, dx)
            pin.rnea(model, data, x, zeros, dx)
            pin.centerOfMass(model, data, x, dx, dx)
        best = min(best, time.perf_counter() - tic)
    return best


def evaluation_time(problem: GaitProblem, p: np.ndarray, repeats: int = 50) -> float:
    best = np.inf
    for k in range(repeats):
        q = p + 1e-9 * (k + 1)  # defeat the cache
        tic = time.perf_counter()
        problem.evaluate(q)
        problem.inequalities(q)
        problem.equalities(q)
        best = min(best, time.perf_counter() - tic)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="optimisations per robot")
    parser.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, Pinocchio {pin.__version__}, speed {args.speed} m/s")
    print(
        f"{'robot':<10}{'eval [ms]':>11}{'floor [ms]':>12}{'ratio':>8}{'optimise [s]':>14}"
        f"{'evals':>7}{'C_W [J/m]':>11}"
    )
    for robot in ("revolute", "fourbar"):
        biped = bk.load_biped(robot)
        problem = GaitProblem(biped, args.speed)
        p0 = problem.initial_guess()
        t_eval = evaluation_time(problem, p0)
        t_floor = pinocchio_floor(problem, p0)
        times, counts = [], []
        gait = None
        for _ in range(args.runs):
            biped = bk.load_biped(robot)  # cold start: knee maps and caches rebuilt
            tic = time.perf_counter()
            gait = bk.optimize_gait(biped, args.speed)
            times.append(time.perf_counter() - tic)
            counts.append(gait.metrics["optimizer"]["nfev"])
        print(
            f"{robot:<10}{t_eval * 1e3:>11.3f}{t_floor * 1e3:>12.3f}{t_eval / t_floor:>8.2f}"
            f"{statistics.median(times):>14.3f}{statistics.median(counts):>7.0f}"
            f"{gait.cost:>11.3f}"
        )


if __name__ == "__main__":
    main()
