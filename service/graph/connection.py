"""One Kuzu database: its connections, named statements, transactions, checkpoints.

:class:`Database` is the only owner of :mod:`kuzu` objects; the stores of this
package (:mod:`~service.graph.catalog`, :mod:`~service.graph.snapshots`,
:mod:`~service.graph.orders`, :mod:`~service.graph.operator`) run their named queries
through it. Rows are read by column name (every query names its columns with ``AS``)
into row types with :func:`read_rows`, so a reordered ``RETURN`` reads the same.

Errors (translated at this boundary; see :mod:`service.errors`)::

    kuzu RuntimeError ──► StoreError          the store failed
                      └─► ConflictError       a duplicate primary key
    second opener     ──► StoreError          the data is already open (file lock)

One database file is opened by one :class:`Database` at a time: an exclusive OS lock
(``flock``) on ``<file>.lock`` refuses a second opener, in this process or another
(Kuzu allows a single read-write ``Database`` per file). Its own reads and writes share
one connection behind :attr:`Database.lock`; operator queries use a second connection
(:attr:`Database.query_conn`) behind :attr:`Database.query_lock`. Kuzu's automatic
checkpoint is off (it would wait for running operator queries and then fail the
commit); :meth:`Database.maybe_checkpoint` checkpoints after a write once the
write-ahead log exceeds ``checkpoint_bytes`` and no operator query is running, and
:meth:`Database.close` checkpoints too.
"""

from __future__ import annotations

import dataclasses
import fcntl
import logging
import os
import re
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import kuzu

import graph_schema
import queries
from service.graph import migrate
from service.errors import ConflictError, StoreError

#: File name of the database inside a data directory.
DATABASE_FILE = "graph"

#: What Kuzu raises: RuntimeError from the engine, ValueError / TypeError / OverflowError
#: when a Python value cannot be converted to a parameter.
KUZU_ERRORS = (RuntimeError, ValueError, TypeError, OverflowError)

_PARAM_REF = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")

R = TypeVar("R")

log = logging.getLogger(__name__)


def current_layout() -> str:
    """This program's table layout: ``<SCHEMA_VERSION>/<DDL fingerprint>``."""
    return f"{graph_schema.SCHEMA_VERSION}/{graph_schema.fingerprint()}"


@dataclasses.dataclass(frozen=True)
class Migrated:
    """A migration that ran at open: the layouts, where the old file went, what was carried
    (rows per node table, edges per relation table)."""

    old_layout: str
    new_layout: str
    backup: Path
    counts: dict[str, int]


def database_path(data_dir: str | os.PathLike[str]) -> Path:
    """Path of the database file inside ``data_dir``."""
    return Path(data_dir) / DATABASE_FILE


def translate(exc: Exception, what: str) -> StoreError:
    """A Kuzu error as the project's :class:`StoreError` (or :class:`ConflictError`)."""
    msg = str(exc)
    if "duplicated primary key" in msg:
        return ConflictError(f"{what}: {msg}")
    return StoreError(f"graph store ({what}): {msg}")


def read_rows(
    row_type: type[R],
    columns: Sequence[str],
    values: Sequence[Sequence[Any]],
    *,
    what: str = "",
    convert: Mapping[str, Callable[[Any], Any]] | None = None,
) -> list[R]:
    """Rows as ``row_type`` (a dataclass or a pydantic model, which validates each
    row), each field taken from the column of its name.

    Columns that ``row_type`` does not name are ignored; a field with a default may
    have no column; any other field without a column is a :class:`StoreError` naming
    the query ``what``. ``convert`` maps a field name to a function applied to its value.
    """
    convert = convert or {}
    index = {c: k for k, c in enumerate(columns)}
    missing = []
    picks = []
    for name, required in _fields(row_type):
        if name in index:
            picks.append((name, index[name], convert.get(name)))
        elif required:
            missing.append(name)
    if missing:
        raise StoreError(f"query {what!r} returns no column {', '.join(missing)} (it has {', '.join(columns)})")
    return [row_type(**{n: (row[k] if fn is None else fn(row[k])) for n, k, fn in picks}) for row in values]


def _fields(row_type: type) -> list[tuple[str, bool]]:
    """``(name, required)`` of each field of a dataclass or a pydantic model."""
    if dataclasses.is_dataclass(row_type):
        return [
            (f.name, f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING)
            for f in dataclasses.fields(row_type)
        ]
    return [(name, f.is_required()) for name, f in row_type.model_fields.items()]  # type: ignore[attr-defined]


