"""Cost of richer virtual constraints (issue 15 items 1 and 5): evaluations and time per gait for
each degree of ``GaitOptions.bezier_degree`` (3: the seed's cubic; 4-6: Bezier polynomials, 4
more parameters per degree). Prints its figures; asserts nothing.

For each robot, degree and speed: one optimisation from the default start (the cubic of the
default guess, interior offsets 0) by :func:`~bipedknee.gait.solve.solve_problem`, repeated
``--runs`` times (median wall time), with SLSQP's function evaluations, the steps evaluated in
all (finite differences included: ``size + 1`` per gradient), the time of one evaluation alone
and inside a finite-difference batch, and the optimum's C_W.

Usage: python benchmarks/bench_bezier.py [--runs N] [--speeds 0.6 1.0 1.4] [--degrees 3 4 5 6]
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_gait import batched_evaluation_time, single_evaluation_time

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import solve_problem


def figures(biped: bk.Biped, speed: float, degree: int, runs: int) -> dict[str, float]:
    """Median optimisation time, SLSQP evaluations, steps evaluated, evaluation times, C_W."""
    options = bk.GaitOptions(bezier_degree=degree)
    times, nfev, steps = [], [], []
    solution = None
    for _ in range(runs):
        problem = GaitProblem(biped, speed, options)  # fresh caches
        tic = time.perf_counter()
        solution = solve_problem(problem)
        times.append(time.perf_counter() - tic)
        nfev.append(solution.result.nfev)
        steps.append(solution.evaluations)
    p = problem.initial_guess()
    return {
        "size": problem.size,
        "time": statistics.median(times),
        "nfev": statistics.median(nfev),
        "steps": statistics.median(steps),
        "alone": single_evaluation_time(problem, p, repeats=20),
        "batched": batched_evaluation_time(problem, p, repeats=10),
        "cost": problem.evaluate(solution.parameters, nodes=options.output_nodes).cost,
        "feasible": problem.violation(solution.parameters) <= options.feasibility_tolerance,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="optimisations per point")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0, 1.4])
    parser.add_argument("--degrees", type=int, nargs="+", default=[3, 4, 5, 6])
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}; {args.runs} optimisations per point (median time)")
    print(
        f"{'robot':<10}{'v [m/s]':>8}{'degree':>7}{'params':>7}{'gait [s]':>10}{'nfev':>6}"
        f"{'steps':>7}{'alone':>8}{'batched':>8}{'C_W [J/m]':>11}{'feasible':>9}"
    )
    for robot in ("revolute", "fourbar"):
        biped = bk.load_biped(robot)
        for speed in args.speeds:
            for degree in args.degrees:
                f = figures(biped, speed, degree, args.runs)
                print(
                    f"{robot:<10}{speed:>8.2f}{degree:>7}{f['size']:>7}{f['time']:>10.3f}"
                    f"{f['nfev']:>6.0f}{f['steps']:>7.0f}{f['alone'] * 1e3:>8.3f}"
                    f"{f['batched'] * 1e3:>8.3f}{f['cost']:>11.3f}{str(f['feasible']):>9}"
                )
    print(
        "gait: median wall time of one optimisation from the default start (one start, no "
        "restarts);\nsteps: steps evaluated by it (finite differences included); alone, batched: "
        "one evaluation [ms]"
    )


if __name__ == "__main__":
    main()
