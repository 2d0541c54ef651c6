"""Settings of the service, from the environment (prefix ``SHM_``).

Variables (defaults in brackets):

- ``SHM_DATABASE_URL`` [``sqlite:///<cwd>/shm.db``]: SQLAlchemy URL, e.g.
  ``postgresql+psycopg://user@host/db``.
- ``SHM_API_KEYS`` [empty = open]: ``key:scope,key:scope``, scope ``read``,
  ``write`` or ``admin``.
- ``SHM_PUBLIC_READ`` [false]: with keys configured, let GET through without a key.
- ``SHM_MAX_BODY_BYTES`` [64 MiB]: largest request body (413 above).
- ``SHM_INGEST_DIR`` [unset]: folder scanned for field logs and record files.
- ``SHM_INGEST_INTERVAL_S`` [30]: seconds between scans.
- ``SHM_WINDOW_S`` [16]: window length cut from field logs.
- ``SHM_DASK_ADDRESS`` [unset]: e.g. ``tcp://scheduler:8786``; jobs go to Dask.
- ``SHM_JOB_WORKERS`` [1]: processes of the local job pool.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

SCOPES = ("read", "write", "admin")
"""Scopes in increasing power; a key's scope includes the ones before it."""


class Settings(BaseSettings):
    """Service settings; every field is ``SHM_<FIELD>`` in the environment."""

    model_config = SettingsConfigDict(env_prefix="SHM_", extra="ignore")

    database_url: str = Field(default_factory=lambda: f"sqlite:///{Path.cwd() / 'shm.db'}")
    api_keys: str = ""
    public_read: bool = False
    max_body_bytes: int = 64 * 1024 * 1024
    ingest_dir: Path | None = None
    ingest_interval_s: float = 30.0
    window_s: float = 16.0
    dask_address: str | None = None
    job_workers: int = 1

    @field_validator("database_url")
    @classmethod
    def _driver(cls, value: str) -> str:
        """``postgresql://`` / ``postgres://`` URLs use psycopg 3 (the driver installed)."""
        for prefix in ("postgresql://", "postgres://"):
            if value.startswith(prefix):
                return "postgresql+psycopg://" + value[len(prefix) :]
        return value

    @field_validator("api_keys")
    @classmethod
    def _check_keys(cls, value: str) -> str:
        parse_api_keys(value)
        return value

    @field_validator("ingest_interval_s", "window_s")
    @classmethod
    def _positive(cls, value: float) -> float:
        if not value > 0:
            raise ValueError("must be > 0")
        return value

    @field_validator("ingest_dir", "dask_address", mode="before")
    @classmethod
    def _empty_is_none(cls, value: object) -> object:
        return None if value == "" else value

    @property
    def keys(self) -> dict[str, str]:
        """API key -> scope."""
        return parse_api_keys(self.api_keys)


def parse_api_keys(text: str) -> dict[str, str]:
    """``"k1:read,k2:write"`` -> ``{"k1": "read", "k2": "write"}`` (scope defaults to read)."""
    out: dict[str, str] = {}
    for item in text.replace("\n", ",").split(","):
        item = item.strip()
        if not item:
            continue
        key, _, scope = item.partition(":")
        key, scope = key.strip(), (scope.strip() or "read")
        if scope not in SCOPES:
            raise ValueError(f"API key scope {scope!r} unknown (use {', '.join(SCOPES)})")
        if len(key) < 8:
            raise ValueError("API keys must be at least 8 characters")
        out[key] = scope
    return out


@lru_cache
def get_settings() -> Settings:
    """The settings of this process (read once; tests build their own ``Settings``)."""
    return Settings()
