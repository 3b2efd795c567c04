"""Gait files: exact round trip and clear errors."""

import json

import numpy as np
import pytest
from _gaits import gait

import bipedknee as bk


def test_round_trip_is_exact(tmp_path):
    g = gait("revolute")
    path = g.save(tmp_path / "gait.json")
    loaded = bk.Gait.load(path)
    assert loaded == g
    assert loaded.to_dict() == g.to_dict()
    np.testing.assert_array_equal(loaded.samples.torque, g.samples.torque)
    np.testing.assert_array_equal(
        loaded.virtual_constraints.coefficients, g.virtual_constraints.coefficients
    )
    assert loaded.cost == g.cost and loaded.delta == g.delta


def test_file_layout(tmp_path):
    g = gait("fourbar")
    data = json.loads(g.save(tmp_path / "g.json").read_text())
    assert data["format"] == "bipedknee-gait/2"
    assert data["robot"] == "fourbar" and data["robot_urdf"] is None  # a built-in, by name
    assert set(data) == {
        "format",
        "robot",
        "robot_parameters",
        "robot_urdf",
        "speed",
        "step_length",
        "period",
        "cost",
        "delta",
        "friction_coefficient",
        "virtual_constraints",
        "samples",
        "impact",
        "metrics",
        "options",
    }
    assert set(data["samples"]) == {
        "t",
        "q",
        "dq",
        "ddq",
        "torque",
        "actuated_velocity",
        "ground_reaction",
    }
    assert np.asarray(data["virtual_constraints"]["coefficients"]).shape == (4, 4)
    assert np.asarray(data["samples"]["q"]).shape[1] == 5
    assert len(data["impact"]["impulse"]) == 2


def test_other_format_version(tmp_path):
    data = gait("revolute").to_dict()
    data["format"] = "bipedknee-gait/3"
    path = tmp_path / "v3.json"
    path.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError) as info:
        bk.Gait.load(path)
    assert "bipedknee-gait/3" in str(info.value) and info.value.path == path


@pytest.mark.parametrize("text", ["{not json", "[]", '{"format": "bipedknee-gait/1"}'])
def test_corrupt_file(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(bk.GaitFileError):
        bk.Gait.load(path)


def test_missing_file(tmp_path):
    with pytest.raises(bk.GaitFileError):
        bk.Gait.load(tmp_path / "nope.json")


def test_wrong_sample_shape(tmp_path):
    data = gait("revolute").to_dict()
    data["samples"]["q"] = [row[:4] for row in data["samples"]["q"]]
    path = tmp_path / "shape.json"
    path.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError, match="samples.q"):
        bk.Gait.load(path)


def test_self_checks():
    g = gait("revolute")
    assert g.max_violation() <= 1e-3 and g.is_feasible()
    assert set(g.constraint_margins) >= {"friction", "clearance", "speed"}
    assert "C_W" in g.summary()


def test_a_gait_remembers_how_to_rebuild_its_robot(tmp_path):
    robot = bk.load_biped("revolute", shin_length=0.52)
    g = bk.optimize_gait(robot, 1.0)
    assert g.robot == "revolute" and g.robot_parameters == {"shin_length": 0.52}
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    rebuilt = bk.load_biped(loaded.robot, **loaded.robot_parameters)
    theta = np.array([-0.2, 0.1, -0.1, -0.3, 0.05])
    np.testing.assert_allclose(rebuilt.mass_matrix(theta), robot.mass_matrix(theta), atol=1e-12)
    assert rebuilt.points(np.zeros(5))["hip"][1] == pytest.approx(0.52 + 0.497)
