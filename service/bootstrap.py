"""The long-lived parts of the application, built once, in one place.

:func:`open_runtime` opens what every entry point needs: the graph store under the
data directory (catalog seeded on first use), the capability map library and its
resolver, and the planner. :func:`open_service` adds what the web service runs on:
the cell (simulated backend by default) and the order service. The CLI commands and
the web app's lifespan call these with the :class:`~service.config.Settings` they
validated at start, and hand the parts down; nothing below reads settings or keeps
module-level state.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from dataclasses import dataclass, field

from service.capability import CapabilityMaps, CapabilityResolver
from service.capability.jobs import MapJobs
from service.config import Settings
from service.domain.catalog import CatalogEntry, load_default_catalog
from service.domain.hand import DEFAULT_HAND, HandModel
from service.errors import ValidationError
from service.execution.cell import Cell, check_adapter_names, open_cell
from service.execution.runner import RunnerConfig
from service.execution.service import OrderService
from service.graph.store import GraphStore, database_path
from service.pipeline import Planner
from service.planning.config import DEFAULT_CONFIG, PlannerConfig

log = logging.getLogger("graspstrat.service")

#: File of the simulated cell's saved state inside the data directory.
SIM_STATE_FILE = "sim_world.json"


@dataclass(frozen=True)
class Runtime:
    """Store, capability maps and planner of one process.

    Attributes:
        settings: the validated settings the parts were built from.
        store: the graph store, :func:`~service.graph.database_path` of ``settings.data_dir``.
        maps: the capability map library (cache ``settings.capability_cache_dir()``).
        capability: the map covering a bin, from ``maps`` (the planner's ``capability_for``).
        planner: the planner.
    """

    settings: Settings
    store: GraphStore
    maps: CapabilityMaps
    capability: CapabilityResolver
    planner: Planner

    def catalog(self) -> dict[str, CatalogEntry]:
        return self.store.catalog.all()

    def close(self) -> None:
        self.store.close()

    def __enter__(self) -> Runtime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def capability_maps(settings: Settings, *, progress: bool = True) -> CapabilityMaps:
    """The capability map library of the settings (maps cached in the settings' cache dir)."""
    return CapabilityMaps(
        settings.capability_cache_dir(), progress=progress, max_cache_bytes=settings.capability_cache_mb * 1024 * 1024
    )


def open_runtime(
    settings: Settings,
    *,
    hand: HandModel = DEFAULT_HAND,
    config: PlannerConfig = DEFAULT_CONFIG,
) -> Runtime:
    """Open the graph store under ``settings.data_dir`` (created when missing), seed the
    catalog on first use, and build the capability maps and the planner."""
    root = settings.data_dir
    root.mkdir(parents=True, exist_ok=True)
    store = GraphStore(database_path(root), retention=settings.retention)
    store.operator.configure(
        workers=settings.query_workers, memory_mb=settings.query_memory_mb, max_bytes=settings.query_max_bytes,
        max_staleness_s=settings.query_max_staleness_s,
    )
    try:
        store.catalog.seed(load_default_catalog().values())
    except BaseException:
        store.close()
        raise
    maps = capability_maps(settings)
    capability = CapabilityResolver(maps)
    planner = Planner(capability_for=capability, hand=hand, config=config, store=store)
    return Runtime(settings=settings, store=store, maps=maps, capability=capability, planner=planner)


def check_adapters(settings: Settings) -> None:
    """Raise :class:`~service.errors.ValidationError` (field ``<kind>_adapter``) for an adapter name not registered."""
    check_adapter_names(settings.adapter_names())


def build_cell(settings: Settings, runtime: Runtime) -> Cell:
    """The cell the adapter settings choose (:func:`service.execution.cell.open_cell`):
    the simulated backend with ``sim_scene`` as ground truth (restored from the data
    directory when a previous run saved it), or the registered hardware adapters with
    ``sim_scene`` as the station's layout.

    Raises:
        ValidationError: the scene (or the saved state) does not validate against the
            catalog; see :func:`build_cell_or_empty`.
    """
    doc = json.loads(settings.sim_scene_path().read_text())
    return open_cell(settings.data_dir, doc, runtime.catalog(), seed=settings.sim_seed, adapters=settings.adapter_names(),
                     camera_model=settings.sim_camera)


def build_cell_or_empty(settings: Settings, runtime: Runtime) -> tuple[Cell, tuple[str, ...]]:
    """:func:`build_cell`, or, when the saved or configured cell no longer validates
    (e.g. a catalog type its objects use was changed), the same bin without objects and
    the reasons why: the service then starts degraded instead of not at all. The saved
    state that failed is kept beside, as ``sim_world.invalid-<time>.json``."""
    try:
        return build_cell(settings, runtime), ()
    except ValidationError as error:
        exc = error
    state = settings.data_dir / SIM_STATE_FILE
    kept = None
    if state.is_file():
        kept = state.with_name(f"sim_world.invalid-{int(time.time())}.json")
        shutil.copyfile(state, kept)
    doc = json.loads(settings.sim_scene_path().read_text())
    doc["objects"] = []
    cell = open_cell(settings.data_dir, doc, runtime.catalog(), seed=settings.sim_seed, adapters=settings.adapter_names())
    if (cell.scene_doc or {}).get("objects"):
        problem = f"the configured scene {settings.sim_scene!r} does not validate against the catalog ({exc}); the saved cell was restored"
        if kept is not None:
            kept.unlink()
    else:
        problem = f"the cell does not validate against the catalog ({exc}); it starts with an empty bin"
        if kept is not None:
            problem += f"; the saved cell is kept in {kept.name}"
    log.error("starting degraded: %s", problem)
    return cell, (problem,)


@dataclass(frozen=True)
class ServiceParts:
    """Everything the web service runs on (see :func:`open_service`)."""

    runtime: Runtime
    cell: Cell
    orders: OrderService
    #: Background builds of capability maps for bins no map covers.
    map_jobs: MapJobs
    #: Why the service runs degraded (empty when it does not).
    problems: tuple[str, ...] = field(default=())

    @property
    def settings(self) -> Settings:
        return self.runtime.settings

    def close(self) -> None:
        """Stop the order service, close the cell and the store (each even if another fails)."""
        try:
            self.map_jobs.close()
            self.orders.stop(timeout=1.0)  # an attempt cut short is recovered at the next start; the rest of the shutdown fits in 5 s
        finally:
            try:
                self.cell.close()
            finally:
                self.runtime.close()


def open_service(settings: Settings) -> ServiceParts:
    """Open the runtime, the cell and the order service (blocking; called once at start).

    The order service is built but not started.
    """
    check_adapters(settings)
    runtime = open_runtime(settings)
    try:
        runtime.store.operator.start()
        cell, problems = build_cell_or_empty(settings, runtime)
        try:
            orders = OrderService(
                runtime, cell, config=RunnerConfig(max_attempts=settings.max_attempts),
                max_queued=settings.max_queued_orders,
            )
        except BaseException:
            cell.close()
            raise
    except BaseException:
        runtime.close()
        raise
    jobs = MapJobs(runtime.maps, runtime.capability)
    return ServiceParts(runtime=runtime, cell=cell, orders=orders, map_jobs=jobs, problems=problems)
