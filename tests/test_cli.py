"""The command line: help, version, NAME=VALUE items, describe, errors."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

import bipedknee as bk
from bipedknee.cli import build_parser, main

COMMANDS = (
    "study",
    "robustness",
    "design",
    "compare",
    "allowance",
    "convergence",
    "describe",
    "optimize",
    "replay",
    "urdf",
)

# seed, section II: revolute robot, shins l1 = 0.501 m, thighs l2 = 0.497 m, thighs 8.1 kg each
SEED_MASS, SEED_THIGH_MASS, SEED_THIGH = 66.51, 8.1, 0.497


def _help(capsys, *command: str) -> str:
    assert main([*command, "--help"]) == 0
    return capsys.readouterr().out


def _one_line_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1, captured.err
    return captured.err


# ---------------------------------------------------------------------------- version and help
def test_version_prints_the_package_version(capsys):
    assert main(["--version"]) == 0
    out = capsys.readouterr().out.strip()
    assert out == f"bipedknee {version('bipedknee')}"
    assert bk.__version__ == version("bipedknee")
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    if pyproject.is_file():  # the source tree's one declaration of the version
        declared = re.search(r'^version = "([^"]+)"', pyproject.read_text(), re.M)
        assert declared and out == f"bipedknee {declared.group(1)}"


def test_python_m_bipedknee_is_the_command(tmp_path):
    # from another folder, so that the installed package answers, not the source tree
    done = subprocess.run(
        [sys.executable, "-m", "bipedknee", "--version"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"bipedknee {version('bipedknee')}"
    bad = subprocess.run(
        [sys.executable, "-m", "bipedknee", "optimize", "--speed", "abc"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "abc" in bad.stderr


def test_top_level_help_describes_every_command(capsys):
    text = _help(capsys)
    assert "`" not in text.splitlines()[2]  # the description line: no RST markup
    assert "`" not in text
    assert "--version" in text
    for command in COMMANDS:
        assert re.search(rf"^\s+{command}\s+\w", text, re.M), command


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_the_test_covers_every_command():
    assert set(_subparsers()) == set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_help_shows_descriptions_and_defaults(command, capsys):
    text = re.sub(r"\s+", " ", _help(capsys, command))
    parser = _subparsers()[command]
    assert parser.description and parser.description.split()[0] in text
    for action in parser._actions:
        if not action.option_strings or isinstance(action, argparse._HelpAction):
            continue
        assert action.help, action.option_strings  # every option is described
        default = action.default
        if default in (None, False, []):
            continue
        shown = " ".join(map(str, default)) if isinstance(default, list) else str(default)
        assert f"(default: {shown})" in text, (action.option_strings, shown)


def test_known_defaults_in_the_help(capsys):
    expected = {
        "study": [
            "--speed-min SPEED_MIN lowest speed of the range [m/s] (default: 0.4)",
            "(default: 1.4)",
            "(default: results)",
            "(default: revolute fourbar)",
        ],
        "describe": ["(default: revolute fourbar)"],
        "optimize": ["walking speed [m/s] (default: 1.0)", "(default: revolute)"],
        "replay": ["number of steps shown (default: 6)", "(default: 30.0)"],
        "urdf": ["(default: fourbar)"],
    }
    for command, pieces in expected.items():
        text = re.sub(r"\s+", " ", _help(capsys, command))
        for piece in pieces:
            assert piece in text, (command, piece)


def _table_rows(text: str) -> dict[str, list[str]]:
    block = text.split("gait options (--option")[1]
    rows = {}
    for line in block.splitlines()[2:]:
        if re.match(r"^  \S", line):
            cells = re.split(r"\s{2,}", line.strip())
            rows[cells[0]] = cells
    return rows


@pytest.mark.parametrize("command", ["optimize", "study"])
def test_option_table_lists_every_gait_option(command, capsys):
    rows = _table_rows(_help(capsys, command))
    for field in dataclasses.fields(bk.GaitOptions):
        if dataclasses.is_dataclass(field.default):  # the motor: one row per field
            for sub in dataclasses.fields(field.default):
                cells = rows[f"{field.name}.{sub.name}"]
                assert float(cells[1]) == getattr(field.default, sub.name)
            continue
        cells = rows[field.name]
        default = "none" if field.default is None else str(field.default)
        assert cells[1] == default, field.name
    assert rows["clearance"][2] == "m" and rows["min_landing_speed"][2] == "m/s"
    assert rows["motor.stall_torque"][2] == "N m"
    assert "clearance quartic" in rows["clearance"][3]


@pytest.mark.parametrize(("command", "flag"), [("urdf", "--arg"), ("replay", "--robot-arg")])
def test_help_lists_the_robot_arguments(command, flag, capsys):
    import xml.etree.ElementTree as ET

    text = _help(capsys, command)
    block = text.split(f"robot arguments ({flag}")[1]
    from bipedknee.model.description import robots_directory

    robots = robots_directory()  # the xacro sources, parsed here with ElementTree
    ns = "{http://www.ros.org/wiki/xacro}"
    for robot in ("revolute", "fourbar"):
        part = block.split(f"  {robot}:")[1].split(":\n")[0]
        for arg in ET.parse(robots / f"{robot}.urdf.xacro").getroot().iter(f"{ns}arg"):
            default = arg.get("default").replace("${pi}", "pi")
            assert re.search(rf"^    {arg.get('name')}\s+{re.escape(default)}\s", part, re.M)
    assert re.search(
        r"^    shin_length +0\.497 +l1 = l4, foot to knee point K_s \[m\]$", block, re.M
    )


# ---------------------------------------------------------------------------- NAME=VALUE items
def _describe_json(capsys, *argv: str) -> dict:
    assert main(["describe", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_repeated_arg_accumulates(capsys):
    # by hand from the seed: shins 0.501 -> 0.45 m lower the hip and the head by 0.051 m; thighs
    # 8.1 -> 9 kg add 2 x 0.9 kg
    argv = ["--robot", "revolute", "--arg", "shin_length=0.45", "--arg", "thigh_mass=9"]
    (robot,) = _describe_json(capsys, *argv)["robots"]
    assert robot["mass_kg"] == pytest.approx(SEED_MASS + 2 * (9.0 - SEED_THIGH_MASS), abs=1e-9)
    assert robot["hip_height_m"] == pytest.approx(0.45 + SEED_THIGH, abs=1e-9)
    (default,) = _describe_json(capsys, "--robot", "revolute")["robots"]
    assert robot["standing_height_m"] == pytest.approx(default["standing_height_m"] - 0.051)
    # both forms at once: one flag with two items, then another flag
    argv = ["--robot", "revolute", "--arg", "shin_length=0.45", "knee_lower=-1.2"]
    (both,) = _describe_json(capsys, *argv, "--arg", "thigh_mass=9")["robots"]
    assert both["mass_kg"] == pytest.approx(robot["mass_kg"])
    assert both["arguments"] == {"shin_length": "0.45", "knee_lower": "-1.2", "thigh_mass": "9"}


def test_repeated_arg_accumulates_in_urdf(tmp_path):
    out = tmp_path / "r.urdf"
    argv = ["urdf", "--robot", "revolute", "--arg", "shin_length=0.52", "--arg", "thigh_mass=9.5"]
    assert main([*argv, "--out", str(out)]) == 0
    robot = bk.load_biped(out)
    assert robot.mass == pytest.approx(SEED_MASS + 2 * (9.5 - SEED_THIGH_MASS), abs=1e-9)


def test_repeated_option_accumulates(tmp_path, capsys):
    path = tmp_path / "gait.json"
    argv = ["optimize", "--robot", "revolute", "--speed", "1.0", "--out", str(path)]
    argv += ["--option", "clearance=0.04", "--option", "friction_coefficient=0.8"]
    argv += ["--option", "motor.stall_torque=300", "max_delta=none"]
    assert main(argv) == 0
    capsys.readouterr()
    options = bk.Gait.load(path).options
    assert options["clearance"] == 0.04 and options["friction_coefficient"] == 0.8
    assert options["motor"] == {"stall_torque": 300.0, "no_load_speed": 15.0}
    assert options["max_delta"] is None


@pytest.mark.parametrize(
    ("argv", "pieces"),
    [
        (["optimize", "--arg", "foo"], ["'foo'", "NAME=VALUE"]),
        (["urdf", "--arg", "=3"], ["'=3'", "NAME=VALUE"]),
        (["optimize", "--option", "clearance=abc"], ["clearance='abc'", "a finite number"]),
        (["optimize", "--option", "clearance=nan"], ["clearance='nan'", "a finite number"]),
        (["optimize", "--option", "nodes=1.5"], ["nodes='1.5'", "an integer"]),
        (["study", "--option", "frictoin=0.5"], ["'frictoin'", "friction_coefficient"]),
        (["optimize", "--option", "motor.torque=1"], ["'torque'", "stall_torque"]),
        (["optimize", "--option", "motor=[1]"], ["motor='[1]'", "JSON object"]),
        (["optimize", "--speed", "fast"], ["'fast'"]),
        (["kangaroo"], ["'kangaroo'", "study"]),
        ([], ["COMMAND"]),
    ],
)
def test_malformed_items_are_one_line_errors(argv, pieces, capsys):
    err = _one_line_error(capsys, argv)
    for piece in pieces:
        assert piece in err


# ---------------------------------------------------------------------------- describe
def test_describe_json_is_one_document_with_both_robots(capsys):
    assert main(["describe", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)  # one document: json.loads would fail on two
    assert document["bipedknee"] == bk.__version__
    robots = {r["name"]: r for r in document["robots"]}
    assert set(robots) == {"revolute", "fourbar"}
    for robot in robots.values():
        assert robot["mass_kg"] == pytest.approx(SEED_MASS)
        assert robot["standing_height_m"] == pytest.approx(1.623)
        assert len(robot["mass_matrix_at_standing"]) == 5
    assert robots["fourbar"]["loop_closures"] == ["left_knee_loop", "right_knee_loop"]


def test_describe_text_summary(capsys):
    assert main(["describe"]) == 0
    out = capsys.readouterr().out
    assert "revolute (revolute knees)" in out and "fourbar (four-bar knees)" in out
    assert out.count("66.51 kg") == 2
    assert "left_knee_loop, right_knee_loop" in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


# ---------------------------------------------------------------------------- commands
def test_optimize_writes_a_gait(tmp_path, capsys):
    path = tmp_path / "gait.json"
    assert main(["optimize", "--robot", "revolute", "--speed", "1.0", "--out", str(path)]) == 0
    text = capsys.readouterr().out
    for word in ("speed", "step length", "period", "C_W", "delta", "feasible"):
        assert word in text
    gait = bk.Gait.load(path)
    assert gait.robot == "revolute" and gait.speed == pytest.approx(1.0, abs=1e-4)


def test_optimize_infeasible_speed_exit_code(capsys):
    assert main(["optimize", "--robot", "revolute", "--speed", "3.0"]) == 3
    assert "no gait" in capsys.readouterr().err


def test_errors_are_reported_not_raised(capsys):
    err = _one_line_error(capsys, ["optimize", "--robot", "kangaroo"])
    assert "valid robots are fourbar, revolute" in err
    err = _one_line_error(capsys, ["study", "--speed-min", "1.4", "--speed-max", "0.4", "--quiet"])
    assert "speed" in err


def test_unwritable_output_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    err = _one_line_error(capsys, ["urdf", "--robot", "revolute", "--out", str(blocker / "r.urdf")])
    assert str(blocker) in err
    assert blocker.read_text() == ""


def test_urdf(tmp_path):
    out = tmp_path / "r.urdf"
    assert (
        main(["urdf", "--robot", "revolute", "--arg", "shin_length=0.52", "--out", str(out)]) == 0
    )
    assert "biped_revolute" in out.read_text()


def _parse(*words: str) -> argparse.Namespace:
    return build_parser().parse_args(list(words))


def test_the_defaults_are_the_library_defaults():
    """Each default the command line shows is the value the library uses when it is not given:
    read here independently, from the signatures and dataclasses."""
    import inspect
    import math

    from bipedknee.model.knee_admissibility import AdmissibilityCriteria
    from bipedknee.model.knee_axis import AxisMassLaw
    from bipedknee.model.knee_geometry import MassLaw
    from bipedknee.study import convergence
    from bipedknee.study.compare import compare_designs
    from bipedknee.study.design import design_knee
    from bipedknee.study.robustness import run_robustness
    from bipedknee.study.runner import run_study, speed_range

    def default(function, name):
        return inspect.signature(function).parameters[name].default

    study = _parse("study")
    assert study.robots == list(default(run_study, "robots")) == ["revolute", "fourbar"]
    assert (study.out, study.restarts) == (
        default(run_study, "out"),
        default(run_study, "restarts"),
    )
    assert speed_range(study.speed_min, study.speed_max, study.speed_step) == speed_range()
    assert study.no_probe is not default(run_study, "probe")

    design = _parse("design")
    criteria = AdmissibilityCriteria()
    assert (design.out, design.seed, design.knee) == tuple(
        default(design_knee, k) for k in ("out", "seed", "knee")
    )
    assert list(design.speeds) == list(default(design_knee, "speeds"))
    assert math.radians(design.min_bar_angle) == criteria.min_bar_angle
    assert math.radians(design.min_dead_point_angle) == criteria.min_dead_point_angle
    assert (design.box_width, design.box_height, design.min_link_length) == (
        criteria.box_width,
        criteria.box_height,
        criteria.min_link_length,
    )
    law = MassLaw()
    assert (design.bar_b_density, design.bar_d_density, design.thigh_and_bars) == (
        law.bar_b_density,
        law.bar_d_density,
        law.thigh_and_bars,
    )
    assert design.mass_law == AxisMassLaw().rule

    robustness = _parse("robustness")
    assert robustness.out == default(run_robustness, "out")
    assert robustness.restarts == default(run_robustness, "restarts")
    assert robustness.design == default(design_knee, "out")  # the folder `design` writes
    assert robustness.probe is default(run_robustness, "probe")

    compare = _parse("compare", "--fourbar", "a", "--revolute", "b")
    assert (compare.out, compare.restarts) == (
        default(compare_designs, "out"),
        default(compare_designs, "restarts"),
    )

    conv = _parse("convergence")
    assert conv.robots == list(default(convergence.run_convergence, "robots"))
    assert conv.speeds == list(default(convergence.run_convergence, "speeds"))
    assert conv.degrees == list(default(convergence.run_convergence, "degrees"))
    assert conv.out == default(convergence.run_convergence, "out")

    replay = _parse("replay", "gait.json")
    for name in ("steps", "fps", "rate"):
        assert getattr(replay, name) == default(bk.replay, name) == default(bk.export_html, name)


#: Digits the help texts of the command line may hold as written: examples of an item's form and
#: names that hold a digit, none of them a default.
HELP_DIGITS_ALLOWED = (
    "shin_length=0.52",  # the form of a xacro argument
    "clearance=0.04",  # the form of a gait option
    "127.0.0.1",  # the address the viewer is served on
    "1 = real time",  # the unit of --rate
    "3: the seed's cubic",  # the seed's degree, a fact of the seed
)


def _written_literals(path: Path) -> list[str]:
    """The option defaults written out (a number, a text, a non-empty list; None, False and []
    say "not given") and the help texts holding a number besides the allowed ones, in a module."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument"):
            continue
        for keyword in node.keywords:
            value = keyword.value
            if keyword.arg == "default":
                literal = isinstance(value, ast.Constant) and value.value not in (None, False)
                listed = isinstance(value, (ast.List, ast.Tuple)) and value.elts
                if literal or listed:
                    found.append(f"{path.name}:{node.lineno} default={ast.unparse(value)}")
            if keyword.arg == "help":
                specs = {  # the format specs of f-strings ({v:.4f}) are no numbers of the text
                    id(c)
                    for n in ast.walk(value)
                    if isinstance(n, ast.FormattedValue) and n.format_spec is not None
                    for c in ast.walk(n.format_spec)
                }
                for node_ in ast.walk(value):
                    if not isinstance(node_, ast.Constant) or id(node_) in specs:
                        continue
                    text = node_.value
                    if not isinstance(text, str):
                        continue
                    for allowed in HELP_DIGITS_ALLOWED:
                        text = text.replace(allowed, "")
                    if re.search(r"\d", text):
                        found.append(f"{path.name}:{node.lineno} help {text!r}")
    return found


