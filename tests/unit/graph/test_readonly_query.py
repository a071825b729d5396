"""Operator queries: read-only whatever the text, with time, row and parameter limits."""

from __future__ import annotations

import json
import math
import threading
import time

import pytest

from service.domain.order import Order, OrderItem
from service.errors import QueryRefused, ValidationError
from service.graph import GraphStore
from service.bench.store import synthetic_world_model
from service.graph import readonly, sandbox
from service.graph.sandbox import DEFAULT_MAX_BYTES
from service.graph.sandbox_worker import DEFAULT_MEMORY_MB
from service.graph.readonly import GuardRefused, check_read_only, to_json, tokenize

LONG_QUERY = (
    "UNWIND range(1, 100000) AS i UNWIND range(1, 100000) AS j "
    "WITH i, j WHERE (i * j) % 7 = 3 RETURN count(*)"
)

HOSTILE = [
    "CREATE (:Object {uid: 'evil'})",
    "MATCH (n:Object) SET n.x = 1.0",
    "MATCH (n) /* x */ SET n.x=1",
    "match (n:Object) set n.x = 1.0",
    "MATCH (n:Object) SeT n.x = 1.0",
    "MATCH (n:Object) SET n.`x` = 1.0",
    "OPTIONAL MATCH (n:Object) SET n.x = 1.0",
    "MATCH (n:Object) WITH n, 1SET n.x = 2.0",
    "MATCH (n:Object) DELETE n",
    "MATCH (n:Object) DETACH DELETE n",
    "MATCH (n:Object) REMOVE n.x",
    "MERGE (n:GraphMeta {key: 'evil'})",
    "MATCH (n) RETURN n; MATCH (n) DETACH DELETE n",
    "RETURN 1; RETURN 2",
    "RETURN 1;;",
    "BEGIN TRANSACTION",
    "MATCH (n) RETURN n COMMIT",
    "COMMIT",
    "ROLLBACK",
    "CHECKPOINT",
    "DROP TABLE Object",
    "ALTER TABLE Object ADD evil STRING",
    "COPY Object FROM '/tmp/evil.csv'",
    "EXPORT DATABASE '/tmp/evil-export'",
    "IMPORT DATABASE '/tmp/evil-export'",
    "ATTACH '/tmp/evil.kuzu' AS evil (dbtype kuzu)",
    "DETACH evil",
    "USE evil",
    "LOAD FROM '/etc/passwd' RETURN *",
    "LOAD EXTENSION json",
    "INSTALL json",
    "UNINSTALL json",
    "CALL threads = 1",
    "CALL clear_warnings() RETURN *",
    "CALL project_graph('g', ['Object'], []) RETURN *",
    "CALL create_fts_index('Object', 'evil', ['id'])",
    "CALL read_csv('/etc/passwd') RETURN *",
    "CREATE MACRO evil(x) AS x + 1",
    "CREATE SEQUENCE evil",
    "RETURN nextval('evil')",
    "COMMENT ON TABLE Object IS 'evil'",
    "EXPLAIN CREATE (:Object {uid: 'evil'})",
    "RETURN 1 /* quirk **/ SET",
    "RETURN 1 // x\rCREATE (:Object {uid: 'evil'})",
    "MATCH (n) WHERE n.id = 'unterminated RETURN n",
    "MATCH (n) RETURN n.`unterminated",
    "MATCH (n:Object) RETURN n \uff33\uff25\uff34 n.x = 1",
    "UNWIND range(1, 1000000000) AS i RETURN count(*)",
    "RETURN size(range(1, 10))",
    "UNWIND range(1, $n) AS i RETURN i",
    "RETURN repeat('x', 1000000000)",
    "RETURN lpad('x', 1000000000, 'y')",
    "",
    "  ;",
    "// only a comment",
    "x" * 20_000,
]


def _filled_store(path, catalog) -> GraphStore:
    s = GraphStore(path)
    s.catalog.seed(catalog.values())
    s.snapshots.save(synthetic_world_model(12, seed=3, snapshot_id="wm-1"))
    s.orders.save(Order(id="o-1", state="running", items=(OrderItem(0, "apple"),)))
    s.orders.append_event("o-1", "queued", {"note": "CREATE stays a string"})
    return s


@pytest.fixture(scope="module")
def store(tmp_path_factory, catalog):
    """One store for the module: every test here leaves it unchanged (and most check it)."""
    s = _filled_store(tmp_path_factory.mktemp("ro") / "graph.kuzu", catalog)
    yield s
    s.close()


@pytest.fixture
def own_store(tmp_path, catalog):
    s = _filled_store(tmp_path / "graph.kuzu", catalog)
    yield s
    s.close()


