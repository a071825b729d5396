"""Fixtures of the capability map tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from service.capability import CapabilityMap, load_map_file, shipped_map_path


@pytest.fixture(scope="session")
def cmap() -> CapabilityMap:
    """The shipped map of the reference cell, read from the package (read-only: one
    per worker)."""
    return load_map_file(shipped_map_path())


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The capability cache folder of GRASPSTRAT_CACHE_DIR (empty)."""
    monkeypatch.setenv("GRASPSTRAT_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "capability"
