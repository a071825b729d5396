"""Finger-aware top-grasp placement (service.planning.placement): where the fingertips
land, what they meet, what it costs, and the openings searched.

Bin of scene_doc: 0.6 x 0.4 m, walls at x = +-0.3 m and y = +-0.2 m (bin frame). The hand
starts across the object's minor axis (base yaw = object yaw + pi/2).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.neighbours import Obstacles
from service.planning.placement import CONTACT_TOLERANCE, Placement, openings_for, search_placement
from tests.doubles import scene_doc

R = 0.5 * DEFAULT_HAND.finger_width
HX = 0.5 * DEFAULT_HAND.thumb_to_fingers
HY = 0.5 * DEFAULT_HAND.finger_spacing
ORANGE_R = 0.039


def place(catalog, objects, target="l", constraints=(), size=(0.6, 0.4, 0.18), centre=None, **kw):
    scene = load_scene(scene_doc(objects, constraints, size=size), catalog)
    o = scene.object(target)
    return search_placement(o, Obstacles(scene), DEFAULT_HAND, base_yaw=o.yaw + 0.5 * math.pi,
                            centre=centre or (o.x, o.y), **kw)


def test_a_free_object_gets_the_initial_grasp_with_its_fingertips_and_clearance(catalog):
    p = place(catalog, [("l", "lemon", 0.05, 0.0, 0.0)])
    assert p.feasible and p.rotation == 0.0 and p.opening_deg == 0.0
    assert p.yaw == pytest.approx(0.5 * math.pi)
    # thumb toward -y, the fingers toward +y, across the lemon
    assert p.tips == pytest.approx(np.array([[0.05, -HX], [0.05 + HY, HX], [0.05 - HY, HX]]), abs=1e-12)
    # the nearest walls are at y = +-0.2 m
    assert p.wall_clearance == pytest.approx(0.2 - HX - R)
    assert (p.overlap, p.contacts, p.wall_bound, p.cost) == (0.0, (), (), 0.0)


def test_the_fingertips_surround_the_given_hand_centre(catalog):
    p = place(catalog, [("l", "lemon", 0.05, 0.0, 0.0)], centre=(0.06, 0.01))
    assert p.tips.mean(axis=0) == pytest.approx([0.06, 0.01 + HX / 3])
    assert p.tips[0] == pytest.approx([0.06, 0.01 - HX])
    assert p.wall_clearance == pytest.approx(0.2 - 0.01 - HX - R)


def test_an_object_lower_than_the_margin_under_a_fingertip_is_no_contact(catalog):
    # a ticket (1 mm tall) under the thumb
    p = place(catalog, [("l", "lemon", 0.0, 0.0, 0.0), ("t", "ticket", 0.0, -0.08, 0.0)])
    assert p.rotation == 0.0 and p.contacts == () and p.overlap == 0.0 and p.cost == 0.0


def test_a_fingertip_in_a_wall_whatever_the_turn_is_infeasible_and_the_least_deep_is_kept(catalog):
    # a cucumber against the -y wall: turned at most 10 degrees, the thumb or the fingers
    # always land in a wall (the hand about the object's centre: no shift searched)
    p = place(catalog, [("l", "cucumber", 0.0, -0.1725, 0.0)], shift=False)
    assert not p.feasible and p.centre == (0.0, -0.1725)
    assert p.wall_clearance < 0.0
    assert abs(p.rotation) == pytest.approx(math.radians(10))  # the largest turn lifts the thumb most
    lowest = p.tips[:, 1].min() - R
    assert p.wall_clearance == pytest.approx(lowest + 0.2)
    assert p.cost == pytest.approx(0.005 - p.wall_clearance)


def test_a_fingertip_nearer_a_wall_than_the_margin_turns_the_hand_for_clearance(catalog):
    # centred, the thumb keeps 4 mm from the -y wall; a 10 degree turn gains 1 mm
    objs = [("l", "cucumber", 0.0, -0.12, 0.0)]
    p = place(catalog, objs)
    assert p.feasible and abs(p.rotation) == pytest.approx(math.radians(10))
    assert 0.004 < p.wall_clearance < 0.005
    assert p.cost == pytest.approx(0.005 - p.wall_clearance)
    # without a margin every feasible grasp is as good, and the first (unturned) wins
    q = place(catalog, objs, wall_margin=0.0)
    assert q.rotation == 0.0 and q.wall_clearance == pytest.approx(0.2 - 0.12 - HX - R) and q.cost == 0.0


def test_a_table_above_the_objects_support_is_a_hard_limit_a_low_one_is_not(catalog):
    objs = [("l", "cucumber", 0.0, -0.05, 0.0)]
    tall = {"id": "table", "kind": "table", "pose": {"x": 0.0, "y": -0.14, "yaw": 0.0}, "size": [0.3, 0.1, 0.1], "edges": []}
    p = place(catalog, objs, constraints=[tall], shift=False)
    # the thumb lands on the table (its edge at y = -0.09) whatever the turn
    assert not p.feasible and p.wall_clearance < -0.02
    low = dict(tall, size=[0.3, 0.1, 0.003])
    q = place(catalog, objs, constraints=[low])
    assert q.feasible and q.rotation == 0.0
    assert q.wall_clearance == pytest.approx(0.2 - 0.05 - HX - R)  # the wall, not the table


def test_a_table_under_the_object_does_not_limit_its_fingertips(catalog):
    table = {"id": "table", "kind": "table", "pose": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "size": [0.06, 0.06, 0.05], "edges": []}
    p = place(catalog, [("l", "lemon", 0.0, 0.0, 0.0)], constraints=[table])
    assert p.feasible and p.rotation == 0.0
    assert p.wall_clearance == pytest.approx(0.2 - HX - R)


def _squeezed(catalog, lemon_y, orange_y, **kw):
    """A cucumber between two oranges across its minor axis (every candidate touches one)."""
    return place(catalog, [("l", "cucumber", 0.0, lemon_y, 0.0), ("o", "orange", 0.0, orange_y, 0.0),
                           ("p", "orange", 0.0, lemon_y + 0.15, 0.0)], **kw)


def test_a_contact_that_a_wall_holds_costs_the_bound_weight_times_its_overlap(catalog):
    p = _squeezed(catalog, -0.06, -0.151)  # the orange 1 cm from the -y wall
    assert p.feasible and p.contacts == ("o",) and p.wall_bound == ("o",)
    assert p.overlap > CONTACT_TOLERANCE
    assert p.cost == pytest.approx(4.0 * p.overlap)
    q = _squeezed(catalog, -0.06, -0.151, bound_weight=1.0)
    assert q.cost == pytest.approx(q.overlap) and q.overlap == pytest.approx(p.overlap)


def test_a_contact_free_to_give_way_costs_its_overlap(catalog):
    p = _squeezed(catalog, -0.04, -0.131)  # the same, 3 cm from the wall
    assert p.contacts == ("o",) and p.wall_bound == ()
    assert p.overlap > CONTACT_TOLERANCE and p.cost == pytest.approx(p.overlap)


@pytest.mark.parametrize(("gap", "bound"), [(0.023, True), (0.025, False)])
def test_a_neighbour_is_held_by_a_wall_nearer_than_a_finger_width(catalog, gap, bound):
    p = _squeezed(catalog, -0.06, -0.2 + ORANGE_R + gap)
    assert p.contacts == ("o",)
    assert p.wall_bound == (("o",) if bound else ())


def test_an_overlap_below_the_contact_tolerance_is_no_contact(catalog):
    # only the unturned and the mirrored hand: the thumb grazes an orange by 1 mm
    y = -(HX + R + ORANGE_R - 0.001)
    p = place(catalog, [("l", "lemon", 0.0, 0.0, 0.0), ("o", "orange", 0.0, y, 0.0), ("p", "orange", 0.0, -y, 0.0)],
              limit_deg=0, openings_deg=(0.0,))
    assert 0.0 < p.overlap < CONTACT_TOLERANCE
    assert p.contacts == () and p.cost == pytest.approx(p.overlap)


def test_the_mirrored_hand_has_a_rotation_of_pi_and_a_normalised_yaw(catalog):
    # the thumb side blocked, the fingers' side free: the hand turns round
    p = place(catalog, [("l", "lemon", 0.0, 0.0, 0.0), ("o", "orange", 0.0, -0.11, 0.0)], limit_deg=0, openings_deg=(0.0,))
    assert p.rotation == pytest.approx(math.pi)
    assert p.yaw == pytest.approx(-0.5 * math.pi)
    assert p.tips[0] == pytest.approx([0.0, HX])
    assert p.contacts == () and p.cost == 0.0


def test_a_narrower_opening_is_chosen_when_it_clears_the_neighbours(catalog):
    # an orange on either side: the default fingertips touch one, 4 degrees narrower none
    objs = [("l", "lemon", 0.0, 0.0, 0.0), ("o", "orange", 0.0, -0.11, 0.0), ("p", "orange", 0.0, 0.11, 0.0)]
    base = place(catalog, objs, limit_deg=0, openings_deg=(0.0,))
    assert base.contacts == ("o",) and base.cost > 0.0
    p = place(catalog, objs, limit_deg=0, openings_deg=(0.0, -4.0, -6.0))
    assert (p.opening_deg, p.rotation, p.contacts, p.overlap, p.cost) == (-4.0, 0.0, (), 0.0, 0.0)
    assert p.tips[0] == pytest.approx([0.0, -(HX + DEFAULT_HAND.spread(-4.0))])
    # of two free openings the first given wins
    assert place(catalog, objs, limit_deg=0, openings_deg=(0.0, -6.0, -4.0)).opening_deg == -6.0


def test_to_dict_reports_the_placement_in_plain_numbers():
    p = Placement(yaw=0.5, rotation=-0.25, opening_deg=2.0, tips=np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]),
                  wall_clearance=0.01, overlap=0.003, contacts=("a", "b"), wall_bound=("b",), feasible=True, cost=0.015)
    assert p.to_dict() == {
        "yaw": 0.5, "rotation": -0.25, "opening": 2.0, "fingertips": [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]],
        "wall_clearance": 0.01, "overlap": 0.003, "contacts": ["a", "b"], "wall_bound": ["b"], "feasible": True,
    }
    far = dataclasses.replace(p, wall_clearance=math.inf, feasible=np.bool_(False))
    d = far.to_dict()
    assert d["wall_clearance"] is None and d["feasible"] is False and type(d["feasible"]) is bool


def test_openings_are_the_given_ones_when_the_hand_cannot_narrow(catalog):
    o = load_scene(scene_doc([("b", "banana", 0.0, 0.0, 0.0)]), catalog).object("b")
    assert openings_for(o, DEFAULT_HAND, (0.0, 2.0, 4.0)) == (0.0, 2.0, 4.0)
    assert openings_for(o, DEFAULT_HAND, (0.0, 2.0, 4.0), min_opening_deg=0.0) == (0.0, 2.0, 4.0)


def test_narrower_openings_come_first_nearest_the_default_first(catalog):
    o = load_scene(scene_doc([("b", "banana", 0.0, 0.0, 0.0)]), catalog).object("b")
    assert openings_for(o, DEFAULT_HAND, (0.0, 2.0, 4.0), min_opening_deg=-6.0) == (-2.0, -4.0, -6.0, 0.0, 2.0, 4.0)
    # the step of the given openings; a bound off the grid stops before it
    assert openings_for(o, DEFAULT_HAND, (0.0, 3.0), min_opening_deg=-7.0) == (-3.0, -6.0, 0.0, 3.0)
    assert openings_for(o, DEFAULT_HAND, (0.0, 2.0), min_opening_deg=-3.0) == (-2.0, 0.0, 2.0)
    # the step is the difference of the first two openings, wherever they start
    assert openings_for(o, DEFAULT_HAND, (2.0, 4.0), min_opening_deg=-4.0) == (-2.0, -4.0, 2.0, 4.0)
    # one opening given: steps of 2 degrees
    assert openings_for(o, DEFAULT_HAND, (0.0,), min_opening_deg=-4.0) == (-2.0, -4.0, 0.0)


def test_narrower_openings_stop_where_the_fingertips_would_reach_the_object(catalog):
    o = load_scene(scene_doc([("o", "orange", 0.0, 0.0, 0.0)]), catalog).object("o")
    got = openings_for(o, DEFAULT_HAND, (0.0, 2.0), min_opening_deg=-10.0)
    narrow = [a for a in got if a < 0]
    assert narrow == [-2.0]  # at -4 degrees the fingertips' inner edges come within a radius of the orange
    for a in narrow + [0.0]:
        hx = HX + DEFAULT_HAND.metacarpal_length * math.sin(math.radians(a))
        assert hx - DEFAULT_HAND.finger_width >= 0.5 * o.entry.width
    hx4 = HX + DEFAULT_HAND.metacarpal_length * math.sin(math.radians(-4.0))
    assert hx4 - DEFAULT_HAND.finger_width < 0.5 * o.entry.width
