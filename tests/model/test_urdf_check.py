"""Physical robots only: every URDF is read and checked before urdfdom sees it.

The routes are a URDF file (``load_biped("my.urdf")``), a gait file's recorded ``robot_urdf``
(``Gait.load``, ``Gait.load_robot``, ``bipedknee replay``) and the xacro output. ``capfd`` reads
the process's standard error at the file-descriptor level, where urdfdom's C++ messages go: the
positive control below shows it sees them when urdfdom is handed a bad file directly.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import bipedknee as bk
from bipedknee.cli import main
from bipedknee.exceptions import DescriptionError, GaitFileError, UnphysicalDescription
from bipedknee.model import urdf_check
from bipedknee.model.description import robots_directory
from bipedknee.model.urdf_check import TRIANGLE_TOLERANCE, check_urdf

ROBOTS = ("revolute", "fourbar")

#: The seed's total mass (section II) and trunk mass [kg], written out independently.
TOTAL_MASS, TRUNK_MASS = 66.51, 43.35


def shipped(robot: str) -> str:
    return (robots_directory() / "urdf" / f"{robot}.urdf").read_text()


def edited(robot: str, path: str, **attributes: str) -> str:
    """The shipped URDF with attributes of the element at ``path`` (ElementTree syntax) set."""
    root = ET.fromstring(shipped(robot))
    element = root.find(path)
    assert element is not None, path
    element.attrib.update(attributes)
    return ET.tostring(root, encoding="unicode")


def write(tmp_path, text: str, name: str = "my.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


TRUNK_MASS_PATH = "link[@name='trunk']/inertial/mass"
TRUNK_INERTIA_PATH = "link[@name='trunk']/inertial/inertia"


# ---------------------------------------------------------------------------- what passes
@pytest.mark.parametrize("robot", ROBOTS)
def test_the_built_in_robots_pass_by_name_and_as_files(robot, tmp_path, capfd):
    check_urdf(shipped(robot))
    by_name = bk.load_biped(robot)
    by_file = bk.load_biped(write(tmp_path, shipped(robot)))
    for biped in (by_name, by_file):
        np.testing.assert_allclose(biped.mass, TOTAL_MASS, rtol=1e-12)
    by_xacro = bk.load_biped(robot, thigh_mass=8.0)  # the xacro route, checked the same way
    np.testing.assert_allclose(by_xacro.mass - by_name.mass, 2 * (8.0 - by_name_thigh(robot)))
    assert capfd.readouterr().err == ""


def by_name_thigh(robot: str) -> float:
    return {"revolute": 8.1, "fourbar": 7.5}[robot]  # seed section II (four-bar: 8.1 - bars)


@pytest.mark.parametrize(
    "value, mass",
    [("+50", 50.0), ("5e1", 50.0), (".5e2", 50.0), ("50.", 50.0), ("1e4", 1.0e4)],
)
def test_numbers_written_as_urdfdom_reads_them_pass_and_count(value, mass, tmp_path, capfd):
    biped = bk.load_biped(write(tmp_path, edited("revolute", TRUNK_MASS_PATH, value=value)))
    np.testing.assert_allclose(biped.mass, TOTAL_MASS - TRUNK_MASS + mass, rtol=1e-12)
    assert capfd.readouterr().err == ""


def test_vectors_with_extra_spaces_pass_as_urdfdom_reads_them(tmp_path, capfd):
    text = edited("revolute", "link[@name='trunk']/inertial/origin", xyz="  0  0   0.386 ")
    biped = bk.load_biped(write(tmp_path, text))
    np.testing.assert_allclose(biped.mass, TOTAL_MASS, rtol=1e-12)
    assert capfd.readouterr().err == ""


# ---------------------------------------------------------------------------- the hazard
def test_urdfdom_itself_prints_and_drops_a_nan_mass(capfd):
    """The positive control: handed to urdfdom directly, a NaN mass is a C++ message on the
    process's stderr (which capfd sees) and a trunk without mass, no exception."""
    model = pin.buildModelFromXML(edited("revolute", TRUNK_MASS_PATH, value="nan"))
    assert "mass [nan]" in capfd.readouterr().err
    np.testing.assert_allclose(sum(i.mass for i in model.inertias), TOTAL_MASS - TRUNK_MASS)


# ---------------------------------------------------------------------------- masses
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("value", ["-5", "nan", "0", "-0", "inf", "1e400", "abc", " 43.35", "1e5"])
def test_a_mass_that_is_not_finite_and_positive_is_refused_from_a_file(
    robot, value, tmp_path, capfd
):
    path = write(tmp_path, edited(robot, TRUNK_MASS_PATH, value=value))
    with pytest.raises(UnphysicalDescription) as info:
        bk.load_biped(path)
    error = info.value
    assert (error.element, error.name, error.field) == ("link", "trunk", "inertial/mass value")
    assert "trunk" in str(error) and str(path) in str(error)
    readable = value in ("-5", "0", "-0", "1e5")  # numbers, refused by their value
    assert error.value == (float(value) if readable else value)
    assert capfd.readouterr().err == ""


