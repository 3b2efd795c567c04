"""Single-axis knees moved in the sagittal plane: xacro arguments, mass law,
admissibility, the default box from the four-bars' centres of rotation."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from helpers import random_rate, random_theta

import bipedknee as bk
from bipedknee.exceptions import DescriptionError, InadmissibleKnee, InvalidInput, UnknownParameter
from bipedknee.model.biped import Biped
from bipedknee.model.description import robots_directory
from bipedknee.model.knee_admissibility import AdmissibilityCriteria
from bipedknee.model.knee_admissibility import check_admissible as check_fourbar
from bipedknee.model.knee_axis import (
    AXIS_BOX_MARGIN,
    DEFAULT_AXIS_BOX,
    DEFAULT_ICR_X_RANGE,
    DEFAULT_ICR_Z_RANGE,
    KEEP_SEGMENTS,
    LENGTH_SCALED,
    AxisBox,
    AxisMassLaw,
    KneeAxis,
    check_admissible,
    fourbar_icr_range,
    fourbar_sample,
    icr_at_extension,
)
from bipedknee.model.knee_descriptors import knee_descriptors

# Seed section II, written out here independently of the module.
THIGH_LENGTH, SHIN_LENGTH = 0.497, 0.501
THIGH_MASS, SHIN_MASS = 8.1, 3.48
THIGH_COM, SHIN_COM = 0.215, 0.215
THIGH_INERTIA, SHIN_INERTIA = 0.145, 0.058
TOTAL_MASS, HIP_HEIGHT, STANDING_HEIGHT = 66.51, 0.998, 1.623

SHIPPED = robots_directory() / "urdf" / "revolute.urdf"


def _dynamics(biped: Biped, rng: np.random.Generator, count: int = 4):
    """Mass matrix, gravity, torque map and Coriolis matrix at seeded random Theta, both stances."""
    out = []
    for stance in ("left", "right"):
        for _ in range(count):
            theta, rate = random_theta(rng), random_rate(rng)
            out.append(biped.mass_matrix(theta, stance=stance))
            out.append(biped.gravity_vector(theta, stance=stance))
            out.append(biped.torque_map(theta, stance=stance))
            out.append(biped.coriolis_matrix(theta, rate, stance=stance))
    return out


def _assert_same_dynamics(a: Biped, b: Biped, seed: int, tol: float = 1e-12) -> None:
    for got, want in zip(
        _dynamics(a, np.random.default_rng(seed)),
        _dynamics(b, np.random.default_rng(seed)),
        strict=True,
    ):
        np.testing.assert_allclose(got, want, rtol=tol, atol=tol)


# --------------------------------------------------------------------------- zero offsets
@pytest.mark.parametrize(
    "arguments",
    [
        {},
        {"knee_axis_x": 0, "knee_axis_z": 0},
        {"knee_axis_x": 0.0, "knee_axis_z": -0.0},
        {"knee_axis_x": -0.0, "knee_axis_z": 0.0, "thigh_mass": 8.1, "shin_mass": 3.48},
        {"thigh_com": 0.215, "shin_com": 0.215, "thigh_inertia": 0.145, "shin_inertia": 0.058},
    ],
)
def test_zero_offsets_render_the_shipped_urdf_byte_for_byte(arguments):
    assert bk.generate_urdf("revolute", **arguments).encode() == SHIPPED.read_bytes()


def test_nominal_axis_arguments_render_the_shipped_urdf():
    arguments = KneeAxis().xacro_arguments()
    assert arguments == {"knee_axis_x": 0.0, "knee_axis_z": 0.0}
    assert bk.generate_urdf("revolute", **arguments).encode() == SHIPPED.read_bytes()
    # the four-bar shares common.xacro, whose link macro gained a box offset
    shipped = (robots_directory() / "urdf" / "fourbar.urdf").read_bytes()
    assert bk.generate_urdf("fourbar").encode() == shipped


def test_zero_offsets_give_todays_dynamics(revolute):
    # through xacro (the arguments bypass the shipped file), with both mass laws
    _assert_same_dynamics(KneeAxis().load_biped(), revolute, seed=2101)
    _assert_same_dynamics(KneeAxis().load_biped(mass_law=LENGTH_SCALED), revolute, seed=2102)
    assert KneeAxis().load_biped().description.urdf == SHIPPED.read_text()


# --------------------------------------------------------------------------- a hand-written URDF
def _hand_written(dx: float, dz: float) -> str:
    """Today's URDF edited by hand for an axis dx forward and dz *down* from K_s: thigh
    0.497 + dz long, shin 0.501 - dz, the knee point, the foot and the shin's centre of mass kept
    where they are in the standing leg (all given in the shin frame, whose origin is the axis)."""
    root = ET.fromstring(SHIPPED.read_text())
    for side in ("left", "right"):
        joint = root.find(f"joint[@name='{side}_knee']/origin")
        joint.set("xyz", f"{dx!r} 0 {-(THIGH_LENGTH + dz)!r}")
        shin = root.find(f"link[@name='{side}_shin']/inertial/origin")
        shin.set("xyz", f"{-dx!r} 0 {-(SHIN_COM - dz)!r}")
        foot = root.find(f"joint[@name='{side}_foot_fixed']/origin")
        foot.set("xyz", f"{-dx!r} 0 {-(SHIN_LENGTH - dz)!r}")
        knee_point = root.find(f"joint[@name='{side}_knee_point_fixed']/origin")
        knee_point.set("xyz", f"{-dx!r} 0 {dz!r}")
    return ET.tostring(root, encoding="unicode")


@pytest.mark.parametrize("dx, dz", [(0.0, 0.04), (0.0, 0.09), (0.0, -0.03), (0.025, 0.0)])
def test_moved_axis_matches_a_urdf_written_by_hand(dx, dz):
    hand = Biped.from_urdf(_hand_written(dx, dz))
    moved = KneeAxis(dx, -dz).load_biped()
    _assert_same_dynamics(moved, hand, seed=2103)
    # the thigh is 0.497 + dz from hip to axis, the shin 0.501 - dz from axis to foot
    data = moved.model.createData()
    pin.forwardKinematics(moved.model, data, moved.state(np.zeros(5)).x)
    knee = data.oMi[moved.model.getJointId("left_knee")].translation[[0, 2]]
    hip = moved.state(np.zeros(5)).point("hip")
    np.testing.assert_allclose(hip - knee, [-dx, THIGH_LENGTH + dz], rtol=0, atol=1e-14)
    np.testing.assert_allclose(knee, [dx, SHIN_LENGTH - dz], rtol=0, atol=1e-14)


def test_moved_axis_changes_the_dynamics_where_it_should(revolute):
    rng = np.random.default_rng(2104)
    theta = random_theta(rng)
    moved = KneeAxis(0.0, -0.05).load_biped()
    # the mass matrix changes away from extension, the torque map (D_Gamma) does not
    assert np.max(np.abs(moved.mass_matrix(theta) - revolute.mass_matrix(theta))) > 1e-3
    np.testing.assert_array_equal(moved.torque_map(theta), revolute.torque_map(theta))
    # the knee stops keep their meaning on theta1 = q_shin - q_thigh
    limits, today = moved.joint_limits(), revolute.joint_limits()
    np.testing.assert_array_equal(limits.lower, today.lower)
    np.testing.assert_array_equal(limits.upper, today.upper)
    np.testing.assert_array_equal(moved.theta_rows(), revolute.theta_rows())
    # straight, the robots coincide: every body's centre of mass in the same place
    for biped in (moved, revolute):
        data = biped.model.createData()
        pin.centerOfMass(biped.model, data, biped.state(np.zeros(5)).x)
    np.testing.assert_allclose(
        moved.state(np.zeros(5)).com, revolute.state(np.zeros(5)).com, rtol=0, atol=1e-14
    )
    # and the knee point at theta1 = -1 rad lies where rotating about the moved axis puts it
    phi = 1.0
    state = moved.state(np.array([-phi, 0.0, 0.0, 0.0, 0.0]))  # stance shin vertical, thigh turned
    axis = np.array([0.0, SHIN_LENGTH - 0.05])
    hip = axis + np.array(
        [[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]]
    ) @ np.array([0.0, THIGH_LENGTH + 0.05])
    np.testing.assert_allclose(state.point("hip"), hip, rtol=0, atol=1e-14)


# --------------------------------------------------------------------------- mass law
def _random_axes(rng: np.random.Generator, count: int) -> list[KneeAxis]:
    axes = []
    while len(axes) < count:
        axis = DEFAULT_AXIS_BOX.axis(rng.uniform(0, 1, 2))
        if check_admissible(axis).admissible:
            axes.append(axis)
    return axes


def test_keep_law_keeps_66_51_kg_and_the_hip_height_for_random_admissible_designs(revolute):
    rng = np.random.default_rng(2105)
    straight = revolute.state(np.zeros(5))
    for axis in _random_axes(rng, 5):
        biped = axis.load_biped()
        np.testing.assert_allclose(biped.mass, TOTAL_MASS, rtol=1e-12)
        st = biped.state(np.zeros(5))
        np.testing.assert_allclose(st.point("hip"), [0.0, HIP_HEIGHT], rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            st.point("trunk_top"), [0.0, STANDING_HEIGHT], rtol=0, atol=1e-14
        )
        for side in ("left", "right"):
            np.testing.assert_allclose(
                st.point(f"{side}_knee_point"), [0.0, SHIN_LENGTH], rtol=0, atol=1e-14
            )
        np.testing.assert_allclose(st.com, straight.com, rtol=0, atol=1e-14)
        # every segment keeps its mass, its centre of mass in the standing leg and its inertia
        data = biped.model.createData()
        pin.forwardKinematics(biped.model, data, st.x)
        for joint, mass, com, inertia in (
            ("left_hip", THIGH_MASS, HIP_HEIGHT - THIGH_COM, THIGH_INERTIA),
            ("right_knee", SHIN_MASS, SHIN_LENGTH - SHIN_COM, SHIN_INERTIA),
        ):
            j = biped.model.getJointId(joint)
            got = biped.model.inertias[j]
            np.testing.assert_allclose(got.mass, mass, rtol=1e-15)
            np.testing.assert_allclose(got.inertia[1, 1], inertia, rtol=1e-15)
            np.testing.assert_allclose(
                data.oMi[j].act(got).lever[[0, 2]], [0.0, com], rtol=0, atol=1e-14
            )


def _stretch_by_points(mass: float, com: float, inertia: float, k: float):
    """Stretch by hand: the segment as two point masses m/2 at s -+ sqrt(I/m) (same mass, centre
    of mass and inertia), each element moved to k times its distance from the upper joint with
    k times its mass (the linear density kept); mass, centre and inertia summed again."""
    r = math.sqrt(inertia / mass)
    points = [(k * mass / 2, k * (com - r)), (k * mass / 2, k * (com + r))]
    total = sum(m for m, _ in points)
    centre = sum(m * s for m, s in points) / total
    return total, centre, sum(m * (s - centre) ** 2 for m, s in points)


@pytest.mark.parametrize("z", [-0.15, -0.04, 0.03, 0.16])
def test_length_law_stretches_each_segment_at_its_density(z):
    axis = KneeAxis(0.02, z)
    thigh, shin = LENGTH_SCALED.segments(axis)
    assert (thigh.length, shin.length) == (pytest.approx(0.497 - z), pytest.approx(0.501 + z))
    mass, com, inertia = _stretch_by_points(
        THIGH_MASS, THIGH_COM, THIGH_INERTIA, (THIGH_LENGTH - z) / THIGH_LENGTH
    )
    np.testing.assert_allclose([thigh.mass, thigh.com, thigh.inertia], [mass, com, inertia], 1e-13)
    # the shin: stretched from the axis, its centre of mass given from K_s (z below the axis)
    mass, com, inertia = _stretch_by_points(
        SHIN_MASS, SHIN_COM, SHIN_INERTIA, (SHIN_LENGTH + z) / SHIN_LENGTH
    )
    np.testing.assert_allclose([shin.mass, shin.com + z, shin.inertia], [mass, com, inertia], 1e-13)
    # the densities are the seed's
    np.testing.assert_allclose(thigh.mass / thigh.length, THIGH_MASS / THIGH_LENGTH, rtol=1e-13)
    np.testing.assert_allclose(shin.mass / shin.length, SHIN_MASS / SHIN_LENGTH, rtol=1e-13)


def test_length_law_robot_by_hand():
    rng = np.random.default_rng(2106)
    for axis in _random_axes(rng, 3):
        biped = axis.load_biped(mass_law=LENGTH_SCALED)
        change = 2 * axis.z * (SHIN_MASS / SHIN_LENGTH - THIGH_MASS / THIGH_LENGTH)
        np.testing.assert_allclose(biped.mass, TOTAL_MASS + change, rtol=1e-12)
        st = biped.state(np.zeros(5))
        np.testing.assert_allclose(st.point("hip"), [0.0, HIP_HEIGHT], rtol=0, atol=1e-14)
        # the model carries the law's segments: the shin's centre of mass 'com' below K_s
        thigh, shin = LENGTH_SCALED.segments(axis)
        data = biped.model.createData()
        pin.forwardKinematics(biped.model, data, st.x)
        for joint, segment, top in (
            ("left_hip", thigh, HIP_HEIGHT),
            ("left_knee", shin, SHIN_LENGTH),
        ):
            j = biped.model.getJointId(joint)
            inertia = biped.model.inertias[j]
            com = data.oMi[j].act(inertia).lever
            np.testing.assert_allclose(com[[0, 2]], [0.0, top - segment.com], atol=1e-14)
            np.testing.assert_allclose(inertia.mass, segment.mass, rtol=1e-14)
            np.testing.assert_allclose(inertia.inertia[1, 1], segment.inertia, rtol=1e-14)


# --------------------------------------------------------------------------- admissibility
def test_admissibility_reasons():
    assert check_admissible(KneeAxis()).admissible
    assert KneeAxis(0.01, -0.1).check().require() == KneeAxis(0.01, -0.1)
    outside = check_admissible(KneeAxis(0.2, -0.2))
    assert outside.checks == ("box",)
    assert [v.where for v in outside.violations] == ["knee_axis_x", "knee_axis_z"]
    np.testing.assert_allclose(
        [v.value for v in outside.violations],
        [0.2 - DEFAULT_AXIS_BOX.x_range[1], DEFAULT_AXIS_BOX.z_range[0] + 0.2],
        rtol=1e-12,
    )
    short = check_admissible(KneeAxis(0.0, 0.3), AxisBox((-0.1, 0.1), (-0.4, 0.4)))
    assert short.checks == ("segment",)
    np.testing.assert_allclose(short.violations[0].value, 0.197, rtol=1e-12)
    assert "thigh" in short.reasons[0] and "197.0 mm" in short.reasons[0]
    with pytest.raises(InadmissibleKnee, match="inadmissible single-axis knee") as info:
        outside.require()
    assert info.value.geometry == KneeAxis(0.2, -0.2) and len(info.value.violations) == 2
    # a segment of zero length has no mass law
    with pytest.raises(InvalidInput, match="between the hip and the foot"):
        LENGTH_SCALED.arguments(KneeAxis(0.0, -0.501))


def test_round_trips(revolute):
    for axis in (KneeAxis(0.031, -0.072), KneeAxis(-0.02, 0.05)):
        for law in (KEEP_SEGMENTS, LENGTH_SCALED):
            arguments = axis.xacro_arguments(law)
            assert KneeAxis.from_xacro_arguments(arguments) == axis
            biped = bk.load_biped("revolute", **arguments)
            np.testing.assert_allclose(KneeAxis.from_biped(biped).point, axis.point, atol=1e-14)
            assert biped.user_arguments == arguments
    assert KneeAxis.from_biped(revolute) == KneeAxis(0.0, 0.0)
    np.testing.assert_allclose(
        DEFAULT_AXIS_BOX.unit(DEFAULT_AXIS_BOX.axis([0.25, 0.75])), [0.25, 0.75], rtol=1e-12
    )


def test_input_validation(fourbar):
    for bad in (math.nan, math.inf, "0.1", None, True):
        with pytest.raises(InvalidInput):
            KneeAxis(bad, 0.0)
    with pytest.raises(InvalidInput, match="rule"):
        AxisMassLaw("scaled")
    for bad in ((0.1, -0.1), (0.0, math.nan), "ab", (0.0,)):
        with pytest.raises(InvalidInput, match="x_range"):
            AxisBox(bad, (-0.1, 0.1))
    with pytest.raises(InvalidInput, match="min_segment_length"):
        AxisBox((-0.1, 0.1), (-0.1, 0.1), min_segment_length=0.0)
    with pytest.raises(InvalidInput, match="axis"):
        check_admissible((0.0, 0.0))
    with pytest.raises(InvalidInput, match="box"):
        check_admissible(KneeAxis(), box=((0, 1), (0, 1)))
    with pytest.raises(InvalidInput, match="mass_law"):
        KneeAxis().xacro_arguments(mass_law="keep")
    with pytest.raises(InvalidInput, match="thigh_mass"):
        KneeAxis(0.0, -0.05).load_biped(mass_law=LENGTH_SCALED, thigh_mass=8.0)
    with pytest.raises(UnknownParameter):
        KneeAxis.from_xacro_arguments({"knee_axis_y": 0.0})
    with pytest.raises(InvalidInput, match="unit"):
        DEFAULT_AXIS_BOX.axis([0.5])
    with pytest.raises(InvalidInput, match="biped"):
        KneeAxis.from_biped(fourbar)
    with pytest.raises(InvalidInput, match="knee_axis_z"):
        bk.load_biped("revolute", knee_axis_z=math.nan)
    # the description itself refuses an axis beyond the leg and non-positive masses
    with pytest.raises(DescriptionError, match="no thigh"):
        bk.load_biped("revolute", knee_axis_z=0.6)
    with pytest.raises(DescriptionError, match="must be positive"):
        bk.load_biped("revolute", shin_inertia=-0.01)
    for bad in (0, -1, 1.5, True, (1 << 20) + 1):
        with pytest.raises(InvalidInput, match="designs"):
            fourbar_sample(designs=bad)
    with pytest.raises(InvalidInput, match="criteria"):
        fourbar_icr_range(criteria={"box_width": 0.08}, designs=4)
    with pytest.raises(InvalidInput, match="margin"):
        fourbar_icr_range(designs=4, margin=-0.01)


# --------------------------------------------------------------------------- the default box
def test_sample_is_the_four_bar_search_draw():
    from bipedknee.study.design import DesignSpace

    space = DesignSpace()
    from scipy.stats import qmc

    points = qmc.Sobol(8, scramble=True, seed=1).random(64)
    assert fourbar_sample(designs=64, seed=1) == [space.geometry(u) for u in points]


def test_default_box_contains_the_centre_of_every_admissible_four_bar_of_a_sample():
    """The search's own exploration (512 Sobol points, seed 1) and another draw of its box."""
    criteria = AdmissibilityCriteria()
    (x0, x1), (z0, z1) = DEFAULT_AXIS_BOX.x_range, DEFAULT_AXIS_BOX.z_range
    for designs, seed in ((512, 1), (1024, 21)):
        centres = [
            icr_at_extension(g)
            for g in fourbar_sample(criteria, designs, seed)
            if check_fourbar(g, criteria).admissible
        ]
        assert len(centres) > designs // 10
        for x, z in centres:
            assert x0 <= x <= x1 and z0 <= z <= z1, (designs, seed, x, z)
            assert check_admissible(KneeAxis(x, z)).admissible
    # the box reaches past 95 mm below K_s
    assert z0 < -0.095


