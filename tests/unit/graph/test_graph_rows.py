"""Rows read by column name, the one-opener lock, and the typed grasp records."""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import dataclass

import pytest

import queries
from service.domain.grasp import GraspRecord
from service.domain.order import Order, OrderItem
from service.errors import StoreError
from service.graph import GraphStore
from service.graph import connection as graph_connection
from service.bench.store import synthetic_world_model
from service.graph.connection import read_rows

_RETURN = re.compile(r"\bRETURN\s+(?:DISTINCT\s+)?(?P<cols>.*?)(?=\s+ORDER\s+BY\b|\s+LIMIT\b|\Z)", re.S)


def _split_columns(text: str) -> list[str]:
    """The items of a RETURN clause, split at commas outside brackets."""
    out, depth, start = [], 0, 0
    for k, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(text[start:k].strip())
            start = k + 1
    out.append(text[start:].strip())
    return out


def _returned(name: str) -> tuple[re.Match, list[str]] | None:
    m = _RETURN.search(queries.load(name))
    return (m, _split_columns(m.group("cols"))) if m else None


def _permuted(name: str) -> str:
    """The query ``name`` with the columns of its RETURN in reverse order."""
    text = queries.load(name)
    m, cols = _returned(name)
    assert len(cols) > 1
    return text[: m.start("cols")] + ", ".join(reversed(cols)) + text[m.end("cols"):]


def test_every_returned_column_is_named():
    returning = [n for n in queries.names() if _returned(n)]
    assert "grasp_nodes" in returning and "order_get" in returning
    for name in returning:
        for col in _returned(name)[1]:
            assert re.search(r"\sAS\s+[a-z_][a-z0-9_]*$", col), f"{name}: column {col!r} has no AS name"


@dataclass(frozen=True)
class _Pair:
    a: int
    b: str


def test_rows_are_read_by_name_whatever_the_column_order():
    assert read_rows(_Pair, ["a", "b"], [[1, "x"]]) == [_Pair(1, "x")]
    assert read_rows(_Pair, ["b", "extra", "a"], [["x", None, 1], ["y", 0, 2]]) == [_Pair(1, "x"), _Pair(2, "y")]
    with pytest.raises(StoreError, match="no column a"):
        read_rows(_Pair, ["b"], [["x"]], what="q")


def _fill(store: GraphStore, catalog) -> str:
    store.catalog.seed(catalog.values())
    wm = synthetic_world_model(10, seed=7, snapshot_id="wm-perm")
    store.snapshots.save(wm)
    store.orders.save(Order(id="o-1", state="running", items=(OrderItem(0, "apple"),), created_at=1.0, updated_at=2.0,
                            extras={"note": "n"}))
    store.orders.append_event("o-1", "queued", {"k": 1}, ts=2.5)
    store.orders.record_attempt({"id": "a-1", "order_id": "o-1", "snapshot_id": wm.id, "started_at": 3.0})
    return wm.id


def _everything(store: GraphStore, sid: str) -> tuple:
    obj = store.snapshots.grasp_nodes(sid)[0].object_id
    return (
        store.catalog.all(),
        store.snapshots.grasp_nodes(sid),
        store.snapshots.neighbours(sid, obj),
        store.snapshots.rejected(sid),
        store.snapshots.list(),
        sorted(store.snapshots.get(sid)["nodes"], key=lambda n: n["id"]),
        store.orders.get("o-1"),
        store.orders.list(),
        store.orders.events("o-1"),
        store.orders.attempts("o-1"),
        store.node_counts(),
    )


@pytest.mark.slow
def test_a_reordered_return_reads_the_same(tmp_path, catalog, monkeypatch):
    with GraphStore(tmp_path / "plain.kuzu") as s:
        sid = _fill(s, catalog)
        expected = _everything(s, sid)
    permuted = {n: _permuted(n) for n in queries.names() if _returned(n) and len(_returned(n)[1]) > 1}
    assert {"grasp_nodes", "grasp_path_poses", "order_get", "event_list", "catalog_all"} <= set(permuted)
    original = queries.load
    monkeypatch.setattr(graph_connection.queries, "load", lambda name: permuted.get(name) or original(name))
    with GraphStore(tmp_path / "permuted.kuzu") as s:
        assert _fill(s, catalog) == sid
        got = _everything(s, sid)
    assert got[1] and got[6].items == (OrderItem(0, "apple"),)
    assert got == expected


def test_stored_grasp_records_equal_those_built_from_the_world_model(tmp_path, catalog):
    wm = synthetic_world_model(14, seed=4, snapshot_id="wm-rec")
    assert any(g.path for g in wm.grasps), "the model should hold grasps with paths"
    with GraphStore(tmp_path / "g.kuzu") as s:
        s.catalog.seed(catalog.values())
        s.snapshots.save(wm)
        stored = s.snapshots.grasp_nodes(wm.id)
    built = sorted((GraspRecord.from_node(g) for g in wm.grasps), key=lambda r: r.id)
    assert stored == built
    assert all(isinstance(r, GraspRecord) for r in stored)


_OPEN_IN_CHILD = """
import sys
from service.errors import StoreError
from service.graph import GraphStore
try:
    GraphStore(sys.argv[1]).close()
except StoreError as exc:
    print("refused:", exc)
else:
    print("opened")
"""


@pytest.mark.slow
def test_another_process_cannot_open_an_open_store(tmp_path):
    path = tmp_path / "graph.kuzu"
    with GraphStore(path):
        out = subprocess.run([sys.executable, "-c", _OPEN_IN_CHILD, str(path)], capture_output=True, text=True, timeout=120)
        assert out.stdout.startswith("refused:") and "already open" in out.stdout, out.stdout + out.stderr
    out = subprocess.run([sys.executable, "-c", _OPEN_IN_CHILD, str(path)], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "opened", out.stdout + out.stderr  # closing released the lock
