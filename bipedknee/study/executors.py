"""Where the study's tasks run: local processes, this process, an Executor or a Dask cluster.

The knee study (:mod:`.runner`) and the knee design search (:mod:`.design`) submit their tasks to
one executor made here from what the caller asked for: ``workers`` local processes (each ending
with the process that started it, however that ends: :mod:`bipedknee._lifetime`), this process
alone (``workers=1``), the caller's ``concurrent.futures.Executor`` or ``distributed.Client``
(never shut down here), or the address of a Dask scheduler (connected to and closed again).
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from .._lifetime import end_with_parent
from ..exceptions import InvalidInput


def check_scheduler(scheduler: Any) -> None:
    """Refuse a ``scheduler`` of another kind (before anything is written).

    Raises:
        InvalidInput: Not None, an address, an Executor or a ``distributed.Client``.
    """
    if not (
        scheduler is None
        or isinstance(scheduler, (str, Executor))
        or callable(getattr(scheduler, "get_executor", None))  # a distributed.Client
    ):
        raise InvalidInput(
            "scheduler",
            scheduler,
            "a Dask scheduler address tcp://HOST:PORT, a distributed.Client or a "
            "concurrent.futures.Executor",
        )


def make_executor(workers: int | None, scheduler: Any):
    """The executor of the points and its shutdown: ``shutdown(interrupted)`` waits for the
    workers, or ends them at once when the study was interrupted (local processes only)."""
    if isinstance(scheduler, Executor):  # the caller's: not shut down here
        return scheduler, lambda interrupted=False: None
    if scheduler is not None and not isinstance(scheduler, str):  # a distributed.Client
        return scheduler.get_executor(pure=False), lambda interrupted=False: None
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "--scheduler needs dask.distributed: pip install bipedknee[distributed]"
            ) from exc
        client = Client(scheduler)
        return client.get_executor(pure=False), lambda interrupted=False: client.close()
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InvalidInput("workers", workers, "an integer >= 1")
    if workers == 1:
        return InlineExecutor(), lambda interrupted=False: None
    pool = ProcessPoolExecutor(
        max_workers=workers or os.cpu_count() or 1,
        initializer=worker_init,
        initargs=(os.getpid(),),
    )

    def shutdown(interrupted: bool = False) -> None:
        if interrupted:  # end the points under way: they are computed again on resume
            processes = getattr(pool, "_processes", None) or {}
            for process in list(processes.values()):
                end_process(process)
        pool.shutdown(wait=not interrupted, cancel_futures=True)

    return pool, shutdown


def worker_init(parent: int) -> None:
    """Start of a worker process: it ends with the study's process, however that ends (see
    :mod:`._lifetime`), leaves Ctrl-C (sent to the whole terminal's process group) to it, and
    ends quietly on SIGTERM (a handler of the command line's is inherited through ``fork``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    end_with_parent(parent)


def end_process(process) -> None:
    try:
        process.terminate()
        process.join(timeout=2.0)
        if process.is_alive():  # pragma: no cover - a worker stuck in compiled code
            process.kill()
            process.join(timeout=2.0)
    except (OSError, ValueError, AssertionError):  # already gone
        pass


class InlineExecutor:
    """Runs submitted calls at once in this process (``workers=1``)."""

    def submit(self, fn, *args, **kwargs) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as exc:  # propagated by fut.result()
            fut.set_exception(exc)
        # Ctrl-C and SIGTERM (BaseException) propagate at once: the study ends now, not after
        # one more point of every chain
        return fut
