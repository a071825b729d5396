"""Orders through the HTTP service (real ``graspstrat serve`` process): an order for
two items of exp3-seed0 delivered end-to-end, its server-sent events (replay, live,
resume with Last-Event-ID), listing, cancelling, errors and the order metrics."""

from __future__ import annotations

import threading
import time

import pytest

from tests.doubles.server import ServerProcess, read_sse, wait_order

pytestmark = pytest.mark.integration

TWO_ITEMS = {"items": [{"type": "apple", "quantity": 1}, {"type": "mango", "quantity": 1}]}


@pytest.fixture(scope="module")
def delivered(orders_server: ServerProcess) -> dict:
    """An order for two items of exp3-seed0, run to its end, with the events a client
    streamed live from the moment it was submitted."""
    with orders_server.client() as c:
        r = c.post("/api/orders", json=TWO_ITEMS)
        assert r.status_code == 201, r.text
        order = r.json()
        live: list[dict] = []

        def follow() -> None:
            with orders_server.client(timeout=120.0) as sc, sc.stream("GET", f"/api/orders/{order['id']}/events") as resp:
                assert resp.status_code == 200
                assert resp.headers["content-type"].startswith("text/event-stream")
                live.extend(read_sse(resp))

        t = threading.Thread(target=follow, daemon=True)
        t.start()
        final = wait_order(c, order["id"], timeout=120.0)
        t.join(30.0)
        assert not t.is_alive(), "the event stream did not end with the order"
    return {"submitted": order, "final": final, "live": live}


def test_submit_answers_queued_order(delivered: dict) -> None:
    o = delivered["submitted"]
    assert o["id"].startswith("ord-") and o["state"] == "queued"
    assert [(it["type"], it["state"]) for it in o["items"]] == [("apple", "pending"), ("mango", "pending")]


def test_two_items_of_exp3_delivered_end_to_end(delivered: dict) -> None:
    final = delivered["final"]
    assert final["state"] == "completed", final.get("reason")
    assert [it["state"] for it in final["items"]] == ["delivered", "delivered"]
    assert {it["type"] for it in final["items"]} == {"apple", "mango"}
    assert all(it["object_id"] for it in final["items"])
    successes = [a for a in final["attempts"] if a["success"]]
    assert len(successes) == 2 and all(a["world_model_id"] for a in successes)
    assert final["plan"] is not None and final["plan"]["ranked"]


def test_live_event_stream(delivered: dict) -> None:
    live, final = delivered["live"], delivered["final"]
    assert live[-1]["event"] == "end" and live[-1]["data"] == {"order_id": final["id"], "state": final["state"]}
    events = live[:-1]
    seqs = [int(e["id"]) for e in events]
    assert seqs == list(range(1, len(seqs) + 1))
    assert all(e["event"] == e["data"]["kind"] and int(e["id"]) == e["data"]["seq"] for e in events)
    kinds = [e["event"] for e in events]
    assert {"state", "step", "plan", "attempt", "item"} <= set(kinds)
    states = [e["data"]["data"]["state"] for e in events if e["event"] == "state"]
    assert states[0] == "queued" and states[-1] == final["state"] and "running" in states
    last_item_state = {}
    for e in events:
        if e["event"] == "item":
            last_item_state[e["data"]["data"]["index"]] = e["data"]["data"]["state"]
    assert last_item_state == {it["index"]: it["state"] for it in final["items"]}
    attempts = [e["data"]["data"] for e in events if e["event"] == "attempt"]
    assert [a["id"] for a in attempts] == [a["id"] for a in final["attempts"]]


def test_late_client_gets_replay_and_resumes(orders_server: ServerProcess, delivered: dict) -> None:
    oid = delivered["submitted"]["id"]
    with orders_server.client() as c:
        with c.stream("GET", f"/api/orders/{oid}/events") as r:
            replay = list(read_sse(r))
        assert [e["id"] for e in replay[:-1]] == [e["id"] for e in delivered["live"][:-1]]
        assert replay[-1]["event"] == "end"
        k = len(replay) // 2
        with c.stream("GET", f"/api/orders/{oid}/events", headers={"Last-Event-ID": str(k)}) as r:
            resumed = list(read_sse(r))
        assert [int(e["id"]) for e in resumed[:-1]] == list(range(k + 1, len(replay)))
        with c.stream("GET", f"/api/orders/{oid}/events", params={"after": len(replay)}) as r:
            assert [e["event"] for e in read_sse(r)] == ["end"]
        assert c.get(f"/api/orders/{oid}/events", headers={"Last-Event-ID": "x"}).status_code == 422
        assert c.get("/api/orders/ord-doesnotexist/events").status_code == 404


