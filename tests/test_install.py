"""What users get: the built wheel installed non-editable, used from another folder, and a
read-only install with a read-only home.

The wheel is installed with ``pip install --no-deps`` into a fresh virtual environment whose
dependencies are the running environment's: a ``.pth`` file in the new environment adds the
site-packages folders of the interpreter that runs the tests (``site.addsitedir``, so the
``.pth`` files there are processed too, as Pinocchio's cmeel layout needs). That works the same
whether pytest runs in a virtual environment (the usual way, and the README's) or in a base
interpreter; ``--system-site-packages`` would not: made from inside a virtual environment it
sees the *base* interpreter's packages. A full resolution of Pinocchio, Numba and SciPy would
take minutes, which is why nothing is downloaded. The new environment's own site-packages come
first on its path, so its copy of bipedknee is the one imported, and the tests assert that it is
(not the editable checkout, nor another install of the running environment). That the
dependencies a plain ``pip install`` brings are exactly what the library imports is checked
separately, against every import statement of the source, function-level ones included
(:func:`test_dependencies_are_the_imports`). (A run-time check of ``sys.modules`` cannot do it:
the dependencies import optional modules of their own when present, e.g. NumPy's f2py imports
charset_normalizer.)
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import site
import subprocess
import sys
import textwrap
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

try:
    import tomllib
except ImportError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

REPO = Path(__file__).resolve().parent.parent

#: Modules the library imports only for an optional feature: the extra and the requirement of
#: that extra that provide each (``dask[distributed]`` brings ``distributed``).
OPTIONAL_IMPORTS = {
    "matplotlib": ("plots", "matplotlib"),
    "distributed": ("distributed", "dask"),
    "yourdfpy": ("test", "yourdfpy"),
    "cyipopt": ("free", "cyipopt-wheels"),
}
#: Import names whose distribution ``packages_distributions`` cannot see (cmeel layout).
DISTRIBUTION_OF = {"pinocchio": "pin"}


def _name(requirement: str) -> str:
    """Normalised project name of a requirement string (``"pin>=3.3"`` -> ``"pin"``)."""
    return re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9._-]+", requirement).group()).lower()


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def _imported_modules(root: Path) -> set[str]:
    """Top-level names of every absolute import in the Python files under root (function-level
    imports included)."""
    names = set()
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"bipedknee", "__future__"}


def _distribution(module: str) -> str:
    if module in DISTRIBUTION_OF:
        return DISTRIBUTION_OF[module]
    found = metadata.packages_distributions().get(module)
    assert found, f"no installed distribution provides {module!r}"
    return _name(found[0])


def test_dependencies_are_the_imports():
    project = _pyproject()["project"]
    declared = {_name(r) for r in project["dependencies"]}
    modules = _imported_modules(REPO / "bipedknee") | _imported_modules(REPO / "robots")
    assert set(OPTIONAL_IMPORTS) <= modules, "an optional import disappeared: update the table"
    imported = {_distribution(m) for m in modules - set(OPTIONAL_IMPORTS)}
    assert imported == declared, (
        f"imported but not declared: {sorted(imported - declared)}; "
        f"declared but never imported: {sorted(declared - imported)}"
    )
    extras = project["optional-dependencies"]
    for module, (extra, requirement) in OPTIONAL_IMPORTS.items():
        assert requirement in {_name(r) for r in extras[extra]}, (module, extra)
        assert requirement not in declared and _distribution(module) not in declared, module
    # data-only packages of the tests: not a run-time dependency
    assert "example-robot-data" in {_name(r) for r in extras["test"]}
    assert "example-robot-data" not in declared


# --------------------------------------------------------------------------- the built wheel
@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the checkout (the build leaves the checkout alone)."""
    work = tmp_path_factory.mktemp("wheel")
    source = work / "source"
    shutil.copytree(
        REPO,
        source,
        ignore=shutil.ignore_patterns(
            ".git", "build", "dist", "*.egg-info", "__pycache__", ".*_cache", "results", "*.whl"
        ),
    )
    out = work / "dist"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out), str(source)],
        check=True,
        timeout=600,
    )
    (found,) = out.glob("bipedknee-*.whl")
    return found


def running_site_folders() -> list[str]:
    """The site-packages folders of the interpreter that runs the tests: a virtual
    environment's (with the base interpreter's when it was made with
    ``--system-site-packages``) or the base interpreter's, and the user's when Python uses it."""
    folders = list(site.getsitepackages())
    if site.ENABLE_USER_SITE and os.path.isdir(site.getusersitepackages()):
        folders.append(site.getusersitepackages())
    return [f for f in folders if os.path.isdir(f)]


