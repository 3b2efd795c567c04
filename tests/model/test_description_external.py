"""The descriptions seen by other libraries: yourdfpy (an independent URDF parser and forward
kinematics) and example-robot-data (a known-good URDF nobody here wrote)."""

import io

import numpy as np
import pytest
import yourdfpy

import bipedknee
from bipedknee.model.description import example_robot_data_path, tree_structure


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_yourdfpy_forward_kinematics_matches_pinocchio(robot):
    biped = bipedknee.load_biped(robot)
    urdf = yourdfpy.URDF.load(io.StringIO(biped.description.urdf), load_meshes=False)
    rng = np.random.default_rng(11)
    theta = np.array([-0.4, 0.2, -0.3, -0.7, 0.15]) + 0.05 * rng.standard_normal(5)
    x = biped.configuration(theta)
    joints = {name: x[biped.joint_index(name)] for name in urdf.actuated_joint_names}
    urdf.update_cfg(joints)
    points = biped.points(theta)
    hip = points["hip"]
    for name in ("left_foot", "right_foot", "trunk_top", "left_knee_point"):
        T = urdf.get_transform(name, "trunk")  # pose in the trunk frame (origin at the hip)
        # the trunk is rotated by q5 in the world; compare distances and the planar angle
        rel = points[name] - hip
        q5 = biped.absolute_angles(x)["trunk"]
        c, s = np.cos(q5), np.sin(q5)
        # world (x, z) = R(q5) (x_t, z_t) with a counterclockwise rotation about -y
        world = np.array([c * T[0, 3] - s * T[2, 3], s * T[0, 3] + c * T[2, 3]])
        np.testing.assert_allclose(world, rel, atol=1e-10)


def test_tree_structure_of_the_four_bar():
    biped = bipedknee.load_biped("fourbar")
    tree = {j[0]: j[2:] for j in tree_structure(biped.description) if j[1] == "revolute"}
    assert tree["left_bar_d_joint"] == ("left_thigh", "left_bar_d")
    assert tree["left_shin_joint"] == ("left_bar_d", "left_shin")
    assert tree["left_bar_b_joint"] == ("left_shin", "left_bar_b")
    # the cut joint (bar b on the thigh) is not in the tree: the closure element carries it
    assert all(child != "left_thigh" for _, child in tree.values() if _ == "left_bar_b")


def test_a_foreign_urdf_without_bipedknee_semantics_is_refused_clearly():
    path = example_robot_data_path("bolt")
    with pytest.raises(bipedknee.DescriptionError) as info:
        bipedknee.load_biped(path)
    assert "<bipedknee>" in str(info.value) and info.value.path == path


def test_unknown_example_robot():
    with pytest.raises(bipedknee.RobotNotFound) as info:
        example_robot_data_path("no-such-robot")
    assert "bolt" in info.value.valid
