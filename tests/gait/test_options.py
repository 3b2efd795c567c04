"""The gait options (:mod:`bipedknee.gait.options`): every value checked and named when bad, the
bounds on sizes inclusive, the motor template by hand, the options as JSON-ready data."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import bipedknee as bk
from bipedknee.gait import options as gait_options
from bipedknee.gait.options import GaitOptions, MotorTemplate

#: The options that must be finite and strictly positive.
POSITIVE = (
    "friction_coefficient",
    "hip_range",
    "min_landing_speed",
    "min_q1_rate",
    "min_step_angle",
    "min_f_q1",
    "min_post_impact_rate",
    "min_liftoff_speed",
    "tolerance",
    "feasibility_tolerance",
)


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan"), float("inf"), "0.7", None])
def test_a_positive_option_refuses_what_is_not_positive_by_name(name, bad):
    with pytest.raises(bk.InvalidInput) as info:
        GaitOptions(**{name: bad})
    assert info.value.name == name


@pytest.mark.parametrize(
    "options", [{"restart_tolerance": -0.1}, {"restart_tolerance": True}, {"check_points": 3}]
)
def test_bad_solver_options(options):
    with pytest.raises(bk.InvalidInput) as info:
        GaitOptions(**options)
    assert info.value.name == next(iter(options))


@pytest.mark.parametrize(
    ("name", "low", "constant"),
    [
        ("nodes", 5, "MAX_NODES"),
        ("output_nodes", 5, "MAX_OUTPUT_NODES"),
        ("check_points", 5, "MAX_CHECK_POINTS"),
        ("max_iterations", 5, "MAX_ITERATIONS"),
        ("restarts", 0, "MAX_RESTARTS"),
        ("global_starts", 1, "MAX_GLOBAL_STARTS"),
        ("free_intervals", 2, "MAX_FREE_INTERVALS"),
    ],
)
def test_each_size_takes_its_bounds_and_refuses_one_past_them(name, low, constant):
    high = getattr(gait_options, constant)
    assert getattr(GaitOptions(**{name: low}), name) == low
    assert getattr(GaitOptions(**{name: high}), name) == high
    for bad in (low - 1, high + 1):
        with pytest.raises(bk.InvalidInput) as info:
            GaitOptions(**{name: bad})
        assert info.value.name == name and constant in str(info.value)
    assert low <= getattr(GaitOptions(), name) <= high  # the default inside its bounds


def test_the_choices_refuse_what_they_do_not_offer():
    for name, bad in [
        ("clearance_span", "0..2d"),
        ("family", "hzd"),
        ("method", "Nelder-Mead"),
        ("search", "random"),
        ("bezier_degree", 9),
        ("bezier_degree", 3.0),
        ("motor_constraint", "yes"),
    ]:
        with pytest.raises(bk.InvalidInput) as info:
            GaitOptions(**{name: bad})
        assert info.value.name == name, name
    assert GaitOptions(clearance=0.0).clearance == 0.0  # no clearance asked: allowed
    with pytest.raises(bk.InvalidInput):
        GaitOptions(clearance=-0.01)
    for name in ("step_length", "max_delta"):
        assert getattr(GaitOptions(**{name: None}), name) is None
        with pytest.raises(bk.InvalidInput) as info:
            GaitOptions(**{name: -0.4})
        assert info.value.name == name


def test_the_motor_template_by_hand():
    """|Gamma| <= 250 (1 - |w| / 15): 125 N m at half the no-load speed, 0 at it, 250 at rest."""
    motor = MotorTemplate()
    np.testing.assert_allclose(
        motor.max_torque(np.array([0.0, 7.5, -7.5, 15.0])), [250, 125, 125, 0]
    )
    assert MotorTemplate(200.0, 10.0).max_torque(np.array(2.5)) == pytest.approx(150.0)
    with pytest.raises(bk.InvalidInput) as info:
        MotorTemplate(stall_torque=-1.0)
    assert info.value.name == "motor.stall_torque"
    assert GaitOptions(motor={"stall_torque": 200}).motor == MotorTemplate(200.0, 15.0)
    with pytest.raises(bk.UnknownParameter) as info:
        GaitOptions(motor={"stall_torqe": 200})
    assert "stall_torque" in info.value.valid
    with pytest.raises(bk.InvalidInput) as info:
        GaitOptions(motor=250.0)
    assert info.value.name == "motor"


def test_keyword_options_are_checked_by_name_and_round_trip_as_data():
    with pytest.raises(bk.UnknownParameter) as info:
        GaitOptions.from_kwargs(frictoin=0.5)
    assert "friction_coefficient" in info.value.valid
    options = GaitOptions.from_kwargs(clearance=0.04, bezier_degree=5)
    data = options.to_dict()
    assert json.loads(json.dumps(data)) == data
    assert GaitOptions.from_kwargs(**data) == options  # the motor comes back from its mapping
    assert set(data) == {f.name for f in dataclasses.fields(GaitOptions)}
    changed = options.with_changes(nodes=24)
    assert changed.nodes == 24 and changed.clearance == 0.04 and options.nodes == 16
    with pytest.raises(bk.InvalidInput):
        options.with_changes(nodes=3)  # a copy is checked as the original


def test_numpy_numbers_as_options_are_python_numbers_in_the_gait_file():
    opts = GaitOptions(
        clearance=np.float64(0.02), nodes=np.int64(16), motor={"stall_torque": np.float32(200)}
    )
    data = opts.to_dict()
    assert data["clearance"] == 0.02 and type(data["clearance"]) is float
    assert data["nodes"] == 16 and type(data["nodes"]) is int
    assert data["motor"] == {"stall_torque": 200.0, "no_load_speed": 15.0}
    json.dumps(data)  # JSON-ready


def test_the_degrees_and_families_declared():
    assert gait_options.BEZIER_DEGREES == (3, 4, 5, 6, 7, 8)
    assert gait_options.BEZIER_DEGREES[-1] == gait_options.MAX_BEZIER_DEGREE
    assert (
        gait_options.CLEARANCE_SPANS["-d..d"] == -1.0 and gait_options.CLEARANCE_SPANS["0..d"] == 0
    )
    assert GaitOptions().family in gait_options.FAMILIES
    assert GaitOptions().search in gait_options.SEARCHES
