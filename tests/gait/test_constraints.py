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


def test_every_group_is_declared_whole():
    assert C.NAMES == tuple(g.name for g in C.GROUPS) and len(set(C.NAMES)) == len(C.NAMES)
    assert [g.kind for g in C.GROUPS].count("eq") == 1 and C.group("speed").kind == "eq"
    fields = set(GaitOptions.__dataclass_fields__)
    for g in C.GROUPS:
        assert set(g.thresholds) <= fields, g.name  # each threshold is an option
        assert g.equation in ("", "29", "31", "32", "33", "34", "35")
        assert g.doc and g.unit and g.scale_reason, g.name
        if not g.equation:  # unnumbered: the doc says where the group comes from
            assert "this project" in g.doc or "without an equation number" in g.doc, g.name
        for entry in g.settings:  # an option read as it is, or a rule of the problem
            assert entry in fields if isinstance(entry, str) else isinstance(entry, C.Scalar)


def test_the_settings_are_the_groups_settings():
    declared = [e if isinstance(e, str) else e.name for g in C.GROUPS for e in g.settings]
    assert list(C.SETTINGS) == list(dict.fromkeys(declared))  # each once, in the groups' order
    p = Problem(clearance_span="0..d", max_delta=0.9, motor={"stall_torque": 120.0,
                                                              "no_load_speed": 8.0})  # fmt: skip
    values = dict(zip(C.SETTINGS, C.settings_of(p)))
    assert values["friction_coefficient"] == 0.7 and values["min_f_q1"] == 0.1
    assert values["clearance_start"] == 0.0 and values["max_delta"] == 0.9
    assert values["stall_torque"] == 120.0 and values["torque_speed_slope"] == 15.0
    assert values["speed"] == 0.8
    # the settings of a group the problem lacks are 0 (the kernel never reads them)
    values = dict(zip(C.SETTINGS, C.settings_of(Problem(motor_constraint=False))))
    assert values["max_delta"] == values["stall_torque"] == values["torque_speed_slope"] == 0.0
    assert values["clearance_start"] == -1.0


def test_a_setting_two_groups_declare_differently_is_refused():
    friction = C.group("friction")
    other = C.ConstraintGroup(
        name="other", unit="N", scale=1.0, scale_reason="-", kind="ineq", equation="",
        doc="a test group", thresholds=(), size=lambda m: 1, reference=lambda s, p: np.zeros(1),
        settings=(C.Scalar("friction_coefficient", lambda p: 0.5),),
    )  # fmt: skip
    assert C._settings_table([friction, friction]) == {
        "friction_coefficient": "friction_coefficient"
    }
    with pytest.raises(InvalidInput, match="setting friction_coefficient of other"):
        C._settings_table([friction, other])


def test_the_path_quantities_are_the_step_quantities_at_the_check_points():
    s = record()
    for name, width in C.PATH_QUANTITIES.items():
        assert getattr(s, name).shape == ((5, width) if width > 1 else (5,)), name
    others = set(C.StepQuantities.__dataclass_fields__) - set(C.PATH_QUANTITIES)
    assert all(np.ndim(getattr(s, name)) <= 1 for name in others)


def test_the_step_angle_margin_of_a_step_that_cannot_be_built():
    problem = GaitProblem(biped("revolute"), 1.0)
    p = problem.initial_guess()
    names = problem.parameter_names
    p[[names.index(n) for n in ("step_length", "theta1_end", "theta4_end")]] = [0.1, -0.05, -0.4]
    ev = problem.evaluate(p)  # a short step landing on a bent knee: q1 does not decrease
    assert ev.reason.startswith("q1 does not decrease")
    q1s, q1e = ev.theta_start[4], ev.theta_end[4]
    assert q1s <= q1e
    np.testing.assert_array_equal(ev.margins["step_angle"], [q1s - q1e - 0.05])
    assert ev.scaled_inequalities[0] == (q1s - q1e - 0.05) / 0.1


def test_hand_calculated_margins():
    p, s = Problem(), record()
    m = C.reference_margins(s, p)
    assert set(m) == {g.name for g in C.GROUPS if not g.optional} | {"motor_template"}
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


def test_a_problem_s_specs_are_its_groups_with_their_scales():
    problem = GaitProblem(biped("revolute"), 0.9, GaitOptions(motor_constraint=False))
    assert tuple(problem.specs) == tuple(g.name for g in C.groups_of(problem.options))
    assert "motor_template" not in problem.specs
    for name, spec in problem.specs.items():
        assert spec.group is C.group(name) and spec.name == name
        assert spec.scale == C.group(name).scale_of(problem)
        assert (spec.unit, spec.kind, spec.doc) == (
            spec.group.unit,
            spec.group.kind,
            spec.group.doc,
        )
    assert problem.specs["friction"].scale == problem.biped.mass * problem.biped.gravity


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
def test_thresholds_are_validated(name, bad):
    with pytest.raises(InvalidInput, match=name):
        GaitOptions(**{name: bad})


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