def test_no_option_default_or_help_number_is_written_as_a_literal():
    """Every option's default is a name or an expression of the library (its constants,
    dataclasses, signatures), never a copy."""
    from bipedknee import cli

    modules = sorted(Path(cli.__file__).parent.glob("*.py"))
    assert len(modules) >= 5
    assert [line for path in modules for line in _written_literals(path)] == []


def test_the_scan_finds_a_literal_default_and_a_number_in_a_help(tmp_path):
    module = tmp_path / "bad.py"
    module.write_text(
        'p.add_argument("--speed", type=float, default=1.0, help="walking speed")\n'
        'p.add_argument("--robots", nargs="+", default=["a"], help="robots")\n'
        'p.add_argument("--out", default=OUT, help="at most " + "40 s")\n'
        'p.add_argument("--arg", default=[], help="e.g. shin_length=0.52")\n'
        'p.add_argument("--box", default=None, help=f"a box {x:.4f} wide")\n'
    )
    assert _written_literals(module) == [
        "bad.py:1 default=1.0",
        "bad.py:2 default=['a']",
        "bad.py:3 help '40 s'",
    ]


def test_a_subcommand_is_one_declaration_and_one_registration(monkeypatch, capsys):
    """A Command added to COMMANDS is listed by the help, parses its options and runs."""
    from bipedknee import cli
    from bipedknee.cli.parsing import Command

    ran = []

    def arguments(p):
        p.add_argument("--count", type=int, default=len(COMMANDS), help="how many")

    def run(args):
        ran.append(args.count)
        return 0

    toy = Command("toy", "a toy command", "A command added by the test.", arguments, run)
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, toy))
    assert "a toy command" in _help(capsys)
    assert f"(default: {len(COMMANDS)})" in _help(capsys, "toy")
    assert main(["toy", "--count", "4"]) == 0 and ran == [4]


