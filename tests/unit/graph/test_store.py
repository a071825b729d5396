"""The graph store: schema, catalog, world-model snapshots, retention, orders."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
from dataclasses import replace

import numpy as np
import pytest

import graph_schema
import queries
from service.domain.catalog import CatalogEntry
from spatial.transforms import Pose6D, planar_transform, rpy_from_matrix
from service.domain.world import (
    ConstraintNode,
    GraspNode,
    Neighbour,
    ObjectNode,
    PoseNode,
    RejectedCandidate,
    RobotNode,
    WorldModel,
)
from service.domain.order import Order, OrderItem, RequestedItem
from service.errors import CatalogError, ConflictError, NotFoundError, StoreError, ValidationError
from service.graph import GraphStore, database_path
from service.bench.store import synthetic_world_model
from service.graph.connection import Database

T_ROBOT_BIN = tuple(planar_transform(0.55, -0.02, 0.01, 0.3).reshape(-1))


def hand_world_model(sid: str = "wm-1", *, created_at: float = 1000.0, shift: float = 0.0) -> WorldModel:
    """Three objects, a wall constraint and a table edge, grasps with and without paths,
    neighbours to objects, a bin wall and a table, rejected candidates with blockers."""
    apple = ObjectNode("apple-1", "apple", "sphere", 0.05 + shift, 0.02, 0.036, 0.1, 0.5, 0.93, "floor", True)
    banana = ObjectNode("banana-1", "banana", "cylinder", -0.10 + shift, 0.08, 0.019, 1.2, 0.7, 0.81, "floor", True)
    ticket = ObjectNode("ticket-1", "ticket", "box", 0.14 + shift, -0.06, 0.0505, -0.4, 0.1, 0.66, "table", False)
    wall = ConstraintNode("wall-ec", "wall", "+y")
    edge = ConstraintNode("table:+x", "edge", "+x", table_id="table")
    path_b = (
        PoseNode("banana-1:wall:p0", "banana-1:wall", 0, Pose6D(-0.10, 0.11, 0.12, math.pi, 0.0, 1.2), 0.9, 0.71),
        PoseNode("banana-1:wall:p1", "banana-1:wall", 1, Pose6D(-0.10, 0.14, 0.12, math.pi, 0.0, 1.2), 0.8, 0.65),
    )
    path_t = (PoseNode("ticket-1:edge:p0", "ticket-1:edge", 0, Pose6D(0.19, -0.06, 0.16, math.pi, 0.1, 0.0), 0.7, 0.5),)
    grasps = (
        GraspNode("apple-1:top", "apple-1", "top", None, Pose6D(0.05, 0.02, 0.14, math.pi, 0.0, 0.1),
                  Pose6D(0.05, 0.02, 0.24, math.pi, 0.0, 0.1), 0.5, 0.93, 0.82, 0.012, 0.012, 0.0),
        GraspNode("banana-1:wall", "banana-1", "wall", "wall-ec", Pose6D(-0.10, 0.16, 0.12, math.pi, 0.0, 1.2),
                  Pose6D(-0.10, 0.08, 0.22, math.pi, 0.0, 1.2), 0.7, 0.81, 0.68, 0.11, 0.01, 0.10, path_b),
        GraspNode("ticket-1:edge", "ticket-1", "edge", "table:+x", Pose6D(0.24, -0.06, 0.06, math.pi, 0.3, 0.0),
                  Pose6D(0.14, -0.06, 0.2, math.pi, 0.0, 0.0), 0.1, 0.66, 0.55, 0.09, 0.0, 0.09, path_t),
    )
    neighbours = (
        Neighbour("apple-1", "banana-1", "object", -0.011, 0.004, math.hypot(0.011, 0.004)),
        Neighbour("apple-1", "wall+x", "wall", 0.0, -0.003, 0.003),
        Neighbour("banana-1", "apple-1", "object", 0.006, -0.002, math.hypot(0.006, 0.002), grasp_id="banana-1:wall"),
        Neighbour("ticket-1", "table", "table", 0.002, 0.0, 0.002),
        Neighbour("banana-1", "orange-9", "object", 0.0, 0.009, 0.009),  # an object outside the order
    )
    rejected = (
        RejectedCandidate("apple-1", "wall", "no_constraint"),
        RejectedCandidate("banana-1", "edge", "path_blocked", ("apple-1", "wall+x"), "table:+x", "slid into apple-1"),
        RejectedCandidate("ticket-1", "top", "too_large", detail="flat"),
        RejectedCandidate("apple-1", "edge", "path_blocked", ("orange-9", "table", "lemon-4"), "table:+x"),
    )
    return WorldModel(
        id=sid, created_at=created_at, scene_name="hand-made", order=("apple", "banana"),
        robot=RobotNode("lwr", "cmap-abc", T_ROBOT_BIN), objects=(apple, banana, ticket),
        constraints=(wall, edge), neighbours=neighbours, grasps=grasps, rejected=rejected,
        hir_length=0.13, extras={"note": "test"},
    )


def expected_grasp_nodes(wm: WorldModel) -> list[dict]:
    return sorted(
        (
            {
                "id": g.id, "object_id": g.object_id, "grasp_type": g.grasp_type, "constraint_id": g.constraint_id,
                "capability_index": g.capability_index, "mpv_magnitude": g.mpv_magnitude,
                "neighbourhood_mpv": g.neighbourhood_mpv, "clutter_mpv": g.clutter_mpv, "pinned": g.pinned, "constraint_distance": g.constraint_distance,
                "vision_score": g.vision_score, "fragility": g.fragility,
                "grasp_pose": g.grasp_pose.to_dict(), "pregrasp_pose": g.pregrasp_pose.to_dict(),
                "path": [p.pose.to_dict() for p in g.path],
                "fingers": {
                    "yaw": g.finger_yaw, "rotation": g.finger_rotation, "opening": g.finger_opening,
                    "clearance": g.finger_clearance, "overlap": g.finger_overlap,
                    "contacts": list(g.finger_contacts), "bound": list(g.finger_bound), "feasible": g.finger_feasible,
                },
                "requires_action": g.requires_action,
            }
            for g in wm.grasps
        ),
        key=lambda d: d["id"],
    )


def state(store: GraphStore) -> tuple:
    """Everything countable about the database."""
    rels = store.operator.run("MATCH ()-[r]->() RETURN label(r), count(*) ORDER BY label(r)")["rows"]
    return tuple(sorted(store.node_counts().items())), tuple(map(tuple, rels))


# -- schema and lifecycle -------------------------------------------------------------


@pytest.mark.slow
def test_schema_is_idempotent_and_complete(tmp_path, catalog):
    assert all(" IF NOT EXISTS " in stmt for stmt in graph_schema.statements())
    path = database_path(tmp_path / "d")
    with GraphStore(path) as s:
        assert s.catalog.seed(catalog.values()) == len(catalog)
        s.snapshots.save(hand_world_model())
        first = state(s)
        tables = {r[0] for r in s.operator.run("CALL show_tables() RETURN name")["rows"]}
    assert set(graph_schema.node_tables()) | set(graph_schema.rel_tables()) <= tables
    with GraphStore(path) as s:  # the DDL runs again on an existing database
        assert state(s) == first
        assert s.catalog.seed(catalog.values()) == 0  # seeding only fills an empty catalog


def test_every_named_query_loads_and_unknown_names_fail():
    assert "grasp_nodes" in queries.names()
    for name in queries.names():
        assert queries.load(name) and "//" not in queries.load(name).splitlines()[0]
    with pytest.raises(KeyError, match="unknown query"):
        queries.load("no_such_query")
    with pytest.raises(KeyError):
        queries.load("../graph_schema/10_meta_catalog")


def test_second_store_on_same_file_is_refused(store):
    with pytest.raises(StoreError, match="already open"):
        GraphStore(store.path)


def test_directory_path_is_refused(tmp_path):
    with pytest.raises(StoreError, match="directory"):
        GraphStore(tmp_path)


def test_closed_store_refuses_work(tmp_path):
    s = GraphStore(tmp_path / "g.kuzu")
    s.close()
    s.close()  # twice is fine
    assert s.closed
    with pytest.raises(StoreError, match="closed"):
        s.catalog.all()


@pytest.mark.slow
def test_persistence_across_reopening(tmp_path, catalog):
    path = tmp_path / "nested" / "dir" / "graph.kuzu"
    wm = hand_world_model()
    with GraphStore(path) as s:
        s.catalog.seed(catalog.values())
        s.catalog.delete("book")
        s.snapshots.save(wm)
        s.orders.save(Order(id="o-1", state="running", items=(OrderItem(0, "apple"),)))
        assert s.orders.append_event("o-1", "queued", {"n": 1}) == 1
        assert s.orders.append_event("o-1", "running", {"n": 2}) == 2
        s.orders.record_attempt({"id": "a-1", "order_id": "o-1", "object_id": "apple-1", "grasp_id": "apple-1:top",
                          "snapshot_id": wm.id, "grasp_type": "top", "outcome": "success"})
    with GraphStore(path) as s:
        assert "book" not in s.catalog.all() and "apple" in s.catalog.all()
        assert [g.to_dict() for g in s.snapshots.grasp_nodes(wm.id)] == expected_grasp_nodes(wm)
        assert [x["id"] for x in s.snapshots.list()] == [wm.id]
        assert s.orders.get("o-1").items == (OrderItem(0, "apple"),)
        assert [e["seq"] for e in s.orders.events("o-1")] == [1, 2]
        assert s.orders.append_event("o-1", "delivered") == 3  # the counter survives
        assert [a["id"] for a in s.orders.attempts("o-1")] == ["a-1"]
        s.snapshots.save(hand_world_model("wm-2"))
        assert [x["id"] for x in s.snapshots.list()] == ["wm-2", wm.id]  # insertion order survives


# -- catalog ----------------------------------------------------------------------------


def test_catalog_crud(store, catalog):
    assert store.catalog.all() == dict(catalog)
    assert store.catalog.get("apple") == catalog["apple"]
    with pytest.raises(NotFoundError):
        store.catalog.get("durian")
    with pytest.raises(ConflictError):
        store.catalog.create(catalog["apple"])
    durian = CatalogEntry(type="durian", shape="ellipsoid", dimensions=(0.25, 0.2, 0.2), mass=1.5,
                          fragility=0.2, max_force=50.0, grasp_types=("top",))
    assert store.catalog.create(durian) == durian
    assert store.catalog.get("durian") == durian
    heavier = durian.model_copy(update={"mass": 2.0, "grasp_types": ("top", "wall")})
    assert store.catalog.update("durian", heavier) == heavier
    assert store.catalog.get("durian") == heavier
    with pytest.raises(ValidationError, match="does not match") as exc:
        store.catalog.update("apple", heavier)
    assert exc.value.field == "type"
    with pytest.raises(NotFoundError):
        store.catalog.update("kiwi", heavier.model_copy(update={"type": "kiwi"}))
    store.catalog.delete("durian")
    with pytest.raises(NotFoundError):
        store.catalog.get("durian")
    with pytest.raises(NotFoundError):
        store.catalog.delete("durian")
    assert store.catalog.all() == dict(catalog)


def test_catalog_reads_follow_every_write(store, catalog):
    assert store.catalog.all() == dict(catalog)  # read, so later reads could answer from it
    durian = CatalogEntry(type="durian", shape="ellipsoid", dimensions=(0.25, 0.2, 0.2), mass=1.5,
                          fragility=0.2, max_force=50.0, grasp_types=("top",))
    store.catalog.create(durian)
    assert store.catalog.all()["durian"] == durian
    heavier = durian.model_copy(update={"mass": 2.0})
    store.catalog.update("durian", heavier)
    assert store.catalog.all()["durian"] == heavier
    store.catalog.delete("durian")
    assert "durian" not in store.catalog.all()
    answer = store.catalog.all()
    answer.pop("apple")  # the caller's copy; the store's entries stay
    assert "apple" in store.catalog.all()


def test_a_catalog_read_does_not_wait_for_a_write_in_progress(store, catalog):
    store.catalog.all()
    read: list[dict] = []
    with store._db.lock:  # a snapshot being written holds the database lock
        reader = threading.Thread(target=lambda: read.append(store.catalog.all()), daemon=True)
        reader.start()
        reader.join(5.0)
        finished_while_locked = not reader.is_alive()
    reader.join(5.0)
    assert finished_while_locked
    assert read == [dict(catalog)]


def test_catalog_entries_as_documents_are_validated(store):
    doc = {"type": "kiwi", "shape": "sphere", "dimensions": [0.05, 0.05, 0.05], "mass": 0.08,
           "fragility": 0.4, "max_force": 15.0, "grasp_types": ["top"]}
    assert store.catalog.create(doc).type == "kiwi"
    with pytest.raises(CatalogError) as exc:
        store.catalog.create({**doc, "type": "plum", "mass": -1})
    assert exc.value.field == "mass"
    assert "plum" not in store.catalog.all()


def test_deleting_an_entry_keeps_past_snapshots(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    store.catalog.delete("apple")
    nodes = store.snapshots.get(wm.id)["nodes"]
    assert any(n["label"] == "Object" and n["properties"].get("type") == "apple" for n in nodes)
    assert "catalog/apple" not in {n["id"] for n in nodes}


# -- world models -------------------------------------------------------------------------


def test_grasp_nodes_round_trip(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    assert [g.to_dict() for g in store.snapshots.grasp_nodes(wm.id)] == expected_grasp_nodes(wm)


def test_neighbours_round_trip(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    for o in wm.objects:
        got = store.snapshots.neighbours(wm.id, o.id)
        want = [
            {"object_id": n.object_id, "neighbour_id": n.neighbour_id, "kind": n.kind, "mpv_x": n.mpv_x,
             "mpv_y": n.mpv_y, "magnitude": n.magnitude, "grasp_id": n.grasp_id}
            for n in wm.neighbours if n.object_id == o.id
        ]
        assert sorted(got, key=lambda d: d["neighbour_id"]) == sorted(want, key=lambda d: d["neighbour_id"])
        assert [d["magnitude"] for d in got] == sorted((d["magnitude"] for d in got), reverse=True)
    with pytest.raises(NotFoundError):
        store.snapshots.neighbours(wm.id, "plum-1")
    with pytest.raises(NotFoundError):
        store.snapshots.neighbours("wm-none", "apple-1")


def test_rejected_round_trip(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    assert store.snapshots.rejected(wm.id) == [
        {"object_id": r.object_id, "grasp_type": r.grasp_type, "reason": r.reason, "blocking": list(r.blocking),
         "constraint_id": r.constraint_id, "detail": r.detail}
        for r in wm.rejected
    ]


def test_path_is_a_via_chain_from_object_to_grasp(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    for g in wm.grasps:
        chain = store.snapshots.grasp_path(wm.id, g.id)
        assert [p["id"] for p in chain] == [p.id for p in g.path]
        assert [p["reachability_index"] for p in chain] == [p.reachability_index for p in g.path]


def test_snapshot_for_display(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    snap = store.snapshots.get(wm.id)
    assert (snap["id"], snap["created_at"], snap["scene_name"], snap["order"]) == (
        wm.id, wm.created_at, wm.scene_name, list(wm.order))
    labels = {}
    for n in snap["nodes"]:
        labels[n["label"]] = labels.get(n["label"], 0) + 1
    # objects: 3 of the world model + orange-9 and lemon-4 that only relations refer to;
    # constraints: wall-ec, table:+x and the obstacles wall+x and table
    assert labels == {"Snapshot": 1, "Robot": 1, "Object": 5, "Grasp": 3, "Pose": 3, "RejectedCandidate": 4,
                      "Constraint": 4, "CatalogEntry": 3}
    by_id = {n["id"]: n for n in snap["nodes"]}
    p = f"{wm.id}/"
    assert by_id[p + "orange-9"]["properties"] == {"uid": p + "orange-9", "id": "orange-9", "snapshot_id": wm.id,
                                                   "modelled": False}
    assert by_id[p + "apple-1"]["properties"]["modelled"] is True
    assert by_id[p + "table"]["properties"]["usable"] is False and by_id[p + "table"]["properties"]["kind"] == "table"
    assert by_id[p + "wall-ec"]["properties"]["usable"] is True
    ids = {n["id"] for n in snap["nodes"]}
    assert len(ids) == len(snap["nodes"])
    rels = {(r["from"], r["type"], r["to"]) for r in snap["relations"]}
    assert len(rels) == len(snap["relations"])  # no duplicates
    assert all(r["from"] in ids and r["to"] in ids for r in snap["relations"])
    chain = [(p + "banana-1", "VIA", p + "banana-1:wall:p0"), (p + "banana-1:wall:p0", "VIA", p + "banana-1:wall:p1"),
             (p + "banana-1:wall:p1", "VIA", p + "banana-1:wall")]
    assert set(chain) <= rels
    assert (p + "banana-1:wall", "USES", p + "wall-ec") in rels
    assert (p + "ticket-1:edge", "USES", p + "table:+x") in rels
    assert (p + "apple-1", "NEIGHBOUR", p + "wall+x") in rels
    assert (p + "ticket-1", "NEIGHBOUR", p + "table") in rels
    assert (p + "apple-1", "INSTANCE_OF", "catalog/apple") in rels
    assert (wm.id, "SNAPSHOT_HAS_ROBOT", p + "robot") in rels
    blocked = {(r["from"], r["to"], r["properties"]["idx"]) for r in snap["relations"] if r["type"] == "BLOCKED_BY"}
    assert blocked == {(p + "rejected/1", p + "apple-1", 0), (p + "rejected/1", p + "wall+x", 1),
                       (p + "rejected/3", p + "orange-9", 0), (p + "rejected/3", p + "table", 1),
                       (p + "rejected/3", p + "lemon-4", 2)}
    assert (p + "banana-1", "NEIGHBOUR", p + "orange-9") in rels
    counts = {}
    for _, t, _ in rels:
        counts[t] = counts.get(t, 0) + 1
    assert counts["NEIGHBOUR"] == 5 and counts["HAS_GRASP"] == 3 and counts["REACHABLE"] == 6
    assert counts["ROBOT_SEES"] == 3 and counts["REJECTED"] == 4 and counts["VIA"] == 5


def test_robot_sees_objects_at_their_pose_in_the_robot_frame(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    T_robot_bin = np.asarray(T_ROBOT_BIN).reshape(4, 4)
    sees = {r["to"]: r["properties"] for r in store.snapshots.get(wm.id)["relations"] if r["type"] == "ROBOT_SEES"}
    for o in wm.objects:
        T = T_robot_bin @ planar_transform(o.x, o.y, o.z, o.yaw)
        got = sees[f"{wm.id}/{o.id}"]
        np.testing.assert_allclose([got["x"], got["y"], got["z"]], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose([got["roll"], got["pitch"], got["yaw"]], rpy_from_matrix(T[:3, :3]), atol=1e-12)


@pytest.mark.slow
def test_snapshots_with_the_same_object_ids_coexist(store):
    a, b = hand_world_model("wm-a"), hand_world_model("wm-b", shift=0.01)
    store.snapshots.save(a)
    store.snapshots.save(b)
    assert [g.to_dict() for g in store.snapshots.grasp_nodes("wm-a")] == expected_grasp_nodes(a)
    assert [g.to_dict() for g in store.snapshots.grasp_nodes("wm-b")] == expected_grasp_nodes(b)
    xs = store.operator.run(
        "MATCH (o:Object) WHERE o.id = $id RETURN o.snapshot_id, o.x ORDER BY o.snapshot_id", {"id": "apple-1"}
    )["rows"]
    assert xs == [["wm-a", 0.05], ["wm-b", 0.05 + 0.01]]


def test_synthetic_world_models_round_trip(store):
    for seed in range(3):
        wm = synthetic_world_model(12, seed=seed)
        store.snapshots.save(wm)
        assert [g.to_dict() for g in store.snapshots.grasp_nodes(wm.id)] == expected_grasp_nodes(wm)
        assert len(store.snapshots.rejected(wm.id)) == len(wm.rejected)


def test_a_world_model_without_grasps_or_relations(store):
    wm = hand_world_model()
    bare = WorldModel(id="bare", created_at=1.0, scene_name="empty", order=(), robot=wm.robot,
                      objects=wm.objects[:1], constraints=(), neighbours=(), grasps=(), rejected=())
    store.snapshots.save(bare)
    assert store.snapshots.grasp_nodes("bare") == []
    assert store.snapshots.rejected("bare") == []
    assert store.snapshots.neighbours("bare", "apple-1") == []
    assert store.snapshots.list()[0]["order"] == []


def test_list_snapshots_newest_first(store):
    for k in range(4):
        store.snapshots.save(hand_world_model(f"wm-{k}", created_at=100.0 + k))
    listed = store.snapshots.list()
    assert [x["id"] for x in listed] == ["wm-3", "wm-2", "wm-1", "wm-0"]
    assert listed[0] == {"id": "wm-3", "created_at": 103.0, "scene_name": "hand-made", "order": ["apple", "banana"],
                         "n_objects": 3, "n_grasps": 3, "n_rejected": 4}
    assert [x["id"] for x in store.snapshots.list(limit=2)] == ["wm-3", "wm-2"]
    with pytest.raises(ValidationError):
        store.snapshots.list(limit=0)


def test_unknown_and_duplicate_snapshots(store):
    store.snapshots.save(hand_world_model())
    with pytest.raises(ConflictError):
        store.snapshots.save(hand_world_model())
    for call in (store.snapshots.grasp_nodes, store.snapshots.rejected, store.snapshots.get):
        with pytest.raises(NotFoundError):
            call("wm-none")


@pytest.mark.slow
def test_retention_keeps_the_newest(tmp_path, catalog):
    with GraphStore(tmp_path / "g.kuzu", retention=3) as s:
        s.catalog.seed(catalog.values())
        for k in range(6):
            s.snapshots.save(hand_world_model(f"wm-{k}"))
        assert [x["id"] for x in s.snapshots.list()] == ["wm-5", "wm-4", "wm-3"]
        assert s.snapshots.ids() == ["wm-3", "wm-4", "wm-5"]
        with pytest.raises(NotFoundError):
            s.snapshots.grasp_nodes("wm-0")
        counts = s.node_counts()
        # nothing of the deleted snapshots is left behind
        assert (counts["Snapshot"], counts["Robot"], counts["Object"], counts["Grasp"], counts["Pose"],
                counts["RejectedCandidate"], counts["Constraint"]) == (3, 3, 15, 9, 9, 12, 12)
        orphans = s.operator.run(
            "MATCH (n:Object:Grasp:Pose:Constraint:RejectedCandidate:Robot) WHERE NOT n.snapshot_id IN $ids "
            "RETURN count(*)", {"ids": s.snapshots.ids()})
        assert orphans["rows"] == [[0]]


@pytest.mark.slow
def test_retention_deletes_in_batches_of_a_twentieth(tmp_path, catalog):
    with GraphStore(tmp_path / "g.kuzu", retention=40) as s:
        s.catalog.seed(catalog.values())
        counts = []
        for k in range(46):
            s.snapshots.save(hand_world_model(f"wm-{k}"))
            counts.append(len(s.snapshots.ids()))
        assert max(counts) == 42 and counts[:40] == list(range(1, 41))
        assert counts[40:] == [41, 42, 40, 41, 42, 40]  # two extra gather, then go together
        assert s.snapshots.ids()[0] == "wm-6" and s.snapshots.ids()[-1] == "wm-45"


@pytest.mark.slow
def test_retention_keeps_snapshots_of_unfinished_orders(tmp_path, catalog):
    with GraphStore(tmp_path / "g.kuzu", retention=2) as s:
        s.catalog.seed(catalog.values())
        s.snapshots.save(hand_world_model("wm-0"))
        s.orders.save(Order(id="o-1", state="running", items=()))
        s.orders.record_attempt({"id": "a-1", "order_id": "o-1", "object_id": "apple-1", "grasp_id": "apple-1:top",
                          "snapshot_id": "wm-0", "grasp_type": "top", "outcome": "slipped"})
        for k in range(1, 4):
            s.snapshots.save(hand_world_model(f"wm-{k}"))
        assert s.snapshots.ids() == ["wm-0", "wm-2", "wm-3"]  # wm-0 is pinned, wm-1 went
        assert [g.to_dict() for g in s.snapshots.grasp_nodes("wm-0")] == expected_grasp_nodes(hand_world_model("wm-0"))
        s.orders.save(Order(id="o-1", state="failed", items=(), reason="no option left"))
        s.snapshots.save(hand_world_model("wm-4"))
        assert s.snapshots.ids() == ["wm-3", "wm-4"]
        attempt = s.orders.attempts("o-1")[0]  # the attempt stays, its links went with the snapshot
        assert attempt["snapshot_id"] == "wm-0"
        assert s.operator.run("MATCH (a:Attempt)-[r]->() RETURN count(r)")["rows"] == [[0]]


@pytest.mark.slow
def test_retention_pins_survive_reopening(tmp_path, catalog):
    path = tmp_path / "g.kuzu"
    with GraphStore(path, retention=5) as s:
        s.catalog.seed(catalog.values())
        s.snapshots.save(hand_world_model("wm-0"))
        s.orders.save(Order(id="o-1", state="running", items=()))
        s.orders.record_attempt({"id": "a-1", "order_id": "o-1", "snapshot_id": "wm-0"})
        s.snapshots.save(hand_world_model("wm-1"))
    with GraphStore(path, retention=1) as s:  # a smaller retention applies at start
        assert s.snapshots.ids() == ["wm-0", "wm-1"]
        s.snapshots.save(hand_world_model("wm-2"))
        assert s.snapshots.ids() == ["wm-0", "wm-2"]


@pytest.mark.slow
def test_failed_validation_stores_nothing(store):
    store.snapshots.save(hand_world_model("wm-0"))
    before = state(store)
    wm = hand_world_model("wm-bad")
    bad_grasp = wm.grasps[0].__class__(**{**wm.grasps[0].__dict__, "object_id": "plum-1"})
    cases = [
        (WorldModel(**{**wm.__dict__, "grasps": (bad_grasp, *wm.grasps[1:])}), "grasps[0].object_id"),
        (WorldModel(**{**wm.__dict__, "objects": wm.objects + wm.objects[:1]}), "objects[3].id"),
        (WorldModel(**{**wm.__dict__, "objects": (wm.objects[0].__class__(**{**wm.objects[0].__dict__, "x": math.nan}),
                                                  *wm.objects[1:])}), "objects[0].x"),
        (WorldModel(**{**wm.__dict__, "neighbours": (Neighbour("apple-1", "apple-1", "object", 0, 0, 0),)}),
         "neighbours[0].neighbour_id"),
        (WorldModel(**{**wm.__dict__, "neighbours": (Neighbour("plum-1", "apple-1", "object", 0, 0, 0),)}),
         "neighbours[0].object_id"),
        (WorldModel(**{**wm.__dict__, "id": "a/b"}), "id"),
        (WorldModel(**{**wm.__dict__, "robot": RobotNode("lwr", "m", (1.0,) * 15)}), "robot.T_robot_bin"),
        (WorldModel(**{**wm.__dict__, "extras": {"x": math.inf}}), "extras"),
    ]
    for bad, field in cases:
        with pytest.raises(ValidationError) as exc:
            store.snapshots.save(bad)
        assert exc.value.field == field
    assert state(store) == before
    assert store.snapshots.ids() == ["wm-0"]


@pytest.mark.slow
def test_a_failure_inside_the_transaction_stores_nothing(store, monkeypatch):
    store.snapshots.save(hand_world_model("wm-0"))
    before = state(store)
    original = Database.exec

    def failing(self, name, params=None):
        if name == "save_rejected":  # after snapshot, objects, constraints, grasps ... were written
            raise StoreError("disk on fire")
        return original(self, name, params)

    monkeypatch.setattr(Database, "exec", failing)
    with pytest.raises(StoreError, match="disk on fire"):
        store.snapshots.save(hand_world_model("wm-1"))
    monkeypatch.setattr(Database, "exec", original)
    assert state(store) == before
    assert store.snapshots.ids() == ["wm-0"]
    store.snapshots.save(hand_world_model("wm-1"))  # nothing was left behind to collide with
    assert [g.to_dict() for g in store.snapshots.grasp_nodes("wm-1")] == expected_grasp_nodes(hand_world_model("wm-1"))


@pytest.mark.slow
def test_concurrent_use_from_several_threads(store):
    errors: list[BaseException] = []

    def worker(k: int) -> None:
        try:
            for j in range(2):
                wm = synthetic_world_model(6, seed=100 * k + j, snapshot_id=f"t{k}-{j}")
                store.snapshots.save(wm)
                assert [g.to_dict() for g in store.snapshots.grasp_nodes(wm.id)] == expected_grasp_nodes(wm)
                store.operator.run("MATCH (o:Object) RETURN count(*)", timeout_s=30.0)  # thread safety, not latency
                store.orders.append_event("o-shared", "tick", {"k": k, "j": j})
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    store.orders.save(Order(id="o-shared", state="running", items=()))
    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(store.snapshots.ids()) == 4 * 2
    assert [e["seq"] for e in store.orders.events("o-shared")] == list(range(1, 4 * 2 + 1))


# -- orders, events, attempts ---------------------------------------------------------------


def test_orders_round_trip_and_listing(store):
    order = Order(
        id="o-1", state="queued", items=(OrderItem(0, "apple"), OrderItem(1, "apple")),
        requested=(RequestedItem("apple", 2),), created_at=10.0, extras={"data": {"by": "shop"}, "n": np.int64(3)},
    )
    a = store.orders.save(order)
    assert isinstance(a, Order)
    assert a == replace(order, updated_at=a.updated_at, last_seq=0, extras={"data": {"by": "shop"}, "n": 3})  # as given
    store.orders.save(Order(id="o-2", state="running", items=(), created_at=20.0))
    store.orders.save(Order(id="o-3", state="completed", items=(), created_at=5.0))
    assert [o.id for o in store.orders.list()] == ["o-3", "o-1", "o-2"]
    assert [o.id for o in store.orders.list(newest_first=True)] == ["o-2", "o-1", "o-3"]
    assert [o.id for o in store.orders.list(["queued", "running"])] == ["o-1", "o-2"]
    assert [o.id for o in store.orders.list(["queued", "running"], newest_first=True, limit=1)] == ["o-2"]
    assert store.orders.list([]) == []
    store.orders.append_event("o-1", "queued")
    failed = (OrderItem(0, "apple", "failed", 3, reason="3 failed attempts"),)
    b = store.orders.save(Order(id="o-1", state="failed", items=failed, reason="every item had three attempts",
                                updated_at=99.0, last_seq=42))
    assert (b.created_at, b.updated_at, b.last_seq, b.reason) == (10.0, 99.0, 1, "every item had three attempts")
    assert b.items == failed
    assert b.requested == () and b.extras == {}  # a save replaces the whole document
    assert store.orders.get("o-1") == b
    with pytest.raises(NotFoundError):
        store.orders.get("o-9")


@pytest.mark.parametrize(
    ("order", "field"),
    [
        (Order(id="", state="queued", items=()), "id"),
        (Order(id="o", state="", items=()), "state"),
        (Order(id="o", state="queued", items=(), extras={"colour": math.inf}), "colour"),
        (Order(id="o", state="queued", items=(OrderItem(0, "apple", attempts=math.nan),)), "items"),
        (Order(id="o", state="queued", items=(), extras={"data": {"x": object()}}), "data"),
        (Order(id="o", state="queued", items=(), created_at="yesterday"), "created_at"),
        ({"id": "o", "state": "queued", "items": []}, "order"),
    ],
)
def test_bad_orders_are_refused(store, order, field):
    with pytest.raises(ValidationError) as exc:
        store.orders.save(order)
    assert exc.value.field == field
    assert store.orders.list() == []


def test_events_have_monotonic_seq_per_order(store):
    store.orders.save(Order(id="o-1", state="queued", items=()))
    store.orders.save(Order(id="o-2", state="queued", items=()))
    assert [store.orders.append_event("o-1", "k", {"i": i}, ts=float(i)) for i in range(3)] == [1, 2, 3]
    assert store.orders.append_event("o-2", "k") == 1
    got = store.orders.events("o-1")
    assert got == [{"seq": i + 1, "kind": "k", "ts": float(i), "data": {"i": i}} for i in range(3)]
    assert [e["seq"] for e in store.orders.events("o-1", after_seq=2)] == [3]
    assert store.orders.events("o-1", after_seq=3) == []
    assert store.orders.get("o-1").last_seq == 3
    with pytest.raises(NotFoundError):
        store.orders.append_event("o-9", "k")
    with pytest.raises(NotFoundError):
        store.orders.events("o-9")
    with pytest.raises(ValidationError):
        store.orders.events("o-1", after_seq=-1)
    with pytest.raises(ValidationError):
        store.orders.append_event("o-1", "k", {"x": math.nan})


@pytest.mark.slow
def test_attempts_are_tied_to_order_grasp_and_snapshot(store):
    wm = hand_world_model()
    store.snapshots.save(wm)
    store.orders.save(Order(id="o-1", state="running", items=()))
    attempt = {"id": "a-1", "order_id": "o-1", "object_id": "banana-1", "grasp_id": "banana-1:wall",
               "snapshot_id": wm.id, "grasp_type": "wall", "outcome": "pending", "stiffness": {"level": "low",
               "value": 0.2}, "started_at": 5.0, "ended_at": None, "detail": "", "cycle_s": 4.2}
    store.orders.record_attempt(attempt)
    store.orders.record_attempt({**attempt, "outcome": "success", "ended_at": 9.0})  # the outcome arrives later
    store.orders.record_attempt({"id": "a-2", "order_id": "o-1", "object_id": "apple-1", "grasp_id": None,
                          "snapshot_id": wm.id, "outcome": "unreachable", "stiffness": "medium", "started_at": 10.0})
    assert store.orders.attempts("o-1") == [{**attempt, "outcome": "success", "ended_at": 9.0},
                                     {"id": "a-2", "order_id": "o-1", "object_id": "apple-1", "grasp_id": None,
                                      "snapshot_id": wm.id, "outcome": "unreachable", "stiffness": "medium",
                                      "started_at": 10.0}]
    links = store.operator.run(
        "MATCH (o:CustomerOrder)-[:ORDER_HAS_ATTEMPT]->(a:Attempt) "
        "OPTIONAL MATCH (a)-[:ATTEMPT_USES_GRASP]->(g:Grasp) "
        "OPTIONAL MATCH (a)-[:ATTEMPT_ON_SNAPSHOT]->(s:Snapshot) "
        "OPTIONAL MATCH (a)-[:ATTEMPT_TARGETS]->(t:Object) "
        "RETURN o.id, a.id, a.outcome, a.stiffness_level, a.stiffness_value, g.uid, s.id, t.uid ORDER BY a.id")
    assert links["rows"] == [
        ["o-1", "a-1", "success", "low", 0.2, f"{wm.id}/banana-1:wall", wm.id, f"{wm.id}/banana-1"],
        ["o-1", "a-2", "unreachable", "medium", None, None, wm.id, f"{wm.id}/apple-1"],
    ]
    with pytest.raises(NotFoundError):
        store.orders.record_attempt({"id": "a-3", "order_id": "o-9"})
    with pytest.raises(ValidationError) as exc:
        store.orders.record_attempt({"id": "a-3", "order_id": "o-1", "stiffness": [1]})
    assert exc.value.field == "stiffness"
    with pytest.raises(NotFoundError):
        store.orders.attempts("o-9")


def test_health_and_counts(store):
    store.snapshots.save(hand_world_model())
    h = store.health()
    assert h["ok"] is True and h["snapshots"] == 1 and h["schema_version"] == graph_schema.SCHEMA_VERSION
    assert store.node_counts()["Object"] == 5
    store.close()
    assert store.health()["ok"] is False


@pytest.mark.slow
def test_the_store_checkpoints_its_write_ahead_log(tmp_path, catalog):
    path = tmp_path / "graph.kuzu"
    wal = tmp_path / "graph.kuzu.wal"
    with GraphStore(path, checkpoint_bytes=1) as s:
        s.catalog.seed(catalog.values())
        s.snapshots.save(hand_world_model())
        assert not wal.exists() or wal.stat().st_size == 0
    with GraphStore(path, checkpoint_bytes=1 << 40) as s:
        s.snapshots.save(hand_world_model("wm-2"))
        assert wal.stat().st_size > 0  # below the threshold the log is left alone
    assert not wal.exists() or wal.stat().st_size == 0  # close() checkpoints
    with GraphStore(path) as s:
        assert s.snapshots.ids() == ["wm-1", "wm-2"]


CHILD = """
import sys
from service.domain.order import Order
from service.graph import GraphStore
s = GraphStore(sys.argv[1])
s.orders.save(Order(id="o-1", state="running", items=()))
k = 0
while True:
    k = s.orders.append_event("o-1", "tick", {"k": k})
    print(k, flush=True)
"""


@pytest.mark.slow
def test_committed_writes_survive_a_kill(tmp_path):
    path = tmp_path / "graph.kuzu"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        acknowledged = 0
        while acknowledged < 50:
            line = child.stdout.readline()
            assert line, "the writer died"
            acknowledged = int(line)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
        child.stdout.close()
    with GraphStore(path) as s:  # the write-ahead log is replayed
        seqs = [e["seq"] for e in s.orders.events("o-1")]
        assert seqs == list(range(1, len(seqs) + 1)) and len(seqs) >= acknowledged
        assert s.orders.get("o-1").last_seq == len(seqs)