def test_list_get_and_filter(orders_server: ServerProcess, delivered: dict) -> None:
    oid = delivered["submitted"]["id"]
    with orders_server.client() as c:
        listed = c.get("/api/orders").json()
        assert listed["count"] == len(listed["data"]) >= 1
        assert oid in {o["id"] for o in listed["data"]}
        state = delivered["final"]["state"]
        done = c.get("/api/orders", params={"state": [state, "cancelled"]}).json()["data"]
        assert oid in {o["id"] for o in done} and all(o["state"] in (state, "cancelled") for o in done)
        assert oid not in {o["id"] for o in c.get("/api/orders", params={"state": "queued"}).json()["data"]}
        assert c.get("/api/orders", params={"state": "lost"}).json()["field"] == "state[0]"
        assert c.get("/api/orders", params={"limit": 0}).json()["field"] == "limit"
        assert c.get(f"/api/orders/{oid}").json()["id"] == oid
        assert c.get("/api/orders/ord-doesnotexist").status_code == 404
        bad = c.get("/api/orders/bad id!")  # not an order id at all: refused before any look-up
        assert bad.status_code == 422 and bad.json()["field"] == "order_id", bad.text


def test_cancel(orders_server: ServerProcess, delivered: dict) -> None:
    with orders_server.client() as c:
        assert c.post(f"/api/orders/{delivered['submitted']['id']}/cancel", json={}).status_code == 409
        assert c.post("/api/orders/ord-doesnotexist/cancel", json={}).status_code == 404
        a = c.post("/api/orders", json={"items": [{"type": "apple", "quantity": 2}, {"type": "lemon", "quantity": 2}]}).json()
        b = c.post("/api/orders", json={"items": [{"type": "lemon", "quantity": 1}]}).json()
        r = c.post(f"/api/orders/{b['id']}/cancel", json={})  # queued behind a: cancelled at once
        assert r.status_code == 200, r.text
        assert r.json()["state"] == "cancelled"
        # a is running (the queue has nothing else): the cancel is a request, honoured
        # before a's next attempt (the queue semantics are forced in test_order_service.py)
        deadline = time.monotonic() + 60.0
        while c.get(f"/api/orders/{a['id']}").json()["state"] != "running":
            assert time.monotonic() < deadline, "order a never started"
            time.sleep(0.02)
        r = c.post(f"/api/orders/{a['id']}/cancel", json={})
        assert r.status_code == 200, r.text
        assert r.json()["cancel_requested"] is True
        final_a = wait_order(c, a["id"], timeout=120.0)
        assert (final_a["state"], final_a["reason"]) == ("cancelled", "cancelled by request")
        # at most the attempt under way when the cancel came was finished, then no other began
        assert len(final_a["attempts"]) <= len(r.json()["attempts"]) + 1
        assert any(it["state"] == "pending" for it in final_a["items"])
        assert wait_order(c, b["id"])["state"] == "cancelled"
        assert all(it["state"] == "pending" for it in c.get(f"/api/orders/{b['id']}").json()["items"])


def test_order_metrics(orders_server: ServerProcess, delivered: dict) -> None:
    with orders_server.client() as c:
        text = c.get("/metrics").text
    values = {}
    for line in text.splitlines():
        if line.startswith(("graspstrat_orders{", "graspstrat_grasp_attempts{")):
            k, v = line.rsplit(" ", 1)
            values[k] = float(v)
    assert values[f'graspstrat_orders{{state="{delivered["final"]["state"]}"}}'] >= 1
    assert sum(v for k, v in values.items() if k.startswith("graspstrat_grasp_attempts")) >= len(delivered["final"]["attempts"])
    for a in delivered["final"]["attempts"]:
        assert values[f'graspstrat_grasp_attempts{{result="{a["outcome"]}"}}'] >= 1