def test_design_hands_its_criteria_and_mass_law_options_to_the_space(monkeypatch, capsys):
    """``design``'s admissibility and mass-law options reach the design space it searches:
    each given value in the field of its name (the angles from degrees to radians), the others
    the dataclasses' defaults; ``--seed-masses`` leaves every density out."""
    import functools
    import math

    from bipedknee.exceptions import InvalidInput
    from bipedknee.model.knee_admissibility import AdmissibilityCriteria
    from bipedknee.model.knee_geometry import MassLaw
    from bipedknee.study import design as design_module

    spaces = []

    @functools.wraps(design_module.design_knee)  # its signature: the command's defaults
    def design_knee(**kwargs):
        spaces.append(kwargs["space"])
        raise InvalidInput("space", "recorded", "a test's stop")

    monkeypatch.setattr(design_module, "design_knee", design_knee)
    argv = ["design", "--min-bar-angle", "30", "--box-width", "0.07", "--bar-d-density", "2.5"]
    assert main(argv) == 2
    assert main(["design", "--seed-masses", "--min-dead-point-angle", "45"]) == 2
    capsys.readouterr()
    given, fixed = spaces
    assert given.criteria == AdmissibilityCriteria(box_width=0.07, min_bar_angle=math.pi / 6)
    assert given.mass_law == MassLaw(bar_d_density=2.5)
    assert fixed.criteria == AdmissibilityCriteria(min_dead_point_angle=math.pi / 4)
    assert fixed.mass_law == MassLaw(bar_b_density=None, bar_d_density=None, thigh_and_bars=None)
