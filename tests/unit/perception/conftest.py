"""Fixtures of the perception tests."""

from __future__ import annotations

import pytest

from service.perception import DepthDetector
from service.simulation import sim_detector


@pytest.fixture(scope="session")
def detector() -> DepthDetector:
    """The depth detector calibrated for the simulated cell's camera and empty bin
    (read-only; it caches the empty bin per camera pose: one per worker)."""
    return sim_detector()
