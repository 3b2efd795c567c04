"""Speed of the single-axis knee's design search (issue 21 target: the search on its defaults in
at most 3 minutes on a 2-core machine). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_axis_design.py [--designs N] [--refine K] [--refine-evaluations E]
       [--workers W] [--out FOLDER] [--no-study]

The run includes the reference study of both robots (the default ``bipedknee study``, which a
four-bar search of the same options would compute too); its time is printed apart from the
search's (exploration and refinement). Without ``--out`` it runs in a temporary folder (a fresh
run); with it, the folder is kept (a rerun resumes, which is not a measurement). The load
average is printed before and after: the machine is shared, and a loaded machine stretches
every figure.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bipedknee.study.axis_design import (
    DEFAULT_AXIS_DESIGNS,
    DEFAULT_AXIS_REFINE,
    DEFAULT_AXIS_REFINE_EVALUATIONS,
)
from bipedknee.study.design import design_knee


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--designs", type=int, default=DEFAULT_AXIS_DESIGNS)
    parser.add_argument("--refine", type=int, default=DEFAULT_AXIS_REFINE)
    parser.add_argument("--refine-evaluations", type=int, default=DEFAULT_AXIS_REFINE_EVALUATIONS)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", default=None, help="keep the design folder here")
    parser.add_argument("--no-study", action="store_true", help="skip the best design's study")
    args = parser.parse_args()
    print(f"load average before {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "design"
        tic = time.perf_counter()
        result = design_knee(
            out=out,
            knee="revolute",
            designs=args.designs,
            refine=args.refine,
            refine_evaluations=args.refine_evaluations,
            workers=args.workers,
            study=not args.no_study,
            progress=False,
        )
        wall = time.perf_counter() - tic
    t = result.timings
    counts = ", ".join(f"{v} {k}" for k, v in sorted(result.counts.items()))
    refined = sum(r["phase"] != "explore" for r in result.rows)
    print(f"designs         {len(result.rows)} ({counts}); {refined} from the refinement")
    print(f"computed now    {result.computed} designs with gaits")
    print(f"workers         {args.workers}")
    print(f"reference study {t.get('reference', float('nan')):.1f} s")
    search = t.get("search", float("nan"))
    print(f"search          {search:.1f} s (exploration + refinement)")
    print(f"  rate          {result.computed / search:.2f} designs with gaits per second")
    print(f"best study      {t.get('best_study', float('nan')):.1f} s")
    print(f"report          {t.get('report', float('nan')):.1f} s")
    print(f"total           {wall:.1f} s")
    if result.best is not None:
        best = result.best
        print(
            f"best axis       {best['id']}: x {1000 * best['knee_axis_x']:+.1f} mm, "
            f"z {1000 * best['knee_axis_z']:+.1f} mm, objective "
            f"{100 * (best['objective'] - 1):+.2f} %"
        )
    print(f"load average after {os.getloadavg()}")


if __name__ == "__main__":
    main()
