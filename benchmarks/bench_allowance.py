"""Speed of the allowance curve (target: the curve for both structures in at most 20
minutes at the cubic on a 2-core machine). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_allowance.py [--heights H ...] [--workers W] [--out FOLDER]
       [--option NAME=VALUE ...]

Runs :func:`~bipedknee.study.allowance.allowance_curve` on its defaults (the heights, budgets and
ICR sample of ``bipedknee allowance``), the reference study included (computed once, by the
first search). Without ``--out`` it runs in a temporary folder (a fresh run); with it, the folder
is kept (a rerun resumes, which is not a measurement: the line ``computed now`` says how many
designs this run computed). Prints the time of each search (by phase), the
total, the curve, and the load average before and after: the machine is shared, and a loaded
machine stretches every figure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

from bipedknee.study.allowance import DEFAULT_HEIGHTS, allowance_curve


def _option(item: str) -> tuple[str, object]:
    name, _, value = item.partition("=")
    try:
        return name, json.loads(value)
    except ValueError:
        return name, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--heights", type=float, nargs="+", default=list(DEFAULT_HEIGHTS))
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", default=None, help="keep the folder here")
    parser.add_argument("--option", nargs="+", default=[], type=_option, help="gait options")
    args = parser.parse_args()
    print(f"load average before {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "allowance"
        tic = time.perf_counter()
        curve = allowance_curve(
            out=out, heights=args.heights, workers=args.workers, progress=False,
            **dict(args.option),
        )  # fmt: skip
        wall = time.perf_counter() - tic
        for row in curve.rows:
            timings = curve.timings.get(row["folder"], {})
            objective = row["objective"]
            print(
                f"{row['folder']:14s} scored {row['scored']:4d}  best "
                f"{'-' if not math.isfinite(objective) else f'{100 * (objective - 1):+.2f} %':>9s}"
                f"  {', '.join(f'{k} {v:.1f} s' for k, v in timings.items())}"
            )
    print(f"heights         {', '.join(f'{100 * h:g}' for h in args.heights)} cm")
    print(f"workers         {args.workers}")
    print(f"computed now    {curve.computed} designs with gaits")
    print(f"total           {wall:.1f} s ({wall / 60:.1f} min; target 20 min)")
    print(f"load average after {os.getloadavg()}")


if __name__ == "__main__":
    main()
