"""Global multi-start search against the default local search, one ``optimize_gait`` call per
point: C_W, distinct optima, evaluations and time; and a second solve of each point from a
neighbour's warm start, as a study's return sweep makes it, with the global starts taken from the
point's gait (``reuse=``) and run again, side by side (``resolve [s]``: reused / run).

    python benchmarks/bench_search.py                  # 64 starts, both robots, 0.6 / 1.0 / 1.4 m/s
    python benchmarks/bench_search.py --starts 8 --speeds 0.6

Prints one line per point; times are wall-clock seconds on this machine (they drift by 10-50 %
when other processes share its cores).
"""

from __future__ import annotations

import argparse
import time

import bipedknee as bk


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--starts", type=int, default=64, help="global starts per point")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0, 1.4])
    parser.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    parser.add_argument("--seed", type=int, default=0, help="global_seed")
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, {args.starts} global starts, seed {args.seed}")
    print(
        f"{'robot':<10}{'speed':>6}{'local C_W':>11}{'[s]':>7}{'global C_W':>12}{'[s]':>7}"
        f"{'won by':>10}{'feasible':>10}{'optima':>8}{'spread':>8}{'distance':>10}{'drawn':>7}"
        f"{'evals':>8}{'resolve [s]':>16}"
    )
    for robot in args.robots:
        biped = bk.load_biped(robot)
        for speed in args.speeds:
            tic = time.perf_counter()
            local = bk.optimize_gait(biped, speed)
            local_time = time.perf_counter() - tic
            tic = time.perf_counter()
            found = bk.optimize_gait(
                biped, speed, search="global", global_starts=args.starts, global_seed=args.seed
            )
            global_time = time.perf_counter() - tic
            s = found.metrics["search"]
            warm = local.metrics["parameters"]  # a neighbour's gait stands in for the sweep's
            options = dict(search="global", global_starts=args.starts, global_seed=args.seed)
            tic = time.perf_counter()
            reused = bk.optimize_gait(biped, speed, x0=warm, reuse=found, **options)
            reused_time = time.perf_counter() - tic
            tic = time.perf_counter()
            rerun = bk.optimize_gait(biped, speed, x0=warm, **options)
            rerun_time = time.perf_counter() - tic
            assert reused.cost == rerun.cost, (reused.cost, rerun.cost)
            print(
                f"{robot:<10}{speed:>6.2f}{local.cost:>11.3f}{local_time:>7.2f}"
                f"{found.cost:>12.3f}{global_time:>7.1f}{found.metrics['start']:>10}"
                f"{s['feasible_starts']:>6}/{s['starts']:<3}{s['distinct_optima']:>8}"
                f"{s['cost_spread']:>8.3f}{s['parameter_distance']:>10.3f}"
                f"{s['sobol_points_drawn']:>7}{s['evaluations']:>8}"
                f"{reused_time:>8.2f} /{rerun_time:>6.1f}"
            )
    print(
        "C_W [J/m]; won by: the start of the returned gait; feasible: feasible starts / starts"
        " (local ones included);\noptima: distinct optima (C_W apart by more than"
        " optima_tolerance); spread: (costliest - cheapest) / cheapest;\ndistance: largest"
        " distance from the cheapest optimum to another, in box widths; drawn: Sobol points"
        " drawn;\nevals: steps evaluated by the global search (finite differences included);"
        " resolve: the second solve with the global starts reused / run (same C_W, asserted)"
    )


if __name__ == "__main__":
    main()
