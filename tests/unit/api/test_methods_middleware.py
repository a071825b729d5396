"""The method check in front of the routes: 405 with every method the path takes,
OPTIONS with the same ``Allow``, and a bounded memory of the verdicts."""

from __future__ import annotations

import asyncio

from starlette.routing import Route, Router

from service.api.middleware import MethodsMiddleware


async def _ok(scope, receive, send) -> None:
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"ok", "more_body": False})


def _router() -> Router:
    async def endpoint(request):  # pragma: no cover - the app below answers instead
        raise AssertionError

    return Router(routes=[Route("/items/{id}", endpoint, methods=["GET"]),
                          Route("/items/{id}", endpoint, methods=["DELETE"])])


def _call(mw: MethodsMiddleware, method: str, path: str) -> tuple[int, dict[bytes, bytes]]:
    sent: list[dict] = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "method": method, "path": path, "root_path": "", "query_string": b"", "headers": []}
    asyncio.run(mw(scope, receive, send))
    return sent[0]["status"], dict(sent[0]["headers"])


def test_a_method_the_path_takes_passes_and_others_are_refused_with_every_allowed_method() -> None:
    mw = MethodsMiddleware(_ok, _router())
    assert _call(mw, "GET", "/items/1")[0] == 200
    assert _call(mw, "DELETE", "/items/1")[0] == 200
    status, headers = _call(mw, "PUT", "/items/1")
    assert status == 405 and headers[b"allow"] == b"DELETE, GET, HEAD, OPTIONS"
    status, headers = _call(mw, "OPTIONS", "/items/1")
    assert status == 204 and headers[b"allow"] == b"DELETE, GET, HEAD, OPTIONS"
    assert _call(mw, "GET", "/nothing")[0] == 200  # no route: the app answers (its 404)


def test_the_verdicts_remembered_are_bounded_and_stay_right() -> None:
    mw = MethodsMiddleware(_ok, _router())
    mw.CACHE_SIZE = 8
    for i in range(50):
        assert _call(mw, "GET", f"/items/{i}")[0] == 200
        assert _call(mw, "PUT", f"/items/{i}")[0] == 405
    assert len(mw._taken) <= 8
    assert _call(mw, "PUT", "/items/49")[0] == 405 and _call(mw, "GET", "/items/0")[0] == 200