class Database:
    """A Kuzu database file with the schema applied (see the module docstring).

    Args:
        path: the database file (created with its parent directories when missing).
        buffer_pool_mb: Kuzu's buffer pool (MiB); it also bounds the memory of a query.
        max_db_gb: largest size of the database file (GiB; address space reserved).
        checkpoint_bytes: write-ahead-log size (bytes) above which a write checkpoints.
        max_threads: threads per query (small queries are fastest with 1).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        buffer_pool_mb: int = 512,
        max_db_gb: int = 64,
        checkpoint_bytes: int = 16 * 1024 * 1024,
        max_threads: int = 1,
    ) -> None:
        self.path = Path(path).expanduser().absolute()
        self.checkpoint_bytes = int(checkpoint_bytes)
        if self.path.is_dir():
            raise StoreError(f"{self.path} is a directory; the graph store is a file (e.g. {DATABASE_FILE})")
        #: Held for the store's own reads and writes (re-entrant).
        self.lock = threading.RLock()
        #: Held while an operator query runs, and by a checkpoint.
        self.query_lock = threading.Lock()
        self._closed = False
        self._prepared: dict[str, tuple[kuzu.PreparedStatement, frozenset[str]]] = {}
        self._lock_file: int | None = None
        self._engine_args = (int(buffer_pool_mb), int(max_db_gb), int(max_threads))
        #: What a migration from another layout carried over (None when none ran).
        self.migrated: Migrated | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._acquire_file_lock()
            self._open_engine()
            self._migrate_if_needed()
            self._apply_schema()
        except OSError as exc:
            self._release()
            raise StoreError(f"cannot open the graph store at {self.path}: {exc}") from None
        except RuntimeError as exc:
            self._release()
            raise StoreError(f"cannot open the graph store at {self.path}: {exc}") from None
        except BaseException:
            self._release()
            raise

    # -- lifecycle --------------------------------------------------------------------

    def _open_engine(self) -> None:
        buffer_pool_mb, max_db_gb, max_threads = self._engine_args
        self._db = kuzu.Database(
            str(self.path),
            buffer_pool_size=buffer_pool_mb * 1024 * 1024,
            max_db_size=max_db_gb * 1024**3,
            max_num_threads=max_threads,
            auto_checkpoint=False,
        )
        self.conn = kuzu.Connection(self._db, num_threads=max_threads)
        self.query_conn = kuzu.Connection(self._db, num_threads=max_threads)

    def _close_engine(self) -> None:
        self._prepared.clear()
        for name in ("query_conn", "conn", "_db"):
            obj = getattr(self, name, None)
            if obj is not None:
                try:
                    obj.close()
                except RuntimeError:  # pragma: no cover - closing is best effort
                    pass
                setattr(self, name, None)

    def _migrate_if_needed(self) -> None:
        """Carry a database of another layout over to this one (:mod:`.migrate`),
        keeping the old file as a backup; a failure puts the old file back."""
        layout = current_layout()
        old = migrate.stored_layout(self.conn)
        if old is None or old == layout:
            return
        self.conn.execute("CHECKPOINT")
        try:
            dump = migrate.read_durable(self.conn)
        except migrate.MigrationError as exc:
            raise StoreError(f"{self.path} was written with another table layout ({old}) and cannot be read: {exc}") from None
        self._close_engine()
        backup = migrate.backup_name(self.path, old)
        moved = migrate.move_aside(self.path, backup)
        try:
            self._open_engine()
            self._apply_schema()
            migrate.write_durable(self.conn, dump)
            self.conn.execute("CHECKPOINT")
        except (migrate.MigrationError, StoreError, RuntimeError) as exc:
            self._close_engine()
            migrate.put_back(self.path, moved)
            raise StoreError(
                f"{self.path} was written with another table layout ({old}, this program has {layout}) "
                f"and could not be carried over ({exc}); the file is left as it was"
            ) from None
        self.migrated = Migrated(old, layout, backup, dump.counts())
        log.warning("graph store %s: carried layout %s over to %s (%s); the old file is %s",
                    self.path, old, layout, ", ".join(f"{k} {v}" for k, v in self.migrated.counts.items()), backup)

    def _acquire_file_lock(self) -> None:
        fd = os.open(f"{self.path}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StoreError(f"the graph store {self.path} is already open (by this or another process)") from None
        except BaseException:
            os.close(fd)
            raise
        self._lock_file = fd

    def _apply_schema(self) -> None:
        for stmt in graph_schema.statements():
            self.conn.execute(stmt)
        # Kuzu table names are case-insensitive and IF NOT EXISTS skips silently, so
        # check that every table exists with the expected kind.
        tables = {name.lower(): kind for name, kind in migrate.tables(self.conn).items()}
        for names, kind in ((graph_schema.node_tables(), "NODE"), (graph_schema.rel_tables(), "REL")):
            for name in names:
                if tables.get(name.lower()) != kind:
                    raise StoreError(f"{self.path}: table {name} is missing or not a {kind} table")
        layout = current_layout()
        meta = self.fetch("meta_get", _MetaRow, {"key": "schema"})
        if not meta:
            self.exec("meta_set", {"key": "schema", "value": layout})
        elif meta[0].value != layout:
            raise StoreError(
                f"{self.path} was written with another table layout ({meta[0].value}, this program "
                f"has {layout}); use another data directory"
            )

    def close(self) -> None:
        """Checkpoint and close the database. Safe to call twice."""
        with self.lock, self.query_lock:
            if self._closed:
                return
            self._closed = True
            try:
                self.conn.execute("CHECKPOINT")
            except KUZU_ERRORS:
                pass  # the write-ahead log is replayed at the next start
            self._prepared.clear()
            self._release()

    def _release(self) -> None:
        self._close_engine()
        if self._lock_file is not None:
            os.close(self._lock_file)  # closing the descriptor drops the flock
            self._lock_file = None

    @property
    def closed(self) -> bool:
        return self._closed

    def check_open(self) -> None:
        if self._closed:
            raise StoreError("the graph store is closed")

    @contextmanager
    def session(self) -> Iterator[None]:
        """Hold :attr:`lock` on an open database."""
        with self.lock:
            self.check_open()
            yield

    # -- named statements (call with :attr:`lock` held) ----------------------------------

    def statement(self, name: str) -> tuple[kuzu.PreparedStatement, frozenset[str]]:
        """The compiled query ``name`` of :mod:`queries` and the parameters it uses."""
        entry = self._prepared.get(name)
        if entry is None:
            text = queries.load(name)
            ps = kuzu.PreparedStatement(self.conn, text)
            if not ps.is_success():
                raise StoreError(f"query {name!r} does not compile: {ps.get_error_message()}")
            entry = (ps, frozenset(_PARAM_REF.findall(text)))
            self._prepared[name] = entry
        return entry

    def exec(self, name: str, params: dict[str, Any] | None = None) -> Any:
        """Run the query ``name`` with the parameters it uses (others are dropped)."""
        ps, used = self.statement(name)
        try:
            return self.conn.execute(ps, {k: v for k, v in (params or {}).items() if k in used})
        except KUZU_ERRORS as exc:
            raise translate(exc, name) from None

    def fetch(
        self,
        name: str,
        row_type: type[R],
        params: dict[str, Any] | None = None,
        *,
        convert: Mapping[str, Callable[[Any], Any]] | None = None,
    ) -> list[R]:
        """Every row of the query ``name`` as ``row_type``, read by column name (see
        :func:`read_rows`)."""
        result = self.exec(name, params)
        try:
            return read_rows(row_type, result.get_column_names(), result.get_all(), what=name, convert=convert)
        finally:
            result.close()

    @contextmanager
    def transaction(self) -> Iterator[None]:
        """One write transaction; any error rolls everything back."""
        try:
            self.conn.execute("BEGIN TRANSACTION")
        except RuntimeError as exc:
            raise translate(exc, "BEGIN") from None
        try:
            yield
        except BaseException:
            try:
                self.conn.execute("ROLLBACK")
            except RuntimeError:
                pass  # Kuzu already rolled back when the statement failed
            raise
        try:
            self.conn.execute("COMMIT")
        except RuntimeError as exc:
            try:
                self.conn.execute("ROLLBACK")
            except RuntimeError:
                pass
            raise translate(exc, "COMMIT") from None

    def maybe_checkpoint(self) -> None:
        """Checkpoint when the write-ahead log is large and no operator query runs."""
        try:
            wal = os.path.getsize(f"{self.path}.wal")
        except OSError:
            return
        if wal < self.checkpoint_bytes:
            return
        if not self.query_lock.acquire(blocking=False):
            return  # an operator query is running; try after the next write
        try:
            self.conn.execute("CHECKPOINT")
        except RuntimeError:
            pass  # retried after the next write
        finally:
            self.query_lock.release()


@dataclasses.dataclass(frozen=True, slots=True)
class _MetaRow:
    value: str


@dataclasses.dataclass(frozen=True, slots=True)
class CountRow:
    """``RETURN count(...) AS n``."""

    n: int


__all__ = ["Database", "DATABASE_FILE", "KUZU_ERRORS", "CountRow", "database_path", "read_rows", "translate"]
