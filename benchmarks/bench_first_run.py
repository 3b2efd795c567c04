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

Usage: python benchmarks/bench_first_run.py [--runs N] [--robot NAME]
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
    import json, resource, sys, time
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
    print(json.dumps(dict(import_s=t_import, load_s=t_load, first_s=first, first_cpu_s=first_cpu,
                          helper_cpu_s=helper_cpu, second_s=second, versions=versions)))
    """
)


def run(robot: str, cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BIPEDKNEE_CACHE_DIR"] = cache
    done = subprocess.run(
        [sys.executable, "-c", CHILD, robot],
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
    args = parser.parse_args()
    cold, warm = [], []
    load = os.getloadavg()[0]
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="bipedknee-cache-") as cache:
            cold.append(run(args.robot, cache))
            warm.append(run(args.robot, cache))
    load = max(load, os.getloadavg()[0])

    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    def span(rows, key):
        values = [r[key] for r in rows]
        return f"{min(values):.2f}-{max(values):.2f}"

    print(
        f"bipedknee first run, robot {args.robot}, {args.runs} runs, load average up to {load:.1f}"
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
