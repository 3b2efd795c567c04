"""The tests mirror the package: every module with functions or classes of its own has a test
module.

A module ``bipedknee/<layer>/<name>.py`` is tested by ``tests/<layer>/test_<name>.py`` and a
top-level ``bipedknee/<name>.py`` by ``tests/test_<name>.py`` (a leading underscore dropped),
unless :data:`TESTED_IN` names the module that tests it instead, with the reason. A module
without a function or class (a package's ``__init__`` of lazy re-exports, ``__main__``) needs
none. Adding a module adds its test module, or a line here that says where it is tested.
"""

from __future__ import annotations

import ast
from pathlib import Path

import bipedknee

PACKAGE = Path(bipedknee.__file__).resolve().parent
TESTS = Path(__file__).resolve().parent

#: Modules tested in a test module of another name, and why.
TESTED_IN = {
    # the private helpers: tested where their behaviour is visible
    "_io": ("test_faults.py", "atomic writes, output checks and rescue are fault tests"),
    "_lazy": ("test_layers.py", "the lazy root namespace is part of the layering"),
    "_validation": ("test_inputs.py", "every bad input and the error that names it"),
    "_version": ("test_metadata.py", "the version against pyproject and CITATION.cff"),
    "exceptions": ("test_inputs.py", "the typed errors are what bad inputs raise"),
    # the command line (bipedknee/cli/__init__.py: tests/test_cli.py): one test module
    "cli.parsing": ("test_cli.py", "NAME=VALUE items and the defaults, through the parser"),
    "cli.tables": ("test_cli.py", "the help tables, as --help prints them"),
    "cli.study_commands": ("test_cli.py", "the commands, through main()"),
    "cli.design_commands": ("test_cli.py", "the commands, through main()"),
    "cli.robot_commands": ("test_cli.py", "the commands, through main()"),
    # the gait layer
    "gait.closed_loop": ("gait/test_floquet.py", "the controllers, through their return map"),
    "gait.collocation": ("gait/test_free.py", "the free gait's problem and its solve together"),
    "gait.collocation_rows": ("gait/test_free.py", "the free problem's rows, with its solve"),
    "gait.compilation": ("test_cache.py", "the kernels are compiled into the cache folder"),
    "gait.free_check": ("gait/test_free.py", "the free gait's check and build, with its solve"),
    "gait.fast_profile": ("gait/test_evaluation.py", "against the Newton profile it replaces"),
    "gait.search": ("gait/test_solve.py", "the search's starts and optima, through solve_problem"),
    "gait.profile": ("gait/test_evaluation.py", "the reference the fast profile is checked on"),
    "gait.kernels._jit": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    "gait.kernels._llvm": ("gait/test_kernel_llvm.py", "the kernels' LLVM settings, beside them"),
    "gait.kernels.boundary": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    "gait.kernels.lane": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    "gait.kernels.layout": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    "gait.kernels.path": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    "gait.kernels.step": ("gait/test_kernels.py", "the compiled kernels, one test module"),
    # the model layer
    "model.knee_admissibility": ("model/test_knee_geometry.py", "checked on the geometries"),
    "model.knee_descriptors": ("model/test_knee_geometry.py", "computed from the geometries"),
    "model.knee_maps": ("gait/test_kernels.py", "the kernels' explicit knee kinematics"),
    # the study layer
    "study.axis_report": ("study/test_axis_design.py", "the report of the single-axis search"),
    "study.claims": ("study/test_claims_and_report.py", "the claims and the report they fill"),
    "study.convergence_report": ("study/test_convergence.py", "the report of the run"),
    "study.design_folder": (
        "study/test_design.py",
        "the design rows, checked as a rerun reads them",
    ),
    "study.design_phases": ("study/test_design.py", "the exploration and refinement of a search"),
    "study.design_report": ("study/test_design.py", "the report of the design search"),
    "study.design_run": ("study/test_design.py", "the design search's run"),
    "study.design_space": ("study/test_design.py", "the four-bar designs, their rows and worker"),
    "study.folder_lock": ("study/test_study_folder.py", "the lock of a study folder"),
    "study.report": ("study/test_report_study.py", "the study's report"),
    "study.rows": ("study/test_study_folder.py", "a study's rows, checked as a rerun reads them"),
    "study.variants": ("study/test_robustness.py", "the declared variants, run by the robustness"),
    "study.worker": ("study/test_runner.py", "the worker, through the study's points"),
    # the viz layer
    "viz.meshcat_server": ("viz/test_replay.py", "the servers the replay starts and stops"),
    "viz.page": ("viz/test_replay.py", "the exported page, read back and in a browser"),
    "viz.scene": ("viz/test_visualizer.py", "the scene's visualizer, drawn on"),
}


def _modules_with_code() -> dict[str, Path]:
    """Dotted name (below ``bipedknee``) -> path of every module with a function or a class."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        own = [
            node
            for node in tree.body
            if isinstance(node, (ast.FunctionDef, ast.ClassDef))
            and node.name not in ("__getattr__", "__dir__")
        ]
        if not own:
            continue
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def expected_test_module(module: str) -> Path:
    """Where a module's tests are: :data:`TESTED_IN`'s entry, else the mirrored path."""
    if module in TESTED_IN:
        return TESTS / TESTED_IN[module][0]
    *layers, name = module.split(".")
    return TESTS.joinpath(*layers) / f"test_{name.lstrip('_')}.py"


def test_every_module_with_code_has_a_test_module():
    missing = [
        f"bipedknee.{module}: no {expected_test_module(module).relative_to(TESTS)}"
        for module in _modules_with_code()
        if not expected_test_module(module).is_file()
    ]
    assert missing == []


def test_the_allow_list_names_modules_that_exist_and_test_modules_that_do_not_mirror():
    """An entry of TESTED_IN is a module with code whose mirrored test module does not exist:
    a stale entry (the module gone, or its own test module written since) is an error."""
    modules = _modules_with_code()
    stale = []
    for module, (_, reason) in TESTED_IN.items():
        *layers, name = module.split(".")
        mirrored = TESTS.joinpath(*layers) / f"test_{name.lstrip('_')}.py"
        if module not in modules or mirrored.is_file() or not reason:
            stale.append(module)
    assert stale == []


def test_the_mirror_finds_a_module_without_tests(tmp_path):
    """The rule above on a made-up module: bipedknee.gait.nothing would need
    tests/gait/test_nothing.py, and a private helper drops its underscore."""
    assert expected_test_module("gait.nothing") == TESTS / "gait" / "test_nothing.py"
    assert expected_test_module("_blas") == TESTS / "test_blas.py"
    assert not expected_test_module("gait.nothing").exists()
    assert expected_test_module("model.reduction") == TESTS / "model" / "test_reduction.py"
    assert expected_test_module("viz.scene") == TESTS / "viz" / "test_visualizer.py"
