"""Disagreement between the production route and the oracle, per constraint group, and their
costs per step.

Prints, for each robot, the largest ``|production - oracle|`` of each group's margins relative to
its scale (and of C_W, delta and the period relative to their values), over the initial guess,
the optimum at 1 m/s and seeded perturbations of both, on the optimiser's and the output nodes;
then the time of one evaluation by each route. ``tests/gait/test_reference.py`` asserts 1e-8.

Usage: ``python benchmarks/bench_oracle.py [perturbations per centre, default 8]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import bipedknee as bk
from bipedknee.gait import constraints, reference
from bipedknee.gait.options import GaitOptions
from bipedknee.gait.problem import GaitProblem


def main(count: int = 8) -> None:
    for robot in ("revolute", "fourbar"):
        biped = bk.load_biped(robot)
        problem = GaitProblem(biped, 1.0, GaitOptions(max_delta=0.99))
        optimum = bk.optimize_gait(biped, 1.0).metrics["parameters"]
        centres = [problem.initial_guess(), np.array([optimum[n] for n in problem.parameter_names])]
        rng = np.random.default_rng(0)
        scale = np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3])[: problem.size]
        P = np.vstack(
            [c + 0.5 * scale * rng.standard_normal((count, problem.size)) for c in centres]
        )
        P = np.vstack([centres, P])
        gaps: dict[str, float] = {}
        steps = 0
        for nodes in (problem.options.nodes, problem.options.output_nodes):
            for p in P:
                ev = problem.evaluate(p, nodes)
                if not ev.ok:
                    continue
                ref = reference.evaluate(problem, p, nodes)
                steps += 1
                for name in ("cost", "delta", "period"):
                    gap = abs(getattr(ev, name) - getattr(ref, name)) / abs(getattr(ev, name))
                    gaps[name] = max(gaps.get(name, 0.0), gap)
                for name, margins in ev.margins.items():
                    s = constraints.group(name).scale_of(problem)
                    gap = float(np.max(np.abs(margins - ref.margins[name])) / s)
                    gaps[name] = max(gaps.get(name, 0.0), gap)
        print(f"{robot}: {steps} valid steps (of {2 * len(P)}), largest disagreement")
        for name, gap in gaps.items():
            print(f"  {name:18s} {gap:.1e}")
        _timings(problem, centres[1], rng)


def _timings(problem: GaitProblem, p: np.ndarray, rng: np.random.Generator) -> None:
    """Time of one step by each route (the production route's cache defeated by 1e-9 noise)."""
    for label, run in (
        ("production", lambda: problem.evaluate(p + 1e-9 * rng.standard_normal(p.size))),
        ("oracle", lambda: reference.evaluate(problem, p)),
    ):
        start = time.perf_counter()
        for _ in range(20):
            run()
        print(f"  {label:10s} {1e3 * (time.perf_counter() - start) / 20:.2f} ms per step")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 8)
