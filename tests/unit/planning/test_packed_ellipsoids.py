"""Top grasps in a bin packed with mangoes (paper Experiment II-2, Figs. 8 and 14b).

Across its minor axis a packed mango's fingertips land on its neighbours' tops
whatever small turn is tried; an elongated ellipsoid that fits the hand's aperture may
be turned any way, and the fingertips then find the gaps beyond its rounded ends.
"""

from __future__ import annotations

import json
import math
from importlib import resources

import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import PlannerConfig
from service.planning.fingers import ELONGATED_LIMIT_DEG, rotation_limit_deg
from service.planning.fingers.search import limit_for
from service.planning.neighbours import Obstacles
from service.planning.placement import search_placement

MANGO = (0.12, 0.085, 0.075)
LEMON = (0.068, 0.055, 0.055)


def _packed(catalog):
    doc = json.loads(resources.files("service.data").joinpath("scenarios/exp2-clutter.json").read_text())
    return load_scene(doc, catalog)


def test_an_elongated_ellipsoid_that_fits_the_aperture_may_turn_any_way():
    assert rotation_limit_deg("ellipsoid", MANGO) == ELONGATED_LIMIT_DEG  # the hand unknown: the shape's limit
    assert rotation_limit_deg("ellipsoid", MANGO, max_aperture=DEFAULT_HAND.max_aperture) is None
    assert rotation_limit_deg("ellipsoid", LEMON, max_aperture=DEFAULT_HAND.max_aperture) is None
    # longer than the aperture: the ends cannot both be reached
    assert rotation_limit_deg("ellipsoid", MANGO, max_aperture=0.11) == ELONGATED_LIMIT_DEG
    # flat-ended or flat-sided shapes keep their limit whatever the hand
    assert rotation_limit_deg("cylinder", (0.10, 0.04, 0.04), max_aperture=0.13) == ELONGATED_LIMIT_DEG
    assert rotation_limit_deg("box", (0.08, 0.05, 0.05), max_aperture=0.13) == ELONGATED_LIMIT_DEG
    cfg = PlannerConfig().fingers
    assert limit_for(cfg, "ellipsoid", MANGO) == ELONGATED_LIMIT_DEG
    assert limit_for(cfg, "ellipsoid", MANGO, DEFAULT_HAND.max_aperture) is None


@pytest.mark.parametrize("oid", ["mango-9", "mango-10", "mango-8"])
def test_fingertips_of_a_packed_mango_find_the_gaps_beyond_its_ends(catalog, oid):
    scene = _packed(catalog)
    o = scene.object(oid)
    obstacles = Obstacles(scene)
    axis = o.yaw + 0.5 * math.pi  # across the minor axis (the paper's HIR)
    narrow = search_placement(o, obstacles, DEFAULT_HAND, base_yaw=axis, centre=(o.x, o.y), limit_deg=ELONGATED_LIMIT_DEG)
    # within +-10 deg every fingertip placement stands on a neighbour's top
    assert narrow.contacts and narrow.overlap > 0.02
    free = search_placement(
        o, obstacles, DEFAULT_HAND, base_yaw=axis, centre=(o.x, o.y),
        limit_deg=limit_for(PlannerConfig().fingers, o.entry.shape, o.entry.dimensions, DEFAULT_HAND.max_aperture),
    )
    assert free.feasible and free.contacts == () and free.overlap == 0.0
    assert abs(math.remainder(free.rotation, math.pi)) > math.radians(ELONGATED_LIMIT_DEG)
