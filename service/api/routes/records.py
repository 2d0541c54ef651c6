"""Acceleration records of a cable: POST one window (JSON or CSV), list, read one."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Path, Query, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from sqlalchemy import func, select

from service.api.deps import SessionDep
from service.api.schemas import ID_MAX, RecordList, RecordPublic, RecordStored
from service.db import RecordRow
from service.errors import Conflict
from service.records import (
    RecordError,
    load_json,
    parse_record_csv_with_cable,
    parse_record_json,
    record_to_json,
)
from service.store import (
    check_usable,
    get_cable,
    record_in,
    record_summary,
    select_records,
    store_records,
)

router = APIRouter(prefix="/cables/{name}/records", tags=["records"])

_BODY_DOC = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "type": "object",
                    "required": ["start", "sample_rate_hz", "axes"],
                    "properties": {
                        "start": {"type": "string", "format": "date-time"},
                        "sample_rate_hz": {"type": "number"},
                        "units": {"type": "string", "enum": ["m/s^2", "g"]},
                        "axes": {
                            "type": "object",
                            "properties": {
                                a: {"type": "array", "items": {"type": "number"}} for a in "xyz"
                            },
                        },
                        "conditions": {"type": "object"},
                        "source": {"type": "string"},
                    },
                }
            },
            "text/csv": {"schema": {"type": "string"}},
        },
    }
}


def _parse(content_type: str, body: bytes, name: str):
    ctype = content_type.split(";")[0].strip().lower()
    if ctype in ("text/csv", "application/csv", "text/plain"):
        try:
            text = body.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise RecordError("body", "CSV must be UTF-8 text") from None
        rec, named = parse_record_csv_with_cable(text)
        if named is not None and named != name:
            raise RecordError("cable", f"the CSV names {named!r} but the URL names {name!r}")
        return rec
    if ctype not in ("application/json", ""):
        raise RecordError("content-type", f"{ctype!r}: send application/json or text/csv")
    data = load_json(body)
    if isinstance(data, dict) and "cable" in data:
        data = dict(data)
        named = data.pop("cable")
        if named != name:
            raise RecordError("cable", f"the body names {named!r} but the URL names {name!r}")
    return parse_record_json(data)


def _store_one(request: Request, name: str, content_type: str, body: bytes):
    with request.app.state.sessionmaker() as session:
        cable_row = get_cable(session, name)
        rec = _parse(content_type, body, name)
        check_usable(cable_row, rec)
        (stored,) = store_records(session, [(cable_row, rec)])
        if not stored.new:
            session.rollback()
            raise Conflict(
                f"record already stored as id {stored.id} (same cable, start and samples); "
                "nothing stored",
                record_id=stored.id,
            )
        session.commit()
        return {
            "id": stored.id,
            "cable": name,
            "start": rec.start,
            "n_samples": rec.n_samples,
            "sample_rate_hz": rec.sample_rate_hz,
            "axes": list(rec.axes),
            "duplicate": False,
        }


@router.post(
    "",
    response_model=RecordStored,
    status_code=status.HTTP_201_CREATED,
    openapi_extra=_BODY_DOC,
    responses={409: {"description": "the same record is stored already (names its id)"}},
)
async def create_record(name: str, request: Request):
    """Store one window (JSON, or CSV with ``Content-Type: text/csv``).

    422 names the field at fault; 404 for an unknown cable; 409 for a record
    whose cable, start and samples were stored before (the answer names it).
    """
    body = await request.body()
    result = await run_in_threadpool(
        _store_one, request, name, request.headers.get("content-type", ""), body
    )
    return JSONResponse(RecordStored(**result).model_dump(mode="json"), status_code=201)


@router.get("", response_model=RecordList)
def list_records(
    name: str,
    session: SessionDep,
    start: datetime | None = None,
    end: datetime | None = None,
    limit: Annotated[int, Query(ge=1, le=5000)] = 200,
    offset: Annotated[int, Query(ge=0)] = 0,
):
    """Records of the cable starting in ``[start, end)``, oldest first (no samples)."""
    from service.records import parse_start

    cable_row = get_cable(session, name)
    t0 = parse_start(start, "start") if start else None
    t1 = parse_start(end, "end") if end else None
    if t0 is not None and t1 is not None and t1 <= t0:
        raise RecordError("end", "must be after start")
    rows = select_records(session, cable_row, start=t0, end=t1, limit=limit, offset=offset)
    q = select(func.count(RecordRow.id)).where(RecordRow.cable_id == cable_row.id)
    if t0 is not None:
        q = q.where(RecordRow.start >= t0)
    if t1 is not None:
        q = q.where(RecordRow.start < t1)
    return {
        "cable": name,
        "count": len(rows),
        "total": session.scalar(q),
        "records": [record_summary(r) for r in rows],
    }


@router.get("/{record_id}", response_model=RecordPublic)
def read_record(name: str, record_id: Annotated[int, Path(le=ID_MAX)], session: SessionDep):
    """One record with its samples (m/s²) in the CONTRACT JSON form under ``axes``."""
    cable_row = get_cable(session, name)
    (row,) = select_records(session, cable_row, ids=[record_id])
    doc = record_summary(row)
    doc["axes_data"] = record_to_json(record_in(row))["axes"]
    return doc
