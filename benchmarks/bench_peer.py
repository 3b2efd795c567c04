"""The library's gait against the CasADi + SLSQP peer, side by side in one process.

The peer (``benchmarks/casadi_peer.py``) solves the same problem (the cubic virtual-constraint
gait of ``GaitOptions()``, same bounds, scaling, start and SLSQP options) with exact Jacobians by
CasADi's automatic differentiation. For each robot this script builds the peer once (its symbolic
build time printed apart), warms both up, then runs ``rounds`` rounds, each one of:

* ``gait``: ``bk.optimize_gait(biped, speed)``, the library's whole call (problem, solve, the gait
  on the output grid);
* ``solve``: ``solve_problem(GaitProblem(biped, speed))``, the library's solve alone (the problem
  built outside the timing, as the peer's build is);
* ``peer``: the peer's solve from the library's start.

It prints the medians, the ratios library / peer (the issue's target: at most 0.5), SLSQP's
counts and its own time inside each solve (SciPy's compiled ``slsqp`` step, timed by a wrapper:
the same routine on the same rows for both, a floor of either solve), the peer's time in CasADi's
evaluations, the load average before and after, and the C_W of both optima: on the optimiser's nodes
(the peer's own value and the library's evaluation of the peer's parameters) and as gaits on the
output grid, each with ``Gait.check`` (the oracle) passed or not. Asserts nothing.

Usage: ``python benchmarks/bench_peer.py [--rounds N] [--speed V] [--formulation mx|sx]
[--robots revolute fourbar]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

from casadi_peer import CasadiPeer
from scipy.optimize import _slsqp_py

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.search import solve_problem
from bipedknee.gait.solve import build_gait


class SlsqpClock:
    """SciPy's compiled SLSQP step, wrapped to add up the time spent in it [s]."""

    def __init__(self):
        self.inner, self.total = _slsqp_py.slsqp, 0.0

    def __call__(self, *args):
        tic = time.perf_counter()
        try:
            return self.inner(*args)
        finally:
            self.total += time.perf_counter() - tic

    def lap(self) -> float:
        """The time since the last lap [s]."""
        total, self.total = self.total, 0.0
        return total


def side_by_side(robot: str, speed: float, rounds: int, formulation: str) -> dict:
    """Medians of the three timings over alternating rounds, and both optima."""
    biped = bk.load_biped(robot)
    bk.optimize_gait(biped, speed)  # warm: compiled kernels loaded, knee maps built
    peer = CasadiPeer(GaitProblem(biped, speed), formulation)
    peer.solve()  # warm
    times: dict[str, list[float]] = {k: [] for k in ("gait", "solve", "peer", "peer_functions")}
    times.update(solve_slsqp=[], peer_slsqp=[])
    clock = SlsqpClock()
    _slsqp_py.slsqp = clock
    try:
        for _ in range(rounds):
            tic = time.perf_counter()
            gait = bk.optimize_gait(biped, speed)
            times["gait"].append(time.perf_counter() - tic)
            problem = GaitProblem(biped, speed)
            clock.lap()
            tic = time.perf_counter()
            solution = solve_problem(problem)
            times["solve"].append(time.perf_counter() - tic)
            times["solve_slsqp"].append(clock.lap())
            tic = time.perf_counter()
            result = peer.solve()
            times["peer"].append(time.perf_counter() - tic)
            times["peer_slsqp"].append(clock.lap())
            times["peer_functions"].append(result.function_time)
    finally:
        _slsqp_py.slsqp = clock.inner
    # the peer's optimum as a gait of the library, on the output grid, checked by the oracle
    peer_gait = build_gait(problem, replace(solution, parameters=result.parameters, start="peer"))
    medians = {k: statistics.median(v) for k, v in times.items()}
    return {
        "build": peer.build_time,
        "instructions": peer.instructions,
        **medians,
        "library_cost": problem.scaled(solution.parameters).cost,
        "peer_cost": result.cost,
        "peer_cost_by_library": problem.scaled(result.parameters).cost,
        "library_gait": (gait.cost, gait.check(biped).ok),
        "peer_gait": (peer_gait.cost, peer_gait.check(biped).ok),
        "library_counts": (solution.result.nit, solution.result.nfev, solution.result.njev),
        "peer_counts": (result.iterations, result.evaluations, result.jacobians),
        "peer_repaired": result.repaired,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=10, help="alternating rounds per robot")
    parser.add_argument("--speed", type=float, default=1.0, help="walking speed [m/s]")
    parser.add_argument("--formulation", choices=("mx", "sx"), default="mx")
    parser.add_argument("--robots", nargs="+", default=["revolute", "fourbar"])
    args = parser.parse_args()
    print(f"bipedknee {bk.__version__}, speed {args.speed} m/s, {args.rounds} rounds, "
          f"peer formulation {args.formulation}")  # fmt: skip
    print("load average before: " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    for robot in args.robots:
        f = side_by_side(robot, args.speed, args.rounds, args.formulation)
        gap = abs(f["peer_cost"] - f["library_cost"]) / f["library_cost"]
        print(f"{robot}:")
        print(
            f"  peer build {f['build']:.2f} s (apart); instructions "
            f"{f['instructions']['values']} (values), {f['instructions']['jacobian']} (Jacobian)"
            + (
                f", {f['instructions']['nodes']} scalar ones of its SX function of the nodes"
                if "nodes" in f["instructions"]
                else ""
            )
        )
        print(
            f"  medians [ms]: library gait {1e3 * f['gait']:.1f}, library solve "
            f"{1e3 * f['solve']:.1f}, peer solve {1e3 * f['peer']:.1f}"
        )
        print(
            f"  of which SLSQP's own step: library solve {1e3 * f['solve_slsqp']:.1f}, peer "
            f"{1e3 * f['peer_slsqp']:.1f}; the peer's CasADi evaluations "
            f"{1e3 * f['peer_functions']:.1f}"
        )
        print(
            f"  ratio library / peer: gait {f['gait'] / f['peer']:.2f}, solve "
            f"{f['solve'] / f['peer']:.2f}  (target <= 0.5)"
        )
        print(
            f"  SLSQP nit/nfev/njev: library {'/'.join(map(str, f['library_counts']))}, peer "
            f"{'/'.join(map(str, f['peer_counts']))}"
            f"{' (after its feasibility phase)' if f['peer_repaired'] else ''}"
        )
        print(
            f"  C_W on the optimiser's nodes [J/m]: library {f['library_cost']:.7f}, peer "
            f"{f['peer_cost']:.7f} (library's evaluation of it {f['peer_cost_by_library']:.7f}),"
            f" relative difference {gap:.1e}"
        )
        (lc, lok), (pc, pok) = f["library_gait"], f["peer_gait"]
        print(
            f"  C_W of the gaits on the output grid [J/m]: library {lc:.6f} (Gait.check "
            f"{'passed' if lok else 'FAILED'}), peer {pc:.6f} (Gait.check "
            f"{'passed' if pok else 'FAILED'})"
        )
    print("load average after: " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