def fingerprint(store: GraphStore) -> tuple:
    rows = store.operator.run(
        "MATCH (o:Object) RETURN o.uid, o.x, o.y, o.vision_score ORDER BY o.uid", row_limit=10_000
    )["rows"]
    rels = store.operator.run("MATCH ()-[r]->() RETURN label(r), count(*) ORDER BY label(r)")["rows"]
    meta = store.operator.run("MATCH (m:GraphMeta) RETURN m.key, m.value ORDER BY m.key")["rows"]
    return tuple(sorted(store.node_counts().items())), json.dumps(rows), json.dumps(rels), json.dumps(meta)


@pytest.mark.parametrize("cypher", HOSTILE)
def test_hostile_queries_are_refused_and_change_nothing(store, cypher):
    before = fingerprint(store)
    with pytest.raises(QueryRefused):
        store.operator.run(cypher, {"n": 10})
    assert fingerprint(store) == before


def test_refusals_name_the_reason():
    with pytest.raises(QueryRefused, match="'SET' at offset 18"):
        check_read_only("MATCH (n) /* x */ SET n.x=1")
    with pytest.raises(QueryRefused, match="only one statement"):
        check_read_only("RETURN 1; RETURN 2")
    with pytest.raises(QueryRefused, match="CALL 'threads'"):
        check_read_only("CALL threads = 1")
    with pytest.raises(QueryRefused, match="spans 1000000 values"):
        check_read_only("UNWIND range(1, 1000000) AS i RETURN i")


def test_the_read_only_transaction_is_a_second_line_of_defence(store):
    """Even a write that got past the text checks cannot change the database: the
    query worker's engine opens it read-only."""
    from service.graph.sandbox_worker import _Engine

    before = fingerprint(store)
    engine = _Engine(256)
    replica = str(store.operator.start().replica())
    for cypher in ("CREATE (:GraphMeta {key: 'evil', value: 'x'})", "MATCH (m:GraphMeta) SET m.value = 'x'",
                   "MATCH (n:Object) DETACH DELETE n"):
        answer = engine.execute(replica, cypher, {}, timeout_s=5.0, row_limit=10, max_bytes=1 << 20)
        assert "read-only" in answer["refused"]
    assert fingerprint(store) == before
    assert store.operator.run("RETURN 1")["rows"] == [[1]]  # the connection is still usable


WRITES = [
    "CREATE (:GraphMeta {key: 'evil', value: 'x'})",
    "MERGE (:GraphMeta {key: 'evil', value: 'x'})",
    "MATCH (m:GraphMeta) SET m.value = 'x'",
    "MATCH (n:Object) DETACH DELETE n",
    "MATCH (a) MERGE (b:GraphMeta {key: 'evil'})",
]


@pytest.mark.parametrize(("cypher", "layer", "keyword"), [
    (WRITES[0], "first_word", "CREATE"), (WRITES[1], "first_word", "MERGE"), (WRITES[2], "keyword", "SET"),
    (WRITES[3], "keyword", "DETACH"), (WRITES[4], "keyword", "MERGE"),
])
def test_with_both_layers_the_guard_refuses_first(store, cypher, layer, keyword):
    before = fingerprint(store)
    with pytest.raises(GuardRefused) as exc:
        store.operator.run(cypher)
    assert (exc.value.layer, exc.value.keyword) == (layer, keyword)
    assert fingerprint(store) == before


def test_without_the_text_guard_the_query_worker_still_refuses_load_from(store, tmp_path):
    """The worker's plan check is a second line of defence: a file read that got past
    the text guard is refused by the engine before it runs (a READ ONLY transaction
    alone would let it read the file)."""
    from service.graph.sandbox_worker import _Engine

    secret = tmp_path / "secret.csv"
    secret.write_text("top-secret\n")
    engine = _Engine(256)
    replica = str(store.operator.start().replica())
    answer = engine.execute(replica, f"WITH 1 AS i LOAD FROM '{secret}' (header=false) RETURN *", {},
                            timeout_s=5.0, row_limit=10, max_bytes=1 << 20)
    assert answer.get("refused")
    assert "top-secret" not in repr(answer)


def test_the_guard_refuses_load_from_before_the_database_sees_it(store, tmp_path):
    secret = tmp_path / "secret.csv"
    secret.write_text("top-secret\n")
    with pytest.raises(GuardRefused, match="'LOAD' at offset 12") as exc:
        store.operator.run(f"WITH 1 AS i LOAD FROM '{secret}' (header=false) RETURN *")
    assert (exc.value.layer, exc.value.keyword) == ("keyword", "LOAD")


