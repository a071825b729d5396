"""Strict JSON request bodies.

Python's :mod:`json` accepts ``NaN``, ``Infinity`` and numbers that overflow to
``inf``, and nests as deep as its recursion limit. Bodies are parsed here instead:
UTF-8 only, no non-finite number, nesting at most :data:`MAX_DEPTH`, and a JSON body
must say so in its ``Content-Type``. Failures surface as FastAPI's ``json_invalid``
validation error (422) or 415 for a body that is not JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import HTTPException, Request, Response
from fastapi.routing import APIRoute

#: Deepest nesting of arrays and objects accepted in a body.
MAX_DEPTH = 32


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not valid JSON")


def check_json_value(value: Any, max_depth: int = MAX_DEPTH) -> None:
    """Raise ValueError for a non-finite float or nesting deeper than ``max_depth``.

    Iterative, so arbitrarily deep input cannot exhaust the stack.
    """
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, float):
            if not math.isfinite(v):
                raise ValueError("a number out of range (NaN or infinite) is not accepted")
        elif isinstance(v, (dict, list)):
            if depth > max_depth:
                raise ValueError(f"nesting deeper than {max_depth} levels is not accepted")
            children = v.values() if isinstance(v, dict) else v
            stack.extend((c, depth + 1) for c in children)


def loads_strict(body: bytes, max_depth: int = MAX_DEPTH) -> Any:
    """Parse a JSON body strictly; raises :class:`json.JSONDecodeError` with a readable ``msg``."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise json.JSONDecodeError("the body is not valid UTF-8", "", exc.start) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    try:
        value = json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError:
        raise
    except (ValueError, RecursionError) as exc:
        msg = f"nesting too deep ({exc})" if isinstance(exc, RecursionError) else (str(exc) or "invalid JSON")
        raise json.JSONDecodeError(msg, text[:64], 0) from None
    try:
        check_json_value(value, max_depth)
    except ValueError as exc:
        raise json.JSONDecodeError(str(exc), text[:64], 0) from None
    return value


def is_json_content_type(value: str | None) -> bool:
    if not value:
        return False
    main = value.split(";", 1)[0].strip().lower()
    return main == "application/json" or (main.startswith("application/") and main.endswith("+json"))


class StrictJSONRequest(Request):
    """A request whose ``json()`` is :func:`loads_strict`."""

    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            self._json = loads_strict(await self.body())
        return self._json


class StrictJSONRoute(APIRoute):
    """Route class: strict JSON bodies; a non-empty body that is not JSON gets 415."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        has_body = self.body_field is not None

        async def strict_handler(request: Request) -> Response:
            strict = StrictJSONRequest(request.scope, request.receive)
            if has_body:
                body = await strict.body()
                if body and not is_json_content_type(strict.headers.get("content-type")):
                    raise HTTPException(status_code=415, detail="the body must be JSON (Content-Type: application/json)")
            return await handler(strict)

        return strict_handler
