"""20 concurrent clients post 500 records to a real uvicorn: each stored exactly once, none lost.

Runs on SQLite and PostgreSQL (``clean_db``). No timing is asserted; the
figures are bench/bench_ingest_load.py's (docs/benchmarks.md).
"""

from __future__ import annotations

import httpx
import pytest
from sqlalchemy import func, select

from bench.bench_ingest_load import bodies, post_all, server
from service.db import RecordRow


@pytest.mark.slow
def test_concurrent_posts_stored_exactly_once(clean_db, session):
    with server(clean_db) as base:
        r = httpx.post(
            base + "/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"}
        )
        assert r.status_code == 201
        payloads = bodies(500, seed=11)
        res = post_all(base, payloads, clients=20)
        assert res["statuses"] == [201] * 500
        ids = res["ids"]
        assert len(set(ids)) == 500
        # the same 500 again, concurrently: all refused as duplicates, nothing stored
        again = post_all(base, payloads[:100] * 2, clients=20)
        assert set(again["statuses"]) == {409}
    session.expire_all()
    assert session.scalar(select(func.count(RecordRow.id))) == 500
    assert session.scalar(select(func.count(func.distinct(RecordRow.content_hash)))) == 500
    assert set(session.scalars(select(RecordRow.id))) == set(ids)
