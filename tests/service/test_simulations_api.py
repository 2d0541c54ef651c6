"""POST/GET /api/v1/cables/{name}/simulations: job, stored summary, MCAP download."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import select

from service import jobs
from service.db import JobRow
from service.mcap_io import read_field_log
from tests.service.helpers import record_body

BASE = "/api/v1/cables/SH7-C12/simulations"


def _run(client, session, body):
    r = client.post(BASE, json=body)
    assert r.status_code == 202, r.text
    job_id = r.json()["job_id"]
    row = jobs.wait(session, job_id, timeout_s=120)
    doc = client.get(f"/api/v1/jobs/{job_id}").json()
    assert row.state == "succeeded", doc
    return doc


def test_simulation_job_stores_summary_and_a_field_log(client, session, cable, thread_jobs):
    body = {"scenario": "fluctuating,U=14,TI=0.2,dir=90,seed=2", "duration_s": 4.0, "nodes": 31}
    doc = _run(client, session, body)
    stored = doc["result"]["stored"]
    assert stored["table"] == "simulations" and "mcap" not in doc["result"]
    sim = client.get(f"{BASE}/{stored['id']}").json()
    s = sim["summary"]
    assert len(s["max_displacement_by_node_m"]["z"]) == 31
    by_axis = [s["max_displacement_by_axis_m"][a] for a in "xyz"]
    assert max(by_axis) <= s["max_displacement_m"] <= np.linalg.norm(by_axis) * (1 + 1e-12)
    assert s["max_displacement_by_axis_m"]["z"] > s["max_displacement_by_axis_m"]["x"]
    for end in ("lower", "upper"):
        a = s["anchorages"][end]
        assert a["tension_max_n"] >= a["static_tension_n"] * 0.99
        assert a["tension_range_n"] == pytest.approx(a["tension_max_n"] - a["tension_min_n"])
    assert s["sensor"]["rms_acceleration_ms2"]["z"] > 0
    assert sim["scenario"]["U_ms"] == 14.0 and sim["scenario"]["duration_s"] == 4.0
    assert sim["params"]["scenario"].startswith("fluctuating") and "cable" not in sim["params"]
    # the MCAP opens like a field log: 60 Hz acceleration and the wind conditions
    r = client.get(sim["mcap_href"])
    assert r.status_code == 200 and r.content.startswith(b"\x89MCAP0")
    windows = read_field_log(r.content, window_s=2.0)
    assert windows and windows[0][0] == "SH7-C12"
    rec = windows[0][1]
    assert rec.sample_rate_hz == 60.0 and set(rec.axes) == {"x", "y", "z"}
    assert rec.conditions["wind_speed_ms"] == pytest.approx(14.0)
    assert rec.conditions["wind_direction_deg"] == pytest.approx(90.0)
    listed = client.get(BASE).json()
    assert [x["id"] for x in listed] == [stored["id"]]


def test_simulation_from_stored_conditions(client, session, cable, thread_jobs):
    for k, (u, d) in enumerate(((5.0, 80.0), (11.0, 95.0))):
        body = record_body(k, conditions={"wind_speed_ms": u, "wind_direction_deg": d})
        assert client.post("/api/v1/cables/SH7-C12/records", json=body).status_code == 201
    body = {
        "scenario": "constant",
        "from_conditions": "replay",
        "duration_s": 2.0,
        "nodes": 21,
        "sample_rate_hz": 50.0,
    }
    doc = _run(client, session, body)
    sim = client.get(f"{BASE}/{doc['result']['stored']['id']}").json()
    assert [p[1] for p in sim["scenario"]["speed_history"]] == [5.0, 11.0]
    assert sim["sample_rate_hz"] == 50.0


@pytest.mark.parametrize(
    "body, field",
    [
        ({"scenario": "gusty"}, "scenario"),
        ({"scenario": "fluctuating,U=-3"}, "scenario"),
        ({"scenario": "fluctuating,seed=-1"}, "seed"),
        ({"scenario": "constant", "damper": "s=1"}, "damper"),
        ({"scenario": "constant", "dt_s": 0.007}, "dt_s"),
        ({"scenario": "constant", "from_conditions": "design"}, "conditions"),
    ],
)
def test_bad_simulation_requests_are_422_and_never_queued(client, session, cable, body, field):
    r = client.post(BASE, json=body)
    assert r.status_code == 422, r.text
    assert field in str(r.json()["detail"])
    assert session.scalars(select(JobRow)).all() == []


def test_unknown_cable_and_simulation(client, cable):
    assert client.post("/api/v1/cables/NOPE/simulations", json={}).status_code == 404
    assert client.get(f"{BASE}/999").status_code == 404
    assert client.get(f"{BASE}/999/mcap").status_code == 404
    assert client.post(BASE, json={"unknown": 1}).status_code == 422
