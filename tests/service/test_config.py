"""service/config.py: settings from the environment, API keys, database URLs."""

from __future__ import annotations

import pytest

from service.config import Settings, parse_api_keys

KEYS = "reader-key-1:read,writer-key-1:write,admin-key-01:admin"


def test_parse_keys():
    assert parse_api_keys(KEYS) == {
        "reader-key-1": "read",
        "writer-key-1": "write",
        "admin-key-01": "admin",
    }
    assert parse_api_keys("just-a-long-key") == {"just-a-long-key": "read"}
    with pytest.raises(ValueError, match="scope"):
        parse_api_keys("abcdefghij:root")
    with pytest.raises(ValueError, match="at least 8"):
        parse_api_keys("short:write")
    with pytest.raises(ValueError):
        Settings(api_keys="abcdefghij:superuser")


def test_plain_postgres_urls_use_psycopg():
    assert Settings(database_url="postgres://u@h/db").database_url == "postgresql+psycopg://u@h/db"
    assert Settings(database_url="postgresql://u@h/db").database_url.startswith(
        "postgresql+psycopg"
    )
    assert Settings(database_url="sqlite:///x.db").database_url == "sqlite:///x.db"


def test_environment_is_read(monkeypatch):
    monkeypatch.delenv("SHM_DATABASE_URL", raising=False)
    monkeypatch.delenv("SHM_API_KEYS", raising=False)
    monkeypatch.setenv("SHM_MAX_BODY_BYTES", "1234")
    monkeypatch.setenv("SHM_INGEST_DIR", "")
    monkeypatch.setenv("SHM_WINDOW_S", "8")
    s = Settings()
    assert s.max_body_bytes == 1234 and s.ingest_dir is None and s.window_s == 8.0
    assert s.database_url.startswith("sqlite:///") and s.database_url.endswith("shm.db")
    monkeypatch.setenv("SHM_WINDOW_S", "0")
    with pytest.raises(ValueError):
        Settings()
