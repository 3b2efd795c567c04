"""Speed of the default knee study (issue target: 2 robots x 11 speeds without the range probe in
at most 15 s wall on a 2-core machine). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_study.py [--workers N] [--restarts R] [--no-sweeps]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from bipedknee.study.runner import run_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--restarts", type=int, default=2)
    parser.add_argument("--no-sweeps", action="store_true", help="skip the return sweeps")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as out:
        tic = time.perf_counter()
        result = run_study(
            out=out,
            probe=False,
            workers=args.workers,
            restarts=args.restarts,
            sweeps=not args.no_sweeps,
            progress=False,
            figures=False,
            free_limit=False,  # the cubic study alone (the limit's free gaits take minutes)
        )
        wall = time.perf_counter() - tic
    points = len(result.rows)
    failed = sum(r["status"] != "ok" for r in result.rows)
    print(
        f"points          {points} ({failed} without a gait), {result.revisited} re-solved by sweeps"
    )
    print(f"workers         {args.workers}, restarts {args.restarts}")
    print(f"wall time       {wall:.1f} s")
    print(f"points/second   {points / wall:.3f}")
    share = result.optimiser_time / (wall * args.workers)
    print(f"optimiser share {share:.1%} of worker time (chains and sweeps)")
    slowest = max(result.rows, key=lambda r: r["wall_time"])
    print(
        f"slowest point   {slowest['robot']} {slowest['speed']} m/s: {slowest['wall_time']:.1f} s"
    )


if __name__ == "__main__":
    main()
