"""The production route held to the oracle (bipedknee.gait.reference), and the oracle itself
checked where it can be checked independently."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from _gaits import biped, gait

from bipedknee.exceptions import InvalidInput
from bipedknee.gait import constraints, reference
from bipedknee.gait.options import GaitOptions
from bipedknee.gait.problem import GaitProblem
from bipedknee.model.biped import LEG_EXCHANGE
from bipedknee.model.impact import impact

ROBOTS = ["revolute", "fourbar"]

#: Largest disagreement between the production route and the oracle, relative to each
#: constraint's scale (C_W, delta and the period: relative to their values).
AGREEMENT = 1e-8


def perturbed(p0: np.ndarray, count: int, seed: int, size: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    scale = np.array([0.02, 0.03, 0.02, 0.03, 0.3, 0.3, 0.3, 0.3])[: p0.size]
    return p0 + size * scale * rng.standard_normal((count, p0.size))


def centres(robot: str, problem: GaitProblem) -> dict[str, np.ndarray]:
    optimum = gait(robot, 1.0).metrics["parameters"]
    return {
        "guess": problem.initial_guess(),
        "optimum": np.array([optimum[n] for n in problem.parameter_names]),
    }


def assert_agree(problem: GaitProblem, p: np.ndarray, nodes: int) -> dict[str, float]:
    """The production evaluation of p against the oracle's; returns the worst gap per group."""
    ev = problem.evaluate(p, nodes)
    ref = reference.evaluate(problem, p, nodes)
    assert ev.ok == ref.ok and ev.reason == ref.reason
    for name, value in (("cost", ev.cost), ("delta", ev.delta), ("period", ev.period)):
        assert abs(value - getattr(ref, name)) <= AGREEMENT * abs(value), name
    assert set(ev.margins) == set(ref.margins)
    gaps = {}
    for name, margins in ev.margins.items():
        scale = constraints.group(name).scale_of(problem)
        if not ev.ok:  # stand-ins of a step without an orbit reach 1e18: relative to themselves
            scale = np.maximum(scale, np.abs(margins))
        gaps[name] = float(np.max(np.abs(margins - ref.margins[name]) / scale))
        assert gaps[name] <= AGREEMENT, (name, gaps[name])
    return gaps


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("centre", ["guess", "optimum"])
def test_the_production_route_agrees_with_the_oracle(robot, centre):
    problem = GaitProblem(biped(robot), 1.0, GaitOptions(max_delta=0.99))
    p0 = centres(robot, problem)[centre]
    seed = ROBOTS.index(robot) + 10 * (centre == "optimum")
    P = np.vstack([p0, perturbed(p0, 3, seed=seed, size=0.5)])
    for nodes in (problem.options.nodes, problem.options.output_nodes):
        for p in P:
            assert_agree(problem, p, nodes)


