"""The motion a replay shows, sampled at its keyframes: NumPy and Pinocchio, no Meshcat.

A gait file holds one step in stance-relative coordinates (the stance foot pinned at the origin),
so the same samples serve both legs: step ``k = 0 .. steps-1`` has the left leg in stance when
``k`` is even and the right leg when it is odd, its configuration is
``FastSingleSupport(biped, stance).configuration(theta)`` with the base moved forward by
``k * step_length``, and its time is ``k * period + t``. The legs alternate and the robot advances
step after step; the animation loops. :func:`playback` samples that motion into a
:class:`Playback`, which the Meshcat scene (:mod:`bipedknee.viz.scene`) draws.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .._validation import as_positive
from ..exceptions import InvalidInput
from ..gait.fast_profile import fast_profile
from ..gait.result import Gait
from ..model.biped import Biped, load_biped

#: Largest frame rate accepted [frames/s]: four times a video's rate, past what a screen shows;
#: the browser interpolates between keyframes, so more only enlarges an offline page.
MAX_FPS = 240.0

#: Largest number of steps accepted: 1000 steps of a 0.4 s gait are about 7 minutes of walking,
#: far past any look at a gait, and still within :data:`MAX_FRAMES` at 30 fps.
MAX_STEPS = 1000

#: Most keyframes of one replay (``steps * period * fps``): each costs about 20 us to sample and
#: 2.7 kB and 1.2 ms in an offline page (measured: 1000 steps of 0.39 s at 30 fps, 11 795
#: frames, 33 MB in 15 s), so 50 000 frames are a 135 MB page and a minute; the bounds on steps,
#: fps and a gait file's period alone would allow 14 million.
MAX_FRAMES = 50_000

#: Steps a replay shows by default: three of each leg, enough to see the legs alternate and the
#: robot advance, a few seconds of animation at 1 m/s.
DEFAULT_STEPS = 6

#: Keyframes per second of gait time by default [1/s]: a video's rate; the browser interpolates
#: between keyframes, so more only enlarges an offline page.
DEFAULT_FPS = 30.0

#: Playback speed relative to real time by default (1: the gait's own time).
DEFAULT_RATE = 1.0

#: The legs, in the order of their stance: the left leg stands on even steps.
SIDES = ("left", "right")


@dataclass(frozen=True)
class Playback:
    """The motion shown by a replay, sampled at the animation's keyframes.

    Attributes:
        robot: Robot name.
        steps: Number of steps.
        period: Step duration [s].
        step_length: Step length [m].
        fps: Keyframes per second of gait time.
        times: Gait time of each keyframe, ``0 .. steps * period`` [s], shape (n,).
        step: Step index of each keyframe, shape (n,).
        configurations: Tree coordinates X of the biped at each keyframe [m, rad], (n, nx).
        com: Centre of mass (x, z) [m], (n, 2).
        stance_foot: Stance-foot position (x, z) [m], (n, 2).
        ground_reaction: Stance-foot reaction (Rx, Rz) [N], (n, 2), or ``None`` (no arrow).
        knee_centers: Knee instantaneous centre (x, z) per side [m], each (n, 2); empty for
            revolute knees.
    """

    robot: str
    steps: int
    period: float
    step_length: float
    fps: float
    times: np.ndarray
    step: np.ndarray
    configurations: np.ndarray
    com: np.ndarray
    stance_foot: np.ndarray
    ground_reaction: np.ndarray | None
    knee_centers: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Length of the replay, ``steps * period`` [s]."""
        return self.steps * self.period

    @property
    def frames(self) -> np.ndarray:
        """Keyframe times in animation frames, ``times * fps`` (the last one may be fractional)."""
        return self.times * self.fps

    def stance(self, index: int) -> str:
        """Stance leg at keyframe ``index``."""
        return SIDES[int(self.step[index]) % 2]


