"""The free problem's exact Hessian by the stacked tree kinematics against the previous route,
side by side in one process. Prints its figures; asserts nothing.

The previous route (``benchmarks/pinocchio_path.py``): ``path_batch`` and ``kinematics_batch``
with Pinocchio's frame queries a state and direction (one ``computeJointJacobiansTimeVariation``
and the constraint and foot queries along each column of J, ``computeForwardKinematicsDerivatives``
and the frame acceleration derivatives a state, one configuration a state). The new route:
the world Jacobian a configuration, everything else stacked
(:mod:`bipedknee.model.tree_kinematics`), the Hessian's rate perturbations sharing their point's
configuration. Both routes are swapped into the same problem's evaluator, so the rows and the
Jacobian change route with them.

For each robot, from the cubic gait's free warm start (``bench_free.py``'s): the Hessian of the
Lagrangian at that point with random multipliers (its rows and Jacobian cached, as inside IPOPT),
the routes alternated ``--rounds`` times, medians of CPU time; the largest difference of the two
Hessians relative to the largest entry; then ``--solves`` IPOPT solves of the default mesh by
each route, alternated (wall and CPU time, iterations, C_W); with ``--whole``, the whole free
gait (``solve_free``: the weight continuation and the mesh refinement) by each route. The load
average is printed beside every figure.

Usage: python benchmarks/bench_hessian.py [--robots revolute fourbar] [--intervals 20]
[--rounds 11] [--solves 1] [--whole]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import types
from pathlib import Path

import numpy as np

import bipedknee as bk
from bipedknee.gait.collocation import FreeGaitProblem
from bipedknee.gait.free import initial_guess, solve_free, solve_free_problem

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pinocchio_path  # noqa: E402


def use_route(problem: FreeGaitProblem, route: str) -> None:
    """Swap the problem's stacked evaluations to ``"previous"`` or back to ``"tree"`` (on its
    biped's evaluator, which every problem of the biped shares)."""
    ev = problem.derivatives
    for name in ("path_batch", "kinematics_batch"):
        ev.__dict__.pop(name, None)
    if route == "previous":
        ev.path_batch = types.MethodType(pinocchio_path.path_batch_calls, ev)
        ev.kinematics_batch = types.MethodType(pinocchio_path.kinematics_batch_calls, ev)
    problem._last = None  # the cached rows were computed by the other route


def whole(biped: bk.Biped, warm: bk.Gait, route: str) -> None:
    """The whole free gait (:func:`solve_free`: continuation and refinement) by one route."""
    options = bk.GaitOptions(family="free")
    use_route(FreeGaitProblem(biped, 1.0, options), route)
    cpu0, tic = time.process_time(), time.perf_counter()
    _, solution, check, stages = solve_free(biped, 1.0, options, warm)
    wall, used = time.perf_counter() - tic, time.process_time() - cpu0
    iterations = "+".join(str(s.iterations) for s in stages)
    print(
        f"{biped.name:<9} whole free gait {route:<8}: {wall:6.1f} s wall, {used:6.1f} s CPU, "
        f"iterations {iterations}, C_W {check.integrated_cost:.4f} J/m integrated; load average "
        f"{load()}"
    )


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    parser.add_argument("--intervals", type=int, default=bk.GaitOptions().free_intervals)
    parser.add_argument("--rounds", type=int, default=11)
    parser.add_argument("--solves", type=int, default=1)
    parser.add_argument("--whole", action="store_true", help="also solve_free by each route")
    args = parser.parse_args()
    routes = ("previous", "tree")
    print(f"bipedknee {bk.__version__}; load average {load()} on {os.cpu_count()} cores")
    for robot in args.robots:
        biped = bk.load_biped(robot)
        warm = bk.optimize_gait(biped, 1.0)
        options = bk.GaitOptions(family="free", free_intervals=args.intervals)
        problem = FreeGaitProblem(biped, 1.0, options)
        z0 = initial_guess(problem, warm)
        lam = np.random.default_rng(0).standard_normal(problem.m)
        H = {}
        for route in routes:
            use_route(problem, route)
            problem.jacobian(z0)
            H[route] = problem.hessian(z0, lam, 1.0).copy()  # the first fixes the structure
        diff = np.abs(H["tree"] - H["previous"]).max() / np.abs(H["previous"]).max()
        cpu = {route: [] for route in routes}
        for _ in range(args.rounds):
            for route in routes:
                use_route(problem, route)
                problem.jacobian(z0)  # cached rows, as at an IPOPT iterate
                tic = time.process_time()
                problem.hessian(z0, lam, 1.0)
                cpu[route].append(time.process_time() - tic)
        med = {route: float(np.median(cpu[route])) for route in routes}
        print(
            f"{robot:<9} N={args.intervals} one Hessian, median of {args.rounds} (CPU): previous "
            f"{med['previous'] * 1e3:.1f} ms, tree {med['tree'] * 1e3:.1f} ms, ratio "
            f"{med['previous'] / med['tree']:.2f}; largest difference {diff:.1e} of the largest "
            f"entry; load average {load()}"
        )
        for k in range(args.solves):
            for route in routes:
                problem = FreeGaitProblem(biped, 1.0, options)
                use_route(problem, route)
                problem.jacobian(z0)
                cpu0, tic = time.process_time(), time.perf_counter()
                solution = solve_free_problem(problem, z0)
                wall, used = time.perf_counter() - tic, time.process_time() - cpu0
                print(
                    f"{robot:<9} N={args.intervals} solve {k + 1} {route:<8}: {wall:6.2f} s wall, "
                    f"{used:6.2f} s CPU, {solution.iterations:3d} iterations, status "
                    f"{solution.status}, C_W {solution.cost:.4f} J/m; load average {load()}"
                )
        if args.whole:
            for route in routes:
                whole(biped, warm, route)
        use_route(problem, "tree")


if __name__ == "__main__":
    main()
