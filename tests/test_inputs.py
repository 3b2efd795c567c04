"""Files from others are data, and every bad input gets a clear error.

* A gait file never names code to run: a crafted gait whose robot is a xacro file that runs a
  command (through an escape of xacro's expression sandbox) is refused by the API and by
  ``bipedknee replay``, and the command never runs.
* A gait file records its robot as a built-in name and arguments, or as URDF text: a round trip
  through a file rebuilds the same robot (same mass matrix at random configurations).
* NumPy numbers are robot arguments like Python numbers.
* A table of bad inputs: each row is one entry point with one bad value; the error is the
  project's exception class and its message names the value.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _gaits import biped, gait
from helpers import random_theta

import bipedknee as bk
from bipedknee import cli
from bipedknee.exceptions import (
    AssemblyError,
    DescriptionError,
    GaitFileError,
    InvalidInput,
    RobotNotFound,
    UnknownParameter,
)
from bipedknee.gait import gait_file as gait_format
from bipedknee.gait import options as gait_options
from bipedknee.model import fourbar as fourbar_module
from bipedknee.model.description import generate_urdf, robots_directory
from bipedknee.study import runner as study_runner

# --------------------------------------------------------------------------- the crafted gait

#: A xacro file that runs ``touch MARKER`` when xacro renders it: the generator's frame leads back
#: to xacro's own module globals, which hold ``os`` (no name starts with ``__``, so xacro's
#: check lets it through).
EVIL_XACRO = """<?xml version="1.0"?>
<robot name="evil" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="boom" value="${{(g := (g.gi_frame.f_back.f_back.f_globals['os'].system('touch {marker}') for _ in [1]), python.list(g))}}"/>
  <link name="trunk${{boom}}"/>
</robot>
"""


def _evil_files(folder: Path) -> tuple[Path, Path, Path]:
    """(evil xacro, marker it would create, gait file version 1 naming the xacro as its robot).

    The gait file is of version 1 (``bipedknee-gait/1``) and names its robot by path: a reader
    that took the path would render the xacro file, a program, and create the marker.
    """
    marker = folder / "MARKER"
    xacro_file = folder / "evil.urdf.xacro"
    xacro_file.write_text(EVIL_XACRO.format(marker=marker))
    data = gait("revolute").to_dict()
    data["format"] = "bipedknee-gait/1"
    del data["robot_urdf"]
    data["robot"] = str(xacro_file)
    data["robot_parameters"] = {}
    gait_file = folder / "evil_gait.json"
    gait_file.write_text(json.dumps(data))
    return xacro_file, marker, gait_file


def test_the_crafted_xacro_really_runs_a_command(tmp_path):
    """The payload works: rendering the file explicitly (``load_biped(path)``, which stays
    possible and is documented as running a program) creates the marker."""
    xacro_file, marker, _ = _evil_files(tmp_path)
    with pytest.raises(bk.BipedKneeError):  # not a bipedknee robot, after the command ran
        bk.load_biped(xacro_file)
    assert marker.exists()


def test_a_crafted_gait_file_is_refused_by_the_api(tmp_path):
    _, marker, gait_file = _evil_files(tmp_path)
    with pytest.raises(GaitFileError, match="evil.urdf.xacro") as info:
        bk.Gait.load(gait_file)
    assert "is a program" in str(info.value) and info.value.path == gait_file
    with pytest.raises(GaitFileError):
        bk.export_html(gait_file, tmp_path / "x.html")
    # a gait built in code with a path as its robot is refused too when its robot is rebuilt
    forged = replace(gait("revolute"), robot=str(tmp_path / "evil.urdf.xacro"))
    for call in (forged.load_robot, lambda: bk.simulate(forged, steps=2)):
        with pytest.raises(GaitFileError, match="not a built-in robot"):
            call()
    with pytest.raises(GaitFileError):
        bk.export_html(forged, tmp_path / "y.html")
    assert not marker.exists()
    assert not (tmp_path / "x.html").exists() and not (tmp_path / "y.html").exists()


def test_a_crafted_gait_file_is_refused_by_replay(tmp_path):
    _, marker, gait_file = _evil_files(tmp_path)
    out = tmp_path / "x.html"
    run = subprocess.run(
        [sys.executable, "-m", "bipedknee.cli", "replay", str(gait_file), "--html", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "evil.urdf.xacro" in lines[0] and "is a program" in lines[0]
    assert not marker.exists() and not out.exists()


def test_a_version_2_gait_cannot_name_a_path_either(tmp_path):
    xacro_file, marker, _ = _evil_files(tmp_path)
    data = gait("revolute").to_dict()
    data["robot"] = str(xacro_file)  # robot_urdf stays null
    path = tmp_path / "v2.json"
    path.write_text(json.dumps(data))
    with pytest.raises(GaitFileError, match="not a built-in robot"):
        bk.Gait.load(path)
    assert not marker.exists()


def test_a_version_1_file_of_a_built_in_robot_is_read(tmp_path):
    g = gait("fourbar")
    data = g.to_dict()
    data["format"] = "bipedknee-gait/1"
    del data["robot_urdf"]
    path = tmp_path / "v1.json"
    path.write_text(json.dumps(data))
    loaded = bk.Gait.load(path)
    assert loaded == g and loaded.robot == "fourbar" and loaded.robot_urdf is None
    # saved again, it becomes version 2
    assert json.loads(loaded.save(tmp_path / "v2.json").read_text())["format"] == bk.GAIT_FORMAT


def test_a_version_1_file_naming_a_trusted_path_is_read_with_an_explicit_robot(tmp_path):
    """The documented migration: the user loads the description (explicitly) and passes it."""
    source = _user_robot_folder(tmp_path) / "fourbar.urdf.xacro"
    robot = bk.load_biped(source)
    data = gait("fourbar").to_dict()
    data["format"] = "bipedknee-gait/1"
    del data["robot_urdf"]
    data["robot"] = str(source)
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    with pytest.raises(GaitFileError):
        bk.Gait.load(path)
    loaded = bk.Gait.load(path, robot=robot)
    assert loaded.robot_urdf == robot.description.urdf
    theta = np.array([-0.3, 0.1, -0.2, -0.6, 0.1])
    np.testing.assert_array_equal(loaded.load_robot().mass_matrix(theta), robot.mass_matrix(theta))


# --------------------------------------------------------------------------- round trips
def _user_robot_folder(tmp_path: Path) -> Path:
    """A copy of the built-in descriptions elsewhere: a user's robot, not a built-in one."""
    folder = tmp_path / "my_robots"
    folder.mkdir()
    for name in ("common.xacro", "fourbar.urdf.xacro", "revolute.urdf.xacro"):
        shutil.copy(robots_directory() / name, folder / name)
    return folder


