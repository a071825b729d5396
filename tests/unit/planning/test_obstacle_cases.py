"""Cases of the obstacle index that the simpler scenes leave open: a region that a
table's own axes cannot tell apart from it, obstacles with zero tolerance or zero
margin, and the fingertip checks with several candidates, an oblique press and the
width of the band of objects near a wall.

Scenes are 0.6 × 0.4 m bins (walls at x = ±0.3 m, y = ±0.2 m in the bin frame).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.neighbours import Obstacles, pinned_under_fingertips
from spatial.footprint import rectangle
from tests.doubles.scenes import scene_doc

#: a 0.1 × 0.1 m table, 5 cm high, over x 0.15..0.25 and y -0.05..0.05
TABLE = {"id": "table-b", "kind": "table", "pose": {"x": 0.2, "y": 0.0, "yaw": 0.0}, "size": [0.1, 0.1, 0.05], "edges": ["-x"]}
FINGER = DEFAULT_HAND.finger_width
R_TIP = 0.5 * FINGER
#: fingertips far from every object, to fill a hand's three tips
AWAY = np.array([[0.05, -0.12], [0.1, -0.12]])


def _scene(catalog, objects=(), constraints=()):
    return load_scene(scene_doc(list(objects), constraints=list(constraints)), catalog)


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _pinned(obs, tip, **kw):
    kw.setdefault("support_height", 0.0)
    kw.setdefault("exclude", set())
    return pinned_under_fingertips(obs, np.vstack([tip, AWAY]), FINGER, **kw)


# ---------------------------------------------------------------- regions

def test_a_region_beside_a_table_corner_is_apart_from_it_though_their_extents_overlap(catalog):
    # a square turned by 45° off the table's (-x, +y) corner: along x and along y the
    # two overlap by 1 cm, but the square's own diagonal axis separates them by 1.4 cm
    obs = Obstacles(_scene(catalog, constraints=[TABLE]))
    diamond = rectangle(0.15 - 0.03, 0.05 + 0.03, math.pi / 4, 0.04 * math.sqrt(2), 0.04 * math.sqrt(2))
    assert obs.hits(diamond) == []
    # moved 2.5 cm toward the corner along the diagonal, it enters the table
    inside = diamond + 0.025 * np.array([1.0, -1.0]) / math.sqrt(2)
    assert [h.id for h in obs.hits(inside)] == ["table-b"]


def test_obstacles_apart_from_the_region_are_no_neighbours_even_with_zero_tolerance(catalog):
    sc = _scene(catalog, [("a", "apple", 0.0, 0.0, 0.0)], [TABLE])
    obs = Obstacles(sc, tolerance=0.0)
    # x 0.04..0.06: 2.5 mm beside the apple, inside its bounding circle; 9 cm from the
    # table and 14 cm from the nearest wall
    beside = rectangle(0.05, 0.0, 0.0, 0.02, 0.02)
    assert obs.hits(beside) == []
    # 1 mm into the apple: the apple alone
    into = beside - np.array([0.0035, 0.0])
    hits = obs.hits(into)
    assert [h.id for h in hits] == ["a"]
    assert hits[0].magnitude == pytest.approx(0.001, abs=5e-4)


def test_the_table_a_hand_reaches_down_to_is_no_obstacle_even_with_zero_margin(catalog):
    sc = _scene(catalog, constraints=[TABLE])
    obs = Obstacles(sc, margin=0.0)
    region = rectangle(0.14, 0.0, 0.0, 0.04, 0.04)  # 1 cm into the table
    height = sc.tables[0].height
    assert obs.hits(region, support_height=height) == []
    assert [h.id for h in obs.hits(region, support_height=height - 0.001)] == ["table-b"]


def test_a_neighbour_level_with_the_support_is_no_obstacle_even_with_zero_margin(catalog):
    sc = _scene(catalog, [("a", "apple", 0.0, 0.0, 0.0)])
    obs = Obstacles(sc, margin=0.0)
    region = rectangle(0.04, 0.0, 0.0, 0.02, 0.02)  # 7.5 mm into the apple
    top = float(obs.tops[0])
    assert obs.hits(region, support_height=top) == []
    assert [h.id for h in obs.hits(region, support_height=top - 0.001)] == ["a"]


# ---------------------------------------------------------------- pinned neighbours

def _orange_at_minus_x_wall(catalog, gap, y=0.0, others=()):
    """An orange ``gap`` m from the -x wall at ``y``; its index, centre and radius."""
    sc = _scene(catalog, [*others, ("o", "orange", -0.3 + 0.039 + gap, y, 0.0)])
    obs = Obstacles(sc)
    i = [o.id for o in sc.objects].index("o")
    return obs, obs.centres[i], obs.radii[i]


def test_a_neighbour_at_the_wall_and_level_with_the_support_is_not_pressed_even_with_zero_margin(catalog):
    sc = _scene(catalog, [("o", "orange", -0.3 + 0.039 + 0.001, 0.0, 0.0)])
    obs = Obstacles(sc, margin=0.0)
    tip = obs.centres[0] + (obs.radii[0] + R_TIP - 0.015) * _unit(0.0)  # presses it 1.5 cm toward the wall
    top = float(obs.tops[0])
    assert _pinned(obs, tip, support_height=top) == ()
    assert _pinned(obs, tip, support_height=top - 0.001) == ("o",)


def test_the_band_of_objects_near_a_wall_is_a_finger_width_and_the_clearance_wide(catalog):
    # the orange a finger width from the wall; with 1 cm clearance a press of 1.5 cm
    # brings it within the clearance of the wall
    obs, centre, radius = _orange_at_minus_x_wall(catalog, FINGER)
    gap = float(obs.wall_gaps[0])
    assert gap == pytest.approx(FINGER, abs=1e-3)
    tip = centre + (radius + R_TIP - 0.015) * _unit(0.0)
    assert _pinned(obs, tip, clearance=0.01) == ("o",)
    assert _pinned(obs, tip, clearance=0.002) == ()  # 2.2 cm to the wall, pressed by 1.5


def test_a_press_at_an_angle_meets_the_wall_later_than_one_straight_at_it(catalog):
    # the orange 5 mm from the -x wall, pressed by 6 mm
    obs, centre, radius = _orange_at_minus_x_wall(catalog, 0.005)
    straight = centre + (radius + R_TIP - 0.006) * _unit(0.0)
    assert _pinned(obs, straight) == ("o",)  # 5 mm to the wall < 6 mm + 2 mm clearance
    # pressed at 70° to the wall's normal: along the push the wall is about
    # 5 / cos 70° ≈ 13 mm away, more than the press and the clearance
    oblique = centre + (radius + R_TIP - 0.006) * _unit(math.radians(70))
    assert _pinned(obs, oblique) == ()


def test_every_candidate_under_a_fingertip_is_checked(catalog):
    # in the (-x, +y) corner: the orange "o" against the -x wall, the tip pressing it
    # 1.8 cm toward that wall; "a", another orange against the +y wall, lies just
    # beyond the tip: inside the reach of its bounding circle, 0.5 mm short of touching
    y = 0.2 - 0.039 - 0.001
    a_x = -0.3 + 0.039 + 0.001 + 0.03 + (0.039 + R_TIP - 0.0005)
    obs, centre, radius = _orange_at_minus_x_wall(catalog, 0.001, y=y, others=[("a", "orange", a_x, y, 0.0)])
    tip = centre + 0.03 * _unit(0.0)
    ia = 0
    assert np.linalg.norm(obs.centres[ia] - tip) < obs.radii[ia] + R_TIP  # a candidate of the tip
    assert _pinned(obs, tip) == ("o",)  # "a" is not touched; "o" behind it in the list is pinned
    assert _pinned(obs, tip, exclude={"a"}) == ("o",)
