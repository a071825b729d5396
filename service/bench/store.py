"""Timing of the graph store: write a world model and read its grasp nodes back.

``graspstrat bench store [--objects 12 24 ...] [--runs 200] [--json]`` prints
p50/p95 (ms) of :meth:`SnapshotStore.save`, of
:meth:`SnapshotStore.grasp_nodes` and of both together, on a temporary database that
already holds ``retention`` snapshots (the steady state, retention deletes included).
:func:`synthetic_world_model` builds the world models (seeded); tests use it too.

``graspstrat bench store --batches 1 4 8 [--stored 0 500 2000] [--runs 200]``
(:func:`bench_store_batches`) times instead what the store's writer thread does: it
stores ``runs`` copies of the world model that ``POST /api/plan`` stores for the
scene exp3-seed0, ``batch`` snapshots per transaction, on a store already holding
``stored`` snapshots, and prints the wall and CPU time per snapshot (ms).
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
import statistics
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

from service.api.plan_pool import KeepingStore
from service.capability import default_capability_map
from service.domain.catalog import load_default_catalog
from spatial.transforms import Pose6D
from service.domain.world import ConstraintNode, GraspNode, Neighbour, ObjectNode, PoseNode, RejectedCandidate, RobotNode, WorldModel
from service.domain.scene import load_scene
from service.graph.rows import world_model_rows
from service.graph.store import GraphStore
from service.pipeline import Planner
from service.simulation import depth_view_of_scene

T_ROBOT_BIN = (1.0, 0.0, 0.0, 0.55, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def synthetic_world_model(n_objects: int = 12, *, seed: int = 0, snapshot_id: str | None = None) -> WorldModel:
    """A plausible world model of ``n_objects`` objects, seeded.

    Per object about 2.5 neighbour relations (objects and bin walls), one top grasp,
    and for every fourth object a wall grasp with 3-4 intermediate poses; about 0.8
    rejected candidates per object, each with one or two blockers.
    """
    rng = random.Random(seed)
    types = list(load_default_catalog().values())
    sid = snapshot_id or f"wm-{seed:06d}"
    objects = []
    for i in range(n_objects):
        e = types[i % len(types)]
        objects.append(
            ObjectNode(
                id=f"{e.type}-{i}", type=e.type, shape=e.shape, x=rng.uniform(-0.25, 0.25),
                y=rng.uniform(-0.15, 0.15), z=e.height / 2, yaw=rng.uniform(-3.1, 3.1),
                fragility=e.fragility, vision_score=rng.uniform(0.6, 1.0), support="floor",
                ordered=i % 3 == 0,
            )
        )
    ids = [o.id for o in objects]
    constraints = (
        ConstraintNode(id="wall-ec", kind="wall", side="+y"),
        ConstraintNode(id="table:+x", kind="edge", side="+x", table_id="table"),
    )
    neighbours = []
    for i, oid in enumerate(ids):
        for j in (1, 2):
            if n_objects > 1:
                other = ids[(i + j) % n_objects]
                if other != oid:
                    mx, my = rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03)
                    neighbours.append(Neighbour(oid, other, "object", mx, my, (mx * mx + my * my) ** 0.5))
        if i % 2 == 0:
            d = rng.uniform(0.0, 0.02)
            neighbours.append(Neighbour(oid, rng.choice(["wall+x", "wall-x", "wall+y", "wall-y"]), "wall", d, 0.0, d))
    grasps = []
    for i, o in enumerate(objects):
        gp = Pose6D(o.x, o.y, o.z + 0.1, 3.14159, 0.0, o.yaw)
        grasps.append(
            GraspNode(
                id=f"{o.id}:top", object_id=o.id, grasp_type="top", constraint_id=None,
                grasp_pose=gp, pregrasp_pose=Pose6D(o.x, o.y, o.z + 0.2, 3.14159, 0.0, o.yaw),
                fragility=o.fragility, vision_score=o.vision_score,
                capability_index=rng.uniform(0.3, 0.9), mpv_magnitude=rng.uniform(0.0, 0.05),
                neighbourhood_mpv=rng.uniform(0.0, 0.05), constraint_distance=0.0,
            )
        )
        if i % 4 == 0:
            gid = f"{o.id}:wall"
            steps = 3 + (i // 4) % 2
            path = tuple(
                PoseNode(
                    id=f"{gid}:p{k}", grasp_id=gid, index=k,
                    pose=Pose6D(o.x, o.y + 0.05 * (k + 1), o.z + 0.1, 3.14159, 0.0, 1.57),
                    reachability_index=rng.uniform(0.5, 1.0), capability_index=rng.uniform(0.3, 0.9),
                )
                for k in range(steps)
            )
            dist = rng.uniform(0.05, 0.2)
            grasps.append(
                GraspNode(
                    id=gid, object_id=o.id, grasp_type="wall", constraint_id="wall-ec",
                    grasp_pose=Pose6D(o.x, 0.17, o.z + 0.1, 3.14159, 0.0, 1.57),
                    pregrasp_pose=Pose6D(o.x, o.y, o.z + 0.2, 3.14159, 0.0, 1.57),
                    fragility=o.fragility, vision_score=o.vision_score,
                    capability_index=rng.uniform(0.3, 0.9), mpv_magnitude=dist + 0.01,
                    neighbourhood_mpv=0.01, constraint_distance=dist, path=path,
                )
            )
    rejected = []
    for i, o in enumerate(objects):
        if rng.random() < 0.8:
            blockers = tuple(rng.sample([x for x in ids if x != o.id] + ["wall+x"], k=min(2, max(1, n_objects - 1))))
            rejected.append(
                RejectedCandidate(
                    object_id=o.id, grasp_type=rng.choice(["wall", "edge"]),
                    reason=rng.choice(["path_blocked", "interaction_region_blocked", "no_constraint"]),
                    blocking=blockers, detail="synthetic",
                )
            )
    return WorldModel(
        id=sid, created_at=1.7e9 + seed, scene_name=f"synthetic-{n_objects}", order=tuple(o.type for o in objects[:3]),
        robot=RobotNode(name="lwr", capability_map="synthetic", T_robot_bin=T_ROBOT_BIN),
        objects=tuple(objects), constraints=constraints, neighbours=tuple(neighbours),
        grasps=tuple(grasps), rejected=tuple(rejected),
    )


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, int(round(q * (len(ordered) - 1)))))
    return ordered[k]


def bench_store(
    objects: tuple[int, ...] = (12,), *, runs: int = 200, retention: int = 200, warm: int | None = None
) -> dict[str, Any]:
    """Time save + read on a temporary store filled with ``warm`` snapshots first
    (default: ``retention``, so every timed save also deletes the oldest one).

    Returns ``{"results": [{"objects", "runs", "save_p50_ms", "save_p95_ms",
    "read_p50_ms", "read_p95_ms", "total_p50_ms", "total_p95_ms"}, ...]}``.
    """
    results = []
    for n in objects:
        with tempfile.TemporaryDirectory(prefix="graspstrat-bench-") as tmp:
            store = GraphStore(Path(tmp) / "graph.kuzu", retention=retention)
            try:
                store.catalog.seed(load_default_catalog().values())
                for k in range(retention if warm is None else warm):
                    store.snapshots.save(synthetic_world_model(n, seed=k, snapshot_id=f"warm-{k}"))
                save, read, total = [], [], []
                for k in range(runs):
                    wm = synthetic_world_model(n, seed=10_000 + k, snapshot_id=f"run-{k}")
                    t0 = time.perf_counter()
                    store.snapshots.save(wm)
                    t1 = time.perf_counter()
                    nodes = store.snapshots.grasp_nodes(wm.id)
                    t2 = time.perf_counter()
                    if len(nodes) != len(wm.grasps):  # pragma: no cover - a broken store
                        raise RuntimeError("grasp nodes read back differ from those written")
                    save.append((t1 - t0) * 1e3)
                    read.append((t2 - t1) * 1e3)
                    total.append((t2 - t0) * 1e3)
            finally:
                store.close()
        results.append(
            {
                "objects": n, "runs": runs,
                "save_p50_ms": round(statistics.median(save), 3), "save_p95_ms": round(_percentile(save, 0.95), 3),
                "read_p50_ms": round(statistics.median(read), 3), "read_p95_ms": round(_percentile(read, 0.95), 3),
                "total_p50_ms": round(statistics.median(total), 3), "total_p95_ms": round(_percentile(total, 0.95), 3),
            }
        )
    return {"results": results}


def exp3_world_model() -> WorldModel:
    """The world model that ``POST /api/plan`` stores for the scene exp3-seed0: planned
    from its depth view with the default ranking and the shipped capability map."""
    doc = json.loads(resources.files("service.data").joinpath("scenarios/exp3-seed0.json").read_text())
    scene = load_scene(doc, load_default_catalog())
    cmap = default_capability_map()
    kept = KeepingStore()
    planner = Planner(capability_for=lambda s: cmap, store=kept)  # type: ignore[arg-type]
    planner.plan(scene, depth=depth_view_of_scene(scene, planner.views))
    assert kept.snapshots.world_model is not None
    return kept.snapshots.world_model


def bench_store_batches(
    batches: tuple[int, ...] = (1, 4, 8), *, stored: tuple[int, ...] = (0, 500, 2000), runs: int = 200,
    world_model: WorldModel | None = None,
) -> dict[str, Any]:
    """Time :meth:`SnapshotStore.save_batch` (what the writer thread does) on a
    temporary store filled with ``stored`` snapshots first, for each batch size; no
    retention deletes happen. ``world_model`` defaults to :func:`exp3_world_model`.

    Returns ``{"results": [{"stored", "batch", "runs", "wall_ms", "cpu_ms"}, ...],
    "load_average": [1, 5, 15 min]}``; ``wall_ms``, ``cpu_ms``: per snapshot (the CPU
    time of the whole process, Kuzu's threads included).
    """
    wm = world_model if world_model is not None else exp3_world_model()

    def rows(sid: str):
        return world_model_rows(dataclasses.replace(wm, id=sid), seq=0)

    results = []
    for n in stored:
        with tempfile.TemporaryDirectory(prefix="graspstrat-bench-") as tmp:
            store = GraphStore(Path(tmp) / "graph.kuzu", retention=n + runs * len(batches) + 1)
            try:
                store.catalog.seed(load_default_catalog().values())
                for k in range(0, n, 16):
                    store.snapshots.save_batch([rows(f"fill-{j}") for j in range(k, min(n, k + 16))])
                for b in batches:
                    todo = [rows(f"b{b}-{k}") for k in range(runs)]
                    wall, cpu = time.perf_counter(), time.process_time()
                    for k in range(0, runs, b):
                        store.snapshots.save_batch(todo[k:k + b])
                    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                    results.append({"stored": n, "batch": b, "runs": runs, "wall_ms": round(wall / runs * 1e3, 3),
                                    "cpu_ms": round(cpu / runs * 1e3, 3)})
            finally:
                store.close()
    return {"results": results, "load_average": [round(x, 2) for x in os.getloadavg()]}
