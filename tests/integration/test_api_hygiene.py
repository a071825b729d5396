"""HTTP hygiene against a real ``graspstrat serve``: the Host check, JSON on every
POST (bodyless cancel included), a bounded ``Last-Event-ID``, and the loopback rule in
the app factory (``uvicorn --factory`` cannot skip it)."""

from __future__ import annotations

import os
import subprocess
import sys

import httpx
import pytest

from tests.doubles.server import ServerProcess

pytestmark = pytest.mark.integration


def test_a_foreign_host_is_refused(orders_server: ServerProcess) -> None:
    # What a DNS-rebinding page sends: the attacker's name with the service's address.
    r = httpx.get(f"{orders_server.base_url}/api/health", headers={"host": "evil.example:8000"})
    assert r.status_code == 400
    assert r.json()["field"] == "host"
    r = httpx.post(f"{orders_server.base_url}/api/query", json={"cypher": "RETURN 1"}, headers={"host": "evil.example"})
    assert r.status_code == 400
    for host in ("127.0.0.1", f"127.0.0.1:{orders_server.port}", f"localhost:{orders_server.port}"):
        assert httpx.get(f"{orders_server.base_url}/api/health", headers={"host": host}).status_code == 200


def test_a_bodyless_post_must_still_be_json(orders_server: ServerProcess) -> None:
    with orders_server.client() as c:
        oid = c.post("/api/orders", json={"items": [{"type": "lemon", "quantity": 1}]}).json()["id"]
        for headers in ({}, {"content-type": "text/plain"}, {"content-type": "application/x-www-form-urlencoded"}):
            r = c.post(f"/api/orders/{oid}/cancel", headers=headers)
            assert r.status_code == 415, (headers, r.text)
        r = c.post(f"/api/orders/{oid}/cancel", json={})
        assert r.status_code in (200, 409), r.text


@pytest.mark.parametrize("value", ["9223372036854775808", "-1", str(2**53 + 1)])
def test_last_event_id_is_bounded(orders_server: ServerProcess, value: str) -> None:
    with orders_server.client() as c:
        oid = c.post("/api/orders", json={"items": [{"type": "lemon", "quantity": 1}]}).json()["id"]
        r = c.get(f"/api/orders/{oid}/events", headers={"last-event-id": value})
        assert r.status_code == 422, r.text
        assert r.json()["field"] == "last-event-id"


def test_the_app_factory_refuses_a_public_address_without_a_token(tmp_path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GRASPSTRAT_")}
    env.update(GRASPSTRAT_HOST="0.0.0.0", GRASPSTRAT_DATA_DIR=str(tmp_path / "data"))
    proc = subprocess.run(
        [sys.executable, "-m", "uvicorn", "--factory", "service.api.app:app_from_environment",
         "--host", "127.0.0.1", "--port", "0"],
        env=env, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode != 0
    assert "without a token" in proc.stderr
    assert not (tmp_path / "data").exists()


@pytest.mark.parametrize(
    "path,methods",
    [("/api/catalog/apple", {"GET", "PUT", "DELETE", "OPTIONS"}),
     ("/api/catalog", {"GET", "POST", "OPTIONS"}),
     ("/api/orders/ord-x/cancel", {"POST", "OPTIONS"})],
)
def test_options_and_405_name_every_method_of_the_path(orders_server: ServerProcess, path: str, methods: set) -> None:
    with orders_server.client() as c:
        r = c.options(path)
        assert r.status_code == 204
        assert {m.strip() for m in r.headers["allow"].split(",")} == methods
        r = c.patch(path, json={})
        assert r.status_code == 405
        assert {m.strip() for m in r.headers["allow"].split(",")} == methods
        assert r.headers["content-type"] == "application/problem+json"


def test_errors_are_problem_documents_with_full_field_paths(orders_server: ServerProcess) -> None:
    from tests.doubles.scenes import load_scenario

    scene = load_scenario("exp3-seed0")
    scene["bin"] = {**scene["bin"], "inner_size": [-0.54, 0.37, 0.18]}
    with orders_server.client() as c:
        r = c.post("/api/plan", json={"scene": scene})
        assert r.status_code == 422
        assert r.headers["content-type"] == "application/problem+json"
        body = r.json()
        assert body["status"] == 422 and body["title"] == "Unprocessable Content" and body["type"] == "about:blank"
        assert body["field"].startswith("scene.bin"), body
        r = c.get("/api/orders/ord-nope")
        assert r.status_code == 404 and r.json()["status"] == 404
        r = c.get("/no-such-page", headers={"accept": "text/html"})
        assert r.status_code == 404 and r.headers["content-type"].startswith("text/html")
        assert "Page not found" in r.text
        spec = c.get("/openapi.json").json()
        assert {"400", "404", "409", "422"} <= set(spec["paths"]["/api/catalog/{type}"]["delete"]["responses"])
        assert "429" in spec["paths"]["/api/orders"]["post"]["responses"]
