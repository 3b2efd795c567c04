"""Robot descriptions: seed values in the generated URDFs, the URDF cache, the <bipedknee> element
and the errors of bipedknee.model.description / bipedknee.load_biped."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from helpers import random_theta

import bipedknee
import bipedknee.model.description as description_module
from bipedknee.model.description import parse_semantics, robots_directory

# Seed section II (the numbers are written out here, independently of robots/*.xacro).
SHIN_MASS = 3.48
THIGH_MASS = {"fourbar": 7.5, "revolute": 8.1}
TRUNK_MASS = 43.35
BAR_B_MASS, BAR_D_MASS = 0.25, 0.35
SHIN_INERTIA, THIGH_INERTIA, TRUNK_INERTIA = 0.058, 0.145, 2.137
S1 = S2 = 0.215
S5 = 0.386
L1 = {"fourbar": 0.497, "revolute": 0.501}
L2 = 0.497
L5 = 0.625
FOUR_BAR = {"l_a": 0.0425, "l_b": 0.03, "l_c": 0.025, "l_d": 0.051, "l_e": 0.004}


def _links(urdf: str) -> dict[str, ET.Element]:
    return {link.get("name"): link for link in ET.fromstring(urdf).findall("link")}


def _joints(urdf: str) -> dict[str, ET.Element]:
    return {joint.get("name"): joint for joint in ET.fromstring(urdf).findall("joint")}


def _xyz(element: ET.Element) -> np.ndarray:
    return np.array([float(v) for v in element.find("origin").get("xyz").split()])


def _inertial(link: ET.Element) -> tuple[float, float, np.ndarray]:
    inertial = link.find("inertial")
    mass = float(inertial.find("mass").get("value"))
    iyy = float(inertial.find("inertia").get("iyy"))
    return mass, iyy, _xyz(inertial)


def _fixed_point_origin(urdf: str, point: str, parent: str) -> np.ndarray:
    """Origin of a point frame (massless link on a fixed joint) in its parent link frame."""
    joint = _joints(urdf)[f"{point}_fixed"]
    assert joint.get("type") == "fixed"
    assert joint.find("parent").get("link") == parent
    return _xyz(joint)


# --------------------------------------------------------------------------- mass and sizes
def test_total_mass(biped):
    # 2 m1 + 2 m2 + m5 (+ 2 (m_b + m_d) for the four-bar) = 66.51 kg for both robots
    expected = 2 * SHIN_MASS + 2 * THIGH_MASS[biped.name] + TRUNK_MASS
    if biped.is_closed_loop:
        expected += 2 * (BAR_B_MASS + BAR_D_MASS)
    np.testing.assert_allclose(expected, 66.51, rtol=0, atol=1e-12)
    np.testing.assert_allclose(biped.mass, 66.51, rtol=0, atol=1e-9)
    urdf_total = sum(
        float(link.find("inertial/mass").get("value"))
        for link in _links(biped.description.urdf).values()
        if link.find("inertial") is not None
    )
    np.testing.assert_allclose(urdf_total, 66.51, rtol=0, atol=1e-9)


def test_standing_height(biped):
    points = biped.points(np.zeros(5))
    np.testing.assert_allclose(points["trunk_top"], [0.0, 0.998 + 0.625], rtol=0, atol=1e-9)
    np.testing.assert_allclose(points["trunk_top"][1], 1.623, rtol=0, atol=1e-9)
    np.testing.assert_allclose(points["hip"], [0.0, 0.998], rtol=0, atol=1e-9)
    summary = bipedknee.describe(biped)
    np.testing.assert_allclose(summary["standing_height_m"], 1.623, rtol=0, atol=1e-9)
    np.testing.assert_allclose(summary["hip_height_m"], 0.998, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- seed values
@pytest.mark.parametrize("side", ["left", "right"])
def test_link_masses_and_inertias_in_urdf(biped, side):
    links = _links(biped.description.urdf)
    expected = {
        f"{side}_shin": (SHIN_MASS, SHIN_INERTIA),
        f"{side}_thigh": (THIGH_MASS[biped.name], THIGH_INERTIA),
        "trunk": (TRUNK_MASS, TRUNK_INERTIA),
    }
    if biped.is_closed_loop:
        # slender bars about their centre: m l^2 / 12
        expected[f"{side}_bar_b"] = (BAR_B_MASS, BAR_B_MASS * FOUR_BAR["l_b"] ** 2 / 12)
        expected[f"{side}_bar_d"] = (BAR_D_MASS, BAR_D_MASS * FOUR_BAR["l_d"] ** 2 / 12)
    for name, (mass, iyy) in expected.items():
        got_mass, got_iyy, _ = _inertial(links[name])
        np.testing.assert_allclose(got_mass, mass, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(got_iyy, iyy, rtol=1e-12, atol=0, err_msg=name)
    massive = {name for name, link in links.items() if link.find("inertial") is not None}
    bars = {"left_bar_b", "left_bar_d", "right_bar_b", "right_bar_d"}
    expected_massive = {"trunk", "left_shin", "right_shin", "left_thigh", "right_thigh"}
    if biped.is_closed_loop:
        expected_massive |= bars
    assert massive == expected_massive


@pytest.mark.parametrize("side", ["left", "right"])
def test_centre_of_mass_offsets_in_urdf(biped, side):
    urdf = biped.description.urdf
    links, joints = _links(urdf), _joints(urdf)
    # s1: knee point K_s to shin CoM, along the shin towards the foot
    shin_com = _inertial(links[f"{side}_shin"])[2]
    knee = _fixed_point_origin(urdf, f"{side}_knee_point", f"{side}_shin")
    foot = _fixed_point_origin(urdf, f"{side}_foot", f"{side}_shin")
    np.testing.assert_allclose(shin_com - knee, [0.0, 0.0, -S1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(knee - foot, [0.0, 0.0, L1[biped.name]], rtol=0, atol=1e-12)
    # s2: hip to thigh CoM (thigh frame at the hip joint, hip frame in the trunk)
    hip_in_trunk = _fixed_point_origin(urdf, "hip", "trunk")
    hip_joint = joints[f"{side}_hip"]
    assert hip_joint.find("parent").get("link") == "trunk"
    assert hip_joint.find("child").get("link") == f"{side}_thigh"
    thigh_com = _xyz(hip_joint) + _inertial(links[f"{side}_thigh"])[2]
    np.testing.assert_allclose(thigh_com - hip_in_trunk, [0.0, 0.0, -S2], rtol=0, atol=1e-12)
    # s5: hip to trunk CoM, l5: hip to trunk top
    trunk_com = _inertial(links["trunk"])[2]
    np.testing.assert_allclose(trunk_com - hip_in_trunk, [0.0, 0.0, S5], rtol=0, atol=1e-12)
    top = _fixed_point_origin(urdf, "trunk_top", "trunk")
    np.testing.assert_allclose(top - hip_in_trunk, [0.0, 0.0, L5], rtol=0, atol=1e-12)


def test_centre_of_mass_offsets_in_model(biped):
    """The same offsets seen through Pinocchio at the standing configuration (links vertical)."""
    import pinocchio as pin

    st = biped.state(np.zeros(5))
    data = biped.model.createData()
    pin.forwardKinematics(biped.model, data, st.x)
    pin.updateFramePlacements(biped.model, data)

    def com_of(link):
        # Pinocchio attaches each link's inertia to its parent joint (the point frames are massless)
        joint = biped.model.frames[biped.model.getFrameId(link, pin.FrameType.BODY)].parentJoint
        return data.oMi[joint].act(biped.model.inertias[joint].lever)[[0, 2]]

    for side in ("left", "right"):
        shin_com = com_of(f"{side}_shin")
        knee = st.point(f"{side}_knee_point")
        np.testing.assert_allclose(knee - shin_com, [0.0, S1], rtol=0, atol=1e-12)
        thigh_com = com_of(f"{side}_thigh")
        np.testing.assert_allclose(st.point("hip") - thigh_com, [0.0, S2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(com_of("trunk") - st.point("hip"), [0.0, S5], rtol=0, atol=1e-12)


def test_lengths_from_frames(biped):
    st = biped.state(np.zeros(5))
    points = biped.points(np.zeros(5))
    for side in ("left", "right"):
        foot, knee = points[f"{side}_foot"], points[f"{side}_knee_point"]
        np.testing.assert_allclose(foot, [0.0, 0.0], rtol=0, atol=1e-12)
        # l1: foot to knee point (the base of the four-bar structure)
        np.testing.assert_allclose(knee - foot, [0.0, L1[biped.name]], rtol=0, atol=1e-12)
        if biped.is_closed_loop:
            # l2: hip to the thigh's knee reference point K_t, l_e from K_s to K_t
            thigh_end = st.point(f"{side}_thigh_end")
            np.testing.assert_allclose(points["hip"] - thigh_end, [0.0, L2], rtol=0, atol=1e-12)
            np.testing.assert_allclose(thigh_end - knee, [0.0, FOUR_BAR["l_e"]], rtol=0, atol=1e-12)
        else:
            np.testing.assert_allclose(points["hip"] - knee, [0.0, L2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(points["trunk_top"] - points["hip"], [0.0, L5], rtol=0, atol=1e-12)
    # both legs as long: foot to hip 0.998 m
    np.testing.assert_allclose(points["hip"][1], L1["fourbar"] + FOUR_BAR["l_e"] + L2, atol=1e-12)
    np.testing.assert_allclose(points["hip"][1], L1["revolute"] + L2, atol=1e-12)


def test_four_bar_attributes(fourbar):
    closures = fourbar.description.closures
    for closure in closures:
        for key, value in FOUR_BAR.items():
            np.testing.assert_allclose(closure.four_bar[key], value, rtol=0, atol=1e-15)
    side = closures[0].name.split("_")[0]
    assert closures[0].four_bar["shin_front"] == f"{side}_shin_pivot_d"
    assert closures[0].four_bar["shin_back"] == f"{side}_shin_pivot_b"
    assert closures[0].four_bar["thigh_b"] == f"{side}_thigh_pivot_b"
    assert closures[0].four_bar["thigh_d"] == f"{side}_thigh_pivot_d"


def _pivots(fourbar, theta, side="left"):
    st = fourbar.state(theta)
    return [
        st.point(f"{side}_{name}")
        for name in ("shin_pivot_d", "shin_pivot_b", "thigh_pivot_b", "thigh_pivot_d")
    ]


def test_four_bar_lengths_from_pivot_frames(fourbar):
    rng = np.random.default_rng(11)
    thetas = [np.zeros(5)] + [random_theta(rng) for _ in range(4)]
    expected = [FOUR_BAR[k] for k in ("l_a", "l_b", "l_c", "l_d")]
    for theta in thetas:
        for side in ("left", "right"):
            p1, p2, p3, p4 = _pivots(fourbar, theta, side)
            lengths = [np.linalg.norm(a - b) for a, b in ((p1, p2), (p2, p3), (p3, p4), (p4, p1))]
            np.testing.assert_allclose(lengths, expected, rtol=0, atol=1e-11)


def test_four_bar_extension_geometry(fourbar):
    """The reconstruction of Fig. 3: at extension the shin pivots P1 (front), P2 (back) straddle
    the knee point on a horizontal segment, and the thigh pivots are crossed (P4 behind P3)."""
    p1, p2, p3, p4 = _pivots(fourbar, np.zeros(5))
    knee = fourbar.points(np.zeros(5))["left_knee_point"]
    np.testing.assert_allclose(p1 - knee, [FOUR_BAR["l_a"] / 2, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(p2 - knee, [-FOUR_BAR["l_a"] / 2, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(p4 - p3, [-FOUR_BAR["l_c"], 0.0], rtol=0, atol=1e-12)
    assert p3[1] > knee[1] and p4[1] > knee[1]


# --------------------------------------------------------------------------- generated files
@pytest.mark.parametrize("name", ["revolute", "fourbar"])
def test_checked_in_urdf_is_up_to_date(name):
    fresh = bipedknee.generate_urdf(name)
    checked_in = (robots_directory() / "urdf" / f"{name}.urdf").read_text()
    # comments (the generator header names the absolute xacro path) and whitespace aside
    assert ET.canonicalize(checked_in, strip_text=True) == ET.canonicalize(fresh, strip_text=True)


def test_urdf_path_cache(tmp_path, monkeypatch):
    first = bipedknee.urdf_path("revolute", cache_dir=tmp_path)
    assert first.is_file()
    assert first.parent.parent == tmp_path
    assert first.read_text() == bipedknee.generate_urdf("revolute")
    mtime = first.stat().st_mtime_ns
    written = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())

    def fail(*args, **kwargs):
        raise AssertionError("urdf_path regenerated a cached URDF")

    with monkeypatch.context() as patch:
        patch.setattr(description_module, "generate_urdf", fail)
        second = bipedknee.urdf_path("revolute", cache_dir=tmp_path)
    assert second == first
    assert second.stat().st_mtime_ns == mtime
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == written

    other = bipedknee.urdf_path("revolute", cache_dir=tmp_path, shin_length=0.52)
    assert other != first
    assert other.is_file()
    knee = _fixed_point_origin(other.read_text(), "left_knee_point", "left_shin")
    foot = _fixed_point_origin(other.read_text(), "left_foot", "left_shin")
    np.testing.assert_allclose(knee - foot, [0.0, 0.0, 0.52], rtol=0, atol=1e-12)
    assert bipedknee.urdf_path("fourbar", cache_dir=tmp_path) not in (first, other)
    # no temporary files left behind by the atomic writes
    assert not [p for p in tmp_path.rglob("*.tmp")]


def test_xacro_argument_changes_model():
    longer = bipedknee.load_biped("revolute", shin_length=0.55, thigh_mass=9.0)
    np.testing.assert_allclose(longer.mass, 2 * SHIN_MASS + 2 * 9.0 + TRUNK_MASS, atol=1e-9)
    np.testing.assert_allclose(longer.points(np.zeros(5))["hip"], [0.0, 0.55 + L2], atol=1e-12)
    assert longer.description.arguments["shin_length"] == "0.55"


# --------------------------------------------------------------------------- semantics
def test_loop_closures_fourbar(fourbar):
    closures = fourbar.description.closures
    assert len(closures) == 2
    frames = {(c.frame1, c.frame2) for c in closures}
    assert frames == {
        ("left_bar_b_tip", "left_thigh_pivot_b"),
        ("right_bar_b_tip", "right_thigh_pivot_b"),
    }
    assert {c.name for c in closures} == {"left_knee_loop", "right_knee_loop"}
    for closure in closures:
        side = closure.name.split("_")[0]
        assert set(closure.reference) == {
            f"{side}_bar_d_joint",
            f"{side}_shin_joint",
            f"{side}_bar_b_joint",
        }
        # the reference assembles the extended leg: the shin stays parallel to the thigh
        np.testing.assert_allclose(
            closure.reference[f"{side}_shin_joint"], -closure.reference[f"{side}_bar_d_joint"]
        )
    assert fourbar.description.legs["left"].knee_actuator == "left_bar_d_joint"


def test_no_loop_closures_revolute(revolute):
    assert revolute.description.closures == ()
    assert not revolute.is_closed_loop
    assert revolute.description.legs["right"].knee_actuator == "right_knee"


def test_legs_and_named_frames(biped):
    legs = biped.description.legs
    assert set(legs) == {"left", "right"}
    for side, leg in legs.items():
        assert (leg.thigh, leg.shin, leg.foot) == (f"{side}_thigh", f"{side}_shin", f"{side}_foot")
        assert (leg.knee_lower, leg.knee_upper) == (-1.5, 0.0)
    assert (biped.description.trunk, biped.description.hip) == ("trunk", "hip")
    assert biped.description.trunk_top == "trunk_top"


# --------------------------------------------------------------------------- bad input
def test_unknown_robot():
    with pytest.raises(bipedknee.RobotNotFound) as info:
        bipedknee.load_biped("hexapod")
    assert info.value.valid == ("fourbar", "revolute")
    assert info.value.name == "hexapod"
    assert isinstance(info.value, bipedknee.BipedKneeError)
    assert "fourbar, revolute" in str(info.value)
    assert bipedknee.robot_names() == ("fourbar", "revolute")


def test_unknown_xacro_argument():
    with pytest.raises(bipedknee.UnknownParameter) as info:
        bipedknee.load_biped("revolute", shin_lenght=0.5)
    assert info.value.name == "shin_lenght"
    assert info.value.valid == (
        "knee_axis_x",
        "knee_axis_z",
        "knee_lower",
        "knee_upper",
        "shin_com",
        "shin_inertia",
        "shin_length",
        "shin_mass",
        "thigh_com",
        "thigh_inertia",
        "thigh_mass",
    )
    with pytest.raises(bipedknee.UnknownParameter) as info:
        bipedknee.generate_urdf("fourbar", l_f=0.1)
    assert {"l_a", "l_b", "l_c", "l_d", "l_e", "shin_length", "thigh_mass"} <= set(info.value.valid)


def test_nan_xacro_argument():
    with pytest.raises(bipedknee.InvalidInput) as info:
        bipedknee.load_biped("revolute", shin_length=float("nan"))
    assert info.value.name == "shin_length"
    with pytest.raises(bipedknee.InvalidInput):
        bipedknee.load_biped("fourbar", l_b=float("inf"))


def test_four_bar_that_cannot_assemble():
    # |l_d - l_b| = 0.17 m exceeds the 0.0675 m between the circle centres: no assembly exists
    with pytest.raises(bipedknee.BipedKneeError) as info:
        bipedknee.load_biped("fourbar", l_d=0.2)
    assert isinstance(info.value, bipedknee.DescriptionError)


def test_four_bar_that_cannot_assemble_explains_why():
    """A four-bar that cannot close gives the geometric diagnostic ("cannot assemble"), not an
    error of xacro itself."""
    with pytest.raises(bipedknee.DescriptionError) as info:
        bipedknee.load_biped("fourbar", l_d=0.2)
    message = str(info.value)
    assert "cannot assemble" in message
    assert "xacro:error" not in message


def test_load_user_urdf(tmp_path, revolute):
    path = tmp_path / "revolute.urdf"
    path.write_text((robots_directory() / "urdf" / "revolute.urdf").read_text())
    user = bipedknee.load_biped(path)
    assert user.description.source == path
    np.testing.assert_allclose(user.mass, 66.51, atol=1e-9)
    rng = np.random.default_rng(3)
    for _ in range(3):
        theta = random_theta(rng)
        np.testing.assert_allclose(
            user.mass_matrix(theta), revolute.mass_matrix(theta), rtol=0, atol=1e-12
        )
    # the same file through its path as a string
    np.testing.assert_allclose(
        bipedknee.load_biped(str(path)).gravity_vector(theta),
        revolute.gravity_vector(theta),
        rtol=0,
        atol=1e-10,
    )
    # a plain URDF takes no xacro arguments
    with pytest.raises(bipedknee.UnknownParameter):
        bipedknee.load_biped(path, shin_length=0.5)


def test_urdf_without_bipedknee_element(tmp_path):
    root = ET.fromstring((robots_directory() / "urdf" / "revolute.urdf").read_text())
    root.remove(root.find("bipedknee"))
    path = tmp_path / "plain.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    with pytest.raises(bipedknee.DescriptionError) as info:
        bipedknee.load_biped(path)
    assert info.value.path == path
    with pytest.raises(bipedknee.DescriptionError):
        parse_semantics(ET.tostring(root, encoding="unicode"))


def test_missing_file(tmp_path):
    with pytest.raises(bipedknee.DescriptionError):
        bipedknee.load_biped(tmp_path / "missing.urdf")


def test_only_sagittal_closures():
    urdf = (robots_directory() / "urdf" / "fourbar.urdf").read_text()
    bad = urdf.replace('axes="xz"', 'axes="xyz"', 1)
    assert bad != urdf
    with pytest.raises(bipedknee.DescriptionError):
        parse_semantics(bad)


def test_description_of_path_names_robot(tmp_path):
    path = tmp_path / "fourbar.urdf"
    path.write_text((robots_directory() / "urdf" / "fourbar.urdf").read_text())
    description = bipedknee.load_description(path)
    assert description.name == "fourbar"
    assert isinstance(description.source, Path)
    assert len(description.closures) == 2


@pytest.mark.parametrize(
    "name,value", [("shin_length", -0.5), ("l_b", 0.0), ("thigh_mass", "heavy")]
)
def test_non_positive_lengths_and_masses_are_rejected(name, value):
    robot = "revolute" if name in ("shin_length", "thigh_mass") else "fourbar"
    with pytest.raises(bipedknee.InvalidInput) as info:
        bipedknee.load_biped(robot, **{name: value})
    assert info.value.name == name and info.value.value == value


def test_generated_urdf_names_no_absolute_path():
    text = bipedknee.generate_urdf("fourbar")
    assert "/work/" not in text and str(robots_directory()) not in text
    assert "generated by bipedknee from fourbar.urdf.xacro" in text
