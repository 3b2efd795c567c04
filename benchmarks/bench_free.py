"""The free-trajectory gait (issue 20 item 2): time per gait from its warm start and the mesh
error. Prints its figures; asserts nothing.

For each robot and speed: the virtual-constraint gait (the warm start, ``optimize_gait`` with the
defaults: the seed's cubic), then the free problem on the default mesh and on a mesh twice as
fine, each solved by IPOPT from the warm start (:func:`~bipedknee.gait.free.solve_free_problem`)
and checked by the per-interval integration (:func:`~bipedknee.gait.free_check.integrate_intervals`).
Printed: the solve's wall time, IPOPT's iterations and evaluations of the rows, the time of one
warm evaluation (rows and Jacobian, CPU time), the collocated and the integrated C_W, the largest state miss
at the next mesh point, and the relative C_W difference between the two meshes.

Then the whole free solve of ``optimize_gait(..., family="free")`` from the same warm start
(:func:`~bipedknee.gait.free.solve_free`: the first solve, the torque-rate weight continuation
and the mesh refinement), stage by stage: intervals, weight, iterations, time, collocated and
integrated C_W, and whether the stage was kept.

Targets of the issue: at most 1 s a gait from its warm start, at most 0.5 % between the meshes.

Every figure is printed for each Hessian route asked (``GaitOptions.free_hessian``: the exact
Hessian of the Lagrangian, Newton steps, by default; IPOPT's limited-memory approximation).

Usage: python benchmarks/bench_free.py [--speeds 1.0] [--intervals 20] [--robots revolute fourbar]
[--hessian exact limited-memory] [--no-pipeline]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import bipedknee as bk
from bipedknee.gait.collocation import FreeGaitProblem
from bipedknee.gait.free import initial_guess, integrate_intervals, solve_free, solve_free_problem
from bipedknee.gait.options import FREE_HESSIANS


def figures(
    biped: bk.Biped, speed: float, warm: bk.Gait, intervals: int, hessian: str
) -> dict[str, float]:
    """One free solve from the warm start on a mesh of ``intervals`` intervals."""
    options = bk.GaitOptions(family="free", free_intervals=intervals, free_hessian=hessian)
    problem = FreeGaitProblem(biped, speed, options)
    z0 = initial_guess(problem, warm)
    problem.jacobian(z0)  # the first evaluation solves every position from the reference
    tic = time.process_time()
    problem.jacobian(z0 * (1 + 1e-9))  # a warm one, as inside the solve
    evaluation = time.process_time() - tic
    tic = time.process_time()
    problem.hessian(z0, np.ones(problem.m), 1.0)  # a cold one fixes the structure
    problem.hessian(z0 * (1 + 1e-9), np.ones(problem.m), 1.0)
    hessian_time = time.process_time() - tic
    problem.evaluations = problem.hessian_evaluations = 0
    cpu = time.process_time()
    solution = solve_free_problem(problem, z0)
    cpu = time.process_time() - cpu
    check = integrate_intervals(problem, solution.z)
    return {
        "time": solution.wall_time,
        "iterations": solution.iterations,
        "evaluations": problem.evaluations,
        "hessians": problem.hessian_evaluations,
        "evaluation": evaluation,
        "hessian": hessian_time / 2,
        "cpu": cpu,
        "collocated": solution.cost,
        "integrated": check.integrated_cost,
        "miss_theta": check.state_miss[0],
        "miss_rate": check.state_miss[1],
        "status": solution.status,
        "clearance": check.margins["clearance"],
    }


def pipeline(biped: bk.Biped, speed: float, warm: bk.Gait, intervals: int, hessian: str) -> None:
    """The whole free solve (weight continuation and mesh refinement), stage by stage."""
    options = bk.GaitOptions(family="free", free_intervals=intervals, free_hessian=hessian)
    tic, cpu = time.perf_counter(), time.process_time()
    _, solution, check, stages = solve_free(biped, speed, options, warm)
    wall, cpu = time.perf_counter() - tic, time.process_time() - cpu
    for s in stages:
        print(
            f"  stage N={s.intervals:<4d} rho={s.torque_rate_weight:<8.0e} iter {s.iterations:>5d} "
            f"{s.wall_time:>7.1f} s  C_W coll. {s.collocated_cost:8.3f} int. "
            f"{s.integrated_cost if s.integrated_cost is not None else float('nan'):8.3f}  "
            f"{'kept' if s.kept else 'not kept: ' + s.reason}"
        )
    print(
        f"  {biped.name} {speed:.2f} m/s {hessian} whole free solve {wall:.1f} s ({cpu:.1f} s of CPU): C_W {check.integrated_cost:.3f} "
        f"J/m integrated, {solution.cost:.3f} collocated; warm start {warm.cost:.3f} "
        f"({warm.family}); load average {os.getloadavg()[0]:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--speeds", type=float, nargs="+", default=[1.0])
    parser.add_argument("--intervals", type=int, default=bk.GaitOptions().free_intervals)
    parser.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    parser.add_argument("--hessian", nargs="+", default=["exact"], choices=FREE_HESSIANS)
    parser.add_argument("--no-pipeline", action="store_true", help="only the single solves")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    print(f"bipedknee {bk.__version__}; load average {load:.1f} on {os.cpu_count()} cores")
    print(
        f"{'robot':<10}{'hessian':>15}{'v [m/s]':>8}{'N':>5}{'solve [s]':>10}{'cpu [s]':>8}"
        f"{'iter':>6}{'evals':>6}{'eval [ms]':>10}{'hess [ms]':>10}{'C_W coll.':>10}{'C_W int.':>10}{'miss rad':>10}{'miss rad/s':>11}"
        f"{'clear.':>8}{'cubic':>8}{'mesh diff':>10}"
    )
    for robot in args.robots:
        biped = bk.load_biped(robot)
        for speed in args.speeds:
            warm = bk.optimize_gait(biped, speed)
            for hessian in args.hessian:
                meshes = (args.intervals, 2 * args.intervals)
                rows = [figures(biped, speed, warm, n, hessian) for n in meshes]
                diff = abs(rows[0]["collocated"] - rows[1]["collocated"]) / rows[1]["collocated"]
                for n, f in zip(meshes, rows):
                    print(
                        f"{robot:<10}{hessian:>15}{speed:>8.2f}{n:>5}{f['time']:>10.2f}"
                        f"{f['cpu']:>8.2f}{f['iterations']:>6}{f['evaluations']:>6}"
                        f"{f['evaluation'] * 1e3:>10.1f}{f['hessian'] * 1e3:>10.1f}"
                        f"{f['collocated']:>10.3f}{f['integrated']:>10.3f}{f['miss_theta']:>10.1e}"
                        f"{f['miss_rate']:>11.1e}{f['clearance']:>8.1e}{warm.cost:>8.2f}"
                        f"{diff * 100:>9.2f}%"
                    )
                if not args.no_pipeline:
                    pipeline(biped, speed, warm, args.intervals, hessian)
    print(
        "solve: IPOPT from the warm start (the cubic gait), wall and CPU time; eval: rows and "
        "Jacobian once (CPU); hess: the Lagrangian's Hessian once (CPU; the limited-memory route "
        "does not call it); C_W "
        "coll.: Simpson's rule at the points; C_W int.: the torques integrated over each "
        "interval; miss: at the next mesh point; clear.: worst clearance on the integrated motion "
        "at 161 points (normalised by 1 cm); mesh diff: collocated C_W, N against 2N"
    )


if __name__ == "__main__":
    main()