@pytest.mark.parametrize("robot", ROBOTS)
def test_agreement_with_other_thresholds(robot):
    """Every threshold of the registry changed at once: both sides read the same options (the
    open choices, ``clearance_span`` and ``motor_constraint``, in the test below)."""
    changes = dict(
        friction_coefficient=0.5, clearance=0.05, min_landing_speed=0.1, min_q1_rate=0.1,
        min_step_angle=0.1, hip_range=1.0, motor={"stall_torque": 200.0, "no_load_speed": 12.0},
        max_delta=0.95, min_f_q1=0.2, min_post_impact_rate=0.1, min_liftoff_speed=0.01,
    )  # fmt: skip
    thresholds = {t for g in constraints.GROUPS for t in g.thresholds}
    assert thresholds - set(changes) == {"clearance_span", "motor_constraint"}
    options = GaitOptions(**changes, check_points=41)
    problem = GaitProblem(biped(robot), 0.8, options)
    for p in perturbed(problem.initial_guess(), 2, seed=7, size=0.5):
        assert_agree(problem, p, problem.options.nodes)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize(
    "changes",
    [{"clearance_span": "0..d"}, {"motor_constraint": False}],
    ids=["seed span", "no motor"],
)
def test_agreement_under_the_open_choices(robot, changes):
    problem = GaitProblem(biped(robot), 1.0, GaitOptions(**changes))
    p0 = centres(robot, problem)["optimum"]
    for p in np.vstack([p0, perturbed(p0, 2, seed=3, size=0.5)]):
        gaps = assert_agree(problem, p, problem.options.nodes)
    assert ("motor_template" in gaps) == problem.options.motor_constraint


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_oracle_is_periodic_through_the_impact(robot):
    problem = GaitProblem(biped(robot), 1.0)
    b = biped(robot)
    ref = reference.evaluate(problem, centres(robot, problem)["optimum"], 33)
    # the final configuration: both feet on the ground, d apart, trunk at q5
    d, knees, q5, slopes = problem.unpack(ref.parameters)
    foot = b.swing_foot(ref.theta_end)[0]
    np.testing.assert_allclose(foot, [d, 0.0], atol=1e-12)
    trunk = b.absolute_angles(b.configuration(ref.theta_end))[b.description.trunk]
    assert trunk == pytest.approx(q5, abs=1e-12)
    np.testing.assert_allclose(ref.theta[-1], ref.theta_end, atol=1e-12)
    np.testing.assert_allclose(ref.theta[0], LEG_EXCHANGE @ ref.theta_end, atol=1e-12)
    # the velocity at the start is the impact's output for the velocity at the end (eqs. 4-5)
    hit = impact(b, ref.theta_end, ref.dtheta[-1])
    np.testing.assert_allclose(ref.dtheta[0], hit.dtheta_next, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ref.impulse, hit.impulse, rtol=1e-9, atol=1e-9)
    # delta of eq. (29) from f (eq. 14) is the impact's ratio of angular momenta
    assert ref.delta == pytest.approx(ref.impact_delta, rel=1e-10)
    assert ref.delta == pytest.approx(hit.delta, rel=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_oracle_s_motion_obeys_the_dynamics(robot):
    """At every node the torques realise the motion with no force left on q1 (eq. 1), the
    reaction is m (a_G + g) (eq. 2), and the energy is the integral of |power| in time (eq. 30)."""
    problem = GaitProblem(biped(robot), 1.0)
    b = biped(robot)
    ref = reference.evaluate(problem, centres(robot, problem)["optimum"], 25)
    for i in range(0, 25, 4):
        torques, residual = b.actuator_torques(ref.theta[i], ref.dtheta[i], ref.ddtheta[i])
        np.testing.assert_allclose(ref.torques[i], torques, rtol=1e-9, atol=1e-8)
        assert abs(residual) < 1e-8
        reaction = b.ground_reaction(ref.theta[i], ref.dtheta[i], ref.ddtheta[i])
        np.testing.assert_allclose(ref.ground_reaction[i], reaction, rtol=1e-9, atol=1e-8)
        sigma = b.angular_momentum(ref.theta[i], ref.dtheta[i])
        assert sigma**2 == pytest.approx(ref.sigma_squared[i], rel=1e-9)
    # energies: |Gamma alpha_dot| integrated in time on a fine grid of the interpolant
    t = np.concatenate([[0.0], np.cumsum(np.diff(ref.q1) / ref.dtheta[1:, 4])])  # rough times
    power = np.abs(ref.torques * ref.actuated_velocity).sum(axis=1)
    rough = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))
    assert rough == pytest.approx(ref.energies.sum(), rel=0.05)
    assert ref.cost == pytest.approx(ref.energies.sum() / ref.step_length, rel=1e-14)
    assert ref.speed == pytest.approx(ref.step_length / ref.period, rel=1e-14)


def test_the_oracle_refuses_a_step_it_cannot_build():
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    with pytest.raises(InvalidInput, match="parameters"):
        reference.evaluate(problem, p[:3])
    names = problem.parameter_names
    near = p.copy()
    near[names.index("step_length")] = 0.1
    near[names.index("theta1_end")] = 0.0
    near[names.index("theta4_end")] = -1.5  # a folded swing leg cannot reach 0.1 m ahead
    assert "step_length" in problem.evaluate(near).reason
    with pytest.raises(InvalidInput, match="step_length"):
        reference.evaluate(problem, near)


