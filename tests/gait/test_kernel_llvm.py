"""LLVM settings of the kernels' compilation (bipedknee.gait.kernels._llvm): parsing, that they
reach LLVM for the kernels only, the cache key, and gaits bit-identical to Numba's own settings."""

import json
import os
import subprocess
import sys
import textwrap
import threading

import numba
import pytest
from numba.core import codegen, config

from bipedknee.exceptions import InvalidInput
from bipedknee.gait import kernels
from bipedknee.gait.kernels import _jit, _llvm
from bipedknee.gait.kernels._llvm import LLVMSettings


def test_parse_reads_the_default_numba_and_fields():
    assert _llvm.parse(None) == _llvm.DEFAULT
    assert _llvm.parse("  ") == _llvm.DEFAULT
    assert _llvm.parse("numba") is None
    assert _llvm.parse(" Numba ") is None
    assert _llvm.parse("opt=3, loop_vectorize=1") == LLVMSettings(3, True, False)
    assert _llvm.parse("slp_vectorize=1") == LLVMSettings(1, False, True)


@pytest.mark.parametrize(
    "text", ["opt=0", "opt=4", "opt=-1", "opt=x", "fastmath=1", "opt", "opt=1,,loop_vectorize=0"]
)
def test_parse_refuses_what_it_cannot_honour(text):
    with pytest.raises(InvalidInput) as error:
        _llvm.parse(text)
    assert error.value.name in ("opt", _llvm.ENVIRONMENT)


def test_settings_refuse_a_level_zero_and_non_booleans():
    with pytest.raises(InvalidInput):
        LLVMSettings(opt=0)  # constant arrays become dynamic globals: no cache
    with pytest.raises(InvalidInput):
        LLVMSettings(opt=True)
    with pytest.raises(InvalidInput):
        LLVMSettings(loop_vectorize=1)


@pytest.fixture
def pass_builders(monkeypatch):
    """The (opt, loop_vectorize, slp_vectorize) of every full LLVM pass builder Numba makes (the
    cheap pre-pass at level 0 before the refcount pruning is left out)."""
    seen = []
    original = codegen.JITCPUCodegen._pass_builder

    def recorded(self, **kwargs):
        opt = int(kwargs.get("opt", config.OPT))
        if opt:
            vectorize = kwargs.get("loop_vectorize", config.LOOP_VECTORIZE)
            seen.append(
                (opt, bool(vectorize), bool(kwargs.get("slp_vectorize", config.SLP_VECTORIZE)))
            )
        return original(self, **kwargs)

    monkeypatch.setattr(codegen.JITCPUCodegen, "_pass_builder", recorded)
    return seen


def _fresh(scale):
    def f(x):  # a new function each time: compiled, never loaded from a cache
        return x * scale + 1.0

    return f


def test_a_kernel_compiles_with_the_settings_and_other_code_with_numbas(monkeypatch, pass_builders):
    chosen = LLVMSettings(opt=2, loop_vectorize=True, slp_vectorize=True)
    monkeypatch.setattr(_llvm, "settings", lambda: chosen)
    before = (int(config.OPT), config.LOOP_VECTORIZE, config.SLP_VECTORIZE)
    kernel = numba.njit(_fresh(2.0))
    _llvm.apply_to(kernel)
    assert kernel(1.5) == 4.0
    assert pass_builders and set(pass_builders) == {(2, True, True)}
    assert (int(config.OPT), config.LOOP_VECTORIZE, config.SLP_VECTORIZE) == before

    pass_builders.clear()
    other = numba.njit(_fresh(3.0))  # a user's function: Numba's settings
    assert other(1.0) == 4.0
    assert set(pass_builders) == {(int(before[0]), bool(before[1]), bool(before[2]))}

    pass_builders.clear()
    monkeypatch.setattr(_llvm, "settings", lambda: None)  # BIPEDKNEE_KERNEL_LLVM=numba
    untouched = numba.njit(_fresh(4.0))
    _llvm.apply_to(untouched)
    assert untouched(1.0) == 5.0
    assert set(pass_builders) == {(int(before[0]), bool(before[1]), bool(before[2]))}


