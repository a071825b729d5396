"""Carry a database's durable records over to the current table layout.

A database written by another version of the program (its ``GraphMeta`` ``schema``
value differs from this program's layout) is migrated when it is opened
(:meth:`service.graph.connection.Database`):

1. the durable tables (:data:`DURABLE_TABLES`: the object database, orders, attempts,
   events) and the relations between them are read from the old file;
2. the old file and its write-ahead log are renamed to
   ``<file>.layout-<old version>-<unix time>.bak`` (kept, never deleted here);
3. a new file is created with the current layout and the rows are written back in one
   transaction, each property whose column still exists (a column new to the layout
   reads NULL, its default; a column the layout dropped is left behind in the backup).

World-model snapshots are not carried over: they record past planning iterations and
are rebuilt at the next plan. Attempts keep the grasp and snapshot ids among their
properties but lose their edges to the snapshot nodes. If any step fails, the new file
is removed, the old one is put back and the error names the table.

Table and column names in the statements below come from the program's own DDL and
from the engine's catalogue, never from a request; every value is a parameter.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import kuzu

#: Node tables whose rows outlive a change of layout, in the order they are written.
DURABLE_TABLES: tuple[str, ...] = ("CatalogEntry", "CustomerOrder", "Attempt", "Event")

#: Node table and key of the store's own metadata.
META_TABLE, LAYOUT_KEY = "GraphMeta", "schema"


@dataclass(frozen=True)
class Relation:
    """A relation table between two durable node tables, with their primary keys."""

    name: str
    source: str
    target: str
    source_key: str
    target_key: str


@dataclass
class Dump:
    """The durable content of a database.

    Attributes:
        rows: node table → its rows, each a ``{property: value}`` dict.
        edges: relation table name → ``(source key, target key)`` pairs.
    """

    rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    edges: dict[str, list[tuple[Any, Any]]] = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        """Rows per node table and edges per relation table."""
        return {**{t: len(r) for t, r in self.rows.items()}, **{t: len(e) for t, e in self.edges.items()}}


class MigrationError(RuntimeError):
    """A migration step failed; the message names the table."""


def _all(conn: kuzu.Connection, statement: str, params: Mapping[str, Any] | None = None) -> list[list[Any]]:
    result = conn.execute(statement, dict(params or {}))
    try:
        return result.get_all()
    finally:
        result.close()


def tables(conn: kuzu.Connection) -> dict[str, str]:
    """Table name → kind (``NODE`` or ``REL``) of the database."""
    return {str(name): str(kind) for name, kind in _all(conn, "CALL show_tables() RETURN name, type")}


def stored_layout(conn: kuzu.Connection) -> str | None:
    """The layout recorded in the database, None for a new database (no metadata yet)."""
    if tables(conn).get(META_TABLE) != "NODE":
        return None
    rows = _all(conn, f"MATCH (m:{META_TABLE}) WHERE m.key = $key RETURN m.value", {"key": LAYOUT_KEY})
    return str(rows[0][0]) if rows else None


def columns(conn: kuzu.Connection, table: str) -> tuple[str, ...]:
    """Property names of a node table, in their stored order."""
    return tuple(str(row[1]) for row in _all(conn, f"CALL table_info('{table}') RETURN *"))


def relations(conn: kuzu.Connection) -> list[Relation]:
    """Relation tables whose two ends are both durable tables."""
    out = []
    for name, kind in tables(conn).items():
        if kind != "REL":
            continue
        for src, dst, src_key, dst_key in _all(conn, f"CALL show_connection('{name}') RETURN *"):
            if src in DURABLE_TABLES and dst in DURABLE_TABLES:
                out.append(Relation(name, str(src), str(dst), str(src_key), str(dst_key)))
    return out


def read_durable(conn: kuzu.Connection) -> Dump:
    """Every row of the durable tables and every edge between them."""
    present = tables(conn)
    dump = Dump()
    for table in DURABLE_TABLES:
        if present.get(table) != "NODE":
            continue
        try:
            nodes = _all(conn, f"MATCH (n:{table}) RETURN n")
        except RuntimeError as exc:
            raise MigrationError(f"reading {table}: {exc}") from None
        dump.rows[table] = [{k: v for k, v in n.items() if not k.startswith("_")} for (n,) in nodes]
    for rel in relations(conn):
        pairs = _all(
            conn,
            f"MATCH (a:{rel.source})-[:{rel.name}]->(b:{rel.target}) RETURN a.{rel.source_key}, b.{rel.target_key}",
        )
        dump.edges[rel.name] = [(a, b) for a, b in pairs]
    return dump


def write_durable(conn: kuzu.Connection, dump: Dump) -> None:
    """Write ``dump`` into a database with the current layout, in one transaction.

    A property is written when its column exists in the current layout; NULLs are left
    out. An edge is written when its relation exists with the same two tables.
    """
    present = tables(conn)
    conn.execute("BEGIN TRANSACTION")
    try:
        for table in DURABLE_TABLES:
            rows = dump.rows.get(table, [])
            if not rows:
                continue
            if present.get(table) != "NODE":
                raise MigrationError(f"{table}: the current layout has no such node table")
            _write_rows(conn, table, set(columns(conn, table)), rows)
        current = {r.name: r for r in relations(conn)}
        for name, pairs in dump.edges.items():
            rel = current.get(name)
            if rel is None or not pairs:
                continue
            stmt = _prepare(
                conn,
                f"MATCH (a:{rel.source}), (b:{rel.target}) WHERE a.{rel.source_key} = $a AND "
                f"b.{rel.target_key} = $b CREATE (a)-[:{rel.name}]->(b)",
                name,
            )
            for a, b in pairs:
                _run(conn, stmt, {"a": a, "b": b}, name)
        conn.execute("COMMIT")
    except BaseException:
        try:
            conn.execute("ROLLBACK")
        except RuntimeError:  # pragma: no cover - the transaction is already gone
            pass
        raise


def _write_rows(conn: kuzu.Connection, table: str, known: set[str], rows: Sequence[dict[str, Any]]) -> None:
    prepared: dict[tuple[str, ...], kuzu.PreparedStatement] = {}
    for row in rows:
        names = tuple(k for k in row if k in known and row[k] is not None)
        stmt = prepared.get(names)
        if stmt is None:
            body = ", ".join(f"{k}: ${k}" for k in names)
            stmt = prepared[names] = _prepare(conn, f"CREATE (n:{table} {{{body}}})", table)
        _run(conn, stmt, {k: row[k] for k in names}, table)


def _prepare(conn: kuzu.Connection, text: str, what: str) -> kuzu.PreparedStatement:
    ps = kuzu.PreparedStatement(conn, text)
    if not ps.is_success():
        raise MigrationError(f"writing {what}: {ps.get_error_message()}")
    return ps


def _run(conn: kuzu.Connection, stmt: kuzu.PreparedStatement, params: dict[str, Any], what: str) -> None:
    try:
        conn.execute(stmt, params).close()
    except (RuntimeError, ValueError, TypeError) as exc:
        raise MigrationError(f"writing {what}: {exc}") from None


def database_files(path: Path) -> list[Path]:
    """The database file and its engine side files (write-ahead log, ...), not the
    lock file nor backups."""
    out = [path] if path.exists() else []
    for p in sorted(path.parent.glob(path.name + ".*")):
        if p.suffix not in (".lock", ".bak") and ".layout-" not in p.name:
            out.append(p)
    return out


def backup_name(path: Path, old_layout: str, now: float | None = None) -> Path:
    """Where the old file goes: ``<file>.layout-<old version>-<unix time>.bak``."""
    version = "".join(ch if ch.isalnum() else "_" for ch in old_layout.split("/", 1)[0]) or "unknown"
    return path.with_name(f"{path.name}.layout-{version}-{int(time.time() if now is None else now)}.bak")


def move_aside(path: Path, backup: Path) -> list[tuple[Path, Path]]:
    """Rename the database files to ``backup`` (side files keep their suffix after it);
    returns the ``(from, to)`` pairs, to put them back with :func:`put_back`."""
    moved = []
    for p in database_files(path):
        dest = backup if p == path else backup.with_name(backup.name + p.name[len(path.name):])
        os.replace(p, dest)
        moved.append((p, dest))
    return moved


def put_back(path: Path, moved: Sequence[tuple[Path, Path]]) -> None:
    """Remove whatever was created at ``path`` and rename the moved files back."""
    for p in database_files(path):
        p.unlink(missing_ok=True)
    for src, dest in moved:
        os.replace(dest, src)
