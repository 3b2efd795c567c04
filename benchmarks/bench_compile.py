"""Where the kernels' first compilation spends its CPU time: Numba's own passes (typing, lowering
to LLVM IR, ...) against LLVM (optimisation and machine code), kernel by kernel. Prints its
figures; asserts nothing.

Each run is a fresh Python process on one processor (no helper process) with an empty temporary
cache folder, timing the first ``optimize_gait`` of the revolute robot. Numba's compile-time events
(``numba.core.event``: ``numba:run_pass`` for each compiler pass of a function, ``numba:llvm_lock``
while LLVM works) are timed in CPU time, each without the events nested in it (a kernel that
another one calls compiles inside its caller's typing). ``--llvm A B`` alternates runs between
LLVM settings of the kernels (``BIPEDKNEE_KERNEL_LLVM`` values, see bench_first_run.py).

Usage: python benchmarks/bench_compile.py [--runs N] [--llvm S ...]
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
    import collections, json, os, time
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # no helper process
    from numba.core import event
    import bipedknee as bk
    robot = bk.load_biped("revolute")
    by_kernel, by_stage, stack = collections.Counter(), collections.Counter(), []

    class Timed(event.Listener):
        def __init__(self, llvm):
            self.llvm = llvm
        def on_start(self, ev):
            if self.llvm:
                name, stage = (stack[-1][0] if stack else "other"), "LLVM"
            else:
                name, stage = ev.data["qualname"], ev.data["name"].split(" [")[0]
            stack.append([name, stage, time.process_time(), 0.0])
        def on_end(self, ev):
            name, stage, start, inner = stack.pop()
            spent = time.process_time() - start
            by_kernel[name] += spent - inner
            by_stage[stage] += spent - inner
            if stack:
                stack[-1][3] += spent

    event.register("numba:run_pass", Timed(False))
    event.register("numba:llvm_lock", Timed(True))
    start = time.process_time()
    bk.optimize_gait(robot, speed=1.0)
    total = time.process_time() - start
    print(json.dumps(dict(total=total, load=os.getloadavg()[0], kernels=by_kernel,
                          stages=by_stage)))
    """
)

KERNELS = (
    "lane_start",
    "lane_path",
    "lane_margins",
    "step_margins",
    "profile_post",
    "impact_operators",
    "angles",
    "boundary",
    "solve_in_place",
    "hermite_path",
    "inverse_geometry",
    "chebyshev_series",
    "bezier_offsets",
)
STAGES = ("LLVM", "native_lowering", "nopython_type_inference")


def run(llvm: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR",)}
    env.pop("BIPEDKNEE_KERNEL_LLVM", None)
    if llvm != "default":
        env["BIPEDKNEE_KERNEL_LLVM"] = llvm
    with tempfile.TemporaryDirectory(prefix="bipedknee-cache-") as cache:
        env["BIPEDKNEE_CACHE_DIR"] = cache
        done = subprocess.run(
            [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True
        )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3, help="fresh caches per setting")
    parser.add_argument("--llvm", nargs="+", default=["default"], help="LLVM settings")
    args = parser.parse_args()
    results = {llvm: [] for llvm in args.llvm}
    for _ in range(args.runs):
        for llvm, rows in results.items():
            rows.append(run(llvm))
    for llvm, rows in results.items():
        loads = ", ".join(f"{r['load']:.1f}" for r in rows)
        print(f"LLVM settings {llvm}: {args.runs} runs, load average at their ends {loads}")

        def med(get, rows=rows):
            return statistics.median(get(r) for r in rows)

        print(f"  first optimize_gait, CPU [s]: {med(lambda r: r['total']):.2f}")
        stages = {s for r in rows for s in r["stages"]}
        other = med(lambda r: sum(v for k, v in r["stages"].items() if k not in STAGES))
        parts = [f"{s} {med(lambda r, s=s: r['stages'].get(s, 0.0)):.2f}" for s in STAGES]
        print(f"  by stage [s CPU]: {', '.join(parts)}, other Numba passes {other:.2f}")
        assert stages  # a run that recorded nothing is a broken benchmark
        parts = [f"{k} {med(lambda r, k=k: r['kernels'].get(k, 0.0)):.2f}" for k in KERNELS]
        print(f"  by kernel [s CPU, own]: {', '.join(parts)}")


if __name__ == "__main__":
    main()
