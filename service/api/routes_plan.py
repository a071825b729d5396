"""``POST /api/plan``: one planning iteration, answered with the plan of scene-format.md.

With ``scene`` the document is validated and planned as given (a depth image is
rendered from it for the finger position planner). Without it the cell is captured
and perceived through its camera and what was seen is planned (listed under
``perceived``); that needs the cell, so it is refused with 409 while an order runs.
Either way the world model is stored as a snapshot in the graph (a mutation: the
bearer token applies), and a refused request stores nothing. A scene is planned in
one of the server's planning processes (:mod:`service.api.plan_pool`) once they have
started, so that planning clients do not slow the other requests; its snapshot is then
written behind the answer, and reading the world model it names waits for the write.
"""

from __future__ import annotations

import time
from typing import Annotated, Any

import pydantic_core
from fastapi import APIRouter, Path, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from service.api.deps import MapJobsDep, MetricsDep, OrdersDep, PlansDep, RuntimeDep
from service.api.plan_pool import MapNeeded
from service.api.schemas import ERROR_RESPONSES, MapJob, MapJobAccepted, PlanIn, PlanOut
from service.api.strict_json import StrictJSONRoute
from service.bootstrap import Runtime
from service.capability.jobs import MapJobs
from service.domain.scene import load_scene
from service.execution.service import OrderService
from service.errors import ConflictError, SceneError, ValidationError

router = APIRouter(prefix="/api", tags=["planning"], route_class=StrictJSONRoute, responses=ERROR_RESPONSES)


@router.post(
    "/plan", response_model=PlanOut, summary="Plan one iteration",
    responses={202: {"model": MapJobAccepted, "description": "a capability map is being built; follow the job"}},
)
async def plan(
    runtime: RuntimeDep, orders: OrdersDep, metrics: MetricsDep, jobs: MapJobsDep, plans: PlansDep,
    body: PlanIn,
) -> Any:
    """The body is JSON, ``{}`` to perceive and plan the cell as it is. A scene whose bin
    no capability map covers yet answers 202 with a job that builds the map (422 when
    the bin is too large for one); plan again once the job is ``done``."""
    catalog = runtime.catalog()
    if body.order is not None:
        for i, t in enumerate(body.order):
            if t not in catalog:
                raise ValidationError(f"order[{i}]", f"unknown type {t!r}")
    if body.scene is None and orders.busy():
        raise ConflictError("the cell is busy with an order; give a scene to plan it instead")
    order = list(body.order) if body.order is not None else None
    t0 = time.perf_counter()
    if body.scene is not None and plans is not None:
        try:  # scene validation, the map check and planning run in a planning process
            result = await plans.plan_async(body.scene, catalog, order, body.ranking)
        except SceneError as exc:
            raise _in_scene(exc) from None
        if isinstance(result, MapNeeded):
            return _map_job(jobs, result.T_robot_bin, result.inner_size)
    else:
        here = await run_in_threadpool(_plan_here, runtime, orders, jobs, body, catalog, order)
        if isinstance(here, JSONResponse):
            return here
        result, planning_s = here
        t0 = time.perf_counter() - planning_s
    total = time.perf_counter() - t0
    metrics.observe_plan(total, result.get("timing_ms"))
    parts = ", ".join(f"{k};dur={float(v):.3f}" for k, v in (result.get("timing_ms") or {}).items())
    timing = f"total;dur={total * 1e3:.3f}" + (f", {parts}" if parts else "")
    return _plan_answer(result, timing)


def _plan_answer(result: dict[str, Any], timing: str) -> Response:
    """The plan as JSON. A plan is built by the planner in the shape of ``PlanOut`` (a
    test holds it to the model), so it is encoded directly rather than validated
    again, with a non-finite number written as null as the model writes it."""
    content = pydantic_core.to_json(result, inf_nan_mode="null")
    return Response(content, media_type="application/json", headers={"Server-Timing": timing})


def _plan_here(
    runtime: Runtime, orders: OrderService, jobs: MapJobs, body: PlanIn, catalog: dict, order: list[str] | None
) -> tuple[dict[str, Any], float] | JSONResponse:
    """Plan in the server's own process (no planning processes yet, or the cell as it
    is): the plan and the seconds its planning took, or the 202 of a map job."""
    if body.scene is not None:
        try:
            scene = load_scene(body.scene, catalog)
        except SceneError as exc:
            raise _in_scene(exc) from None
        if not jobs.covered(scene.T_robot_bin, tuple(scene.inner_size)):
            return _map_job(jobs, scene.T_robot_bin, tuple(scene.inner_size))
    t0 = time.perf_counter()
    try:
        result = orders.plan(body.scene, order, body.ranking)
    except SceneError as exc:
        raise _in_scene(exc) from None
    return result, time.perf_counter() - t0


def _map_job(jobs: MapJobs, T_robot_bin: Any, inner_size: tuple[float, float, float]) -> JSONResponse:
    """202 with the job that builds the capability map of a bin (422 beyond its limit)."""
    job = jobs.submit(T_robot_bin, inner_size, field="scene.bin")
    where = f"/api/capability/jobs/{job['id']}"
    return JSONResponse(
        {"detail": "no capability map covers this bin yet; it is being built: follow the job and plan again",
         "job": job, "location": where},
        status_code=202, headers={"Location": where},
    )


def _in_scene(exc: SceneError) -> SceneError:
    """The error with its field's full path in this body (under ``scene``)."""
    return SceneError(f"scene.{exc.field}" if exc.field else "scene", exc.message)


JobId = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]


@router.get("/capability/jobs/{job_id}", response_model=MapJob, summary="A capability map build job")
def map_job(job_id: JobId, jobs: MapJobsDep) -> dict:
    """``state``: queued, running, done (plan again) or failed (``error``)."""
    return jobs.get(job_id)