def test_a_missing_mass_is_refused(tmp_path, capfd):
    root = ET.fromstring(shipped("revolute"))
    inertial = root.find("link[@name='left_shin']/inertial")
    inertial.remove(inertial.find("mass"))
    with pytest.raises(UnphysicalDescription, match="left_shin"):
        bk.load_biped(write(tmp_path, ET.tostring(root, encoding="unicode")))
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("value", ["-5", "nan"])
def test_a_gait_record_with_a_bad_mass_is_refused_on_load_and_by_replay(value, tmp_path, capfd):
    """The gait-record route: the file's ``robot_urdf`` is checked when the gait is read; the
    command line writes nothing and says so in one line, exit code 2."""
    data = _gait_dict()
    data["robot"] = "my_robot"
    data["robot_urdf"] = edited("revolute", TRUNK_MASS_PATH, value=value)
    path = tmp_path / "gait.json"
    path.write_text(json.dumps(data))
    with pytest.raises(GaitFileError, match=r"robot_urdf: link 'trunk': inertial/mass value"):
        bk.Gait.load(path)
    with pytest.raises(UnphysicalDescription) as info:
        bk.Biped.from_urdf(data["robot_urdf"])
    assert info.value.name == "trunk"
    capfd.readouterr()
    page = tmp_path / "walk.html"
    assert main(["replay", str(path), "--html", str(page)]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bipedknee: error: ")
    assert "'trunk'" in err and value in err
    assert not page.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["gait.json"]


def _gait_dict() -> dict:
    from _gaits import gait

    return gait("revolute").to_dict()


# ---------------------------------------------------------------------------- inertias
def _inertia_attributes(matrix) -> dict[str, str]:
    m = np.asarray(matrix, dtype=float)
    keys = {
        "ixx": (0, 0),
        "ixy": (0, 1),
        "ixz": (0, 2),
        "iyy": (1, 1),
        "iyz": (1, 2),
        "izz": (2, 2),
    }
    return {k: repr(float(m[i, j])) for k, (i, j) in keys.items()}


def _rotated(moments, seed: int = 3) -> np.ndarray:
    """R diag(moments) R^T with a random rotation R (seeded): the same principal moments."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q @ np.diag(moments) @ q.T


@pytest.mark.parametrize(
    "matrix, why",
    [
        (np.diag([-0.145, 0.145, 0.145]), "positive definite"),
        (np.zeros((3, 3)), "positive definite"),
        # positive diagonal, eigenvalues 0.1 - 0.2 < 0 (an off-diagonal term too large)
        ([[0.1, 0.2, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, 0.1]], "positive definite"),
        (np.diag([0.01, 0.01, 0.05]), "sum of the other two"),  # 0.05 > 0.01 + 0.01
        # the same moments turned 45 degrees about x: the diagonal (0.01, 0.03, 0.03) satisfies
        # the inequality, the principal moments do not
        (_rotated([0.01, 0.01, 0.05]), "sum of the other two"),
    ],
)
def test_an_inertia_that_is_not_physical_is_refused(matrix, why, tmp_path, capfd):
    text = edited("revolute", TRUNK_INERTIA_PATH, **_inertia_attributes(matrix))
    with pytest.raises(UnphysicalDescription, match=why) as info:
        bk.load_biped(write(tmp_path, text))
    assert (info.value.name, info.value.field) == ("trunk", "inertial/inertia")
    assert capfd.readouterr().err == ""


def test_the_triangle_inequality_holds_to_its_declared_tolerance():
    """A plane lamina (I3 = I1 + I2, here 0.1 + 0.2) is physical; a largest moment above the sum
    by more than TRIANGLE_TOLERANCE of the trace is not, in any orientation."""
    for excess, ok in ((0.0, True), (0.5, True), (2.0, False)):
        moments = [0.1, 0.2, 0.3 + excess * TRIANGLE_TOLERANCE * 0.6]
        for matrix in (np.diag(moments), _rotated(moments)):
            text = edited("revolute", TRUNK_INERTIA_PATH, **_inertia_attributes(matrix))
            if ok:
                check_urdf(text)
            else:
                with pytest.raises(UnphysicalDescription, match="sum of the other two"):
                    check_urdf(text)


def test_a_nan_inertia_term_is_refused(tmp_path):
    text = edited("fourbar", "link[@name='left_bar_b']/inertial/inertia", ixy="nan")
    with pytest.raises(UnphysicalDescription) as info:
        bk.load_biped(write(tmp_path, text))
    assert (info.value.name, info.value.field, info.value.value) == (
        "left_bar_b",
        "inertial/inertia ixy",
        "nan",
    )


# ---------------------------------------------------------------------------- joints
@pytest.mark.parametrize(
    "path, attributes, field",
    [
        ("joint[@name='left_hip']/origin", {"xyz": "0 nan 0"}, "origin xyz"),
        ("joint[@name='left_hip']/origin", {"rpy": "0 0 inf"}, "origin rpy"),
        ("joint[@name='left_hip']/origin", {"xyz": "0 0"}, "origin xyz"),
        ("joint[@name='left_hip']/origin", {"xyz": "0 0 1e6"}, "origin xyz"),
        ("joint[@name='left_knee']/limit", {"upper": "nan"}, "limit upper"),
        ("joint[@name='left_knee']/limit", {"lower": "-inf"}, "limit lower"),
        ("joint[@name='left_knee']/limit", {"lower": "1", "upper": "-1"}, "limit"),
        ("joint[@name='left_knee']/limit", {"velocity": "-1"}, "limit velocity"),
        ("joint[@name='left_knee']/axis", {"xyz": "0 0 0"}, "axis xyz"),
    ],
)
def test_a_joint_origin_limit_or_axis_that_is_not_finite_is_refused(
    path, attributes, field, tmp_path, capfd
):
    text = edited("revolute", path, **attributes)
    with pytest.raises(UnphysicalDescription) as info:
        bk.load_biped(write(tmp_path, text))
    assert info.value.element == "joint" and info.value.field == field
    assert info.value.name in path and info.value.name in str(info.value)
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_number_of_a_description_set_to_nan_is_refused_before_urdfdom(robot, tmp_path, capfd):
    """Each numeric attribute of a URDF in turn (the URDF's and the <bipedknee> element's): a
    project error, never a model built from what urdfdom dropped, and nothing on the standard
    error."""
    root = ET.fromstring(shipped(robot))
    targets = [
        (element, key)
        for element in root.iter()
        for key, text in element.attrib.items()
        if all(_is_number(p) for p in text.split())
    ]
    assert len(targets) > 100
    for element, key in targets:
        before = element.get(key)
        element.set(key, "nan" if " " not in before else before.rsplit(" ", 1)[0] + " nan")
        path = write(tmp_path, ET.tostring(root, encoding="unicode"))
        with pytest.raises(bk.BipedKneeError):
            bk.load_biped(path)
        element.set(key, before)
    assert capfd.readouterr().err == ""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------------------- structure
def _remove(root: ET.Element, path: str, tag: str) -> None:
    parent = root.find(path)
    parent.remove(parent.find(tag))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda r: r.find("joint[@name='left_hip']").set("type", "spinny"), "type is 'spinny'"),
        (lambda r: r.find("joint[@name='left_hip']/parent").set("link", "nobody"), "'nobody'"),
        (lambda r: r.append(ET.fromstring('<link name="trunk"/>')), "name used once"),
        (lambda r: r.append(ET.fromstring('<link name="extra"/>')), "root links"),
        (
            lambda r: r.append(
                ET.fromstring(
                    '<joint name="second" type="fixed"><parent link="trunk"/>'
                    '<child link="left_shin"/></joint>'
                )
            ),
            "one parent joint",
        ),
        (lambda r: _remove(r, "joint[@name='left_knee']", "limit"), "needs one"),
        (lambda r: _remove(r, "link[@name='trunk']/inertial", "inertia"), "inertia"),
        (lambda r: r.find("material").find("color").set("rgba", "2 0 0 1"), "in \\[0, 1\\]"),
        (lambda r: r.find("link[@name='trunk']/visual/geometry/box").set("size", "1 1"), "size"),
        (lambda r: r.set("version", "2.0"), "version"),
    ],
)
def test_what_urdfdom_would_refuse_or_drop_is_refused_first(change, message, tmp_path, capfd):
    root = ET.fromstring(shipped("revolute"))
    change(root)
    with pytest.raises(DescriptionError, match=message):
        bk.load_biped(write(tmp_path, ET.tostring(root, encoding="unicode")))
    assert capfd.readouterr().err == ""


def test_a_parse_failure_is_the_projects_error_with_the_parsers_reason(tmp_path, capfd):
    text = shipped("revolute")
    with pytest.raises(DescriptionError, match=r"invalid URDF XML: .*line \d+"):
        bk.load_biped(write(tmp_path, text[: len(text) // 2]))
    with pytest.raises(GaitFileError, match="robot_urdf: invalid URDF XML"):
        bk.Gait.from_dict({**_gait_dict(), "robot": "x", "robot_urdf": text[:500]})
    assert capfd.readouterr().err == ""


def test_entities_and_oversized_descriptions_are_refused(tmp_path, monkeypatch):
    bomb = '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">]><robot name="&a;"/>'
    with pytest.raises(DescriptionError, match="document type or entities"):
        bk.load_biped(write(tmp_path, bomb))
    monkeypatch.setattr(urdf_check, "MAX_URDF_CHARS", 1000)
    with pytest.raises(DescriptionError, match="more than"):
        bk.load_biped(write(tmp_path, shipped("revolute"), "big.urdf"))
    with pytest.raises(DescriptionError, match="MAX_URDF_CHARS"):
        bk.Biped.from_urdf(shipped("revolute"))