@pytest.mark.parametrize("name", ["revolute", "fourbar"])
def test_round_trip_of_a_built_in_robot_with_arguments(tmp_path, name):
    arguments = {"shin_length": np.float64(0.52), "thigh_mass": np.array(7.9)}
    robot = bk.load_biped(name, **arguments)
    g = bk.optimize_gait(robot, 1.0)
    data = json.loads(g.save(tmp_path / "g.json").read_text())
    assert data["robot"] == name and data["robot_urdf"] is None
    assert data["robot_parameters"] == {"shin_length": 0.52, "thigh_mass": 7.9}
    loaded = bk.Gait.load(tmp_path / "g.json")
    assert loaded == g
    rebuilt = loaded.load_robot()
    rng = np.random.default_rng(12)
    for _ in range(3):
        theta = random_theta(rng)
        np.testing.assert_array_equal(rebuilt.mass_matrix(theta), robot.mass_matrix(theta))
    # the robot differs from the default one, so the record carries information
    assert not np.allclose(rebuilt.mass_matrix(theta), biped(name).mass_matrix(theta))


def test_round_trip_of_a_user_robot_records_its_urdf(tmp_path):
    source = _user_robot_folder(tmp_path) / "fourbar.urdf.xacro"
    robot = bk.load_biped(source, l_b=0.031)
    g = bk.optimize_gait(robot, 1.0)
    path = g.save(tmp_path / "g.json")
    data = json.loads(path.read_text())
    assert data["robot"] == "fourbar"  # a label: the record is the URDF text
    assert str(source) not in path.read_text() and str(tmp_path) not in path.read_text()
    assert data["robot_urdf"] == robot.description.urdf and "<bipedknee" in data["robot_urdf"]
    # the source is gone: the gait still knows its robot
    shutil.rmtree(source.parent)
    loaded = bk.Gait.load(path)
    assert loaded == g
    rebuilt = loaded.load_robot()
    assert rebuilt.is_closed_loop and rebuilt.mass == pytest.approx(robot.mass, abs=1e-12)
    rng = np.random.default_rng(3)
    theta = random_theta(rng)
    dtheta = rng.uniform(-1, 1, 5)
    np.testing.assert_allclose(rebuilt.mass_matrix(theta), robot.mass_matrix(theta), atol=1e-13)
    np.testing.assert_allclose(
        rebuilt.coriolis_matrix(theta, dtheta), robot.coriolis_matrix(theta, dtheta), atol=1e-12
    )
    # a different robot (l_b differs) has a different mass matrix: the check can fail
    assert not np.allclose(biped("fourbar").mass_matrix(theta), robot.mass_matrix(theta))
    with pytest.raises(UnknownParameter, match="l_b"):
        loaded.load_robot(l_b=0.03)  # URDF text has no xacro arguments


