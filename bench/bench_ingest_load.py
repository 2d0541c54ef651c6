"""Ingestion under load: N concurrent clients POST records to a real uvicorn on loopback.

Usage::

    python bench/bench_ingest_load.py [--records 500] [--clients 20] [--db sqlite|postgresql|both]

Starts ``shm serve`` (one uvicorn process, migrated database) per backend,
registers the preset, and has ``--clients`` threads post ``--records``
distinct 16 s / 60 Hz / two-axis windows (each ~40 kB of JSON) in all. It then
checks in the database that every record is stored exactly once and none is
lost, and prints records/s and the p50/p99 latency of one POST. A baseline
in the same process — one client posting sequentially — gives the ratio.
PostgreSQL: ``SHM_TEST_POSTGRES_URL`` (default
``postgresql+psycopg://postgres@127.0.0.1:5432/test``), in a fresh schema
dropped afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

T0 = datetime(2003, 5, 14, 10, 0, tzinfo=UTC)
PG = os.environ.get("SHM_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test")


def bodies(n: int, seed: int = 0, offset: int = 0) -> list[bytes]:
    """``n`` distinct CONTRACT records (JSON bytes)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        start = (T0 + timedelta(seconds=16 * (k + offset))).isoformat().replace("+00:00", "Z")
        doc = {
            "start": start,
            "sample_rate_hz": 60.0,
            "axes": {
                "y": rng.normal(0, 0.01, 960).tolist(),
                "z": rng.normal(0, 0.02, 960).tolist(),
            },
            "conditions": {"wind_speed_ms": float(rng.uniform(0, 12))},
            "source": "bench",
        }
        out.append(json.dumps(doc).encode())
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def server(url: str):
    """``shm serve`` on a free loopback port with database ``url``; yields the base URL."""
    port = free_port()
    env = {**os.environ, "SHM_DATABASE_URL": url, "PYTHONPATH": str(ROOT)}
    env.pop("SHM_API_KEYS", None)
    env.pop("SHM_INGEST_DIR", None)
    with tempfile.TemporaryDirectory() as cwd:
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
            cwd=cwd,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        base = f"http://127.0.0.1:{port}"
        try:
            deadline = time.monotonic() + 60
            while True:
                try:
                    if httpx.get(base + "/api/v1/health", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("server did not start:\n" + (proc.stderr.read() or ""))
                time.sleep(0.1)
            yield base
        finally:
            proc.terminate()
            proc.communicate(timeout=30)


@contextmanager
def database(kind: str):
    """A fresh database of ``kind``; yields its URL."""
    if kind == "sqlite":
        with tempfile.TemporaryDirectory() as d:
            yield f"sqlite:///{d}/load.db"
        return
    from sqlalchemy import create_engine, text

    schema = f"shm_load_{uuid.uuid4().hex[:10]}"
    admin = create_engine(PG)
    with admin.begin() as c:
        c.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        sep = "&" if "?" in PG else "?"
        yield f"{PG}{sep}options=-csearch_path%3D{schema}"
    finally:
        with admin.begin() as c:
            c.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


def post_all(base: str, payloads: list[bytes], clients: int) -> dict:
    """Post ``payloads`` from ``clients`` threads; returns statuses, ids, latencies, wall time."""
    url = base + "/api/v1/cables/SH7-C12/records"
    shares = [payloads[i::clients] for i in range(clients)]
    results: list[list[tuple[int, int | None, float]]] = [[] for _ in range(clients)]
    barrier = threading.Barrier(clients + 1)

    def work(i: int) -> None:
        with httpx.Client(timeout=120, headers={"content-type": "application/json"}) as c:
            barrier.wait()
            for body in shares[i]:
                t = time.perf_counter()
                r = c.post(url, content=body)
                dt = time.perf_counter() - t
                rid = r.json().get("id") if r.status_code == 201 else None
                results[i].append((r.status_code, rid, dt))

    threads = [threading.Thread(target=work, args=(i,)) for i in range(clients)]
    for t in threads:
        t.start()
    barrier.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    flat = [x for r in results for x in r]
    return {
        "statuses": [s for s, _, _ in flat],
        "ids": [i for _, i, _ in flat],
        "latencies": np.array([d for _, _, d in flat]),
        "wall_s": wall,
    }


def stored_count(url: str) -> tuple[int, int]:
    """(records, distinct content hashes) in the database."""
    from sqlalchemy import create_engine, func, select

    from service.db import RecordRow

    eng = create_engine(url)
    with eng.connect() as c:
        n = c.execute(select(func.count(RecordRow.id))).scalar()
        d = c.execute(select(func.count(func.distinct(RecordRow.content_hash)))).scalar()
    eng.dispose()
    return n, d


def run(kind: str, n_records: int, clients: int) -> list[dict]:
    rows = []
    with database(kind) as url, server(url) as base:
        r = httpx.post(
            base + "/api/v1/cables", json={"name": "SH7-C12", "preset": "papaloapan-sh7-c12"}
        )
        assert r.status_code == 201, r.text
        warm = post_all(base, bodies(5, seed=3, offset=20_000), 1)  # imports, caches
        assert warm["statuses"] == [201] * 5
        n_base = max(n_records // 10, 20)
        for label, payloads, n_clients in (
            ("1 client (baseline)", bodies(n_base, seed=1, offset=10_000), 1),
            (f"{clients} clients", bodies(n_records, seed=2), clients),
        ):
            res = post_all(base, payloads, n_clients)
            ok = sum(s == 201 for s in res["statuses"])
            lat = res["latencies"]
            rows.append(
                {
                    "db": kind,
                    "run": label,
                    "records": len(payloads),
                    "201": ok,
                    "records_per_s": len(payloads) / res["wall_s"],
                    "p50_ms": 1e3 * float(np.percentile(lat, 50)),
                    "p99_ms": 1e3 * float(np.percentile(lat, 99)),
                    "distinct_ids": len({i for i in res["ids"] if i is not None}),
                }
            )
        n, d = stored_count(url)
        expected = 5 + n_base + n_records
        rows[-1]["stored"] = n
        rows[-1]["exactly_once"] = n == d == expected and rows[-1]["201"] == n_records
    return rows


def bench_field_log(minutes: float = 60.0) -> dict:
    """Write and read back an MCAP field log of ``minutes`` at 60 Hz, two axes."""
    from service.mcap_io import field_log_bytes, read_field_log

    n = int(minutes * 60 * 60)
    rng = np.random.default_rng(0)
    axes = {"y": rng.normal(size=n), "z": rng.normal(size=n)}
    cond = [(float(t), {"wind_speed_ms": 5.0}) for t in range(0, int(minutes * 60), 10)]
    t = time.perf_counter()
    data = field_log_bytes("SH7-C12", T0, 60.0, axes, cond)
    write_s = time.perf_counter() - t
    t = time.perf_counter()
    windows = read_field_log(data)
    read_s = time.perf_counter() - t
    return {
        "minutes": minutes,
        "messages": n + len(cond),
        "mb": len(data) / 1e6,
        "write_s": write_s,
        "read_s": read_s,
        "windows": len(windows),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=500)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--db", choices=("sqlite", "postgresql", "both"), default="both")
    ap.add_argument("--log-minutes", type=float, default=60.0, help="field log length (0: skip)")
    args = ap.parse_args()
    if args.log_minutes > 0:
        f = bench_field_log(args.log_minutes)
        print(
            f"field log: {f['minutes']:g} min at 60 Hz (y, z), {f['messages']} messages, "
            f"{f['mb']:.1f} MB: write {f['write_s']:.2f} s, read into {f['windows']} windows "
            f"{f['read_s']:.2f} s ({f['messages'] / f['read_s']:,.0f} messages/s)"
        )
    kinds = ("sqlite", "postgresql") if args.db == "both" else (args.db,)
    rows = []
    for k in kinds:
        rows += run(k, args.records, args.clients)
    print(
        f"{'db':<11} {'run':<20} {'records':>7} {'201':>5} {'rec/s':>8} {'p50 ms':>8} "
        f"{'p99 ms':>8}  exactly once"
    )
    for r in rows:
        print(
            f"{r['db']:<11} {r['run']:<20} {r['records']:>7} {r['201']:>5} "
            f"{r['records_per_s']:>8.1f} {r['p50_ms']:>8.1f} {r['p99_ms']:>8.1f}  "
            f"{r.get('exactly_once', '')}"
        )
    base = {r["db"]: r for r in rows if "baseline" in r["run"]}
    for r in rows:
        if "baseline" not in r["run"]:
            print(
                f"{r['db']}: throughput x{r['records_per_s'] / base[r['db']]['records_per_s']:.2f}"
                f" of one sequential client"
            )
    return 0 if all(r.get("exactly_once", True) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