# ---------------------------------------------------------------------- adding a group
#: The four places of a new path-constraint group (docs/architecture.md, "Adding a constraint
#: group"): a toy group that keeps the centre of mass above ``min_com_height``, on a new path
#: quantity ``com`` (the path profile's field of that name: the oracle needs no code for it).
#: Each edit is (file, the line it follows, the lines it adds).
TOY_GROUP = (
    (  # 1. its threshold, an option
        "gait/options.py",
        "    min_liftoff_speed: float = 1e-3\n",
        "    min_com_height: float | None = None\n",
    ),
    (  # 2. its declaration, and its quantity's
        "gait/constraints.py",
        "    sigma_squared: np.ndarray = _at_points(1)\n",
        "    com: np.ndarray = _at_points(2)\n",
    ),
    (
        "gait/constraints.py",
        '        settings=(Scalar("speed", lambda p: p.speed),),\n    ),\n',
        """    ConstraintGroup(
        name="com_height", unit="m", scale=0.01, kind="ineq", equation="",
        scale_reason="a centimetre", doc="the centre of mass above min_com_height (a toy group "
        "of this project's tests)", thresholds=("min_com_height",), size=_points,
        reference=lambda s, p: np.asarray(s.com)[:, 1] - p.options.min_com_height, optional=True,
    ),
""",
    ),
    (  # 3. its compiled formula
        "gait/kernels/step.py",
        "                row[o + 4 * i + j] = stall - torque - kslope * rate\n",
        """    o = offsets[Group.COM_HEIGHT]
    if o >= 0:
        for i in range(mc):
            row[o + i] = dense[i, c0 + Dense.COM + 1] - settings[Setting.MIN_COM_HEIGHT]
""",
    ),
    (  # 4. its quantity's compiled columns
        "gait/kernels/step.py",
        "        V[i, c0 + Dense.SIGMA_SQUARED] = sc[b, i, NodeScalar.SIGMA_SQUARED]\n",
        """        for k in range(2):
            V[i, c0 + Dense.COM + k] = com[o + i, k]
""",
    ),
)

#: Run on the copy: the optimum without the toy group, the problem's rows with it, the route
#: against the oracle, then the gait optimised under a bound that binds, and its check.
TOY_SCRIPT = """
import json
import numpy as np
import bipedknee as bk
from bipedknee.gait import constraints, reference
from bipedknee.gait.problem import GaitProblem

biped = bk.load_biped("revolute")
free = bk.optimize_gait(biped, 1.0)
names = GaitProblem(biped, 1.0).parameter_names
p = np.array([free.metrics["parameters"][n] for n in names])
z = GaitProblem(biped, 1.0, bk.GaitOptions(min_com_height=0.0)).evaluate(p).margins["com_height"]
bound = float(z.min() + 0.3 * (z.max() - z.min()))
problem = GaitProblem(biped, 1.0, bk.GaitOptions(min_com_height=bound))
ev, ref = problem.evaluate(p), reference.evaluate(problem, p)
gait = bk.optimize_gait(biped, 1.0, min_com_height=bound)
check = gait.check(biped)
com = np.array([biped.center_of_mass(q)[0] for q in gait.samples.q])
print(json.dumps({
    "names": constraints.layout(problem.options, problem.options.check_points).names,
    "groups": list(constraints.NAMES), "specs": list(problem.specs),
    "rows": [len(ev.scaled_inequalities), len(GaitProblem(biped, 1.0).scaled(p).scaled_inequalities)],
    "z": z.tolist(), "bound": bound, "route": ev.margins["com_height"].tolist(),
    "oracle": ref.margins["com_height"].tolist(),
    "free_cost": free.cost, "cost": gait.cost, "feasible": gait.is_feasible(),
    "stored": gait.metrics["constraints"]["com_height"], "com_z": com[:, 1].tolist(),
    "check": [check.ok, check.reason, check.worst["com_height"], check.disagreement],
}))
"""


@pytest.mark.slow
def test_a_new_group_reaches_the_optimiser_and_the_oracle(tmp_path):
    """The toy group added in its four places of a copy of the package: the problem's rows hold
    it, the route and the oracle compute the same margins, and the optimum respects the bound
    where it binds (its CoM, recomputed from the gait's samples, touches the bound)."""
    import json
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import bipedknee

    source = Path(bipedknee.__file__).parent
    root = tmp_path / "copy"
    shutil.copytree(source, root / "bipedknee", ignore=shutil.ignore_patterns("__pycache__"))
    robots = bipedknee.model.description.robots_directory()
    if not (root / "bipedknee" / "robots").exists():
        shutil.copytree(robots, root / "robots")
    for name, anchor, lines in TOY_GROUP:
        path = root / "bipedknee" / name
        text = path.read_text()
        assert text.count(anchor) == 1, (name, anchor)  # the place the checklist names
        path.write_text(text.replace(anchor, anchor + lines))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(root), BIPEDKNEE_CACHE_DIR=str(tmp_path / "cache"))
    run = subprocess.run(
        [sys.executable, "-c", TOY_SCRIPT], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    m = GaitOptions().check_points
    # the optimiser's rows: the group after the registry's inequalities, m margins more
    assert out["groups"][-1] == "com_height" and "com_height" in out["specs"]
    assert out["names"][-2:] == ["com_height", "speed"]
    assert out["rows"][0] == out["rows"][1] + m
    # its margins: the CoM height less the bound, by the compiled route and by the oracle alike
    z, bound = np.array(out["z"]), out["bound"]
    np.testing.assert_allclose(out["route"], z - bound, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["oracle"], out["route"], rtol=0, atol=1e-8 * 0.01)
    assert 0.2 < z.min() < bound < z.max() < 1.5  # the free optimum dips below the bound
    # the optimum under the bound: feasible, the bound binds, and it costs more
    assert out["feasible"] and out["cost"] > out["free_cost"]
    tolerance = GaitOptions().feasibility_tolerance * 0.01
    assert -tolerance <= out["stored"]["margin"] <= tolerance
    com_z = np.array(out["com_z"])  # the CoM of each sample, by the model's own kinematics
    assert com_z.min() >= bound - 2 * tolerance and com_z.min() <= bound + 1e-3
    # the oracle's check of the gait reads the group too
    ok, reason, worst, disagreement = out["check"]
    assert ok, reason
    assert worst == pytest.approx(out["stored"]["margin"] / 0.01, abs=1e-6)
    assert disagreement < 1e-6
