"""Operator queries read a replica copied at most once per ``max_staleness_s``."""

from __future__ import annotations

import time

import pytest

from service.domain.order import Order
from service.graph import GraphStore

pytestmark = pytest.mark.slow  # a query worker process and a wait of the staleness bound each


def _orders(store: GraphStore) -> int:
    return store.operator.run("MATCH (o:CustomerOrder) RETURN count(o) AS n")["rows"][0][0]


def test_writes_within_the_bound_are_not_copied_and_show_after_it(tmp_path):
    bound = 4.0
    with GraphStore(tmp_path / "graph.kuzu") as store:
        store.operator.configure(workers=1, memory_mb=512, max_bytes=1 << 20, max_staleness_s=bound)
        sandbox = store.operator.start()
        assert _orders(store) == 0
        copied = time.monotonic()
        store.orders.save(Order(id="o-1", state="queued", items=()))
        store.orders.save(Order(id="o-2", state="queued", items=()))
        seen = _orders(store)
        if time.monotonic() - copied < bound:  # within the bound: the old replica, no new copy
            assert (seen, sandbox.copies) == (0, 1)
        time.sleep(max(0.0, bound - (time.monotonic() - copied)) + 0.05)
        assert _orders(store) == 2  # past the bound the change is copied
        assert sandbox.copies == 2
        assert _orders(store) == 2 and sandbox.copies == 2  # unchanged data: no copy


def test_without_a_bound_every_change_is_copied_for_the_next_query(tmp_path):
    with GraphStore(tmp_path / "graph.kuzu") as store:
        store.operator.configure(workers=1, memory_mb=512, max_bytes=1 << 20)
        sandbox = store.operator.start()
        assert _orders(store) == 0
        store.orders.save(Order(id="o-1", state="queued", items=()))
        assert _orders(store) == 1
        assert _orders(store) == 1 and sandbox.copies == 2
