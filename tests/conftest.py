"""Shared fixtures: the default catalog and the reference scenes shipped with the package."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest

from service.domain.catalog import load_default_catalog

SCENARIOS = resources.files("service.data").joinpath("scenarios")


def scenario_path(name: str) -> Path:
    return Path(str(SCENARIOS.joinpath(f"{name}.json")))


def load_scenario(name: str) -> dict:
    return json.loads(scenario_path(name).read_text())


@pytest.fixture(scope="session")
def catalog():
    return load_default_catalog()
