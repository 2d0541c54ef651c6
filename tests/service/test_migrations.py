"""Alembic alone makes the schema: the migrated schema equals the models; down and up work."""

from __future__ import annotations

import threading

from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import func, inspect, select

from service.db import Base, IngestedFile, engine_for
from service.store import ingest_bytes, register_cable


def test_migrated_schema_matches_the_models(db_url):
    with engine_for(db_url).connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        diff = compare_metadata(ctx, Base.metadata)
    assert diff == [], diff


def test_naming_convention_on_constraints(db_url):
    insp = inspect(engine_for(db_url))
    uniques = {u["name"] for u in insp.get_unique_constraints("records")}
    assert "uq_records_content_hash" in uniques
    fks = {f["name"] for f in insp.get_foreign_keys("records")}
    assert "fk_records_cable_id_cables" in fks


def test_downgrade_and_upgrade_sqlite(tmp_path):
    from service.migrate import current, downgrade, upgrade

    url = f"sqlite:///{tmp_path / 'm.db'}"
    upgrade(url)
    assert current(url) == "0001"
    downgrade(url, "base")
    assert current(url) is None
    assert "records" not in inspect(engine_for(url)).get_table_names()
    upgrade(url)
    assert "records" in inspect(engine_for(url)).get_table_names()


def test_concurrent_ingest_of_one_file_and_one_cable_name(clean_db, session):
    from service.db import sessionmaker_for
    from service.errors import Conflict
    from tests.service.test_api_ingest import _log

    maker = sessionmaker_for(clean_db)
    outcomes: list = []

    def reg():
        with maker() as s:
            try:
                register_cable(s, {"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
                s.commit()
                outcomes.append("created")
            except Conflict:
                outcomes.append("conflict")

    threads = [threading.Thread(target=reg) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(outcomes) == ["conflict"] * 3 + ["created"]

    data, _ = _log(seed=9)
    reports: list = []

    def ing():
        with maker() as s:
            reports.append(ingest_bytes(s, "same.mcap", data))

    threads = [threading.Thread(target=ing) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sum(r.n_new for r in reports) == 3
    assert sum(r.already_ingested or r.n_new == 0 for r in reports) == 3
    session.expire_all()
    assert session.scalar(select(func.count(IngestedFile.id))) == 1


def _fresh_database(kind: str, tmp_path):
    """A never-migrated database of ``kind`` (a new PostgreSQL schema or SQLite file)."""
    import contextlib
    import uuid

    from sqlalchemy import create_engine, text

    from tests.conftest import POSTGRES_URL

    if kind == "sqlite":
        return contextlib.nullcontext(f"sqlite:///{tmp_path / 'fresh.db'}")

    @contextlib.contextmanager
    def schema():
        admin = create_engine(POSTGRES_URL)
        name = f"shm_mig_{uuid.uuid4().hex[:10]}"
        with admin.begin() as conn:
            conn.execute(text(f'CREATE SCHEMA "{name}"'))
        sep = "&" if "?" in POSTGRES_URL else "?"
        try:
            yield f"{POSTGRES_URL}{sep}options=-csearch_path%3D{name}"
        finally:
            with admin.begin() as conn:
                conn.execute(text(f'DROP SCHEMA "{name}" CASCADE'))
            admin.dispose()

    return schema()


def test_two_services_starting_at_once_both_migrate(db_url, tmp_path):
    """`shm serve` migrates first; replicas starting together must not race the DDL.

    Separate processes, as in a deployment (Alembic's context is not thread-safe).
    """
    import subprocess
    import sys
    from pathlib import Path

    from service.migrate import current

    root = Path(__file__).resolve().parents[2]
    kind = "sqlite" if db_url.startswith("sqlite") else "postgresql"
    with _fresh_database(kind, tmp_path) as url:
        code = f"from service.migrate import upgrade; upgrade({url!r})"
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", code], cwd=root, stderr=subprocess.PIPE, text=True
            )
            for _ in range(3)
        ]
        outcomes = [(p.wait(120), p.stderr.read()) for p in procs]
        assert [rc for rc, _ in outcomes] == [0, 0, 0], [err[-600:] for _, err in outcomes]
        assert current(url) is not None
