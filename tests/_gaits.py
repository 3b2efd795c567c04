"""The robots and gaits shared by the test modules, built once per session.

One cache for the whole suite: every test that needs a robot or its energy-optimal gait at a
speed takes it from here (``from _gaits import biped, gait``), and the session fixtures of
``conftest.py`` are the same objects.
"""

from __future__ import annotations

from functools import cache

import bipedknee as bk


@cache
def biped(name: str) -> bk.Biped:
    """A built-in robot with its default (seed) parameters."""
    return bk.load_biped(name)


@cache
def gait(name: str, speed: float = 1.0) -> bk.Gait:
    """The energy-optimal gait of a built-in robot at a speed [m/s] (about 2 s per robot)."""
    return bk.optimize_gait(biped(name), speed)
