"""Gaits shared by the tests (optimised once per session and robot)."""

from __future__ import annotations

from functools import cache

import bipedknee as bk


@cache
def biped(name: str) -> bk.Biped:
    return bk.load_biped(name)


@cache
def gait(name: str, speed: float = 1.0) -> bk.Gait:
    return bk.optimize_gait(biped(name), speed)