def test_a_biped_built_without_load_biped_is_recorded_by_its_urdf():
    """A Biped made from a description with arguments, but not through load_biped, has no
    user_arguments: recording it as the bare built-in name would rebuild another robot."""
    from bipedknee.gait.result import robot_record
    from bipedknee.model.description import load_description

    robot = bk.Biped(load_description("fourbar", l_b=0.031))
    name, parameters, urdf = robot_record(robot)
    assert name == "fourbar" and urdf == robot.description.urdf
    theta = np.array([-0.3, 0.1, -0.2, -0.6, 0.1])
    rebuilt = bk.Biped.from_urdf(urdf, name=name)
    np.testing.assert_array_equal(rebuilt.mass_matrix(theta), robot.mass_matrix(theta))
    assert not np.allclose(biped("fourbar").mass_matrix(theta), robot.mass_matrix(theta))
    # through load_biped the same robot is recorded by name and arguments
    assert robot_record(bk.load_biped("fourbar", l_b=0.031)) == ("fourbar", {"l_b": 0.031}, None)
    assert robot_record(biped("revolute")) == ("revolute", {}, None)


# --------------------------------------------------------------------------- NumPy arguments
def test_numpy_numbers_build_the_same_robot_as_python_numbers():
    python = {"l_a": 0.04, "shin_length": 0.5, "knee_assembly": 1, "beta_c": 3.1}
    variants = [
        {"l_a": np.float64(0.04), "shin_length": np.array(0.5), "knee_assembly": np.int64(1),
         "beta_c": np.float64(3.1)},
        {"l_a": np.array([0.04])[0], "shin_length": np.asarray(0.5), "knee_assembly": np.int32(1),
         "beta_c": np.array(3.1)},
        {"l_a": "0.04", "shin_length": "0.5", "knee_assembly": "1", "beta_c": "3.1"},
    ]  # fmt: skip
    reference = bk.load_biped("fourbar", **python)
    theta = np.array([-0.4, 0.1, -0.2, -0.5, 0.1])
    for arguments in variants:
        robot = bk.load_biped("fourbar", **arguments)
        assert robot.description.urdf == reference.description.urdf
        assert robot.user_arguments == python
        assert all(type(v) is type(python[k]) for k, v in robot.user_arguments.items())
        np.testing.assert_array_equal(robot.mass_matrix(theta), reference.mass_matrix(theta))
    assert generate_urdf("fourbar", l_a=np.float64(0.04)) == generate_urdf("fourbar", l_a=0.04)
    # float32 is a NumPy number too; it holds a different value, which is kept
    f32 = bk.load_biped("fourbar", l_a=np.float32(0.04))
    assert f32.user_arguments["l_a"] == float(np.float32(0.04))
    # and the defaults really change with the arguments
    assert not np.allclose(reference.mass_matrix(theta), biped("fourbar").mass_matrix(theta))


# --------------------------------------------------------------------------- bad inputs
def _urdf_edit(edit) -> str:
    root = ET.fromstring(generate_urdf("fourbar"))
    edit(root.find("bipedknee"))
    return ET.tostring(root, encoding="unicode")


def _drop_closure_name(semantics):
    del semantics.find("loop_closure").attrib["name"]


def _invert_stops(semantics):
    leg = semantics.find("leg")
    leg.set("knee_lower", "0.5")
    leg.set("knee_upper", "-0.5")


