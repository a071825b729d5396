"""Orders: validation of a request and the order document.

An order asks for ``quantity`` items of catalog types. Each requested unit becomes an
*item* with its own state (``pending``, ``delivered``, ``failed``, ``damaged``) and
attempt count. The order's state is ``queued``, ``running``, ``completed`` (every item
delivered), ``failed`` (it ended with items not delivered, with a reason) or
``cancelled``.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Mapping
from typing import Any

from service.errors import ValidationError

ORDER_STATES = ("queued", "running", "completed", "failed", "cancelled")
FINISHED = frozenset({"completed", "failed", "cancelled"})
ITEM_STATES = ("pending", "delivered", "failed", "damaged")
MAX_QUANTITY = 20
MAX_UNITS = 50


def validate_items(items: Any, catalog: Mapping[str, Any]) -> list[dict]:
    """``[{"type": str, "quantity": int}]`` checked against the catalog; same types merged.

    Raises:
        ValidationError: naming the field (``items``, ``items[1].quantity`` ...).
    """
    if not isinstance(items, list) or not items:
        raise ValidationError("items", "a non-empty list of {type, quantity} is required")
    merged: dict[str, int] = {}
    for i, it in enumerate(items):
        if not isinstance(it, Mapping):
            raise ValidationError(f"items[{i}]", "must be an object with type and quantity")
        extra = set(it) - {"type", "quantity"}
        if extra:
            raise ValidationError(f"items[{i}].{sorted(extra)[0]}", "unknown field")
        t = it.get("type")
        if not isinstance(t, str) or t not in catalog:
            known = ", ".join(sorted(catalog))
            raise ValidationError(f"items[{i}].type", f"unknown type {t!r} (known: {known})")
        q = it.get("quantity", 1)
        if isinstance(q, bool) or not isinstance(q, int):
            raise ValidationError(f"items[{i}].quantity", "must be an integer")
        if not 1 <= q <= MAX_QUANTITY:
            raise ValidationError(f"items[{i}].quantity", f"must be between 1 and {MAX_QUANTITY}")
        merged[t] = merged.get(t, 0) + q
    if sum(merged.values()) > MAX_UNITS:
        raise ValidationError("items", f"at most {MAX_UNITS} items per order")
    return [{"type": t, "quantity": q} for t, q in merged.items()]


def new_order(requested: list[dict], *, now: float | None = None) -> dict:
    """A queued order document for validated ``requested`` items."""
    now = time.time() if now is None else now
    items = []
    for r in requested:
        for _ in range(r["quantity"]):
            items.append(
                {"index": len(items), "type": r["type"], "state": "pending", "attempts": 0, "object_id": None, "grasp_type": None}
            )
    return {
        "id": f"ord-{uuid.uuid4().hex[:12]}",
        "state": "queued",
        "reason": None,
        "requested": requested,
        "items": items,
        "attempts": [],
        "plan": None,
        "step": "queued",
        "created_at": now,
        "updated_at": now,
        "cancel_requested": False,
    }


def order_from_types(types: list[str], *, now: float | None = None) -> dict:
    """An order for one item per entry of ``types`` (a scene's ``order``)."""
    counts: dict[str, int] = {}
    for t in types:
        counts[t] = counts.get(t, 0) + 1
    return new_order([{"type": t, "quantity": q} for t, q in counts.items()], now=now)


def summary(order: dict) -> dict:
    """Counts of items per state."""
    out = {s: 0 for s in ITEM_STATES}
    for it in order["items"]:
        out[it["state"]] += 1
    return out
