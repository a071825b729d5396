"""Planning of scene documents in worker processes (``POST /api/plan`` with a scene).

A plan is CPU work in Python: in the server's own process, eight clients planning at
once hold the interpreter lock in turn, and every other request (``/api/health``, the
catalog, the order worker) waits behind them. :class:`PlanPool` runs the planning
step of a scene document in ``workers`` processes (spawned, so no Kùzu or thread
state is inherited): each has its own planner, with the capability maps of the data
directory's cache and no store. A worker validates the scene, checks that a
capability map covers its bin, plans, and returns the plan with the checked columns
of its world model (:func:`~service.graph.rows.world_model_rows`); the server hands
them to its graph store's writer (:meth:`~service.graph.snapshots.SnapshotStore.save_rows_later`)
and answers without waiting for the write, so the answer is the one that planning in
the process gives. The plan names its snapshot, whose id the store holds pending
until it lands: reading the world model, listing the snapshots, an operator query or
an attempt naming it wait for the write. ``timing_ms.store`` is the time the answer
waited for the store (accepting the snapshot).

The worker's planner ranks the grasps of the world model it built, which are the
records the store reads back for the same world model. A pool that broke (a worker
died) is replaced at the next request.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import threading
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from service.capability import CapabilityMaps, CapabilityResolver
from service.capability.jobs import map_at_hand
from service.capability.store import DEFAULT_TCP_OFFSET
from service.domain.grasp import GraspRecord
from service.domain.scene import load_scene
from service.domain.world import WorldModel
from service.errors import CapabilityMapError, CatalogError, SceneError, ValidationError
from service.graph.rows import WorldModelRows, world_model_rows
from service.graph.store import GraphStore
from service.pipeline import Planner
from service.simulation import depth_view_of_scene

log = logging.getLogger(__name__)


class KeptSnapshot:
    """A planner's snapshots that store nothing (as in a planning worker): they keep
    the last world model given, with the checked columns the graph store writes, and
    answer its grasp records (what the graph store reads back)."""

    def __init__(self) -> None:
        self.world_model: WorldModel | None = None
        self.rows: WorldModelRows | None = None

    def save(self, wm: WorldModel) -> None:
        self.rows = world_model_rows(wm, seq=0)
        self.world_model = wm

    def grasp_nodes(self, snapshot_id: str) -> list[GraspRecord]:
        assert self.world_model is not None and self.world_model.id == snapshot_id
        return [GraspRecord.from_node(g) for g in self.world_model.grasps]


class KeepingStore:
    """The store of a planner whose world models are kept, not stored (:class:`KeptSnapshot`)."""

    def __init__(self) -> None:
        self.snapshots = KeptSnapshot()


@dataclass(frozen=True)
class MapNeeded:
    """No capability map covers the scene's bin yet: ``T_robot_bin`` (4, 4), robot
    frame; ``inner_size`` (x, y, z) m. The server starts a job that builds it."""

    T_robot_bin: Any
    inner_size: tuple[float, float, float]


_planner: Planner | None = None
_maps: CapabilityMaps | None = None


def _init_worker(cache_dir: str | None, hand: Any, config: Any, tcp_offset: float) -> None:
    global _planner, _maps
    _maps = CapabilityMaps(None if cache_dir is None else Path(cache_dir), progress=False)
    resolver = CapabilityResolver(_maps, tcp_offset=tcp_offset)
    try:  # the first plan then does not build the map's look-up tables
        _maps.default().prepare()
    except CapabilityMapError:
        log.warning("no current default capability map in the package", exc_info=True)
    _planner = Planner(capability_for=resolver, hand=hand, config=config, store=KeepingStore())  # type: ignore[arg-type]


def _plan_in_worker(
    doc: Any, catalog: Mapping[str, Any], order: Sequence[str] | None, ranking: str
) -> tuple[str, Any]:
    """``("plan", (plan, the snapshot's columns))``, ``("map", MapNeeded)`` or ``("refused",
    (class name, field, message))`` for a scene that breaks the rules (the project's
    errors do not pickle)."""
    assert _planner is not None and _maps is not None, "the worker was not initialised"
    kept: KeptSnapshot = _planner.store.snapshots  # type: ignore[union-attr]
    kept.world_model, kept.rows = None, None
    try:
        scene = load_scene(doc, catalog)
        size = tuple(scene.inner_size)
        if not map_at_hand(_maps, _planner.capability_for.tcp_offset, scene.T_robot_bin, size):  # type: ignore[attr-defined]
            return "map", MapNeeded(scene.T_robot_bin, size)  # type: ignore[arg-type]
        view = depth_view_of_scene(scene, _planner.views)
        plan = _planner.plan(scene, order=order, ranking=ranking, depth=view)  # type: ignore[arg-type]
    except ValidationError as exc:
        return "refused", (type(exc).__name__, exc.field, exc.message)
    assert kept.rows is not None
    return "plan", (plan, kept.rows)


_REFUSALS: dict[str, type[ValidationError]] = {"SceneError": SceneError, "CatalogError": CatalogError}


class PlanPool:
    """Plans scene documents in ``workers`` processes and stores their world models.

    Args:
        planner: the server's planner (its hand, configuration and capability cache
            are the workers').
        store: where the world models are stored.
        cache_dir: the capability map cache the workers read.
        workers: number of processes (>= 1).
    """

    def __init__(self, planner: Planner, store: GraphStore, cache_dir: Path | None, workers: int) -> None:
        if workers < 1:
            raise ValueError("workers must be >= 1")
        self.workers = int(workers)
        self._store = store
        tcp = getattr(planner.capability_for, "tcp_offset", DEFAULT_TCP_OFFSET)
        self._initargs = (None if cache_dir is None else str(cache_dir), planner.hand, planner.config, tcp)
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._ready = threading.Event()

    @property
    def ready(self) -> bool:
        """True once the workers have started (:meth:`warm_up`); until then the server
        plans in its own process."""
        return self._ready.is_set()

    def _executor(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_init_worker, initargs=self._initargs,
                )
            return self._pool

    def warm_up(self) -> None:
        """Start every worker (a worker's start takes seconds) and mark the pool ready."""
        try:
            pool = self._executor()
            for f in [pool.submit(time.sleep, 0.2) for _ in range(self.workers)]:
                f.result()
        except Exception:  # noqa: BLE001 - the server plans in its own process instead
            log.warning("the planning workers did not start", exc_info=True)
            return
        self._ready.set()

    def plan(
        self, doc: Any, catalog: Mapping[str, Any], order: Sequence[str] | None, ranking: str
    ) -> dict[str, Any] | MapNeeded:
        """The plan of a scene document (as :func:`service.simulation.plan_scene_document`),
        its world model accepted for storing as a snapshot (written behind the
        answer, see the module docstring); :class:`MapNeeded` when no capability map
        covers the bin yet (nothing is stored). Raises ``SceneError`` (or the
        ``ValidationError`` planning raised) for a scene that breaks the rules."""
        pool, future = self._submit(doc, catalog, order, ranking)
        return self._finish(pool, future)

    async def plan_async(
        self, doc: Any, catalog: Mapping[str, Any], order: Sequence[str] | None, ranking: str
    ) -> dict[str, Any] | MapNeeded:
        """:meth:`plan`, awaited on the event loop: no thread waits for the worker, and
        the snapshot is accepted on the loop unless the writer is behind (then in a
        thread, which waits for room)."""
        pool, future = self._submit(doc, catalog, order, ranking)
        try:
            await asyncio.wrap_future(future)
        except BrokenProcessPool:
            pass  # _finish replaces the pool and raises it again
        snapshots = self._store.snapshots
        if snapshots.pending.has_room(snapshots.max_pending):
            return self._finish(pool, future)
        return await asyncio.to_thread(self._finish, pool, future)

    def _submit(
        self, doc: Any, catalog: Mapping[str, Any], order: Sequence[str] | None, ranking: str
    ) -> tuple[ProcessPoolExecutor, Future]:
        pool = self._executor()
        return pool, pool.submit(_plan_in_worker, doc, dict(catalog), order, ranking)

    def _finish(self, pool: ProcessPoolExecutor, future: Future) -> dict[str, Any] | MapNeeded:
        """The answer of a worker's :func:`_plan_in_worker`: the plan with its snapshot
        accepted for writing, the map needed, or the refusal raised."""
        try:
            kind, value = future.result()
        except BrokenProcessPool:
            log.warning("a planning worker died; the pool is started again")
            with self._lock:
                if self._pool is pool:
                    self._pool = None
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        if kind == "refused":
            name, field, message = value
            raise _REFUSALS.get(name, ValidationError)(field, message)
        if kind == "map":
            return value
        plan, rows = value
        t0 = time.perf_counter()
        self._store.snapshots.save_rows_later(rows)
        plan.setdefault("timing_ms", {})["store"] = round((time.perf_counter() - t0) * 1e3, 3)
        return plan

    def close(self) -> None:
        """Stop the workers now: a plan still running is abandoned (the server is
        stopping), so that closing never waits for one."""
        self._ready.clear()
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()
        deadline = time.monotonic() + 1.0
        for proc in processes:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
