"""A full bin: finger-aware top grasps, retries that learn, pre-grasp actions.

Scenes are the simulated cell's ground truth; the planner sees only what the camera
perceives of them.
"""

from __future__ import annotations

import math

import pytest

from service.capability import CapabilityMaps, CapabilityResolver
from service.domain.order import Attempt, Order
from service.domain.scene import load_scene
from service.execution.cell import build_sim_cell
from service.execution.orders import order_from_types
from service.execution.runner import (
    OrderRunner,
    RunnerConfig,
    attempt_key,
    same_attempt,
)
from service.graph.store import GraphStore
from service.pipeline import Planner
from service.planning.neighbours import Obstacles
from service.planning.placement import search_placement
from tests.doubles.recorder import EventRecorder as Events
from tests.doubles.scenes import load_scenario, wall_bin_doc as _doc


def _run(planner, catalog, doc, seed=0, camera_model="ideal"):
    """One order in the rule-based cell. The pre-grasp tests see the bin through the
    ideal camera: they are about clearing the way, not about what the structured-light
    model loses (tested in test_structured_light.py)."""
    scene = load_scene(doc, catalog)
    cell = build_sim_cell(scene, seed=seed, camera_model=camera_model)
    rec = Events()
    runner = OrderRunner(planner, cell, lambda: catalog, recorder=rec, config=RunnerConfig())
    order = runner.run(order_from_types(list(doc["order"])))
    cell.close()
    return order, rec


# ---------------------------------------------------------------------------- placement


def test_placement_keeps_every_fingertip_off_the_wall_when_a_turn_allows(catalog):
    # an orange 2 cm from the -y wall: across its minor axis the thumb lands on the wall;
    # a sphere may turn freely, so the search finds fingertips clear of the wall
    scene = load_scene(_doc("orange", [("orange-1", "orange", 0.0, -0.185 + 0.039 + 0.02, 0.0)], ["orange"]), catalog)
    o = scene.object("orange-1")
    from service.domain.hand import DEFAULT_HAND

    p = search_placement(o, Obstacles(scene), DEFAULT_HAND, base_yaw=o.yaw + math.pi / 2, centre=(o.x, o.y))
    assert p.feasible and p.wall_clearance >= 0.0
    assert abs(p.rotation) > math.radians(20)
    for x, y in p.tips:
        assert y - 0.5 * DEFAULT_HAND.finger_width >= -0.185 - 1e-9


# ---------------------------------------------------------------------------- retries


def _entry(level="low", yaw=0.0):
    return {
        "rank": 1, "grasp_id": "mango-1:top", "object_id": "mango-1", "grasp_type": "top",
        "stiffness": {"level": level, "factors": {"uncertainty": "low", "fragility": "medium", "clutter": "high"}},
        "finger_plan": {"invoked": True, "source": "placement", "status": "initial", "opening": 0.0},
        "grasp_pose": {"x": 0.0, "y": 0.0, "z": 0.04, "roll": math.pi, "pitch": 0.0, "yaw": yaw},
        "pregrasp_pose": {"x": 0.0, "y": 0.0, "z": 0.14, "roll": math.pi, "pitch": 0.0, "yaw": yaw},
        "path": [], "object": {"type": "mango", "x": 0.01, "y": 0.02, "z": 0.04, "yaw": 0.0},
    }


def _failed(entry, level, outcome="finger_blocked"):
    _, yaw, opening, _ = attempt_key(entry, level)
    return Attempt(id="att-failed", grasp_type=entry["grasp_type"], object_xy=(0.012, 0.021), success=False,
                   outcome=outcome, stiffness=level, hand_yaw=yaw, opening=opening)


