"""Cost of richer virtual constraints (issue 15 items 1 and 5, issue 20 item 1): time per gait and
C_W for each degree of ``GaitOptions.bezier_degree`` (3: the seed's cubic; 4-8: Bezier polynomials,
4 more parameters per degree), the cubic side by side with the others in one run. Prints its
figures; asserts nothing.

For each robot, speed and degree, two ways to the optimum:

* ``default``: one optimisation from the default start (the cubic of the default guess, interior
  offsets 0) by :func:`~bipedknee.gait.search.solve_problem`, repeated ``--runs`` times (median
  wall time), with SLSQP's function evaluations, the steps evaluated in all (finite differences
  included: ``size + 1`` per gradient), the time of one evaluation alone and inside a
  finite-difference batch, and the optimum's C_W on the output grid;
* ``chain``: :func:`~bipedknee.optimize_gait` on its defaults (``bezier_chain``: the elevated
  optimum of the degree below beside the default start, the chain 3 -> ... -> M), run once per
  robot and speed at the highest degree, whose record holds every degree below: the C_W and the
  winning start of each degree, the time of its own solve (both starts) and the cumulative time
  of the chain up to it (what ``optimize_gait`` at that degree costs from scratch: the sum of
  the solves below it; at the highest degree, the whole call, measured).

``--row-interval K`` hands SLSQP the minima of runs of K check points (``GaitOptions.row_interval``;
0, the default, every margin); the ratio of each degree's default-start time to the cubic's is
printed after the table.

Usage: python benchmarks/bench_bezier.py [--runs N] [--speeds 0.6 1.0 1.4] [--degrees 3 4 5 6 7 8]
       [--row-interval K] [--no-chain]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

from bench_gait import batched_evaluation_time, single_evaluation_time

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import solve_problem


def figures(
    biped: bk.Biped, speed: float, degree: int, runs: int, row_interval: int = 0
) -> dict[str, float]:
    """Median optimisation time, SLSQP evaluations, steps evaluated, evaluation times, C_W."""
    options = bk.GaitOptions(bezier_degree=degree, row_interval=row_interval)
    times, cpu, nfev, steps = [], [], [], []
    solution = None
    for _ in range(runs):
        problem = GaitProblem(biped, speed, options)  # fresh caches
        tic, tac = time.perf_counter(), time.process_time()
        solution = solve_problem(problem)
        times.append(time.perf_counter() - tic)
        cpu.append(time.process_time() - tac)
        nfev.append(solution.result.nfev)
        steps.append(solution.evaluations)
    p = problem.initial_guess()
    return {
        "size": problem.size,
        "time": statistics.median(times),
        "cpu": statistics.median(cpu),
        "nfev": statistics.median(nfev),
        "steps": statistics.median(steps),
        "alone": single_evaluation_time(problem, p, repeats=20),
        "batched": batched_evaluation_time(problem, p, repeats=10),
        "cost": problem.evaluate(solution.parameters, nodes=options.output_nodes).cost,
        "feasible": problem.violation(solution.parameters) <= options.feasibility_tolerance,
    }


def chain_figures(
    biped: bk.Biped, speed: float, degree: int, row_interval: int = 0
) -> dict[int, dict]:
    """The chain of ``optimize_gait`` up to a degree: per degree, C_W, winning start, own solve
    time and cumulative time [s]; the top degree's cumulative time is the whole call's."""
    tic, tac = time.perf_counter(), time.process_time()
    g = bk.optimize_gait(biped, speed, bezier_degree=degree, row_interval=row_interval)
    total, cpu = time.perf_counter() - tic, time.process_time() - tac
    entries = [*g.metrics.get("chain", []), {"degree": degree, "cost": g.cost,
               "start": g.metrics["start"], "wall_time": g.metrics["wall_time"]}]  # fmt: skip
    out, cumulative = {}, 0.0
    for e in entries:
        cumulative += e["wall_time"] or 0.0
        out[e["degree"]] = {**e, "cumulative": cumulative}
    out[degree]["cumulative"] = total
    out[degree]["cpu"] = cpu
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=3, help="optimisations per point (default)")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0, 1.4])
    parser.add_argument("--degrees", type=int, nargs="+", default=[3, 4, 5, 6, 7, 8])
    parser.add_argument("--row-interval", type=int, default=0, help="GaitOptions.row_interval")
    parser.add_argument("--no-chain", action="store_true", help="skip optimize_gait's chain")
    args = parser.parse_args()
    k = args.row_interval
    print(
        f"bipedknee {bk.__version__}; {args.runs} optimisations per point (median time); "
        f"row_interval {k}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print(
        f"{'':<32}{'default start':-^63}  {'chain (optimize_gait)':-^51}\n"
        f"{'robot':<10}{'v [m/s]':>8}{'degree':>7}{'params':>7}{'gait [s]':>10}{'cpu':>7}"
        f"{'nfev':>6}{'steps':>7}{'alone':>8}{'batched':>8}{'C_W [J/m]':>11}{'feas.':>6}"
        f"{'solve [s]':>11}{'total [s]':>10}{'cpu':>6}{'C_W [J/m]':>11}{'start':>15}"
    )
    ratios = []
    for robot in ("revolute", "fourbar"):
        biped = bk.load_biped(robot)
        bk.optimize_gait(biped, 1.0)  # the kernels compiled and loaded before any timing
        for speed in args.speeds:
            chain = (
                {}
                if args.no_chain
                else chain_figures(biped, speed, max(args.degrees), row_interval=k)
            )
            times = {}
            for degree in args.degrees:
                f = figures(biped, speed, degree, args.runs, row_interval=k)
                times[degree] = f["time"]
                c = chain.get(degree, {"wall_time": math.nan, "cumulative": math.nan,
                                       "cost": math.nan, "start": "-"})  # fmt: skip
                cpu = f"{c['cpu']:>6.2f}" if "cpu" in c else f"{'':>6}"
                print(
                    f"{robot:<10}{speed:>8.2f}{degree:>7}{f['size']:>7}{f['time']:>10.3f}"
                    f"{f['cpu']:>7.3f}{f['nfev']:>6.0f}{f['steps']:>7.0f}"
                    f"{f['alone'] * 1e3:>8.3f}{f['batched'] * 1e3:>8.3f}{f['cost']:>11.3f}"
                    f"{str(f['feasible']):>6}{c['wall_time']:>11.3f}{c['cumulative']:>10.3f}"
                    f"{cpu}{c['cost']:>11.3f}{c['start']:>15}"
                )
            if 3 in times:
                ratios.append((robot, speed, times))
    for robot, speed, times in ratios:
        print(
            f"{robot} {speed:.2f} m/s, time / cubic's: "
            + ", ".join(f"degree {m} {t / times[3]:.2f}" for m, t in times.items() if m != 3)
        )
    print(
        "gait, solve, total: wall time; cpu: CPU time of this process (less sensitive to the "
        "load) [s]\n"
        "default: one optimisation from the default start (one start, no restarts, no chain);\n"
        "  steps: steps evaluated by it (finite differences included); alone, batched: one "
        "evaluation [ms]\nchain: optimize_gait's gait of each degree on its defaults; solve: its "
        "own starts (elevated, default);\n  total: the chain up to that degree (optimize_gait at "
        "that degree from scratch)"
    )
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