def test_centre_at_extension_is_the_descriptors_and_the_bar_lines_meet_there():
    criteria = AdmissibilityCriteria()
    admissible = [g for g in fourbar_sample(criteria, 64, 3) if check_fourbar(g, criteria)]
    for geometry in [g for g in admissible if check_fourbar(g, criteria).admissible][:2]:
        centre = icr_at_extension(geometry)
        np.testing.assert_allclose(
            knee_descriptors(geometry).icr_at_extension, centre, rtol=0, atol=1e-15
        )
        # on both bar lines (cross products of the bars with the pivot-to-centre vectors)
        p = geometry.pivots
        for lower, upper in (("shin_pivot_b", "thigh_pivot_b"), ("shin_pivot_d", "thigh_pivot_d")):
            bar, to = p[upper] - p[lower], centre - p[lower]
            assert abs(bar[0] * to[1] - bar[1] * to[0]) < 1e-12


def test_icr_range_of_a_small_sample_by_hand():
    criteria = AdmissibilityCriteria()
    result = fourbar_icr_range(criteria, designs=128, seed=5, margin=0.02)
    centres = np.array(
        [
            g.pose(np.array([0.0])).icr[0]
            for g in fourbar_sample(criteria, 128, 5)
            if check_fourbar(g, criteria).admissible
        ]
    )
    assert result.admissible == len(centres) > 0
    np.testing.assert_array_equal(result.x_range, [centres[:, 0].min(), centres[:, 0].max()])
    np.testing.assert_array_equal(result.z_range, [centres[:, 1].min(), centres[:, 1].max()])
    np.testing.assert_allclose(result.box.z_range, np.add(result.z_range, [-0.02, 0.02]))
    np.testing.assert_allclose(result.box.x_range, np.add(result.x_range, [-0.02, 0.02]))
    np.testing.assert_allclose(icr_at_extension(result.extremes["lowest"])[1], result.z_range[0])
    assert "admissible four-bars of 128 Sobol points" in result.summary()