def test_a_retry_differs_from_the_failed_attempt_and_the_stiffness_rises_after_a_blocked_finger():
    runner = OrderRunner(None, None, lambda: {}, config=RunnerConfig())
    order = order_from_types(["mango"])
    e = _entry("low")
    first = _failed(e, "low")
    order = order.evolve(attempts=(first,))
    retry = runner._choose(order, [e])
    assert retry is not None and retry["retry"] == "stiffer"
    assert retry["stiffness"]["level"] == "medium"  # medium fragility: never high
    assert not same_attempt(attempt_key(retry, "medium"), first)
    # the stiffer one fails too: the next differs from both (the mirrored hand)
    order = order.evolve(attempts=(first, _failed(retry, "medium")))
    third = runner._choose(order, [e])
    assert third is not None and third["retry"] in ("mirrored", "opened")
    for a in order.attempts:
        assert not same_attempt(attempt_key(third, third["stiffness"]["level"]), a)


def test_the_identical_grasp_is_never_repeated_in_an_unchanged_bin():
    runner = OrderRunner(None, None, lambda: {}, config=RunnerConfig(stiffness="low"))
    e = _entry("low")
    variants = [e] + [v for v in [_entry("low")]]
    order: Order = order_from_types(["mango"])
    tried = []
    for _ in range(6):
        choice = runner._choose(order.evolve(attempts=tuple(tried)), variants)
        if choice is None:
            break
        key = attempt_key(choice, "low")
        assert not any(same_attempt(key, a) for a in tried)
        tried.append(_failed(choice, "low", outcome="missed"))
    assert runner._choose(order.evolve(attempts=tuple(tried)), variants) is None


# ---------------------------------------------------------------------------- pre-grasp actions


def _ticket_behind_a_banana_doc() -> dict:
    """exp1-edge with the table, the ticket and the banana 5 cm toward the robot and
    10 cm toward +y, ordered: the ticket and a mango. The ticket lies on the table and
    can only be pinched at the table's +x edge, across its 1 mm thickness; the banana
    (not ordered) lies on its way to the edge. Where exp1-edge has them, the banana's
    transfer to the free spot the planner picks leaves the arm's workspace."""
    doc = load_scenario("exp1-edge")
    doc["constraints"][0]["pose"]["x"] -= 0.05
    doc["constraints"][0]["pose"]["y"] += 0.10
    for o in doc["objects"]:
        if o["id"] in ("ticket-1", "banana-1"):
            o["pose"]["x"] -= 0.05
            o["pose"]["y"] += 0.10
    doc["order"] = ["ticket", "mango"]
    return doc


@pytest.mark.slow
def test_ticket_and_mango_order_delivers_the_ticket_by_its_edge_grasp_after_the_way_is_cleared(planner, catalog):
    # a relocation clears the way for a grasp at a constraint: the banana is picked from
    # the path and put down on a free spot, then the ticket is slid to the edge and pinched
    doc = _ticket_behind_a_banana_doc()
    order, rec = _run(planner, catalog, doc)
    states = {it.type: it.state for it in order.items}
    assert states == {"ticket": "delivered", "mango": "delivered"}
    done = rec.of("pregrasp")
    assert done and all(d["outcome"] in ("pushed", "relocated") for d in done)
    assert any(d["action_kind"] == "relocate" and d["object_id"] == "banana-1" for d in done)
    planned = rec.of("pregrasp_planned")
    assert all(p["action"]["enables"] == p["enables_grasp"] for p in planned)
    assert any(p["action"]["enables"].startswith("ticket-1:edge") for p in planned)
    ticket = next(a for a in order.attempts if a.success and a.grasp_type == "edge")
    assert ticket.object_id == "ticket-1"
    assert all(a.object_id != "banana-1" for a in order.attempts)  # moved out of the way, not delivered
    # narration is truthful: every executed grasp was announced as chosen just before
    chosen = rec.of("chosen")
    assert [c["grasp_type"] for c in chosen] == [a.grasp_type for a in order.attempts]


