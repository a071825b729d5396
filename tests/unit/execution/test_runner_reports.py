"""What the order runner reports while it works: the perceived scene named after the
order, the order value handed to the recorder at every step, state change and attempt,
and the cell's last perception."""

from __future__ import annotations

import itertools

import service.execution.runner as runner_module
from service.domain.order import order_from_types
from service.domain.scene import load_scene
from service.execution.runner import OrderRunner, RunnerConfig
from tests.doubles.cell import scripted_cell
from tests.doubles.scenes import load_scenario


class OrderLog:
    """Keeps ``(what, kind, data, order)`` of every call of the recorder, in order."""

    def __init__(self) -> None:
        self.reports: list[tuple[str, str | None, dict | None, object]] = []

    def event(self, order, kind, data):
        self.reports.append(("event", kind, data, order))

    def attempt(self, order, attempt):
        self.reports.append(("attempt", None, attempt.to_dict(), order))

    def save(self, order):
        self.reports.append(("save", None, None, order))


class Clock:
    """A clock that moves one second each time it is read."""

    def __init__(self) -> None:
        self._t = itertools.count(1000.0)

    def time(self) -> float:
        return float(next(self._t))


def _run(planner, catalog, script, config=RunnerConfig()):
    doc = load_scenario("exp2-uncertainty")
    cell = scripted_cell(load_scene(doc, catalog), script)
    log = OrderLog()
    order = order_from_types(list(doc["order"]))
    done = OrderRunner(planner, cell, lambda: catalog, log, config).run(order)
    return doc, order, done, log, cell


def test_the_perceived_scene_and_its_plan_are_named_after_the_order(planner, catalog):
    doc, order, done, _, cell = _run(planner, catalog, ["delivered"])
    assert done.state == "completed"
    assert done.plan["scene"] == order.id
    assert order.id != doc["name"]
    # the cell keeps the last frame and what was perceived in it
    assert cell.last_frame is not None
    assert cell.last_perception is not None and cell.last_perception.scene.objects


def test_every_report_carries_the_step_and_a_state_change_a_newer_time(planner, catalog, monkeypatch):
    monkeypatch.setattr(runner_module, "time", Clock())
    _, order, done, log, _ = _run(planner, catalog, ["delivered"])
    orders = [o for *_, o in log.reports]
    # an order starts running in the step it was queued in, and is done when it ends
    assert (orders[0].state, orders[0].step) == ("running", order.step) and order.step == "queued"
    assert all(o.step != "done" for o in orders if o.state == "running")
    assert (done.state, done.step) == ("completed", "done") and orders[-1] == done
    # a step event's order is in that step
    steps = [(d["step"], o.step) for what, kind, d, o in log.reports if kind == "step"]
    assert [s for s, _ in steps][:4] == ["capture", "perceive", "plan", "execute"]
    assert all(s == at for s, at in steps)
    # time runs forward through the reports; the report of a new state is newer than all before it
    times = [o.updated_at for o in orders]
    assert all(b >= a for a, b in zip(times, times[1:]))
    changes = [i for i in range(1, len(orders)) if orders[i].state != orders[i - 1].state]
    assert changes and all(times[i] > times[i - 1] for i in changes)


def test_the_state_event_of_a_failed_order_gives_its_reason(planner, catalog):
    _, _, done, log, _ = _run(planner, catalog, ["missed"], RunnerConfig(max_attempts=1))
    assert (done.state, done.reason) == ("failed", "1 failed attempts")
    states = [d for what, kind, d, _ in log.reports if kind == "state"]
    assert states[0] == {"state": "running", "reason": None}
    assert states[-1] == {"state": "failed", "reason": "1 failed attempts"}

