"""Dependencies of the routes: the service context and the parts it holds.

The context is built once by the app's lifespan from the parts that
:func:`service.bootstrap.open_service` opened (the Kùzu database is opened once per
directory) and put on ``app.state.context``; before that (and after shutdown) every
route that needs it answers 503. Routes ask for the part they use through the typed
aliases below (``store: StoreDep``); a test replaces a part with
``app.dependency_overrides[get_store] = ...``. The getters only read attributes, so
they are coroutines: FastAPI runs them on the event loop instead of handing each to
its thread pool.
"""

from __future__ import annotations

import operator
import threading
import time
from dataclasses import dataclass, field
from typing import Annotated

import anyio
from fastapi import Depends, HTTPException, Request

from service.api.caches import LastValue
from service.api.metrics import ServiceMetrics
from service.api.plan_pool import PlanPool
from service.bootstrap import Runtime, ServiceParts
from service.capability.jobs import MapJobs
from service.config import Settings
from service.execution.cell import Cell
from service.execution.service import OrderService
from service.graph.store import GraphStore
from service.pipeline import Planner

#: Event streams that may wait for new events at the same time.
MAX_STREAM_WAITERS = 64


@dataclass(frozen=True)
class FramePngs:
    """The PNGs of the latest camera frame, encoded once per frame and kind."""

    camera: LastValue[object, bytes] = field(default_factory=lambda: LastValue(operator.is_))
    depth: LastValue[object, bytes] = field(default_factory=lambda: LastValue(operator.is_))

    def clear(self) -> None:
        self.camera.clear()
        self.depth.clear()


@dataclass(frozen=True)
class ServiceContext:
    """Long-lived parts of the running service.

    Attributes:
        parts: runtime (settings, store, capability maps, planner), cell, order service.
        metrics: the Prometheus metrics of the app.
        stream_limiter: bounds the event streams waiting for new events at once.
        pngs: the latest frame's PNGs; cleared when the scene changes.
        capability_grids: the capability grid of the cell's bin (``GET /api/cell/capability``).
        started_at: wall-clock start time (s since the epoch).
        closing: set when the service shuts down (event streams end).
        plans: the processes that plan scene documents (None: plans run in the server).
    """

    parts: ServiceParts
    metrics: ServiceMetrics
    stream_limiter: anyio.CapacityLimiter = field(default_factory=lambda: anyio.CapacityLimiter(MAX_STREAM_WAITERS))
    pngs: FramePngs = field(default_factory=FramePngs)
    capability_grids: LastValue[tuple, dict] = field(default_factory=LastValue)
    started_at: float = field(default_factory=time.time)
    closing: threading.Event = field(default_factory=threading.Event)
    plans: PlanPool | None = None

    @property
    def settings(self) -> Settings:
        return self.parts.settings

    @property
    def runtime(self) -> Runtime:
        return self.parts.runtime

    @property
    def orders(self) -> OrderService:
        return self.parts.orders

    @property
    def cell(self) -> Cell:
        return self.parts.cell

    @property
    def store(self) -> GraphStore:
        return self.parts.runtime.store


async def get_context(request: Request) -> ServiceContext:
    ctx = getattr(request.app.state, "context", None)
    if ctx is None:
        raise HTTPException(status_code=503, detail="the service is starting")
    return ctx


Ctx = Annotated[ServiceContext, Depends(get_context)]


async def get_settings(ctx: Ctx) -> Settings:
    return ctx.settings


async def get_runtime(ctx: Ctx) -> Runtime:
    return ctx.runtime


async def get_store(ctx: Ctx) -> GraphStore:
    return ctx.store


async def get_planner(ctx: Ctx) -> Planner:
    return ctx.runtime.planner


async def get_orders(ctx: Ctx) -> OrderService:
    return ctx.orders


async def get_cell(ctx: Ctx) -> Cell:
    return ctx.cell


async def get_metrics(ctx: Ctx) -> ServiceMetrics:
    return ctx.metrics


async def get_map_jobs(ctx: Ctx) -> MapJobs:
    return ctx.parts.map_jobs


async def get_plans(ctx: Ctx) -> PlanPool | None:
    return ctx.plans if ctx.plans is not None and ctx.plans.ready else None


SettingsDep = Annotated[Settings, Depends(get_settings)]
RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
StoreDep = Annotated[GraphStore, Depends(get_store)]
PlannerDep = Annotated[Planner, Depends(get_planner)]
OrdersDep = Annotated[OrderService, Depends(get_orders)]
CellDep = Annotated[Cell, Depends(get_cell)]
MetricsDep = Annotated[ServiceMetrics, Depends(get_metrics)]
MapJobsDep = Annotated[MapJobs, Depends(get_map_jobs)]
PlansDep = Annotated[PlanPool | None, Depends(get_plans)]
