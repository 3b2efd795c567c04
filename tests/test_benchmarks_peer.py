"""The CasADi peer of the benchmarks (``benchmarks/casadi_peer.py``, ``casadi_model.py``) solves
the library's problem: its symbolic dynamics are the robot's, its margins the library's, and
SLSQP with its exact Jacobians lands on the library's optimum.

Skipped without CasADi (``pip install casadi``, in the ``bench`` and ``test`` extras).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from _gaits import biped, gait

from bipedknee.gait.options import GaitOptions
from bipedknee.gait.problem import GaitProblem
from bipedknee.model.impact import impact

ca = pytest.importorskip(
    "casadi", reason="the CasADi peer needs casadi (pip install casadi, the bench extra)"
)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import casadi_model  # noqa: E402
import casadi_peer  # noqa: E402

ROBOTS = ("revolute", "fourbar")


def _random_states(count: int, seed: int):
    """Configurations inside the knee and hip ranges, and rates, (count, 5) each."""
    rng = np.random.default_rng(seed)
    theta = np.column_stack(
        [
            rng.uniform(-1.2, -0.05, count),
            rng.uniform(-0.6, 0.6, count),
            rng.uniform(-0.6, 0.6, count),
            rng.uniform(-1.2, -0.05, count),
            rng.uniform(-0.4, 0.4, count),
        ]
    )
    return theta, rng.normal(size=(count, 5))


@pytest.mark.parametrize("robot", ROBOTS)
def test_symbolic_dynamics_are_the_bipeds(robot):
    """A, C, G of eq. (1), the tree coordinates and the swing foot, built symbolically from the
    link parameters, against the library's Pinocchio model at random states to 1e-10."""
    b = biped(robot)
    model = casadi_model.SymbolicBiped(b)
    abc, path = model.abc(), model.path()
    y = ca.SX.sym("y", 5)
    support = ca.Function("support", [y], [model.support(y)])
    for theta, dtheta in zip(*_random_states(6, seed=3)):
        A, C, G = (np.array(v) for v in abc(theta, dtheta))
        assert np.abs(A - b.mass_matrix(theta)).max() < 1e-10
        assert np.abs(C - b.coriolis_matrix(theta, dtheta)).max() < 1e-10
        assert np.abs(G.ravel() - b.gravity_vector(theta)).max() < 1e-10
        assert np.abs(np.array(support(theta)).ravel() - b.configuration(theta)).max() < 1e-10
        foot = np.array(path(theta, dtheta, np.zeros(5))[-1]).ravel()
        assert np.abs(foot - b.swing_foot(theta)[0]).max() < 1e-10
        # along the path: Q1 = A dy, Q2 = A ddy + C dy with ddy = 0
        Q1, Q2 = (np.array(v).ravel() for v in path(theta, dtheta, np.zeros(5))[:2])
        assert np.abs(Q1 - A @ dtheta).max() < 1e-10
        assert np.abs(Q2 - b.coriolis_matrix(theta, dtheta) @ dtheta).max() < 1e-10


@pytest.mark.parametrize("robot", ROBOTS)
def test_closed_forms_are_the_librarys_boundary(robot):
    """The inverse geometric model in closed form against the library's, and the impact per unit
    rate (eqs. 4-5) against :func:`bipedknee.model.impact.impact`, at steps around the start."""
    b = biped(robot)
    model = casadi_model.SymbolicBiped(b)
    problem = GaitProblem(b, 1.0)
    jump = model.impact()
    rng = np.random.default_rng(5)
    for _ in range(4):
        d = rng.uniform(0.3, 0.5)
        knees = rng.uniform(-0.4, -0.05, 2)
        q5 = rng.uniform(-0.2, 0.1)
        expected = problem.final_configuration(d, knees, q5)
        got = np.array(ca.DM(model.final_configuration(d, knees[0], knees[1], q5))).ravel()
        assert np.abs(got - expected).max() < 1e-10
        dtheta = -np.append(rng.uniform([-1, -3, -4, -7], [0, -1, -2, -5]), 1.0)
        hit = impact(b, expected, dtheta)
        plus, impulse, rear, landing = (np.array(v).ravel() for v in jump(expected, dtheta))
        assert np.abs(plus - hit.dtheta_plus).max() < 1e-10
        assert np.abs(impulse - hit.impulse).max() < 1e-9
        assert np.abs(rear - hit.rear_foot_velocity).max() < 1e-10
        assert np.abs(landing - b.swing_foot(expected, dtheta)[1]).max() < 1e-10


@pytest.mark.parametrize("formulation", ["mx", "sx"])
def test_peer_margins_are_the_librarys(formulation):
    """At the start and at a perturbed start, the peer's C_W and every scaled margin are the
    library's (the same problem, written apart), and its Jacobian is the finite differences'."""
    problem = GaitProblem(biped("revolute"), 1.0)
    peer = casadi_peer.CasadiPeer(problem, formulation)
    x0 = problem.initial_guess()
    for x in (x0, problem.initial_guess(1)):
        objective, cost, ineq, eq = peer.evaluate(x)
        ev = problem.scaled(x)
        assert abs(cost - ev.cost) < 1e-10 * ev.cost
        assert abs(objective - ev.cost / problem.cost_scale) < 1e-10 * objective
        assert np.abs(ineq - ev.scaled_inequalities).max() < 1e-9
        assert np.abs(eq - ev.scaled_equalities).max() < 1e-9
    # the exact Jacobian against central differences of the peer's own rows
    grad, Ji, Je = peer.jacobians(x0)
    h = 1e-6
    for k in range(problem.size):
        e = np.zeros(problem.size)
        e[k] = h
        up, down = peer.evaluate(x0 + e), peer.evaluate(x0 - e)
        row = np.concatenate([[up[0] - down[0]], up[2] - down[2], up[3] - down[3]]) / (2 * h)
        exact = np.concatenate([[grad[k]], Ji[:, k], Je[:, k]])
        assert np.abs(row - exact).max() < 1e-5 * max(1.0, np.abs(exact).max())


@pytest.mark.parametrize("robot", ROBOTS)
def test_peer_reaches_the_librarys_optimum(robot):
    """From the library's start, SLSQP on the peer's exact Jacobians ends at a feasible point
    whose C_W is the library's optimum to 1e-4 (both on the optimiser's nodes), and the library
    evaluates the peer's parameters to the peer's own C_W."""
    b = biped(robot)
    problem = GaitProblem(b, 1.0)
    result = casadi_peer.CasadiPeer(problem).solve()
    library = np.array([gait(robot).metrics["parameters"][n] for n in problem.parameter_names])
    library_cost = problem.scaled(library).cost
    assert result.success
    assert result.violation <= GaitOptions().feasibility_tolerance
    assert abs(result.cost - library_cost) <= 1e-4 * library_cost
    assert abs(problem.scaled(result.parameters).cost - result.cost) < 1e-9 * result.cost
    assert problem.violation(result.parameters) <= GaitOptions().feasibility_tolerance
    lo, hi = np.array(problem.bounds()).T
    assert np.all(result.parameters >= lo) and np.all(result.parameters <= hi)
