"""shm db upgrade, shm ingest (files, folders, re-ingest, bad files), shm demo, shm serve."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from sqlalchemy import func, select

from service.cli import main
from service.config import get_settings
from service.db import CableRow, CalibrationRow, IdentificationRow, RecordRow
from service.mcap_io import field_log_bytes
from tests.service.helpers import T0, record_body

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def env(clean_db, monkeypatch, tmp_path):
    monkeypatch.setenv("SHM_DATABASE_URL", clean_db)
    monkeypatch.delenv("SHM_API_KEYS", raising=False)
    monkeypatch.chdir(tmp_path)
    get_settings.cache_clear()
    yield clean_db
    get_settings.cache_clear()


def _run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def _count(session, table=RecordRow):
    session.expire_all()
    return session.scalar(select(func.count(table.id)))


def test_db_upgrade(env, capsys):
    rc, out, _ = _run(capsys, "db", "upgrade", "--json")
    assert rc == 0 and json.loads(out)["revision"] == "0001"


def test_ingest_files_and_folders_then_again(env, capsys, session, tmp_path):
    rc, out, err = _run(capsys, "demo", "--json")
    assert rc == 0, err
    before = _count(session)
    rng = np.random.default_rng(0)
    folder = tmp_path / "logs"
    folder.mkdir()
    (folder / "a.mcap").write_bytes(
        field_log_bytes("SH7-C12", T0, 60.0, {"z": rng.normal(size=1920)})
    )
    (folder / "b.json").write_text(json.dumps(record_body(50)))
    rc, out, err = _run(capsys, "ingest", str(folder), "--cable", "SH7-C12", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["new"] == 3 and doc["rejected"] == 0
    assert _count(session) == before + 3
    rc, out, err = _run(capsys, "ingest", str(folder), "--cable", "SH7-C12")
    assert rc == 0 and "nothing new stored" in out
    assert "already ingested" in err
    assert _count(session) == before + 3


def test_ingest_bad_file_exit_2_nothing_stored(env, capsys, session, tmp_path):
    _run(capsys, "demo")
    before = _count(session)
    data = field_log_bytes("SH7-C12", T0, 60.0, {"z": np.ones(1920)})
    (tmp_path / "cut.mcap").write_bytes(data[:-50])
    rc, _, err = _run(capsys, "ingest", str(tmp_path / "cut.mcap"))
    assert rc == 2 and "truncated or corrupt" in err and "nothing stored" in err
    (tmp_path / "nocable.json").write_text(json.dumps(record_body(0)))
    rc, _, err = _run(capsys, "ingest", str(tmp_path / "nocable.json"))
    assert rc == 2 and "names no cable" in err
    rc, _, err = _run(capsys, "ingest", str(tmp_path / "missing.json"))
    assert rc == 2 and "does not exist" in err
    assert _count(session) == before


def test_demo_is_idempotent(env, capsys, session):
    rc, out, err = _run(capsys, "demo", "--json")
    assert rc == 0, err
    first = json.loads(out)
    assert first["cable"] == "SH7-C12" and first["cable_created"] is True
    n = _count(session)
    rc, out, _ = _run(capsys, "demo", "--json")
    again = json.loads(out)
    assert again["cable_created"] is False and _count(session) == n
    assert _count(session, CableRow) == 1
    if first["field_log"] is not None:
        assert first["field_log"]["new"] >= 8 and again["field_log"]["new"] == 0
        assert Path(first["field_log"]["path"]).exists()


def test_demo_identifies_and_calibrates_once(env, capsys, session):
    """The dashboard's first screen has identified modes and a calibrated mass, and
    running the demo again (every `make run`) adds no second identification."""
    rc, out, err = _run(capsys, "demo", "--json")
    assert rc == 0, err
    first = json.loads(out)
    ident, cal = first["identification"], first["calibration"]
    assert ident["created"] and cal["created"]
    assert len(ident["result"]["records"]) == first["field_log"]["new"]
    fundamental = next(m for m in ident["result"]["modes"] if m["axis"] == "z" and m["n"] == 1)
    # the preset's out-of-plane fundamental is 1.468 Hz (docs/physics.md); 1 % tolerance
    assert fundamental["frequency_hz"] == pytest.approx(1.468, rel=0.01)
    # the demo log is synthesised as a continuous cable (string with sag): its nominal
    # 36.7584 kg/m lies in the calibrated range (measured: 36.72-36.80) and within 0.2 %
    assert cal["result"]["m_kg_per_m"] == pytest.approx(36.7584, rel=0.002)
    lo, hi = cal["result"]["m_range_kg_per_m"]
    assert lo < 36.7584 < hi
    assert _count(session, IdentificationRow) == 1 and _count(session, CalibrationRow) == 1
    # the stored identification is the one `shm identify` gives for the same file (the
    # windows of one field log are joined into one record on both paths)
    rc, out, err = _run(capsys, "identify", first["field_log"]["path"], "--json")
    assert rc == 0, err
    cli = json.loads(out)
    assert [(m["axis"], m["n"]) for m in cli["modes"]] == [
        (m["axis"], m["n"]) for m in ident["result"]["modes"]
    ]
    for a, b in zip(cli["modes"], ident["result"]["modes"], strict=True):
        assert a["frequency_hz"] == pytest.approx(b["frequency_hz"], rel=1e-9)
        assert a["resolvable"] == b["resolvable"]
        if a["resolvable"]:
            assert a["damping_ratio"] == pytest.approx(b["damping_ratio"], rel=1e-6)
    rc, out, err = _run(capsys, "demo")
    assert rc == 0, err
    assert f"identification {ident['id']} (already stored)" in out
    assert f"mass calibration {cal['id']} (already stored): m = " in out
    assert _count(session, IdentificationRow) == 1 and _count(session, CalibrationRow) == 1


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_serve_migrates_and_answers(clean_db, tmp_path):
    """The entrypoint of `make run` and of the Docker image: `shm serve` on a real port."""
    port = _free_port()
    env = {**os.environ, "SHM_DATABASE_URL": clean_db, "PYTHONPATH": str(ROOT)}
    env.pop("SHM_API_KEYS", None)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "service.cli",
            "serve",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1)
                break
            except httpx.TransportError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise AssertionError(proc.stderr.read()) from None
                time.sleep(0.1)
        assert r.status_code == 200 and r.json()["database"] == "ok"
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "runs OPEN" in err and "at revision 0001" in err


@pytest.mark.slow
def test_ingest_watch_ingests_dropped_files(clean_db, tmp_path):
    import signal

    from service.migrate import upgrade
    from service.store import register_cable

    upgrade(clean_db)
    from service.db import sessionmaker_for

    with sessionmaker_for(clean_db)() as s:
        register_cable(s, {"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
        s.commit()
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    env = {**os.environ, "SHM_DATABASE_URL": clean_db, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "service.cli",
            "ingest",
            "--watch",
            str(inbox),
            "--interval",
            "0.1",
            "--json",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        (inbox / "a.mcap.part").write_bytes(b"being written")
        data = field_log_bytes(
            "SH7-C12", T0, 60.0, {"z": np.random.default_rng(1).normal(size=960)}
        )
        (inbox / "a.mcap").write_bytes(data)
        deadline = time.monotonic() + 60
        while not (inbox / "done" / "a.mcap").exists():
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    (doc,) = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert doc["status"] == "ingested" and doc["new"] == 1
    assert (inbox / "a.mcap.part").exists()


def test_demo_identifies_only_its_own_log(env, capsys, session):
    """A database holding an older demo log (other samples, the same times): the demo's
    identification uses the records of its own file, not both logs overlapping in time."""
    from service.cli.ops_cmds import demo_field_log
    from service.db import sessionmaker_for
    from service.store import ensure_cable, ingest_bytes

    maker = sessionmaker_for(env)
    rc, _, err = _run(capsys, "db", "upgrade")
    assert rc == 0, err
    with maker() as s:
        ensure_cable(s, {"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
        s.commit()
    with maker() as s:
        old = ingest_bytes(s, "old-demo.mcap", demo_field_log(seed=8))
    assert old.n_new == 24
    rc, out, err = _run(capsys, "demo", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["field_log"]["new"] == 24
    new_ids = sorted(r["id"] for r in doc["field_log"]["records"])
    assert sorted(doc["identification"]["result"]["records"]) == new_ids
    assert _count(session) == 48
