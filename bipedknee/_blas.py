"""One BLAS thread while a gait is solved (process-wide, reference counted, thread-safe).

The matrices of a gait problem are small (at most a few hundred rows); a BLAS that starts a thread
per core only adds synchronisation, and worker processes whose BLAS threads share the same cores
slowed each other down threefold (measured on 2 cores). :func:`one_blas_thread` limits BLAS to one
thread for as long as any solve of the process runs.

``threadpoolctl``'s limits are process-wide. Entered from several threads at once (a thread pool
running study points, a Dask worker with several threads), plain nested ``threadpool_limits``
blocks restore the original limit when the *first* of them ends, while the others still run: their
BLAS calls then switch thread counts in the middle of a solve. Here the first entry sets the limit
and the last exit restores it.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_lock = threading.Lock()
_depth = 0
_limiter: Any = None


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Limit BLAS to one thread until the last concurrent user of this context has left it."""
    global _depth, _limiter
    with _lock:
        if _depth == 0:
            from threadpoolctl import threadpool_limits

            _limiter = threadpool_limits(limits=1, user_api="blas")
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _limiter.restore_original_limits()
                _limiter = None


def depth() -> int:
    """How many solves of this process hold the one-thread limit now (for tests)."""
    return _depth
