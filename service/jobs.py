"""Long work as jobs: a registry of job kinds, ``submit``, and the executors.

A job kind is a top-level function registered by name::

    from service.jobs import job

    @job("damper_study", table="damper_studies")
    def run_damper_study(params: dict, progress: Callable[[float], None]) -> dict:
        ...                    # pure work on params; call progress(0..1) now and then
        return {...}           # JSON-able result

and an API route starts one with ``submit(session, "damper_study", params,
cable_id)`` and answers ``202 {"job_id": …}``. The function runs in another
process: the local process pool (default, ``SHM_JOB_WORKERS`` processes,
spawned) or a Dask distributed cluster when ``SHM_DASK_ADDRESS`` is set. It
gets only ``params`` (JSON-able: put the cable's CONTRACT dict in it) and
``progress``; :func:`job_session` gives it a database session if it must
read stored records.

When the function returns, the runner (in the worker) stores the result in
one transaction: ``jobs.result`` gets the JSON document; with ``table=``
a row of that result-history table is added too (``cable_id``, ``job_id``,
``params``, ``result``), and top-level ``bytes`` values of the result whose
key is a binary column of that table (``simulations.mcap``) go into that
column instead of the JSON. ``jobs.result["stored"]`` then names the row.
A ``ModelInputError`` raised by the function fails the job with its
``"field: reason"``; any other exception fails it with the exception text.

A job never stays ``running`` for ever: a worker that dies fails its job
(done-callback in the submitting process), and at start-up the service marks
every job still ``queued``/``running`` as ``interrupted`` (one API process
per database).
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import logging
import math
import multiprocessing
import os
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from sqlalchemy import LargeBinary, func, select, update
from sqlalchemy.orm import Session

from model.errors import ModelInputError
from service.db import RESULT_TABLES, JobRow, sessionmaker_for, utcnow

log = logging.getLogger("shm.jobs")

JobFunction = Callable[[dict, Callable[[float], None]], dict]

STATES = ("queued", "running", "succeeded", "failed", "interrupted")
FINAL_STATES = ("succeeded", "failed", "interrupted")


@dataclass(frozen=True)
class JobKind:
    """A registered job kind: the function (by import path) and its result table."""

    name: str
    module: str
    qualname: str
    table: str | None

    def function(self) -> JobFunction:
        """Import and return the function (works in any worker process)."""
        obj: Any = importlib.import_module(self.module)
        for part in self.qualname.split("."):
            obj = getattr(obj, part)
        return obj


JOB_KINDS: dict[str, JobKind] = {}
"""Registered kinds by name (filled by ``@job`` when the defining module is imported)."""


def job(kind: str, *, table: str | None = None) -> Callable[[JobFunction], JobFunction]:
    """Register a top-level function ``fn(params, progress) -> dict`` as job kind ``kind``.

    ``table``: the result-history table (a key of ``service.db.RESULT_TABLES``:
    ``simulations``, ``damper_studies``, ``diagnoses``, ``identifications``,
    ``calibrations``) that gets a row per successful job.
    """
    if table is not None and table not in RESULT_TABLES:
        raise ValueError(f"unknown result table {table!r} (known: {', '.join(RESULT_TABLES)})")

    def register(fn: JobFunction) -> JobFunction:
        if "<locals>" in fn.__qualname__:
            raise ValueError(f"job {kind!r}: the function must be top-level (importable)")
        JOB_KINDS[kind] = JobKind(kind, fn.__module__, fn.__qualname__, table)
        return fn

    return register


# --- in the worker -------------------------------------------------------------------

_context: contextvars.ContextVar[tuple[str, int] | None] = contextvars.ContextVar(
    "shm_job", default=None
)


@contextlib.contextmanager
def job_session() -> Iterator[Session]:
    """A database session inside a running job (e.g. to read stored records)."""
    ctx = _context.get()
    if ctx is None:
        raise RuntimeError("job_session() is only available inside a running job")
    with sessionmaker_for(ctx[0])() as session:
        yield session


def _json_default(obj: Any) -> Any:
    import dataclasses
    from datetime import date, datetime
    from pathlib import PurePath

    if isinstance(obj, (datetime, date)):
        return obj.isoformat()
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    raise TypeError(f"a job result must be JSON-able; {type(obj).__name__} is not")


def _jsonable(obj: Any) -> Any:
    """numpy -> lists, NaN/inf -> null, datetimes -> ISO strings, dataclasses -> dicts."""
    import json

    from service.serialize import to_jsonable

    return to_jsonable(json.loads(json.dumps(to_jsonable(obj), default=_json_default)))


class _Progress:
    """progress(f): clamp to 0..1, keep it monotone, write at most every 0.5 s."""

    def __init__(self, url: str, job_id: int) -> None:
        self.url, self.job_id = url, job_id
        self.value, self.written_at = 0.0, 0.0

    def __call__(self, fraction: float) -> None:
        try:
            f = float(fraction)
        except (TypeError, ValueError):
            return
        if not math.isfinite(f):
            return
        f = min(max(f, self.value), 1.0)
        self.value = f
        now = time.monotonic()
        if now - self.written_at < 0.5 and f < 1.0:
            return
        self.written_at = now
        with sessionmaker_for(self.url)() as s:
            s.execute(
                update(JobRow)
                .where(JobRow.id == self.job_id, JobRow.state == "running")
                .values(progress=f, updated_at=utcnow())
            )
            s.commit()


def _finish(url: str, job_id: int, **values: Any) -> None:
    with sessionmaker_for(url)() as s:
        s.execute(
            update(JobRow)
            .where(JobRow.id == job_id, JobRow.state.in_(("queued", "running")))
            .values(finished_at=utcnow(), updated_at=utcnow(), **values)
        )
        s.commit()


def run_job(
    kind: str, module: str, qualname: str, table: str | None, job_id: int, params: dict, url: str
) -> str:
    """Run one job to its end and store the outcome (called in the worker). Returns the state."""
    spec = JobKind(kind, module, qualname, table)
    with sessionmaker_for(url)() as s:
        claimed = s.execute(
            update(JobRow)
            .where(JobRow.id == job_id, JobRow.state == "queued")
            .values(
                state="running",
                started_at=utcnow(),
                updated_at=utcnow(),
                # "local vm:1234" / "dask vm:1234": which executor, which process
                executor=func.coalesce(JobRow.executor, "")
                + f" {socket.gethostname()}:{os.getpid()}",
            )
        ).rowcount
        s.commit()
    if not claimed:
        return "skipped"
    token = _context.set((url, job_id))
    try:
        result = spec.function()(dict(params), _Progress(url, job_id))
        if not isinstance(result, dict):
            raise TypeError(f"job {kind!r} returned {type(result).__name__}, expected dict")
    except ModelInputError as exc:
        _finish(url, job_id, state="failed", error=f"{exc.field}: {exc.reason}")
        return "failed"
    except Exception as exc:  # any failure of the work fails the job
        log.warning("job %s (%s) failed:\n%s", job_id, kind, traceback.format_exc())
        _finish(url, job_id, state="failed", error=f"{type(exc).__name__}: {exc}")
        return "failed"
    finally:
        _context.reset(token)
    try:
        _store_result(url, job_id, spec, params, result)
    except Exception as exc:
        log.warning("job %s (%s): storing failed:\n%s", job_id, kind, traceback.format_exc())
        _finish(url, job_id, state="failed", error=f"storing the result failed: {exc}")
        return "failed"
    return "succeeded"


def _store_result(url: str, job_id: int, spec: JobKind, params: dict, result: dict) -> None:
    with sessionmaker_for(url)() as s:
        job_row = s.get(JobRow, job_id)
        if job_row is None or job_row.state != "running":
            return  # interrupted meanwhile (service stopped): the answer is dropped
        doc = dict(result)
        if spec.table is not None:
            cls = RESULT_TABLES[spec.table]
            binary = {c.key for c in cls.__table__.columns if isinstance(c.type, LargeBinary)}
            blobs = {k: doc.pop(k) for k in list(doc) if k in binary and isinstance(doc[k], bytes)}
            row = cls(
                cable_id=job_row.cable_id,
                job_id=job_id,
                params=_jsonable(params),
                result=_jsonable(doc),
                **blobs,
            )
            s.add(row)
            s.flush()
            doc["stored"] = {"table": spec.table, "id": row.id}
        job_row.result = _jsonable(doc)
        job_row.state = "succeeded"
        job_row.progress = 1.0
        job_row.finished_at = job_row.updated_at = utcnow()
        s.commit()


# --- executors -----------------------------------------------------------------------


def _exit_with_parent(parent_pid: int) -> None:
    """Pool-worker initializer: end this worker when the process that started it is gone
    (a killed server must not leave workers behind)."""

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="shm-parent-watch", daemon=True).start()


class LocalExecutor:
    """A spawned process pool (no fork of a threaded server); workers die with their parent."""

    name = "local"

    def __init__(self, max_workers: int = 1) -> None:
        self.max_workers = max(1, int(max_workers))
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()

    def submit(self, *args: Any) -> Future:
        with self._lock:
            if self._pool is None or getattr(self._pool, "_broken", False):
                # a worker that died breaks the pool: start a fresh one
                self._pool = ProcessPoolExecutor(
                    self.max_workers,
                    mp_context=multiprocessing.get_context("spawn"),
                    initializer=_exit_with_parent,
                    initargs=(os.getpid(),),
                )
            return self._pool.submit(run_job, *args)

    def shutdown(self, terminate: bool = False) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        if terminate:
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()


class ThreadExecutor:
    """Jobs in threads of this process (tests and development; not for CPU-heavy work)."""

    name = "thread"

    def __init__(self, max_workers: int = 2) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(max_workers, thread_name_prefix="shm-job")

    def submit(self, *args: Any) -> Future:
        return self._pool.submit(run_job, *args)

    def shutdown(self) -> None:
        self._pool.shutdown(wait=True)


class DaskExecutor:
    """Jobs on a Dask distributed cluster (``SHM_DASK_ADDRESS`` or a ``Client``)."""

    name = "dask"

    def __init__(self, address: str | None = None, client: Any = None) -> None:
        if client is None:
            from distributed import Client

            client = Client(address, set_as_default=False, timeout="10s")
        self.client = client

    def submit(self, *args: Any) -> Any:
        return self.client.submit(
            run_job, *args, pure=False, key=f"shm-job-{args[4]}-{os.urandom(4).hex()}"
        )

    def shutdown(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()


_executor: LocalExecutor | ThreadExecutor | DaskExecutor | None = None
_executor_lock = threading.Lock()
_futures: dict[int, Any] = {}


def executor() -> LocalExecutor | ThreadExecutor | DaskExecutor:
    """The configured executor (created on first use)."""
    global _executor
    with _executor_lock:
        if _executor is None:
            from service.config import get_settings

            settings = get_settings()
            _executor = (
                DaskExecutor(settings.dask_address)
                if settings.dask_address
                else LocalExecutor(settings.job_workers)
            )
        return _executor


def shutdown_local(url: str | None = None) -> None:
    """At service shut-down: jobs of the local pool still open -> ``interrupted``, workers
    stopped. Dask and test executors are left alone."""
    with _executor_lock:
        ex = _executor
    if not isinstance(ex, LocalExecutor):
        return
    open_jobs = list(_futures)
    if url is not None and open_jobs:
        with sessionmaker_for(url)() as s:
            s.execute(
                update(JobRow)
                .where(JobRow.id.in_(open_jobs), JobRow.state.in_(("queued", "running")))
                .values(
                    state="interrupted",
                    error="the service stopped while the job was open; submit it again",
                    finished_at=utcnow(),
                    updated_at=utcnow(),
                )
            )
            s.commit()
    ex.shutdown(terminate=True)


def set_executor(ex: LocalExecutor | ThreadExecutor | DaskExecutor | None) -> None:
    """Replace the executor (the app at start-up, tests); the old one is shut down."""
    global _executor
    with _executor_lock:
        old, _executor = _executor, ex
    if old is not None and old is not ex:
        old.shutdown()


def _url_of(session: Session) -> str:
    return session.get_bind().url.render_as_string(hide_password=False)


def submit(session: Session, kind: str, params: dict, cable_id: int | None = None) -> JobRow:
    """Queue a job of ``kind`` (commits the job row) and hand it to the executor.

    Returns the job row (``state="queued"``); the API answers ``202 {"job_id": row.id}``.
    """
    spec = JOB_KINDS.get(kind)
    if spec is None:
        raise KeyError(f"unknown job kind {kind!r} (registered: {', '.join(sorted(JOB_KINDS))})")
    ex = executor()
    row = JobRow(
        kind=kind,
        state="queued",
        progress=0.0,
        params=_jsonable(params),
        cable_id=cable_id,
        executor=ex.name,
    )
    session.add(row)
    session.commit()
    url = _url_of(session)
    try:
        fut = ex.submit(kind, spec.module, spec.qualname, spec.table, row.id, row.params, url)
    except Exception as exc:  # executor unavailable: the job fails now
        _finish(url, row.id, state="failed", error=f"executor unavailable: {exc}")
        session.refresh(row)
        return row
    _futures[row.id] = fut
    job_id = row.id

    def done(f: Any) -> None:
        _futures.pop(job_id, None)
        try:
            exc = f.exception()
        except BaseException as e:  # cancelled
            exc = e
        if exc is not None:
            _finish(
                url,
                job_id,
                state="failed",
                error=f"the worker ended without an answer: {type(exc).__name__}: {exc}",
            )

    fut.add_done_callback(done)
    return row


def mark_interrupted(session: Session) -> int:
    """At start-up: jobs left queued/running by a previous process -> ``interrupted``."""
    rows = session.scalars(select(JobRow).where(JobRow.state.in_(("queued", "running")))).all()
    for r in rows:
        r.error = f"the service restarted while the job was {r.state}; submit it again"
        r.state = "interrupted"
        r.finished_at = r.updated_at = utcnow()
    session.commit()
    return len(rows)


def job_public(row: JobRow) -> dict[str, Any]:
    """``GET /api/v1/jobs/{id}``: state, progress 0..1, result or error."""
    return {
        "id": row.id,
        "kind": row.kind,
        "state": row.state,
        "progress": row.progress,
        "cable_id": row.cable_id,
        "params": row.params,
        "result": row.result,
        "error": row.error,
        "executor": row.executor,
        "created_at": row.created_at,
        "started_at": row.started_at,
        "finished_at": row.finished_at,
    }


def wait(session: Session, job_id: int, timeout_s: float = 60.0) -> JobRow:
    """Poll until the job is final (CLI, tests). Raises TimeoutError."""
    deadline = time.monotonic() + timeout_s
    while True:
        session.expire_all()
        row = session.get(JobRow, job_id)
        if row is None:
            raise KeyError(job_id)
        if row.state in FINAL_STATES:
            return row
        if time.monotonic() > deadline:
            raise TimeoutError(f"job {job_id} still {row.state} after {timeout_s} s")
        time.sleep(0.05)
