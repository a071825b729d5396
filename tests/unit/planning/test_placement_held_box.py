"""A fingertip over a flat-topped neighbour that a wall holds (service.planning.placement):
the box neither gives way nor lets the finger slide off, so such a placement is
infeasible; clipping its edge, or a round or free neighbour, stays a cost.

Bin of scene_doc: 0.6 x 0.4 m, walls at y = +-0.2 m (bin frame). A cucumber (22 x 4.5 cm,
at most +-10 degrees of turn) lies along x; the hand starts across it, so the thumb and
the fingers land 6.5 cm to either side of it.
"""

from __future__ import annotations

import math

import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import DEFAULT_CONFIG
from service.planning.neighbours import Obstacles
from service.planning.placement import search_placement
from service.planning.stiffness import decide_stiffness, placement_stiffness
from service.planning.world_model import build_world_model
from tests.doubles import UniformMap, scene_doc

R = 0.5 * DEFAULT_HAND.finger_width
BOOK_HALF_WIDTH = 0.085  # the book lies along x: 24 cm along the wall, 17 cm across


def _place(catalog, objects, target="c"):
    scene = load_scene(scene_doc(objects), catalog)
    o = scene.object(target)
    return scene, search_placement(o, Obstacles(scene), DEFAULT_HAND, base_yaw=o.yaw + 0.5 * math.pi, centre=(o.x, o.y))


def _cucumber_beside_book(gap: float, book_y: float | None = None, cucumber_y: float = -0.005):
    """The cucumber at ``cucumber_y`` and a book whose far edge lies ``gap`` m from the +y wall."""
    y = 0.2 - BOOK_HALF_WIDTH - gap if book_y is None else book_y
    return [("c", "cucumber", 0.0, cucumber_y, 0.0), ("b", "book", 0.0, y, 0.0)]


def test_a_fingertip_over_a_book_held_by_a_wall_is_infeasible_at_every_turn(catalog):
    # the book's near edge is 3 cm from the cucumber: the fingers' centres land 3.7 cm
    # inside it, and the mirrored hand puts the thumb there
    scene, p = _place(catalog, _cucumber_beside_book(0.002))
    assert not p.feasible
    assert "b" in p.contacts and "b" in p.wall_bound
    assert p.wall_clearance > 0.0  # no fingertip in a wall: the book decides
    # in the world model: a top grasp kept with its placement infeasible, and the hand
    # compliant, since no stiffness gets the finger past the book
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG, order=["cucumber"], world_model_id="wm")
    (g,) = [g for g in wm.grasps if g.object_id == "c" and g.grasp_type == "top"]
    assert g.finger_feasible is False
    decision = decide_stiffness(g.vision_score, g.fragility, g.neighbourhood_mpv, DEFAULT_HAND)
    assert placement_stiffness(decision, g, DEFAULT_HAND).level == "low"


def test_the_same_book_away_from_the_wall_is_a_contact_to_pierce(catalog):
    # 6 cm off the wall the book can give way by more than the fingertip reaches into
    # it: the placement stays feasible, the overlap a cost
    _, p = _place(catalog, _cucumber_beside_book(0.06, book_y=0.2 - BOOK_HALF_WIDTH - 0.06, cucumber_y=-0.06))
    assert p.feasible and "b" in p.contacts and p.wall_bound == ()
    assert R < p.overlap < 0.06


def test_a_book_with_less_room_to_the_wall_than_the_fingertip_reaches_into_it_is_held(catalog):
    # 3 cm off the wall, but the thumb reaches 4.5 cm into the book: pushed aside, the
    # book meets the wall before the finger is past it
    _, p = _place(catalog, _cucumber_beside_book(0.03, book_y=0.2 - BOOK_HALF_WIDTH - 0.03, cucumber_y=-0.03))
    assert not p.feasible and "b" in p.contacts and p.wall_bound == ("b",)
    assert p.overlap > 0.03 and p.wall_clearance > 0.0  # the book decides, not a wall


def test_a_fingertip_clipping_the_edge_of_a_held_book_stays_feasible(catalog):
    # the book's near edge half a finger radius beyond the fingers' centres (its far edge
    # 4.5 mm from the wall): the fingertips reach into it by less than their radius
    cucumber_y = -0.045
    edge = cucumber_y + 0.5 * DEFAULT_HAND.thumb_to_fingers + 0.5 * R
    _, p = _place(catalog, [("c", "cucumber", 0.0, cucumber_y, 0.0), ("b", "book", 0.0, edge + BOOK_HALF_WIDTH, 0.0)])
    assert p.feasible
    assert "b" in p.contacts and p.wall_bound == ("b",)
    assert 0.0 < p.overlap < 2 * R


def test_a_round_neighbour_held_by_a_wall_under_a_fingertip_stays_a_cost(catalog):
    # an orange against the +y wall, the fingers' centres on it: a finger slides down its flank
    orange_y = 0.2 - 0.039 - 0.002
    _, p = _place(catalog, [("c", "cucumber", 0.0, orange_y - 0.039 - 0.03, 0.0), ("o", "orange", 0.0, orange_y, 0.0)])
    assert p.feasible
    assert p.wall_bound == ("o",)


def test_a_neighbour_a_fingertip_would_push_into_a_wall_is_held_beyond_a_finger_width_of_it(catalog):
    # a banana along x, 2.5 cm from the -y wall (more than a finger width), the cucumber's
    # thumb on its +y side: the thumb pushes it across its width toward the wall, so it is
    # held where the thumb reaches farther into it than its 2.5 cm of room
    banana_r, room = 0.019, 0.025
    by = -0.2 + banana_r + room
    for overlap, held in ((0.015, False), (0.028, True)):
        cy = by + banana_r - overlap + 0.5 * DEFAULT_HAND.finger_width + 0.5 * DEFAULT_HAND.thumb_to_fingers
        scene = load_scene(scene_doc([("c", "cucumber", 0.0, cy, 0.0), ("n", "banana", 0.0, by, 0.0)]), catalog)
        o = scene.object("c")
        p = search_placement(o, Obstacles(scene), DEFAULT_HAND, base_yaw=o.yaw + 0.5 * math.pi, centre=(o.x, o.y),
                             limit_deg=0, openings_deg=(0.0,), shift=False)
        assert p.rotation == 0.0 and p.contacts == ("n",) and p.overlap == pytest.approx(overlap)
        assert (p.wall_bound == ("n",)) is held
