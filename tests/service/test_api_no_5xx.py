"""Inputs that once answered 500: each is the sender's fault, so a 4xx naming the field.

Found by REVIEW2 by provoking the API (huge JSON integers, deep nesting,
dates that overflow in UTC, ids beyond a 64-bit column, naive/aware mixes).
Nothing may be stored by any of them.
"""

from __future__ import annotations

import json

import pytest
from sqlalchemy import func, select

from service.db import RecordRow
from tests.service.helpers import record_body

RECORDS = "/api/v1/cables/SH7-C12/records"
JSON = {"content-type": "application/json"}
BIG = 10**400  # valid JSON, beyond float64
BEYOND_INT64 = 2**63
BEYOND_INT32 = 2**31  # the id columns are INTEGER: 32-bit on PostgreSQL
BIG_IDS = pytest.mark.parametrize("big", [BEYOND_INT32, BEYOND_INT64])


def _stored(session) -> int:
    session.expire_all()
    return session.scalar(select(func.count(RecordRow.id)))


def _raw(body: dict) -> bytes:
    return json.dumps(body).encode()


def _sample(value):
    body = record_body(0)
    body["axes"]["y"][5] = value
    return body


CASES = [
    ("integer sample beyond float64", _sample(BIG), "axes.y[5]", "beyond float64"),
    ("rate beyond float64", record_body(0, sample_rate_hz=BIG), "sample_rate_hz", "finite"),
    ("sample no accelerometer gives", _sample(1e300), "axes.y[5]", "not a cable acceleration"),
    ("g beyond the bound", {**_sample(1e308), "units": "g"}, "axes.y[5]", "not a cable"),
    (
        "start before year 1 in UTC",
        record_body(0, start="0001-01-01T00:00:00+14:00"),
        "start",
        "outside the years",
    ),
    (
        "start after year 9999 in UTC",
        record_body(0, start="9999-12-31T23:59:59-12:00"),
        "start",
        "outside the years",
    ),
]


@pytest.mark.parametrize(("case", "body", "field", "words"), CASES, ids=[c[0] for c in CASES])
def test_record_overflows_are_422(client, cable, session, case, body, field, words):
    r = client.post(RECORDS, content=_raw(body), headers=JSON)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field
    assert words in r.json()["detail"]
    assert _stored(session) == 0


def test_deeply_nested_json_is_422(client, cable, session):
    r = client.post(RECORDS, content=b"[" * 100_000 + b"]" * 100_000, headers=JSON)
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "body: JSON nested too deeply"
    assert _stored(session) == 0


@BIG_IDS
@pytest.mark.parametrize("path", [f"{RECORDS}/{{}}", "/api/v1/jobs/{}"])
def test_ids_beyond_the_id_column_are_422(client, cable, path, big):
    r = client.get(path.format(big))
    assert r.status_code == 422, r.text
    assert "record_id" in r.json()["detail"] or "job_id" in r.json()["detail"]


@pytest.mark.parametrize(
    ("route", "body", "field"),
    [
        ("identification", {"record_ids": ["BIG"]}, "record_ids.0"),
        ("calibration", {"identification_id": "BIG"}, "identification_id"),
    ],
)
@BIG_IDS
def test_body_ids_beyond_the_id_column_are_422(client, cable, route, body, field, big):
    body = json.loads(json.dumps(body).replace('"BIG"', str(big)))
    r = client.post(f"/api/v1/cables/SH7-C12/{route}", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith(field)


def test_naive_and_aware_range_bounds_mix(client, cable):
    """A naive bound is UTC (as everywhere else), so it compares with an aware one."""
    body = {"start": "2003-05-14T10:00:00", "end": "2003-05-14T09:00:00Z"}
    r = client.post("/api/v1/cables/SH7-C12/identification", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "end: must be after start"


def test_record_list_refuses_end_before_start(client, cable):
    r = client.get(f"{RECORDS}?start=2004-01-01T00:00:00Z&end=2003-01-01T00:00:00Z")
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == "end: must be after start"


@pytest.mark.parametrize("name", ["a/b", "a\u0000b", "SH7 C12", "-x", "x" * 201, "é"])
def test_cable_name_that_cannot_be_a_url_or_topic_segment_is_422(client, session, name):
    """'a/b' was registered and then unreachable at /cables/a/b; NUL was a 500 on PostgreSQL."""
    r = client.post("/api/v1/cables", json={"name": name, "preset": "papaloapan-sh7-c12"})
    assert r.status_code == 422, r.text
    assert r.json()["detail"].startswith("name")
    assert client.get("/api/v1/cables").json() == []


def test_cable_name_with_nul_in_url_is_404(client, cable):
    assert client.get("/api/v1/cables/a%00b").status_code == 404
    r = client.post("/api/v1/cables/a%00b/records", json=record_body(0))
    assert r.status_code == 404, r.text


def test_nul_in_source_is_422(client, cable, session):
    r = client.post(RECORDS, json=record_body(0, source="log\u0000ger"))
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "source"
    assert _stored(session) == 0


def test_nul_in_ingest_filename_is_422(client, cable, session):
    from service.mcap_io import field_log_bytes
    from tests.service.helpers import T0

    log = field_log_bytes("SH7-C12", T0, 60.0, {"z": [0.01 * (-1) ** i for i in range(960)]})
    r = client.post("/api/v1/ingest/mcap?filename=a%00b", content=log)
    assert r.status_code == 422, r.text
    assert "filename" in r.json()["detail"]
    assert _stored(session) == 0


def test_integer_of_more_than_4300_digits_is_422(client, cable, session):
    """Python's int-from-text limit raises a bare ValueError inside json.loads."""
    body = json.dumps(record_body(0)).replace(
        '"sample_rate_hz": 60.0', '"sample_rate_hz": 1' + "0" * 5000
    )
    r = client.post(RECORDS, content=body.encode(), headers=JSON)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "body"
    assert _stored(session) == 0


@pytest.mark.parametrize(
    "path",
    [
        "/api/v1/cables/SH7-C12/simulations/{}",
        "/api/v1/cables/SH7-C12/simulations/{}/mcap",
        "/api/v1/cables/SH7-C12/simulations/{}/series",
        "/api/v1/cables/SH7-C12/damper-studies/{}",
    ],
)
@BIG_IDS
def test_any_route_with_an_id_beyond_the_column_is_4xx(client, cable, path, big):
    """The app's safety net: a driver refusing a request value (SQLite OverflowError,
    PostgreSQL DataError) is the sender's fault, whichever router forgot the bound."""
    r = client.get(path.format(big))
    assert r.status_code in (404, 422), r.text  # 404: SQLite holds 64-bit ids
    if r.status_code == 422:
        assert "out of range" in r.json()["detail"] or "less than or equal" in r.json()["detail"]


@BIG_IDS
def test_spectrum_of_an_id_beyond_the_column_is_404(client, cable, big):
    r = client.get(f"/api/v1/cables/SH7-C12/spectrum?records={big}")
    assert r.status_code == 404, r.text
    assert str(big) in r.json()["detail"]


def test_overflow_in_the_service_own_arithmetic_is_not_masked():
    from service.api.app import _raised_binding_parameters

    try:
        float(10**400)
    except OverflowError as exc:
        assert not _raised_binding_parameters(exc)
