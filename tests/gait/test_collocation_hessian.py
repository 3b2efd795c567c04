"""The exact Hessian of the free problem's Lagrangian: against central differences of the
analytic Lagrangian gradient ``J^T lambda + sigma grad f``, its structure, and the optimum it
reaches against the limited-memory route."""

from __future__ import annotations

import numpy as np
import pytest
from _gaits import biped, gait

from bipedknee.exceptions import InvalidInput
from bipedknee.gait import collocation, free
from bipedknee.gait.collocation_hessian import DIFFERENCES
from bipedknee.gait.free_check import build_free_gait
from bipedknee.gait.options import GaitOptions

#: Largest error of the Hessian against the differences, relative to the largest entry of its
#: column (or 1e-6 of the whole matrix's for columns of small entries). The reference differences
#: of the exact Jacobian with a 1e-6 step are good to about 1e-9 of the entries (truncation
#: 1e-12 |G3|, round-off 1e-16 |G| / 1e-6, G3 the third derivatives), the Hessian's central
#: differences to about 1e-10 and its forward ones to about 1e-7 (measured worst columns:
#: 0.9-1.4e-7 central, 7.7-9.0e-7 forward, over the three cases); 1e-5 flags any missing term,
#: which is of the size of the entries.
RELATIVE_ERROR = 1e-5

CASES = [
    ("revolute", {}),
    ("fourbar", {}),
    ("revolute", {"step_length": 0.45, "motor_constraint": False}),
]


def _point(robot: str, **options):
    """A problem of 4 intervals and a point near a motion of the robot (the cubic gait's, moved
    by 1e-3 relative noise), with random multipliers and objective factor."""
    opts = GaitOptions(family="free", free_intervals=4, torque_rate_weight=1e-4, **options)
    p = collocation.FreeGaitProblem(biped(robot), 1.0, opts)
    rng = np.random.default_rng(3)
    z = free.initial_guess(p, gait(robot))
    z = z * (1.0 + 1e-3 * rng.standard_normal(p.n))
    return p, z, rng.standard_normal(p.m), 0.7


@pytest.mark.parametrize("differences", DIFFERENCES)
@pytest.mark.parametrize(("robot", "options"), CASES)
def test_hessian_matches_central_differences_of_the_lagrangian_gradient(
    robot, options, differences
):
    p, z, lam, sigma = _point(robot, **options)
    p.hessian_differences = differences
    H = p.sparse_hessian(z, lam, sigma).toarray()

    def gradient(x):
        return p.sparse_jacobian(x).T @ lam + sigma * p.gradient(x)

    step = 1e-6
    numeric = np.empty((p.n, p.n))
    for k in range(p.n):
        e = np.zeros(p.n)
        e[k] = step
        numeric[:, k] = (gradient(z + e) - gradient(z - e)) / (2 * step)
    numeric = 0.5 * (numeric + numeric.T)
    scale = np.maximum(np.abs(numeric).max(axis=0), 1e-6 * np.abs(numeric).max())
    error = np.abs(H - numeric).max(axis=0) / scale
    assert error.max() <= RELATIVE_ERROR, (error.argmax(), error.max())
    # the period's row and the end point's Theta (the dense couplings) are not zero
    assert np.abs(H[p.period_column]).max() > 0
    assert np.count_nonzero(H[p.columns(p.mesh.points - 1)[:5]]) > 5 * 14


@pytest.mark.parametrize(("robot", "options"), CASES[:2])
def test_hessian_structure_is_lower_triangular_unique_and_covers_every_nonzero(robot, options):
    p, z, lam, sigma = _point(robot, **options)
    p.hessian(z, lam, sigma)
    rows, cols = p.hessianstructure()
    assert np.all(rows >= cols)
    assert len(set(zip(rows.tolist(), cols.tolist()))) == len(rows)
    # every nonzero of the differenced Hessian in a sample of columns lies in the structure
    inside = np.zeros((p.n, p.n), bool)
    inside[rows, cols] = inside[cols, rows] = True

    def gradient(x):
        return p.sparse_jacobian(x).T @ lam + sigma * p.gradient(x)

    for k in np.random.default_rng(0).choice(p.n, 40, replace=False):
        e = np.zeros(p.n)
        e[k] = 1e-6
        column = (gradient(z + e) - gradient(z - e)) / 2e-6
        assert np.all(column[~inside[:, k]] == 0.0), k


