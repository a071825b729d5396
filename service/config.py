"""Typed settings from the environment (``GRASPSTRAT_*``) and command-line flags.

One :class:`Settings` object, validated at start and reached through
:func:`get_settings` (cached) so tests can override it.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import platformdirs
from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


def default_data_dir() -> Path:
    return Path(platformdirs.user_data_dir("graspstrat"))


class Settings(BaseSettings):
    """Settings of the CLI and the service.

    Attributes:
        data_dir: where the embedded graph database and service state live.
        retention: world-model snapshots kept in the graph (older ones are pruned).
    """

    model_config = SettingsConfigDict(env_prefix="GRASPSTRAT_", extra="ignore")

    data_dir: Path = Field(default_factory=default_data_dir)
    retention: int = Field(default=200, ge=1, le=100_000)

    @field_validator("data_dir")
    @classmethod
    def _expand(cls, v: Path) -> Path:
        return Path(v).expanduser()


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