@pytest.mark.slow
def test_a_book_blocks_the_only_grasp_of_a_cucumber(planner, catalog):
    # the cucumber lies along the -y wall (its top grasp's fingertips land on the wall);
    # its wall grasp toward +y is blocked by the book. A relocation picks the blocker by
    # a top grasp, and the book (17 cm wide, for a 13 cm aperture) has none: the book
    # stays, the cucumber is pushed off the -y wall and taken by a top grasp
    doc = _doc("book-blocks-cucumber", [
        ("cucumber-1", "cucumber", 0.0, -0.155, 0.0),
        ("book-1", "book", 0.0, 0.07, 0.0),
        ("apple-1", "apple", -0.2, -0.12, 0.0),
    ], ["cucumber"])
    scene = load_scene(doc, catalog)
    plan = planner.plan(scene, order=["cucumber"], ranking="paper")
    assert not [e for e in plan["ranked"] if e["grasp_type"] == "wall"]
    assert any(r["grasp_type"] == "wall" and "book-1" in r["blocking"] for r in plan["rejected"])
    plan = planner.plan(scene, order=["cucumber"])
    first = plan["ranked"][0]
    assert first["object_id"] == "cucumber-1" and first["pregrasp_action"]["kind"] == "push"
    assert first["pregrasp_action"]["object_id"] == "cucumber-1" and first["grasp_type"] == "top"
    assert not [e for e in plan["ranked"] if (e.get("pregrasp_action") or {}).get("kind") == "relocate"]
    order, rec = _run(planner, catalog, doc)
    assert order.items[0].state == "delivered"
    assert [d["outcome"] for d in rec.of("pregrasp")] == ["pushed"]


@pytest.mark.slow
def test_a_mango_pinned_against_a_wall_by_its_neighbours_is_pushed_free_and_delivered(planner, catalog):
    doc = _doc("pinned-mango", [
        ("mango-1", "mango", 0.0, -0.185 + 0.0425 + 0.002, 0.0),
        ("apple-1", "apple", -0.105, -0.1455, 0.0),
        ("apple-2", "apple", 0.105, -0.1455, 0.0),
    ], ["mango"])
    scene = load_scene(doc, catalog)
    plan = planner.plan(scene, order=["mango"])
    direct = [e for e in plan["ranked"] if not e.get("pregrasp_action")]
    assert not direct  # every top grasp puts the whole thumb over the wall: left out of the ranking
    (walled,) = [r for r in plan["rejected"] if r["object_id"] == "mango-1" and r["grasp_type"] == "top"]
    assert walled["reason"] == "fingertip_on_wall"
    pushes = [e for e in plan["ranked"] if (e.get("pregrasp_action") or {}).get("kind") == "push"]
    assert pushes and pushes[0]["finger_plan"]["feasible"]
    assert plan["ranked"][0]["pregrasp_action"]["kind"] == "push"
    order, rec = _run(planner, catalog, doc)
    assert order.items[0].state == "delivered"
    assert not any(it.state == "damaged" for it in order.items)


@pytest.mark.slow
def test_every_new_node_is_in_the_graph_after_a_run(tmp_path, catalog):
    doc = _ticket_behind_a_banana_doc()
    with GraphStore(tmp_path / "graph.kuzu", retention=100) as store:
        planner = Planner(capability_for=CapabilityResolver(CapabilityMaps(None, progress=False)), store=store)
        order, _ = _run(planner, catalog, doc)
        assert all(it.state == "delivered" for it in order.items)
        run = store.operator.run
        actions = run("MATCH (a:PreGraspAction)-[:MOVES]->(o:Object), (a)-[:ENABLES]->(g:Grasp) "
                      "RETURN a.kind, a.distance, a.reason, g.requires_action = a.id, o.id = a.object_id")["rows"]
        assert {r[0] for r in actions} >= {"relocate"}
        assert all(r[1] > 0 and r[2] and r[3] and r[4] for r in actions)
        tops = run("MATCH (g:Grasp) WHERE g.grasp_type = 'top' "
                   "RETURN g.finger_yaw, g.finger_opening, g.finger_clearance, g.finger_overlap, g.finger_feasible")["rows"]
        assert tops and all(None not in r for r in tops)
        # a snapshot's actions read back by name
        sid = run("MATCH (a:PreGraspAction) RETURN a.snapshot_id LIMIT 1")["rows"][0][0]
        rows = store.snapshots.pregrasp_actions(sid)
        assert rows and rows[0].enables and rows[0].kind in ("push", "relocate")