@pytest.mark.parametrize(
    "cypher",
    [
        "MATCH (n) WHERE n.name = 'CREATE' RETURN n",
        "MATCH (o:Object) WHERE o.id = \"DELETE\" RETURN o.id",
        "MATCH (o:Object) WHERE o.id = 'it\\'s; SET' RETURN o.id",
        "MATCH (o:Object) // SET o.x = 1\nRETURN count(o) AS n",
        "MATCH (o:Object) /* DETACH DELETE o; */ RETURN count(o) AS n",
        "MATCH (o:Object) RETURN o.id AS `CREATE`",
        "MATCH (e:Event) WHERE e.data CONTAINS 'CREATE' RETURN e.kind",
        "CALL show_tables() RETURN name",
        "CALL table_info('Object') RETURN *",
        "EXPLAIN MATCH (o:Object) RETURN o.id",
        "MATCH (o:Object) RETURN count(o);",
        "UNWIND range(1, 10) AS i RETURN sum(i)",
    ],
)
def test_read_queries_that_look_dangerous_are_allowed(store, cypher):
    before = fingerprint(store)
    out = store.operator.run(cypher)
    assert isinstance(out["columns"], list) and isinstance(out["rows"], list)
    json.dumps(out)
    assert fingerprint(store) == before


def test_queries_with_params_return_rows(store):
    out = store.operator.run(
        "MATCH (o:Object) WHERE o.snapshot_id = $sid AND o.type IN $types RETURN o.id, o.type ORDER BY o.id",
        {"sid": "wm-1", "types": ["apple", "banana"]},
    )
    assert out["columns"] == ["o.id", "o.type"]
    assert out["rows"] and all(t in ("apple", "banana") for _, t in out["rows"])
    assert out["rows"] == sorted(out["rows"])
    assert out["truncated"] is False
    assert store.operator.run("MATCH (e:Event) RETURN e.kind")["rows"] == [["queued"]]
    # a string that mentions a keyword is data, not code
    found = store.operator.run("MATCH (e:Event) WHERE e.data CONTAINS $w RETURN e.seq", {"w": "CREATE"})
    assert found["rows"] == [[1]]


def test_values_are_plain_json(store):
    out = store.operator.run(
        "MATCH p = (o:Object)-[:VIA*1..5]->(g:Grasp) "
        "RETURN o, g.grasp_pose, p, date('2024-01-02'), timestamp('2024-01-02 03:04:05'), "
        "interval('2 hours'), 1.0 / 0.0, id(o) LIMIT 1"
    )
    node, pose, path, day, ts, span, inf, oid = out["rows"][0]
    assert node["_type"] == "node" and node["_label"] == "Object" and ":" in node["_id"]
    assert set(pose) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert path["_type"] == "path" and path["nodes"][0]["_label"] == "Object"
    assert path["nodes"][-1]["_label"] == "Grasp" and all(r["_label"] == "VIA" for r in path["rels"])
    assert (day, ts, span, inf) == ("2024-01-02", "2024-01-02T03:04:05", 7200.0, None)
    assert oid == node["_id"]
    json.dumps(out, allow_nan=False)


def test_row_limit(store):
    out = store.operator.run("UNWIND range(1, 5000) AS i RETURN i", row_limit=100)
    assert [r[0] for r in out["rows"]] == list(range(1, 101)) and out["truncated"] is True
    out = store.operator.run("UNWIND range(1, 5000) AS i RETURN i", row_limit=5000)
    assert len(out["rows"]) == 5000 and out["truncated"] is False
    with pytest.raises(ValidationError) as exc:
        store.operator.run("RETURN 1", row_limit=0)
    assert exc.value.field == "row_limit"


@pytest.mark.slow
def test_time_limit_cuts_a_long_query(store):
    with pytest.raises(QueryRefused, match="time limit of 0.3 s"):
        store.operator.run(LONG_QUERY, timeout_s=0.3)
    assert store.operator.run("RETURN 2")["rows"] == [[2]]  # the next query runs normally
    with pytest.raises(ValidationError) as exc:
        store.operator.run("RETURN 1", timeout_s=math.inf)
    assert exc.value.field == "timeout_s"


@pytest.mark.slow
def test_a_worker_that_starts_slowly_does_not_use_up_the_time_limit(store, monkeypatch):
    """A query worker that takes 1.5 s to start (a loaded machine) still gives a
    query with a 1 s limit its whole second."""
    real_popen = sandbox.subprocess.Popen

    def slow_start(cmd, **kwargs):
        delayed = [cmd[0], "-c", "import sys, time, runpy; time.sleep(1.5); sys.argv = sys.argv[:1] + "
                   f"{cmd[3:]!r}; runpy.run_module('service.graph.sandbox_worker', run_name='__main__')"]
        return real_popen(delayed, **kwargs)

    monkeypatch.setattr(sandbox.subprocess, "Popen", slow_start)
    store.operator.configure(workers=1, memory_mb=DEFAULT_MEMORY_MB, max_bytes=DEFAULT_MAX_BYTES)
    assert store.operator.run("RETURN 41 + 1 AS n", timeout_s=1.0)["rows"] == [[42]]


