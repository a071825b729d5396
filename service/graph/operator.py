"""Operator queries: an operator's own Cypher, read-only whatever its text.

The text is checked by :func:`service.graph.readonly.check_read_only` (and a bracket
depth limit), the parameters by :func:`~service.graph.readonly.check_params`; the
query then runs in a worker process of :class:`service.graph.sandbox.QuerySandbox` on
a read-only replica of the database, with memory, CPU, time, row and byte limits. A
query therefore never blocks the store's own reads and writes, planning, the order
worker or the HTTP server, and a query that crashes the engine ends only its worker.

Errors::

    not read-only, several statements, forbidden call ──► QueryRefused
    too deep, past a limit, crashed its worker        ──► QueryRefused
    invalid (Kuzu's message)                          ──► QueryRefused
    bad parameters or limits                          ──► ValidationError
"""

from __future__ import annotations

import math
import threading
from typing import Any

from service.graph import fields, readonly
from service.errors import ValidationError
from service.graph.connection import Database
from service.graph.sandbox import QuerySandbox
from service.graph.snapshots import PendingWrites


class OperatorQueries:
    """Read-only operator queries on one database (workers start at the first query or
    at :meth:`start`); with ``pending`` (the snapshot store's), a query first waits for
    the snapshots accepted but not written yet."""

    def __init__(
        self, db: Database, *, workers: int = 2, memory_mb: int = 1024, max_bytes: int = 8 * 1024 * 1024,
        max_staleness_s: float = 0.0, pending: PendingWrites | None = None,
    ) -> None:
        self._db = db
        self._pending = pending
        self._options = {"workers": workers, "memory_mb": memory_mb, "max_bytes": max_bytes,
                         "max_staleness_s": max_staleness_s}
        self._sandbox: QuerySandbox | None = None
        self._lock = threading.Lock()

    def configure(self, *, workers: int, memory_mb: int, max_bytes: int, max_staleness_s: float = 0.0) -> None:
        """Set the limits before the workers start; ``max_staleness_s``: age (s) up to
        which queries read the replica although the database changed since (0: never)."""
        self._options = {"workers": int(workers), "memory_mb": int(memory_mb), "max_bytes": int(max_bytes),
                         "max_staleness_s": float(max_staleness_s)}

    def start(self) -> QuerySandbox:
        """Start the worker processes (once)."""
        with self._lock:
            if self._sandbox is None:
                self._db.check_open()
                self._sandbox = QuerySandbox(self._db, **self._options)
            return self._sandbox

    def close(self) -> None:
        """Stop the worker processes. Safe to call twice."""
        with self._lock:
            if self._sandbox is not None:
                self._sandbox.close()
                self._sandbox = None

    def run(
        self,
        cypher: str,
        params: dict[str, Any] | None = None,
        *,
        timeout_s: float = 5.0,
        row_limit: int = 1000,
    ) -> dict[str, Any]:
        """Run one read-only statement.

        Returns:
            ``{"columns": [...], "rows": [[...], ...], "truncated": bool}``; values are
            plain JSON (see :func:`service.graph.readonly.to_json`); ``truncated`` when
            ``row_limit`` rows or the byte limit were reached.

        Raises:
            QueryRefused: a query that could write, several statements, a forbidden
                call, an invalid query (with Kuzu's message), one past a limit.
            ValidationError: bad parameters or limits; ``field`` names them.
        """
        if not isinstance(timeout_s, (int, float)) or not math.isfinite(timeout_s) or not 0 < timeout_s <= 300:
            raise ValidationError("timeout_s", "must be in (0, 300] seconds")
        row_limit = fields.limit(row_limit, "row_limit", maximum=100_000)
        readonly.check_read_only(cypher)
        checked = readonly.check_params(params)
        if self._pending is not None:
            self._pending.wait_all()  # the query sees every snapshot an answer has named
        self._db.check_open()
        return self.start().run(cypher, checked, timeout_s=float(timeout_s), row_limit=row_limit)
