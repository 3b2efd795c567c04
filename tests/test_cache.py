"""The package's cache folder: where it is, what uses it, and compiled kernels that are never
stale."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import platformdirs
import pytest

import bipedknee
from bipedknee import _cache
from bipedknee.gait import compilation
from bipedknee.gait.kernels import _jit
from bipedknee.model import description as description_module
from bipedknee.study import runner as study_module

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def clean_environment(monkeypatch):
    for name in ("BIPEDKNEE_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(_cache, "_unwritable", {})
    monkeypatch.setattr(_cache, "_warned", False)
    return monkeypatch


def test_the_cache_folder_follows_the_platform_and_the_overrides(clean_environment, tmp_path):
    patch = clean_environment
    assert _cache.cache_dir() == Path(platformdirs.user_cache_dir("bipedknee", appauthor=False))
    if sys.platform.startswith("linux"):
        patch.setenv("HOME", str(tmp_path / "home"))
        assert _cache.cache_dir() == tmp_path / "home" / ".cache" / "bipedknee"
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        assert _cache.cache_dir() == tmp_path / "xdg" / "bipedknee"
    patch.setenv("BIPEDKNEE_CACHE_DIR", str(tmp_path / "mine"))
    assert _cache.cache_dir() == tmp_path / "mine"
    # the kernels: a folder per source key under the cache folder, or under NUMBA_CACHE_DIR
    key = _jit.source_key()
    assert _jit.cache_folder() == tmp_path / "mine" / "kernels" / key
    patch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert _jit.cache_folder() == tmp_path / "numba" / "bipedknee" / key


def test_rendered_urdfs_go_to_the_cache_folder(clean_environment, tmp_path):
    clean_environment.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    biped = bipedknee.load_biped("revolute", shin_length=0.52)
    (written,) = (tmp_path / "xdg" / "bipedknee" / "urdf").glob("revolute-*.urdf")
    assert written.read_text() == bipedknee.generate_urdf("revolute", shin_length=0.52)
    assert biped.description.arguments["shin_length"] == "0.52"


def test_default_arguments_use_the_shipped_urdfs_without_xacro(clean_environment, tmp_path):
    patch = clean_environment
    patch.setenv("BIPEDKNEE_CACHE_DIR", str(tmp_path / "cache"))

    def fail(*args, **kwargs):
        raise AssertionError("xacro ran for default arguments")

    patch.setattr(description_module, "generate_urdf", fail)
    patch.setitem(sys.modules, "xacro", None)  # importing xacro would fail too
    for name in ("revolute", "fourbar"):
        biped = bipedknee.load_biped(name)
        shipped = description_module.robots_directory() / "urdf" / f"{name}.urdf"
        assert biped.description.urdf == shipped.read_text()
        assert bipedknee.urdf_path(name) == shipped
    assert not (tmp_path / "cache").exists(), "nothing rendered, nothing written"


def test_an_unwritable_cache_folder_gives_one_warning_and_still_works(clean_environment, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")  # even root cannot create a folder below a file
    clean_environment.setenv("BIPEDKNEE_CACHE_DIR", str(blocker / "cache"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = bipedknee.load_biped("revolute", shin_length=0.52)
        second = bipedknee.load_biped("fourbar", thigh_mass=7.5)
    assert [w.category for w in caught] == [_cache.CacheWarning]
    assert str(blocker / "cache") in str(caught[0].message)
    assert "BIPEDKNEE_CACHE_DIR" in str(caught[0].message)
    assert first.description.urdf == bipedknee.generate_urdf("revolute", shin_length=0.52)
    assert second.description.arguments["thigh_mass"] == "7.5"


def test_importing_the_kernels_touches_no_source_file():
    sources = sorted((REPO / "bipedknee").rglob("*.py"))
    before = {p: p.stat().st_mtime_ns for p in sources}
    code = "import bipedknee.gait.kernels, bipedknee.gait.compilation"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
    assert {p: p.stat().st_mtime_ns for p in sources} == before
    assert not hasattr(_jit, "align_source_times")


# --------------------------------------------------------------------------- never stale
#: Prints the first scaled margin (step angle) and the cost of a batch at the initial guess, as
#: the optimiser reads them and in full evaluations, and which kernels compiled in this process.
PROBE = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import bipedknee as bk
    from bipedknee.gait.kernels import _jit
    from bipedknee.gait.problem import GaitProblem
    problem = GaitProblem(bk.load_biped("revolute"), 1.0)
    p = problem.initial_guess()
    P = np.vstack([p, p + 1e-3])
    scaled = problem.scaled_batch(P)
    full = problem.evaluate_batch(P)
    print(json.dumps({
        "scaled": [float(s.scaled_inequalities[0]) for s in scaled],
        "full": [float(s.scaled_inequalities[0]) for s in full],
        "cost": [float(s.cost) for s in scaled],
        "folder": str(_jit.cache_folder()),
        "compiled": _jit._announced,
        "file": bk.__file__,
    }))
    """
)

