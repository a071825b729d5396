"""What the order runner makes of a captured frame: the perceived scene, and with it
the plan, is named after the order it serves."""

from __future__ import annotations

from service.domain.order import order_from_types
from service.domain.scene import load_scene
from service.execution.runner import OrderRunner
from tests.doubles.cell import scripted_cell
from tests.doubles.scenes import load_scenario


def test_the_perceived_scene_and_its_plan_are_named_after_the_order(planner, catalog):
    doc = load_scenario("exp2-uncertainty")
    cell = scripted_cell(load_scene(doc, catalog), ["delivered"])
    order = order_from_types(list(doc["order"]))
    done = OrderRunner(planner, cell, lambda: catalog).run(order)
    assert done.state == "completed"
    assert done.plan["scene"] == order.id
    assert order.id != doc["name"]
