"""What a wall pinch can close across, and where the planned wall grasp puts the palm.

A wall grasp slides the object to the wall and closes the thumb toward the fingers
across the floor: the object's horizontal extent along the wall's normal, within the
fingers' band, must fit the aperture. A book lying flat (0.24 x 0.17 x 0.03 m) never
does, at any yaw and against any wall; a cucumber lying along the wall does. An edge
pinch closes vertically across the overhang: the object's height must fit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service.domain.catalog import CatalogEntry
from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import DEFAULT_CONFIG
from service.planning.feasibility import PalmCheck, wall_pinch_span
from service.planning.neighbours import Obstacles
from service.planning.pregrasp import plan_relocations
from service.planning.world_model import build_world_model
from tests.doubles import UniformMap, load_scenario, scene_doc

SIDES = ("+x", "-x", "+y", "-y")


def walls(*sides):
    return [{"id": wall_id(s), "kind": "wall", "side": s} for s in sides]


def wall_id(side):
    return "wall-ec" + side.replace("+", "p").replace("-", "m")


def wm_of(doc, catalog, cmap=None):
    return build_world_model(load_scene(doc, catalog), cmap or UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG)


@pytest.mark.parametrize("yaw_deg", [0, 30, 45, 60, 90, 135])
def test_a_book_lying_flat_is_too_large_for_a_wall_pinch_against_any_wall(catalog, yaw_deg):
    wm = wm_of(scene_doc([("b", "book", 0.0, 0.0, math.radians(yaw_deg))], walls(*SIDES)), catalog)
    rejected = {r.constraint_id: r for r in wm.rejected if r.object_id == "b" and r.grasp_type == "wall"}
    assert set(rejected) == {wall_id(s) for s in SIDES}
    assert all(r.reason == "too_large" for r in rejected.values())
    assert not [g for g in wm.grasps if g.object_id == "b"]


def test_the_pinch_span_is_the_extent_along_the_wall_normal_within_the_fingers(catalog):
    def span(kind, yaw_deg, inward):
        scene = load_scene(scene_doc([("o", kind, 0.0, 0.0, math.radians(yaw_deg))]), catalog)
        return wall_pinch_span(scene.objects[0], np.array(inward, float), DEFAULT_HAND)

    assert span("book", 0, (0.0, -1.0)) == pytest.approx(0.17)
    assert span("book", 0, (-1.0, 0.0)) == pytest.approx(0.24)
    assert span("book", 90, (0.0, -1.0)) == pytest.approx(0.24)
    # the narrowest chord of the book through its centre is its width, whatever the yaw
    assert min(span("book", d, (0.0, -1.0)) for d in range(0, 180, 5)) >= 0.17 - 1e-9
    # a cucumber along the wall: its diameter; across it: its length
    assert span("cucumber", 0, (0.0, -1.0)) == pytest.approx(0.045)
    assert span("cucumber", 90, (0.0, -1.0)) == pytest.approx(0.22)
    # 30 degrees off the wall: the fingers' band crosses it obliquely
    w = DEFAULT_HAND.hir_width
    t = math.radians(30)
    assert span("cucumber", 30, (0.0, -1.0)) == pytest.approx(w * math.tan(t) + 0.045 / math.cos(t))


def test_a_cucumber_along_the_wall_gets_a_wall_grasp_and_across_it_none(catalog):
    along = wm_of(scene_doc([("c", "cucumber", 0.0, 0.0, 0.0)], walls("+y")), catalog)
    assert [g.id for g in along.grasps if g.grasp_type == "wall"] == ["c:wall:wall-ecpy"]
    across = wm_of(scene_doc([("c", "cucumber", 0.0, 0.0, 0.5 * math.pi)], walls("+y")), catalog)
    r = next(r for r in across.rejected if r.object_id == "c" and r.grasp_type == "wall")
    assert r.reason == "too_large"
    # the wall it lies along serves it
    side = wm_of(scene_doc([("c", "cucumber", 0.0, 0.0, 0.5 * math.pi)], walls("+x")), catalog)
    assert [g.id for g in side.grasps if g.grasp_type == "wall"] == ["c:wall:wall-ecpx"]


def test_a_book_behind_a_blocker_gets_no_relocation_since_no_pinch_can_close_across_it(catalog):
    # an orange lies on the book's way to the wall: the span is checked before the path,
    # so no blocker is named and no relocation is planned for a grasp the hand cannot close
    scene = load_scene(scene_doc([("b", "book", 0.0, -0.06, 0.0), ("o", "orange", 0.0, 0.12, 0.0)],
                                 walls("+y")), catalog)
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG, order=["book"], world_model_id="wm")
    (r,) = [r for r in wm.rejected if r.object_id == "b" and r.grasp_type == "wall"]
    assert (r.reason, r.blocking) == ("too_large", ())
    assert "0.170 m across the pinch" in r.detail
    assert plan_relocations(scene, wm, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG, ["book"]) == ([], [])


def test_an_edge_pinch_closes_across_the_height_of_the_overhang(catalog):
    # exp1-edge: the ticket (1 mm) is refused only for the banana on its path; a box as
    # high as the aperture plus a centimetre, lying where the ticket lies, is too large
    tall = CatalogEntry(type="crate", shape="box", dimensions=(0.086, 0.054, DEFAULT_HAND.max_aperture + 0.01),
                        mass=0.2, fragility=0.2, max_force=50.0, grasp_types=("edge",))
    doc = load_scenario("exp1-edge")
    ticket = wm_of(doc, catalog)
    (r,) = [r for r in ticket.rejected if r.object_id == "ticket-1"]
    assert (r.reason, r.blocking) == ("path_blocked", ("banana-1",))
    for o in doc["objects"]:
        if o["id"] == "ticket-1":
            o["type"] = "crate"
    crate = wm_of(doc, {**catalog, "crate": tall})
    (r,) = [r for r in crate.rejected if r.object_id == "ticket-1"]
    assert (r.reason, r.blocking) == ("too_large", ())


def _palm_distances(scene, g):
    palm = PalmCheck.of(Obstacles(scene, margin=DEFAULT_CONFIG.obstacle_margin), DEFAULT_HAND, DEFAULT_CONFIG)
    poses = [g.grasp_pose, g.pregrasp_pose, *(p.pose for p in g.path)]
    return palm.distance(np.array([p.matrix() for p in poses]))


def test_the_planned_wall_grasp_keeps_the_palm_clear_of_every_wall(catalog, planner):
    # exp1-wall with the shipped capability map: the cucumber 1 cm from the +y wall
    scene = load_scene(load_scenario("exp1-wall"), catalog)
    wm = build_world_model(scene, planner.capability_for(scene), DEFAULT_HAND, DEFAULT_CONFIG)
    g = next(g for g in wm.grasps if g.id == "cucumber-1:wall:wall-ec")
    assert _palm_distances(scene, g).min() >= DEFAULT_CONFIG.palm_clearance


@pytest.mark.parametrize("side,pose", [("+y", (0.0, 0.1, 0.0)), ("-x", (-0.2, 0.0, 0.5 * math.pi)),
                                       ("+x", (0.2, 0.0, 0.5 * math.pi))])
def test_wall_grasps_against_other_walls_keep_the_palm_clear(catalog, side, pose):
    scene = load_scene(scene_doc([("c", "cucumber", *pose)], walls(side)), catalog)
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG)
    g = next(g for g in wm.grasps if g.grasp_type == "wall")
    assert g.constraint_id == walls(side)[0]["id"]
    assert _palm_distances(scene, g).min() >= DEFAULT_CONFIG.palm_clearance