@pytest.fixture(scope="module")
def venv(tmp_path_factory, wheel) -> Path:
    """A fresh virtual environment with the wheel installed (not editable) and the running
    environment's packages for its dependencies."""
    root = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run([sys.executable, "-m", "venv", str(root)], check=True, timeout=300)
    python = root / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout.strip()
    lines = [f"import site; site.addsitedir({folder!r})" for folder in running_site_folders()]
    (Path(purelib) / "_running_environment.pth").write_text("\n".join(lines) + "\n")
    subprocess.run(
        [str(python), "-m", "pip", "install", "--no-deps", "--quiet", str(wheel)],
        check=True,
        timeout=300,
    )
    return root


def test_the_child_environment_has_the_running_environment_s_packages(venv, tmp_path):
    """The child sees the dependencies where the tests run (here a virtual environment or
    not), and its own site-packages come before them."""
    code = (
        "import json, sys, pinocchio, numba, scipy; print(json.dumps({'pin': pinocchio.__file__,"
        " 'numba': numba.__file__, 'scipy': scipy.__file__, 'path': sys.path}))"
    )
    done = subprocess.run(
        [str(venv / "bin" / "python"), "-c", code],
        cwd=tmp_path,
        env=_environment(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    found = json.loads(done.stdout.strip().splitlines()[-1])
    import numba
    import pinocchio
    import scipy

    for name, module in (("pin", pinocchio), ("numba", numba), ("scipy", scipy)):
        assert Path(found[name]).resolve() == Path(module.__file__).resolve(), name
    own = [
        i for i, p in enumerate(found["path"]) if Path(p).resolve().is_relative_to(venv.resolve())
    ]
    theirs = [
        i
        for i, p in enumerate(found["path"])
        if os.path.abspath(p) in map(os.path.abspath, running_site_folders())
    ]
    assert own and theirs and max(own) < min(theirs), found["path"]


#: Run in the installed environment, from a folder outside the checkout: import, both robots, a
#: gait; prints one JSON document.
CHILD = textwrap.dedent(
    """
    import json, sys, warnings
    warnings.simplefilter("always")
    with warnings.catch_warnings(record=True) as caught:
        import bipedknee as bk
        robots = {name: bk.load_biped(name) for name in ("revolute", "fourbar")}
        custom = bk.load_biped("revolute", shin_length=0.52)  # rendered by xacro
        gait = bk.optimize_gait(robots["revolute"], speed=1.0)
    from bipedknee.study.shipped_design import shipped_design
    shipped = shipped_design()  # the package data of the default study's limit design
    from bipedknee import _cache
    from bipedknee.gait.kernels import _jit
    print(json.dumps({
        "file": bk.__file__,
        "version": bk.__version__,
        "masses": {k: float(r.mass) for k, r in robots.items()},
        "shin": float(custom.description.arguments["shin_length"]),
        "feasible": gait.is_feasible(),
        "cost": float(gait.cost),
        "warnings": [f"{w.category.__name__}: {w.message}" for w in caught],
        "cache": str(_cache.cache_dir()),
        "kernels": str(_jit.cache_folder()),
        "shipped": sorted(shipped.arguments),
    }))
    """
)


def _environment(**changes: str | None) -> dict[str, str]:
    """The current environment without anything that would point into the checkout or at a
    cache, with ``changes`` applied (None removes a variable)."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "BIPEDKNEE_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME")
        and not k.startswith("PYTEST")
    }
    for key, value in changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return env


def _run_child(command: list[str], cwd: Path, env: dict[str, str]) -> tuple[dict, str]:
    done = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=900, check=False
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def _check_result(result: dict, root: Path) -> None:
    assert Path(result["file"]).resolve().is_relative_to(root.resolve()), result["file"]
    assert not Path(result["file"]).resolve().is_relative_to(REPO), "the checkout was imported"
    assert result["version"] == _pyproject()["project"]["version"]
    # the seed's robots: 66.51 kg each (the four-bar's bars included)
    for name, mass in result["masses"].items():
        assert abs(mass - 66.51) < 1e-6, (name, mass)
    assert result["shin"] == 0.52
    # the revolute gait at 1 m/s of the table of docs/results.md (C_W = 47.0 J/m)
    assert result["feasible"]
    assert abs(result["cost"] - 46.97) < 0.05, result["cost"]
    assert "thigh_pivot_b_x" in result["shipped"], result["shipped"]


@pytest.mark.slow
def test_the_wheel_ships_every_subpackage_and_the_robot_files(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    sources = {
        f"bipedknee/{p.relative_to(REPO / 'bipedknee').as_posix()}"
        for p in (REPO / "bipedknee").rglob("*.py")
    }
    assert sources <= names, sorted(sources - names)
    data = ["common.xacro", "revolute.urdf.xacro", "fourbar.urdf.xacro", "README.md"]
    data += ["urdf/revolute.urdf", "urdf/fourbar.urdf", "__init__.py"]
    for name in data:
        assert f"bipedknee/robots/{name}" in names, name
    # the default study's limit design, package data read by bipedknee.study.shipped_design
    assert "bipedknee/study/data/default_best_fourbar.json" in names


@pytest.mark.slow
def test_the_installed_wheel_works_from_another_folder(venv, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    xdg = tmp_path / "xdg"
    env = _environment(XDG_CACHE_HOME=str(xdg), HOME=str(tmp_path / "home"))
    result, stderr = _run_child([str(venv / "bin" / "python"), "-c", CHILD], elsewhere, env)
    _check_result(result, venv)
    assert not result["warnings"], result["warnings"]
    # an empty cache: the one line of the first compilation, once
    assert stderr.count("compiling the evaluation kernels") == 1, stderr
    # the platform's cache folder (XDG_CACHE_HOME honoured), the kernels cached there
    assert Path(result["cache"]) == xdg / "bipedknee"
    assert Path(result["kernels"]).parent == xdg / "bipedknee" / "kernels"
    assert list(Path(result["kernels"]).glob("lane.lane_margins-*.nbi"))
    assert list((xdg / "bipedknee" / "urdf").glob("revolute-*.urdf"))
    # nothing written inside the installed package (no kernel cache next to the sources)
    package = Path(result["file"]).parent
    assert not [p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")]
    # and the second process loads the kernels from the cache, silently
    _, stderr = _run_child([str(venv / "bin" / "python"), "-c", CHILD], elsewhere, env)
    assert "compiling" not in stderr, stderr


# --------------------------------------------------------------------------- read-only
READ_ONLY = textwrap.dedent(
    """
    set -e
    for dir in "$@"; do mount --bind "$dir" "$dir"; mount -o remount,ro,bind "$dir" "$dir"; done
    touch "$1/probe" 2>/dev/null && { echo "still writable" >&2; exit 3; }
    exec "$PYTHON_CHILD" -c "$CHILD_CODE"
    """
)


def _read_only_command(folders: list[Path], python: Path) -> list[str] | None:
    """A command that runs the child with ``folders`` read-only, or None if nothing can make them
    read-only on this machine (root ignores permission bits: a read-only bind mount in a mount
    namespace of its own; another user: the permission bits)."""
    if os.geteuid() != 0:
        for folder in folders:
            for path in [folder, *folder.rglob("*")]:
                if not path.is_symlink():
                    path.chmod(path.stat().st_mode & ~0o222)
        return [str(python), "-c", CHILD]
    if shutil.which("unshare") is None:
        return None
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True, timeout=60, check=False)
    if probe.returncode != 0:
        return None
    return ["unshare", "-m", "sh", "-c", READ_ONLY, "sh", *map(str, folders)]


@pytest.mark.slow
def test_a_read_only_install_and_home(venv, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    python = venv / "bin" / "python"
    command = _read_only_command([venv, home], python)
    if command is None:
        pytest.skip("cannot make a folder read-only here (root without mount namespaces)")
    env = _environment(HOME=str(home), PYTHON_CHILD=str(python), CHILD_CODE=CHILD)
    try:
        result, stderr = _run_child(command, elsewhere, env)
    finally:
        if os.geteuid() != 0:
            for path in [venv, *venv.rglob("*"), home]:
                if not path.is_symlink():
                    path.chmod(path.stat().st_mode | 0o200)
    _check_result(result, venv)
    # the platform's folder in the read-only home, and one warning that it is not used
    assert Path(result["cache"]) == home / ".cache" / "bipedknee"
    assert len(result["warnings"]) == 1, result["warnings"]
    assert result["warnings"][0].startswith("CacheWarning: ")
    assert "BIPEDKNEE_CACHE_DIR" in result["warnings"][0]
    assert "compiling" not in stderr  # nothing is cached, so no "once"
    assert not list(home.rglob("*"))
