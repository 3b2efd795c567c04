"""Speed of the default robustness run (issue 15 item 5 target: the default run in at most 10 min
on a 2-core machine). Prints its figures; asserts nothing.

The full run is every runnable variant of ``default_variants()`` (the study of both robots at
0.4-1.4 m/s, 2 restarts, return sweeps, no probe, for each); the global-search variant (64
quasi-random starts a point) has a target of its own (15 more minutes) and is timed apart
(``--variants search_global``). On a shared machine this script runs a
fraction of them (``--variants``, default the defaults and two others) and extrapolates to the
full run by the mean time per variant; it prints the load average before and after, which the
extrapolation depends on. Per variant it prints the time and the SLSQP function evaluations per
gait (of the start that won, from the gait files) and the optimiser's wall time per point (all
its starts).

Usage: python benchmarks/bench_robustness.py [--variants NAME ...] [--all] [--workers N] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time

from bipedknee.gait.result import Gait
from bipedknee.study.robustness import default_variants, run_robustness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--variants", nargs="+", default=["friction_0.5", "motor_none"])
    parser.add_argument("--all", action="store_true", help="run every runnable variant")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", help="keep the robustness folder here (default: a temporary one)")
    args = parser.parse_args()
    declared = default_variants()
    runnable = [v for v in declared if v.unavailable() is None]
    chosen = (
        runnable if args.all else [runnable[0]] + [v for v in runnable if v.name in args.variants]
    )
    load_before = os.getloadavg()
    cpu_before = _cpu_seconds()
    with tempfile.TemporaryDirectory() as scratch:
        out = args.out or scratch
        tic = time.perf_counter()
        result = run_robustness(out=out, variants=chosen, workers=args.workers, progress=False)
        wall = time.perf_counter() - tic
        rows = []
        for name, study in result.studies.items():
            ok = [r for r in study.rows if r["status"] == "ok"]
            nfev = [
                Gait.load(study.out / r["gait_file"]).metrics["optimizer"].get("nfev", -1)
                for r in ok
            ]
            per_point = [float(r["wall_time"]) for r in study.rows]
            rows.append((name, study.wall_time, len(study.rows), study.revisited, nfev, per_point))
    load_after = os.getloadavg()
    cpu = _cpu_seconds() - cpu_before  # the workers have ended: their time is counted
    print(f"machine         {os.cpu_count()} cores, workers {args.workers}")
    print(f"load average    {load_before[0]:.2f} before, {load_after[0]:.2f} after (1 min)")
    print(f"variants run    {len(chosen)} of {len(runnable)} runnable ({len(declared)} declared)")
    print(f"wall time       {wall:.1f} s (matrix, figure and report included)")
    print(
        f"CPU time        {cpu:.1f} s in this process and its workers: at least "
        f"{cpu / args.workers:.0f} s of wall time on {args.workers} idle cores"
    )
    print(
        f"{'variant':<22} {'time [s]':>8} {'points':>6} {'swept':>5} {'nfev/gait':>12} "
        f"{'s/point':>14}"
    )
    for name, seconds, points, swept, nfev, per_point in rows:
        evaluations = f"{statistics.median(nfev):.0f} ({min(nfev)}-{max(nfev)})" if nfev else "-"
        timing = f"{statistics.median(per_point):.2f} ({max(per_point):.2f})"
        print(f"{name:<22} {seconds:8.1f} {points:6d} {swept:5d} {evaluations:>12} {timing:>14}")
    # the global search (64 starts a point) has its own target: 15 more minutes; a Bezier degree
    # above 3 adds parameters (a gait costs 2-6 times the cubic's), so each kind is extrapolated
    # from its own measured variants only
    measured = {name: seconds for name, seconds, *_ in rows}
    kinds: dict[str, list] = {}
    for v in runnable:
        if v.options.get("search") == "global":
            kind = "global search"
        elif v.options.get("bezier_degree", 3) > 3:
            kind = "Bezier degree > 3"
        else:
            kind = "cubic, local search"
        kinds.setdefault(kind, []).append(v.name)
    total, complete = 0.0, True
    for kind, names in kinds.items():
        got = [measured[n] for n in names if n in measured]
        if not got:
            complete = complete and kind == "global search"
            print(f"{kind:<22} {len(names)} variants, none measured (--variants {names[0]} ...)")
            continue
        estimate = sum(got) + statistics.mean(got) * (len(names) - len(got))
        print(
            f"{kind:<22} {len(names)} variants: {estimate:.0f} s ({len(got)} measured, the "
            f"others at their mean {statistics.mean(got):.1f} s)"
        )
        if kind != "global search":
            total += estimate
    print(
        f"default run            {total:.0f} s ({total / 60:.1f} min) without the global search "
        f"(target 10 min){'' if complete else '; a kind was not measured'}"
    )
    for name, seconds, *_ in rows:
        if name in kinds.get("global search", ()):
            print(f"global search          {name}: {seconds:.0f} s (target 15 more min)")
    print("s/point: median (max) optimiser wall time of a point, all its starts")
    print("nfev/gait: median (range) SLSQP function evaluations of the winning start")
    if result.matrix is not None:
        print(result.matrix.paragraph())


def _cpu_seconds() -> float:
    """User and system CPU time of this process and of its ended child processes [s]."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    main()
