"""ASGI middleware: request metrics, host check, bearer-token check, JSON content
type, request body size limit.

Order, outermost first: :class:`MetricsMiddleware` (times every request, adds
``X-Content-Type-Options: nosniff``), :class:`HostMiddleware` (400 for a ``Host`` not
allowed: DNS rebinding cannot reach a loopback service), :class:`MethodsMiddleware`
(``OPTIONS`` and 405 with the ``Allow`` of every route of the path), :class:`TokenMiddleware`
(401 before the body is read), :class:`JSONOnlyMiddleware` (415 for a POST, PUT or
PATCH under ``/api`` that is not ``application/json``, bodyless ones included, so no
cross-site form can trigger one), :class:`BodyLimitMiddleware` (413 before any
parsing, also for chunked bodies),
:class:`CatchAllMiddleware` (500 for an unexpected error, connection kept).
All are plain ASGI so streaming responses (server-sent events) pass through
untouched.
"""

from __future__ import annotations

import hmac
import json
import logging
import time
from collections import OrderedDict
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from starlette.routing import Match

from service.api.errors import PROBLEM_JSON, error_body
from service.api.metrics import ServiceMetrics
from service.api.strict_json import is_json_content_type

log = logging.getLogger("graspstrat.api")

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: Methods that change state; they need the token when one is configured.
MUTATING_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


async def send_json(send: Send, status: int, body: dict, headers: list[tuple[bytes, bytes]] | None = None) -> None:
    """Answer an RFC 9457 problem document made of ``status`` and ``body`` (``detail``,
    ``field``)."""
    data = json.dumps(error_body(status, body["detail"], body.get("field"))).encode()
    hdrs = [(b"content-type", PROBLEM_JSON.encode()), (b"content-length", str(len(data)).encode())]
    hdrs.extend(headers or [])
    await send({"type": "http.response.start", "status": status, "headers": hdrs})
    await send({"type": "http.response.body", "body": data, "more_body": False})


class CatchAllMiddleware:
    """Answers 500 ``{"detail": "internal error"}`` for an unexpected exception and logs
    it with its traceback, without re-raising: the server then keeps the connection
    (a re-raised error makes it drop the connection after the answer)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def send_wrapper(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        except Exception:  # noqa: BLE001 - the one place where anything is caught
            log.exception("unhandled error on %s %s", scope.get("method"), scope.get("path"))
            if not started:
                await send_json(send, 500, {"detail": "internal error"})


#: One line per request in the Common Log Format (logger ``graspstrat.access``).
access_log = logging.getLogger("graspstrat.access")


def common_log_time(ts: float) -> str:
    """``15/Dec/2026:02:24:11 +0000`` (UTC)."""
    return time.strftime("%d/%b/%Y:%H:%M:%S +0000", time.gmtime(ts))


def access_line(scope: Scope, status: int, size: int, ts: float) -> str:
    """``host - - [time] "METHOD /path?query HTTP/1.1" status bytes``."""
    client = scope.get("client") or ("-", 0)
    target = scope.get("path", "")
    if scope.get("query_string"):
        target += "?" + scope["query_string"].decode("latin-1")
    request = f'{scope.get("method", "-")} {target} HTTP/{scope.get("http_version", "1.1")}'
    request = request.replace("\\", "\\\\").replace('"', '\\"')
    return f'{client[0]} - - [{common_log_time(ts)}] "{request}" {status} {size if size else "-"}'


class MetricsMiddleware:
    """Counts and times every HTTP request by method, route template and status, and
    writes its access log line (Common Log Format)."""

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        started = time.time()
        status = 500
        size = 0

        async def send_wrapper(message: Message) -> None:
            nonlocal status, size
            if message["type"] == "http.response.body":
                size += len(message.get("body", b""))
            if message["type"] == "http.response.start":
                status = int(message["status"])
                headers = list(message.get("headers", []))
                headers.append((b"x-content-type-options", b"nosniff"))
                message["headers"] = headers
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            self.metrics.observe_request(scope.get("method", "?"), template, status, time.perf_counter() - t0)
            if access_log.isEnabledFor(logging.INFO):
                access_log.info(access_line(scope, status, size, started))


def _header(scope: Scope, name: bytes) -> bytes | None:
    for key, value in scope.get("headers", []):
        if key == name:
            return value
    return None


class HostMiddleware:
    """Answers 400 unless the request's ``Host`` (without its port) is one of
    ``allowed`` (lower case); ``allowed`` None lets every host through."""

    def __init__(self, app: ASGIApp, allowed: frozenset[str] | None) -> None:
        self.app = app
        self.allowed = allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.allowed is not None and scope["type"] == "http":
            raw = (_header(scope, b"host") or b"").decode("latin-1").strip().lower()
            if raw.startswith("["):
                host = raw[: raw.find("]") + 1] if "]" in raw else raw
            else:
                host = raw.split(":", 1)[0]
            if host not in self.allowed:
                await send_json(send, 400, {"detail": f"the host {raw[:100]!r} is not served here", "field": "host"})
                return
        await self.app(scope, receive, send)


class JSONOnlyMiddleware:
    """415 for a POST, PUT or PATCH under ``/api`` whose Content-Type is not JSON."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] == "http"
            and scope.get("method") in ("POST", "PUT", "PATCH")
            and scope.get("path", "").startswith("/api/")
        ):
            ctype = _header(scope, b"content-type")
            if not is_json_content_type(ctype.decode("latin-1") if ctype is not None else None):
                await send_json(
                    send, 415,
                    {"detail": "the request must be JSON (Content-Type: application/json), also without a body",
                     "field": "content-type"},
                )
                return
        await self.app(scope, receive, send)