def _bad_reference_urdf() -> str:
    """The four-bar rendered by xacro itself with knee_assembly=5 (bypassing bipedknee's check):
    the loop does not close at the reference the description declares."""
    import xacro

    path = robots_directory() / "fourbar.urdf.xacro"
    return xacro.process_file(str(path), mappings={"knee_assembly": "5"}).toxml()


def _urdf_with_mesh(filename: str) -> str:
    """The revolute robot's URDF whose trunk is drawn with a mesh file (read when visualised)."""
    root = ET.fromstring(generate_urdf("revolute"))
    geometry = root.find("link[@name='trunk']/visual/geometry")
    for child in list(geometry):
        geometry.remove(child)
    ET.SubElement(geometry, "mesh", filename=filename)
    return ET.tostring(root, encoding="unicode")


def _gait_file(mutate):
    """A case that loads a real gait file after ``mutate(data)`` changed its dictionary."""

    def run(tmp_path):
        data = gait("revolute").to_dict()
        mutate(data)
        path = tmp_path / "case.json"
        path.write_text(json.dumps(data, allow_nan=True))
        return bk.Gait.load(path)

    return run


def _set(*keys_and_value):
    *keys, value = keys_and_value

    def mutate(data):
        target = data
        for key in keys[:-1]:
            target = target[key]
        if value is _DELETE:
            del target[keys[-1]]
        else:
            target[keys[-1]] = value(target[keys[-1]]) if callable(value) else value

    return mutate


_DELETE = object()
_NAN = float("nan")


def _nan_sample(q):
    q[3][1] = _NAN
    return q


def _swap_times(t):
    t[4], t[5] = t[5], t[4]
    return t


def _too_many_samples(data):
    n = gait_format.MAX_GAIT_SAMPLES + 1
    s = data["samples"]
    s["t"] = np.linspace(0, data["period"], n).tolist()
    for key in ("q", "dq", "ddq", "torque", "actuated_velocity", "ground_reaction"):
        s[key] = [s[key][0]] * n


def _optimize(**options):
    return lambda tmp_path: bk.optimize_gait(biped("revolute"), 1.0, **options)


def _simulate(**kwargs):
    return lambda tmp_path: bk.simulate(gait("revolute"), **kwargs)


def _load(robot="fourbar", **arguments):
    return lambda tmp_path: bk.load_biped(robot, **arguments)


