"""POST /api/v1/ingest/mcap: windows stored once, re-ingest says nothing new."""

from __future__ import annotations

import numpy as np
from sqlalchemy import func, select

from service.db import RecordRow
from service.mcap_io import field_log_bytes
from tests.service.helpers import T0


def _log(seed=0, n=960 * 3 + 100):
    rng = np.random.default_rng(seed)
    axes = {"y": rng.normal(scale=0.01, size=n), "z": rng.normal(scale=0.02, size=n)}
    cond = [(0.0, {"wind_speed_ms": 5.0}), (20.0, {"wind_speed_ms": 7.0, "temperature_c": 21.0})]
    return field_log_bytes("SH7-C12", T0, 60.0, axes, cond), axes


def test_ingest_then_reingest(client, cable, session):
    data, axes = _log()
    r = client.post("/api/v1/ingest/mcap", content=data, params={"filename": "day1.mcap"})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["new"] == 3 and doc["duplicates"] == 0 and len(doc["records"]) == 3
    assert "3 new record(s)" in doc["message"]
    recs = client.get("/api/v1/cables/SH7-C12/records").json()["records"]
    assert [x["source"] for x in recs] == ["day1.mcap"] * 3
    assert recs[0]["conditions"] == {"wind_speed_ms": 5.0}
    assert recs[1]["conditions"] == {"wind_speed_ms": 7.0, "temperature_c": 21.0}
    one = client.get(f"/api/v1/cables/SH7-C12/records/{recs[2]['id']}").json()
    assert one["axes_data"]["z"] == axes["z"][1920:2880].tolist()

    again = client.post("/api/v1/ingest/mcap", content=data)
    assert again.status_code == 200
    assert again.json()["already_ingested"] is True and again.json()["new"] == 0
    assert "nothing new" in again.json()["message"]
    assert session.scalar(select(func.count(RecordRow.id))) == 3


def test_same_windows_in_another_file_store_nothing_new(client, cable, session):
    data, axes = _log(seed=2, n=960 * 2)
    assert client.post("/api/v1/ingest/mcap", content=data).json()["new"] == 2
    other = field_log_bytes("SH7-C12", T0, 60.0, axes, [(1.0, {"temperature_c": 30.0})])
    r = client.post("/api/v1/ingest/mcap", content=other)
    assert r.status_code == 200
    assert r.json()["new"] == 0 and r.json()["duplicates"] == 2
    assert "nothing new: all 2 window(s) were stored before" in r.json()["message"]
    assert session.scalar(select(func.count(RecordRow.id))) == 2


def test_window_length_is_configurable(client, cable):
    data, _ = _log(seed=3, n=960 * 2)
    r = client.post("/api/v1/ingest/mcap", content=data, params={"window_s": 8})
    assert r.status_code == 201 and r.json()["new"] == 4
