"""Fixtures of the unit tests of more than one package."""

from __future__ import annotations

import pytest

from hardware_adapters.robots.lwr import LWRKinematics


@pytest.fixture(scope="session")
def kin() -> LWRKinematics:
    """The LWR arm's kinematics (analytic FK/IK, joint limits); read-only, built once
    per worker so that its tests spread over the workers."""
    return LWRKinematics()
