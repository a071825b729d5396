"""Fixtures of the graph store tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from service.graph.sandbox import DEFAULT_MAX_BYTES
from service.graph.sandbox_worker import DEFAULT_MEMORY_MB
from service.graph.store import GraphStore


@pytest.fixture
def store(tmp_path, catalog) -> Iterator[GraphStore]:
    """A fresh store (retention 50 snapshots) with the default catalog, closed after the
    test; its operator queries run in one worker process (the store's default is two),
    which starts at the first query."""
    s = GraphStore(tmp_path / "data" / "graph.kuzu", retention=50)
    s.operator.configure(workers=1, memory_mb=DEFAULT_MEMORY_MB, max_bytes=DEFAULT_MAX_BYTES)
    s.catalog.seed(catalog.values())
    yield s
    s.close()
