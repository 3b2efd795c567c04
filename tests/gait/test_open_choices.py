"""Options for choices the seed leaves open: the span of the clearance quartic and dropping the
motor template (the robustness run's variants)."""

import numpy as np
import pytest
from _gaits import biped

from bipedknee.cli import main
from bipedknee.exceptions import InvalidInput
from bipedknee.gait import constraints as C
from bipedknee.gait.options import GaitOptions
from bipedknee.gait.problem import GaitProblem
from bipedknee.gait.solve import optimize_gait


def test_clearance_floor_over_its_span_by_hand():
    d, h = 0.4, 0.03
    x = np.array([-0.3, -0.2, 0.0, 0.1, 0.2, 0.3, 0.4])
    # -d..d: u = (x + d) / 2d = 1/8, 1/4, 1/2, 5/8, 3/4, 7/8, 1
    u = np.array([1, 2, 4, 5, 6, 7, 8]) / 8
    np.testing.assert_allclose(C.clearance_floor(x, d, h), 16 * h * u**2 * (1 - u) ** 2)
    # 0..d (the seed's eq. 35): zero behind the stance foot, h at d/2, u = x / d in front
    v = np.array([0, 0, 0, 0.25, 0.5, 0.75, 1.0])
    seed = C.clearance_floor(x, d, h, start=0.0)
    np.testing.assert_allclose(seed, 16 * h * v**2 * (1 - v) ** 2, atol=1e-18)
    assert seed[4] == pytest.approx(h) and seed[:3].tolist() == [0.0, 0.0, 0.0]


def test_options_are_checked():
    assert GaitOptions().clearance_span == "-d..d" and GaitOptions().motor_constraint is True
    with pytest.raises(InvalidInput, match="clearance_span"):
        GaitOptions(clearance_span="0..2d")
    with pytest.raises(InvalidInput, match="motor_constraint"):
        GaitOptions(motor_constraint="no")
    assert "motor_template" not in C.layout(GaitOptions(motor_constraint=False), 7).names
    assert (
        C.layout(GaitOptions(motor_constraint=False), 7).offsets()[C.NAMES.index("motor_template")]
        == -1
    )


def test_the_kernel_reads_the_span():
    """The compiled margins under both spans, against the two quartics at the same foot
    positions: with h = 0 the margin is the foot height z, so each floor is z minus its margin;
    the default floor 16 h w^2 gives w = u (1 - u), hence the seed's v = x / d = 2u - 1 = +-sqrt(1 - 4w)."""
    robot, h = biped("revolute"), 0.03
    p = GaitProblem(robot, 1.0).initial_guess()

    def margins(**options):
        problem = GaitProblem(robot, 1.0, GaitOptions(**options))
        return problem.evaluate(p).margins["clearance"]

    z = margins(clearance=0.0)
    default = z - margins()
    seed = z - margins(clearance_span="0..d")
    w = np.sqrt(default / (16 * h))
    assert (default > 0).all() and (w <= 0.25 + 1e-12).all()
    v = np.sqrt(np.clip(1 - 4 * w, 0, None))
    front = seed > 0  # the foot ahead of the stance foot: v > 0
    assert 5 < front.sum() < len(seed) - 5  # both halves of the swing are checked
    np.testing.assert_allclose(
        seed[front], 16 * h * v[front] ** 2 * (1 - v[front]) ** 2, atol=1e-12
    )
    assert (seed[~front] == 0).all()


def test_without_the_motor_template():
    robot = biped("revolute")
    free = GaitProblem(robot, 1.0, GaitOptions(motor_constraint=False))
    assert "motor_template" not in free.specs
    assert "motor_template" not in free.evaluate(free.initial_guess()).margins
    base = optimize_gait(robot, 1.0)
    relaxed = optimize_gait(robot, 1.0, motor_constraint=False, x0=base.metrics["parameters"])
    assert relaxed.cost <= base.cost * (1 + 1e-6)  # the default optimum is feasible here
    # without the constraint the template is only a yardstick: a tiny one changes nothing
    tiny = optimize_gait(
        robot,
        1.0,
        motor_constraint=False,
        motor={"stall_torque": 5.0, "no_load_speed": 1.0},
        x0=base.metrics["parameters"],
    )
    assert tiny.cost == pytest.approx(relaxed.cost, rel=1e-12)
    assert tiny.is_feasible()


def test_command_line_options(capsys):
    args = ["optimize", "--robot", "revolute", "--speed", "1.0", "--option"]
    assert main([*args, "motor_constraint=false", "clearance_span=0..d"]) == 0
    assert "C_W" in capsys.readouterr().out
    assert main([*args, "motor_constraint=maybe"]) == 2
    assert "true or false" in capsys.readouterr().err