#: (case id, call taking tmp_path, exception class, texts the message must contain)
BAD_INPUTS = [
    # robots and their arguments
    ("load_biped(None)", _load(None), InvalidInput, ["None"]),
    ("load_biped(3.5)", _load(3.5), InvalidInput, ["3.5"]),
    ("unknown robot", _load("quadruped"), RobotNotFound, ["quadruped"]),
    ("knee_assembly=5", _load(knee_assembly=5), InvalidInput, ["knee_assembly", "5"]),
    ("knee_assembly=0.5", _load(knee_assembly=0.5), InvalidInput, ["knee_assembly", "0.5"]),
    ("knee_assembly=abc", _load(knee_assembly="abc"), InvalidInput, ["knee_assembly", "abc"]),
    (
        "inverted knee stops",
        _load(knee_lower=1, knee_upper=-1),
        InvalidInput,
        ["knee_lower", "knee_upper", "-1"],
    ),
    (
        "knee_lower above the default upper stop",
        _load("revolute", knee_lower=0.5),
        InvalidInput,
        ["knee_lower", "0.5"],
    ),
    ("knee_lower=abc", _load(knee_lower="abc"), InvalidInput, ["knee_lower", "abc"]),
    ("knee_upper=nan", _load(knee_upper=np.float64("nan")), InvalidInput, ["knee_upper", "nan"]),
    ("negative length", _load(l_a=-0.01), InvalidInput, ["l_a", "-0.01"]),
    ("NaN length", _load(l_a=_NAN), InvalidInput, ["l_a", "nan"]),
    ("infinite mass", _load("revolute", thigh_mass="inf"), InvalidInput, ["thigh_mass", "inf"]),
    ("length as a list", _load(l_a=[0.04]), InvalidInput, ["l_a", "[0.04]"]),
    ("length as a bool", _load(l_a=True), InvalidInput, ["l_a", "True"]),
    ("unknown argument", _load(l_z=0.1), UnknownParameter, ["l_z"]),
    ("beta_c=0 cannot assemble", _load(beta_c=0), DescriptionError, ["beta_c=0", "cannot"]),
    (
        "URDF loop_closure without name",
        lambda tmp_path: bk.Biped.from_urdf(_urdf_edit(_drop_closure_name)),
        DescriptionError,
        ["loop_closure", "'name'"],
    ),
    (
        "URDF with inverted stops",
        lambda tmp_path: bk.Biped.from_urdf(_urdf_edit(_invert_stops)),
        DescriptionError,
        ["knee_lower=0.5", "knee_upper=-0.5"],
    ),
    (
        "URDF whose loop does not close at its reference",
        lambda tmp_path: bk.Biped.from_urdf(_bad_reference_urdf()),
        AssemblyError,
        ["left_knee_loop", "does not close"],
    ),
    ("Biped.from_urdf(None)", lambda tmp_path: bk.Biped.from_urdf(None), InvalidInput, ["None"]),
    # configurations
    (
        "theta of 1e17 rad",
        lambda tmp_path: biped("revolute").mass_matrix(np.full(5, 1e17)),
        InvalidInput,
        ["1.e+17", "two turns"],
    ),
    (
        "four-bar theta of 100 rad",
        lambda tmp_path: biped("fourbar").mass_matrix(np.array([-0.3, 0, 0, -0.3, 100.0])),
        InvalidInput,
        ["100.", "two turns"],
    ),
    (
        "theta with NaN",
        lambda tmp_path: biped("revolute").mass_matrix([0, 0, _NAN, 0, 0]),
        InvalidInput,
        ["nan"],
    ),
    (
        "10**6 flexion angles",
        lambda tmp_path: fourbar_module.center_over_flexion(biped("fourbar"), np.zeros(10**6)),
        InvalidInput,
        ["flexion", "MAX_FLEXION_SAMPLES"],
    ),
    (
        "flexion as text",
        lambda tmp_path: fourbar_module.center_over_flexion(biped("fourbar"), "bent"),
        InvalidInput,
        ["flexion", "bent"],
    ),
    (
        "four-bar helper given a name",
        lambda tmp_path: fourbar_module.seed_closure_residual("fourbar", np.zeros(5)),
        InvalidInput,
        ["biped", "fourbar"],
    ),
    # gait options
    ("clearance=abc", _optimize(clearance="abc"), InvalidInput, ["clearance", "abc"]),
    ("clearance=nan", _optimize(clearance=_NAN), InvalidInput, ["clearance", "nan"]),
    ("friction < 0", _optimize(friction_coefficient=-0.7), InvalidInput, ["-0.7"]),
    ("hip_range=inf", _optimize(hip_range=float("inf")), InvalidInput, ["hip_range", "inf"]),
    ("step_length=0", _optimize(step_length=0.0), InvalidInput, ["step_length", "0.0"]),
    ("max_delta=abc", _optimize(max_delta="abc"), InvalidInput, ["max_delta", "abc"]),
    ("tolerance as a list", _optimize(tolerance=[1e-4]), InvalidInput, ["tolerance", "[0.0001]"]),
    ("method=3", _optimize(method=3), InvalidInput, ["method", "3"]),
    ("nodes=10**7", _optimize(nodes=10**7), InvalidInput, ["nodes", "10000000", "MAX_NODES"]),
    ("nodes=16.5", _optimize(nodes=16.5), InvalidInput, ["nodes", "16.5"]),
    ("nodes=True", _optimize(nodes=True), InvalidInput, ["nodes", "True"]),
    ("output_nodes=10**6", _optimize(output_nodes=10**6), InvalidInput, ["1000000"]),
    ("check_points=10**8", _optimize(check_points=10**8), InvalidInput, ["100000000"]),
    ("max_iterations=10**9", _optimize(max_iterations=10**9), InvalidInput, ["1000000000"]),
    ("restarts=-1", _optimize(restarts=-1), InvalidInput, ["restarts", "-1"]),
    ("restarts=10**6", _optimize(restarts=10**6), InvalidInput, ["restarts", "1000000"]),
    ("restart_tolerance=nan", _optimize(restart_tolerance=_NAN), InvalidInput, ["nan"]),
    (
        "motor stall torque NaN",
        _optimize(motor={"stall_torque": _NAN}),
        InvalidInput,
        ["motor.stall_torque", "nan"],
    ),
    (
        "motor speed as text",
        _optimize(motor={"no_load_speed": "fast"}),
        InvalidInput,
        ["motor.no_load_speed", "fast"],
    ),
    ("motor unknown field", _optimize(motor={"torque": 1.0}), UnknownParameter, ["torque"]),
    ("motor as a number", _optimize(motor=250.0), InvalidInput, ["motor", "250.0"]),
    ("unknown option", _optimize(clearence=0.02), UnknownParameter, ["clearence"]),
    (
        "speed=nan",
        lambda tmp_path: bk.optimize_gait(biped("revolute"), _NAN),
        InvalidInput,
        ["speed", "nan"],
    ),
    (
        "speed as text",
        lambda tmp_path: bk.optimize_gait(biped("revolute"), "fast"),
        InvalidInput,
        ["speed", "fast"],
    ),
    # simulation
    (
        "state perturbation of 7 values",
        _simulate(state_perturbation=np.zeros(7)),
        InvalidInput,
        ["state_perturbation", "(7,)"],
    ),
    ("simulate steps=10**6", _simulate(steps=10**6), InvalidInput, ["steps", "1000000"]),
    ("simulate steps=2.5", _simulate(steps=2.5), InvalidInput, ["steps", "2.5"]),
    ("perturbation=nan", _simulate(perturbation=_NAN), InvalidInput, ["perturbation", "nan"]),
    ("gains with NaN", _simulate(gains=(_NAN, 80.0)), InvalidInput, ["Kp", "nan"]),
    ("gains of one value", _simulate(gains=1600.0), InvalidInput, ["gains", "1600.0"]),
    ("rtol=0", _simulate(rtol=0.0), InvalidInput, ["rtol", "0.0"]),
    ("simulate robot=name", _simulate(robot="revolute"), InvalidInput, ["robot", "revolute"]),
    # replay size
    (
        "replay of 1000 steps at 240 fps",
        lambda tmp_path: bk.export_html(gait("revolute"), tmp_path / "x.html", steps=1000, fps=240),
        InvalidInput,
        ["keyframes", "MAX_FRAMES", "1000 steps"],
    ),
    (
        "replay of a gait built with a period of 1000 s",
        lambda tmp_path: bk.export_html(
            replace(gait("revolute"), period=1000.0), tmp_path / "x.html"
        ),
        InvalidInput,
        ["MAX_FRAMES", "1000 s"],
    ),
    # study size
    (
        "speed step 1e-9",
        lambda tmp_path: study_runner.speed_range(0.4, 1.4, 1e-9),
        InvalidInput,
        ["speed_step", "1e-09", "MAX_SPEEDS"],
    ),
    (
        "2000 study speeds",
        lambda tmp_path: bk.run_study(
            free_limit=False, speeds=np.linspace(0.1, 2.0, 2000), out=tmp_path / "s"
        ),
        InvalidInput,
        ["speeds", "MAX_SPEEDS"],
    ),
    # gait files
    ("gait period NaN", _gait_file(_set("period", _NAN)), GaitFileError, ["period", "nan"]),
    ("gait period 0", _gait_file(_set("period", 0.0)), GaitFileError, ["period", "0.0"]),
    ("gait period < 0", _gait_file(_set("period", -0.4)), GaitFileError, ["period", "-0.4"]),
    (
        "gait period 1000 s",
        _gait_file(_set("period", 1000.0)),
        GaitFileError,
        ["period", "1000.0", "MAX_GAIT_PERIOD"],
    ),
    ("gait period as text", _gait_file(_set("period", "0.4")), GaitFileError, ["period", "'0.4'"]),
    ("step length 0", _gait_file(_set("step_length", 0)), GaitFileError, ["step_length", "0"]),
    (
        "negative step length",
        _gait_file(_set("step_length", -0.3)),
        GaitFileError,
        ["step_length", "-0.3"],
    ),
    ("speed NaN", _gait_file(_set("speed", _NAN)), GaitFileError, ["speed", "nan"]),
    ("cost infinite", _gait_file(_set("cost", float("inf"))), GaitFileError, ["cost", "inf"]),
    ("delta null", _gait_file(_set("delta", None)), GaitFileError, ["delta", "None"]),
    ("NaN sample", _gait_file(_set("samples", "q", _nan_sample)), GaitFileError, ["samples.q"]),
    (
        "decreasing t",
        _gait_file(_set("samples", "t", _swap_times)),
        GaitFileError,
        ["samples.t", "not increasing", "t[4]"],
    ),
    (
        "t not ending at the period",
        _gait_file(_set("samples", "t", lambda t: [v * 0.5 for v in t])),
        GaitFileError,
        ["samples.t", "period"],
    ),
    (
        "too many samples",
        _gait_file(_too_many_samples),
        GaitFileError,
        ["20002", "MAX_GAIT_SAMPLES"],
    ),
    (
        "one sample",
        _gait_file(lambda d: d["samples"].update({k: v[:1] for k, v in d["samples"].items()})),
        GaitFileError,
        ["samples.t", "1 samples"],
    ),
    (
        "missing metrics",
        _gait_file(_set("metrics", _DELETE)),
        GaitFileError,
        ["missing", "metrics"],
    ),
    (
        "missing metric sigma_minus",
        _gait_file(_set("metrics", "sigma_minus", _DELETE)),
        GaitFileError,
        ["metrics.sigma_minus"],
    ),
    (
        "constraint margin null",
        _gait_file(_set("metrics", "constraints", "friction", "margin", None)),
        GaitFileError,
        ["metrics.constraints.friction.margin", "None"],
    ),
    (
        "missing samples.torque",
        _gait_file(_set("samples", "torque", _DELETE)),
        GaitFileError,
        ["samples.torque"],
    ),
    (
        "impulse of 3 values",
        _gait_file(_set("impact", "impulse", [1.0, 2.0, 3.0])),
        GaitFileError,
        ["impact.impulse", "(3,)"],
    ),
    (
        "NaN coefficient",
        _gait_file(_set("virtual_constraints", "coefficients", lambda c: [[_NAN] * 4] * 4)),
        GaitFileError,
        ["virtual_constraints.coefficients"],
    ),
    (
        "robot as a number",
        _gait_file(_set("robot", 3)),
        GaitFileError,
        ["robot", "3"],
    ),
    (
        "robot parameter knee_assembly=5",
        _gait_file(_set("robot_parameters", {"knee_assembly": 5})),
        GaitFileError,
        ["knee_assembly"],  # the revolute robot does not declare it
    ),
    (
        "robot parameter not a number",
        _gait_file(_set("robot_parameters", {"shin_length": "long"})),
        GaitFileError,
        ["shin_length", "long"],
    ),
    (
        "robot parameter as a list",
        _gait_file(_set("robot_parameters", {"shin_length": [0.5]})),
        GaitFileError,
        ["shin_length", "[0.5]"],
    ),
    (
        "robot_urdf without <bipedknee>",
        _gait_file(_set("robot_urdf", "<robot name='r'/>")),
        GaitFileError,
        ["robot_urdf", "<bipedknee>"],
    ),
    (
        "robot_urdf a number",
        _gait_file(_set("robot_urdf", 12)),
        GaitFileError,
        ["robot_urdf", "12"],
    ),
    ("missing robot_urdf", _gait_file(_set("robot_urdf", _DELETE)), GaitFileError, ["robot_urdf"]),
    (
        "robot_urdf naming a mesh file",
        _gait_file(_set("robot_urdf", lambda _: _urdf_with_mesh("/etc/hostname"))),
        GaitFileError,
        ["robot_urdf", "/etc/hostname", "self-contained"],
    ),
]


