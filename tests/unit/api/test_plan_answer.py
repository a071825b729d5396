"""The body of ``POST /api/plan``: the plan encoded directly holds to the response
model ``PlanOut`` and reads back the same as the model's own encoding."""

from __future__ import annotations

import json
import math

import pytest

from service.api.routes_plan import _plan_answer
from service.api.schemas import PlanOut
from service.domain.scene import load_scene
from service.simulation import depth_view_of_scene
from tests.doubles.scenes import load_scenario

SCENES = ["exp1-top", "exp1-wall", "exp1-edge", "exp2-clutter", "exp2-uncertainty", "exp3-seed0"]

TIMING = "total;dur=1.000"


@pytest.mark.parametrize("name", SCENES)
def test_a_plan_answer_reads_back_as_the_response_model_writes_it(planner, catalog, name: str) -> None:
    scene = load_scene(load_scenario(name), catalog)
    plan = planner.plan(scene, depth=depth_view_of_scene(scene, planner.views))
    answer = _plan_answer(plan, TIMING)
    assert answer.media_type == "application/json" and answer.headers["server-timing"] == TIMING
    body = json.loads(answer.body)
    assert body == json.loads(PlanOut.model_validate(plan).model_dump_json())
    assert body["ranked"] and body["world_model_id"] == plan["world_model_id"]


def test_a_plan_with_a_non_finite_number_is_written_by_the_response_model() -> None:
    plan = {"plan_id": "p", "world_model_id": "w", "ranked": [], "rejected": [{"clearance": math.inf}],
            "timing_ms": {"world_model": 1.0}}
    body = json.loads(_plan_answer(plan, TIMING).body)
    assert body["rejected"] == [{"clearance": None}]
    assert body["timing_ms"] == {"world_model": 1.0}

