"""How low a top grasp's fingertips go: under the object's widest section, above its
support, and not down onto a low neighbour under a fingertip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.planning.config import DEFAULT_CONFIG
from service.planning.feasibility import top_grasp_height
from spatial.transforms import Pose6D
from tests.doubles.scenes import wall_bin_doc


def _hand_x_yaw(entry):
    R = Pose6D(**entry["grasp_pose"]).matrix()
    return math.atan2(R[1, 0], R[0, 0])


def _top(plan, object_id):
    return next(e for e in plan["ranked"] if e["object_id"] == object_id and e["grasp_type"] == "top")


def test_the_fingertips_close_under_the_middle_of_a_round_object_and_above_its_support(catalog):
    scene = load_scene(wall_bin_doc("t", [("mango-1", "mango", 0.0, 0.0, 0.0), ("banana-1", "banana", 0.15, 0.1, 0.0)],
                                    ["mango"]), catalog)
    mango, banana = scene.object("mango-1"), scene.object("banana-1")
    half = 0.5 * mango.entry.height
    z = top_grasp_height(mango, DEFAULT_CONFIG)
    assert z == pytest.approx(mango.z - DEFAULT_CONFIG.top_grasp_depth * half)
    assert mango.support_height + DEFAULT_CONFIG.top_grasp_floor_gap <= z < mango.z
    # a banana is too low to go half of its half height down: the floor gap holds
    assert top_grasp_height(banana, DEFAULT_CONFIG) == pytest.approx(banana.support_height + DEFAULT_CONFIG.top_grasp_floor_gap)
    # a neighbour under a fingertip lifts the fingertips above its top, never above the centre
    assert top_grasp_height(mango, DEFAULT_CONFIG, under_tips=0.03) == pytest.approx(0.03 + DEFAULT_CONFIG.obstacle_margin)
    assert top_grasp_height(mango, DEFAULT_CONFIG, under_tips=0.2) == pytest.approx(mango.z)


def test_a_planned_top_grasp_goes_low_beside_nothing_and_stays_above_a_book_under_a_fingertip(planner, catalog):
    alone = load_scene(wall_bin_doc("t", [("mango-1", "mango", 0.0, 0.05, 0.0)], ["mango"]), catalog)
    e = _top(planner.plan(alone, order=["mango"]), "mango-1")
    assert e["grasp_pose"]["z"] < alone.object("mango-1").z - 0.01

    # a book 1 mm beside the mango's long side: no fingertip fits between them
    doc = wall_bin_doc("t", [("mango-1", "mango", 0.0, -0.04, 0.0), ("book-1", "book", 0.0, 0.0885, 0.0)], ["mango"])
    scene = load_scene(doc, catalog)
    book = scene.object("book-1")
    # Algorithm 1 as the paper has it (no fingertip placement): the fingertips across
    # the minor axis, one side over the book
    e = _top(planner.plan(scene, order=["mango"], ranking="paper"), "mango-1")
    r = 0.5 * DEFAULT_HAND.finger_width
    yaw = _hand_x_yaw(e)
    c, s = math.cos(yaw), math.sin(yaw)
    tips = DEFAULT_HAND.fingertips() @ np.array([[c, s], [-s, c]]) + np.array([e["grasp_pose"]["x"], e["grasp_pose"]["y"]])
    assert [t for t in tips if Polygon(book.footprint).intersects(Point(t[0], t[1]).buffer(r))]
    book_top = book.z + 0.5 * book.entry.height
    assert e["grasp_pose"]["z"] == pytest.approx(book_top + DEFAULT_CONFIG.obstacle_margin)
    # the finger-aware placement turns the hand off the book; the grasp node serves both
    # hands, so its fingertips stay above the book too
    e = _top(planner.plan(scene, order=["mango"]), "mango-1")
    assert not [t for t in e["finger_plan"]["fingertips"] if Polygon(book.footprint).intersects(Point(t[0], t[1]).buffer(r))]
    assert e["grasp_pose"]["z"] == pytest.approx(book_top + DEFAULT_CONFIG.obstacle_margin)


def test_a_neighbour_taller_than_the_middle_under_a_fingertip_does_not_lift_the_fingertips(planner, catalog):
    # an apple beside the mango's long side: the fingertip over it lands on it (or pierces
    # it) at any TCP height below its top, so the others still close low
    doc = wall_bin_doc("t", [("mango-1", "mango", 0.0, -0.04, 0.0), ("apple-1", "apple", 0.0, 0.041, 0.0)], ["mango"])
    scene = load_scene(doc, catalog)
    e = _top(planner.plan(scene, order=["mango"], ranking="paper"), "mango-1")
    assert e["grasp_pose"]["z"] == pytest.approx(top_grasp_height(scene.object("mango-1"), DEFAULT_CONFIG))
