"""Children that end with their parent, and signals that wait for a file to be complete."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from bipedknee import _lifetime

psutil = pytest.importorskip("psutil")

#: A parent that starts a child watching it (no death signal: the portable watchdog alone), prints
#: the child's pid and sleeps until it is killed; the child prints "watching" (to the same pipe)
#: once its watchdog runs.
PARENT = textwrap.dedent(
    """
    import subprocess, sys, time
    child = subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2]])
    print(child.pid, flush=True)
    time.sleep(600)
    """
)
CHILD = textwrap.dedent(
    """
    import importlib.util, os, sys, time
    spec = importlib.util.spec_from_file_location("lifetime", sys.argv[1])
    lifetime = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lifetime)
    lifetime.end_with_parent(os.getppid(), death_signal=False)
    print("watching", flush=True)
    time.sleep(600)
    """
)


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_the_watchdog_ends_a_child_whose_parent_is_killed(signum):
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, CHILD, _lifetime.__file__],
        stdout=subprocess.PIPE,
        text=True,
    )
    # the parent's line (the child's pid) and the child's ("watching"), in either order: the
    # parent is signalled once the child watches it, not after a guess of its start-up time
    lines = sorted(parent.stdout.readline().strip() for _ in range(2))
    assert lines[1] == "watching", lines
    child = psutil.Process(int(lines[0]))
    assert child.is_running() and child.ppid() == parent.pid
    parent.send_signal(signum)
    parent.wait()
    tic = time.monotonic()
    try:
        child.wait(timeout=5)
    except psutil.TimeoutExpired:
        child.kill()
        pytest.fail("the child outlived its parent by 5 s")
    # one watchdog period, plus the time to start a process on a loaded machine
    assert time.monotonic() - tic < 5 * _lifetime.WATCH_INTERVAL + 2.0


def test_a_signal_waits_for_the_end_of_a_critical_section():
    previous = signal.signal(signal.SIGTERM, _lifetime.raise_for_signal)
    steps = []
    try:
        with pytest.raises(_lifetime.Terminated):
            with _lifetime.critical():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler runs here, and defers the exception
                steps.append("finished")
        assert steps == ["finished"]
        with pytest.raises(KeyboardInterrupt):  # outside a section: at once
            _lifetime.raise_for_signal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGTERM, previous)
