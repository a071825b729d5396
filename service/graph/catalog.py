"""The catalog in the graph: one ``CatalogEntry`` node per object type, read back as the
domain's :class:`~service.domain.catalog.CatalogEntry` (validated on read)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from service.domain.catalog import CatalogEntry, parse_entry
from service.errors import ConflictError, NotFoundError, ValidationError
from service.graph.connection import CountRow, Database


def _params(e: CatalogEntry) -> dict[str, Any]:
    """The query parameters of an entry (every field; ``friction`` None when it gives none)."""
    return e.model_dump(mode="json")


@dataclass(frozen=True, slots=True)
class _TypeRow:
    type: str


class CatalogStore:
    """Catalog entries, by type (see :class:`~service.domain.catalog.CatalogEntry`).

    :meth:`all` answers from the entries it read last until this store writes the
    catalog again (every plan asks for it): the database file is open in this one
    store (an OS lock keeps other writers out), so nothing else changes it. Answering
    from those entries takes no lock, so a plan never waits behind a snapshot being
    written; a write drops them (under the database lock) before it changes the
    catalog and reads the catalog again after it.
    """

    def __init__(self, db: Database) -> None:
        self._db = db
        self._all: dict[str, CatalogEntry] | None = None  # set under the database lock

    def seed(self, entries: Iterable[CatalogEntry]) -> int:
        """Store ``entries`` if the catalog is empty; return how many were stored."""
        rows = [_params(_as_entry(e, f"entries[{i}]")) for i, e in enumerate(entries)]
        types = [r["type"] for r in rows]
        if len(set(types)) != len(types):
            raise ValidationError("entries", "duplicate catalog types")
        with self._db.session():
            if self._db.fetch("catalog_count", CountRow)[0].n > 0 or not rows:
                return 0
            self._all = None
            self._db.exec("catalog_create", {"rows": rows})
            self._reread()
            return len(rows)

    def all(self) -> dict[str, CatalogEntry]:
        """Every catalog entry, by type (a new dict; the entries are frozen)."""
        known = self._all  # one reference read: the entries as of the last write
        if known is not None:
            self._db.check_open()
            return dict(known)
        with self._db.session():
            if self._all is None:
                self._reread()
            return dict(self._all or {})

    def _reread(self) -> None:
        """Read the entries :meth:`all` answers from (call with the database lock held)."""
        self._all = {e.type: e for e in self._db.fetch("catalog_all", CatalogEntry)}

    def count(self) -> int:
        with self._db.session():
            return int(self._db.fetch("catalog_count", CountRow)[0].n)

    def get(self, type_: str) -> CatalogEntry:
        """One catalog entry; :class:`NotFoundError` when the type is unknown."""
        with self._db.session():
            found = self._db.fetch("catalog_get", CatalogEntry, {"type": str(type_)})
        if not found:
            raise NotFoundError(f"no catalog entry of type {type_!r}")
        return found[0]

    def create(self, entry: CatalogEntry | dict) -> CatalogEntry:
        """Add an entry; :class:`ConflictError` when its type exists."""
        entry = _as_entry(entry, "")
        with self._db.session():
            if self._db.fetch("catalog_get", CatalogEntry, {"type": entry.type}):
                raise ConflictError(f"catalog type {entry.type!r} already exists")
            self._all = None
            self._db.exec("catalog_create", {"rows": [_params(entry)]})
            self._reread()
        return entry

    def update(self, type_: str, entry: CatalogEntry | dict) -> CatalogEntry:
        """Replace the entry of ``type_``; the entry's own type must be ``type_``."""
        entry = _as_entry(entry, "")
        if entry.type != type_:
            raise ValidationError("type", f"the entry's type {entry.type!r} does not match {type_!r}")
        with self._db.session():
            self._all = None
            if not self._db.fetch("catalog_update", _TypeRow, _params(entry)):
                raise NotFoundError(f"no catalog entry of type {type_!r}")
            self._reread()
        return entry

    def delete(self, type_: str) -> None:
        """Delete an entry; objects of stored snapshots keep their ``type`` property."""
        with self._db.session():
            if not self._db.fetch("catalog_get", CatalogEntry, {"type": str(type_)}):
                raise NotFoundError(f"no catalog entry of type {type_!r}")
            self._all = None
            self._db.exec("catalog_delete", {"type": str(type_)})
            self._reread()


def _as_entry(entry: Any, field: str) -> CatalogEntry:
    if isinstance(entry, CatalogEntry):
        return entry
    if isinstance(entry, dict):
        return parse_entry(entry)
    raise ValidationError(field or "entry", "must be a catalog entry")
