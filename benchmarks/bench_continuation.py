"""The free gait's weight continuation and mesh refinement in the two orders, side by side.
Prints its figures; asserts nothing.

For each robot and speed: the virtual-constraint gait of degree ``--degree`` (the warm start of
``bipedknee convergence``'s free gait; read from a convergence folder's ``gaits/`` with
``--gaits``, else optimised here), one first IPOPT solve from it, then from that same first solve
:func:`~bipedknee.gait.free.run_free` twice: with ``free_alternate=True`` (the default: the
weight lowered again on each refined mesh) and ``free_alternate=False`` (the order before: the
weight lowered on the first mesh only, then the refinement at its kept weight). Printed, stage
by stage: phase, intervals, weight, IPOPT's iterations, wall and CPU time, the collocated and the
integrated C_W, kept or why not; then for each order the final (weight, intervals), C_W, the
stop criterion, the stages, wall and CPU time of this process, and the load average; and the
ratio of the two orders' times, measured in the same run.

Usage: python benchmarks/bench_continuation.py [--gaits FOLDER] [--robots revolute fourbar]
[--speeds 0.6 1.0 1.4] [--degree 8] [--orders alternate first-mesh]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import bipedknee as bk
from bipedknee.gait.collocation import FreeGaitProblem
from bipedknee.gait.free import initial_guess, run_free, solve_free_problem

ORDERS = {"alternate": True, "first-mesh": False}


def warm_gait(biped: bk.Biped, robot: str, speed: float, degree: int, gaits: Path | None):
    """The degree-``degree`` gait: a convergence folder's file, or optimised here."""
    if gaits is not None:
        path = gaits / f"{robot}-{speed:.3f}-bezier{degree}.json"
        if path.is_file():
            return bk.Gait.load(path), f"read from {path}"
    return bk.optimize_gait(biped, speed, bezier_degree=degree), "optimised here"


def show(run, wall: float, cpu: float, order: str) -> None:
    for s in run.stages:
        print(
            f"    {s.phase:<7}N={s.intervals:<4d}rho={s.torque_rate_weight:<8.0e}iter "
            f"{s.iterations:>4d} {s.wall_time:>7.1f} s {s.cpu_time:>7.1f} s CPU  C_W coll. "
            f"{s.collocated_cost:8.3f} int. {s.integrated_cost:8.3f}  "
            f"{'kept' if s.kept else 'not kept: ' + s.reason[:90]}"
        )
    stop = run.stop
    print(
        f"  {order:<11} final rho={run.problem.options.torque_rate_weight:.0e} "
        f"N={run.problem.mesh.intervals} C_W {run.check.integrated_cost:.3f} J/m "
        f"({run.solution.cost:.3f} collocated); stop {stop.criterion} (weight {stop.weight}, "
        f"last doubling {100 * stop.mesh_change:.3f} %); {len(run.stages)} stages; "
        f"{wall:.1f} s wall, {cpu:.1f} s CPU; load average {os.getloadavg()[0]:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--gaits", type=Path, default=None, help="a convergence folder's gaits/")
    parser.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0, 1.4])
    parser.add_argument("--degree", type=int, default=8)
    parser.add_argument("--orders", nargs="+", default=list(ORDERS), choices=list(ORDERS))
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores")  # fmt: skip
    summary = []
    for robot in args.robots:
        biped = bk.load_biped(robot)
        for speed in args.speeds:
            warm, source = warm_gait(biped, robot, speed, args.degree, args.gaits)
            options = bk.GaitOptions(family="free", bezier_degree=args.degree)
            problem = FreeGaitProblem(biped, speed, options)
            tic, cpu = time.perf_counter(), time.process_time()
            first = solve_free_problem(problem, initial_guess(problem, warm))
            first_wall, first_cpu = time.perf_counter() - tic, time.process_time() - cpu
            print(f"{robot} {speed:.2f} m/s: warm start C_W {warm.cost:.3f} J/m ({source}); "
                  f"first solve {first_wall:.1f} s, {first_cpu:.1f} s CPU")  # fmt: skip
            times = {}
            for order in args.orders:
                alternate = ORDERS[order]
                opts = options.with_changes(free_alternate=alternate)
                tic, cpu = time.perf_counter(), time.process_time()
                try:
                    run = run_free(biped, speed, opts, warm, first=(problem, first))
                except bk.GaitNotFound as exc:
                    print(f"  {order}: no gait: {exc.reason}")
                    continue
                wall, cpu = time.perf_counter() - tic, time.process_time() - cpu
                show(run, wall, cpu, order)
                times[order] = (wall, cpu)
                summary.append((robot, speed, order, run, wall, cpu))
            if len(times) == 2:
                (wa, ca), (wb, cb) = times["alternate"], times["first-mesh"]
                print(f"  alternate / first-mesh: {wa / wb:.2f} wall, {ca / cb:.2f} CPU")
    print(
        "\nrobot     v [m/s] order       rho     N   C_W int.  stop            stages  wall [s]  CPU [s]"
    )
    for robot, speed, order, run, wall, cpu in summary:
        print(f"{robot:<10}{speed:>6.2f}  {order:<11} {run.problem.options.torque_rate_weight:<7.0e}"
              f"{run.problem.mesh.intervals:>4d} {run.check.integrated_cost:>9.3f}  "
              f"{run.stop.criterion:<15} {len(run.stages):>6d} {wall:>9.1f} {cpu:>8.1f}")  # fmt: skip
    print(f"load average {os.getloadavg()} at the end; times exclude the shared first solve")


if __name__ == "__main__":
    main()
