"""service/jobs.py: registry, executors (threads, process pool, Dask), progress, states."""

from __future__ import annotations

import pytest

from service import jobs
from service.db import JobRow, SimulationRow
from tests.service import job_kinds  # noqa: F401 - registers the test kinds


def _wait_state(client, job_id, states, timeout=60):
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        doc = client.get(f"/api/v1/jobs/{job_id}").json()
        if doc["state"] in states:
            return doc
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} never reached {states}: {doc}")


def test_registry_refuses_nested_functions_and_unknown_tables():
    def inner(params, progress):
        return {}

    with pytest.raises(ValueError, match="top-level"):
        jobs.job("x")(inner)
    with pytest.raises(ValueError, match="unknown result table"):
        jobs.job("x", table="nope")
    assert jobs.JOB_KINDS["test_store"].table == "simulations"


def test_unknown_kind(session):
    with pytest.raises(KeyError, match="unknown job kind"):
        jobs.submit(session, "no-such-kind", {})


def test_progress_visible_then_result(client, session, thread_jobs, tmp_path):
    gate = tmp_path / "gate"
    row = jobs.submit(session, "test_gate", {"gate": str(gate)})
    doc = _wait_state(client, row.id, ("running",))
    doc = client.get(f"/api/v1/jobs/{row.id}").json()
    while doc["progress"] < 0.5:
        doc = client.get(f"/api/v1/jobs/{row.id}").json()
    assert doc["state"] == "running" and doc["progress"] == 0.5 and doc["result"] is None
    gate.touch()
    doc = _wait_state(client, row.id, jobs.FINAL_STATES)
    assert doc["state"] == "succeeded" and doc["progress"] == 1.0
    assert doc["result"] == {"opened": True} and doc["error"] is None
    assert doc["started_at"] and doc["finished_at"]


def test_model_input_error_fails_job_naming_field(client, session, thread_jobs):
    row = jobs.submit(session, "test_bad_input", {})
    doc = _wait_state(client, row.id, jobs.FINAL_STATES)
    assert doc["state"] == "failed"
    assert doc["error"] == "scenario: wind speed must be >= 0"


def test_result_table_row_and_blob(client, session, thread_jobs):
    r = client.post("/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
    row = jobs.submit(session, "test_store", {"scenario": "a"}, cable_id=r.json()["id"])
    doc = _wait_state(client, row.id, jobs.FINAL_STATES)
    assert doc["state"] == "succeeded", doc
    stored = doc["result"]["stored"]
    assert stored["table"] == "simulations" and "mcap" not in doc["result"]
    session.expire_all()
    sim = session.get(SimulationRow, stored["id"])
    assert sim.mcap.startswith(b"\x89MCAP0") and sim.job_id == row.id
    assert sim.result == {"peak_m": 0.12, "scenario": "a"} and sim.params == {"scenario": "a"}
    assert sim.cable_id == r.json()["id"]


def test_restart_marks_running_jobs_interrupted(make_client, session):
    session.add(JobRow(kind="test_sum", state="running", params={}))
    session.add(JobRow(kind="test_sum", state="queued", params={}))
    session.add(JobRow(kind="test_sum", state="succeeded", params={}, progress=1.0))
    session.commit()
    client = make_client()
    states = sorted(
        client.get(f"/api/v1/jobs/{r.id}").json()["state"] for r in session.query(JobRow).all()
    )
    assert states == ["interrupted", "interrupted", "succeeded"]
    first = session.query(JobRow).order_by(JobRow.id).first()
    doc = client.get(f"/api/v1/jobs/{first.id}").json()
    assert "restarted" in doc["error"]


@pytest.mark.slow
def test_local_process_pool_runs_job_and_survives_a_crashing_worker(client, session):
    ex = jobs.LocalExecutor(1)
    jobs.set_executor(ex)
    try:
        crash = jobs.submit(session, "test_crash", {})
        doc = _wait_state(client, crash.id, jobs.FINAL_STATES)
        assert doc["state"] == "failed" and "worker ended" in doc["error"]
        ok = jobs.submit(session, "test_sum", {"values": [1, 2, 3.5]})
        doc = _wait_state(client, ok.id, jobs.FINAL_STATES)
        assert doc["state"] == "succeeded" and doc["result"]["sum"] == 6.5
        assert doc["executor"].split(":")[-1] != "local"
        import os

        assert doc["result"]["pid"] != os.getpid()
    finally:
        jobs.set_executor(None)


@pytest.mark.slow
def test_dask_executor_runs_the_same_jobs(client, session):
    import distributed

    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as dc,
    ):
        jobs.set_executor(jobs.DaskExecutor(client=dc))
        try:
            row = jobs.submit(session, "test_sum", {"values": [2.0, 3.0]})
            assert row.executor == "dask"
            doc = _wait_state(client, row.id, jobs.FINAL_STATES)
            assert doc["state"] == "succeeded" and doc["result"]["sum"] == 5.0
            bad = jobs.submit(session, "test_bad_input", {})
            assert _wait_state(client, bad.id, jobs.FINAL_STATES)["state"] == "failed"
        finally:
            jobs._executor = None  # the Client is closed by the with-block


def test_results_are_made_json_able():
    from datetime import UTC, datetime

    import numpy as np

    doc = jobs._jsonable(
        {"t": datetime(2003, 5, 14, tzinfo=UTC), "a": np.array([1.0, np.nan]), "n": np.int64(3)}
    )
    assert doc == {"t": "2003-05-14T00:00:00+00:00", "a": [1.0, None], "n": 3}
    with pytest.raises(TypeError, match="JSON-able"):
        jobs._jsonable({"x": object()})


@pytest.mark.slow
def test_service_stop_interrupts_open_local_jobs_and_stops_workers(make_client, session, tmp_path):
    import os
    import time

    client = make_client()
    jobs.set_executor(jobs.LocalExecutor(1))
    try:
        row = jobs.submit(session, "test_gate", {"gate": str(tmp_path / "never")})
        _wait_state(client, row.id, ("running",))
        pid = int(client.get(f"/api/v1/jobs/{row.id}").json()["executor"].split(":")[-1])
        jobs.shutdown_local(session.get_bind().url.render_as_string(hide_password=False))
        session.expire_all()
        doc = client.get(f"/api/v1/jobs/{row.id}").json()
        assert doc["state"] == "interrupted" and "stopped" in doc["error"]
        deadline = time.monotonic() + 30
        while True:  # the worker is gone
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            assert time.monotonic() < deadline, "worker still alive"
            time.sleep(0.05)
    finally:
        jobs.set_executor(None)


def test_parent_watch_ends_orphaned_workers():
    """A pool worker whose parent is gone exits (run in a child so the test survives)."""
    import subprocess
    import sys

    code = (
        "import os, time, threading\n"
        "from service import jobs\n"
        "jobs._exit_with_parent(-12345)\n"  # a parent that is not ours: exit within ~1 s
        "time.sleep(30)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], timeout=30, capture_output=True)
    assert proc.returncode == 1