def test_another_thread_compiles_with_numbas_settings_meanwhile(pass_builders):
    """A user's function compiled in another thread while a kernel's settings are applied waits
    for the compiler lock, then compiles with Numba's settings."""
    before = (int(config.OPT), bool(config.LOOP_VECTORIZE), bool(config.SLP_VECTORIZE))
    user = numba.njit(_fresh(5.0))
    results = []
    worker = threading.Thread(target=lambda: results.append(user(1.0)))
    with _llvm.applied(LLVMSettings(opt=2, loop_vectorize=not before[1])):
        worker.start()
        worker.join(0.5)
        assert worker.is_alive()  # waiting for Numba's compiler lock, held here
        assert (int(config.OPT), bool(config.LOOP_VECTORIZE)) == (2, not before[1])
    worker.join(60)
    assert results == [6.0]
    assert pass_builders and set(pass_builders) == {before}


def test_the_kernels_carry_the_settings(monkeypatch, pass_builders):
    # every kernel of the package compiles through the wrapper of apply_to
    assert _llvm.settings() == _llvm.parse(os.environ.get(_llvm.ENVIRONMENT))
    for name in ("lane_start", "lane_path", "lane_margins", "step_margins", "solve_in_place"):
        assert getattr(kernels, name).compile.__wrapped__ is not None, name
    # a kernel made by the decorator compiles with them (uncached here, so it compiles)
    chosen = LLVMSettings(opt=3, slp_vectorize=True)
    monkeypatch.setattr(_llvm, "settings", lambda: chosen)
    monkeypatch.setattr(_jit, "_writable_cache_folder", lambda: None)
    kernel = _jit.kernel(_fresh(0.5))
    assert not isinstance(kernel._cache, _jit._KernelCache)
    assert kernel(2.0) == 2.0
    assert set(pass_builders) == {(3, False, True)}


def test_the_settings_are_part_of_the_cache_key(monkeypatch):
    keys = set()
    for chosen in (LLVMSettings(), LLVMSettings(opt=3), LLVMSettings(loop_vectorize=True), None):
        monkeypatch.setattr(_llvm, "settings", lambda chosen=chosen: chosen)
        keys.add(_jit.source_key.__wrapped__())
    monkeypatch.setattr(config, "OPT", config._OptLevel(2))  # NUMBA_OPT=2 with Numba's settings
    keys.add(_jit.source_key.__wrapped__())
    assert len(keys) == 5


GAITS = textwrap.dedent(
    """
    import json, sys
    import bipedknee as bk
    from bipedknee.gait.kernels import _llvm
    out = {"settings": _llvm.cache_key()}
    for robot in ("revolute", "fourbar"):
        g = bk.optimize_gait(bk.load_biped(robot), speed=1.0)
        arrays = [g.samples.q, g.samples.dq, g.samples.ddq, g.samples.torque, g.impulse]
        out[robot] = [a.tobytes().hex() for a in arrays] + [float(g.cost).hex()]
    print(json.dumps(out))
    """
)


def _gaits(tmp_path, setting: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(BIPEDKNEE_CACHE_DIR=str(tmp_path / setting), BIPEDKNEE_KERNEL_LLVM=setting)
    done = subprocess.run(
        [sys.executable, "-c", GAITS],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_gaits_are_bit_identical_to_numbas_own_settings(tmp_path):
    """Both robots' gaits from kernels compiled (fresh caches, two processes) with the default
    settings and with Numba's own (level 3, loop vectorizer on): the same bits."""
    ours = _gaits(tmp_path, _llvm.DEFAULT.key)
    numbas = _gaits(tmp_path, _llvm.NUMBA)
    assert ours["settings"] == _llvm.DEFAULT.key and numbas["settings"].startswith(_llvm.NUMBA)
    for robot in ("revolute", "fourbar"):
        assert ours[robot] == numbas[robot], robot
