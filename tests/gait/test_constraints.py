"""The constraint registry: layout, thresholds, and each group's reference margins against hand
calculations."""

import numpy as np
import pytest
from _gaits import biped

from bipedknee.exceptions import InvalidInput
from bipedknee.gait import constraints as C
from bipedknee.gait.options import GaitOptions, MotorTemplate
from bipedknee.gait.problem import GaitProblem


class Problem:
    """A hand-made problem: what a group reads of one."""

    def __init__(self, **options):
        self.options = GaitOptions(**options)
        self.speed = 0.8
        self.weight = 600.0
        self.lower = np.array([-1.5, -1.2, -1.2, -1.5])
        self.upper = np.array([0.0, 1.2, 1.2, 0.0])


def record(**changes) -> C.StepQuantities:
    """A step with round numbers on m = 5 check points."""
    values = dict(
        q1_start=0.3,
        q1_end=-0.2,
        post_impact_rate=-0.4,
        f=np.array([5.0, 4.0, 3.0, 0.05, 2.0]),
        sigma_squared=np.array([100.0, 80.0, 60.0, 1e-4, 0.0]),
        ground_reaction=np.array([[10.0, 100.0], [-50.0, 100.0], [0.0, 0.0], [5, 10], [0, 600]]),
        impulse=np.array([3.0, 10.0]),
        swing_foot=np.array([[-0.4, 0.0], [-0.2, 0.02], [0.0, 0.05], [0.2, 0.01], [0.4, 0.0]]),
        step_length=0.4,
        rear_foot_velocity=np.array([0.3, 0.2]),
        landing_velocity=np.array([0.1, -0.3]),
        theta=np.tile([-0.5, 0.2, -1.3, -0.1], (5, 1)),
        torques=np.tile([100.0, -50.0, 0.0, 250.0], (5, 1)),
        actuated_velocity=np.tile([3.0, -1.5, 15.0, 0.0], (5, 1)),
        delta=-0.9,
        speed=0.85,
    )
    values.update(changes)
    return C.StepQuantities(**values)


def test_the_thirteen_groups_in_the_kernels_order():
    assert C.NAMES == (
        "step_angle", "post_impact_rate", "f_positive", "q1_rate", "friction",
        "impulse_friction", "clearance", "rear_foot_liftoff", "landing_velocity",
        "joint_limits", "motor_template", "max_delta", "speed",
    )  # fmt: skip
    assert [g.kind for g in C.GROUPS].count("eq") == 1 and C.group("speed").kind == "eq"
    # each threshold is an option of GaitOptions
    fields = set(GaitOptions.__dataclass_fields__)
    for g in C.GROUPS:
        assert set(g.thresholds) <= fields, g.name
        assert g.equation in ("", "29", "31", "32", "33", "34", "35")
        assert g.doc and g.unit
        if not g.equation:  # unnumbered: the doc says where the group comes from
            assert "this project" in g.doc or "without an equation number" in g.doc, g.name


def test_hand_calculated_margins():
    p, s = Problem(), record()
    m = C.reference_margins(s, p)
    assert set(m) == set(C.NAMES) - {"max_delta"}  # max_delta only when set
    np.testing.assert_allclose(m["step_angle"], [0.5 - 0.05])
    np.testing.assert_allclose(m["post_impact_rate"], [0.4 - 0.05])
    np.testing.assert_allclose(m["f_positive"], [4.9, 3.9, 2.9, -0.05, 1.9])
    # sigma^2 - (0.05 f)^2, f floored at 1e-3
    np.testing.assert_allclose(
        m["q1_rate"], [100 - 0.0625, 80 - 0.04, 60 - 0.0225, 1e-4 - 0.0025**2, -0.01]
    )
    np.testing.assert_allclose(m["friction"], [60.0, 20.0, 0.0, 2.0, 420.0])
    np.testing.assert_allclose(m["impulse_friction"], [7.0 - 3.0, 7.0 + 3.0])
    # quartic 16 h u^2 (1-u)^2 with u = (x + d) / 2d: u = 1/4, 1/2, 3/4 -> 9/16 h, h, 9/16 h
    h = 0.03
    np.testing.assert_allclose(m["clearance"], [0.02 - 9 / 16 * h, 0.05 - h, 0.01 - 9 / 16 * h])
    np.testing.assert_allclose(m["rear_foot_liftoff"], [0.2 - 1e-3])
    np.testing.assert_allclose(m["landing_velocity"], [0.3 - 0.05])
    # stops: centre (-0.75, 0, 0, -0.75), radius (0.75, 1.2, 1.2, 0.75)
    np.testing.assert_allclose(m["joint_limits"], np.tile([0.5, 1.0, -0.1, 0.1], 5))
    # 250 (1 - |w| / 15) - |Gamma|
    np.testing.assert_allclose(
        m["motor_template"], np.tile([250 * 0.8 - 100, 250 * 0.9 - 50, 0.0, 0.0], 5)
    )
    np.testing.assert_allclose(m["speed"], [0.05])
    bounded = Problem(max_delta=0.95)
    np.testing.assert_allclose(C.reference_margins(s, bounded)["max_delta"], [0.05])
    assert C.group("max_delta").margins(record(delta=np.inf), bounded) == -1.0


