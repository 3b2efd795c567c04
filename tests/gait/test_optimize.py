"""Energy-optimal cyclic gaits (seed section IV) checked against independent computations."""

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem

ROBOTS = ["revolute", "fourbar"]


@pytest.fixture(params=ROBOTS, scope="module")
def robot_gait(request):
    return biped(request.param), gait(request.param)


def test_gait_is_feasible_and_at_the_requested_speed(robot_gait):
    _, g = robot_gait
    assert g.is_feasible()
    assert g.speed == pytest.approx(1.0, abs=1e-4)  # feasibility tolerance 1e-3 x 0.1 m/s
    assert g.speed == pytest.approx(g.step_length / g.period, rel=1e-12)
    assert g.samples.t[0] == 0.0 and g.samples.t[-1] == pytest.approx(g.period, rel=1e-9)
    assert np.all(np.diff(g.samples.t) > 0)


def test_unactuated_force_vanishes(robot_gait):
    b, g = robot_gait
    s = g.samples
    for i in range(0, len(s.t), 8):
        Q = b.inverse_dynamics(s.q[i], s.dq[i], s.ddq[i])  # Newton-based reference model
        D = b.torque_map(s.q[i])
        scale = np.abs(Q).max() + 1.0
        np.testing.assert_allclose(Q, D @ s.torque[i], atol=1e-7 * scale)
        assert abs(Q[4]) < 1e-7 * scale  # D_Gamma has no row on q1


def test_polynomials_meet_boundary_values_and_slopes(robot_gait):
    _, g = robot_gait
    vc, s = g.virtual_constraints, g.samples
    for k, q1 in ((0, vc.q1_start), (-1, vc.q1_end)):
        v, d, _ = vc.evaluate(q1)
        np.testing.assert_allclose(s.q[k][:4], v, atol=1e-10)
        np.testing.assert_allclose(s.dq[k][:4] / s.dq[k][4], d, atol=1e-9)
    assert vc.q1_start > vc.q1_end
    assert np.all(s.dq[:, 4] < 0)  # q1 decreases monotonically


