"""The obstacle index of a scene: which walls, tables and objects a region meets, the
shift that takes a top grasp off a wall, and the neighbours a wall keeps from giving way.

Scenes are 0.6 × 0.4 m bins (walls at x = ±0.3 m, y = ±0.2 m in the bin frame).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.neighbours import Hit, Obstacles, pinned_under_fingertips, wall_clearing_shift
from spatial.footprint import mitred_box, rectangle
from tests.doubles.scenes import scene_doc

TABLE_A = {"id": "table-a", "kind": "table", "pose": {"x": -0.2, "y": 0.0, "yaw": 0.0}, "size": [0.1, 0.1, 0.05], "edges": ["+x"]}
TABLE_B = {"id": "table-b", "kind": "table", "pose": {"x": 0.2, "y": 0.0, "yaw": 0.0}, "size": [0.1, 0.1, 0.05], "edges": ["-x"]}


def _scene(catalog, objects=(), constraints=()):
    return load_scene(scene_doc(list(objects), constraints=list(constraints)), catalog)


def test_an_object_on_the_floor_tops_out_at_its_height(catalog):
    sc = _scene(catalog, [("a", "apple", 0.0, 0.0, 0.0), ("b", "book", 0.17, 0.0, 0.0)])
    obs = Obstacles(sc)
    assert obs.tops == pytest.approx([catalog["apple"].height, catalog["book"].height])
    np.testing.assert_allclose(obs.centres, [[0.0, 0.0], [0.17, 0.0]], atol=2e-3)


def test_objects_tables_and_walls_can_each_be_left_out(catalog):
    sc = _scene(catalog, [("a", "apple", -0.24, 0.0, 0.0)], [TABLE_A])
    region = rectangle(-0.27, 0.0, 0.0, 0.1, 0.05)  # reaches the -x wall, the apple and the table
    obs = Obstacles(sc)
    assert {h.kind for h in obs.hits(region)} == {"object", "table", "wall"}
    assert {h.kind for h in obs.hits(region, objects=False)} == {"table", "wall"}
    assert {h.kind for h in obs.hits(region, tables=False)} == {"object", "wall"}
    assert {h.kind for h in obs.hits(region, walls=False)} == {"object", "table"}


def test_a_table_hit_names_the_table_and_pushes_out_of_it(catalog):
    sc = _scene(catalog, constraints=[TABLE_A, TABLE_B])
    obs = Obstacles(sc)
    # a region across table-b's -x edge only (table-b spans x 0.15..0.25)
    region = rectangle(0.14, 0.0, 0.0, 0.04, 0.04)  # x 0.12..0.16: 1 cm into table-b
    hits = obs.hits(region)
    assert [h.id for h in hits] == ["table-b"]
    assert hits[0].kind == "table" and hits[0].magnitude == pytest.approx(0.01, abs=1e-6)
    np.testing.assert_allclose(np.abs(hits[0].mpv), [0.01, 0.0], atol=1e-6)
    # the first table excluded: the second is still reported
    both = rectangle(0.0, 0.0, 0.0, 0.36, 0.04)  # x -0.18..0.18: into both tables
    assert sorted(h.id for h in obs.hits(both)) == ["table-a", "table-b"]
    assert [h.id for h in obs.hits(both, exclude={"table-a"})] == ["table-b"]
    # a hand that reaches down only to the table's top (plus margin) is not hindered by it
    assert obs.hits(region, support_height=0.05) == []
    assert obs.hits(region, support_height=0.05 - obs.margin - 0.001) != []


def test_an_excluded_wall_hides_only_itself(catalog):
    sc = _scene(catalog)
    obs = Obstacles(sc)
    corner = rectangle(0.28, 0.18, 0.0, 0.06, 0.06)  # 1 cm into the +x and the +y wall
    assert sorted(h.id for h in obs.hits(corner)) == ["wall+x", "wall+y"]
    ids = [w.id for w in sc.walls]
    for w in ids:
        if w in ("wall+x", "wall+y"):
            others = {"wall+x", "wall+y"} - {w}
            assert sorted(h.id for h in obs.hits(corner, exclude={w})) == sorted(others)
    hit = obs.hits(corner, exclude={"wall+x"})[0]
    np.testing.assert_allclose(hit.mpv, [0.0, 0.01], atol=1e-9)  # the wall would have to give way toward +y
    assert hit.magnitude == pytest.approx(0.01)


# ---------------------------------------------------------------- wall_clearing_shift

def _walls(catalog):
    return {w.id: w for w in _scene(catalog).walls}


def _wall_hit(wall_id, depth):
    return Hit(wall_id, "wall", np.zeros(2), depth)


def test_no_wall_in_the_way_needs_no_shift(catalog):
    walls = _walls(catalog)
    assert wall_clearing_shift([], walls, 0.0, 0.05) == 0.0
    assert wall_clearing_shift([Hit("o", "object", np.array([0.0, 0.01]), 0.01)], walls, 0.0, 0.05) == 0.0


def test_the_shift_leaves_the_wall_along_the_axis(catalog):
    walls = _walls(catalog)
    # the thumb-to-fingers axis along +x enters the +x wall by 1 cm: shift 1 cm toward -x
    assert wall_clearing_shift([_wall_hit("wall+x", 0.01)], walls, 0.0, 0.05) == pytest.approx(-0.01)
    # an object hit before the wall hit is skipped, not the end of the search
    hits = [Hit("o", "object", np.array([0.0, 0.01]), 0.01), _wall_hit("wall+x", 0.01)]
    assert wall_clearing_shift(hits, walls, 0.0, 0.05) == pytest.approx(-0.01)
    # an axis at 45° to the wall: the shift along the axis is the depth / cos 45°
    assert wall_clearing_shift([_wall_hit("wall+x", 0.01)], walls, math.pi / 4, 0.05) == pytest.approx(-0.01 * math.sqrt(2))
    # two walls on the same side of the axis: the deeper one decides
    hits = [_wall_hit("wall+x", 0.01), _wall_hit("wall+x", 0.02)]
    assert wall_clearing_shift(hits, walls, 0.0, 0.05) == pytest.approx(-0.02)
    hits = [_wall_hit("wall+x", 0.02), _wall_hit("wall+x", 0.01)]
    assert wall_clearing_shift(hits, walls, 0.0, 0.05) == pytest.approx(-0.02)


def test_no_shift_when_it_cannot_help(catalog):
    walls = _walls(catalog)
    # the wall runs along the axis: shifting along it never leaves the wall
    assert wall_clearing_shift([_wall_hit("wall+y", 0.01)], walls, 0.0, 0.05) == 0.0
    # walls at both ends of the axis
    assert wall_clearing_shift([_wall_hit("wall+x", 0.01), _wall_hit("wall-x", 0.01)], walls, 0.0, 0.05) == 0.0
    # more than the allowed shift
    assert wall_clearing_shift([_wall_hit("wall+x", 0.06)], walls, 0.0, 0.05) == 0.0
    assert wall_clearing_shift([_wall_hit("wall+x", 0.04)], walls, 0.0, 0.05) == pytest.approx(-0.04)


# ---------------------------------------------------------------- pinned neighbours

def _tips_at(x, y):
    return DEFAULT_HAND.fingertips() + np.array([x, y])


def test_a_flat_object_at_the_wall_is_never_pinned(catalog):
    # a ticket (1 mm) against the -x wall under the thumb: the finger slides over it
    sc = _scene(catalog, [("t", "ticket", -0.3 + 0.043 + 0.001, 0.0, 0.0)])
    thumb_x = -0.3 + 0.043 + 0.001 + 0.03
    tips = _tips_at(thumb_x + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    assert pinned_under_fingertips(Obstacles(sc), tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ()


def test_a_pinned_neighbour_is_named_once_and_an_excluded_one_never(catalog):
    # an orange touching the -x wall with the thumb on its far side
    ox = -0.3 + 0.039 + 0.001
    sc = _scene(catalog, [("o", "orange", ox, 0.0, 0.0)])
    tips = _tips_at(ox + 0.03 + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    obs = Obstacles(sc)
    assert pinned_under_fingertips(obs, tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ("o",)
    # the same tip twice: still one name
    twice = np.vstack([tips, tips[:1]])
    assert pinned_under_fingertips(obs, twice, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ("o",)
    assert pinned_under_fingertips(obs, tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude={"o"}) == ()
    # a hand that stops above the orange's top does not press it
    top = float(obs.tops[0])
    assert pinned_under_fingertips(obs, tips, DEFAULT_HAND.finger_width, support_height=top, exclude=set()) == ()


def test_a_fingertip_beside_a_pinned_object_does_not_pin_it(catalog):
    # the orange at the wall, the thumb 1.5 finger widths past its far side: no overlap
    ox = -0.3 + 0.039 + 0.001
    sc = _scene(catalog, [("o", "orange", ox, 0.0, 0.0)])
    thumb_x = ox + 0.039 + 1.5 * DEFAULT_HAND.finger_width
    tips = _tips_at(thumb_x + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    assert pinned_under_fingertips(Obstacles(sc), tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ()


def test_wall_gaps_are_each_objects_clearance_to_its_nearest_wall(catalog):
    sc = _scene(catalog, [("o", "orange", -0.3 + 0.039 + 0.010, 0.0, 0.0), ("a", "apple", 0.0, 0.2 - 0.0375 - 0.030, 0.0)])
    np.testing.assert_allclose(Obstacles(sc).wall_gaps, [0.010, 0.030], atol=1.5e-3)


def test_a_neighbour_is_pinned_when_the_wall_is_nearer_than_the_finger_presses_it(catalog):
    # an orange 1 cm from the -x wall; the thumb on its far side presses it by about
    # 1 cm toward the wall: the wall is as near as the press, within the 2 mm clearance
    r = 0.5 * DEFAULT_HAND.finger_width
    ox = -0.3 + 0.039 + 0.010
    thumb_x = ox + 0.039 + r - 0.010
    objects = [("o", "orange", ox, 0.0, 0.0), ("far", "apple", 0.3 - 0.0375 - 0.005, 0.1, 0.0)]  # another object near a wall
    sc = _scene(catalog, objects)
    tips = _tips_at(thumb_x + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    assert pinned_under_fingertips(Obstacles(sc), tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ("o",)
    # pressed by 3 mm only: the orange gives way before it meets the wall
    tips = _tips_at(ox + 0.039 + r - 0.003 + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    assert pinned_under_fingertips(Obstacles(sc), tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ()


def test_a_fingertip_one_width_past_a_pinned_object_does_not_touch_it(catalog):
    ox = -0.3 + 0.039 + 0.001
    sc = _scene(catalog, [("o", "orange", ox, 0.0, 0.0)])
    thumb_x = ox + 0.039 + DEFAULT_HAND.finger_width
    tips = _tips_at(thumb_x + 0.5 * DEFAULT_HAND.thumb_to_fingers, 0.0)
    assert pinned_under_fingertips(Obstacles(sc), tips, DEFAULT_HAND.finger_width, support_height=0.0, exclude=set()) == ()


def test_each_objects_mitred_box_is_its_footprints_for_every_offset(catalog):
    sc = _scene(catalog, [("a", "apple", -0.1, 0.0, 0.0), ("b", "book", 0.15, 0.05, 0.4)])
    obs = Obstacles(sc)
    for r in (0.0, 0.011, 0.02):
        for i, body in enumerate(sc.objects):
            lo, hi = obs.mitred_box(i, r)
            want_lo, want_hi = mitred_box(body.footprint, r)
            np.testing.assert_array_equal(lo, want_lo)
            np.testing.assert_array_equal(hi, want_hi)
            assert obs.mitred_box(i, r) is obs.mitred_box(i, r)
    assert obs.mitred_box(1, 0.02)[1][0] > obs.mitred_box(1, 0.011)[1][0]
