"""The order queue (service.execution.service) on a scripted cell and an in-memory
store: cancelling a queued order, a running one and a finished one, each forced."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest

from service.domain.scene import load_scene
from service.errors import ConflictError, NotFoundError
from service.execution.service import OrderService
from tests.doubles.cell import scripted_cell
from tests.doubles.scenes import load_scenario
from tests.doubles.store import FakeStore


@pytest.fixture
def gated(planner, catalog):
    """An order service whose grasps wait for ``gate`` (set it to let one through)."""
    gate = threading.Event()
    cell = scripted_cell(load_scene(load_scenario("exp3-seed0"), catalog), ["delivered"], gate=gate)
    store = FakeStore()
    service = OrderService(SimpleNamespace(store=store, planner=planner, catalog=lambda: catalog), cell)
    service.start()
    yield service, cell, gate, store
    gate.set()
    service.stop()


def wait_until(predicate, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


@pytest.mark.slow
def test_a_queued_order_is_cancelled_at_once_and_never_runs(gated):
    service, cell, gate, store = gated
    first = service.submit([{"type": "apple", "quantity": 1}]).to_dict()
    wait_until(cell.picks.entered.is_set)  # the first order is in its first attempt
    queued = service.submit([{"type": "lemon", "quantity": 1}]).to_dict()
    assert service.get(queued["id"]).state == "queued"
    out = service.cancel(queued["id"])
    assert (out.state, out.reason, out.step) == ("cancelled", "cancelled by request", "done")
    assert store.orders.get(queued["id"]).state == "cancelled"
    gate.set()
    wait_until(lambda: service.is_finished(first["id"]))
    assert service.get(first["id"]).state == "completed"
    assert [c.object_id_hint.split("-")[0] for c in cell.picks.commands] == ["apple"]  # the lemon never ran
    after = store.orders.get(queued["id"]).to_dict()
    assert after["state"] == "cancelled" and [it["state"] for it in after["items"]] == ["pending"]
    assert [e["kind"] for e in store.orders.events(queued["id"])] == ["state", "state"]


def test_a_running_order_stops_after_its_current_attempt(gated):
    service, cell, gate, store = gated
    order = service.submit([{"type": "apple", "quantity": 2}]).to_dict()
    wait_until(cell.picks.entered.is_set)  # running, inside its first attempt
    out = service.cancel(order["id"])
    assert out.state == "running" and out.cancel_requested is True
    gate.set()
    wait_until(lambda: service.is_finished(order["id"]))
    final = store.orders.get(order["id"]).to_dict()
    assert (final["state"], final["reason"]) == ("cancelled", "cancelled by request")
    assert len(cell.picks.commands) == 1  # the attempt under way ended, no other began
    assert [it["state"] for it in final["items"]] == ["delivered", "pending"]
    kinds = [e["kind"] for e in store.orders.events(order["id"])]
    assert "cancel_requested" in kinds and kinds[-1] == "state"


def test_a_finished_or_unknown_order_cannot_be_cancelled(gated):
    service, cell, gate, store = gated
    gate.set()
    order = service.submit([{"type": "apple", "quantity": 1}]).to_dict()
    wait_until(lambda: service.is_finished(order["id"]))
    assert service.get(order["id"]).state == "completed"
    with pytest.raises(ConflictError, match=f"order {order['id']} is already completed"):
        service.cancel(order["id"])
    with pytest.raises(NotFoundError):
        service.cancel("ord-doesnotexist")
