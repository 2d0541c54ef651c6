"""``POST /api/v1/ingest/mcap``: a field log (the same path as ``shm ingest`` and the scan)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from sqlalchemy import select

from service.api.deps import AdminDep, SessionDep
from service.api.schemas import IngestResult
from service.db import IngestedFile
from service.records import RecordError
from service.store import ingest_bytes

router = APIRouter(prefix="/ingest", tags=["ingestion"])


def _ingest(request: Request, filename: str, data: bytes, window_s: float | None):
    settings = request.app.state.settings
    with request.app.state.sessionmaker() as session:
        return ingest_bytes(session, filename, data, window_s=window_s or settings.window_s)


@router.post(
    "/mcap",
    response_model=IngestResult,
    status_code=201,
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
        }
    },
    responses={200: {"description": "nothing new: the file or all its windows were stored before"}},
)
async def ingest_mcap(
    request: Request,
    filename: Annotated[str, Query(max_length=500, pattern=r"^[^\x00-\x1f/\\]+$")] = "upload.mcap",
    window_s: Annotated[float | None, Query(gt=0, le=3600)] = None,
):
    """Ingest an MCAP field log in one transaction: 201 with new records, 200 when nothing new.

    404 when a cable in it is not registered, 422 for a truncated/corrupt
    file or one without ``/cables/{name}/acceleration`` topics: nothing stored.
    """
    data = await request.body()
    if not data:
        raise RecordError("body", "empty body: send the MCAP file's bytes")
    name = filename if filename.lower().endswith(".mcap") else filename + ".mcap"
    report = await run_in_threadpool(_ingest, request, name, data, window_s)
    doc = IngestResult(**report.as_dict()).model_dump(mode="json")
    return JSONResponse(doc, status_code=201 if report.n_new else 200)


@router.get("/files", dependencies=[AdminDep])
def ingested_files(session: SessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 100):
    """Files ingested so far, newest first (admin)."""
    rows = session.scalars(select(IngestedFile).order_by(IngestedFile.id.desc()).limit(limit)).all()
    return [
        {
            "id": r.id,
            "name": r.name,
            "sha256": r.sha256,
            "size_bytes": r.size_bytes,
            "n_records": r.n_records,
            "n_new": r.n_new,
            "created_at": r.created_at,
        }
        for r in rows
    ]
