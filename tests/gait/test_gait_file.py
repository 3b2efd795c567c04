"""Gait files (:mod:`bipedknee.gait.gait_file`): exact round trip, the stored layout, clear errors."""

import json
from pathlib import Path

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


#: A four-bar gait at 1.0 m/s written by ``Gait.save`` (format bipedknee-gait/3) and kept as data:
#: the reader must take it and the writer must give back the same bytes.
STORED_GAIT = Path(__file__).parent / "data" / "fourbar_1.0.json"


def test_a_stored_gait_file_is_read_and_written_back_byte_for_byte(tmp_path):
    loaded = bk.Gait.load(STORED_GAIT)
    assert loaded.robot == "fourbar" and loaded.robot_urdf is None
    assert loaded.to_dict() == json.loads(STORED_GAIT.read_text())
    written = loaded.save(tmp_path / "again.json")
    assert written.read_bytes() == STORED_GAIT.read_bytes()
    assert loaded.check(loaded.load_robot()).ok  # the stored numbers are a gait of the robot


def test_file_layout(tmp_path):
    g = gait("fourbar")
    data = json.loads(g.save(tmp_path / "g.json").read_text())
    assert data["format"] == "bipedknee-gait/3"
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
    vc = data["virtual_constraints"]
    assert vc["family"] == "cubic" and vc["degree"] == 3 and vc["control_points"] is None
    assert np.asarray(vc["coefficients"]).shape == (4, 4)
    assert np.asarray(data["samples"]["q"]).shape[1] == 5
    assert len(data["impact"]["impulse"]) == 2


def test_other_format_version(tmp_path):
    data = gait("revolute").to_dict()
    data["format"] = "bipedknee-gait/4"
    path = tmp_path / "v4.json"
    path.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError) as info:
        bk.Gait.load(path)
    assert "bipedknee-gait/4" in str(info.value) and info.value.path == path


def as_older_version(data: dict, version: int) -> dict:
    """A version 3 gait dictionary in the layout of version 2 (cubics' coefficients only) or 1
    (no robot_urdf either)."""
    old = json.loads(json.dumps(data))
    old["format"] = f"bipedknee-gait/{version}"
    for key in ("family", "degree", "control_points"):
        del old["virtual_constraints"][key]
    if version == 1:
        assert old.pop("robot_urdf") is None
    return old


@pytest.mark.parametrize("version", [1, 2])
def test_versions_1_and_2_are_read_as_cubics(tmp_path, version):
    g = gait("revolute")
    path = tmp_path / f"v{version}.json"
    path.write_text(json.dumps(as_older_version(g.to_dict(), version)))
    loaded = bk.Gait.load(path)
    assert loaded == g  # saved again, it is the version 3 file
    assert loaded.virtual_constraints.family == "cubic" and loaded.virtual_constraints.degree == 3
    np.testing.assert_array_equal(
        loaded.virtual_constraints.coefficients, g.virtual_constraints.coefficients
    )


def bezier_dict(robot: str = "revolute") -> dict:
    """A version 3 file of a degree-5 Bezier gait."""
    cubic = gait(robot)
    g = bk.optimize_gait(robot, 1.0, x0=cubic.metrics["parameters"], bezier_degree=5)
    return g, g.to_dict()


def test_a_bezier_gait_file(tmp_path):
    g, data = bezier_dict()
    vc = data["virtual_constraints"]
    assert data["format"] == "bipedknee-gait/3"
    assert vc["family"] == "bezier" and vc["degree"] == 5
    points, coefficients = np.asarray(vc["control_points"]), np.asarray(vc["coefficients"])
    assert points.shape == coefficients.shape == (4, 6)
    # the power coefficients are the same polynomials as the control points
    q = g.samples.q[:, 4]
    powers = sum(coefficients[:, k] * q[:, None] ** k for k in range(6))
    np.testing.assert_allclose(powers, g.samples.q[:, :4], atol=1e-9)
    loaded = bk.Gait.load(g.save(tmp_path / "b.json"))
    assert loaded == g
    np.testing.assert_array_equal(loaded.virtual_constraints.control_points, points)
    assert loaded.options["bezier_degree"] == 5
    assert (
        "bezier, degree 5" in loaded.summary() and "cubic, degree 3" in gait("revolute").summary()
    )


@pytest.mark.parametrize(
    "change, message",
    [
        ({"family": "spline"}, "family"),
        ({"degree": 9}, "degree"),
        ({"degree": 3}, "degree"),
        ({"degree": 8}, "coefficients"),  # a degree of the family, not of the record's arrays
        ({"control_points": None}, "control_points"),
        ({"control_points": [[0.0] * 5] * 4}, "control_points"),
        ({"control_points": [[float("nan")] * 6] * 4}, "control_points"),
        ({"coefficients": [[0.0] * 4] * 4}, "coefficients"),
        ({"coefficients": [[0.0] * 6] * 4}, "coefficients differ"),
    ],
)
def test_a_bad_bezier_record_is_refused(tmp_path, change, message):
    _, data = bezier_dict()
    data = json.loads(json.dumps(data))
    data["virtual_constraints"].update(change)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError, match=f"virtual_constraints.{message}"):
        bk.Gait.load(path)


def test_a_version_3_file_names_its_family(tmp_path):
    data = gait("revolute").to_dict()
    del data["virtual_constraints"]["family"]
    path = tmp_path / "nofamily.json"
    path.write_text(json.dumps(data))
    with pytest.raises(bk.GaitFileError, match="virtual_constraints.family"):
        bk.Gait.load(path)
    cubic = gait("revolute").to_dict()
    cubic["virtual_constraints"]["control_points"] = [[0.0] * 4] * 4
    path.write_text(json.dumps(cubic))
    with pytest.raises(bk.GaitFileError, match="control_points must be null"):
        bk.Gait.load(path)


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


def test_a_gait_remembers_how_to_rebuild_its_robot(tmp_path):
    robot = bk.load_biped("revolute", shin_length=0.52)
    g = bk.optimize_gait(robot, 1.0)
    assert g.robot == "revolute" and g.robot_parameters == {"shin_length": 0.52}
    loaded = bk.Gait.load(g.save(tmp_path / "g.json"))
    rebuilt = bk.load_biped(loaded.robot, **loaded.robot_parameters)
    theta = np.array([-0.2, 0.1, -0.1, -0.3, 0.05])
    np.testing.assert_allclose(rebuilt.mass_matrix(theta), robot.mass_matrix(theta), atol=1e-12)
    assert rebuilt.points(np.zeros(5))["hip"][1] == pytest.approx(0.52 + 0.497)
