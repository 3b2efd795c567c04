"""The evaluation route against a snapshot of the values it gave before it became one route
(tests/gait/data/route_snapshot.npz: cost, scaled margins and full evaluations of seeded perturbed
parameter vectors of both robots, taken from the sources of commit a67cecf, where the optimiser's
fused lane and the general route of the evaluation were two).

Agreement within 1e-12 relative (to max(1, |value|)): bit for bit where the old route evaluated
the same batch; the old general route evaluated the steps of a batch with a failing step one by
one, and a matrix product over fewer columns rounds differently.
"""

from pathlib import Path

import numpy as np
import pytest
from _gaits import biped

import bipedknee as bk
from bipedknee.gait.problem import GaitProblem

SNAPSHOT = Path(__file__).parent / "data" / "route_snapshot.npz"
ROBOTS = ["revolute", "fourbar"]
SMALL = {"check_points": 41}
PROBLEMS = {
    "small": (1.0, SMALL),
    "default": (1.0, {}),
    "fixed": (0.9, {**SMALL, "step_length": 0.42, "max_delta": 0.3}),
    "cases": (1.0, SMALL),
}
FULL = ("cost", "step_length", "period", "speed", "delta", "q1_rate_end")
ARRAYS = ("theta_end", "theta_start", "post_impact_rate", "theta", "dtheta", "ddtheta", "torques",
          "actuated_velocity", "ground_reaction", "energies", "impulse", "rear_foot_velocity",
          "landing_velocity", "scaled_inequalities", "scaled_equalities")  # fmt: skip
ZERO_DYNAMICS = ("f", "phi", "sigma_squared", "dq1", "ddq1", "t")


@pytest.fixture(scope="module")
def snapshot():
    return dict(np.load(SNAPSHOT))


def assert_close(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want), err_msg=what)
    tol = 1e-12 * np.maximum(1.0, np.abs(want))
    bad = np.abs(np.where(np.isnan(want), 0.0, got - want)) > tol
    assert not bad.any(), f"{what}: {np.abs(got - want)[bad].max():.3g}"


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("case", PROBLEMS)
def test_scaled_steps_equal_the_snapshot(snapshot, robot, case):
    speed, options = PROBLEMS[case]
    problem = GaitProblem(biped(robot), speed, bk.GaitOptions(**options))
    tag = f"{robot}__{case}"
    steps = problem.scaled_batch(snapshot[f"{tag}__P"])
    assert [s.ok for s in steps] == snapshot[f"{tag}__ok"].tolist()
    assert [s.reason for s in steps] == snapshot[f"{tag}__reason"].tolist()
    assert_close([s.cost for s in steps], snapshot[f"{tag}__cost"], "cost")
    assert_close([s.scaled_inequalities for s in steps], snapshot[f"{tag}__ineq"], "ineq")
    assert_close([s.scaled_equalities for s in steps], snapshot[f"{tag}__eq"], "eq")


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("case", ["full", "casesfull"])
def test_full_evaluations_equal_the_snapshot(snapshot, robot, case):
    problem = GaitProblem(biped(robot), 1.0, bk.GaitOptions(**SMALL))
    tag = f"{robot}__{case}"
    for k, ev in enumerate(problem.evaluate_batch(snapshot[f"{tag}__P"], 81)):
        pre = f"{tag}__{k}__"
        assert (ev.ok, ev.reason) == (bool(snapshot[pre + "ok"]), str(snapshot[pre + "reason"]))
        for name in FULL:
            assert_close(getattr(ev, name), snapshot[pre + name], name)
        for name, margin in ev.margins.items():
            assert_close(margin, snapshot[pre + "margin_" + name], name)
        if pre + "theta" not in snapshot:
            assert ev.zero_dynamics is None
            continue
        for name in ARRAYS:
            assert_close(getattr(ev, name), snapshot[pre + name], name)
        for name in ZERO_DYNAMICS:
            assert_close(getattr(ev.zero_dynamics, name), snapshot[pre + "zd_" + name], name)
        coefficients = ev.virtual_constraints.coefficients
        assert_close(coefficients, snapshot[pre + "coefficients"], "coefficients")
        assert_close(ev.profile.q1_force, snapshot[pre + "profile_q1_force"], "q1_force")
