"""Helpers shared by the test modules (random walking configurations, finite differences)."""

from __future__ import annotations

import signal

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
