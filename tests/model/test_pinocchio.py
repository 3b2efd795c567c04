"""What Pinocchio users expect of a Biped: geometry models, a neutral configuration, a
RobotWrapper."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

# seed, section II [m]: thighs l2 = l3 = 0.497, trunk l5 = 0.625; shins l1 = l4 = 0.501 (revolute)
# or 0.497 plus the four-bar's l_e = 0.004 between the knee points (fourbar)
THIGH, TRUNK = 0.497, 0.625
STRAIGHT_LEG = {"revolute": 0.501 + THIGH, "fourbar": 0.497 + 0.004 + THIGH}


def _urdf_elements(biped, tag: str) -> dict[str, int]:
    """Number of ``<tag>`` elements per link, read from the URDF text."""
    root = ET.fromstring(biped.description.urdf)
    return {
        link.get("name"): len(link.findall(tag))
        for link in root.findall("link")
        if link.findall(tag)
    }


def _geometries_per_link(biped, geometry: pin.GeometryModel) -> dict[str, int]:
    out: dict[str, int] = {}
    for g in geometry.geometryObjects:
        name = biped.model.frames[g.parentFrame].name
        out[name] = out.get(name, 0) + 1
    return out


def test_visual_model_has_one_geometry_per_urdf_visual(biped):
    visual = biped.visual_model
    assert isinstance(visual, pin.GeometryModel)
    expected = _urdf_elements(biped, "visual")
    assert visual.ngeoms == sum(expected.values()) >= 10
    assert _geometries_per_link(biped, visual) == expected
    assert biped.visual_model is visual  # built once


def test_collision_model_stands_in_with_the_visuals(biped):
    assert _urdf_elements(biped, "collision") == {}  # the shipped robots declare none
    collision = biped.collision_model
    assert isinstance(collision, pin.GeometryModel)
    assert collision.ngeoms == biped.visual_model.ngeoms
    assert collision is not biped.visual_model


def test_neutral_is_standing_straight(biped):
    q0 = biped.neutral()
    assert q0.shape == (biped.model.nq,)
    np.testing.assert_allclose(biped.theta_rows("left") @ q0, 0.0, atol=1e-12)
    np.testing.assert_array_equal(biped.q0, q0)
    data = biped.model.createData()
    pin.framesForwardKinematics(biped.model, data, q0)

    def position(frame):
        return data.oMf[biped.frame_id(frame)].translation

    legs = biped.description.legs
    for side in ("left", "right"):
        np.testing.assert_allclose(position(legs[side].foot), 0.0, atol=1e-9)
    hip = position(biped.description.hip)
    np.testing.assert_allclose(hip, [0.0, 0.0, STRAIGHT_LEG[biped.name]], atol=1e-9)
    top = position(biped.description.trunk_top)
    np.testing.assert_allclose(top, [0.0, 0.0, STRAIGHT_LEG[biped.name] + TRUNK], atol=1e-9)
    for closure in biped.description.closures:  # the four-bar loops are closed
        gap = position(closure.frame1) - position(closure.frame2)
        np.testing.assert_allclose(gap, 0.0, atol=1e-9)


def test_robot_wrapper_is_the_same_robot(biped):
    robot = biped.robot_wrapper()
    assert isinstance(robot, pin.RobotWrapper)
    assert (robot.model.nq, robot.model.nv) == (biped.model.nq, biped.model.nv)
    assert robot.nq == biped.nx
    assert pin.computeTotalMass(robot.model) == pytest.approx(biped.mass, abs=1e-12)
    assert pin.computeTotalMass(robot.model) == pytest.approx(66.51, abs=1e-9)
    assert robot.visual_model.ngeoms == sum(_urdf_elements(biped, "visual").values())
    assert robot.collision_model.ngeoms == robot.visual_model.ngeoms
    np.testing.assert_array_equal(robot.q0, biped.neutral())
    # the wrapper's own algorithms agree with the biped's: the centre of mass standing
    com = robot.com(robot.q0)
    st = biped.state(np.zeros(5))
    np.testing.assert_allclose(com[[0, 2]], st.com, atol=1e-12)
    assert robot.data is not biped.data


def test_geometry_placements_follow_the_configuration(revolute):
    # the shin's visual sits between the knee and the foot of its leg, standing and bent
    robot = revolute.robot_wrapper()
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    theta = np.array([-0.6, 0.2, -0.1, -0.4, 0.15])
    for q in (robot.q0, revolute.configuration(theta)):
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata, q)
        pin.framesForwardKinematics(robot.model, data, q)
        shin = robot.visual_model.getGeometryId("left_shin_0")
        centre = gdata.oMg[shin].translation[[0, 2]]
        knee = data.oMf[revolute.frame_id("left_knee_point")].translation[[0, 2]]
        foot = data.oMf[revolute.frame_id("left_foot")].translation[[0, 2]]
        # the centre lies on the segment knee-foot
        along = (centre - foot) @ (knee - foot) / np.sum((knee - foot) ** 2)
        assert 0.0 < along < 1.0
        offset = centre - foot - along * (knee - foot)
        assert np.linalg.norm(offset) < 1e-9
