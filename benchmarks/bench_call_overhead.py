"""What a gait costs beyond its own work: the robot read by name, and the BLAS limit.

Prints, alternated in one run so that machine drift hits all alike (medians over the runs):

* ``optimize_gait(name)``: the robot kept per thread (``shared_biped``), warm;
* ``optimize_gait(biped)``: a :class:`Biped` object made once by the caller;
* ``optimize_gait(load_biped(name))``: the robot read, parsed and built on every call (what a
  gait by name cost before robots were kept);
* entering and leaving ``one_blas_thread`` (one kept ``ThreadpoolController``) against one
  ``threadpoolctl.threadpool_limits`` block, which scans every loaded library (a solve used to
  make three).

Usage: python benchmarks/bench_call_overhead.py [--runs N] [--speed V]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

import bipedknee as bk
from bipedknee import _blas


def _time(call) -> float:
    tic = time.perf_counter()
    call()
    return time.perf_counter() - tic


def gait_figures(robot: str, speed: float, runs: int) -> dict[str, float]:
    biped = bk.load_biped(robot)
    ways = {
        "by name": lambda: bk.optimize_gait(robot, speed),
        "by object": lambda: bk.optimize_gait(biped, speed),
        "loaded per call": lambda: bk.optimize_gait(bk.load_biped(robot), speed),
    }
    for call in ways.values():  # warm: kernels, knee maps, the kept robot
        call()
    times = {name: [] for name in ways}
    for _ in range(runs):
        for name, call in ways.items():
            times[name].append(_time(call))
    costs = {name: call().cost for name, call in ways.items()}
    assert len(set(costs.values())) == 1, costs  # the same gait every way, bit for bit
    return {name: statistics.median(t) for name, t in times.items()}


def blas_figures(repeats: int = 200) -> dict[str, float]:
    def kept():
        with _blas.one_blas_thread():
            pass

    def scanning():
        with threadpool_limits(limits=1, user_api="blas"):
            pass

    rows = []
    for _ in range(5):
        rows.append((_time(lambda: [kept() for _ in range(repeats)]) / repeats,
                     _time(lambda: [scanning() for _ in range(repeats)]) / repeats))  # fmt: skip
    kept_t, scan_t = np.median(np.array(rows), axis=0)
    return {"one_blas_thread": kept_t, "threadpool_limits": scan_t}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=9, help="gaits per way and robot")
    parser.add_argument("--speed", type=float, default=1.0)
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, speed {args.speed} m/s, medians of {args.runs} runs")
    print(f"{'robot':<10}{'by name [ms]':>14}{'by object [ms]':>16}{'loaded per call [ms]':>22}")
    for robot in ("revolute", "fourbar"):
        f = gait_figures(robot, args.speed, args.runs)
        print(
            f"{robot:<10}{f['by name'] * 1e3:>14.1f}{f['by object'] * 1e3:>16.1f}"
            f"{f['loaded per call'] * 1e3:>22.1f}"
        )
    b = blas_figures()
    print(
        f"BLAS limit, enter and leave: one_blas_thread {b['one_blas_thread'] * 1e3:.3f} ms, "
        f"threadpool_limits {b['threadpool_limits'] * 1e3:.3f} ms"
    )


if __name__ == "__main__":
    main()
