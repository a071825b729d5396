"""A sphere turns any way, whatever length and width it is given (only ellipsoids are
told round or elongated by their footprint)."""

from __future__ import annotations

from service.planning.fingers.config import FingerPlannerConfig
from service.planning.fingers.search import limit_for, rotation_limit_deg


def test_a_sphere_turns_any_way_whatever_its_footprint():
    for dims in [(0.08, 0.05, 0.07), (0.05, 0.08, 0.07), (0.2, 0.1, 0.1)]:
        assert rotation_limit_deg("sphere", dims) is None
        assert rotation_limit_deg("sphere", dims, ellipsoid_round_ratio=1.0) is None
        assert limit_for(FingerPlannerConfig(), "sphere", dims) is None
    assert rotation_limit_deg("ellipsoid", (0.08, 0.05, 0.07)) == 10
