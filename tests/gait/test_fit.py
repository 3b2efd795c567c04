"""A gait on the robot it belongs to: ``Gait.check_fit`` and its callers.

The two checks of :mod:`bipedknee.gait.fit`: the recorded description (name and xacro arguments,
or the URDF's elements and values), and the samples against the oracle's step on the robot
(its equations of motion). ``replay``, ``export_html``, ``simulate``, ``Gait.load(path,
robot=...)`` and ``bipedknee replay`` refuse a gait of another robot with a
:class:`~bipedknee.RobotMismatch` naming the check, and take it with ``check_robot=False`` /
``--any-robot``.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from _gaits import biped, gait

import bipedknee as bk
from bipedknee.cli import main
from bipedknee.gait.fit import FIT_TOLERANCE, check_fit
from bipedknee.model.description import robots_directory

ROBOTS = ("revolute", "fourbar")
OTHER = {"revolute": "fourbar", "fourbar": "revolute"}
#: Seed section II: thigh masses of the two robots [kg] (four-bar: 8.1 less the bars).
THIGH_MASS = {"revolute": 8.1, "fourbar": 7.5}


def _disguised(robot: str) -> dict:
    """The gait of ``robot`` whose record claims the other robot (its samples unchanged)."""
    data = gait(robot).to_dict()
    data["robot"] = OTHER[robot]
    return data


# ---------------------------------------------------------------------------- the check
@pytest.mark.parametrize("robot", ROBOTS)
def test_a_gait_fits_the_robot_it_was_computed_for(robot, tmp_path):
    check = gait(robot).check_fit(biped(robot))
    assert check.sample_disagreement < 1e-9  # its own samples: the same step to rounding
    path = gait(robot).save(tmp_path / "g.json")
    assert bk.Gait.load(path, robot=biped(robot)) == gait(robot)
    # the same robot rebuilt with its defaults given explicitly is the same description
    explicit = bk.load_biped(robot, thigh_mass=THIGH_MASS[robot])
    assert gait(robot).check_fit(explicit).sample_disagreement < 1e-9


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_other_robot_fails_the_description_check(robot, tmp_path):
    other = biped(OTHER[robot])
    with pytest.raises(bk.RobotMismatch) as info:
        gait(robot).check_fit(other)
    error = info.value
    assert (error.check, error.robot, error.gait_robot) == ("description", OTHER[robot], robot)
    assert np.isnan(error.disagreement) and "check_robot=False" in str(error)
    path = gait(robot).save(tmp_path / "g.json")
    with pytest.raises(bk.RobotMismatch, match="description check"):
        bk.Gait.load(path, robot=other)
    loaded = bk.Gait.load(path, robot=other, check_robot=False)  # on purpose: taken as is
    assert loaded.robot == OTHER[robot]
    np.testing.assert_array_equal(loaded.samples.torque, gait(robot).samples.torque)


@pytest.mark.parametrize("robot", ROBOTS)
def test_samples_of_another_robot_under_its_name_fail_the_dynamics_check(robot):
    """The record says the other robot, the samples are this one's: only the equations of
    motion tell (the torques of a 66.51 kg biped on another knee differ by tens of percent)."""
    disguised = bk.Gait.from_dict(_disguised(robot))
    with pytest.raises(bk.RobotMismatch) as info:
        disguised.check_fit(biped(OTHER[robot]))
    assert info.value.check == "dynamics" and info.value.disagreement > 0.1
    assert "equations of motion" in str(info.value)


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_heavier_thigh_is_another_robot_for_both_checks(robot):
    heavier = bk.load_biped(robot, thigh_mass=THIGH_MASS[robot] * 1.01)
    with pytest.raises(bk.RobotMismatch, match="xacro argument thigh_mass") as info:
        gait(robot).check_fit(heavier)
    assert info.value.check == "description"
    with pytest.raises(bk.RobotMismatch) as info:
        check_fit(gait(robot), heavier, description=False)
    # 1 % on 2 of 5 bodies: the accelerations move by a fraction of a percent, far above the
    # tolerance and far below the other robot's difference
    assert info.value.check == "dynamics" and FIT_TOLERANCE * 100 < info.value.disagreement < 0.1


@pytest.mark.parametrize("robot", ROBOTS)
def test_tampered_torques_fail_the_dynamics_check_on_their_own_robot(robot):
    data = gait(robot).to_dict()
    data["samples"]["torque"] = (np.array(data["samples"]["torque"]) * 1.001).tolist()
    with pytest.raises(bk.RobotMismatch, match=r"samples \(torque\)") as info:
        bk.Gait.from_dict(data).check_fit(biped(robot))
    np.testing.assert_allclose(info.value.disagreement, 1e-3, rtol=1e-6)


def test_a_recorded_urdf_is_compared_by_its_elements_and_values():
    """A gait that records the revolute robot as URDF text fits the built-in robot whatever the
    text's layout; a trunk 1 kg heavier in the text is named."""
    text = (robots_directory() / "urdf" / "revolute.urdf").read_text()
    data = gait("revolute").to_dict() | {"robot": "my_robot", "robot_urdf": text}
    relaid = ET.tostring(ET.fromstring(text), encoding="unicode")  # another layout, no comments
    for urdf in (text, relaid.replace('value="43.35"', 'value="43.350"')):
        gait_of_text = bk.Gait.from_dict(data | {"robot_urdf": urdf})
        assert gait_of_text.check_fit(biped("revolute")).sample_disagreement < 1e-9
    heavier = bk.Gait.from_dict(data | {"robot_urdf": text.replace('"43.35"', '"44.35"')})
    with pytest.raises(bk.RobotMismatch, match=r"<link name='trunk'> at <link/inertial/mass>"):
        heavier.check_fit(biped("revolute"))


