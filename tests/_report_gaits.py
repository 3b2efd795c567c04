"""Real 1 m/s gaits for the plot and report tests, optimised once per session and robot."""

from __future__ import annotations

from functools import cache

import bipedknee as bk


@cache  # functools.lru_cache without a size limit
def gait(robot: str, speed: float = 1.0) -> bk.Gait:
    """The energy-optimal gait of a robot at a speed [m/s] (about 2 s per robot)."""
    return bk.optimize_gait(robot, speed)
