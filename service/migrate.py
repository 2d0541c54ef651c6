"""Apply the Alembic migrations (``migrations/``): the only way the schema is made."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from alembic import command
from alembic.config import Config

MIGRATIONS_DIR = Path(__file__).resolve().parent.parent / "migrations"


def alembic_config(url: str) -> Config:
    """An Alembic config for ``url`` pointing at ``migrations/``."""
    if not (MIGRATIONS_DIR / "env.py").exists():
        raise RuntimeError(
            f"migrations not found at {MIGRATIONS_DIR} (install from the source tree)"
        )
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.attributes["url"] = url
    return cfg


_PG_LOCK_KEY = 0x73686D_6D6967  # "shm" "mig": one advisory lock for the schema's migrations


@contextlib.contextmanager
def migration_lock(url: str) -> Iterator[None]:
    """Hold a lock across processes while migrating ``url``.

    Replicas of the service start together and each runs ``shm serve``'s
    upgrade: without a lock they race the DDL (``table alembic_version already
    exists``, duplicate ``CREATE TABLE``). PostgreSQL: a session advisory lock
    on its own connection; SQLite: an exclusive ``flock`` on ``<file>.migrate.lock``.
    The second process then finds the schema at head and does nothing.
    """
    from sqlalchemy.engine import make_url

    u = make_url(url)
    if u.get_backend_name() == "postgresql":
        from sqlalchemy import text

        from service.db import make_engine

        engine = make_engine(url)
        try:
            with engine.connect() as conn:
                conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": _PG_LOCK_KEY})
                conn.commit()
                try:
                    yield
                finally:
                    conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": _PG_LOCK_KEY})
                    conn.commit()
        finally:
            engine.dispose()
        return
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        import fcntl

        with open(f"{u.database}.migrate.lock", "a") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
        return
    yield


def upgrade(url: str, revision: str = "head") -> None:
    """Migrate the database at ``url`` to ``revision`` (idempotent; safe to run from several
    processes at once, see :func:`migration_lock`)."""
    with migration_lock(url):
        command.upgrade(alembic_config(url), revision)


def downgrade(url: str, revision: str = "base") -> None:
    """Migrate the database at ``url`` down to ``revision``."""
    with migration_lock(url):
        command.downgrade(alembic_config(url), revision)


def current(url: str) -> str | None:
    """The revision the database is at, or None when it was never migrated."""
    from alembic.runtime.migration import MigrationContext

    from service.db import make_engine

    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()
    finally:
        engine.dispose()