def test_the_checks_inputs_are_checked(tmp_path):
    with pytest.raises(bk.InvalidInput):
        gait("revolute").check_fit("revolute")
    with pytest.raises(bk.InvalidInput):
        gait("revolute").check_fit(biped("revolute"), tolerance=0.0)
    path = gait("revolute").save(tmp_path / "g.json")
    with pytest.raises(bk.InvalidInput, match="check_robot"):
        bk.Gait.load(path, robot=biped("revolute"), check_robot="no")
    with pytest.raises(bk.InvalidInput, match="check_robot"):
        bk.simulate(gait("revolute"), check_robot=None)
    with pytest.raises(bk.InvalidInput, match="check_robot"):
        bk.export_html(gait("revolute"), tmp_path / "x.html", check_robot=1)


# ---------------------------------------------------------------------------- the callers
def test_simulate_refuses_the_other_robot_and_takes_it_on_purpose():
    """The revolute gait on the four-bar robot: refused by both checks; with the override the
    simulation runs (and cannot follow it: the knee leaves the four-bar's range, an
    AssemblyError, not a RobotMismatch). The four-bar gait on the revolute robot simulates, on
    another orbit than on its own robot."""
    with pytest.raises(bk.RobotMismatch, match="description check"):
        bk.simulate(gait("revolute"), steps=2, robot=biped("fourbar"))
    disguised = bk.Gait.from_dict(_disguised("revolute"))
    with pytest.raises(bk.RobotMismatch, match="dynamics check"):
        bk.simulate(disguised, steps=2)  # its own record: the four-bar robot
    with pytest.raises(bk.AssemblyError, match="outside the interpolated range"):
        bk.simulate(gait("revolute"), steps=2, robot=biped("fourbar"), check_robot=False)
    with pytest.raises(bk.RobotMismatch, match="description check"):
        bk.simulate(gait("fourbar"), steps=2, robot=biped("revolute"))
    forced = bk.simulate(gait("fourbar"), steps=2, robot=biped("revolute"), check_robot=False)
    own = bk.simulate(gait("fourbar"), steps=2)
    assert not forced.fell
    assert abs(forced.sigma_minus_squared[0] / own.sigma_minus_squared[0] - 1) > 0.01


def test_replay_and_export_refuse_the_other_robot_before_anything_starts(tmp_path):
    page = tmp_path / "walk.html"
    for robot in (biped("fourbar"), "fourbar"):
        with pytest.raises(bk.RobotMismatch, match="description check"):
            bk.export_html(gait("revolute"), page, robot=robot, steps=1, fps=5)
        with pytest.raises(bk.RobotMismatch, match="description check"):
            bk.replay(gait("revolute"), robot=robot)  # no server: refused first
    disguised = bk.Gait.from_dict(_disguised("revolute"))
    with pytest.raises(bk.RobotMismatch, match="dynamics check"):
        bk.export_html(disguised, page, steps=1, fps=5)
    assert not page.exists()
    written = bk.export_html(disguised, page, steps=1, fps=5, check_robot=False)
    assert written == page and page.stat().st_size > 100_000


def test_the_command_line_refuses_in_one_line_and_shows_with_any_robot(tmp_path, capfd):
    """``bipedknee replay``: the revolute gait recorded as the four-bar robot's exits 2 with one
    line and writes nothing; ``--any-robot`` writes the page; ``--robot-arg`` that changes the
    robot is a description mismatch."""
    path = tmp_path / "disguised.json"
    path.write_text(json.dumps(_disguised("revolute")))
    page = tmp_path / "walk.html"
    argv = ["replay", str(path), "--html", str(page), "--steps", "1", "--fps", "5"]
    assert main(argv) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "dynamics check" in err and "--any-robot" in err
    assert not page.exists()
    assert main([*argv, "--any-robot"]) == 0
    assert page.is_file() and capfd.readouterr().err == ""
    own = gait("revolute").save(tmp_path / "own.json")
    heavier = ["replay", str(own), "--html", str(page), "--robot-arg", "thigh_mass=9"]
    assert main(heavier) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "xacro argument thigh_mass is 8.1 in the gait, 9.0" in err
