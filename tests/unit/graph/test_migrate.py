"""A database of another table layout is carried over to the current one when opened."""

from __future__ import annotations


import kuzu
import pytest

from service.bench.store import synthetic_world_model
from service.domain.order import Order, OrderItem
from service.errors import StoreError
from service.graph import GraphStore
from service.graph.connection import current_layout


def _old_layout(path, catalog, *, layout: str = "1/0123456789abcdef", also: tuple[str, ...] = ()) -> str:
    """Write a store at ``path`` with orders, attempts, events and a snapshot, then turn
    it into an older layout with the engine itself: the catalog has no ``friction``
    column, orders carry a ``legacy`` column this program dropped, the metadata names
    layout 1; ``also``: more DDL statements run on it."""
    wm = synthetic_world_model(4, seed=3, snapshot_id="wm-old")
    with GraphStore(path) as s:
        s.catalog.seed(catalog.values())
        s.catalog.update("apple", s.catalog.get("apple").model_copy(update={"mass": 0.21}))
        s.snapshots.save(wm)
        s.orders.save(Order(id="o-1", state="running", items=(OrderItem(0, "apple"), OrderItem(1, "mango"))))
        assert s.orders.append_event("o-1", "queued", {"n": 1}) == 1
        assert s.orders.append_event("o-1", "running", {"n": 2}) == 2
        s.orders.record_attempt({"id": "a-1", "order_id": "o-1", "object_id": "apple-1", "grasp_id": "apple-1:top",
                                 "snapshot_id": wm.id, "grasp_type": "top", "outcome": "failure"})
        s.orders.save(Order(id="o-2", state="delivered", items=(OrderItem(0, "banana"),)))
    db = kuzu.Database(str(path))
    conn = kuzu.Connection(db)
    try:
        for stmt in ("ALTER TABLE CatalogEntry DROP friction", "ALTER TABLE CustomerOrder ADD legacy STRING DEFAULT 'x'", *also):
            conn.execute(stmt)
        conn.execute("MATCH (m:GraphMeta) WHERE m.key = 'schema' SET m.value = $v", {"v": layout})
    finally:
        conn.close()
        db.close()
    return layout


def _backups(tmp_path):
    return sorted(p for p in tmp_path.iterdir() if p.name.endswith(".bak"))


@pytest.mark.slow
def test_orders_catalog_and_attempts_are_carried_over(tmp_path, catalog):
    path = tmp_path / "graph.kuzu"
    old = _old_layout(path, catalog)
    with GraphStore(path) as s:
        m = s.database.migrated
        assert m is not None and (m.old_layout, m.new_layout) == (old, current_layout())
        assert m.counts["CatalogEntry"] == len(catalog) and m.counts["CustomerOrder"] == 2
        assert m.counts["ORDER_HAS_EVENT"] == 2 and m.counts["ORDER_HAS_ATTEMPT"] == 1
        assert set(s.catalog.all()) == set(catalog)
        apple = s.catalog.get("apple")
        assert apple.mass == pytest.approx(0.21) and apple.friction is None  # the new column reads its default
        assert s.orders.get("o-1").items == (OrderItem(0, "apple"), OrderItem(1, "mango"))
        assert s.orders.get("o-2").state == "delivered"
        assert [e["seq"] for e in s.orders.events("o-1")] == [1, 2]
        assert s.orders.append_event("o-1", "delivered") == 3  # the event counter goes on
        (attempt,) = s.orders.attempts("o-1")
        assert (attempt["id"], attempt["snapshot_id"], attempt["outcome"]) == ("a-1", "wm-old", "failure")
        assert s.snapshots.list() == []  # snapshots are planning records, rebuilt at the next plan
        s.snapshots.save(synthetic_world_model(3, seed=1, snapshot_id="wm-new"))
        assert [x["id"] for x in s.snapshots.list()] == ["wm-new"]
    (backup,) = _backups(tmp_path)
    assert backup.name.startswith("graph.kuzu.layout-1-")
    old_db = kuzu.Database(str(backup))  # the old file is kept, as it was
    conn = kuzu.Connection(old_db)
    try:
        rows = conn.execute("MATCH (m:GraphMeta) WHERE m.key = $k RETURN m.value", {"k": "schema"}).get_all()
        assert rows == [[old]]
        assert conn.execute("MATCH (s:Snapshot) RETURN count(s)").get_all() == [[1]]
    finally:
        conn.close()
        old_db.close()


@pytest.mark.slow
def test_a_carried_over_store_opens_again_without_migrating(tmp_path, catalog):
    path = tmp_path / "graph.kuzu"
    _old_layout(path, catalog)
    with GraphStore(path):
        pass
    with GraphStore(path) as s:
        assert s.database.migrated is None
        assert s.orders.get("o-1").state == "running"
    assert len(_backups(tmp_path)) == 1


@pytest.mark.slow
def test_a_migration_that_fails_leaves_the_file_as_it_was(tmp_path, catalog):
    path = tmp_path / "graph.kuzu"
    # a column this layout cannot read: text where a number belongs
    _old_layout(path, catalog, also=("ALTER TABLE Attempt DROP stiffness_value",
                                     "ALTER TABLE Attempt ADD stiffness_value STRING DEFAULT 'stiff'"))
    size = path.stat().st_size
    with pytest.raises(StoreError, match="could not be carried over.*Attempt.*left as it was"):
        GraphStore(path)
    assert _backups(tmp_path) == [] and path.stat().st_size == size
    with pytest.raises(StoreError, match="could not be carried over"):  # the lock was released, same answer
        GraphStore(path)
