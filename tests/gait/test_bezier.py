"""Bezier virtual constraints of degree 4-8: the cubic as a
special case, richer optima, the chain of exact degree elevations, and the same checks as the
cubic gaits."""

from functools import cache
from math import comb

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.gait import constraints, reference
from bipedknee.gait import search as search_module
from bipedknee.gait import solve as solve_module
from bipedknee.gait.options import GaitOptions
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.virtual_constraints import elevate_parameters, interior_names

ROBOTS = ["revolute", "fourbar"]
DEGREES = [4, 5, 6]

#: Largest disagreement of the production route with the oracle (as tests/gait/test_reference.py).
AGREEMENT = 1e-8


@cache
def bezier_gait(robot: str, degree: int, speed: float = 1.0) -> bk.Gait:
    """The optimum over Bezier polynomials of a degree, from the cubic optimum (a point of the
    family: its interior offsets are 0)."""
    return bk.optimize_gait(
        biped(robot), speed, x0=gait(robot, speed).metrics["parameters"], bezier_degree=degree
    )


def lifted(problem: GaitProblem, cubic_parameters: dict) -> np.ndarray:
    """The cubic's parameters in a Bezier problem, interior offsets 0."""
    return np.array([cubic_parameters.get(n, 0.0) for n in problem.parameter_names])


def fitted_control_points(vc: bk.VirtualConstraints, degree: int) -> np.ndarray:
    """The control points of degree ``degree`` of a cubic, by a least-squares fit of the Bernstein
    basis to 50 samples of the cubic (independent of the library's degree elevation)."""
    s = np.linspace(0.0, 1.0, 50)
    q = vc.q1_start + s * (vc.q1_end - vc.q1_start)
    values = vc.evaluate(q)[0]
    basis = np.array([[comb(degree, k) * x**k * (1 - x) ** (degree - k) for k in range(degree + 1)]
                      for x in s])  # fmt: skip
    return np.linalg.lstsq(basis, values, rcond=None)[0].T


def test_the_option_is_validated():
    assert GaitOptions().bezier_degree == 3
    for bad in (2, 9, 4.0, "5", True, None):
        with pytest.raises(bk.InvalidInput, match="bezier_degree") as info:
            GaitOptions(bezier_degree=bad)
        assert "3..8" in str(info.value)
    assert GaitOptions(bezier_degree=np.int64(5)).bezier_degree == 5
    assert GaitOptions(bezier_degree=8).bezier_degree == 8
    assert GaitOptions().bezier_chain is True
    for bad in (1, "yes", None):
        with pytest.raises(bk.InvalidInput, match="bezier_chain"):
            GaitOptions(bezier_chain=bad)


