"""Speed of the knee design search (issue 14 target: the default run, exploration and refinement,
in at most 10 minutes on a 2-core machine). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_design.py [--designs N] [--refine K] [--refine-evaluations E]
       [--workers W] [--out FOLDER]

Without ``--out`` the search runs in a temporary folder (a fresh run, nothing resumed); with it,
the folder is kept (and a rerun over it resumes, which is not a measurement of the search). The
load average is printed before and after: the machine is shared, and a loaded machine stretches
every figure.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bipedknee.study.design import (
    DEFAULT_DESIGNS,
    DEFAULT_REFINE,
    DEFAULT_REFINE_EVALUATIONS,
    design_knee,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--designs", type=int, default=DEFAULT_DESIGNS)
    parser.add_argument("--refine", type=int, default=DEFAULT_REFINE)
    parser.add_argument("--refine-evaluations", type=int, default=DEFAULT_REFINE_EVALUATIONS)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", default=None, help="keep the design folder here")
    args = parser.parse_args()
    print(f"load average before {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "design"
        tic = time.perf_counter()
        result = design_knee(
            out=out,
            designs=args.designs,
            refine=args.refine,
            refine_evaluations=args.refine_evaluations,
            workers=args.workers,
            progress=False,
        )
        wall = time.perf_counter() - tic
    t = result.timings
    counts = ", ".join(f"{v} {k}" for k, v in sorted(result.counts.items()))
    refined = sum(r["phase"] != "explore" for r in result.rows)
    gaited = sum(r["status"] in ("ok", "infeasible", "failed") for r in result.rows)
    print(f"designs         {len(result.rows)} ({counts}); {refined} from the refinement")
    print(f"computed now    {result.computed} designs with gaits (of {gaited} in the folder)")
    print(f"workers         {args.workers}")
    print(f"reference study {t.get('reference', float('nan')):.1f} s")
    search = t.get("search", float("nan"))
    print(f"search          {search:.1f} s (exploration + refinement)")
    print(f"  rate          {result.computed / search:.2f} designs with gaits per second")
    print(f"best study      {t.get('best_study', float('nan')):.1f} s")
    print(f"report          {t.get('report', float('nan')):.1f} s")
    print(f"total           {wall:.1f} s (target: 600 s)")
    if result.best is not None:
        print(f"best design     {result.best['id']}: objective {result.best['objective']:.4f}")
    print(f"load average after {os.getloadavg()}")


if __name__ == "__main__":
    main()
