"""Fixtures of the integration tests: real ``graspstrat serve`` processes
(:class:`tests.doubles.server.ServerProcess`)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.doubles.server import ServerProcess


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """A running service (no token) with a fresh data directory, shared by the test
    modules that read, plan and query but never change the cell: no orders, no new
    scene, and a catalog entry a test adds it deletes again. Its tests run on one
    xdist worker (tests/conftest.py groups them), so it starts once."""
    srv = ServerProcess(tmp_path_factory.mktemp("srv") / "data").start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="session")
def orders_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """A running service (no token, access and order lines logged) with a fresh data
    directory, shared by the test modules whose tests run orders, which change the
    cell that :func:`server`'s tests see. A test here may find other tests' orders in
    the queue and in the lists, and fewer objects in the bin than the scene had."""
    srv = ServerProcess(tmp_path_factory.mktemp("orders") / "data", log_level="info").start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture
def own_server(tmp_path: Path) -> Iterator[ServerProcess]:
    """A running service of its own for a test that changes what other tests see
    (the cell's ground truth, the catalog) or stops and starts it again."""
    srv = ServerProcess(tmp_path / "data").start()
    try:
        yield srv
    finally:
        srv.stop()