@pytest.mark.parametrize("degree", [3, *DEGREES, 7, 8])
def test_parameters_bounds_and_guess(degree):
    problem = GaitProblem(biped("revolute"), 1.0, GaitOptions(bezier_degree=degree))
    cubic = GaitProblem(biped("revolute"), 1.0)
    extra = problem.parameter_names[cubic.size :]
    assert problem.parameter_names[: cubic.size] == cubic.parameter_names
    assert extra == interior_names(degree) and len(extra) == 4 * (degree - 3)
    if degree == 5:
        assert extra == ("alpha1_2", "alpha1_3", "alpha2_2", "alpha2_3", "alpha3_2", "alpha3_3",
                         "alpha4_2", "alpha4_3")  # fmt: skip
    guess = problem.initial_guess()
    np.testing.assert_array_equal(guess[: cubic.size], cubic.initial_guess())
    np.testing.assert_array_equal(guess[cubic.size :], 0.0)  # the default start is the cubic
    lo, hi = np.array(problem.bounds())[cubic.size :].T
    assert np.all(lo == -2.0) and np.all(hi == 2.0)
    assert problem.offsets(guess).shape == (4, degree - 3)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_degree_4_bezier_on_the_cubic_reproduces_the_cubic_gait(robot):
    g = gait(robot)
    cubic = GaitProblem(biped(robot), 1.0)
    problem = GaitProblem(biped(robot), 1.0, GaitOptions(bezier_degree=4))
    p3 = np.array([g.metrics["parameters"][n] for n in cubic.parameter_names])
    p4 = lifted(problem, g.metrics["parameters"])
    nodes = g.options["output_nodes"]
    a, b = cubic.evaluate(p3, nodes), problem.evaluate(p4, nodes)
    assert b.ok and b.cost == pytest.approx(g.cost, rel=1e-10, abs=0)
    assert b.delta == pytest.approx(g.delta, rel=1e-10) and b.period == pytest.approx(g.period)
    for name, margins in a.margins.items():
        scale = constraints.group(name).scale_of(cubic)
        assert np.max(np.abs(b.margins[name] - margins)) / scale < 1e-10, name
    stored = {k: v["margin"] / v["scale"] for k, v in g.metrics["constraints"].items()}
    for name, margin in stored.items():
        spec = problem.specs[name]
        worst = b.margins[name]
        worst = worst[np.argmax(np.abs(worst))] if spec.kind == "eq" else worst.min()
        assert abs(worst / spec.scale - margin) < 1e-10, name
    # its control points are the cubic's, degree-elevated (checked by a least-squares fit)
    vc = b.virtual_constraints
    assert vc.family == "bezier" and vc.degree == 4
    np.testing.assert_allclose(vc.control_points, fitted_control_points(g.virtual_constraints, 4),
                               atol=1e-10)  # fmt: skip
    # and the oracle, which builds and sums the Bernstein polynomials its own way, agrees
    ref = reference.evaluate(problem, p4, 33)
    assert ref.cost == pytest.approx(reference.evaluate(cubic, p3, 33).cost, rel=1e-10)
    np.testing.assert_allclose(ref.control_points, vc.control_points, atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("degree", DEGREES)
def test_the_production_route_agrees_with_the_oracle(robot, degree):
    problem = GaitProblem(biped(robot), 1.0, GaitOptions(bezier_degree=degree))
    rng = np.random.default_rng(degree)
    centre = lifted(problem, gait(robot).metrics["parameters"])
    k = 4 * (degree - 3)
    for _ in range(3):
        p = centre.copy()
        p[:-k] += 0.01 * rng.standard_normal(p.size - k)
        p[-k:] = 0.05 * rng.standard_normal(k)  # off the cubic
        for nodes in (16, 25):
            ev, ref = problem.evaluate(p, nodes), reference.evaluate(problem, p, nodes)
            assert ev.ok == ref.ok and ev.reason == ref.reason
            for name in ("cost", "delta", "period"):
                assert abs(getattr(ev, name) - getattr(ref, name)) <= AGREEMENT * abs(
                    getattr(ref, name)
                ), name
            for name, margins in ev.margins.items():
                scale = constraints.group(name).scale_of(problem)
                assert np.max(np.abs(margins - ref.margins[name])) / scale <= AGREEMENT, name
            np.testing.assert_allclose(ev.theta, ref.theta, atol=1e-12)
            np.testing.assert_allclose(ev.ddtheta, ref.ddtheta, rtol=1e-9, atol=1e-8)
            np.testing.assert_allclose(ev.virtual_constraints.control_points, ref.control_points,
                                       atol=1e-12)  # fmt: skip
            # the recorded polynomials are the ones evaluated on the nodes
            np.testing.assert_allclose(ev.virtual_constraints.full(ev.theta[:, 4])[0], ev.theta,
                                       atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_optimum_over_degree_5_is_no_worse_than_the_cubic(robot):
    cubic, g5 = gait(robot), bezier_gait(robot, 5)
    assert g5.is_feasible() and g5.speed == pytest.approx(1.0, abs=1e-4)
    assert g5.cost <= cubic.cost * (1 + 1e-9)
    # the interior control points moved: the optimum is not the cubic
    offsets = [g5.metrics["parameters"][n] for n in interior_names(5)]
    assert np.max(np.abs(offsets)) > 1e-3
    # from the default start too (the cubic of the default guess)
    default = bk.optimize_gait(biped(robot), 1.0, bezier_degree=5)
    assert default.cost <= cubic.cost * (1 + 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("degree", DEGREES)
def test_bezier_gaits_pass_the_checks_of_the_cubic_gaits(robot, degree, tmp_path):
    b, g = biped(robot), bezier_gait(robot, degree)
    s = g.samples
    assert g.is_feasible() and g.virtual_constraints.degree == degree
    # the unactuated row of the equation of motion (Newton-based model)
    for i in range(0, len(s.t), 8):
        Q = b.inverse_dynamics(s.q[i], s.dq[i], s.ddq[i])
        scale = np.abs(Q).max() + 1.0
        np.testing.assert_allclose(Q, b.torque_map(s.q[i]) @ s.torque[i], atol=1e-7 * scale)
        assert abs(Q[4]) < 1e-7 * scale
    # the virtual constraints hold on the samples, with their slopes
    th, d1, _ = g.virtual_constraints.full(s.q[:, 4])
    np.testing.assert_allclose(th, s.q, atol=1e-10)
    np.testing.assert_allclose(d1[:, :4] * s.dq[:, 4:5], s.dq[:, :4], atol=1e-8)
    # periodic through the impact and the leg exchange
    hit = bk.impact(b, s.q[-1], s.dq[-1])
    np.testing.assert_allclose(hit.theta_next, s.q[0], atol=1e-10)
    np.testing.assert_allclose(hit.dtheta_next, s.dq[0], rtol=1e-7, atol=1e-8)
    assert hit.delta == pytest.approx(g.delta, rel=1e-8)
    # C_W recomputed from the samples
    energies = np.trapezoid(np.abs(s.torque * s.actuated_velocity), s.t, axis=0)
    assert energies.sum() / g.step_length == pytest.approx(g.cost, rel=3e-3)
    # every margin recomputed from the samples by the oracle
    check = g.check(b)
    assert check.ok, check.reason
    assert check.disagreement < 1e-9 and check.sample_disagreement < 1e-9
    # the gait file keeps the family and its control points exactly
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    assert loaded == g and loaded.virtual_constraints.family == "bezier"
    np.testing.assert_array_equal(
        loaded.virtual_constraints.control_points, g.virtual_constraints.control_points
    )
    # delta against the multiplier of the simulated closed loop (eqs. 28-29)
    rng = np.random.default_rng(7)
    kick = np.concatenate([np.zeros(5), 0.05 * rng.standard_normal(5)])
    res = bk.simulate(loaded, steps=6, perturbation=0.05, state_perturbation=kick, robot=b)
    assert not res.fell and res.converged
    assert abs(res.multiplier - g.delta**2) < 0.05
    assert res.max_output_error < 1e-6


def test_a_bezier_gait_replays(tmp_path):
    from bipedknee.viz.replay import page_info, playback

    b, g = biped("fourbar"), bezier_gait("fourbar", 6)
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    track = playback(loaded, b, steps=2, fps=30.0)
    assert track.duration == pytest.approx(2 * g.period)
    assert np.all(np.isfinite(track.configurations))
    assert np.all(np.diff(track.configurations[:, 0]) > 0)  # the hip advances
    page = bk.export_html(loaded, tmp_path / "g.html", robot=b, steps=2)
    assert page_info(page.read_text())["steps"] == 2


# ---------------------------------------------------------------------- the chain of degrees


@cache
def chain_gait(robot: str, degree: int) -> bk.Gait:
    """The optimum of a degree at 1.0 m/s with its default starts, the chain 3 -> ... -> degree
    among them."""
    return bk.optimize_gait(biped(robot), 1.0, bezier_degree=degree)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("degree", [3, 5, 7])
def test_an_elevated_gait_is_the_same_step(robot, degree):
    """The parameters of a gait of degree M, elevated, give the same step in the problem of every
    higher degree: the same C_W, delta and margins (the route evaluates another polynomial basis,
    so only rounding differs)."""
    low = GaitProblem(biped(robot), 1.0, GaitOptions(bezier_degree=degree))
    rng = np.random.default_rng(degree)
    p = lifted(low, gait(robot).metrics["parameters"])
    k = 4 * (degree - 3)
    if k:
        p[-k:] = 0.05 * rng.standard_normal(k)  # off the cubic
    nodes = 33
    a = low.evaluate(p, nodes)
    assert a.ok
    for higher in range(degree + 1, 9):
        high = GaitProblem(biped(robot), 1.0, GaitOptions(bezier_degree=higher))
        values = elevate_parameters(dict(zip(low.parameter_names, p)), higher)
        q = np.array([values[n] for n in high.parameter_names])
        b = high.evaluate(q, nodes)
        assert b.ok and b.virtual_constraints.degree == higher
        for name in ("cost", "delta", "period", "step_length"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-10), name
        for name, margins in a.margins.items():
            scale = constraints.group(name).scale_of(low)
            assert np.max(np.abs(b.margins[name] - margins)) / scale < 1e-10, name
        np.testing.assert_allclose(b.theta, a.theta, atol=1e-12)
        np.testing.assert_allclose(b.ddtheta, a.ddtheta, rtol=1e-9, atol=1e-8)


def check_chain(g: bk.Gait, robot: str, degree: int) -> None:
    """The chain recorded by a gait of a degree: every degree below, each no costlier than the one
    before it, the gait no costlier than the last, and the cubic the study's cubic."""
    chain = g.metrics["chain"]
    assert [c["degree"] for c in chain] == list(range(3, degree))
    costs = [c["cost"] for c in chain] + [g.cost]
    assert all(np.isfinite(costs))
    for lower, higher in zip(costs, costs[1:]):
        assert higher <= lower * (1 + 1e-9), costs
    # the chain's cubic is the cubic gait optimised on its own (same options, same starts)
    assert costs[0] == pytest.approx(gait(robot).cost, rel=1e-9)
    # the elevated start was tried beside the default one, and the winner is recorded
    tried = g.metrics["search"]["start_costs"]
    assert "elevated" in tried and "default" in tried
    assert g.metrics["start"] in ("elevated", "default", "elevated+kept")
    assert g.is_feasible() and g.virtual_constraints.degree == degree
    line = next(x for x in g.summary().splitlines() if x.startswith("chain"))
    assert f"degree 3 -> {degree}: " in line and f"{costs[-1]:.2f} J/m" in line


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_chain_never_gets_worse_up_to_degree_6(robot):
    g = chain_gait(robot, 6)
    check_chain(g, robot, 6)
    # the degrees of the chain are the gaits optimize_gait finds at each degree
    g4 = chain_gait(robot, 4)
    assert g.metrics["chain"][1]["cost"] == pytest.approx(g4.cost, rel=1e-9)
    # richer families walk cheaper at 1.0 m/s: at least 20 % below the cubic at degree 6
    assert g.cost < 0.8 * g.metrics["chain"][0]["cost"]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_the_chain_never_gets_worse_up_to_degree_8(robot, tmp_path):
    g = chain_gait(robot, 8)
    check_chain(g, robot, 8)
    check = g.check(biped(robot))
    assert check.ok, check.reason
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    assert loaded == g and loaded.metrics["chain"] == g.metrics["chain"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_degree_8_gait_passes_the_check_saves_and_loads(robot, tmp_path):
    b = biped(robot)
    g = bk.optimize_gait(b, 1.0, x0=gait(robot).metrics["parameters"], bezier_degree=8,
                         bezier_chain=False)  # fmt: skip
    assert g.is_feasible() and g.virtual_constraints.degree == 8 and "chain" not in g.metrics
    assert g.virtual_constraints.control_points.shape == (4, 9)
    assert g.cost < 0.8 * gait(robot).cost
    check = g.check(b)
    assert check.ok, check.reason
    assert check.disagreement < 1e-8 and check.sample_disagreement < 1e-8
    # the samples follow the recorded polynomials, with their slopes
    th, d1, _ = g.virtual_constraints.full(g.samples.q[:, 4])
    np.testing.assert_allclose(th, g.samples.q, atol=1e-10)
    np.testing.assert_allclose(d1[:, :4] * g.samples.dq[:, 4:5], g.samples.dq[:, :4], atol=1e-8)
    path = g.save(tmp_path / "g8.json")
    loaded = bk.Gait.load(path)
    assert loaded == g and loaded.virtual_constraints.degree == 8
    np.testing.assert_array_equal(
        loaded.virtual_constraints.control_points, g.virtual_constraints.control_points
    )
    assert loaded.check(b).ok
    # a degree beyond the bound is refused when read
    import json

    data = json.loads(path.read_text())
    data["virtual_constraints"]["degree"] = 9
    with pytest.raises(bk.GaitFileError, match="degree"):
        bk.Gait.from_dict(data)


def test_the_chain_keeps_the_elevated_gait_where_the_search_ends_costlier(monkeypatch):
    """Where SLSQP leaves every start of degree 5 for a costlier point, the gait of degree 4,
    elevated, is the gait of degree 5 ("elevated+kept"): the chain's promise holds whatever the
    optimiser does."""
    real = search_module._minimize

    def spoiled(problem, x0, method, max_iterations):
        result = real(problem, x0, method, max_iterations)
        if problem.degree == 5:  # end at the start, shifted off the optimum
            result.x = np.asarray(x0, dtype=float) + 0.02
            result.status, result.success = 8, False
        return result

    monkeypatch.setattr(search_module, "_minimize", spoiled)
    g = bk.optimize_gait(biped("revolute"), 1.0, bezier_degree=5)
    assert g.metrics["start"] == "elevated+kept"
    assert [c["degree"] for c in g.metrics["chain"]] == [3, 4]
    assert g.cost == pytest.approx(g.metrics["chain"][-1]["cost"], rel=1e-9)
    assert g.is_feasible() and g.virtual_constraints.degree == 5
    assert g.check(biped("revolute")).ok
    # and without the chain there is nothing to keep
    with pytest.raises(bk.GaitNotFound):
        bk.optimize_gait(biped("revolute"), 1.0, bezier_degree=5, bezier_chain=False)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_lower_degree_gait_starts_a_higher_degree_on_its_own_path(robot, monkeypatch):
    """``x0`` by name from a gait of a lower degree: its offsets are elevated exactly, so the
    start is that gait (the same C_W), not a gait whose offsets were read into other control
    points."""
    g5 = bezier_gait(robot, 5)
    seen = {}
    real = solve_module.solve_problem

    def spy(problem, x0=None, **kwargs):
        seen["problem"], seen["x0"] = problem, x0
        return real(problem, x0, **kwargs)

    monkeypatch.setattr(solve_module, "solve_problem", spy)
    g7 = bk.optimize_gait(biped(robot), 1.0, x0=g5.metrics["parameters"], bezier_degree=7,
                          bezier_chain=False)  # fmt: skip
    start = seen["problem"].evaluate(seen["x0"], g5.options["output_nodes"])
    assert start.ok and start.cost == pytest.approx(g5.cost, rel=1e-10)
    np.testing.assert_allclose(start.theta, g5.samples.q, atol=1e-10)
    assert g7.metrics["search"]["start_costs"]["warm"] is not None
    with pytest.raises(bk.InvalidInput, match="x0"):
        bk.optimize_gait(biped(robot), 1.0, x0={**g5.metrics["parameters"], "alpha1_2": "a"},
                         bezier_degree=7, bezier_chain=False)  # fmt: skip


def test_a_thread_keeps_the_degrees_below_of_its_chains():
    """The degrees below of a chain are solved once per robot object, speed, options and start:
    the same call again reuses them (the same gaits, the same recorded solve times); another
    robot object or other options solve them again."""
    b = biped("revolute")
    first = bk.optimize_gait(b, 0.95, bezier_degree=5)
    again = bk.optimize_gait(b, 0.95, bezier_degree=5)
    assert again.metrics["chain"] == first.metrics["chain"]  # wall times included
    assert again.cost == first.cost
    other = bk.optimize_gait(bk.load_biped("revolute"), 0.95, bezier_degree=5)
    np.testing.assert_allclose(  # a solve is deterministic
        [c["cost"] for c in other.metrics["chain"]] + [other.cost],
        [c["cost"] for c in first.metrics["chain"]] + [first.cost],
        rtol=1e-12,
    )
    assert [c["wall_time"] for c in other.metrics["chain"]] != [
        c["wall_time"] for c in first.metrics["chain"]
    ]
    tighter = bk.optimize_gait(b, 0.95, bezier_degree=5, clearance=0.035)
    assert tighter.metrics["chain"][0]["cost"] != first.metrics["chain"][0]["cost"]


@pytest.mark.slow
def test_the_chain_runs_in_the_study_beside_the_warm_starts(tmp_path):
    from bipedknee.study.runner import read_table, run_study

    run_study(free_limit=False, out=tmp_path, robots=("revolute",), speeds=(0.9, 1.0, 1.1), workers=1,
              probe=False, restarts=0, sweeps=False, progress=False, bezier_degree=5)  # fmt: skip
    rows = read_table(tmp_path)
    assert [r["status"] for r in rows] == ["ok"] * 3
    warm = 0
    for row in rows:
        g = bk.Gait.load(tmp_path / row["gait_file"])
        assert g.virtual_constraints.degree == 5 and row["start"] == g.metrics["start"]
        tried = g.metrics["search"]["start_costs"]
        assert "elevated" in tried
        warm += "warm" in tried  # the neighbour's gait still starts the next speed
        costs = [c["cost"] for c in g.metrics["chain"]] + [g.cost]
        assert all(b <= a * (1 + 1e-9) for a, b in zip(costs, costs[1:])), costs
    assert warm >= 1  # the chains of speeds start next to the middle and walk outwards
