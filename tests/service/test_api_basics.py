"""Health, cables, records (JSON/CSV), listing, de-duplication, jobs endpoint, OpenAPI."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import func, select

from service.db import RecordRow, unpack_samples
from tests.service.helpers import record_body


def test_health_reports_database(client):
    r = client.get("/api/v1/health")
    assert r.status_code == 200
    assert r.json()["database"] == "ok" and r.json()["open_access"] is True


def test_openapi_lists_every_contract_endpoint(client):
    paths = client.get("/api/v1/openapi.json").json()["paths"]
    for p in (
        "/api/v1/health",
        "/api/v1/cables",
        "/api/v1/cables/{name}",
        "/api/v1/cables/{name}/records",
        "/api/v1/ingest/mcap",
        "/api/v1/cables/{name}/identification",
        "/api/v1/cables/{name}/calibration",
        "/api/v1/jobs/{job_id}",
        "/api/v1/cables/{name}/simulations",
        "/api/v1/cables/{name}/damper-studies",
        "/api/v1/cables/{name}/diagnosis",
    ):
        assert p in paths, p
    assert "post" in paths["/api/v1/cables/{name}/records"]
    assert "get" in paths["/api/v1/cables/{name}/records"]


def test_register_preset_list_and_get(client, cable):
    assert cable["name"] == "SH7-C12" and cable["preset"] == "papaloapan-sh7-c12"
    assert cable["L0_m"] == 93.4175 and cable["sensor"]["s_m"] == 2.0
    assert [c["name"] for c in client.get("/api/v1/cables").json()] == ["SH7-C12"]
    assert client.get("/api/v1/cables/SH7-C12").json()["id"] == cable["id"]
    again = client.post("/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
    assert again.status_code == 409 and "already registered" in again.json()["detail"]


def test_register_full_form_and_overrides(client):
    full = {
        "name": "C2",
        "E_pa": 1.97e11,
        "A_m2": 4.0e-3,
        "m_kg_per_m": 36.0,
        "L_m": 85.0,
        "R_m": 39.0,
        "L0_m": 93.4,
        "sensor": {"s_m": 3.0},
    }
    r = client.post("/api/v1/cables", json=full)
    assert r.status_code == 201, r.text
    assert r.json()["sensor"]["s_m"] == 3.0 and r.json()["preset"] is None
    r = client.post(
        "/api/v1/cables", json={"name": "C3", "preset": "papaloapan-sh7-c12", "m_kg_per_m": 40.0}
    )
    assert r.status_code == 201 and r.json()["m_kg_per_m"] == 40.0


def test_store_json_record_lossless(client, cable, session):
    body = record_body(0)
    r = client.post("/api/v1/cables/SH7-C12/records", json=body)
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["n_samples"] == 960 and doc["axes"] == ["y", "z"] and doc["duplicate"] is False
    row = session.get(RecordRow, doc["id"])
    w = unpack_samples(row.samples, 2, 960)
    assert np.array_equal(w[1], np.array(body["axes"]["z"]))
    assert len(row.samples) < 2 * 960 * 8  # compressed
    one = client.get(f"/api/v1/cables/SH7-C12/records/{doc['id']}").json()
    assert one["axes_data"]["y"] == body["axes"]["y"]
    assert one["conditions"]["temperature_c"] == 27.5


def test_duplicate_record_is_refused_and_named(client, cable, session):
    body = record_body(1)
    first = client.post("/api/v1/cables/SH7-C12/records", json=body).json()
    again = client.post("/api/v1/cables/SH7-C12/records", json=body)
    assert again.status_code == 409
    assert again.json()["record_id"] == first["id"]
    assert f"id {first['id']}" in again.json()["detail"]
    assert session.scalar(select(func.count(RecordRow.id))) == 1


def test_csv_record_and_listing(client, cable):
    t = np.arange(960) / 60.0
    lines = [
        "# start: 2003-05-14T11:00:00Z",
        "# sample_rate_hz: 60",
        "# temperature_c: 25",
        "t_s,z",
    ]
    lines += [f"{ti:.6f},{0.01 * np.sin(2 * np.pi * 1.44 * ti):.8f}" for ti in t]
    r = client.post(
        "/api/v1/cables/SH7-C12/records",
        content="\n".join(lines),
        headers={"content-type": "text/csv"},
    )
    assert r.status_code == 201, r.text
    client.post("/api/v1/cables/SH7-C12/records", json=record_body(0))
    lst = client.get("/api/v1/cables/SH7-C12/records").json()
    assert lst["total"] == 2 and [x["axes"] for x in lst["records"]] == [["y", "z"], ["z"]]
    later = client.get(
        "/api/v1/cables/SH7-C12/records", params={"start": "2003-05-14T10:30:00Z"}
    ).json()
    assert later["total"] == 1 and later["records"][0]["conditions"] == {"temperature_c": 25.0}


def test_unknown_job_is_404(client):
    r = client.get("/api/v1/jobs/12345")
    assert r.status_code == 404 and "job 12345" in r.json()["detail"]


def test_health_503_when_database_unreachable(tmp_path):
    from fastapi.testclient import TestClient

    from service.api.app import create_app
    from service.config import Settings

    url = f"sqlite:///{tmp_path / 'missing-dir' / 'shm.db'}"
    c = TestClient(create_app(Settings(database_url=url, api_keys="")))  # no lifespan
    r = c.get("/api/v1/health")
    assert r.status_code == 503
    assert r.json()["status"] == "degraded" and r.json()["database"].startswith("unreachable")


@pytest.mark.parametrize(
    "module",
    ["service.api.app", "service.analysis", "service.jobs", "service.store", "service.cli"],
)
def test_each_module_imports_first_in_a_fresh_interpreter(module):
    """No import cycle, whichever module a process (uvicorn, a worker, the CLI) imports first."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    code = (
        f"import {module}\n"
        "from service.api.app import create_app\n"
        "from service.config import Settings\n"
        "create_app(Settings(database_url='sqlite://'))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
