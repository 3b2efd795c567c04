"""Child processes that end with their parent, however the parent ends.

A study's worker processes and the replay's Meshcat server call :func:`end_with_parent` when
they start: on Linux the kernel sends them SIGKILL when their parent dies (``PR_SET_PDEATHSIG``,
set with ``prctl`` through ctypes), and on every platform a watchdog thread ends them once their
parent process is gone (their parent pid changes). A parent that is killed with SIGKILL, which
runs no cleanup of its own, therefore leaves no process behind.

On Windows the parent pid does not change when the parent dies, so the watchdog cannot see it:
there the command line still ends its workers and server on Ctrl-C, but a killed parent may leave
them behind.

This module uses the standard library only: the Meshcat server loads it by file path, without
importing the package.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
PR_SET_PDEATHSIG = 1

#: Seconds between two checks of the watchdog: a child outlives its parent by at most this.
WATCH_INTERVAL = 0.25


def _set_parent_death_signal(signum: int) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent thread ends."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
        return False


def end_with_parent(
    parent: int, interval: float = WATCH_INTERVAL, death_signal: bool = True
) -> threading.Thread:
    """End this process when the process ``parent`` is gone.

    When ``parent`` is this process's parent (``fork`` and ``spawn`` start methods), the watchdog
    checks the parent pid, which changes the moment the parent dies; otherwise (a ``forkserver``
    in between) it checks that ``parent`` still exists.

    Args:
        parent: Pid of the process to end with, read in that process (this process may have been
            orphaned before it got here, which the first check finds).
        interval: Seconds between two checks of the watchdog thread [s].
        death_signal: Also set Linux's parent-death signal (SIGKILL) when ``parent`` is the
            direct parent. It fires when the parent *thread* that started this process ends, so
            leave it off for a child that must outlive the thread that started it (the replay's
            server).

    Returns:
        The watchdog thread (a daemon).
    """
    direct = os.getppid() == parent
    if direct and death_signal and hasattr(signal, "SIGKILL"):
        _set_parent_death_signal(signal.SIGKILL)
    if _gone(parent, direct):  # the parent died before the death signal was set
        os._exit(1)
    thread = threading.Thread(
        target=_watch,
        args=(parent, direct, interval),
        name="bipedknee-parent-watchdog",
        daemon=True,
    )
    thread.start()
    return thread


def _gone(parent: int, direct: bool) -> bool:
    if direct:
        return os.getppid() != parent
    try:
        os.kill(parent, 0)
    except ProcessLookupError:
        return True
    except OSError:  # pragma: no cover - not ours to signal, or no such call (Windows)
        return False
    return False


def _watch(parent: int, direct: bool, interval: float) -> None:
    while True:
        time.sleep(interval)
        if _gone(parent, direct):
            os._exit(1)  # no cleanup: a worker holds nothing the parent did not write itself


# ------------------------------------------------------------------ signals in the main process
class Terminated(BaseException):
    """SIGTERM as an exception (like KeyboardInterrupt for SIGINT), so that ``finally`` blocks
    run: worker processes and servers are stopped, locks released."""


_critical_depth = 0
_pending: list[int] = []


def raise_for_signal(signum: int, frame: object = None) -> None:
    """Signal handler: SIGINT raises KeyboardInterrupt, SIGTERM :class:`Terminated`; inside a
    :func:`critical` section of the main thread the exception waits for its end."""
    if _critical_depth > 0:
        _pending.append(signum)
        return
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated


class critical:
    """Context manager: a section (a file written and renamed) that a signal handled by
    :func:`raise_for_signal` does not cut in half. A no-op outside the main thread, where Python
    runs no signal handler."""

    def __enter__(self) -> critical:
        global _critical_depth
        self._main = threading.current_thread() is threading.main_thread()
        if self._main:
            _critical_depth += 1
        return self

    def __exit__(self, *exc: object) -> None:
        global _critical_depth
        if not self._main:
            return
        _critical_depth -= 1
        if _critical_depth == 0 and _pending:
            signum = _pending[0]
            _pending.clear()
            if exc[0] is None:
                raise_for_signal(signum)