@pytest.mark.slow
def test_a_slow_operator_query_does_not_block_planning(own_store):
    """An operator query runs in a worker process: while it runs for its whole 6 s
    limit, the store saves and reads a world model."""
    store = own_store
    outcome: list[BaseException] = []
    store.operator.run("RETURN 1")  # the worker pool and its replica are up

    def slow() -> None:
        try:
            store.operator.run(LONG_QUERY, timeout_s=6.0)
        except BaseException as exc:  # the time limit ends it: reported below
            outcome.append(exc)

    t = threading.Thread(target=slow)
    t.start()
    try:
        time.sleep(1.0)  # the query is in its worker now, 5 s before its limit
        assert t.is_alive()
        wm = synthetic_world_model(12, seed=9, snapshot_id="wm-during-query")
        store.snapshots.save(wm)
        assert len(store.snapshots.grasp_nodes(wm.id)) == len(wm.grasps)
        assert t.is_alive()  # the save finished while the operator query still ran
    finally:
        t.join()
    assert len(outcome) == 1 and isinstance(outcome[0], QueryRefused)
    assert "time limit of 6 s" in str(outcome[0])


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"x": math.nan}, "params.x"),
        ({"x": [1.0, math.inf]}, "params.x[1]"),
        ({"x": 2**70}, "params.x"),
        ({"bad name": 1}, "params.bad name"),
        ({"x": {"a": {"b": {"c": {"d": {"e": 1}}}}}}, "params.x.a.b.c.d"),
        ({"x": object()}, "params.x"),
        ({"x": list(range(5000))}, "params.x"),
        ({"x": "y" * 70_000}, "params"),
        ([1, 2], "params"),
    ],
)
def test_bad_params_are_refused(store, params, field):
    with pytest.raises(ValidationError) as exc:
        store.operator.run("RETURN $x", params)
    assert exc.value.field == field


@pytest.mark.slow
def test_kuzu_errors_come_back_as_refusals(store):
    with pytest.raises(QueryRefused, match="Parser exception"):
        store.operator.run("MATCH (o:Object RETURN o")
    with pytest.raises(QueryRefused, match="Binder exception"):
        store.operator.run("MATCH (o:NoSuchTable) RETURN o")
    with pytest.raises(QueryRefused):
        store.operator.run("RETURN $x", {"x": [1, "mixed"]})
    with pytest.raises(QueryRefused, match="Binder exception"):
        store.operator.run("RETURN 1 + 'a'")
    assert store.operator.run("RETURN 3")["rows"] == [[3]]


def test_tokenizer_skips_literals_and_comments():
    toks = tokenize("MATCH (n) WHERE n.a = 'it\\'s SET' AND n.`we``ird` = \"DELETE\" // CREATE\nRETURN /* DROP */ n")
    words = [t.text for t in toks if t.kind == "word"]
    assert words == ["MATCH", "n", "WHERE", "n", "a", "AND", "n", "RETURN", "n"]
    kinds = [t.kind for t in toks]
    assert kinds.count("string") == 2 and kinds.count("name") == 1
    assert [t.text for t in tokenize("RETURN 1SET")] == ["RETURN", "1", "SET"]
    assert [t.text for t in tokenize("RETURN $p1, 1.5e3")] == ["RETURN", "$p1", ",", "1.5e3"]


def test_to_json_converts_what_kuzu_returns():
    node = {"_id": {"offset": 3, "table": 1}, "_label": "Object", "x": float("nan"), "tags": ["a"]}
    rel = {"_src": {"offset": 3, "table": 1}, "_dst": {"offset": 4, "table": 1}, "_id": {"offset": 0, "table": 9},
           "_label": "NEIGHBOUR", "magnitude": 0.1}
    assert to_json(node) == {"_type": "node", "_id": "1:3", "_label": "Object", "x": None, "tags": ["a"]}
    assert to_json(rel) == {"_type": "rel", "_src": "1:3", "_dst": "1:4", "_id": "9:0", "_label": "NEIGHBOUR",
                            "magnitude": 0.1}
    assert to_json({"_nodes": [node], "_rels": [rel]})["_type"] == "path"
    assert to_json(b"\x01\xff") == "01ff"
    assert to_json({1: (1, 2)}) == {"1": [1, 2]}