def test_hessian_refuses_bad_multipliers_and_route():
    p, z, lam, _ = _point("revolute")
    with pytest.raises(InvalidInput, match="lagrange"):
        p.hessian(z, lam[:-1], 1.0)
    with pytest.raises(InvalidInput, match="lagrange"):
        p.hessian(z, np.full(p.m, np.nan), 1.0)
    with pytest.raises(InvalidInput, match="obj_factor"):
        p.hessian(z, lam, np.inf)
    p.hessian_differences = "backward"
    with pytest.raises(InvalidInput, match="differences"):
        p.hessian(z, lam, 1.0)
    with pytest.raises(InvalidInput, match="free_hessian"):
        GaitOptions(family="free", free_hessian="newton")


@pytest.mark.slow  # three IPOPT solves of 20 intervals a robot, one of them limited-memory
@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_exact_and_limited_memory_hessians_reach_the_same_optimum(robot):
    """On the default mesh from the cubic gait: the limited-memory route's optimum is one of the
    exact route's too (Newton steps from it stay there: C_W within ``free_cost_tolerance``, the
    objective no higher), and the exact route from the cubic gait passes its check in fewer
    iterations, its gait passing ``Gait.check``. From the cubic gait the two routes stop in
    different local optima (measured C_W / objective: revolute 30.68 / 32.82 exact against
    30.77 / 33.14 J/m, four-bar 31.83 / 34.54 against 32.20 / 34.43), so their costs are not
    compared."""
    tolerance = GaitOptions().free_cost_tolerance
    solved = {}
    for route in ("limited-memory", "exact"):
        opts = GaitOptions(family="free", free_weight_continuation=False, free_refine=False,
                           free_hessian=route)  # fmt: skip
        problem, solution, check, stages = free.solve_free(biped(robot), 1.0, opts, gait(robot))
        assert stages[-1].kept, stages[-1].reason
        solved[route] = (problem, solution, stages)
    lbfgs, exact = solved["limited-memory"][1], solved["exact"][1]
    assert exact.iterations < lbfgs.iterations
    problem = collocation.FreeGaitProblem(biped(robot), 1.0, GaitOptions(family="free"))
    again = free.solve_free_problem(
        problem, lbfgs.z, ipopt_options=free.CONTINUATION_IPOPT_OPTIONS["exact"]
    )
    assert again.status == 0
    assert abs(again.cost - lbfgs.cost) <= tolerance * lbfgs.cost
    assert again.objective <= lbfgs.objective * (1 + 1e-6)
    problem, solution, stages = solved["exact"]
    g = build_free_gait(problem, solution, gait(robot), stages=stages, options=problem.options)
    result = g.check(biped(robot))
    assert result.ok, result.reason


def _impacts_one_by_one(ev):
    """``impact_batch`` by the point-by-point impact (Newton's positions, Pinocchio's frame
    queries), stacked: the route before the batched impacts."""
    from bipedknee.model.derivatives import BatchImpact

    def batch(theta, dtheta):
        states = [ev.impact(t, d) for t, d in zip(theta, dtheta)]
        return BatchImpact(*(np.array([getattr(s, f) for s in states])
                             for f in BatchImpact.__dataclass_fields__))  # fmt: skip

    return batch


@pytest.mark.parametrize("differences", DIFFERENCES)
@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_hessian_by_the_stacked_routes_is_the_per_configuration_routes(
    robot, differences, monkeypatch
):
    """The Hessian (and the rows it caches) with the placements stacked and the impacts batched
    against Pinocchio's placements a configuration and one impact a state: the same to 1e-6 of
    the largest entry (forward differences of 1e-7 amplify the routes' 1e-14 round-off; measured
    worst 1.4e-10 central, 9.5e-9 forward)."""
    p, z, lam, sigma = _point(robot)
    p.hessian_differences = differences
    new = p.sparse_hessian(z, lam, sigma).toarray()
    ev = p.derivatives
    monkeypatch.setattr(ev, "placements", "pinocchio")
    monkeypatch.setattr(ev, "impact_batch", _impacts_one_by_one(ev))
    p._last = None
    old = p.sparse_hessian(z, lam, sigma).toarray()
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-6 * np.abs(old).max())
    assert np.abs(new - old).max() > 0  # two routes, not one twice
