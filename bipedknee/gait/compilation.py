"""Compilation of the evaluation kernels ahead of their first use.

:func:`compile_kernels` compiles (or loads) every kernel an optimisation runs, once per machine;
:func:`compile_in_background` splits a cold cache's compilation over two processors.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from . import kernels


def compile_kernels(robot: str = "revolute") -> bool:
    """Compile (the first time on a machine) or load every kernel an optimisation runs, in this
    process: a finite-difference batch and one full evaluation.

    The study calls it before it starts its worker processes, so that a cold cache is filled once
    (and announced once) instead of by every worker at the same time. The kernels are the same for
    every robot (their types do not depend on it). A cache already filled this way is not loaded
    again (:func:`bipedknee.gait.kernels._jit.cache_is_complete`).

    Returns:
        True when the kernels were compiled or loaded, False when the cache was already complete.
    """
    from ..model.biped import load_biped
    from .kernels import _jit
    from .problem import GaitProblem

    if _jit.cache_is_complete():
        return False
    compile_in_background()
    problem = GaitProblem(load_biped(robot), 1.0)
    p = problem.initial_guess()
    problem.scaled_batch(np.vstack([p, p + 1e-6]))
    problem.evaluate(p, problem.options.output_nodes)
    _jit.await_helper()  # complete only once the helper, if any, has saved everything
    _jit.mark_cache_complete()
    return True


# --------------------------------------------------------------- compilation on two processors
#: What a helper process compiles on a cold cache while this process compiles the rest (the
#: kernels the optimiser meets first: :func:`kernels.angles <bipedknee.gait.kernels.angles>`,
#: :func:`~bipedknee.gait.kernels.lane_start`, :func:`~bipedknee.gait.kernels.lane_path` and the kernels
#: they call), in this order, with the one signature each gets (the same for every robot):
#: the small solver that this process meets seconds later inside
#: :func:`~bipedknee.gait.kernels.impact_operators` (it loads it from the cache when the helper has
#: saved it by then, else compiles it too), then :func:`~bipedknee.gait.kernels.lane_margins` with the
#: kernels it calls, :func:`~bipedknee.gait.kernels.profile_post` and
#: :func:`~bipedknee.gait.kernels.step_margins` (:data:`HELPER_KERNELS`: this process waits for the
#: helper rather than compiling them too). The two halves take about the same time: 5.8 s of CPU
#: (``lane_start`` and ``lane_path`` with the kernels they call) and 6.0 s (``lane_margins``) on the
#: 2-core machine at a load of 5, measured one after the other in one process.
HELPER_SIGNATURES = (
    ("solve_in_place", "f8[:, ::1], f8[:, ::1]"),
    (
        "lane_margins",
        "f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[::1, :], f8[::1, :], "
        "f8[:, :, ::1], f8, f8, f8[:, ::1], i8[::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], i8[::1], f8[::1]",
    ),
)

#: The kernels this process waits for while a helper runs (those it compiles in any case).
HELPER_KERNELS = tuple(
    f"{getattr(kernels, name).py_func.__module__}.{name}"
    for name in ("lane_margins", "profile_post", "step_margins")
)

_HELPER_CODE = (
    "import sys; sys.path.append(sys.argv[1]); from bipedknee.gait import compilation; "
    "compilation._helper_main(*sys.argv[2:])"
)
_helper_started = False
_helper_lock = threading.Lock()


def processors() -> int:
    """Processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def busy() -> bool:
    """Whether the processors are already taken: a load average (last minute) of at least one
    process per processor. A helper would then wait for a processor while this process waits
    for it (measured: 16-23 s instead of 13-14 s in one process at a load of 3-5 on 2 cores)."""
    try:
        return os.getloadavg()[0] >= processors()
    except (AttributeError, OSError):  # pragma: no cover - no load average (Windows)
        return False


def compile_in_background() -> bool:
    """On a cold kernel cache and a machine with two processors or more, start one helper
    process that compiles and caches the kernels of :data:`HELPER_SIGNATURES` while this process
    compiles the others as it meets them; this process then loads the helper's kernels from the
    cache (waiting for it when it needs one first). Once per process; nothing when the cache is
    complete, holds the helper's kernels already or cannot be written, on one processor, on a
    machine already :func:`busy`, or when the helper cannot start.

    The helper ends with this process (:func:`bipedknee._lifetime.end_with_parent`), Numba writes
    each cache file whole (a temporary file renamed), and a helper that fails, hangs or is
    killed only leaves its kernels to compile here, as without it.

    Returns:
        Whether a helper was started.
    """
    global _helper_started
    from .kernels import _jit

    _jit.reap_helper()  # one that ended after this process loaded its last kernel
    with _helper_lock:  # two threads optimising at once: one helper
        if _helper_started:
            return False
        _helper_started = True
    folder = _jit._writable_cache_folder()
    if folder is None or processors() < 2 or busy() or _jit.cache_is_complete():
        return False
    if all(_jit.is_cached(getattr(kernels, name)) for name, _ in HELPER_SIGNATURES):
        return False  # its work is done (by an earlier process)
    # the folder of this package last on the helper's path (found even when this process added
    # it at run time); a helper that imports other sources has another cache folder, and stops
    root = str(Path(__file__).resolve().parents[2])
    log = tempfile.TemporaryFile()
    try:
        process = subprocess.Popen(
            [sys.executable, "-c", _HELPER_CODE, root, str(os.getpid()), str(folder)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=log,
        )
    except OSError:
        log.close()
        return False
    _jit.expect_from_helper(process, HELPER_KERNELS, log)
    return True


def _helper_main(parent: str, folder: str) -> None:
    """The helper process of :func:`compile_in_background`."""
    from numba.core import sigutils

    from .._lifetime import end_with_parent
    from .kernels import _jit

    end_with_parent(int(parent))
    if str(_jit._writable_cache_folder()) != folder:
        sys.exit(f"bipedknee helper: kernel cache {_jit._writable_cache_folder()}, not {folder}")
    _jit._announced = True  # the parent logs the one line of the first compilation
    for name, signature in HELPER_SIGNATURES:
        # a tuple of types, as a call compiles it: the cache's index is keyed by the signature
        # as given (the string would be another entry)
        args, _ = sigutils.normalize_signature(f"({signature})")
        getattr(kernels, name).compile(tuple(args))