@pytest.mark.parametrize(
    "call, error, texts", [row[1:] for row in BAD_INPUTS], ids=[row[0] for row in BAD_INPUTS]
)
def test_bad_input(tmp_path, call, error, texts):
    with pytest.raises(error) as info:
        call(tmp_path)
    message = str(info.value)
    for text in texts:
        assert text in message, f"{text!r} not in {message!r}"
    if isinstance(info.value, InvalidInput):  # the error carries the data
        assert info.value.name and info.value.expected
    assert not (tmp_path / "s").exists()  # a refused study writes nothing
    assert not (tmp_path / "x.html").exists()  # nor a refused replay


def test_a_gait_file_too_large_is_not_read(tmp_path, monkeypatch):
    path = gait("revolute").save(tmp_path / "g.json")
    monkeypatch.setattr(gait_format, "MAX_GAIT_FILE_BYTES", path.stat().st_size - 1)
    with pytest.raises(GaitFileError, match="bytes"):
        bk.Gait.load(path)


def test_every_bound_is_a_named_constant_with_its_reason():
    import importlib

    bounds = {
        "gait.options": ["MAX_NODES", "MAX_OUTPUT_NODES", "MAX_CHECK_POINTS", "MAX_ITERATIONS"],
        "gait.gait_file": ["MAX_GAIT_PERIOD", "MAX_GAIT_SAMPLES", "MAX_GAIT_FILE_BYTES"],
        "viz.playback": ["MAX_FPS", "MAX_STEPS", "MAX_FRAMES"],
        "model.reduction": ["MAX_ANGLE"],
        "gait.simulate": ["MAX_SIMULATION_STEPS"],
        "study.config": ["MAX_SPEEDS"],
    }
    for module_name, names in bounds.items():
        module = importlib.import_module(f"bipedknee.{module_name}")
        source = Path(module.__file__).read_text()
        for name in names:
            comment = source.split(f"\n{name} =")[0].rsplit("\n\n", 1)[-1]
            assert comment.startswith("#: ") and len(comment) > 60, name  # a reason, not a label
            assert getattr(module, name) > 0
    # the defaults sit inside their bounds, and the output grid fits in a gait file
    assert bk.GaitOptions().nodes * 2 <= gait_options.MAX_NODES
    assert gait_options.MAX_OUTPUT_NODES <= gait_format.MAX_GAIT_SAMPLES


