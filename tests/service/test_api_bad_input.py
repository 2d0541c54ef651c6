"""Every bad input of issue 4 gets a clear 4xx naming what is wrong, and nothing is stored."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from mcap.writer import Writer
from sqlalchemy import func, select

from service.db import IngestedFile, RecordRow
from service.mcap_io import field_log_bytes
from tests.service.helpers import T0, record_body

RECORDS = "/api/v1/cables/SH7-C12/records"


def _count(session) -> tuple[int, int]:
    session.expire_all()
    return (
        session.scalar(select(func.count(RecordRow.id))),
        session.scalar(select(func.count(IngestedFile.id))),
    )


def _without(key):
    body = record_body(0)
    del body[key]
    return body


BAD_JSON = [
    ("missing start", _without("start"), "start: is required"),
    ("missing axes", _without("axes"), "axes: is required"),
    ("wrong field", {**record_body(0), "sample_rate": 60}, "sample_rate: unknown field"),
    ("wrong type", record_body(0, sample_rate_hz="fast"), "sample_rate_hz: must be a number"),
    (
        "unequal axes",
        record_body(0, axes={"y": [0.1] * 960, "z": [0.1] * 959}),
        "axes.z: length 959 differs from axes.y (960)",
    ),
    ("unknown axis", record_body(0, axes={"w": [0.1] * 960}), "axes.w: unknown axis"),
    ("unknown units", record_body(0, units="mm/s^2"), "units: unknown units"),
    (
        "unknown condition units",
        record_body(0, conditions={"wind_speed_kmh": 20}),
        "conditions.wind_speed_kmh: unknown condition",
    ),
    ("bad start", record_body(0, start="14/05/2003"), "start: not an ISO 8601 time"),
    ("not an object", [1, 2, 3], "body: a record must be a JSON object"),
    ("other cable in body", {**record_body(0), "cable": "C9"}, "cable: the body names 'C9'"),
]


@pytest.mark.parametrize(("case", "body", "detail"), BAD_JSON, ids=[c[0] for c in BAD_JSON])
def test_bad_json_record(client, cable, session, case, body, detail):
    r = client.post(RECORDS, json=body)
    assert r.status_code == 422, r.text
    assert detail in r.json()["detail"]
    assert _count(session) == (0, 0)


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_samples(client, cable, session, token):
    text = json.dumps(record_body(0)).replace("[", f"[{token}, ", 1)
    # the first array in the body is axes.y
    r = client.post(RECORDS, content=text, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert "axes.y[0]: must be finite" in r.json()["detail"]
    assert _count(session) == (0, 0)


def test_malformed_json_body(client, cable, session):
    r = client.post(RECORDS, content=b'{"start": ', headers={"content-type": "application/json"})
    assert r.status_code == 422 and "not valid JSON" in r.json()["detail"]
    r = client.post(RECORDS, content=b"abc", headers={"content-type": "image/png"})
    assert r.status_code == 422 and "content-type" in r.json()["detail"]
    assert _count(session) == (0, 0)


@pytest.mark.parametrize(
    ("case", "body", "field"),
    [
        ("Nyquist: 2 Hz sampling", record_body(0, n=64, fs=2.0), "sample_rate_hz"),
        ("too short: 1 s at 60 Hz", record_body(0, n=60, fs=60.0), "samples"),
    ],
)
def test_unusable_rate_or_length(client, cable, session, case, body, field):
    r = client.post(RECORDS, json=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith(field), r.json()
    assert _count(session) == (0, 0)


def test_other_rates_and_lengths_that_are_usable_are_accepted(client, cable, session):
    r = client.post(RECORDS, json=record_body(0, n=3000, fs=100.0))
    assert r.status_code == 201, r.text


def test_unknown_cable(client, session):
    r = client.post("/api/v1/cables/NOPE/records", json=record_body(0))
    assert r.status_code == 404 and "NOPE" in r.json()["detail"]
    r = client.post(
        "/api/v1/ingest/mcap",
        content=field_log_bytes("NOPE", T0, 60.0, {"z": np.zeros(960)}),
    )
    assert r.status_code == 404 and "'NOPE' is not registered" in r.json()["detail"]
    assert _count(session) == (0, 0)


def test_duplicate_record(client, cable, session):
    body = record_body(3)
    assert client.post(RECORDS, json=body).status_code == 201
    r = client.post(RECORDS, json=body)
    assert r.status_code == 409 and "already stored" in r.json()["detail"]
    assert _count(session) == (1, 0)


BAD_CSV = [
    (
        "ragged row",
        "# start: 2003-05-14T10:00:00Z\n# sample_rate_hz: 60\ny,z\n1,2\n3\n",
        "csv line 5",
    ),
    (
        "text in numbers",
        "# start: 2003-05-14T10:00:00Z\n# sample_rate_hz: 60\ny\n1\nx\n",
        "csv line 5",
    ),
    (
        "unknown column",
        "# start: 2003-05-14T10:00:00Z\n# sample_rate_hz: 60\ny,q\n1,2\n3,4\n",
        "'q'",
    ),
    ("no start", "# sample_rate_hz: 60\ny\n1\n2\n", "start: is required"),
    ("bad header line", "# start 2003\ny\n1\n2\n", "csv line 1"),
    (
        "other cable",
        "# cable: C9\n# start: 2003-05-14T10:00:00Z\n# sample_rate_hz: 60\ny\n1\n2\n",
        "cable: the CSV names 'C9'",
    ),
]


@pytest.mark.parametrize(("case", "text", "detail"), BAD_CSV, ids=[c[0] for c in BAD_CSV])
def test_malformed_csv(client, cable, session, case, text, detail):
    r = client.post(RECORDS, content=text, headers={"content-type": "text/csv"})
    assert r.status_code == 422, r.text
    assert detail in r.json()["detail"]
    assert _count(session) == (0, 0)


def _log(**kw) -> bytes:
    rng = np.random.default_rng(5)
    return field_log_bytes("SH7-C12", T0, 60.0, {"z": rng.normal(size=960 * 3)}, **kw)


@pytest.mark.parametrize(
    ("case", "make"),
    [
        ("truncated", lambda: _log()[: len(_log()) * 2 // 3]),
        ("truncated tail", lambda: _log()[:-10]),
        ("corrupt", lambda: bytes(b ^ 0x5A if 200 < i < 400 else b for i, b in enumerate(_log()))),
        ("not mcap", lambda: b"this is not an mcap file"),
    ],
)
def test_truncated_or_corrupt_mcap(client, cable, session, case, make):
    r = client.post("/api/v1/ingest/mcap", content=make())
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("mcap:")
    assert _count(session) == (0, 0)


def test_mcap_without_expected_topics(client, cable, session):
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("imu", "jsonschema", b"{}")
    ch = w.register_channel("/imu/accel", "json", sid)
    for i in range(100):
        w.add_message(ch, i * 16_666_667, b'{"z": 0.1}', i * 16_666_667)
    w.finish()
    r = client.post("/api/v1/ingest/mcap", content=buf.getvalue())
    assert r.status_code == 422
    assert "no /cables/{name}/acceleration" in r.json()["detail"]
    assert "/imu/accel" in r.json()["detail"]
    assert _count(session) == (0, 0)


def test_empty_mcap_body(client, cable, session):
    r = client.post("/api/v1/ingest/mcap", content=b"")
    assert r.status_code == 422 and "empty body" in r.json()["detail"]


def test_oversized_body(make_client, session):
    client = make_client(max_body_bytes=10_000)
    client.post("/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
    big = json.dumps(record_body(0, n=960))
    assert len(big) > 10_000
    r = client.post(RECORDS, content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and "larger than the limit" in r.json()["detail"]

    def chunks():  # no Content-Length: the limit is counted while streaming
        for i in range(0, len(big), 4096):
            yield big[i : i + 4096].encode()

    r = client.post(RECORDS, content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413
    r = client.post("/api/v1/ingest/mcap", content=_log())
    assert r.status_code == 413
    assert _count(session) == (0, 0)


def test_bad_cable_registration(client, session):
    r = client.post("/api/v1/cables", json={"name": "X", "preset": "nope"})
    assert r.status_code == 422 and "preset" in r.json()["detail"]
    r = client.post("/api/v1/cables", json={"name": "X", "E_pa": 1.0})
    assert r.status_code == 422 and "is required" in r.json()["detail"]
    r = client.post(
        "/api/v1/cables", json={"name": "X", "preset": "papaloapan-sh7-c12", "L0_m": -3}
    )
    assert r.status_code == 422 and "L0_m" in r.json()["detail"]
    r = client.post("/api/v1/cables", json={"name": "X", "colour": "red"})
    assert r.status_code == 422 and "colour" in r.json()["detail"]
    assert client.get("/api/v1/cables").json() == []


def test_bad_record_selection_for_identification(client, cable):
    r = client.post("/api/v1/cables/SH7-C12/identification", json={"record_ids": [999]})
    assert r.status_code == 404 and "999" in r.json()["detail"]
    r = client.post("/api/v1/cables/SH7-C12/identification", json={})
    assert r.status_code == 422 and "no stored records" in r.json()["detail"]
    r = client.post(
        "/api/v1/cables/SH7-C12/identification",
        json={"start": "2003-05-14T10:00:00Z", "end": "2003-05-14T09:00:00Z"},
    )
    assert r.status_code == 422 and "end" in r.json()["detail"]
    r = client.post("/api/v1/cables/SH7-C12/calibration", json={"plane": "sideways"})
    assert r.status_code == 422 and "plane" in r.json()["detail"]
    r = client.post("/api/v1/cables/NOPE/identification", json={})
    assert r.status_code == 404


@pytest.mark.parametrize(
    "path",
    [
        "/api/v1/cables",
        "/api/v1/cables/SH7-C12/identification",
        "/api/v1/cables/SH7-C12/simulations",
    ],
)
def test_oversized_streamed_body_to_a_pydantic_route_is_413(make_client, session, path):
    """FastAPI answered its own 400 'error parsing the body' when the limit cut the stream."""
    client = make_client(max_body_bytes=1000)
    big = json.dumps({"name": "X", "preset": "papaloapan-sh7-c12", "pad": "x" * 5000}).encode()

    def chunks():
        for i in range(0, len(big), 256):
            yield big[i : i + 256]

    r = client.post(path, content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413, r.text
    assert "larger than the limit of 1000 bytes" in r.json()["detail"]
    assert client.get("/api/v1/cables").json() == []
