"""Compilation of the kernels (Numba options and their on-disk cache), and a small dense solver.

The compiled kernels are cached in ``kernels/<key>/`` of the package's cache folder
(:func:`bipedknee._cache.cache_dir`; under ``$NUMBA_CACHE_DIR/bipedknee/`` when the user set
``NUMBA_CACHE_DIR``), never next to the installed sources. ``<key>`` hashes the source of every
kernel module and the Numba version, and Numba's own freshness stamp of each cached function is
that same hash: Numba checks only the file of the function it loads, but the kernels call one
another across files (:mod:`.lane` calls all the others), so an edit to any kernel file must
invalidate every cached kernel. Cached code of other sources is never read (a new key is a new,
empty folder); nothing touches the installed files.

The first kernel that misses the cache logs one line (logger ``bipedknee``, level WARNING, so
that it shows on stderr without any logging set up, and in the application's log when it has
one): the compilation that follows takes several seconds, once per machine. When the cache folder
cannot be written, the kernels compile in every process and one
:class:`~bipedknee._cache.CacheWarning` says so instead.
"""

from __future__ import annotations

import hashlib
import logging
import os
import subprocess
from functools import lru_cache
from pathlib import Path

import numba
from numba import njit
from numba.core import caching

from ... import _cache
from . import _llvm

#: The kernels release the GIL; division by zero gives inf/NaN as in NumPy (the callers check
#: finiteness). Caching is attached by :func:`kernel` (a cache of its own, see the module doc).
JIT = {"nogil": True, "error_model": "numpy"}

#: Measured first-use compilation of the kernels an optimisation needs, on the
#: 2-core machine of the figures of docs/performance.md [s] (``benchmarks/bench_first_run.py``):
#: in one process, and with a helper process compiling half of them on the second core
#: (:func:`bipedknee.gait.compilation.compile_in_background`).
COMPILE_SECONDS = 13
COMPILE_SECONDS_HELPED = 8

_SOURCES = Path(__file__).parent
_log = logging.getLogger("bipedknee")
_announced = False


