"""The same new content arriving at once: stored exactly once, the others told its id.

tests/service/test_load.py posts distinct records concurrently and repeats
stored ones; here the race is on content not stored yet (the unique
constraint + ON CONFLICT / IntegrityError paths), on SQLite and PostgreSQL.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from sqlalchemy import func, select

from service.db import IngestedFile, RecordRow, sessionmaker_for
from service.mcap_io import field_log_bytes
from service.store import ingest_bytes
from tests.service.helpers import T0, record_body

N = 8


def _counts(session):
    session.expire_all()
    return (
        session.scalar(select(func.count(RecordRow.id))),
        session.scalar(select(func.count(IngestedFile.id))),
    )


def test_same_new_record_posted_at_once_is_stored_once(client, cable, session):
    body = record_body(3)
    gate = threading.Barrier(N)

    def post(_):
        gate.wait()
        return client.post("/api/v1/cables/SH7-C12/records", json=body)

    with ThreadPoolExecutor(N) as pool:
        answers = list(pool.map(post, range(N)))
    codes = sorted(r.status_code for r in answers)
    assert codes == [201] + [409] * (N - 1), [r.text for r in answers]
    (won,) = [r.json()["id"] for r in answers if r.status_code == 201]
    assert {r.json()["record_id"] for r in answers if r.status_code == 409} == {won}
    assert _counts(session) == (1, 0)


def test_same_new_file_ingested_at_once_is_stored_once(clean_db, cable, session):
    data = field_log_bytes(
        "SH7-C12", T0, 60.0, {"z": np.random.default_rng(4).normal(size=960 * 3)}
    )
    gate = threading.Barrier(N)
    maker = sessionmaker_for(clean_db)

    def ingest(k):
        gate.wait()
        with maker() as s:
            return ingest_bytes(s, f"copy{k}.mcap", data)

    with ThreadPoolExecutor(N) as pool:
        reports = list(pool.map(ingest, range(N)))
    assert sorted(r.n_new for r in reports) == [0] * (N - 1) + [3]
    assert sum(r.already_ingested for r in reports) == N - 1
    assert len({r.file_id for r in reports}) == 1
    assert _counts(session) == (3, 1)
