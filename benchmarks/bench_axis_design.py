"""Speed of the single-axis knee's design search (issue 21 target: the search on its defaults in
at most 3 minutes on a 2-core machine). Prints its figures; asserts nothing.

Usage: python benchmarks/bench_axis_design.py [--designs N] [--refine K] [--refine-evaluations E]
       [--workers W] [--out FOLDER] [--no-study] [--dask N [N ...]]

The run includes the reference study of both robots (the default ``bipedknee study``, which a
four-bar search of the same options would compute too); its time is printed apart from the
search's (exploration and refinement). Without ``--out`` it runs in a temporary folder (a fresh
run); with it, the folder is kept (a rerun resumes, which is not a measurement). The load
average is printed before and after: the machine is shared, and a loaded machine stretches
every figure.

``--dask 1 2`` measures the target "on Dask, linear in workers": the reference study is computed
once (local processes), then the same search runs on a ``distributed.LocalCluster`` of each size
(one thread per worker), each from a copy of that reference into a fresh folder, and the search
times (exploration and refinement) are printed side by side with their ratio and whether the two
tables are the same designs with the same numbers. A refinement (Nelder-Mead) evaluates its
designs one after the other, so only the exploration can use every worker: ``--refine 0``
measures the part that parallelises. Each cluster's CPU time is printed too (every worker's and
this process's): on a shared machine the wall-time ratio says how many cores were free, the CPU
times that the work was the same and split between the workers.
"""

from __future__ import annotations

import argparse
import os
import shutil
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
    parser.add_argument(
        "--dask", type=int, nargs="+", default=None, metavar="N", help="LocalCluster sizes"
    )
    args = parser.parse_args()
    if args.dask:
        dask(args)
        return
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


def _cpu() -> float:
    """CPU time of the process it runs in [s] (run on every worker by ``Client.run``)."""
    return time.process_time()


def dask(args: argparse.Namespace) -> None:
    """The same single-axis search on LocalClusters of each size, side by side."""
    import distributed

    from bipedknee.study.design import read_design_table

    budget = dict(
        designs=args.designs, refine=args.refine, refine_evaluations=args.refine_evaluations
    )
    print(f"load average before {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "reference"
        tic = time.perf_counter()
        design_knee(out=base, knee="revolute", workers=args.workers, study=False, figures=False,
                    progress=False, max_designs=0, **budget)  # fmt: skip
        print(f"reference study {time.perf_counter() - tic:.1f} s (local, {args.workers} workers)")
        times, tables = {}, {}
        for n in args.dask:
            out = Path(tmp) / f"cluster_{n}"
            out.mkdir()
            shutil.copytree(base / "reference", out / "reference",
                            ignore=shutil.ignore_patterns("*.lock"))  # fmt: skip
            with (
                distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                         dashboard_address=":0") as cluster,
                distributed.Client(cluster) as client,
            ):  # fmt: skip
                client.wait_for_workers(n)
                before, client_before = client.run(_cpu), time.process_time()
                result = design_knee(out=out, knee="revolute", scheduler=client, study=False,
                                     figures=False, progress=False, **budget)  # fmt: skip
                after, client_cpu = client.run(_cpu), time.process_time() - client_before
            worker_cpu = sorted(after[w] - before[w] for w in after)
            times[n] = result.timings.get("search", float("nan"))
            tables[n] = [{k: r.get(k) for k in ("id", "status", "objective")}
                         for r in read_design_table(out)]  # fmt: skip
            print(f"LocalCluster {n:2d} workers: search {times[n]:.1f} s, {result.computed} "
                  f"designs with gaits, {result.computed / times[n]:.2f} per second, load "
                  f"{os.getloadavg()[0]:.2f}")  # fmt: skip
            print(f"  CPU: workers {', '.join(f'{c:.1f}' for c in worker_cpu)} s, this process "
                  f"{client_cpu:.1f} s (the reference's gaits checked on loading, the gait files "
                  f"written)")  # fmt: skip
    first = args.dask[0]
    for n in args.dask[1:]:
        print(f"ratio {first} / {n} workers: {times[first] / times[n]:.2f} (linear: {n / first:g})")
        print(f"  same designs and objectives as {first} workers: {tables[n] == tables[first]}")
    print(f"budget          {budget}")
    print(f"load average after {os.getloadavg()}")


if __name__ == "__main__":
    main()
