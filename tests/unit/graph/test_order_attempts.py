"""An order, its attempt and the attempt's event are stored together or not at all;
orders read back carry their attempts as typed values from the Attempt nodes."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from service.domain.order import Attempt, Order, OrderItem
from service.errors import StoreError
from service.graph import GraphStore


def _attempt(n: int = 1, *, success: bool = True) -> Attempt:
    return Attempt(
        id=f"att-{n:012d}", item_index=0, object_id="apple-1", grasp_type="top", grasp_id="apple-1:top",
        world_model_id=None, stiffness="low", stiffness_value=0.2, finger_plan="initial", hand_yaw=0.3,
        opening=4.0, retry=None, plan_ms=12.5, object_xy=(0.05, -0.02), started_at=100.0 + n, target_id="apple-1",
        outcome="delivered" if success else "missed", success=success, damaged=False, detail="", duration_s=1.0,
        ended_at=101.0 + n,
    )


def _running() -> Order:
    return Order(id="ord-1", state="running", items=(OrderItem(0, "apple"),), created_at=1.0, updated_at=1.0)


def _delivered(order: Order, attempt: Attempt) -> Order:
    item = OrderItem(0, "apple", state="delivered", attempts=1, object_id="apple-1", grasp_type="top")
    return order.evolve(attempts=(*order.attempts, attempt), updated_at=2.0).with_item(item)


@pytest.fixture
def store(tmp_path):
    with GraphStore(tmp_path / "graph.kuzu") as s:
        yield s


def test_an_order_comes_back_with_its_attempt_and_the_attempt_event(store):
    order = store.orders.save(_running())
    attempt = _attempt()
    store.orders.save_attempt(_delivered(order, attempt), attempt)
    back = store.orders.get("ord-1")
    assert back.attempts == (attempt,)
    assert isinstance(back.attempts[0], Attempt) and back.attempts[0].object_xy == (0.05, -0.02)
    assert back.items[0].state == "delivered"
    [event] = store.orders.events("ord-1")
    assert (event["kind"], event["data"]) == ("attempt", attempt.to_dict())
    assert [o.attempts for o in store.orders.list()] == [(attempt,)]


@pytest.mark.slow
def test_a_failure_between_the_writes_leaves_neither_the_order_update_nor_the_attempt(store, monkeypatch):
    order = store.orders.save(_running())
    db = store.database
    exec_ = db.exec

    def failing(name, params=None):
        if name == "event_append":  # the order and the attempt node are written by now
            raise StoreError("disk full")
        return exec_(name, params)

    monkeypatch.setattr(db, "exec", failing)
    attempt = _attempt()
    with pytest.raises(StoreError, match="disk full"):
        store.orders.save_attempt(_delivered(order, attempt), attempt)
    monkeypatch.setattr(db, "exec", exec_)
    back = store.orders.get("ord-1")
    assert back.items[0].state == "pending" and back.attempts == ()
    assert store.orders.attempts("ord-1") == [] and store.orders.events("ord-1") == []
    rows = store.operator.run("MATCH (a:Attempt) RETURN count(a) AS n")["rows"]
    assert rows == [[0]]


_KILLED_BETWEEN_WRITES = textwrap.dedent("""
    import os, signal, sys
    from service.graph import GraphStore
    from tests.unit.graph.test_order_attempts import _attempt, _delivered, _running

    store = GraphStore(sys.argv[1])
    order = store.orders.save(_running())
    db = store.database
    exec_ = db.exec

    def killing(name, params=None):
        out = exec_(name, params)
        if name == "attempt_save":  # the order and the attempt node are written, not committed
            os.kill(os.getpid(), signal.SIGKILL)
        return out

    db.exec = killing
    attempt = _attempt()
    store.orders.save_attempt(_delivered(order, attempt), attempt)
""")


@pytest.mark.slow
def test_kill_9_between_the_writes_leaves_neither_after_a_restart(tmp_path):
    path = tmp_path / "graph.kuzu"
    proc = subprocess.run([sys.executable, "-c", _KILLED_BETWEEN_WRITES, str(path)], timeout=120)
    assert proc.returncode == -signal.SIGKILL
    with GraphStore(path) as store:
        back = store.orders.get("ord-1")
        assert back.state == "running" and back.items[0].state == "pending"
        assert back.attempts == () and store.orders.events("ord-1") == []
