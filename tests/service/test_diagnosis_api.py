"""POST/GET /api/v1/cables/{name}/diagnosis: at once, as a job, stored with inputs."""

from __future__ import annotations

import pytest

from tests.service.diag_records import diag_record_bodies


@pytest.fixture
def records(client, cable):
    ids = []
    for body in diag_record_bodies(8):
        r = client.post("/api/v1/cables/SH7-C12/records", json=body)
        assert r.status_code in (200, 201), r.text
        ids.append(r.json()["id"])
    return ids


def test_diagnosis_at_once_is_stored_with_its_inputs(client, records):
    r = client.post("/api/v1/cables/SH7-C12/diagnosis", json={"block_windows": 2, "n_folds": 4})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["verdict"]["effect"] == "none"
    assert sorted(doc["inputs"]["record_ids"]) == sorted(records)
    assert doc["inputs"]["options"]["block_windows"] == 2
    # every fitted parameter comes with its std and what that std means (fit.PARAMETER_STATUS)
    from model.diagnosis.fit import PARAMETER_STATUS

    for e in doc["effects"]:
        assert set(e["parameter_status"]) == set(e["parameters"])
        assert set(e["parameter_status"].values()) <= set(PARAMETER_STATUS)
    assert doc["verdict"]["parameter_status"] == {}  # none: nothing fitted
    listed = client.get("/api/v1/cables/SH7-C12/diagnosis").json()
    assert listed[0]["id"] == doc["id"]
    assert listed[0]["params"]["record_ids"] == doc["inputs"]["record_ids"]


def test_diagnosis_as_a_job(client, records, thread_jobs, session):
    from service.jobs import wait

    r = client.post(
        "/api/v1/cables/SH7-C12/diagnosis",
        json={"block_windows": 2, "n_folds": 4, "job": True, "candidates": ["bending_stiffness"]},
    )
    assert r.status_code == 202, r.text
    job_id = r.json()["job_id"]
    wait(session, job_id)
    j = client.get(f"/api/v1/jobs/{job_id}").json()
    assert j["state"] == "succeeded", j
    assert j["result"]["verdict"]["effect"] in ("none", "bending_stiffness")
    assert {e["effect"] for e in j["result"]["effects"]} == {"none", "bending_stiffness"}
    listed = client.get("/api/v1/cables/SH7-C12/diagnosis").json()
    assert listed and listed[0]["job_id"] == job_id


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"candidates": ["gremlins"]}, "candidates"),
        ({"n_modes": 1}, "n_modes"),
        ({"block_windows": 0}, "block_windows"),
        ({"record_ids": []}, "record_ids"),
        ({"unknown": 1}, None),
    ],
)
def test_diagnosis_bad_input_is_422(client, records, body, field):
    r = client.post("/api/v1/cables/SH7-C12/diagnosis", json=body)
    assert r.status_code == 422, r.text
    if field:
        assert field in r.text
    assert client.get("/api/v1/cables/SH7-C12/diagnosis").json() == []


def test_diagnosis_needs_records_and_a_cable(client, cable):
    assert client.post("/api/v1/cables/NOPE/diagnosis", json={}).status_code == 404
    r = client.post("/api/v1/cables/SH7-C12/diagnosis", json={})
    assert r.status_code == 422 and "records" in r.text


def test_naive_start_with_aware_end_is_utc_not_a_500(client, cable):
    # REVIEW2: a start without an offset against an end with one raised TypeError (500)
    r = client.post(
        "/api/v1/cables/SH7-C12/diagnosis",
        json={"start": "2003-05-14T10:00:00", "end": "2003-05-14T09:00:00Z"},
    )
    assert r.status_code == 422, r.text
    assert "end" in r.text
