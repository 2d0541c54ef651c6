"""Shared fixtures: the API on SQLite AND PostgreSQL, made by the Alembic migrations.

``db_url`` is parametrised over both backends (session scope): SQLite in a
temporary file, PostgreSQL at ``SHM_TEST_POSTGRES_URL`` (default
``postgresql+psycopg://postgres@127.0.0.1:5432/test``) in a fresh schema of
its own (dropped at the end), so parallel runs never share tables. When
PostgreSQL is unreachable the PostgreSQL half is skipped locally but FAILS
in CI (``CI=true``). Every test starts from empty tables.

Fixtures for API tests: ``client`` (a ``TestClient`` of an open app),
``make_client(**settings)`` (e.g. ``api_keys=...``), ``session`` (a session
on the same database), ``cable`` (the preset registered as SH7-C12) and
``thread_jobs`` (jobs run in threads of the test process).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator

import pytest

POSTGRES_URL = os.environ.get(
    "SHM_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _postgres_schema_url() -> Iterator[str]:
    from sqlalchemy import create_engine, text

    try:
        admin = create_engine(POSTGRES_URL, connect_args={"connect_timeout": 5})
        with admin.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception as exc:
        msg = f"PostgreSQL unreachable at {POSTGRES_URL}: {type(exc).__name__}: {exc}"
        if IN_CI:
            pytest.fail(msg + " (CI must exercise PostgreSQL)")
        pytest.skip(msg)
    schema = f"shm_test_{uuid.uuid4().hex[:12]}"
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    sep = "&" if "?" in POSTGRES_URL else "?"
    url = f"{POSTGRES_URL}{sep}options=-csearch_path%3D{schema}"
    try:
        yield url
    finally:
        from service.db import engine_for

        engine_for(url).dispose()
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


@pytest.fixture(
    scope="session",
    params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)],
)
def db_url(request, tmp_path_factory) -> Iterator[str]:
    """A migrated database on each backend (Alembic ``upgrade head``, never ``create_all``)."""
    from service.migrate import upgrade

    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'shm.db'}"
        upgrade(url)
        yield url
        return
    gen = _postgres_schema_url()
    url = next(gen)
    upgrade(url)
    yield url
    for _ in gen:  # drop the schema
        pass


def _clean(url: str) -> None:
    from service.db import Base, engine_for

    with engine_for(url).begin() as conn:
        for table in reversed(Base.metadata.sorted_tables):
            conn.execute(table.delete())


@pytest.fixture
def clean_db(db_url: str) -> str:
    """``db_url`` with every table emptied."""
    _clean(db_url)
    return db_url


@pytest.fixture
def make_settings(clean_db: str, tmp_path):
    """``make_settings(**overrides)`` -> Settings on the test database (open by default)."""
    from service.config import Settings

    def make(**overrides):
        values = {"database_url": clean_db, "api_keys": "", "ingest_dir": None}
        values.update(overrides)
        return Settings(**values)

    return make


@pytest.fixture
def make_client(make_settings):
    """``make_client(**settings)`` -> a started ``TestClient`` (closed after the test)."""
    from fastapi.testclient import TestClient

    from service.api.app import create_app

    clients = []

    def make(**overrides):
        c = TestClient(create_app(make_settings(**overrides)))
        c.__enter__()
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.__exit__(None, None, None)


@pytest.fixture
def client(make_client):
    """An open API on the test database."""
    return make_client()


@pytest.fixture
def session(clean_db: str):
    """A session on the test database."""
    from service.db import sessionmaker_for

    with sessionmaker_for(clean_db)() as s:
        yield s


@pytest.fixture
def cable(client) -> dict:
    """The preset registered as SH7-C12 through the API."""
    r = client.post("/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
    assert r.status_code == 201, r.text
    return r.json()


@pytest.fixture
def thread_jobs():
    """Jobs run in threads of the test process (restores the executor afterwards)."""
    from service import jobs

    ex = jobs.ThreadExecutor(2)
    jobs.set_executor(ex)
    yield ex
    jobs.set_executor(None)
