"""First run on a machine: the first ``optimize_gait`` with an empty kernel cache (issue 11 target:
at most 8 s), and with the cache it left (a later process). Prints its figures; asserts nothing.

Each run starts a fresh Python process with an empty temporary cache folder
(``BIPEDKNEE_CACHE_DIR``; ``NUMBA_CACHE_DIR`` unset), times the import, loading the revolute robot
and its first gait at 1 m/s (wall and CPU time: the CPU time is the compilation's own cost and
varies less on a shared machine; the CPU time of the helper process that compiles half the
kernels on a second processor is listed apart), then a second gait (the evaluations alone), and
lists how many compiled versions each kernel got (one each: the fast lane and the general route
share them).
A second process on the same cache then times its first gait (the cache's load).

``--llvm A B ...`` alternates runs between LLVM settings of the kernels (``BIPEDKNEE_KERNEL_LLVM``
values, :mod:`bipedknee.gait.kernels._llvm`: ``default``, ``numba`` for Numba's own, or fields
such as ``opt=3,loop_vectorize=1``) and prints a table for each; ``--one-process`` pins each run
to one processor, so that no helper process starts (as on a busy machine, where a helper would
only wait for a processor): its CPU time is then the whole compilation's.

Usage: python benchmarks/bench_first_run.py [--runs N] [--robot NAME] [--llvm S ...]
[--one-process]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap

CHILD = textwrap.dedent(
    """
    import json, os, resource, sys, time
    if sys.argv[2] == "1":  # one processor: no helper process
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    wall, cpu = time.perf_counter(), time.process_time()
    import bipedknee as bk
    t_import = time.perf_counter() - wall
    robot = bk.load_biped(sys.argv[1])
    t_load = time.perf_counter() - wall - t_import
    w0, c0 = time.perf_counter(), time.process_time()
    bk.optimize_gait(robot, speed=1.0)
    first, first_cpu = time.perf_counter() - w0, time.process_time() - c0
    from bipedknee.gait.kernels import _jit
    _jit.await_helper()  # collected, if it is still exiting, so that its CPU time counts
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # the helper compiling aside, if any
    helper_cpu = usage.ru_utime + usage.ru_stime
    w0 = time.perf_counter()
    bk.optimize_gait(robot, speed=1.1)
    second = time.perf_counter() - w0
    import importlib
    from numba.core.registry import CPUDispatcher
    versions = {}
    for name in ("_jit", "boundary", "lane", "path", "step"):
        module = importlib.import_module("bipedknee.gait.kernels." + name)
        for name, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.signatures:
                versions[name] = len(value.signatures)
    print(json.dumps(dict(load=os.getloadavg()[0], import_s=t_import, load_s=t_load, first_s=first, first_cpu_s=first_cpu,
                          helper_cpu_s=helper_cpu, second_s=second, versions=versions)))
    """
)


def run(robot: str, cache: str, llvm: str = "default", one_process: bool = False) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BIPEDKNEE_CACHE_DIR"] = cache
    env.pop("BIPEDKNEE_KERNEL_LLVM", None)
    if llvm != "default":
        env["BIPEDKNEE_KERNEL_LLVM"] = llvm
    done = subprocess.run(
        [sys.executable, "-c", CHILD, robot, "1" if one_process else "0"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1]) | {"stderr": done.stderr.strip()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="fresh caches to time (default 3)")
    parser.add_argument("--robot", default="revolute", help="robot of the gaits")
    parser.add_argument(
        "--llvm", nargs="+", default=["default"], help="LLVM settings to alternate (default)"
    )
    parser.add_argument(
        "--one-process", action="store_true", help="one processor per run: no helper process"
    )
    args = parser.parse_args()
    results = {llvm: ([], []) for llvm in args.llvm}
    for _ in range(args.runs):
        for llvm, (cold, warm) in results.items():  # alternated, run by run
            with tempfile.TemporaryDirectory(prefix="bipedknee-cache-") as cache:
                cold.append(run(args.robot, cache, llvm, args.one_process))
                warm.append(run(args.robot, cache, llvm, args.one_process))
    for llvm, (cold, warm) in results.items():
        report(args, llvm, cold, warm)


def report(args, llvm: str, cold: list, warm: list) -> None:
    """Print the table of one LLVM setting."""
    load = max(r["load"] for r in cold + warm)

    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    def span(rows, key):
        values = [r[key] for r in rows]
        return f"{min(values):.2f}-{max(values):.2f}"

    loads = ", ".join(f"{r['load']:.1f}" for r in cold)
    print(
        f"bipedknee first run, robot {args.robot}, LLVM settings {llvm}, {args.runs} runs"
        f"{', one processor' if args.one_process else ''}, load average up to {load:.1f}"
        f" (at the cold runs' ends: {loads})"
    )
    print(f"{'':28s}{'median [s]':>12s}{'range [s]':>14s}")
    rows = [
        ("import (cold cache)", cold, "import_s"),
        ("first optimize_gait, wall", cold, "first_s"),
        ("first optimize_gait, CPU", cold, "first_cpu_s"),
        ("  CPU of its helper process", cold, "helper_cpu_s"),
        ("second optimize_gait", cold, "second_s"),
        ("later process: first gait", warm, "first_s"),
        ("later process: import", warm, "import_s"),
    ]
    for label, data, key in rows:
        print(f"{label:28s}{med(data, key):12.2f}{span(data, key):>14s}")
    versions = cold[0]["versions"]
    print(
        "compiled versions per kernel:", ", ".join(f"{k} {v}" for k, v in sorted(versions.items()))
    )
    print("first-run message:", cold[0]["stderr"].splitlines()[-1] if cold[0]["stderr"] else "-")
    print("message in the later process:", "yes" if "compiling" in warm[0]["stderr"] else "none")


if __name__ == "__main__":
    main()