def test_thresholds_move_their_margins():
    s = record()
    base = C.reference_margins(s, Problem())
    changed = C.reference_margins(
        s,
        Problem(
            min_f_q1=0.3, min_post_impact_rate=0.1, min_liftoff_speed=0.01, friction_coefficient=0.5
        ),
    )
    np.testing.assert_allclose(changed["f_positive"], base["f_positive"] - 0.2)
    np.testing.assert_allclose(changed["post_impact_rate"], base["post_impact_rate"] - 0.05)
    np.testing.assert_allclose(changed["rear_foot_liftoff"], base["rear_foot_liftoff"] - 0.009)
    np.testing.assert_allclose(changed["friction"], [40.0, 0.0, 0.0, 0.0, 300.0])
    slow = C.reference_margins(s, Problem(motor=MotorTemplate(100.0, 10.0)))
    np.testing.assert_allclose(
        slow["motor_template"][:4], [100 * 0.7 - 100, 100 * 0.85 - 50, -50, -150]
    )


def test_scales_are_rules_of_the_problem():
    p = Problem(motor={"stall_torque": 120.0, "no_load_speed": 9.0})
    assert C.group("friction").scale_of(p) == 600.0
    assert C.group("motor_template").scale_of(p) == 120.0
    assert C.group("clearance").scale_of(p) == 0.01


def test_layout_inequalities_first_then_equalities():
    lay = C.layout(GaitOptions(), 7)
    assert lay.names[-1] == "speed" and "max_delta" not in lay.names
    sizes = C.sizes(GaitOptions(), 7)
    assert sizes["clearance"] == 5 and sizes["joint_limits"] == 28 and sizes["friction"] == 7
    assert lay.size == sum(sizes.values()) and lay.inequalities == lay.size - 1
    offsets = lay.offsets()
    assert offsets[C.NAMES.index("max_delta")] == -1
    assert offsets[C.NAMES.index("speed")] == lay.inequalities
    bounded = C.layout(GaitOptions(max_delta=0.9), 7)
    assert bounded.offsets()[C.NAMES.index("max_delta")] == bounded.inequalities - 1
    row = np.arange(lay.size, dtype=float)
    parts = lay.split(row)
    np.testing.assert_array_equal(np.concatenate([parts[n] for n in lay.names]), row)
    with pytest.raises(InvalidInput, match="constraint group"):
        C.group("frixion")


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_the_production_row_follows_the_layout(robot):
    problem = GaitProblem(biped(robot), 0.9, GaitOptions(max_delta=0.99))
    ev = problem.evaluate(problem.initial_guess())
    lay = C.layout(problem.options, problem.options.check_points)
    assert tuple(ev.margins) == lay.names
    for name, margins in ev.margins.items():
        assert margins.shape == (C.group(name).size(lay.points),), name
    scales = lay.scales(problem)
    row = np.concatenate([ev.margins[n] for n in lay.names])
    np.testing.assert_allclose(
        np.concatenate([ev.scaled_inequalities, ev.scaled_equalities]), row / scales, rtol=1e-15
    )


def test_one_definition_of_feasible():
    assert C.max_violation([0.5, -2e-3], [1e-4]) == pytest.approx(2e-3)
    assert C.max_violation([0.5], [-3e-3]) == pytest.approx(3e-3)
    assert C.max_violation([], []) == 0.0
    assert C.is_feasible([0.5, -1e-3], [1e-3], 1e-3)
    assert not C.is_feasible([0.5, -1.1e-3], [0.0], 1e-3)
    assert not C.is_feasible([0.5, np.nan], [0.0], 1e-3)
    assert not C.is_feasible([0.5], [np.inf], 1e-3)


@pytest.mark.parametrize("name", ["min_f_q1", "min_post_impact_rate", "min_liftoff_speed"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "0.1"])
def test_the_new_thresholds_are_checked(name, bad):
    with pytest.raises(InvalidInput, match=name):
        GaitOptions(**{name: bad})


def test_the_defaults_are_the_kernels_former_literals():
    """The three thresholds had been literals of the kernel (``f - 0.1``, ``- 0.05``,
    ``- 1e-3``); their defaults keep its values, so the default study is unchanged."""
    opt = GaitOptions()
    assert (opt.min_f_q1, opt.min_post_impact_rate, opt.min_liftoff_speed) == (0.1, 0.05, 1e-3)


@pytest.mark.parametrize(
    "name, group, change",
    [("min_f_q1", "f_positive", 0.2), ("min_post_impact_rate", "post_impact_rate", 0.05),
     ("min_liftoff_speed", "rear_foot_liftoff", 0.009)],
)  # fmt: skip
def test_the_production_route_reads_the_thresholds(name, group, change):
    base = GaitProblem(biped("revolute"), 0.9)
    p = base.initial_guess()
    moved = GaitProblem(
        biped("revolute"), 0.9, GaitOptions(**{name: getattr(base.options, name) + change})
    )
    np.testing.assert_allclose(
        moved.evaluate(p).margins[group], base.evaluate(p).margins[group] - change, atol=1e-12
    )
