"""What a study and a design search compute (:mod:`bipedknee.study.config`,
:mod:`bipedknee.study.design_config`): the speed key, the speed grid and its probes, the digest
a folder resumes by, and the design search's arguments, against values written out by hand."""

import dataclasses
import hashlib
import inspect
import json

import numpy as np
import pytest

from bipedknee._validation import SPEED_DIGITS, speed_key
from bipedknee.exceptions import InvalidInput, RobotNotFound
from bipedknee.study import axis_design
from bipedknee.study.config import (
    StudyConfig,
    check_grid,
    extended,
    probe_speeds,
    speed_range,
)
from bipedknee.study.design import design_knee
from bipedknee.study.design_config import DesignConfig
from bipedknee.study.design_space import DesignSpace


def test_the_speed_key_joins_a_speed_computed_two_ways():
    assert 0.1 * 3 != 0.3 and speed_key(0.1 * 3) == 0.3
    assert 0.4 + 3 * 0.1 != 0.7 and speed_key(0.4 + 3 * 0.1) == 0.7
    assert speed_key(np.float64(0.7)) == 0.7 and type(speed_key(np.float64(0.7))) is float
    assert type(speed_key(1)) is float
    assert speed_key(1e-10) == 0.0 and SPEED_DIGITS == 9  # below the key's resolution
    assert speed_key(0.123456789) != speed_key(0.123456788)  # 1e-9 m/s apart: two speeds


def test_the_default_speed_range_is_the_seeds_speeds():
    assert speed_range() == (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4)
    assert speed_range(0.6, 0.8, 0.1) == (0.6, 0.7, 0.8)
    assert speed_range(1.0, 1.0, 0.1) == (1.0,)
    with pytest.raises(InvalidInput, match="speed_step"):
        speed_range(0.4, 1.4, 1e-4)  # 10 001 speeds: more than MAX_SPEEDS


def test_probes_walk_out_of_the_range_in_its_step():
    low, high = probe_speeds((0.6, 0.7, 0.8), 0.2, 2.0)
    assert low == (0.5, 0.4, 0.3, 0.2)
    assert high == (0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0)
    assert probe_speeds((1.0,), 0.75, 1.25) == ((0.9, 0.8), (1.1, 1.2))  # a single speed: 0.1


def test_a_grid_is_checked_before_anything_is_written():
    check_grid(("revolute",), (0.5, 1.0))
    with pytest.raises(InvalidInput, match="robot"):
        check_grid((), (1.0,))
    with pytest.raises(RobotNotFound):
        check_grid(("biped",), (1.0,))
    for speeds in ((), (1.0, 0.5), (0.5, 0.5), (0.0,), (float("nan"),)):
        with pytest.raises(InvalidInput):
            check_grid(("revolute",), speeds)


def test_an_extended_study_holds_both_sets_and_drops_probes_inside_its_range():
    config = StudyConfig(("revolute",), (0.8, 0.9), (0.7,), (1.0, 1.1))
    more = extended(config, ("revolute", "fourbar", "revolute"), [1.0, 0.1 * 3], [0.6], [])
    assert more.robots == ("revolute", "fourbar")
    assert more.speeds == (0.3, 0.8, 0.9, 1.0)
    assert more.probe_low == () and more.probe_high == (1.1,)  # 0.7 and 0.6 lie inside now


def test_the_digest_covers_options_restarts_and_robot_arguments_only():
    def expected(record):
        return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:16]

    config = StudyConfig(("revolute",), (1.0,))
    assert config.digest() == expected({"options": {}, "restarts": 2})
    other = StudyConfig(("fourbar",), (0.5, 0.6), sweeps=False, options={"clearance": 0.04})
    assert other.digest() == expected({"options": {"clearance": 0.04}, "restarts": 2})
    arguments = {"fourbar": {"l_a": 0.1}}
    with_arguments = StudyConfig(("fourbar",), (1.0,), robot_arguments=arguments)
    assert with_arguments.digest() == expected(
        {"options": {}, "restarts": 2, "robot_arguments": arguments}
    )


