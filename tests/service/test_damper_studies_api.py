"""POST/GET /api/v1/cables/{name}/damper-studies: a job with progress and the stored ranking."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from service import jobs
from service.db import DamperStudyRow, JobRow

BASE = "/api/v1/cables/SH7-C12/damper-studies"
SMALL = {
    "scenario": "fluctuating,U=12,duration=6,fmax=5,seed=1",
    "nodes": 21,
    "every": 5,
    "points": [0, 3, 9],
    "dt_s": 0.025,
}


def test_damper_study_job_stores_the_ranking(client, session, cable, thread_jobs, monkeypatch):
    monkeypatch.setenv("SHM_STUDY_WORKERS", "1")
    r = client.post(BASE, json=SMALL)
    assert r.status_code == 202, r.text
    job_id = r.json()["job_id"]
    row = jobs.wait(session, job_id, timeout_s=180)
    job = client.get(f"/api/v1/jobs/{job_id}").json()
    assert row.state == "succeeded", job
    assert job["progress"] == 1.0
    stored = job["result"]["stored"]
    assert stored["table"] == "damper_studies"
    doc = client.get(f"{BASE}/{stored['id']}").json()
    rows = doc["configurations"]
    assert len(rows) == 9
    need = {"upper_node", "s_m", "lower_point", "max_displacement_m", "feasibility", "score"}
    for key in ("best_unconstrained", "recommendation"):
        assert need <= set(doc[key])
    assert all(need <= set(x) for x in rows)
    assert doc["recommendation"]["within_limit"] is True
    assert [x["id"] for x in client.get(BASE).json()] == [stored["id"]]
    assert "cable" not in doc["params"]


@pytest.mark.parametrize(
    "over, field",
    [
        ({"points": [11]}, "points"),
        ({"damper": "hydraulic"}, "damper"),
        ({"weights": {"beauty": 1}}, "weights"),
        ({"time_domain": "some"}, "time_domain"),
        ({"scenario": "fluctuating,TI=3"}, "scenario"),
        ({"objective": "cost"}, "objective"),
        ({"every": 0}, "every"),
        ({"damper": "c=-5"}, "damper"),
        ({"weights": {"length_ref_m": 0}}, "weights"),
        ({"scenario": "fluctuating,U=12,U=13"}, "scenario"),
        ({"scenario": "fluctuating", "unknown_option": 1}, "unknown_option"),
    ],
)
def test_bad_study_requests_are_422_and_never_queued(client, session, cable, over, field):
    r = client.post(BASE, json={**SMALL, **over})
    assert r.status_code == 422, r.text
    assert field in str(r.json()["detail"])
    assert session.scalars(select(JobRow)).all() == []
    assert session.scalars(select(DamperStudyRow)).all() == []


def test_unknown_cable_and_study(client, cable):
    assert client.post("/api/v1/cables/NOPE/damper-studies", json=SMALL).status_code == 404
    assert client.get(f"{BASE}/123").status_code == 404


def _study_params():
    from model.cable import cable_to_dict, preset

    return {"cable": cable_to_dict(preset("papaloapan-sh7-c12")), **SMALL}


def test_process_pool_and_dask_worker_give_the_serial_answer():
    """The fan-out of the job (spawned pool, or the Dask cluster from inside a worker)."""
    import distributed

    from service.study_jobs import damper_study

    params = _study_params()
    serial = damper_study(params, workers=1)
    pooled = damper_study(params, workers=2)
    assert pooled["configurations"] == serial["configurations"]
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        in_dask = client.submit(damper_study, params, pure=False).result(timeout=300)
    assert in_dask["configurations"] == serial["configurations"]
    assert in_dask["recommendation"] == serial["recommendation"]