#: The edit: one line before the return of step_margins, in kernels/step.py only (the fused
#: kernels in lane.py compile it in, which is what Numba's own check of a function's file misses).
ANCHOR = "    return sc, vec, st, stacked, scaled, flags\n"
EDIT = "    for b in range(nb):\n        scaled[b, 0] += 1000.0\n"


def _probe(source: Path, cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(PYTHONPATH=str(source), BIPEDKNEE_CACHE_DIR=str(cache))
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=source.parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_an_edited_kernel_source_is_compiled_with_a_warm_cache(tmp_path):
    source = tmp_path / "src"
    shutil.copytree(
        REPO / "bipedknee", source / "bipedknee", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(REPO / "robots", source / "robots")  # found next to the package
    cache = tmp_path / "cache"
    cold = _probe(source, cache)
    assert Path(cold["file"]).is_relative_to(source)
    assert cold["compiled"] and cold["scaled"] == cold["full"]
    warm = _probe(source, cache)
    assert not warm["compiled"], "a warm cache compiles nothing"
    assert warm == {**cold, "compiled": False}
    sources = sorted(source.rglob("*.py"))
    times = {p: p.stat().st_mtime_ns for p in sources}

    step = source / "bipedknee" / "gait" / "kernels" / "step.py"
    text = step.read_text()
    assert text.count(ANCHOR) == 1, "the end of step_margins moved: update the test's anchor"
    step.write_text(text.replace(ANCHOR, EDIT + ANCHOR))
    times[step] = step.stat().st_mtime_ns
    edited = _probe(source, cache)
    assert edited["compiled"]
    assert edited["folder"] != cold["folder"], "a new source key, a new folder"
    # both views run the edited code: +1000 on the scaled step-angle margin, nothing else moved
    for route in ("scaled", "full"):
        assert edited[route] == pytest.approx([m + 1000.0 for m in cold[route]], abs=1e-9)
    assert edited["cost"] == cold["cost"]
    # and no source file's time was changed by any of the three processes
    assert {p: p.stat().st_mtime_ns for p in sources} == times
    # the edit undone: the first folder is used again, without compiling
    step.write_text(text)
    again = _probe(source, cache)
    assert again == {**cold, "compiled": False}


@pytest.mark.slow
def test_compile_kernels_fills_the_cache_once(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BIPEDKNEE_CACHE_DIR"] = str(tmp_path)
    code = "from bipedknee.gait import compilation; print(compilation.compile_kernels())"
    runs = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        for _ in range(2)
    ]
    assert [r.stdout.split()[-1] for r in runs] == ["True", "False"]
    assert runs[0].stderr.count("compiling the evaluation kernels") == 1
    assert "compiling" not in runs[1].stderr
    assert (tmp_path / "kernels" / _jit.source_key() / "complete").is_file()


def test_a_study_compiles_the_kernels_before_it_starts_workers(monkeypatch, tmp_path):
    order = []
    monkeypatch.setattr(_jit, "cache_is_complete", lambda: False)
    monkeypatch.setattr(compilation, "compile_kernels", lambda *a: order.append("compile"))
    executor = study_module.make_executor

    def recorded(*args):
        order.append("workers")
        return executor(*args)

    monkeypatch.setattr(study_module, "make_executor", recorded)
    bipedknee.run_study(free_limit=False,
        robots=["revolute"], speeds=[1.0], out=tmp_path / "s", workers=1, probe=False,
        restarts=0, progress=False, figures=False, sweeps=False,
    )  # fmt: skip
    assert order == ["compile", "workers"]


def test_a_truncated_cache_file_is_a_miss(tmp_path):
    """A damaged cache (an interrupted copy, a full disk) is recompiled, not an error."""
    from numba import njit

    cache = _jit._KernelCache(njit(lambda x: x + 1).py_func)
    cache._cache_file._index_path = str(tmp_path / "broken.nbi")
    (tmp_path / "broken.nbi").write_bytes(b"\x80\x04truncated")
    from numba.core.registry import cpu_target

    assert cache.load_overload((), cpu_target.target_context) is None


def test_folders_of_other_kernel_sources_unused_for_a_month_are_deleted(tmp_path):
    current = tmp_path / "0123456789abcdef"
    recent, old = tmp_path / "aaaaaaaaaaaaaaaa", tmp_path / "bbbbbbbbbbbbbbbb"
    stranger = tmp_path / "not-a-key"
    for folder in (current, recent, old, stranger):
        folder.mkdir()
        (folder / "x.nbi").write_text("")
    now = 1e9
    for folder, age in ((current, 90), (recent, 29), (old, 31), (stranger, 90)):
        os.utime(folder, (now - age * 86400, now - age * 86400))
    assert _jit.prune_cache(current, now=now) == [old]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in (current, recent, stranger)
    )


# ------------------------------------------------------- a cold cache compiled on two processors
_COUNTS = """
import json, sys, time
from numba.core.registry import CPUDispatcher
import bipedknee as bk
from bipedknee.gait import compilation, kernels
from bipedknee.gait.kernels import _jit
{setup}
wall = time.perf_counter()
compilation.compile_kernels()
wall = time.perf_counter() - wall
counts = {{}}
for name in dir(kernels):
    k = getattr(kernels, name)
    if isinstance(k, CPUDispatcher):
        counts[name] = [sum(k._cache_misses.values()), sum(k._cache_hits.values())]
print(json.dumps(dict(counts=counts, wall=wall, helper=_jit._helper is None)))
"""


def _counts(cache, setup=""):
    """Run compile_kernels in a fresh process on the cache folder ``cache``: ``({kernel:
    [compiled here, loaded]}, stderr)``. The machine counts as idle (a loaded CI machine would
    otherwise compile in one process)."""
    setup = "compilation.busy = lambda: False\n" + setup
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BIPEDKNEE_CACHE_DIR"] = str(cache)
    done = subprocess.run(
        [sys.executable, "-c", _COUNTS.format(setup=setup)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=cache,
    )
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["helper"]  # no helper left running or unreaped
    return out["counts"], done.stderr


def _kernel_names() -> set[str]:
    """Every kernel of the kernel modules compiled as a function of its own (not inlined)."""
    import importlib

    from numba.core.registry import CPUDispatcher

    names = set()
    for path in (REPO / "bipedknee" / "gait" / "kernels").glob("*.py"):
        module = importlib.import_module(f"bipedknee.gait.kernels.{path.stem}")
        names |= {
            n
            for n, v in vars(module).items()
            if isinstance(v, CPUDispatcher) and v.targetoptions.get("inline") != "always"
        }
    return names


def _cache_files(cache):
    folder = cache / "kernels" / _jit.source_key()
    return sorted(p.name for p in folder.glob("*.nbc"))


@pytest.mark.slow
@pytest.mark.skipif(compilation.processors() < 2, reason="a helper needs two processors")
def test_a_cold_cache_compiles_every_kernel_once_across_the_helper_and_this_process(tmp_path):
    counts, stderr = _counts(tmp_path)
    waited = {"lane_margins", "profile_post", "step_margins"}
    names = {name for name, _ in compilation.HELPER_SIGNATURES} | waited
    for name, (compiled, loaded) in counts.items():
        if name in waited:  # compiled by the helper, loaded here
            assert (compiled, loaded) == (0, 1), name
        elif name not in names:  # compiled here, by nobody else
            assert (compiled, loaded) == (1, 0), name
    # solve_in_place: loaded when the helper saved it in time, else compiled here too
    assert sum(counts["solve_in_place"]) <= 1
    assert stderr.count("compiling the evaluation kernels") == 1  # the helper logs nothing
    files = _cache_files(tmp_path)
    # one compiled version of each kernel: the helper's signatures are those of calls
    assert len(files) == len(_kernel_names()) and all(f.endswith(".1.nbc") for f in files), files
    later, stderr = _counts(tmp_path)  # a later process compiles nothing, starts no helper
    assert all(compiled == 0 for compiled, _ in later.values()), later
    assert "compiling" not in stderr
    assert _cache_files(tmp_path) == files


@pytest.mark.slow
@pytest.mark.skipif(compilation.processors() < 2, reason="a helper needs two processors")
@pytest.mark.parametrize(
    "helper", ["raise SystemExit('helper broken')", "import time; time.sleep(60)"]
)
def test_a_helper_that_fails_or_hangs_leaves_its_kernels_to_this_process(tmp_path, helper):
    setup = f"compilation._HELPER_CODE = {helper!r}; _jit.HELPER_TIMEOUT = 2.0"
    counts, stderr = _counts(tmp_path, setup)
    for name in ("lane_margins", "profile_post", "step_margins", "solve_in_place"):
        assert counts[name] == [1, 0], name  # compiled here after all
    assert stderr.count("compiling the evaluation kernels") == 1
    assert len(_cache_files(tmp_path)) == len(_kernel_names())
    # and the cache it left serves a later process whole
    later, _ = _counts(tmp_path)
    assert all(compiled == 0 for compiled, _ in later.values()), later


def test_no_helper_on_one_processor_a_busy_machine_an_unwritable_cache_or_a_second_call(
    monkeypatch, tmp_path
):
    started = []
    monkeypatch.setattr(
        compilation.subprocess, "Popen", lambda *a, **k: started.append(a) or pytest.fail("started")
    )
    monkeypatch.setattr(_jit, "cache_is_complete", lambda: False)
    monkeypatch.setattr(_jit, "is_cached", lambda kernel: False)
    monkeypatch.setattr(_jit, "_writable_cache_folder", lambda: tmp_path)
    monkeypatch.setattr(compilation, "processors", lambda: 1)
    monkeypatch.setattr(compilation, "_helper_started", False)
    assert compilation.compile_in_background() is False
    monkeypatch.setattr(compilation, "processors", lambda: 2)
    assert compilation.compile_in_background() is False  # once per process
    monkeypatch.setattr(compilation, "_helper_started", False)
    monkeypatch.setattr(compilation.os, "getloadavg", lambda: (2.0, 0.0, 0.0))
    assert compilation.busy() and compilation.compile_in_background() is False
    monkeypatch.setattr(compilation.os, "getloadavg", lambda: (1.5, 0.0, 0.0))
    assert not compilation.busy()
    monkeypatch.setattr(compilation, "_helper_started", False)
    monkeypatch.setattr(_jit, "_writable_cache_folder", lambda: None)
    assert compilation.compile_in_background() is False
    assert started == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal")
def test_the_helper_ends_with_its_parent(tmp_path):
    code = textwrap.dedent(
        """
        import os
        from bipedknee.gait import compilation
        from bipedknee.gait.kernels import _jit
        # the real _helper_main (which sets up its end with the parent), then a long stay
        compilation._HELPER_CODE = compilation._HELPER_CODE.replace(
            "compilation._helper_main", "compilation.HELPER_SIGNATURES = (); compilation._helper_main"
        ) + "; import time; time.sleep(60)"
        compilation.processors = lambda: 2
        compilation.busy = lambda: False
        assert compilation.compile_in_background()
        print(_jit._helper[0].pid, flush=True)
        os._exit(0)
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["BIPEDKNEE_CACHE_DIR"] = str(tmp_path)
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    pid = int(done.stdout.split()[-1])
    import time

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
        except FileNotFoundError:
            break
        if state in "ZX":
            break
        time.sleep(0.1)
    else:
        os.kill(pid, 9)
        pytest.fail(f"the helper {pid} outlived its parent")
