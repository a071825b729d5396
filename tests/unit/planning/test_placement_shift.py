"""A top grasp's hand shifted off the object's centre, away from a wall
(service.planning.placement: the second pass of search_placement, wall_shifts), and
top grasps whose every placement puts a whole fingertip over a wall, which the
finger-aware ranking leaves out (service.pipeline.on_a_wall).

Bin of scene_doc: 0.6 x 0.4 m, walls at x = +-0.3 m and y = +-0.2 m (bin frame).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from service.capability import CapabilityMaps, CapabilityResolver
from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.execution.cell import build_sim_cell
from service.execution.orders import order_from_types
from service.execution.runner import OrderRunner, RunnerConfig
from service.pipeline import Planner
from service.planning.config import DEFAULT_CONFIG
from service.planning.neighbours import Obstacles
from service.planning.placement import search_placement, wall_shifts
from service.planning.world_model import build_world_model
from tests.doubles import UniformMap, scene_doc
from tests.doubles.recorder import EventRecorder

R = 0.5 * DEFAULT_HAND.finger_width
HX = 0.5 * DEFAULT_HAND.thumb_to_fingers
BANANA_R = 0.019  # half the banana's width


def _banana(catalog, gap: float):
    """A banana along x, ``gap`` m from the -y wall, alone in the bin."""
    scene = load_scene(scene_doc([("b", "banana", 0.0, -0.2 + BANANA_R + gap, 0.0)]), catalog)
    return scene, scene.object("b")


def _place(scene, o, **kw):
    return search_placement(o, Obstacles(scene), DEFAULT_HAND, base_yaw=o.yaw + 0.5 * math.pi, centre=(o.x, o.y), **kw)


def test_a_banana_near_a_wall_gets_its_hand_shifted_toward_the_open_side(catalog):
    # 2.8 cm from the wall: about the banana's centre the thumb reaches into the wall
    # at every turn (at most 10 degrees for a banana)
    scene, o = _banana(catalog, 0.028)
    centred = _place(scene, o, shift=False)
    assert not centred.feasible and centred.wall_clearance < 0.0 and centred.centre == (o.x, o.y)
    p = _place(scene, o)
    assert p.feasible and p.contacts == ()
    dx, dy = p.centre[0] - o.x, p.centre[1] - o.y
    # moved along the hand's own x axis (thumb toward the fingers), away from the wall
    assert abs(dx * math.sin(p.yaw) - dy * math.cos(p.yaw)) < 1e-9
    assert dy > 0.0
    shift = math.hypot(dx, dy)
    # no further than the gap between the banana and the thumb, less the off-centre margin
    assert shift <= HX + DEFAULT_HAND.spread(p.opening_deg) - R - BANANA_R - 0.005 + 1e-9
    # every fingertip clears the wall, and the thumb and the fingers still lie either side of the banana
    assert p.wall_clearance >= 0.0 and p.tips[:, 1].min() - R >= -0.2
    assert p.tips[0, 1] < o.y < p.tips[1:, 1].min()
    # the fingertips surround the shifted centre as the hand's layout says
    c, s = math.cos(p.yaw), math.sin(p.yaw)
    layout = DEFAULT_HAND.fingertips(0.0, p.opening_deg) @ np.array([[c, s], [-s, c]]) + np.array(p.centre)
    assert p.tips == pytest.approx(layout, abs=1e-12)
    # the shift costs its length times the shift weight
    assert p.cost == pytest.approx(0.5 * shift + max(0.0, 0.005 - p.wall_clearance))


def test_a_banana_against_the_wall_is_shifted_only_as_far_as_its_gap_and_stays_infeasible(catalog):
    scene, o = _banana(catalog, 0.0)
    centred = _place(scene, o, shift=False)
    p = _place(scene, o)
    assert not p.feasible
    assert centred.wall_clearance < p.wall_clearance < 0.0  # less deep: a shorter push takes it out
    shift = math.hypot(p.centre[0] - o.x, p.centre[1] - o.y)
    assert shift == pytest.approx(HX + DEFAULT_HAND.spread(p.opening_deg) - R - BANANA_R - 0.005)


def test_a_free_object_is_not_shifted(catalog):
    scene, o = _banana(catalog, 0.1)
    p = _place(scene, o)
    assert p.feasible and p.centre == (o.x, o.y) and p.rotation == 0.0


def test_wall_shifts_take_the_least_shift_and_none_between_opposite_walls():
    # one candidate, one tip 3 mm short of a 5 mm margin on a wall that gains 1 m per m of shift
    c = np.array([[[0.002], [0.05], [0.05]]])
    s, clear = wall_shifts(c, np.array([[1.0]]), 0.005, np.array([0.02]), np.array([0.02]))
    assert s == pytest.approx([0.003]) and clear == pytest.approx([0.005])
    # the room to the object limits it
    s, clear = wall_shifts(c, np.array([[1.0]]), 0.005, np.array([0.001]), np.array([0.02]))
    assert s == pytest.approx([0.001]) and clear == pytest.approx([0.003])
    # two walls asking for opposite shifts: none
    c2 = np.array([[[0.002, 0.05], [0.05, 0.002], [0.05, 0.05]]])
    s, _ = wall_shifts(c2, np.array([[1.0, -1.0]]), 0.005, np.array([0.02]), np.array([0.02]))
    assert s == pytest.approx([0.0])


def test_the_world_models_top_grasp_stands_at_the_shifted_centre(catalog):
    scene, o = _banana(catalog, 0.028)
    wm = build_world_model(scene, UniformMap(), DEFAULT_HAND, DEFAULT_CONFIG, world_model_id="wm")
    (g,) = [g for g in wm.grasps if g.grasp_type == "top"]
    assert g.finger_feasible and g.finger_clearance >= 0.0
    assert g.grasp_pose.y > o.y  # shifted away from the -y wall
    # the fingertips of the grasp node, about its pose, clear the wall
    c, s = math.cos(g.finger_yaw), math.sin(g.finger_yaw)
    tips = DEFAULT_HAND.fingertips(0.0, g.finger_opening) @ np.array([[c, s], [-s, c]]) + [g.grasp_pose.x, g.grasp_pose.y]
    assert tips[:, 1].min() - R >= -0.2


# ------------------------------------------------------------------ a whole fingertip over a wall


def _no_actions_planner():
    config = dataclasses.replace(DEFAULT_CONFIG, pregrasp_actions=False)
    return Planner(capability_for=CapabilityResolver(CapabilityMaps(None, progress=False)), store=None, config=config)


def test_a_top_grasp_with_a_whole_fingertip_over_the_wall_is_left_out_of_the_finger_aware_ranking(catalog):
    scene, o = _banana(catalog, 0.0)
    assert _place(scene, o).wall_clearance < -DEFAULT_HAND.finger_width
    planner = _no_actions_planner()
    plan = planner.plan(scene, order=["banana"])
    assert not [e for e in plan["ranked"] if e["grasp_type"] == "top"]
    (r,) = [r for r in plan["rejected"] if r["grasp_type"] == "top"]
    assert r["reason"] == "fingertip_on_wall" and r["object_id"] == "b"
    # Algorithm 1 is unchanged: it ranks the grasp
    paper = planner.plan(scene, order=["banana"], ranking="paper")
    assert [e["grasp_type"] for e in paper["ranked"]] == ["top"]
    assert not [r for r in paper["rejected"] if r["reason"] == "fingertip_on_wall"]


def test_a_top_grasp_whose_fingertip_only_clips_the_wall_stays_ranked(catalog):
    # 1.8 cm from the wall: shifted as far as it may, the thumb still reaches about
    # 9 mm into the wall, less than a finger width
    scene, o = _banana(catalog, 0.018)
    p = _place(scene, o)
    assert -DEFAULT_HAND.finger_width < p.wall_clearance < 0.0
    plan = _no_actions_planner().plan(scene, order=["banana"])
    (e,) = [e for e in plan["ranked"] if e["grasp_type"] == "top"]
    assert e["finger_plan"]["feasible"] is False and e["stiffness"]["level"] == "low"


def test_no_attempt_is_spent_on_a_grasp_whose_thumb_lands_on_the_walls_top(catalog):
    # before, the grasp was tried once at low stiffness and the thumb stopped on the wall
    scene, _ = _banana(catalog, 0.0)
    cell = build_sim_cell(scene, seed=0, camera_model="ideal")
    rec = EventRecorder()
    order = OrderRunner(_no_actions_planner(), cell, lambda: catalog, recorder=rec, config=RunnerConfig()).run(
        order_from_types(["banana"]))
    cell.close()
    assert order.attempts == ()
    assert order.items[0].state == "failed" and order.items[0].reason == "no feasible grasp for the remaining items"