@lru_cache(maxsize=1)
def source_key() -> str:
    """Hash of the source of every kernel module, of the members of the layout's enumerations
    (the registry's groups, settings and quantities at the check points; the width of ``End``,
    set by the highest Bezier degree), of the registry's numerical guards, of the Numba
    version and of the kernels' LLVM settings (:mod:`._llvm`; 16 hex digits)."""
    from ..constraints import GUARDS  # compile-time constants of the kernels
    from .layout import ENUMS

    digest = hashlib.sha256(f"numba {numba.__version__}\0llvm {_llvm.cache_key()}\0".encode())
    for enum in ENUMS:
        members = " ".join(f"{m.name}={int(m)}" for m in enum)
        digest.update(f"{enum.__name__}: {members}\0".encode())
    digest.update("".join(f"{k}={v!r}\0" for k, v in GUARDS.items()).encode())
    for path in sorted(_SOURCES.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_folder() -> Path:
    """Folder of the compiled kernels of these sources (it may not exist yet)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    root = Path(user) / "bipedknee" if user else _cache.cache_dir() / "kernels"
    return root / source_key()


#: A folder of compiled kernels of other sources (another version, an edit) unused for this long
#: is deleted when a process compiles [s].
STALE_AFTER = 30 * 24 * 3600


@lru_cache(maxsize=1)
def _writable_cache_folder() -> Path | None:
    folder = _cache.writable_folder(cache_folder())
    if folder is not None:
        try:
            os.utime(folder)  # last used: see prune_cache
        except OSError:
            pass
    return folder


def prune_cache(folder: Path, now: float | None = None) -> list[Path]:
    """Delete the folders next to ``folder`` that hold kernels of other sources and were not used
    (by a process importing the kernels) for :data:`STALE_AFTER`; returns those deleted."""
    import shutil
    import time

    now = time.time() if now is None else now
    deleted = []
    for other in folder.parent.iterdir():
        name = other.name
        if other == folder or len(name) != 16 or name.strip("0123456789abcdef"):
            continue
        try:
            if other.is_dir() and now - other.stat().st_mtime > STALE_AFTER:
                shutil.rmtree(other)
                deleted.append(other)
        except OSError:
            pass
    return deleted


class _Locator(caching._CacheLocator):
    """Numba cache locator of the kernels: the folder of :func:`cache_folder`, with the hash of
    every kernel source as the freshness stamp of each function."""

    def __init__(self, py_func, folder: Path):
        self._py_file = py_func.__code__.co_filename
        self._lineno = py_func.__code__.co_firstlineno
        self._folder = folder

    def get_cache_path(self) -> str:
        return str(self._folder)

    def get_source_stamp(self) -> str:
        return source_key()

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        folder = _writable_cache_folder()
        return None if folder is None else cls(py_func, folder)


class _CacheImpl(caching.CompileResultCacheImpl):
    _locator_classes = [_Locator]


class _KernelCache(caching.FunctionCache):
    """Numba's function cache with the kernels' locator; announces the first compilation, and
    waits for a kernel that a helper process is compiling (:func:`expect_from_helper`)."""

    _impl_class = _CacheImpl

    def __init__(self, py_func):
        super().__init__(py_func)
        self._name = f"{py_func.__module__}.{py_func.__qualname__}"

    def _load(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except Exception:  # an unreadable or truncated cache file is a miss, not an error
            return None

    def load_overload(self, sig, target_context):
        result = self._load(sig, target_context)
        if _helper is not None and self._name in _helper[1]:
            if result is None:
                if await_helper(self._name):
                    result = self._load(sig, target_context)
            else:  # it saved this one: reap it once it is done
                reap_helper()
        if result is None:
            announce_compilation()
        return result

    def save_overload(self, sig, data):
        try:
            super().save_overload(sig, data)
        except OSError as exc:  # e.g. a full disk: the compiled kernel still runs, uncached
            self.disable()
            _cache.warn_unwritable(cache_folder(), f"{type(exc).__name__}: {exc}")


#: Longest wait for a helper process's kernels before compiling them here instead [s].
HELPER_TIMEOUT = 120.0

# (process, names of the kernels it compiles, file of its stderr) while one runs
_helper: tuple | None = None


def expect_from_helper(process, names, log=None) -> None:
    """Have the kernels ``names`` (``module.qualname``) of this process load from the cache once
    the helper ``process`` (a :class:`subprocess.Popen` compiling them into the same folder)
    has ended, instead of compiling them here meanwhile."""
    global _helper
    _helper = (process, frozenset(names), log)


def await_helper(name: str | None = None) -> bool:
    """Wait for the helper process (when ``name`` is one of its kernels, or for any when None):
    True when it ended cleanly (its kernels are then in the cache), False when there was none to
    wait for or it failed (those kernels then compile in this process, as without a helper)."""
    global _helper
    if _helper is None or (name is not None and name not in _helper[1]):
        return False
    process, _, log = _helper
    _helper = None
    try:
        code = process.wait(HELPER_TIMEOUT)
    except subprocess.TimeoutExpired:  # a hung helper: compile here instead
        process.kill()
        process.wait()
        code = f"no end after {HELPER_TIMEOUT:g} s"
    except BaseException:  # Ctrl-C, SIGTERM: the helper's work is no longer wanted
        process.kill()
        raise
    failed = code != 0
    if failed:
        detail = ""
        if log is not None:
            try:
                log.seek(0)
                detail = log.read().decode(errors="replace").strip()[-2000:]
            except (OSError, ValueError):
                pass
        _log.info(
            "bipedknee: the kernels' helper process failed (%s), compiling here%s",
            code,
            f": {detail}" if detail else "",
        )
    if log is not None:
        log.close()
    return not failed


def reap_helper() -> None:
    """Collect the helper process if it has ended (nothing while it runs)."""
    if _helper is not None and _helper[0].poll() is not None:
        await_helper()


def announce_compilation() -> None:
    """Log the one line of the first compilation of the process (later calls do nothing)."""
    global _announced
    if not _announced:
        _announced = True
        folder = _writable_cache_folder()
        if folder is not None:
            prune_cache(folder)
        _log.warning(
            "bipedknee: compiling the evaluation kernels for this machine, once "
            "(about %d s; cached in %s)",
            COMPILE_SECONDS if _helper is None else COMPILE_SECONDS_HELPED,
            _writable_cache_folder() or cache_folder(),
        )


def cache_is_complete() -> bool:
    """Whether :func:`bipedknee.gait.compilation.compile_kernels` filled the kernels' cache folder (the
    one found when the kernels were imported)."""
    folder = _writable_cache_folder()
    return folder is not None and (folder / "complete").is_file()


def mark_cache_complete() -> None:
    """Record that the cache holds every kernel (nothing when it cannot be written)."""
    folder = _writable_cache_folder()
    if folder is not None:
        try:
            (folder / "complete").touch()
        except OSError:
            pass


def is_cached(dispatcher) -> bool:
    """Whether the cache folder holds a compiled version of the kernel ``dispatcher``."""
    cache = getattr(dispatcher, "_cache", None)
    return isinstance(cache, _KernelCache) and os.path.isfile(cache._cache_file._index_path)


def kernel(function=None, *, inline: bool = False):
    """``numba.njit(**JIT)`` with the kernels' on-disk cache (compiled on first call) and their
    LLVM settings (:mod:`._llvm`).

    ``inline=True``: a helper of other kernels, inlined into each caller (Numba's
    ``inline="always"``) rather than compiled as a function of its own, which costs a compilation
    of its own (measured: five helpers of :func:`~.step.step_margins` compiled apart added 2.6 s
    to a cold cache's 12 s).
    """
    if function is None:
        return lambda f: kernel(f, inline=inline)
    dispatcher = njit(**JIT, inline="always" if inline else "never")(function)
    _llvm.apply_to(dispatcher)  # the kernels' LLVM settings, for these kernels only
    try:
        cache = _KernelCache(dispatcher.py_func)
    except RuntimeError:  # no writable folder: Numba found no locator (one CacheWarning issued)
        return dispatcher
    dispatcher._cache = cache  # what Dispatcher.enable_caching does with its own cache class
    return dispatcher


@kernel
def solve_in_place(A, B):
    """Solve ``A X = B`` in place (Gaussian elimination with partial pivoting): B (n, k) becomes
    X; returns False for a singular matrix. A is overwritten."""
    n, k = B.shape
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if A[piv, c] == 0.0:
            return False
        if piv != c:
            for j in range(n):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            for j in range(k):
                B[c, j], B[piv, j] = B[piv, j], B[c, j]
        for r in range(c + 1, n):
            factor = A[r, c] / A[c, c]
            for j in range(c, n):
                A[r, j] -= factor * A[c, j]
            for j in range(k):
                B[r, j] -= factor * B[c, j]
    for c in range(n - 1, -1, -1):
        for j in range(k):
            acc = B[c, j]
            for i in range(c + 1, n):
                acc -= A[c, i] * B[i, j]
            B[c, j] = acc / A[c, c]
    return True
