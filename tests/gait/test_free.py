"""The free-trajectory gait: the collocation problem, its exact derivatives, and
the solved gait against the virtual-constraint bound, its integrated motion and the file format."""

from __future__ import annotations

import json
from functools import cache

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.exceptions import GaitFileError, InvalidInput
from bipedknee.gait import collocation, free
from bipedknee.gait.options import GaitOptions

ROBOTS = ["revolute", "fourbar"]

#: Largest miss of the per-interval integration at the next mesh point of the kept solve, for
#: Theta [rad] and dTheta [rad/s] (measured at 1.0 m/s from the degree-8 gait, refined to 80
#: intervals: 3.7e-7 rad and 9.8e-6 rad/s on the revolute robot, 1.9e-7 rad and 4.2e-6 rad/s on the
#: four-bar; 20 intervals miss by 2-6e-5 rad and 0.5-1.4e-3 rad/s; Hermite-Simpson's error is of
#: fourth order in h).
STATE_MISS = (2e-4, 1e-2)

#: Largest relative difference of the integrated and the collocated C_W of the kept solve
#: (``free_cost_tolerance``; measured 0.004 % and 0.007 % on 80 intervals).
COST_MISS = 0.005


def problem(robot: str, intervals: int, **options) -> collocation.FreeGaitProblem:
    opts = GaitOptions(family="free", free_intervals=intervals, **options)
    return collocation.FreeGaitProblem(biped(robot), 1.0, opts)


@cache
def free_gait(robot: str) -> bk.Gait:
    """The free gait at 1.0 m/s started from the best virtual-constraint gait, degree 8 (the end of
    the chain of exact degree elevations), with the default continuation and refinement."""
    return bk.optimize_gait(biped(robot), 1.0, family="free", bezier_degree=8)


# --------------------------------------------------------------------------- the problem
def test_simpson_weights_integrate_cubics_exactly():
    mesh = collocation.make_mesh(7)
    np.testing.assert_allclose(mesh.weights.sum(), 1.0, rtol=1e-14)
    t = mesh.fractions
    np.testing.assert_allclose(mesh.weights @ (4 * t**3 - t**2 + 2), 1 - 1 / 3 + 2, rtol=1e-13)


