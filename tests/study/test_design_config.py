"""A design search as asked for (:mod:`bipedknee.study.design_config`): one field per argument
of ``design_knee``, the defaults completed by knee, each bad argument named before anything is
written, and the search's modules imported in one direction."""

import dataclasses
import inspect

import pytest

from bipedknee.exceptions import InvalidInput
from bipedknee.study import axis_design
from bipedknee.study.config import speed_range
from bipedknee.study.design import design_knee
from bipedknee.study.design_config import DesignConfig
from bipedknee.study.design_space import DesignSpace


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