def test_the_design_config_has_one_field_per_argument_of_design_knee():
    parameters = list(inspect.signature(design_knee).parameters)
    assert [f.name for f in dataclasses.fields(DesignConfig)] == parameters


def _arguments(**changes):
    """design_knee's defaults, with changes."""
    signature = inspect.signature(design_knee)
    arguments = {name: p.default for name, p in signature.parameters.items() if name != "options"}
    return {**arguments, "options": {}, **changes}


def test_the_design_config_completes_the_defaults_by_knee(tmp_path):
    fourbar = DesignConfig.check(**_arguments(out=tmp_path))
    assert (fourbar.designs, fourbar.refine, fourbar.refine_evaluations) == (512, 3, 60)
    assert isinstance(fourbar.space, DesignSpace)
    assert fourbar.reference_study == {
        "probe": True,
        "restarts": 2,
        "sweeps": True,
        "speeds": list(speed_range()),
    }
    revolute = DesignConfig.check(**_arguments(out=tmp_path, knee="revolute", speeds=(1.05,)))
    assert (revolute.designs, revolute.refine, revolute.refine_evaluations) == (
        axis_design.DEFAULT_AXIS_DESIGNS,
        axis_design.DEFAULT_AXIS_REFINE,
        axis_design.DEFAULT_AXIS_REFINE_EVALUATIONS,
    )
    assert isinstance(revolute.space, axis_design.AxisDesignSpace)
    assert 1.05 in revolute.reference_study["speeds"]  # an objective speed joins the study's
    record = revolute.record()
    assert list(record) == [
        "speeds",
        "designs",
        "refine",
        "refine_evaluations",
        "seed",
        "space",
        "family_separation",
        "simplex",
        "options",
        "reference_study",
    ]
    assert record["space"] == revolute.space.to_dict() and record["speeds"] == [1.05]
    assert not any(tmp_path.iterdir())  # checking writes nothing


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"speeds": (1.0, 0.6)}, "speeds"),
        ({"designs": 0}, "designs"),
        ({"refine": 65}, "refine"),
        ({"seed": -1}, "seed"),
        ({"simplex": 0.9}, "simplex"),
        ({"knee": "hinge"}, "knee"),
        ({"space": DesignSpace(), "knee": "revolute"}, "space"),
        ({"reference_study": {"speed": [1.0]}}, "reference_study"),
        ({"out": 3}, "out"),
    ],
)
def test_a_bad_design_argument_is_named(tmp_path, changes, name):
    with pytest.raises(InvalidInput) as info:
        DesignConfig.check(**_arguments(**{"out": tmp_path, **changes}))
    assert info.value.name == name


def _study_imports(module: str) -> set[str]:
    """The modules of ``bipedknee.study`` a module of it imports (at the top or in a function)."""
    import ast
    from pathlib import Path

    import bipedknee.study

    path = Path(bipedknee.study.__file__).parent / f"{module}.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module.split(".")[0])
            else:  # from . import axis_design
                found.update(alias.name for alias in node.names)
    return found


def test_the_design_search_imports_in_one_direction():
    """``design`` (the entry point) imports the run, and no module of the search imports it back:
    the graph of the search's modules has no cycle."""
    modules = ["design", "design_run", "design_phases", "design_folder", "design_space",
               "design_config", "axis_design", "rows", "folder", "config"]  # fmt: skip
    graph = {m: _study_imports(m) & set(modules) for m in modules}
    assert "design_run" in graph["design"]
    assert not any("design" in graph[m] for m in modules)
    done, visiting = set(), set()

    def visit(m):
        assert m not in visiting, f"an import cycle through {m}"
        if m not in done:
            visiting.add(m)
            for n in graph[m]:
                visit(n)
            visiting.discard(m)
            done.add(m)

    for m in modules:
        visit(m)