def playback(
    gait: Gait, biped: Biped, steps: int = DEFAULT_STEPS, fps: float = DEFAULT_FPS
) -> Playback:
    """Sample the replay of a gait at its keyframes (see the module docstring).

    Keyframes are at ``0, 1/fps, 2/fps, ...`` and at ``steps * period`` exactly, so the animation
    lasts ``steps * period``; Theta is interpolated with cubic Hermite splines of the gait samples
    (positions and rates), the ground reaction linearly.

    Args:
        gait: The gait.
        biped: Its biped.
        steps: Number of steps, >= 1.
        fps: Keyframes per second of gait time [1/s].

    Returns:
        The playback.

    Raises:
        InvalidInput: Bad timing, or more than :data:`MAX_FRAMES` keyframes.
    """
    steps, fps, _ = check_timing(steps, fps, 1.0)
    period, length = float(gait.period), float(gait.step_length)
    if not (math.isfinite(period) and period > 0 and math.isfinite(length)):
        raise InvalidInput("gait.period", gait.period, "a finite period > 0 [s]")
    if steps * period * fps > MAX_FRAMES:
        raise InvalidInput(
            "steps * period * fps",
            steps * period * fps,
            f"at most {MAX_FRAMES} keyframes (MAX_FRAMES; {steps} steps of {period:g} s at "
            f"{fps:g} fps)",
        )
    times = frame_times(steps * period, fps)
    step = np.minimum((times // period).astype(int), steps - 1)
    local = np.clip(times - step * period, 0.0, period)
    theta, reaction = _interpolate(gait, local)
    fast = {side: fast_profile(biped, side) for side in SIDES}
    data = biped.model.createData()
    n = times.size
    X = np.empty((n, biped.nx))
    com = np.empty((n, 2))
    centers = {side: np.empty((n, 2)) for side in SIDES} if biped.is_closed_loop else {}
    for j in range(n):
        stance = SIDES[step[j] % 2]
        shift = step[j] * length
        X[j] = fast[stance].configuration(theta[j])
        X[j, 0] += shift
        com[j] = pin.centerOfMass(biped.model, data, X[j])[[0, 2]]
        for side in centers:
            centers[side][j] = _knee_center(biped, theta[j], side, stance) + (shift, 0.0)
    feet = np.column_stack([step * length, np.zeros(n)])
    return Playback(
        biped.name, steps, period, length, fps, times, step, X, com, feet, reaction, centers
    )


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Keyframe times ``0, 1/fps, ...`` below ``duration``, and ``duration`` itself [s]."""
    count = max(1, math.ceil(duration * fps - 1e-6))
    return np.append(np.arange(count) / fps, duration)


def gait_and_robot(gait, robot, check_robot: bool = True) -> tuple[Gait, Biped]:
    """The gait and its robot, checked to belong together (unless ``check_robot`` is False)."""
    if not isinstance(check_robot, bool):
        raise InvalidInput("check_robot", check_robot, "True or False")
    if isinstance(gait, (str, os.PathLike)):
        gait = Gait.load(gait)
    if not isinstance(gait, Gait):
        raise InvalidInput("gait", gait, "a Gait or the path of a gait file")
    if isinstance(robot, Biped):
        biped = robot
    elif robot is None:  # the gait's own record: a built-in name or URDF text, never a path
        biped = gait.load_robot()
    else:
        biped = load_biped(robot, **dict(gait.robot_parameters))  # named by the caller
    if check_robot:
        gait.check_fit(biped)
    return gait, biped


def check_timing(steps, fps, rate) -> tuple[int, float, float]:
    """``steps``, ``fps`` and ``rate`` checked against :data:`MAX_STEPS` and :data:`MAX_FPS`."""
    if (
        isinstance(steps, bool)
        or not isinstance(steps, (int, np.integer))
        or not 1 <= steps <= MAX_STEPS
    ):
        raise InvalidInput("steps", steps, f"an integer from 1 to {MAX_STEPS}")
    fps = as_positive(fps, "fps")
    if fps > MAX_FPS:
        raise InvalidInput("fps", fps, f"at most {MAX_FPS:g} frames per second")
    return int(steps), fps, as_positive(rate, "rate")


def _interpolate(gait: Gait, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = gait.samples
    t = np.asarray(s.t, dtype=float)
    if t.size >= 2 and np.all(np.diff(t) > 0):
        from scipy.interpolate import CubicHermiteSpline

        theta = CubicHermiteSpline(t, s.q, s.dq, axis=0)(local)
    else:  # degenerate sampling: nearest-neighbour safe linear interpolation
        theta = np.column_stack([np.interp(local, t, s.q[:, i]) for i in range(5)])
    reaction = np.column_stack([np.interp(local, t, s.ground_reaction[:, i]) for i in range(2)])
    return theta, reaction


def _knee_center(biped: Biped, theta: np.ndarray, side: str, stance: str) -> np.ndarray:
    from ..model.fourbar import instantaneous_center

    return instantaneous_center(biped, theta, side, stance)[0]


def single_configuration(biped: Biped, theta: np.ndarray, stance: str) -> Playback:
    """The one-keyframe :class:`Playback` of a single-support configuration Theta [rad]."""
    x = fast_profile(biped, stance).configuration(theta)
    data = biped.model.createData()
    com = pin.centerOfMass(biped.model, data, x)[[0, 2]]
    centers = {}
    if biped.is_closed_loop:
        centers = {side: _knee_center(biped, theta, side, stance)[None] for side in SIDES}
    step = np.array([0 if stance == "left" else 1])
    return Playback(
        biped.name,
        1,
        0.0,
        0.0,
        1.0,
        np.zeros(1),
        step,
        x[None],
        com[None],
        np.zeros((1, 2)),
        None,
        centers,
    )
