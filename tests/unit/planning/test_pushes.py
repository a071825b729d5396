"""Pushes off a wall (out of corners, fanned, shoving what lies ahead), the room a
relocation keeps clear, the retry of a grasp whose fingers meet a wall, the stiffness
of such a grasp, and the finger planner switched off.

Scenes are the simulated cell's ground truth; the planner sees the ideal camera's
perception of them where a cell runs, the scene itself where only planning is tested.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from service.capability import CapabilityMaps, CapabilityResolver
from service.domain.hand import DEFAULT_HAND
from service.domain.scene import load_scene
from service.execution.cell import build_sim_cell
from service.execution.evaluate import EpisodeConfig, planner_config
from service.execution.orders import order_from_types
from service.execution.runner import OrderRunner, RunnerConfig, retry_variants
from service.pipeline import Planner
from service.planning.config import DEFAULT_CONFIG
from service.planning.pregrasp import _shove, free_spots, wall_grasp_room
from service.planning.stiffness import decide_stiffness, placement_stiffness
from spatial.footprint import penetration
from tests.doubles.scenes import wall_bin_doc as _doc

HX, HY = 0.27, 0.185  # half the inner size of the bin of ``_doc``, m


def _run(planner, catalog, doc, seed=0):
    scene = load_scene(doc, catalog)
    cell = build_sim_cell(scene, seed=seed, camera_model="ideal")
    events = []

    class Rec:
        def event(self, order, kind, data):
            events.append((kind, data))

        def attempt(self, order, attempt):
            pass

        def save(self, order):
            pass

    order = OrderRunner(planner, cell, lambda: catalog, recorder=Rec(), config=RunnerConfig()).run(
        order_from_types(list(doc["order"])))
    cell.close()
    return order, [d for k, d in events if k == "pregrasp"]


def test_an_orange_in_a_corner_is_pushed_diagonally_out_of_it(planner, catalog):
    # an orange in the -x/-y corner: at every yaw a fingertip of the hand lands on a
    # wall, and a push along one wall's normal alone would leave a fingertip on the
    # other: the push leaves the corner diagonally
    doc = _doc("corner-orange", [("orange-1", "orange", -HX + 0.045, -HY + 0.045, 0.0)], ["orange"])
    plan = planner.plan(load_scene(doc, catalog), order=["orange"])
    direct = [e for e in plan["ranked"] if not e.get("pregrasp_action")]
    assert direct and direct[0]["finger_plan"]["feasible"] is False
    push = next(e for e in plan["ranked"] if (e.get("pregrasp_action") or {}).get("kind") == "push")
    dx, dy = push["pregrasp_action"]["direction"]
    assert dx > 0.3 and dy > 0.3  # away from both walls
    assert push["finger_plan"]["feasible"]
    assert "wall-x" in push["pregrasp_action"]["reason"] and "wall-y" in push["pregrasp_action"]["reason"]


@pytest.mark.slow
def test_a_push_shoves_the_light_neighbour_ahead_of_it_and_the_mango_is_delivered(planner, catalog):
    # a mango along the -y wall, an apple right in front of it (toward +y): the push's
    # swept footprint meets the apple, which has room to move ahead of it
    doc = _doc("shove", [
        ("mango-1", "mango", 0.0, -HY + 0.0425 + 0.002, 0.0),
        ("apple-1", "apple", 0.0, -HY + 0.085 + 0.0375 + 0.004, 0.0),
    ], ["mango"])
    scene = load_scene(doc, catalog)
    plan = planner.plan(scene, order=["mango"])
    push = next(e for e in plan["ranked"] if (e.get("pregrasp_action") or {}).get("kind") == "push")
    assert "apple-1" in push["pregrasp_action"]["reason"]
    order, done = _run(planner, catalog, doc)
    assert [d["outcome"] for d in done] == ["pushed"]
    assert order.items[0].state == "delivered"


def test_a_shove_is_refused_when_what_lies_ahead_is_held_by_a_wall(catalog):
    # the neighbour ahead of the push lies against the opposite wall: nothing can give way
    doc = _doc("held", [
        ("cucumber-1", "cucumber", 0.0, -HY + 0.0225 + 0.002, 0.0),
        ("book-1", "book", 0.0, -HY + 0.045 + 0.085 + 0.004, 0.0),
        ("apple-1", "apple", 0.0, HY - 0.0375 - 0.001, 0.0),
    ], ["cucumber"])
    scene = load_scene(doc, catalog)
    # the book (0.45 kg) and the apple behind it are heavier than a push may move with the cucumber
    assert _shove(scene, "cucumber-1", np.array([0.0, 0.05]), 0.001, mass_limit=0.6) is None
    moved = _shove(scene, "cucumber-1", np.array([0.0, 0.01]), 0.001, mass_limit=2.0)
    assert moved is not None
    after, shoved = moved
    assert "book-1" in shoved
    c, b = after.object("cucumber-1"), after.object("book-1")
    assert penetration(c.footprint, b.footprint)[0] <= 0.001
    # far enough to press the apple into the +y wall: refused
    assert _shove(scene, "cucumber-1", np.array([0.0, 0.2]), 0.001, mass_limit=2.0) is None


def test_spots_for_a_relocated_blocker_keep_clear_of_the_wall_grasps_slide_and_region(catalog):
    doc = _doc("room", [
        ("book-1", "book", 0.0, -0.06, 0.0),
        ("orange-1", "orange", 0.0, 0.12, 0.0),
    ], ["book"])
    scene = load_scene(doc, catalog)
    book, orange = scene.object("book-1"), scene.object("orange-1")
    room = wall_grasp_room(scene, book, DEFAULT_HAND, DEFAULT_CONFIG)
    assert len(room) == 2  # the book and its way to the +y wall with the region behind it
    assert penetration(room[1], orange.footprint)[0] > 0  # the orange is in the way
    spots = free_spots(scene, orange, room)
    assert spots
    for x, y in spots:
        moved = orange.footprint + np.array([x - orange.x, y - orange.y])
        assert all(penetration(p, moved)[0] == 0.0 for p in room)


def test_a_top_grasp_whose_every_placement_meets_a_wall_gets_low_stiffness_and_no_retry_variant():
    decision = decide_stiffness(0.9, 0.2, 0.05, DEFAULT_HAND)  # the tree: sturdy, cluttered
    assert decision.level != "low"
    placed = dict(grasp_type="top", finger_contacts=("n",), finger_bound=(), finger_overlap=0.02)
    walled = SimpleNamespace(**placed, finger_feasible=False)
    clear = SimpleNamespace(**placed, finger_feasible=True)
    assert placement_stiffness(decision, walled, DEFAULT_HAND).level == "low"
    assert placement_stiffness(decision, clear, DEFAULT_HAND).level != "low"  # it must pierce the neighbour
    pose = {"x": 0.0, "y": 0.0, "z": 0.05, "roll": math.pi, "pitch": 0.0, "yaw": 0.0}
    entry = {"grasp_type": "top", "grasp_pose": pose, "pregrasp_pose": pose,
             "stiffness": {"level": "low", "factors": {"fragility": "low"}},
             "finger_plan": {"source": "placement", "feasible": False, "opening": 0.0}}
    assert retry_variants(entry, "finger_blocked") == []
    free = {**entry, "finger_plan": {**entry["finger_plan"], "feasible": True}}
    assert [v["retry"] for v in retry_variants(free, "finger_blocked")] == ["stiffer", "mirrored", "opened"]


def test_without_the_finger_planner_no_rotation_or_opening_is_searched(catalog):
    doc = _doc("orange-near-wall", [("orange-1", "orange", 0.0, -HY + 0.039 + 0.02, 0.0)], ["orange"])
    scene = load_scene(doc, catalog)
    cap = CapabilityResolver(CapabilityMaps(None, progress=False))
    with_fingers = Planner(capability_for=cap, config=planner_config(EpisodeConfig())).plan(scene)
    without = Planner(capability_for=cap, config=planner_config(EpisodeConfig(finger_planner=False))).plan(scene)
    turned = [e["finger_plan"]["rotation"] for e in with_fingers["ranked"] if e["grasp_type"] == "top"]
    kept = [e["finger_plan"] for e in without["ranked"] if e["grasp_type"] == "top"]
    assert any(abs(math.remainder(r, math.pi)) > math.radians(1) for r in turned)
    assert kept and all(abs(math.remainder(fp["rotation"], math.pi)) < 1e-9 and fp["opening"] == 0.0 for fp in kept)
