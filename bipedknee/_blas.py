"""One BLAS thread while a gait is solved (process-wide, reference counted, thread-safe).

The matrices of a gait problem are small (at most a few hundred rows); a BLAS that starts a thread
per core only adds synchronisation, and worker processes whose BLAS threads share the same cores
slowed each other down threefold (measured on 2 cores). The thread count also changes the
rounding of BLAS results, which the optimiser amplifies: the revolute gait at 0.9 m/s has
delta 0.92010396769 with one BLAS thread and 0.92010396902 with two. :func:`one_blas_thread` keeps
BLAS on one thread for as long as any solve of the process runs, so that the API, the command
line and every executor of a study (processes, threads, Dask workers) give the same numbers.

Two properties of ``threadpoolctl`` (3.8) need care when solves run in several threads at once:

* A pthreads OpenBLAS has one process-wide pool, and ``threadpoolctl`` lets only one *controlling
  thread* change it; calls from other threads silently do nothing. A thread that once used
  ``threadpool_limits`` outside a ``with`` block stays the controller, and every other thread's
  limit is then ignored.
* Nested ``with threadpool_limits(...)`` blocks in several threads restore the original limit
  when the *first* of them ends, while the others still run.

Here the first solve to start sets the process-wide limit and the last to end restores it, each
time after releasing the controlling thread (``OpenBLASController.clear_controlling_thread``, the
documented way to reset it), and every solve also limits its own thread for BLAS libraries whose
limits are per thread (an OpenMP-threaded OpenBLAS).

Finding the BLAS libraries means scanning every shared library the process has loaded, which
``threadpool_limits`` does on every call (3.4 ms per call measured here, more under load, and a
solve made three such calls). One ``threadpoolctl.ThreadpoolController`` is kept instead and its
``limit`` used (0.08 ms); it is made again only when modules have been imported since it was
made, because a BLAS library is loaded by the extension module that links it, so a library
loaded after the first solve is still found.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_lock = threading.Lock()
_depth = 0
_shared: Any = None
_controller: Any = None
_modules_seen = -1  # len(sys.modules) when _controller was made


def controller() -> Any:
    """The process's ``ThreadpoolController``, made again when modules were imported since."""
    with _lock:
        return _controller_locked()


def _controller_locked() -> Any:
    global _controller, _modules_seen
    if _controller is None or len(sys.modules) != _modules_seen:
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
        _modules_seen = len(sys.modules)
    return _controller


def _release_control() -> None:
    """Let any thread change OpenBLAS's process-wide pool (no-op for older threadpoolctl)."""
    import threadpoolctl

    controller = getattr(threadpoolctl, "OpenBLASController", None)
    clear = getattr(controller, "clear_controlling_thread", None)
    if clear is not None:
        clear(force=True)


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS to one thread until the last concurrent user of this context has left it."""
    global _depth, _shared
    with _lock:
        pools = _controller_locked()
        if _depth == 0:
            _release_control()
            _shared = pools.limit(limits=1, user_api="blas")
            _release_control()
        _depth += 1
    try:
        # per-thread pools; for a process-wide pool this sets the limit it already has
        with pools.limit(limits=1, user_api="blas"):
            yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _release_control()
                _shared.restore_original_limits()
                _release_control()
                _shared = None


def depth() -> int:
    """How many solves of this process hold the one-thread limit now (for tests)."""
    return _depth
