"""Shared fixtures of the bipedknee test suite (the robots of :mod:`_gaits`)."""

from __future__ import annotations

import pytest
from _gaits import biped as shared_biped

import bipedknee


@pytest.fixture(scope="session")
def revolute() -> bipedknee.Biped:
    """The biped with single-axis knees, default (seed) parameters."""
    return shared_biped("revolute")


@pytest.fixture(scope="session")
def fourbar() -> bipedknee.Biped:
    """The biped with four-bar knees, default (seed) parameters."""
    return shared_biped("fourbar")


@pytest.fixture(scope="session", params=["revolute", "fourbar"])
def biped(request) -> bipedknee.Biped:
    """Each of the two bipeds in turn."""
    return request.getfixturevalue(request.param)