#: Methods a route may take.
METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE")


class MethodsMiddleware:
    """``OPTIONS`` answers 204 with the ``Allow`` of every route on the path; a method no
    route on the path takes answers 405 with the same ``Allow`` (Starlette would name
    only the first route's methods)."""

    #: Paths whose verdict is remembered (the least recently used is forgotten first).
    CACHE_SIZE = 4096

    def __init__(self, app: ASGIApp, router: Any) -> None:
        self.app = app
        self.router = router
        self._taken: OrderedDict[tuple[str, str], bool] = OrderedDict()

    def _route_takes(self, scope: Scope) -> bool:
        """Whether a route takes the request's method on its path (remembered per
        method and path: the routes are fixed once the app is built)."""
        key = (scope.get("method", ""), scope.get("path", ""))
        taken = self._taken.get(key)
        if taken is None:
            taken = any(route.matches(scope)[0] == Match.FULL for route in self.router.routes)
            self._taken[key] = taken
            if len(self._taken) > self.CACHE_SIZE:
                self._taken.popitem(last=False)
        else:
            self._taken.move_to_end(key)
        return taken

    def _allowed(self, scope: Scope) -> set[str]:
        return {
            m for m in METHODS
            if any(route.matches({**scope, "method": m})[0] == Match.FULL for route in self.router.routes)
        }

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = scope.get("method", "")
        if method != "OPTIONS" and self._route_takes(scope):
            await self.app(scope, receive, send)  # a route takes it: the method is allowed
            return
        allowed = self._allowed(scope)
        if allowed and (method == "OPTIONS" or method not in allowed):
            allow = ", ".join(sorted(allowed | {"OPTIONS"}))
            if method == "OPTIONS":
                await send({"type": "http.response.start", "status": 204, "headers": [(b"allow", allow.encode())]})
                await send({"type": "http.response.body", "body": b"", "more_body": False})
            else:
                await send_json(send, 405, {"detail": f"{method} is not allowed here; allowed: {allow}"},
                                [(b"allow", allow.encode())])
            return
        await self.app(scope, receive, send)


class TokenMiddleware:
    """When a token is configured, mutating requests under ``/api`` need
    ``Authorization: Bearer <token>`` (compared in constant time); 401 otherwise."""

    def __init__(self, app: ASGIApp, token: str | None) -> None:
        self.app = app
        self._token = token.encode() if token else None

    def _authorised(self, scope: Scope) -> bool:
        assert self._token is not None
        for name, value in scope.get("headers", []):
            if name == b"authorization":
                scheme, _, cred = value.partition(b" ")
                if scheme.lower() == b"bearer":
                    return hmac.compare_digest(cred.strip(), self._token)
                return False
        return False

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            self._token is not None
            and scope["type"] == "http"
            and scope.get("method") in MUTATING_METHODS
            and scope.get("path", "").startswith("/api/")
            and not self._authorised(scope)
        ):
            await send_json(
                send,
                401,
                {"detail": "a bearer token is required (Authorization: Bearer <token>)", "field": "authorization"},
                [(b"www-authenticate", b'Bearer realm="graspstrat"')],
            )
            return
        await self.app(scope, receive, send)


class BodyLimitMiddleware:
    """Refuses request bodies larger than ``max_bytes`` with 413 before the app sees them.

    A declared ``Content-Length`` over the limit is refused at once; otherwise the body
    (chunked or not) is read up to the limit and handed on, so nothing downstream
    parses an oversized body. The rest of an oversized body is drained (up to
    ``drain_factor`` times the limit) so that a client still writing it reads the 413.
    """

    def __init__(self, app: ASGIApp, max_bytes: int, drain_factor: int = 8) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)
        self.drain_bytes = int(max_bytes) * drain_factor

    async def _refuse(self, send: Send) -> None:
        await send_json(
            send,
            413,
            {"detail": f"the request body is larger than {self.max_bytes} bytes", "field": "body"},
            [(b"connection", b"close")],
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        declared: int | None = None
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    await send_json(send, 400, {"detail": "invalid Content-Length", "field": "content-length"})
                    return
        if declared is not None and declared > self.max_bytes:
            if declared <= self.drain_bytes:
                await self._drain(receive, 0)
            await self._refuse(send)
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                if message.get("more_body", False):
                    await self._drain(receive, size)
                await self._refuse(send)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _drain(self, receive: Receive, seen: int) -> None:
        while seen <= self.drain_bytes:
            message = await receive()
            if message["type"] != "http.request":
                return
            seen += len(message.get("body", b""))
            if not message.get("more_body", False):
                return