def test_bounds_are_inclusive():
    """The largest accepted value is the bound itself (the check is not off by one)."""
    opts = bk.GaitOptions(nodes=gait_options.MAX_NODES, check_points=gait_options.MAX_CHECK_POINTS)
    assert opts.nodes == 128 and opts.check_points == 2001
    with pytest.raises(InvalidInput):
        bk.GaitOptions(nodes=gait_options.MAX_NODES + 1)
    theta = np.array([-0.3, 0.1, -0.2, -0.6, 0.1])
    turn = theta.copy()
    turn[4] += 2 * np.pi  # one full turn of the whole robot: the same mass matrix
    np.testing.assert_allclose(
        biped("revolute").mass_matrix(turn), biped("revolute").mass_matrix(theta), atol=1e-9
    )


# --------------------------------------------------------------------------- command line
CLI_CASES = [
    (["urdf", "--arg", "beta_c=0"], "beta_c=0"),
    (["urdf", "--arg", "knee_assembly=5"], "knee_assembly"),
    (["urdf", "--robot", "revolute", "--arg", "knee_lower=1"], "knee_lower"),
    (["describe", "--arg", "knee_lower=abc"], "abc"),
    (["optimize", "--option", "clearance=abc"], "abc"),
    (["optimize", "--option", 'motor={"stall_torque": NaN}'], "nan"),
    (["optimize", "--option", "nodes=10000000"], "10000000"),
    (["optimize", "--option", "check_points=100000000"], "100000000"),
    (["optimize", "--option", "clearance"], "clearance"),
    (["optimize", "--arg", "shin_length"], "shin_length"),
    (["study", "--speed-step", "1e-9", "--out", "study"], "1e-09"),
]


