"""The free problem's exact Hessian, its rows and one IPOPT solve by the library's route
against earlier ones, side by side in one process. Prints its figures; asserts nothing.

The routes (:data:`ROUTES`, ``--routes``, the first the reference and the last the new one):
``previous`` (``benchmarks/pinocchio_path.py``: ``path_batch`` and ``kinematics_batch`` with
Pinocchio's frame queries a state and direction, one configuration a state); ``calls``
(``benchmarks/world_jacobian_path.py``: the world Jacobian a configuration by Pinocchio's
``computeJointJacobians`` and frame placements, everything else stacked,
:mod:`bipedknee.model.tree_kinematics`, the products per state, and one point-by-point impact a
state, Newton's position and frame queries); ``stacked`` (the library's: the world Jacobian
and the points by the planar forward kinematics stacked,
``TreeKinematics.placements``, and the impacts batched, ``DerivativeEvaluator.impact_batch``).
The routes are swapped into the same problem's evaluator, so the rows and the Jacobian change
route with them.

For each robot and warm start (``--start``: the seed's cubic, ``optimize_gait``'s default, or
the Bezier degree-8 chain), from the gait's free warm start (``bench_free.py``'s): the Hessian of
the Lagrangian at that point with random multipliers (its rows and Jacobian cached, as inside
IPOPT) and the rows with the Jacobian afresh, the routes alternated ``--rounds`` times, medians
of CPU time; the largest difference of the Hessians relative to the largest entry; then
``--solves`` IPOPT solves of the default mesh by each route, alternated (wall and CPU time,
iterations, C_W); with ``--whole``, the whole free gait (``solve_free``: the weight continuation
and the mesh refinement) by each route. The load average is printed beside every figure.

Usage: python benchmarks/bench_hessian.py [--robots revolute fourbar] [--intervals 20]
[--rounds 11] [--solves 1] [--whole] [--routes calls stacked] [--start cubic bezier8]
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
import world_jacobian_path  # noqa: E402

#: The routes: ``previous`` (Pinocchio's frame queries a state and direction,
#: ``pinocchio_path``), ``calls`` (``world_jacobian_path``: the world Jacobian stacked, but
#: Pinocchio's ``computeJointJacobians`` and frame placements a configuration, the products per
#: state, and one point-by-point impact a state), ``stacked`` (the planar forward kinematics stacked and the impacts batched: the
#: library's).
ROUTES = ("previous", "calls", "stacked")


def use_route(problem: FreeGaitProblem, route: str) -> None:
    """Swap the problem's stacked evaluations to one of :data:`ROUTES` (on its biped's
    evaluator, which every problem of the biped shares)."""
    ev = problem.derivatives
    for name in ("path_batch", "kinematics_batch", "impact_batch"):
        ev.__dict__.pop(name, None)
    ev.placements = "stacked" if route == "stacked" else "pinocchio"
    if route == "previous":
        ev.path_batch = types.MethodType(pinocchio_path.path_batch_calls, ev)
        ev.kinematics_batch = types.MethodType(pinocchio_path.kinematics_batch_calls, ev)
    if route == "calls":
        ev.path_batch = types.MethodType(world_jacobian_path.path_batch_world, ev)
        ev.kinematics_batch = types.MethodType(world_jacobian_path.kinematics_batch_world, ev)
    if route in ("previous", "calls"):
        ev.impact_batch = types.MethodType(pinocchio_path.impact_batch_calls, ev)
    problem._last = None  # the cached rows were computed by the other route


def warm_start(biped: bk.Biped, start: str) -> bk.Gait:
    """The virtual-constraint gait a free solve starts from: the seed's cubic (``cubic``,
    ``optimize_gait``'s default) or the Bezier degree-8 chain (``bezier8``)."""
    if start == "cubic":
        return bk.optimize_gait(biped, 1.0)
    return bk.optimize_gait(biped, 1.0, bezier_degree=8)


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
    parser.add_argument("--routes", nargs="+", default=["calls", "stacked"], choices=ROUTES)
    parser.add_argument("--start", nargs="+", default=["cubic"], choices=["cubic", "bezier8"])
    args = parser.parse_args()
    routes = tuple(args.routes)
    ref, new = routes[0], routes[-1]
    print(f"bipedknee {bk.__version__}; load average {load()} on {os.cpu_count()} cores")
    for robot, start in ((r, s) for r in args.robots for s in args.start):
        biped = bk.load_biped(robot)
        warm = warm_start(biped, start)
        print(f"{robot:<9} warm start {start}: C_W {warm.cost:.4f} J/m ({warm.family})")
        options = bk.GaitOptions(family="free", free_intervals=args.intervals)
        problem = FreeGaitProblem(biped, 1.0, options)
        z0 = initial_guess(problem, warm)
        lam = np.random.default_rng(0).standard_normal(problem.m)
        H = {}
        for route in routes:
            use_route(problem, route)
            problem.jacobian(z0)
            H[route] = problem.hessian(z0, lam, 1.0).copy()  # the first fixes the structure
        diff = np.abs(H[new] - H[ref]).max() / np.abs(H[ref]).max()
        cpu = {route: [] for route in routes}
        for _ in range(args.rounds):
            for route in routes:
                use_route(problem, route)
                problem.jacobian(z0)  # cached rows, as at an IPOPT iterate
                tic = time.process_time()
                problem.hessian(z0, lam, 1.0)
                cpu[route].append(time.process_time() - tic)
        med = {route: float(np.median(cpu[route])) for route in routes}
        times = ", ".join(f"{route} {med[route] * 1e3:.1f} ms" for route in routes)
        print(
            f"{robot:<9} N={args.intervals} one Hessian, median of {args.rounds} (CPU): {times}, "
            f"ratio {ref}/{new} {med[ref] / med[new]:.2f}; largest difference {diff:.1e} of the "
            f"largest entry; load average {load()}"
        )
        rows = {route: [] for route in routes}
        for _ in range(args.rounds):
            for route in routes:
                use_route(problem, route)
                tic = time.process_time()
                problem.jacobian(z0)  # rows and Jacobian afresh
                rows[route].append(time.process_time() - tic)
        med = {route: float(np.median(rows[route])) for route in routes}
        times = ", ".join(f"{route} {med[route] * 1e3:.1f} ms" for route in routes)
        print(
            f"{robot:<9} N={args.intervals} rows and Jacobian, median of {args.rounds} (CPU): "
            f"{times}, ratio {med[ref] / med[new]:.2f}; load average {load()}"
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
                    f"{robot:<9} N={args.intervals} from {start} solve {k + 1} {route:<8}: "
                    f"{wall:6.2f} s wall, "
                    f"{used:6.2f} s CPU, {solution.iterations:3d} iterations, status "
                    f"{solution.status}, C_W {solution.cost:.4f} J/m; load average {load()}"
                )
        if args.whole:
            for route in routes:
                whole(biped, warm, route)
        use_route(problem, "stacked")


if __name__ == "__main__":
    main()