@pytest.mark.slow
def test_default_box_is_the_computed_range():
    result = fourbar_icr_range()
    for got, stored in (
        (result.x_range, DEFAULT_ICR_X_RANGE),
        (result.z_range, DEFAULT_ICR_Z_RANGE),
    ):
        # the stored extremes are the computed ones rounded outwards to 0.1 mm
        assert stored[0] <= got[0] < stored[0] + 1e-4
        assert stored[1] - 1e-4 < got[1] <= stored[1]
    np.testing.assert_allclose(
        DEFAULT_AXIS_BOX.z_range, np.add(DEFAULT_ICR_Z_RANGE, [-AXIS_BOX_MARGIN, AXIS_BOX_MARGIN])
    )
    np.testing.assert_allclose(result.box.z_range, DEFAULT_AXIS_BOX.z_range, atol=1e-4)
    np.testing.assert_allclose(result.box.x_range, DEFAULT_AXIS_BOX.x_range, atol=1e-4)


# --------------------------------------------------------------------------- a gait
def test_a_fore_aft_axis_walks_at_1_m_s():
    biped = KneeAxis(0.03, 0.0).load_biped()
    gait = bk.optimize_gait(biped, 1.0)
    assert gait.is_feasible()
    check = gait.check(biped)
    assert check.ok, check
    np.testing.assert_allclose(gait.speed, 1.0, rtol=1e-4)
    # the gait file names the robot by its arguments, which rebuild the same robot
    _assert_same_dynamics(gait.load_robot(), biped, seed=2107, tol=0.0)