@pytest.mark.parametrize("argv, text", CLI_CASES, ids=[" ".join(c[0]) for c in CLI_CASES])
def test_command_line_errors_are_one_line_with_exit_code_2(tmp_path, monkeypatch, argv, text):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out.urdf"
    if argv[0] == "urdf":
        argv = [*argv, "--out", str(out)]
    stderr, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        code = cli.main(argv)
    assert code == 2
    lines = stderr.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipedknee") and text in lines[0]
    assert ": error: " in lines[0]
    assert not out.exists() and not (tmp_path / "study").exists()


def test_command_line_replay_of_a_corrupt_gait(tmp_path):
    data = gait("revolute").to_dict()
    data["period"] = 1000.0
    path = tmp_path / "long.json"
    path.write_text(json.dumps(data))
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        code = cli.main(["replay", str(path), "--html", str(tmp_path / "x.html")])
    assert code == 2 and "period" in stderr.getvalue() and "1000.0" in stderr.getvalue()
    assert not (tmp_path / "x.html").exists()


def test_urdf_command_writes_a_usable_description(tmp_path):
    """The check added to ``urdf`` does not refuse good descriptions."""
    out = tmp_path / "ok.urdf"
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["urdf", "--arg", "knee_assembly=-1", "--out", str(out)]) == 0
    robot = bk.Biped.from_urdf(out.read_text())
    assert robot.is_closed_loop and robot.description.arguments == {}
