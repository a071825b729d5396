"""Orders, their events and attempts in the graph.

An :class:`~service.domain.order.Order` is stored as a ``CustomerOrder`` node (its
document, :meth:`~service.domain.order.Order.to_dict`: ``items`` and every further
field as JSON, but its attempts), its events as ``Event`` nodes numbered 1, 2, ... per
order, its attempts as ``Attempt`` nodes tied to the snapshot, grasp and object they
used; an order read back gets its attempts from those nodes, by column name. An
attempt of an unfinished order pins its snapshot against the retention
(:class:`~service.graph.snapshots.Pins`).

:meth:`OrderStore.save_attempt` writes an order, its new attempt and the attempt's
event in one transaction, so that after a crash either all three are there or none.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from service.domain.order import Attempt, Order
from service.errors import NotFoundError, ValidationError
from service.graph import fields
from service.graph.connection import Database
from service.graph.rows import node_key
from service.graph.snapshots import PendingWrites, Pins

_ORDER_COLUMNS = {"id", "state", "items", "reason", "created_at", "updated_at", "last_seq"}
#: Fields of an order document that are not kept in its ``data`` (the attempts are nodes).
_NOT_IN_DATA = _ORDER_COLUMNS | {"attempts"}
#: Keys of a stored attempt document that are the store's, not the attempt's.
_ATTEMPT_STORE_KEYS = ("order_id", "snapshot_id")


@dataclass(frozen=True, slots=True)
class OrderRow:
    """A row of ``order_get`` / ``order_list*``; ``items`` and ``data`` are JSON text."""

    id: str
    state: str
    items: str | None
    reason: str | None
    created_at: float
    updated_at: float
    data: str | None
    last_seq: int | None

    def order(self, attempts: Iterable[Attempt] = ()) -> Order:
        extras = json.loads(self.data) if self.data is not None else {}
        extras.pop("attempts", None)  # written by earlier versions; the nodes are the record
        return Order.from_dict({
            **extras, "attempts": tuple(attempts),
            "id": self.id, "state": self.state, "items": json.loads(self.items) if self.items is not None else [],
            "reason": self.reason, "created_at": self.created_at, "updated_at": self.updated_at,
            "last_seq": int(self.last_seq or 0),
        })


@dataclass(frozen=True, slots=True)
class EventRow:
    seq: int
    kind: str
    ts: float
    data: str


@dataclass(frozen=True, slots=True)
class SeqRow:
    seq: int


@dataclass(frozen=True, slots=True)
class AttemptRow:
    """A row of ``attempt_list`` / ``attempt_list_orders``: the Attempt table's columns
    and ``data``, the stored document (JSON text)."""

    id: str
    order_id: str
    object_id: str | None
    grasp_id: str | None
    snapshot_id: str | None
    grasp_type: str | None
    outcome: str | None
    stiffness_level: str | None
    stiffness_value: float | None
    started_at: float | None
    ended_at: float | None
    detail: str | None
    data: str | None

    def document(self) -> dict[str, Any]:
        """The attempt document as it was recorded."""
        return json.loads(self.data) if self.data is not None else {}

    def attempt(self) -> Attempt:
        """The attempt: its columns, and the document for the fields without a column."""
        doc = {k: v for k, v in self.document().items() if k not in _ATTEMPT_STORE_KEYS}
        value = self.stiffness_value if self.stiffness_value is not None else doc.get("stiffness_value")
        return Attempt.from_dict({
            **doc,
            "id": self.id, "object_id": self.object_id, "grasp_id": self.grasp_id, "grasp_type": self.grasp_type,
            "world_model_id": self.snapshot_id, "outcome": self.outcome, "stiffness": self.stiffness_level,
            "stiffness_value": value, "started_at": self.started_at, "ended_at": self.ended_at, "detail": self.detail,
        })


@dataclass(frozen=True, slots=True)
class OrderStateRow:
    order_state: str


@dataclass(frozen=True, slots=True)
class SnapshotIdRow:
    snapshot_id: str


class OrderStore:
    """Orders, their events and attempts (see the module docstring).

    Args:
        db: the open database.
        pins: the snapshots that unfinished orders keep (shared with the snapshot store).
        finished_states: order states after which an order's snapshots may go.
        pending: snapshots accepted but not written yet (shared with the snapshot
            store); an attempt that refers to one waits until it is written.
    """

    def __init__(
        self, db: Database, *, pins: Pins, finished_states: Iterable[str], pending: PendingWrites | None = None
    ) -> None:
        self._db = db
        self._pins = pins
        self._pending = pending
        self.finished_states = tuple(finished_states)

    def _order_params(self, order: Order) -> dict[str, Any]:
        """The parameters of ``order_save`` for ``order``, checked (see :meth:`save`)."""
        if not isinstance(order, Order):
            raise ValidationError("order", "must be an Order")
        doc = order.to_dict()
        oid = fields.text(doc["id"], "id", required=True, max_len=200)
        extras = {k: v for k, v in doc.items() if k not in _NOT_IN_DATA}
        for k in extras:
            if not isinstance(k, str):
                raise ValidationError(str(k), "order fields are named by strings")
        now = time.time()
        created = doc["created_at"]
        updated = doc["updated_at"]
        return {
            "id": oid,
            "state": fields.text(doc["state"], "state", required=True, max_len=64),
            "items": fields.json_text(doc["items"], "items"),
            "reason": fields.text(doc["reason"], "reason"),
            "created_given": created is not None,
            "created_at": fields.unix_time(created, "created_at") if created is not None else now,
            "updated_at": fields.unix_time(updated, "updated_at") if updated is not None else now,
            "data": fields.json_fields(extras),
        }

    def _track_pins(self, order_id: str, state: str) -> None:
        """Keep the pins of an order in step with its state (database lock held)."""
        if state in self.finished_states:
            self._pins.release(order_id)
        elif not self._pins.tracks(order_id):
            self._pins.set(order_id, (r.snapshot_id for r in self._db.fetch("order_pins", SnapshotIdRow, {"id": order_id})))

    def save(self, order: Order) -> Order:
        """Insert or replace an order and return it as stored.

        Its document is checked field by field: ``id`` and ``state`` non-empty strings,
        ``reason`` a string or None, ``created_at`` / ``updated_at`` finite unix times
        (s; None: the first save's time / now), every other field JSON with
        finite numbers (its ``extras`` come back as they were). ``last_seq`` is the
        store's own (the order's last event) and is ignored here; so are its
        ``attempts``: they are recorded with :meth:`save_attempt` (or
        :meth:`record_attempt`) and come back from there.
        """
        params = self._order_params(order)
        db = self._db
        with db.session():
            db.exec("order_save", params)
            self._track_pins(params["id"], params["state"])
            return self._read(params["id"])

    def save_attempt(self, order: Order, attempt: Attempt) -> None:
        """Store ``order``, its attempt ``attempt`` and the ``attempt`` event (data:
        :meth:`Attempt.to_dict`) in one transaction: all three or, on any error, none."""
        if not isinstance(attempt, Attempt):
            raise ValidationError("attempt", "must be an Attempt")
        order_params = self._order_params(order)
        doc = {**attempt.to_dict(), "order_id": order_params["id"], "snapshot_id": attempt.world_model_id}
        params = self._attempt_params(doc, fields.text(attempt.stiffness, "stiffness", max_len=64),
                                      fields.optional_time(attempt.stiffness_value, "stiffness_value"))
        event = self._event_params(order_params["id"], "attempt", attempt.to_dict(), None)
        self._snapshot_landed(params["snapshot_id"])
        db = self._db
        with db.session():
            with db.transaction():
                db.exec("order_save", order_params)
                self._write_attempt(params)
                if not db.fetch("event_append", SeqRow, event):
                    raise NotFoundError(f"no order {order_params['id']!r}")  # pragma: no cover - saved just above
            self._track_pins(order_params["id"], order_params["state"])
            if order_params["state"] not in self.finished_states and params["snapshot_id"] is not None:
                self._pins.add(order_params["id"], params["snapshot_id"])

    def _read(self, order_id: str) -> Order:
        """One order with its attempts (database lock held)."""
        found = self._db.fetch("order_get", OrderRow, {"id": order_id})
        if not found:
            raise NotFoundError(f"no order {order_id!r}")
        rows = self._db.fetch("attempt_list", AttemptRow, {"order_id": order_id})
        return found[0].order(r.attempt() for r in rows)

    def get(self, order_id: str) -> Order:
        """One order (``items`` and ``data`` decoded, its attempts from their nodes,
        ``last_seq`` its last event)."""
        with self._db.session():
            return self._read(str(order_id))

    def _exists(self, order_id: str) -> bool:
        return bool(self._db.fetch("order_get", OrderRow, {"id": str(order_id)}))

    def list(
        self, states: list[str] | None = None, limit: int = 100, *, newest_first: bool = False
    ) -> list[Order]:
        """Orders, oldest first (by ``created_at``) unless ``newest_first``; only those in
        ``states`` when given."""
        limit = fields.limit(limit, "limit")
        suffix = "_newest" if newest_first else ""
        with self._db.session():
            if states is None:
                found = self._db.fetch(f"order_list{suffix}", OrderRow, {"limit": limit})
            else:
                st = [fields.text(s, f"states[{i}]", required=True, max_len=64) for i, s in enumerate(states)]
                if not st:
                    return []
                found = self._db.fetch(f"order_list_states{suffix}", OrderRow, {"states": st, "limit": limit})
            by_order: dict[str, list[Attempt]] = {}
            if found:
                rows = self._db.fetch("attempt_list_orders", AttemptRow, {"order_ids": [r.id for r in found]})
                for a in rows:
                    by_order.setdefault(a.order_id, []).append(a.attempt())
        return [r.order(by_order.get(r.id, ())) for r in found]

    def append_event(
        self, order_id: str, kind: str, data: dict[str, Any] | None = None, ts: float | None = None
    ) -> int:
        """Append an event to an order; return its seq (1, 2, ... per order)."""
        params = self._event_params(order_id, kind, data, ts)
        with self._db.session():
            found = self._db.fetch("event_append", SeqRow, params)
        if not found:
            raise NotFoundError(f"no order {order_id!r}")
        return int(found[0].seq)

    @staticmethod
    def _event_params(order_id: str, kind: str, data: dict[str, Any] | None, ts: float | None) -> dict[str, Any]:
        return {
            "order_id": str(order_id),
            "kind": fields.text(kind, "kind", required=True, max_len=64),
            "ts": fields.unix_time(ts, "ts") if ts is not None else time.time(),
            "data": fields.json_text(data or {}, "data", obj=True),
        }

    def events(self, order_id: str, after_seq: int = 0, limit: int = 100_000) -> list[dict[str, Any]]:
        """Events of an order with seq > ``after_seq``: ``{"seq", "kind", "ts", "data"}``."""
        if not isinstance(after_seq, int) or isinstance(after_seq, bool) or after_seq < 0:
            raise ValidationError("after_seq", "must be an integer >= 0")
        params = {"order_id": str(order_id), "after_seq": after_seq, "limit": fields.limit(limit, "limit")}
        with self._db.session():
            found = self._db.fetch("event_list", EventRow, params)
            if not found and not self._exists(order_id):
                raise NotFoundError(f"no order {order_id!r}")
        return [{"seq": e.seq, "kind": e.kind, "ts": e.ts, "data": json.loads(e.data)} for e in found]

    def record_attempt(self, attempt: dict[str, Any]) -> None:
        """Insert or replace an attempt, tied to its order and, when they are stored, to
        its snapshot, grasp node and object node.

        ``attempt``: ``id``, ``order_id`` (required), ``object_id``, ``grasp_id`` (may be
        None), ``snapshot_id``, ``grasp_type``, ``outcome``, ``stiffness`` (a level string,
        a number, or ``{"level", "value"}``), ``started_at``, ``ended_at`` (unix s),
        ``detail``; any further keys are kept in the stored document.
        """
        if not isinstance(attempt, dict):
            raise ValidationError("attempt", "must be an object")
        params = self._attempt_params(attempt, *fields.stiffness(attempt.get("stiffness")))
        self._snapshot_landed(params["snapshot_id"])
        db = self._db
        with db.session():
            with db.transaction():
                state = self._write_attempt(params)
            if state not in self.finished_states and params["snapshot_id"] is not None:
                self._pins.add(params["order_id"], params["snapshot_id"])

    @staticmethod
    def _attempt_params(attempt: dict[str, Any], level: str | None, value: float | None) -> dict[str, Any]:
        """The parameters of ``attempt_save`` for an attempt document, checked."""
        return {
            "id": fields.text(attempt.get("id"), "id", required=True, max_len=200),
            "order_id": fields.text(attempt.get("order_id"), "order_id", required=True, max_len=200),
            "object_id": fields.text(attempt.get("object_id"), "object_id", max_len=200),
            "grasp_id": fields.text(attempt.get("grasp_id"), "grasp_id", max_len=200),
            "snapshot_id": fields.text(attempt.get("snapshot_id"), "snapshot_id", max_len=200),
            "grasp_type": fields.text(attempt.get("grasp_type"), "grasp_type", max_len=64),
            "outcome": fields.text(attempt.get("outcome"), "outcome", max_len=64),
            "stiffness_level": level,
            "stiffness_value": value,
            "started_at": fields.optional_time(attempt.get("started_at"), "started_at"),
            "ended_at": fields.optional_time(attempt.get("ended_at"), "ended_at"),
            "detail": fields.text(attempt.get("detail"), "detail"),
            "data": fields.json_fields(attempt),
        }

    def _snapshot_landed(self, snapshot_id: str | None) -> None:
        """Wait until the attempt's snapshot, when pending, is written (so that the
        attempt links to it); call without the database lock."""
        if self._pending is not None and snapshot_id is not None and snapshot_id in self._pending:
            self._pending.wait(snapshot_id)

    def _write_attempt(self, params: dict[str, Any]) -> str:
        """Write an attempt node and its links (inside a transaction); returns the
        order's state."""
        db = self._db
        saved = db.fetch("attempt_save", OrderStateRow, params)
        if not saved:
            raise NotFoundError(f"no order {params['order_id']!r}")
        aid, sid = params["id"], params["snapshot_id"]
        db.exec("attempt_unlink", {"id": aid})
        if sid is not None:
            db.exec("attempt_link_snapshot", {"id": aid, "snapshot_id": sid})
            if params["grasp_id"] is not None:
                db.exec("attempt_link_grasp", {"id": aid, "grasp_uid": node_key(sid, params["grasp_id"])})
            if params["object_id"] is not None:
                db.exec("attempt_link_object", {"id": aid, "object_uid": node_key(sid, params["object_id"])})
        return saved[0].order_state

    def attempts(self, order_id: str) -> list[dict[str, Any]]:
        """Attempts of an order, in the order they started (the stored documents)."""
        with self._db.session():
            found = self._db.fetch("attempt_list", AttemptRow, {"order_id": str(order_id)})
            if not found and not self._exists(order_id):
                raise NotFoundError(f"no order {order_id!r}")
        return [r.document() for r in found]
