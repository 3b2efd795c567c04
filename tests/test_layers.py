"""The package is in layers that import downward only, and its root imports lazily.

Every import statement of every module (module level and inside functions) is read with
:mod:`ast` and resolved to the module it names, then checked against the layer rules:
``model`` imports nothing from ``gait``, ``study``, ``viz`` or the command line; ``gait``
nothing from ``study``, ``viz`` or the command line; ``viz`` nothing from ``study``; the private
helpers and the exceptions import no layer; no module imports the package root's namespace.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import bipedknee

PACKAGE = Path(bipedknee.__file__).resolve().parent

#: What each part of the package may not import (a part is the first component below the root).
FORBIDDEN = {
    "model": {"gait", "study", "viz", "cli"},
    "gait": {"study", "viz", "cli"},
    "viz": {"study", "cli"},
    "study": {"viz", "cli"},
    "_io": {"model", "gait", "study", "viz", "cli"},
    "_cache": {"model", "gait", "study", "viz", "cli"},
    "_lifetime": {"model", "gait", "study", "viz", "cli"},
    "_blas": {"model", "gait", "study", "viz", "cli"},
    "_validation": {"model", "gait", "study", "viz", "cli"},
    "_lazy": {"model", "gait", "study", "viz", "cli"},
    "_version": {"model", "gait", "study", "viz", "cli"},
    "exceptions": {"model", "gait", "study", "viz", "cli"},
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(("bipedknee",) + parts)] = path
    return out


def _imports(name: str, path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import of a module; ``from X import y`` gives X.y when
    that is a module, else X."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                out.append((node.lineno, f"{target}.{alias.name}" if target else alias.name))
    return out


MODULES = _modules()


def _part(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "bipedknee" else None


def test_the_import_graph_goes_downward_only():
    broken = []
    for name, path in sorted(MODULES.items()):
        part = _part(name)
        for line, target in _imports(name, path):
            if not target.startswith("bipedknee"):
                continue
            other = _part(target)
            if other in FORBIDDEN.get(part, set()):
                broken.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {target}")
    assert broken == []


def test_no_module_imports_the_root_namespace():
    """``from .. import name`` of a name defined by the root (not a module) would import the
    whole lazy namespace upward; the version lives in bipedknee._version for that reason."""
    upward = []
    for name, path in sorted(MODULES.items()):
        if name == "bipedknee":
            continue
        for line, target in _imports(name, path):
            parent, _, leaf = target.rpartition(".")
            if parent == "bipedknee" and target not in MODULES and leaf != "robots":
                upward.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {target}")
    assert upward == []


def test_the_checker_sees_a_forbidden_import(tmp_path):
    """The graph test would fail: a model module importing the gait layer is found."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from ..gait.solve import optimize_gait\n")
    imports = _imports("bipedknee.model.bad", bad)
    assert imports == [(2, "bipedknee.gait.solve.optimize_gait")]
    assert _part(imports[0][1]) in FORBIDDEN["model"]


@pytest.mark.parametrize("robot", ["revolute", "fourbar"])
def test_reading_a_robot_does_not_import_the_optimiser(robot):
    code = (
        "import sys, bipedknee\n"
        f"biped = bipedknee.load_biped({robot!r})\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] == 'numba' or "
        "m.startswith(('scipy.optimize', 'bipedknee.gait', 'bipedknee.study', 'bipedknee.viz')))\n"
        "print(biped.mass, heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    mass, heavy = out.stdout.split(" ", 1)
    assert float(mass) == pytest.approx(66.51, abs=1e-9)
    assert heavy.strip() == "[]"


def test_every_public_name_resolves_to_its_module():
    for name in bipedknee.__all__:
        value = getattr(bipedknee, name)
        module = bipedknee._EXPORTS[name]
        assert getattr(__import__(f"bipedknee{module}", fromlist=[name]), name) is value
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        bipedknee.nonexistent  # noqa: B018
    assert set(bipedknee.__all__) <= set(dir(bipedknee))