# ---------------------------------------------------------------------- Gait.check
@pytest.mark.parametrize("robot", ROBOTS)
def test_an_optimised_gait_passes_its_check(robot):
    g = gait(robot, 1.0)
    check = g.check(biped(robot))
    assert check.ok, check.reason
    assert check.disagreement < 1e-9 and check.sample_disagreement < 1e-9
    assert set(check.worst) == set(g.metrics["constraints"])
    assert check.max_violation <= g.options["feasibility_tolerance"]


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_gait_with_tampered_samples_fails_its_check(robot):
    g = gait(robot, 1.0)
    torque = 2.0 * g.samples.torque  # torques the motors cannot give
    bad = dataclasses.replace(g, samples=dataclasses.replace(g.samples, torque=torque))
    check = bad.check(biped(robot))
    assert not check.ok and "torque" in check.reason
    assert check.worst["motor_template"] < check.stored["motor_template"] - 1e-3
    # a margin stored wrongly fails too, with the samples intact
    entries = {k: dict(v) for k, v in g.metrics["constraints"].items()}
    entries["friction"]["margin"] += 0.5
    lying = dataclasses.replace(g, metrics={**g.metrics, "constraints": entries})
    check = lying.check(biped(robot))
    assert not check.ok and check.worst_group == "friction" and "friction" in check.reason


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", ["cost", "delta", "step_length", "period"])
def test_a_gait_whose_numbers_are_not_its_step_s_fails_its_check(robot, name):
    """The cost (eq. 30), delta (eq. 29), d and T are recomputed by the oracle: a gait file whose
    C_W says 1 % less, samples and margins intact, fails."""
    g = gait(robot, 1.0)
    bad = dataclasses.replace(g, **{name: 0.99 * getattr(g, name)})
    check = bad.check(biped(robot))
    assert not check.ok and check.reason.startswith(f"its {name} ")
    assert "relative difference 0.01" in check.reason


def test_the_oracle_imports_no_compiled_code():
    code = (
        "import sys, bipedknee.gait.reference; "
        "print(sorted(m for m in sys.modules if m == 'numba' or '.kernels' in m))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_oracle_runs_no_compiled_code(monkeypatch):
    """With every compiled kernel of the package made to fail, the oracle still evaluates."""
    from numba.core.dispatcher import Dispatcher

    problem = GaitProblem(biped("fourbar"), 1.0)
    p = problem.initial_guess()
    expected = problem.evaluate(p)

    def refuse(*args, **kwargs):
        raise AssertionError("the oracle ran a compiled kernel")

    patched = 0
    for name, module in list(sys.modules.items()):
        if name.startswith("bipedknee"):
            for attr, value in list(vars(module).items()):
                if isinstance(value, Dispatcher):
                    monkeypatch.setattr(module, attr, refuse)
                    patched += 1
    assert patched > 10
    with pytest.raises(AssertionError, match="compiled kernel"):
        GaitProblem(biped("fourbar"), 1.1).evaluate(p)  # the production route is compiled
    ref = reference.evaluate(problem, p)
    assert ref.cost == pytest.approx(expected.cost, rel=1e-8)


def test_a_gait_s_feasibility_is_the_registry_s():
    g = gait("revolute", 1.0)
    ineq = [
        v["margin"] / v["scale"] for v in g.metrics["constraints"].values() if v["type"] == "ineq"
    ]
    eq = [v["margin"] / v["scale"] for v in g.metrics["constraints"].values() if v["type"] == "eq"]
    assert g.max_violation() == constraints.max_violation(ineq, eq)
    entries = {k: dict(v) for k, v in g.metrics["constraints"].items()}
    entries["clearance"]["margin"] = float("nan")  # a NaN margin is not feasible
    broken = dataclasses.replace(g, metrics={**g.metrics, "constraints": entries})
    assert np.isnan(broken.max_violation()) and not broken.is_feasible()
    entries["clearance"]["margin"] = -2e-3 * entries["clearance"]["scale"]
    assert dataclasses.replace(
        g, metrics={**g.metrics, "constraints": entries}
    ).max_violation() == (pytest.approx(2e-3))


def test_a_saved_gait_checks_after_loading(tmp_path):
    """What users get: a gait file read back (options as JSON, the robot rebuilt from its record),
    here with a fixed step length (one parameter fewer)."""
    import bipedknee as bk

    g = bk.optimize_gait(biped("fourbar"), 0.8, step_length=0.4)
    loaded = bk.Gait.load(g.save(tmp_path / "gait.json"))
    check = loaded.check(loaded.load_robot())
    assert "step_length" not in loaded.metrics["parameters"]
    assert check.ok, check.reason
    assert check.disagreement < 1e-9 and check.sample_disagreement < 1e-9
    with pytest.raises(InvalidInput, match="robot"):
        loaded.check("fourbar")
    with pytest.raises(InvalidInput, match="tolerance"):
        loaded.check(biped("fourbar"), tolerance=0.0)
