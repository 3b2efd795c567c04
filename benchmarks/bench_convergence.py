"""Time of ``bipedknee convergence`` on its defaults (target: at most 5 minutes on 2 cores) and
the figures it finds: C_W per family, the gap of each degree to the free-trajectory optimum and
the time of each gait. Prints its figures; asserts nothing.

Usage: python benchmarks/bench_convergence.py [--workers N] [--speeds V ...] [--degrees M ...]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import bipedknee as bk
from bipedknee.study import convergence


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--speeds", type=float, nargs="+", default=list(convergence.DEFAULT_SPEEDS))
    parser.add_argument("--degrees", type=int, nargs="+", default=list(convergence.DEFAULT_DEGREES))
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, load average {os.getloadavg()[0]:.1f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        tic, cpu = time.perf_counter(), _cpu()
        result = convergence.run_convergence(
            speeds=args.speeds, degrees=args.degrees, out=Path(tmp) / "run", workers=args.workers
        )
        wall, cpu = time.perf_counter() - tic, _cpu() - cpu
    families = [convergence.family_name(d) for d in sorted(args.degrees)] + [convergence.FREE]
    print(f"{'robot':<10}{'speed':>6}" + "".join(f"{f:>10}" for f in families) + "  [J/m]")
    for robot in convergence.DEFAULT_ROBOTS:
        for speed in sorted(args.speeds):
            mine = {r.family: r for r in result.rows if (r.robot, r.speed) == (robot, speed)}
            cells = [f"{mine[f].cost:>10.2f}" if f in mine and mine[f].ok else f"{'-':>10}"
                     for f in families]  # fmt: skip
            print(f"{robot:<10}{speed:>6.2f}" + "".join(cells))
            gaps = [result.gap(robot, speed, f) for f in families[:-1]]
            print(f"{'':<10}{'gap':>6}" + "".join(f"{100 * g:>9.1f}%" for g in gaps))
            times = [mine[f].wall_time if f in mine else float("nan") for f in families]
            print(f"{'':<10}{'[s]':>6}" + "".join(f"{t:>10.1f}" for t in times))
    print(f"converged degree (within {100 * convergence.CONVERGED:g} %): {result.converged_degree}")
    print(
        f"wall {wall:.1f} s, CPU {cpu:.1f} s (workers included), load average "
        f"{os.getloadavg()[0]:.1f} at the end; gap: C_W above the free optimum"
    )


if __name__ == "__main__":
    main()