@pytest.mark.parametrize("robot", ROBOTS)
def test_nlp_jacobian_and_gradient_match_central_differences(robot):
    """The sparse Jacobian (analytical dynamics and impact derivatives, chain rule) against
    central differences of the rows, column by column, at the cubic gait's motion."""
    p = problem(robot, 4, torque_rate_weight=1e-4)
    z = free.initial_guess(p, gait(robot))
    J = p.sparse_jacobian(z).toarray()
    rng = np.random.default_rng(0)
    columns = np.concatenate([rng.choice(p.n - 1, 60, replace=False), [p.n - 1]])
    step = 1e-6
    for c in columns:
        e = np.zeros(p.n)
        e[c] = step
        numeric = (p.constraints(z + e) - p.constraints(z - e)) / (2 * step)
        np.testing.assert_allclose(
            J[:, c], numeric, rtol=0, atol=1e-6 * (1 + np.abs(numeric).max())
        )
        grad = (p.objective(z + e) - p.objective(z - e)) / (2 * step)
        np.testing.assert_allclose(p.gradient(z)[c], grad, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("robot", ROBOTS)
def test_cubic_gait_defects_shrink_with_the_schemes_order(robot):
    """The cubic gait is a motion of the robot: on the collocation mesh its defects are the
    scheme's error. From 20 to 40 intervals the Simpson rows fall as h^4 (16-fold, measured 16-17;
    asked 12) and the Hermite midpoint rows as h^3 (8-fold, measured 9-10; asked 6), while the
    boundary rows (periodicity through the impact, landing on the ground) hold at any mesh."""
    simpson, hermite = [], []
    for n in (20, 40):
        p = problem(robot, n)
        g = p.constraints(free.initial_guess(p, gait(robot)))
        rows = p.rows
        simpson.append(np.abs(g[slice(*rows["simpson"][:2])]).max())
        hermite.append(np.abs(g[slice(*rows["hermite"][:2])]).max())
        for name in ("periodic_theta", "periodic_rate", "landing_height"):
            np.testing.assert_allclose(g[slice(*rows[name][:2])], 0.0, atol=1e-6)
    assert simpson[0] / simpson[1] > 12.0, simpson
    assert hermite[0] / hermite[1] > 6.0, hermite


def test_free_problem_refuses_max_delta_and_bad_options():
    with pytest.raises(InvalidInput, match="max_delta"):
        problem("revolute", 4, max_delta=0.9)
    with pytest.raises(InvalidInput, match="family"):
        GaitOptions(family="hzd")
    with pytest.raises(InvalidInput, match="free_intervals"):
        GaitOptions(free_intervals=10**6)
    with pytest.raises(InvalidInput, match="torque_rate_weight"):
        GaitOptions(torque_rate_weight=float("nan"))
    p = problem("revolute", 4)
    with pytest.raises(InvalidInput, match="finite"):
        p.constraints(np.full(p.n, np.nan))


@pytest.mark.parametrize("robot", ROBOTS)
def test_refined_guess_reproduces_the_schemes_interpolants(robot):
    """Doubling the mesh interpolates each interval by the scheme's own interpolants, so a motion
    whose state is one cubic in time and whose torques are one quadratic is carried over exactly
    (to rounding): states, torques and the power bounds |Gamma omega| at the new points."""
    from helpers import random_theta

    rng = np.random.default_rng(3)
    coarse, fine = problem(robot, 4), problem(robot, 8)
    T = 0.6
    theta0 = random_theta(rng)
    A, B, C = (rng.uniform(-0.1, 0.1, 5) for _ in range(3))
    G0, G1, G2 = (rng.uniform(-20, 20, 4) for _ in range(3))

    def motion(t):
        t = t[:, None]
        theta = theta0 + A * t + B * t**2 + C * t**3
        dtheta = A + 2 * B * t + 3 * C * t**2
        return theta, dtheta, G0 + G1 * t + G2 * t**2

    th, dth, gam = motion(coarse.mesh.fractions * T)
    z = coarse.pack(th, dth, gam, np.zeros((coarse.mesh.points, 4)), T)
    u = fine.unpack(free.refined_guess(coarse, z, fine))
    th, dth, gam = motion(fine.mesh.fractions * T)
    np.testing.assert_allclose(u["theta"], th, rtol=0, atol=1e-13)
    np.testing.assert_allclose(u["dtheta"], dth, rtol=0, atol=1e-13)
    np.testing.assert_allclose(u["torque"], gam, rtol=0, atol=1e-12)
    omega = np.array([biped(robot).state(a, b).actuated_velocity for a, b in zip(th, dth)])
    np.testing.assert_allclose(u["power"], np.abs(gam * omega), rtol=1e-10, atol=1e-12)
    assert u["period"] == T
    with pytest.raises(InvalidInput, match="8 intervals"):
        free.refined_guess(coarse, z, problem(robot, 6))


def test_a_solve_is_rejected_when_its_integration_misses():
    """The check that keeps a solve: IPOPT's status, the rows, and the per-interval integration
    against the options' tolerances (each named in the reason)."""
    p = problem("revolute", 4)
    solution = free.FreeSolution(np.zeros(p.n), 30.0, 30.0, 0.0, 0, "ok", 10, 1.0)
    margins = {"friction": 0.1, "clearance": 0.1}

    def check(miss=(1e-5, 1e-4), integrated=30.0, **changes):
        return free.IntervalCheck(miss, np.zeros((4, 2)), integrated, 30.0, np.zeros(1),
                                  np.zeros((1, 5)), np.zeros((1, 5)), np.zeros((1, 4)),
                                  {**margins, **changes})  # fmt: skip

    assert free.rejection(p, solution, check()) == ""
    assert "free_theta_tolerance" in free.rejection(p, solution, check(miss=(2e-3, 0.0)))
    assert "free_rate_tolerance" in free.rejection(p, solution, check(miss=(0.0, 0.05)))
    # 1 % between the integrated and the collocated C_W: the quadrature was gamed
    assert "free_cost_tolerance" in free.rejection(p, solution, check(integrated=30.3))
    assert "clearance" in free.rejection(p, solution, check(clearance=-0.01))
    failed = free.FreeSolution(np.zeros(p.n), 30.0, 30.0, 0.0, -1, "Maximum iterations", 10, 1.0)
    assert "IPOPT" in free.rejection(p, failed, check())


class _StubProblem:
    """The part of a FreeGaitProblem that ``run_free`` reads: its options and its mesh."""

    def __init__(self, biped, speed, options):
        self.options = options
        self.mesh = type("Mesh", (), {"intervals": options.free_intervals})()


#: The stub's integrated C_W [J/m] of a weight before its mesh error: the weight lowers it by
#: 8 %, 4 % and then 0.08 % (below free_refine_tolerance) a decade.
_BASE = {1e-5: 30.0, 1e-6: 27.5, 1e-7: 26.5, 1e-8: 26.48}


def _stub_costs(intervals: int, rho: float) -> tuple[float, float]:
    """(integrated, collocated) C_W of the stub: a mesh error 2 % (20 / N)^4 of the base, and
    below 1e-6 on 20 intervals the quadrature gamed (collocated 5 % below the integrated)."""
    integrated = _BASE[rho] * (1 + 0.02 * (20 / intervals) ** 4)
    gamed = intervals == 20 and rho < 1e-6
    return integrated, integrated * (0.95 if gamed else 1.0)


@pytest.fixture
def stub_solves(monkeypatch):
    """``run_free`` on a stub of the solver and of the check: each solve's C_W is a function
    of its mesh and weight (:func:`_stub_costs`), so the order of the stages is the only thing
    under test (and it takes no IPOPT solve)."""
    rho_of = {}

    def solve(problem, z0, ipopt_options=None, **_):
        o = problem.options
        rho = min(_BASE, key=lambda r: abs(np.log(r / o.torque_rate_weight)))
        rho_of[id(problem)] = rho
        integrated, collocated = _stub_costs(o.free_intervals, rho)
        z = np.array([o.free_intervals, rho, integrated])
        return free.FreeSolution(z, collocated, collocated, 0.0, 0, "ok", 1, 0.0)

    def integrate(problem, z):
        integrated, collocated = _stub_costs(int(z[0]), float(z[1]))
        return free.IntervalCheck((1e-6, 1e-5), np.zeros((int(z[0]), 2)), integrated, collocated,
                                  np.zeros(1), np.zeros((1, 5)), np.zeros((1, 5)),
                                  np.zeros((1, 4)), {"clearance": 0.1})  # fmt: skip

    monkeypatch.setattr(free, "FreeGaitProblem", _StubProblem)
    monkeypatch.setattr(free, "initial_guess", lambda problem, warm: None)
    monkeypatch.setattr(free, "refined_guess", lambda coarse, z, fine: z)
    monkeypatch.setattr(free, "solve_free_problem", solve)
    monkeypatch.setattr(free, "integrate_intervals", integrate)


def _sequence(run):
    """(phase, intervals, weight to 3 digits, kept) of each stage (the weights are divided by
    ten, not exact decades)."""
    return [(s.phase, s.intervals, float(f"{s.torque_rate_weight:.3g}"), s.kept)
            for s in run.stages]  # fmt: skip


def test_weight_is_lowered_again_after_each_refinement(stub_solves):
    """The weight refused on 20 intervals (the stub's quadrature gamed there: 5 % between the
    integrated and the collocated C_W) is tried again on 40 and kept; the refinement to 80
    changes C_W by 0.12 %, more than free_refine_tolerance, and the next doubling would pass
    free_max_intervals: the stop says so. The order before (free_alternate=False) stays at 1e-6
    for a reason of the mesh."""
    opts = GaitOptions(family="free")
    run = free.run_free(None, 1.0, opts, warm=None)
    assert _sequence(run) == [
        ("first", 20, 1e-5, True),
        ("weight", 20, 1e-6, True),
        ("weight", 20, 1e-7, False),  # gamed on 20 intervals
        ("mesh", 40, 1e-6, True),
        ("weight", 40, 1e-7, True),  # the same weight passes on 40
        ("weight", 40, 1e-8, True),  # 0.08 % lower: converged in the weight
        ("mesh", 80, 1e-8, True),
    ]
    assert "free_cost_tolerance" in run.stages[2].reason
    assert run.problem.mesh.intervals == 80
    np.testing.assert_allclose(run.problem.options.torque_rate_weight, 1e-8, rtol=1e-12)
    expected = _stub_costs(80, 1e-8)[0]
    np.testing.assert_allclose(run.check.integrated_cost, expected, rtol=1e-12)
    stop = run.stop
    assert (stop.criterion, stop.weight) == ("max_intervals", "min_weight")
    np.testing.assert_allclose(stop.mesh_change, 1 - _stub_costs(80, 1e-8)[0]
                               / _stub_costs(40, 1e-8)[0], rtol=1e-12)  # fmt: skip
    assert stop.mesh_change > opts.free_refine_tolerance and stop.weight_change == 0.0
    assert "free_max_intervals" in stop.detail and "80 intervals" in stop.detail

    before = free.run_free(None, 1.0, opts.with_changes(free_alternate=False), warm=None)
    assert _sequence(before) == [
        ("first", 20, 1e-5, True),
        ("weight", 20, 1e-6, True),
        ("weight", 20, 1e-7, False),
        ("mesh", 40, 1e-6, True),
        ("mesh", 80, 1e-6, True),
    ]
    assert (before.stop.criterion, before.stop.weight) == ("max_intervals", "refused")
    assert "1e-07 refused" in before.stop.detail
    assert before.check.integrated_cost > run.check.integrated_cost * 1.03


def test_continuation_stops_when_neither_weight_nor_mesh_changes_cost(stub_solves):
    """With room for 160 intervals, the doubling from 80 changes C_W by 0.007 % and no lower
    weight is left: converged, and the stop record carries both changes. A refused doubling,
    and no refinement at all, are recorded as such."""
    opts = GaitOptions(family="free", free_max_intervals=160)
    run = free.run_free(None, 1.0, opts, warm=None)
    assert _sequence(run)[-2:] == [("mesh", 80, 1e-8, True), ("mesh", 160, 1e-8, True)]
    stop = run.stop
    assert (stop.criterion, stop.weight, stop.weight_change) == ("converged", "min_weight", 0.0)
    np.testing.assert_allclose(stop.mesh_change, 1 - _stub_costs(160, 1e-8)[0]
                               / _stub_costs(80, 1e-8)[0], rtol=1e-12)  # fmt: skip
    assert stop.mesh_change <= opts.free_refine_tolerance
    json.dumps(stop.to_dict())
    json.dumps([s.to_dict() for s in run.stages])

    # the torque-rate weights stop at 1e-6 and the mesh is left as it is
    fixed = free.run_free(None, 1.0, opts.with_changes(free_refine=False), warm=None)
    assert [s.intervals for s in fixed.stages] == [20, 20, 20]
    assert (fixed.stop.criterion, fixed.stop.weight) == ("no_refinement", "refused")
    assert np.isnan(fixed.stop.mesh_change)

    plain = free.run_free(None, 1.0, opts.with_changes(free_weight_continuation=False), warm=None)
    assert {s.torque_rate_weight for s in plain.stages} == {1e-5}
    assert plain.stop.weight == "off" and plain.stop.criterion == "converged"
    assert [s.intervals for s in plain.stages] == [20, 40, 80, 160]


def test_free_options_are_checked():
    for name, bad in (("free_cost_tolerance", 0.0), ("free_theta_tolerance", -1.0),
                      ("free_rate_tolerance", float("inf")), ("free_refine_tolerance", "x"),
                      ("free_min_torque_rate_weight", -1e-9), ("free_refine", 1),
                      ("free_weight_continuation", "yes"), ("free_alternate", 0),
                      ("free_max_intervals", 10**6)):  # fmt: skip
        with pytest.raises(InvalidInput, match=name):
            GaitOptions(**{name: bad})


def test_dropped_groups_are_exactly_the_virtual_constraint_ones():
    from bipedknee.gait.constraints import NAMES

    assert set(collocation.KEPT) | set(collocation.DROPPED) == set(NAMES)
    assert not set(collocation.KEPT) & set(collocation.DROPPED)


# --------------------------------------------------------------------------- the solved gait
@pytest.mark.slow  # a free gait takes minutes a robot on 2 shared cores
@pytest.mark.parametrize("robot", ROBOTS)
def test_free_gait_costs_no_more_than_the_best_bezier_gait_and_passes_its_check(robot):
    """Every virtual-constraint gait is a feasible point of the free problem, so the free gait
    started from the degree-8 optimum costs at most its C_W: the integrated and the collocated
    C_W alike, against the degree-8 gait optimised here independently."""
    g = free_gait(robot)
    bezier = bk.optimize_gait(biped(robot), 1.0, bezier_degree=8)
    record = g.metrics["free_trajectory"]
    assert g.family == "free" and g.delta is None and g.virtual_constraints is None
    assert record["warm_start_family"] == bezier.family
    np.testing.assert_allclose(record["warm_start_cost"], bezier.cost, rtol=1e-9)
    assert g.cost <= bezier.cost and record["collocated_cost"] <= bezier.cost
    np.testing.assert_allclose(g.speed, 1.0, rtol=1e-6)
    assert g.is_feasible(g.options["feasibility_tolerance"])
    check = g.check(biped(robot))
    assert check.ok, check.reason


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_free_gait_records_its_continuation_and_mesh_history(robot):
    """The stages: the first solve at ``torque_rate_weight``, the weight divided by 10 at each
    further kept one on the same mesh, the mesh doubled at the kept weight, a lower weight tried
    again on each refined mesh, and the gait is the last kept stage; every kept stage's
    integrated C_W within ``free_cost_tolerance`` of its collocated one and non-increasing along
    each mesh's continuation. The stop record agrees with the stages: converged means the last
    doubling changed the integrated C_W by at most ``free_refine_tolerance``."""
    g = free_gait(robot)
    opt = GaitOptions.from_kwargs(**g.options)
    record = g.metrics["free_trajectory"]
    stages, stop = record["stages"], record["stop"]
    assert record["hessian"] == opt.free_hessian == "exact"
    assert stages[0]["kept"] and stages[0]["intervals"] == opt.free_intervals
    assert stages[0]["phase"] == "first"
    assert stages[0]["torque_rate_weight"] == opt.torque_rate_weight
    kept = [s for s in stages if s["kept"]]
    assert (kept[-1]["intervals"], kept[-1]["torque_rate_weight"]) == (
        record["intervals"], record["torque_rate_weight"])  # fmt: skip
    # the gait's C_W is the kept stage's integration redone: the same to the four-bar's loop
    # closure, solved iteratively from the last evaluated state (1.5e-9 apart measured)
    assert kept[-1]["integrated_cost"] == pytest.approx(g.cost, rel=1e-8)
    for s in kept:
        gap = abs(s["integrated_cost"] - s["collocated_cost"]) / s["collocated_cost"]
        assert gap <= opt.free_cost_tolerance
    for before, after in zip(kept, kept[1:]):
        if after["phase"] == "weight":  # the continuation, on the same mesh
            assert after["intervals"] == before["intervals"]
            assert after["torque_rate_weight"] == pytest.approx(before["torque_rate_weight"] / 10)
            assert after["integrated_cost"] <= before["integrated_cost"]
        else:  # the refinement, at the same weight
            assert after["phase"] == "mesh"
            assert after["intervals"] == 2 * before["intervals"]
            assert after["torque_rate_weight"] == before["torque_rate_weight"]
    for s, following in zip(stages, stages[1:]):
        assert s["kept"] == (s["reason"] == "")
        low = s["torque_rate_weight"] / 10 < opt.free_min_torque_rate_weight
        if s["phase"] == "mesh" and s["kept"] and not low:  # the weight tried again
            assert following["phase"] == "weight" and following["intervals"] == s["intervals"]
    assert stop["criterion"] in free.STOP_CRITERIA and stop["weight"] in free.WEIGHT_ENDS
    meshes = [s for s in kept if s["phase"] == "mesh"]
    if stop["criterion"] == "converged":
        last = meshes[-1]
        before = kept[kept.index(last) - 1]
        change = abs(last["integrated_cost"] - before["integrated_cost"])
        assert change <= opt.free_refine_tolerance * before["integrated_cost"]
        np.testing.assert_allclose(stop["mesh_change"], change / before["integrated_cost"],
                                   rtol=1e-9)  # fmt: skip
    elif stop["criterion"] == "max_intervals":
        assert 2 * record["intervals"] > opt.free_max_intervals
    else:
        assert stop["criterion"] == "mesh_refused" and not stages[-1]["kept"]


@pytest.mark.slow  # a free gait takes 1-4 minutes a robot on 2 shared cores
@pytest.mark.parametrize("robot", ROBOTS)
def test_integrated_motion_matches_the_collocation(robot):
    """Each interval integrated from its mesh point with the solved torques ends at the next
    point within STATE_MISS; its C_W is the collocated one within COST_MISS; every path
    constraint holds on the integrated motion at the 161 check points."""
    g = free_gait(robot)
    record = g.metrics["free_trajectory"]
    assert record["state_miss"]["theta"] <= STATE_MISS[0]
    assert record["state_miss"]["dtheta"] <= STATE_MISS[1]
    assert abs(record["integrated_cost"] - record["collocated_cost"]) <= COST_MISS * g.cost
    assert len(g.samples.t) == g.options["check_points"] == 161
    tol = g.options["feasibility_tolerance"]
    for name in ("friction", "clearance", "joint_limits", "motor_template"):
        entry = g.metrics["constraints"][name]
        assert entry["margin"] / entry["scale"] >= -tol, name
    # the clearance recomputed here from the samples by forward kinematics
    b = biped(robot)
    feet = np.array([b.swing_foot(q)[0] for q in g.samples.q])
    floor = bk.gait.constraints.clearance_floor(feet[1:-1, 0], g.step_length, 0.03)
    assert np.min(feet[1:-1, 1] - floor) >= -tol * 0.01


@pytest.mark.slow  # a free gait takes 1-4 minutes a robot on 2 shared cores
@pytest.mark.parametrize("robot", ROBOTS)
def test_free_gait_saves_loads_and_refuses_corruption(robot, tmp_path):
    g = free_gait(robot)
    path = g.save(tmp_path / "free.json")
    back = bk.Gait.load(path)
    assert back == g and back.family == "free" and back.delta is None
    assert "free" in back.summary()
    data = json.loads(path.read_text())
    bad = json.loads(json.dumps(data))
    bad["delta"] = 0.5
    with pytest.raises(GaitFileError, match="delta"):
        bk.Gait.from_dict(bad)
    bad = json.loads(json.dumps(data))
    bad["metrics"]["free_trajectory"]["mesh"]["q"] = bad["metrics"]["free_trajectory"]["mesh"]["q"][
        :-1
    ]
    with pytest.raises(GaitFileError, match="mesh.q"):
        bk.Gait.from_dict(bad)
    bad = json.loads(json.dumps(data))
    del bad["metrics"]["free_trajectory"]
    with pytest.raises(GaitFileError, match="free_trajectory"):
        bk.Gait.from_dict(bad)
    # a tampered torque sample loads (it is a valid file) but fails the check
    bad = json.loads(json.dumps(data))
    bad["samples"]["torque"][80][1] += 1.0  # the stance hip, 1 N m at mid-step
    check = bk.Gait.from_dict(bad).check(biped(robot))
    assert not check.ok and check.reason.startswith("samples"), check.reason


@pytest.mark.slow
def test_free_gait_replays_and_simulate_refuses_its_hzd_controller(tmp_path):
    from bipedknee.viz.replay import page_info, playback

    b, g = biped("revolute"), free_gait("revolute")
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    track = playback(loaded, b, steps=2, fps=30.0)
    assert track.duration == pytest.approx(2 * g.period)
    assert np.all(np.isfinite(track.configurations))
    assert np.all(np.diff(track.configurations[:, 0]) > 0)  # the hip advances
    page = bk.export_html(loaded, tmp_path / "g.html", robot=b, steps=2)
    assert page_info(page.read_text())["steps"] == 2
    with pytest.raises(InvalidInput, match="virtual constraints"):
        bk.simulate(loaded, robot=b, controller="hzd")