def test_impact_and_leg_exchange_return_to_the_start(robot_gait):
    b, g = robot_gait
    s = g.samples
    res = bk.impact(b, s.q[-1], s.dq[-1])
    np.testing.assert_allclose(res.theta_next, s.q[0], atol=1e-10)
    np.testing.assert_allclose(res.dtheta_next, s.dq[0], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(res.impulse, g.impulse, rtol=1e-7)
    assert res.delta == pytest.approx(g.delta, rel=1e-8)
    assert res.rear_foot_lifts_off
    assert res.landing_foot_velocity == pytest.approx([0, 0], abs=1e-9)


def test_sigma_and_f_along_the_step(robot_gait):
    b, g = robot_gait
    s = g.samples
    for i in range(0, len(s.t), 10):
        sigma = b.angular_momentum(s.q[i], s.dq[i])
        assert sigma < 0
        f = sigma / s.dq[i][4]
        assert f > 0
    sigma_minus = b.angular_momentum(s.q[-1], s.dq[-1])
    assert sigma_minus == pytest.approx(g.metrics["sigma_minus"], rel=1e-7)


def test_cost_matches_an_independent_quadrature(robot_gait):
    _, g = robot_gait
    s = g.samples
    power = np.abs(s.torque * s.actuated_velocity)
    energies = np.trapezoid(power, s.t, axis=0)
    assert energies.sum() / g.step_length == pytest.approx(g.cost, rel=3e-3)
    np.testing.assert_allclose(energies, list(g.energies.values()), rtol=1e-2, atol=0.05)
    psi = np.array(list(g.psi.values()))
    assert psi.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(psi, energies / energies.sum(), atol=5e-3)


def test_actuated_velocity_is_power_consistent(robot_gait):
    b, g = robot_gait
    s = g.samples
    for i in (0, 20, 60):
        D = b.torque_map(s.q[i])
        np.testing.assert_allclose(s.actuated_velocity[i], D.T @ s.dq[i], atol=1e-8)
    if b.is_closed_loop:  # alpha differs from theta for the four-bar
        assert np.abs(s.actuated_velocity[:, 0] - s.dq[:, 0]).max() > 1e-2
    else:
        np.testing.assert_allclose(s.actuated_velocity, s.dq[:, :4], atol=1e-9)


def test_constraints_hold_on_the_samples(robot_gait):
    b, g = robot_gait
    s = g.samples
    mu = g.friction_coefficient
    R = s.ground_reaction
    assert np.all(R[:, 1] > 0)
    assert np.all(np.abs(R[:, 0]) <= mu * R[:, 1] + 1e-6)
    for i in (0, 33, 70):  # eq. (2) from the model's CoM acceleration
        np.testing.assert_allclose(b.ground_reaction(s.q[i], s.dq[i], s.ddq[i]), R[i], atol=1e-6)
    assert abs(g.impulse[0]) <= mu * g.impulse[1]
    # swing foot: on the ground at both ends, above the clearance quartic in between
    d, h = g.step_length, g.options["clearance"]
    start, _, _ = b.swing_foot(s.q[0])
    end, _, _ = b.swing_foot(s.q[-1])
    np.testing.assert_allclose(start, [-d, 0.0], atol=1e-9)
    np.testing.assert_allclose(end, [d, 0.0], atol=1e-9)
    for i in range(1, len(s.t) - 1, 4):
        (x, z), _, _ = b.swing_foot(s.q[i])
        u = (x + d) / (2 * d)
        floor = 16 * h * u**2 * (1 - u) ** 2 if 0 < u < 1 else 0.0
        assert z >= floor - 2e-5
    limits = b.joint_limits()
    assert np.all(s.q[:, 0] <= limits.upper[0] + 1e-5) and np.all(
        s.q[:, 0] >= limits.lower[0] - 1e-5
    )
    motor = bk.MotorTemplate(**g.options["motor"])
    assert np.all(np.abs(s.torque) <= motor.max_torque(s.actuated_velocity) + 0.3)


def test_delta_h_and_impulse_metrics(robot_gait):
    b, g = robot_gait
    s = g.samples
    z = [b.center_of_mass(s.q[i])[0][1] for i in range(len(s.t))]
    assert g.delta_h == pytest.approx(max(z) - min(z), abs=1e-9)
    assert g.impulse_norm == pytest.approx(np.hypot(*g.impulse))


def test_problem_is_inspectable_before_solving():
    problem = GaitProblem(biped("revolute"), 0.8, bk.GaitOptions(step_length=0.4))
    assert "step_length" not in problem.parameter_names and problem.size == 7
    info = problem.describe()
    assert set(info["constraints"]) >= {"friction", "clearance", "speed", "motor_template"}
    p0 = problem.initial_guess()
    assert problem.inequalities(p0).ndim == 1 and problem.equalities(p0).shape == (1,)
    jac = problem.inequality_jacobian(p0)
    assert jac.shape == (problem.inequalities(p0).size, problem.size)


def test_fixed_step_length():
    g = bk.optimize_gait(biped("revolute"), 0.9, step_length=0.42)
    assert g.step_length == pytest.approx(0.42, abs=1e-12)
    assert g.speed == pytest.approx(0.9, abs=1e-4)


def test_trust_constr_reaches_the_slsqp_optimum_from_a_warm_start():
    from bipedknee.gait.solve import _minimize

    g0 = gait("revolute")
    # fewer check points: trust-constr's own linear algebra grows fast with the constraints
    problem = GaitProblem(
        biped("revolute"), 1.0, bk.GaitOptions(method="trust-constr", check_points=41)
    )
    x0 = np.array(list(g0.metrics["parameters"].values()))
    result = _minimize(problem, x0, "trust-constr", 20)
    assert hasattr(result, "constr")  # SciPy's trust-constr result
    assert np.all(np.isfinite(result.x))
    # an interior-point method started on the boundary of the active constraints: its barrier
    # pushes the iterate inside, then it returns to the same optimum (measured: 0.002 %)
    assert problem.violation(result.x) < 1e-3
    assert problem.evaluate(result.x).cost == pytest.approx(g0.cost, rel=1e-3)


def test_a_run_cut_off_by_the_iteration_limit_is_repaired_and_continued(monkeypatch):
    from bipedknee.gait import search

    problem = GaitProblem(biped("revolute"), 1.0, bk.GaitOptions(max_iterations=5))
    runs, repairs = [], []
    minimize, feasibility = search._minimize, search._feasibility_phase

    def spy_minimize(pr, x0, method, max_iterations):
        result = minimize(pr, x0, method, max_iterations)
        runs.append((x0.copy(), int(result.status), int(result.nit), result.x.copy()))
        return result

    def spy_feasibility(pr, x0):
        repairs.append(x0.copy())
        return feasibility(pr, x0)

    monkeypatch.setattr(search, "_minimize", spy_minimize)
    monkeypatch.setattr(search, "_feasibility_phase", spy_feasibility)
    solution = search.solve_problem(problem)
    p, result, start = solution.parameters, solution.result, solution.start
    (_, status, nit, stopped), (x_second, _, nit_second, _) = runs[:2]
    assert status == 9 and nit == 5  # five SLSQP iterations do not reach the optimum
    # the repair starts where the first run stopped, and the second run from the repaired point
    assert any(np.array_equal(r, stopped) for r in repairs)
    assert not np.array_equal(x_second, stopped)
    assert problem.violation(x_second) <= problem.violation(stopped)
    # the continued run is the result (measured: feasible, 2.6e-4): it counts both runs' work
    assert start == "default" and problem.violation(p) <= problem.options.feasibility_tolerance
    assert result.nit == nit + nit_second == 10


def test_continued_results_count_both_runs():
    from scipy.optimize import OptimizeResult

    from bipedknee.gait.solve import _continued, _cut_off

    first = OptimizeResult(x=np.zeros(2), nit=100, nfev=120, njev=100, status=9)
    second = OptimizeResult(x=np.ones(2), nit=7, nfev=9, njev=7, status=0)
    out = _continued(first, second)
    assert (out.nit, out.nfev, out.njev, out.status) == (107, 129, 107, 0)
    assert _cut_off(first, "SLSQP") and not _cut_off(out, "SLSQP")
    assert _cut_off(OptimizeResult(status=0), "trust-constr")


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan"), "fast", None])
def test_bad_speed(speed):
    with pytest.raises(bk.InvalidInput) as info:
        bk.optimize_gait(biped("revolute"), speed)
    assert info.value.name == "speed"


def test_unknown_option():
    with pytest.raises(bk.UnknownParameter) as info:
        bk.optimize_gait(biped("revolute"), 1.0, frictoin=0.5)
    assert "friction_coefficient" in info.value.valid


def test_bad_option_value():
    with pytest.raises(bk.InvalidInput) as info:
        bk.optimize_gait(biped("revolute"), 1.0, friction_coefficient=-0.1)
    assert info.value.name == "friction_coefficient"


def test_speed_without_gait_says_so():
    with pytest.raises(bk.GaitNotFound) as info:
        bk.optimize_gait(biped("revolute"), 3.0)
    err = info.value
    assert err.speed == 3.0 and err.robot == "revolute" and err.reason
    assert err.result is not None
    assert err.best is None or not err.best.is_feasible()


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("speed", [0.4, 1.4])
def test_default_initial_guess_works_across_the_speed_range(robot, speed):
    g = bk.optimize_gait(biped(robot), speed)  # no warm start, no restarts
    assert g.is_feasible()
    assert g.metrics["start"].startswith("default")
    assert g.speed == pytest.approx(speed, abs=1e-4)


def test_fast_path_refuses_knee_angles_outside_its_map():
    from bipedknee.gait.fast_profile import FastSingleSupport

    fast = FastSingleSupport(biped("fourbar"))
    with pytest.raises(bk.AssemblyError) as info:
        fast.configuration(np.array([-2.5, 0.0, 0.0, -0.2, 0.0]))
    assert "outside the interpolated range" in str(info.value)
    x = fast.configuration(np.array([-1.2, 0.1, -0.2, -0.3, 0.1]))  # inside: exact
    np.testing.assert_allclose(
        x, biped("fourbar").configuration([-1.2, 0.1, -0.2, -0.3, 0.1]), atol=1e-10
    )


@pytest.mark.parametrize("x0", [[np.nan] * 8, [0.4] * 3, "warm"])
def test_bad_warm_start(x0):
    with pytest.raises(bk.InvalidInput) as info:
        bk.optimize_gait(biped("revolute"), 1.0, x0=x0)
    assert info.value.name == "x0"


def test_a_step_that_cannot_be_built_gives_finite_violated_margins():
    problem = GaitProblem(biped("fourbar"), 1.0)
    p = problem.initial_guess()
    names = problem.parameter_names
    p[names.index("step_length")] = 0.1
    p[names.index("theta1_end")] = 0.0
    p[names.index("theta4_end")] = -1.5  # a folded swing leg cannot reach 0.1 m ahead
    ev = problem.evaluate(p)
    assert not ev.ok and "step_length" in ev.reason
    g = problem.inequalities(p)
    assert np.all(np.isfinite(g)) and g.max() < 0
    assert problem.violation(p) > 0.5


def test_a_delta_bound_holds_and_costs_energy():
    free = gait("revolute")  # delta 0.92 without the bound
    bound = free.delta - 0.006
    g = bk.optimize_gait(biped("revolute"), 1.0, max_delta=bound)
    assert g.is_feasible()
    assert g.delta <= bound + 1e-4  # feasibility tolerance 1e-3 x scale 0.1
    assert g.metrics["constraints"]["max_delta"]["margin"] == pytest.approx(0.0, abs=1e-4)
    assert g.cost >= free.cost * (1 - 1e-4)  # a tighter problem cannot be cheaper


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_gait_by_name_is_the_gait_by_object_bit_for_bit(robot):
    """A robot named to optimize_gait is kept per thread (model.biped.shared_biped); the gait is
    the one a caller's own Biped gives, to the last bit."""
    by_name = bk.optimize_gait(robot, speed=1.0)
    again = bk.optimize_gait(robot, speed=1.0)
    by_object = bk.optimize_gait(bk.load_biped(robot), speed=1.0)
    for other in (again, by_object):
        assert other.cost == by_name.cost and other.delta == by_name.delta
        assert other.metrics["parameters"] == by_name.metrics["parameters"]
        np.testing.assert_array_equal(other.samples.torque, by_name.samples.torque)


def test_a_warm_gait_by_name_reads_no_file(tmp_path):
    """Once the robot and the kernels are warm, a gait by name opens, lists or runs nothing
    (audit events of a fresh process, which cannot be removed once added)."""
    import json
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "import bipedknee as bk\n"
        "for robot in ('revolute', 'fourbar'): bk.optimize_gait(robot, speed=1.0)\n"
        "seen = []\n"
        "events = ('open', 'os.listdir', 'os.scandir', 'subprocess.Popen', 'os.exec')\n"
        "sys.addaudithook(lambda e, a: seen.append([e, str(a)[:200]]) if e in events else None)\n"
        "for robot in ('revolute', 'fourbar'): bk.optimize_gait(robot, speed=1.0)\n"
        "print(json.dumps(seen))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []
