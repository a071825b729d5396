"""Dependencies of the routes: the service context built by the app's lifespan.

The context is made once per process (the Kùzu database is opened once per
directory) and reached by routes through :func:`get_context`, so a test can put a
different one on ``app.state.context``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request

from service.api.metrics import ServiceMetrics
from service.config import Settings


@dataclass
class ServiceContext:
    """Long-lived parts of the running service.

    Attributes:
        settings: the validated settings.
        runtime: :class:`service.runtime.Runtime` (store, planner, catalog).
        orders: :class:`service.execution.service.OrderService` (queue, cell).
        cell: the :class:`service.execution.cell.Cell` the orders run on.
        metrics: the Prometheus metrics.
        closing: set when the service shuts down (event streams end).
    """

    settings: Settings
    runtime: Any
    orders: Any
    cell: Any
    metrics: ServiceMetrics
    started_at: float = field(default_factory=time.time)
    closing: threading.Event = field(default_factory=threading.Event)
    extras: dict = field(default_factory=dict)

    @property
    def store(self) -> Any:
        return self.runtime.store


def get_context(request: Request) -> ServiceContext:
    ctx = getattr(request.app.state, "context", None)
    if ctx is None:
        raise HTTPException(status_code=503, detail="the service is starting")
    return ctx


Ctx = Annotated[ServiceContext, Depends(get_context)]
