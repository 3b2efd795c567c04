"""Helpers shared by the test modules (random walking configurations, finite differences, the
processes of the fault tests)."""

from __future__ import annotations

import signal
import time

import numpy as np

#: Bounds of the random walking configurations: knees flexed (negative theta1, theta4), hips and
#: stance-shin angle moderate [rad].
THETA_LOW = np.array([-1.0, -0.5, -0.5, -1.0, -0.4])
THETA_HIGH = np.array([-0.05, 0.5, 0.5, -0.05, 0.4])


def random_theta(rng: np.random.Generator) -> np.ndarray:
    """A configuration Theta = (theta1, theta2, theta3, theta4, q1) in the walking range [rad]."""
    return rng.uniform(THETA_LOW, THETA_HIGH)


def random_rate(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    """A Theta rate with entries uniform in [-scale, scale] [rad/s]."""
    return rng.uniform(-scale, scale, size=5)


def central_difference(f, x: np.ndarray, direction: np.ndarray, h: float) -> np.ndarray:
    """Directional derivative (f(x + h d) - f(x - h d)) / 2h of a vector/matrix function."""
    return (np.asarray(f(x + h * direction)) - np.asarray(f(x - h * direction))) / (2.0 * h)


def richardson_difference(f, x: np.ndarray, direction: np.ndarray, h: float) -> np.ndarray:
    """Directional derivative by Richardson extrapolation of central differences (error O(h^4)).

    Steps of about 1e-3 keep the truncation error near 1e-12 relative with a wide margin over the
    rounding errors, which plain central differences with tiny steps amplify."""
    coarse = central_difference(f, x, direction, h)
    fine = central_difference(f, x, direction, h / 2.0)
    return (4.0 * fine - coarse) / 3.0


def assert_same_table(got_folder, ref_folder, columns, rtol: float) -> None:
    """Two study folders hold the same points with the same values in ``columns`` (floats to
    ``rtol`` relative, everything else equal)."""
    from bipedknee.study.runner import read_table

    ref = {(r["robot"], r["speed"]): r for r in read_table(ref_folder)}
    got = {(r["robot"], r["speed"]): r for r in read_table(got_folder)}
    assert got.keys() == ref.keys()
    for key, row in ref.items():
        for col in columns:
            a, b = row[col], got[key][col]
            if isinstance(a, float):
                np.testing.assert_allclose(b, a, rtol=rtol, err_msg=f"{key} {col}")
            else:
                assert b == a, (key, col)


def chromium_screenshot_command(chromium, url: str, png, profile, budget_ms: int) -> list[str]:
    """Headless Chromium drawing ``url`` into ``png`` (800 x 600) with software WebGL, after
    ``budget_ms`` of virtual time (flags from the reference's library facts)."""
    return [
        chromium,
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        f"--user-data-dir={profile}",
        "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
        url,
    ]


def restore_ctrl_c() -> None:
    """``preexec_fn`` of a child that a test interrupts with SIGINT: a process started from a
    background shell (CI runners, ``nohup``, ``cmd &``) inherits an ignored SIGINT, and Python then
    installs no KeyboardInterrupt handler; a user's terminal gives the default disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# ---------------------------------------------------------------------- processes (fault tests)
def family(pid: int) -> list:
    """The process ``pid`` and every process under it (psutil.Process objects); empty once
    ``pid`` has ended and been reaped."""
    import psutil

    try:
        parent = psutil.Process(pid)
        return [parent, *parent.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def alive(processes) -> list:
    """Processes still running (a zombie has ended: only its exit status is left; a process
    that ends between two looks at it counts as ended)."""
    import psutil

    out = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def wait_gone(processes, timeout: float = 10.0) -> list:
    """Wait up to ``timeout`` [s] for the processes to end; those still running."""
    deadline = time.monotonic() + timeout
    while alive(processes) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive(processes)


def wait_for(predicate, timeout: float = 120.0, what: str = "condition") -> None:
    """Poll ``predicate`` every 20 ms until it holds (AssertionError after ``timeout`` [s])."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


#: Longest wait for the phase at which a test signals a command [s]: a bound for a machine
#: shared with other jobs (the phases take seconds to tens of seconds when it is idle), not a
#: timing expectation.
PHASE_TIMEOUT = 600.0

#: Longest wait for a signalled command to exit [s] (its workers are ended within 2 s each).
EXIT_TIMEOUT = 120.0


def signal_when(
    proc,
    predicate,
    what: str,
    signum: int,
    workers: int = 2,
    timeout: float = PHASE_TIMEOUT,
) -> tuple[str, list]:
    """Send ``signum`` to the subprocess ``proc`` (a ``subprocess.Popen``) once ``predicate()``
    holds *and* its worker pool is up, wait for it to exit, and check that every process seen
    under it while waiting has ended (its workers end with it).

    The phase is an observed event (a file written, the pool's processes running), never a
    sleep; every process that appeared under the command while waiting is checked, not only
    those present at the signal (a later phase's pool included).

    Args:
        proc: The running command.
        predicate: When to signal it (e.g. "a row of the exploration exists").
        what: The phase, for the messages.
        signum: The signal (SIGINT, SIGTERM, SIGKILL).
        workers: Processes expected under it (the worker pool), at least.
        timeout: Longest wait for the phase [s].

    Returns:
        The command's stderr (``""`` if it was not piped) and the processes checked.
    """
    import psutil

    seen: dict = {}

    def look() -> int:
        processes = alive(family(proc.pid))
        for p in processes:
            seen.setdefault((p.pid, p.create_time()), p)
        return len(processes)

    def ready() -> bool:
        if proc.poll() is not None:
            return True
        try:
            return look() >= 1 + workers and bool(predicate())
        except psutil.Error:  # a process gone while looked at: look again
            return False

    wait_for(ready, timeout, what)
    assert proc.poll() is None, f"the command ended before {what}"
    look()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=EXIT_TIMEOUT)
    err = err or ""
    if isinstance(err, bytes):
        err = err.decode(errors="replace")
    left = wait_gone(list(seen.values()), 10.0)
    name = signal.Signals(signum).name
    assert left == [], f"processes outlived a {name} at {what}: {left}; stderr: {err[-2000:]}"
    return err, list(seen.values())


def kill_when(proc, predicate, what: str, workers: int = 2, timeout: float = PHASE_TIMEOUT) -> list:
    """SIGKILL the subprocess ``proc`` once ``predicate()`` holds and its workers are up, and
    check that it and every process seen under it end (:func:`signal_when`).

    Returns:
        The processes that were killed or ended with it.
    """
    _, processes = signal_when(proc, predicate, what, signal.SIGKILL, workers, timeout)
    assert proc.returncode == -signal.SIGKILL
    return processes


#: Columns of a design table that differ between runs (durations).
DESIGN_TIMINGS = ("wall_time",)


def assert_same_design_table(rows, reference) -> None:
    """Two design tables hold the same designs in the same order with the same values (floats
    to 1e-9 relative; the durations aside)."""
    import math

    assert [r["id"] for r in rows] == [r["id"] for r in reference]
    for row, ref in zip(rows, reference, strict=True):
        for key, value in ref.items():
            if key in DESIGN_TIMINGS:
                continue
            if isinstance(value, float):
                assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert row[key] == value, key
