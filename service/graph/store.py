"""The graph store: one Kuzu database and the stores on it.

:class:`GraphStore` is the one object that callers pass around. It opens one
:class:`~service.graph.connection.Database` and holds a store per concern::

    GraphStore
    ├── .catalog    CatalogStore      catalog entries           (service.graph.catalog)
    ├── .snapshots  SnapshotStore     world models, retention,  (service.graph.snapshots)
    │                                 writing behind the answer
    ├── .orders     OrderStore        orders, events, attempts  (service.graph.orders)
    └── .operator   OperatorQueries   read-only operator Cypher (service.graph.operator)

The package :mod:`service.graph` is the only code of the project that imports
:mod:`kuzu`. Every query is a named, parameterised file of :mod:`queries` whose
columns are named with ``AS`` and read by name; the DDL lives in :mod:`graph_schema`.

Errors (translated at this boundary; see :mod:`service.errors`)::

    kuzu RuntimeError ──► StoreError          the store failed, or the file is already open
                      └─► ConflictError       a duplicate primary key
    bad input         ──► ValidationError     (field names the culprit)
    unknown id/type   ──► NotFoundError
    operator query    ──► QueryRefused        not read-only, too slow, invalid

Concurrency: one :class:`GraphStore` per database file (an OS lock on the file refuses
a second one, in this process or another). The store is thread-safe: see
:mod:`service.graph.connection`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import graph_schema
from service.domain.order import FINISHED_STATES
from service.errors import StoreError, ValidationError
from service.graph.catalog import CatalogStore
from service.graph.connection import DATABASE_FILE, Database, database_path
from service.graph.operator import OperatorQueries
from service.graph.orders import OrderStore
from service.graph.snapshots import PendingWrites, Pins, SnapshotStore


@dataclass(frozen=True, slots=True)
class _NodeCountRow:
    label: str
    n: int


class GraphStore:
    """The graph store on one Kuzu database file.

    Args:
        path: the database file (created with its parent directories when missing).
        retention: number of newest snapshots kept (>= 1); up to ``retention // 20``
            more gather between deletions. Snapshots that attempts of unfinished
            orders point to are kept as well.
        buffer_pool_mb: Kuzu's buffer pool (MiB); it also bounds the memory of a query.
        max_db_gb: largest size of the database file (GiB; address space reserved).
        checkpoint_bytes: write-ahead-log size (bytes) above which the store checkpoints.
        max_threads: threads per query (small queries are fastest with 1).
        finished_states: order states whose attempts do not pin snapshots.
    """

    catalog: CatalogStore
    snapshots: SnapshotStore
    orders: OrderStore
    operator: OperatorQueries

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        retention: int = 200,
        buffer_pool_mb: int = 512,
        max_db_gb: int = 64,
        checkpoint_bytes: int = 16 * 1024 * 1024,
        max_threads: int = 1,
        finished_states: Iterable[str] = FINISHED_STATES,
    ) -> None:
        if not isinstance(retention, int) or isinstance(retention, bool) or retention < 1:
            raise ValidationError("retention", "must be an integer >= 1")
        finished = tuple(finished_states)
        self._db = Database(
            path, buffer_pool_mb=buffer_pool_mb, max_db_gb=max_db_gb,
            checkpoint_bytes=checkpoint_bytes, max_threads=max_threads,
        )
        try:
            pins = Pins()
            pending = PendingWrites()
            self.catalog = CatalogStore(self._db)
            self.snapshots = SnapshotStore(
                self._db, retention=retention, pins=pins, finished_states=finished, pending=pending
            )
            self.orders = OrderStore(self._db, pins=pins, finished_states=finished, pending=pending)
            self.operator = OperatorQueries(self._db, pending=pending)
            self._last_health: tuple[float, dict[str, Any]] | None = None
        except BaseException:
            self._db.close()
            raise

    @property
    def path(self) -> Path:
        """The database file (absolute)."""
        return self._db.path

    @property
    def database(self) -> Database:
        return self._db

    # -- lifecycle --------------------------------------------------------------------

    def close(self) -> None:
        """Write the pending snapshots, stop the operator query workers, checkpoint and
        close the database. Safe to call twice."""
        try:
            self.snapshots.close()
            self.operator.close()
        finally:
            self._db.close()

    @property
    def closed(self) -> bool:
        return self._db.closed

    def __enter__(self) -> "GraphStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- health -----------------------------------------------------------------------

    def node_counts(self) -> dict[str, int]:
        """Number of nodes per table (tables without nodes are left out)."""
        with self._db.session():
            return {r.label: int(r.n) for r in self._db.fetch("node_counts", _NodeCountRow)}

    def health(self) -> dict[str, Any]:
        """``{"ok", "path", "snapshots", "schema_version", "schema_fingerprint"}``; ``ok``
        is False with an ``error`` when the database does not answer.

        A check does not queue behind the store's writes: when the database is busy for
        more than :data:`HEALTH_WAIT_S` and it answered a check less than
        :data:`HEALTH_FRESH_S` ago, that answer is given with ``busy: true``; otherwise
        the check waits up to :data:`HEALTH_TIMEOUT_S`.
        """
        out: dict[str, Any] = {
            "path": str(self.path),
            "schema_version": graph_schema.SCHEMA_VERSION,
            "schema_fingerprint": graph_schema.fingerprint(),
        }
        lock = self._db.lock
        got = lock.acquire(timeout=HEALTH_WAIT_S)
        if not got:
            last = self._last_health
            if last is not None and time.monotonic() - last[0] < HEALTH_FRESH_S:
                return {**out, **last[1], "ok": True, "busy": True}
            got = lock.acquire(timeout=HEALTH_TIMEOUT_S)
            if not got:
                return {**out, "ok": False, "error": f"the store did not answer in {HEALTH_TIMEOUT_S:g} s"}
        try:
            self._db.check_open()
            self.catalog.count()
            out["snapshots"] = len(self.snapshots)
            out["ok"] = True
            self._last_health = (time.monotonic(), {"snapshots": out["snapshots"]})
        except StoreError as exc:
            out.update(ok=False, error=str(exc))
        finally:
            lock.release()
        return out


#: Seconds a health check waits for a busy store before it answers from the last check.
HEALTH_WAIT_S = 0.005
#: Age (s) up to which the last health check stands in for a busy store.
HEALTH_FRESH_S = 10.0
#: Seconds a health check waits at most for the store otherwise.
HEALTH_TIMEOUT_S = 5.0


__all__ = ["GraphStore", "DATABASE_FILE", "database_path"]
