"""Identification and calibration of a cable from its stored records (results kept as history)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, status

from service.analysis import calibrate_stored, history, identify_stored, result_public
from service.api.deps import SessionDep
from service.api.schemas import AnalysisPublic, CalibrationCreate, IdentificationCreate
from service.db import CalibrationRow, IdentificationRow
from service.records import RecordError
from service.store import get_cable

router = APIRouter(prefix="/cables/{name}", tags=["identification"])


def _check_range(body) -> None:
    if body.start and body.end and body.end <= body.start:
        raise RecordError("end", "must be after start")
    if body.record_ids is not None and (body.start or body.end):
        raise RecordError("record_ids", "give record ids or a time range, not both")


@router.post("/identification", response_model=AnalysisPublic, status_code=status.HTTP_201_CREATED)
def create_identification(name: str, body: IdentificationCreate, session: SessionDep):
    """Modal frequencies and damping (with uncertainty) from stored records.

    Records by ``record_ids``, or those starting in ``[start, end)``, or all
    of the cable's records. The result is stored (``GET`` lists the history).
    """
    _check_range(body)
    cable_row = get_cable(session, name)
    row = identify_stored(session, cable_row, body.model_dump(exclude_none=True))
    session.commit()
    return result_public(row, name)


@router.get("/identification", response_model=list[AnalysisPublic])
def list_identifications(
    name: str, session: SessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 200
):
    """Stored identifications of the cable, newest first."""
    cable_row = get_cable(session, name)
    return [result_public(r, name) for r in history(session, cable_row, IdentificationRow, limit)]


@router.post("/calibration", response_model=AnalysisPublic, status_code=status.HTTP_201_CREATED)
def create_calibration(name: str, body: CalibrationCreate, session: SessionDep):
    """Mass recalibration against the model: from ``frequencies`` ([n, f, std] triples of
    ``plane``), an ``identification_id``, or stored records (identified first)."""
    _check_range(body)
    if body.plane not in ("in", "out"):
        raise RecordError("plane", f"must be 'in' or 'out', got {body.plane!r}")
    cable_row = get_cable(session, name)
    row = calibrate_stored(session, cable_row, body.model_dump(exclude_none=True))
    session.commit()
    return result_public(row, name)


@router.get("/calibration", response_model=list[AnalysisPublic])
def list_calibrations(
    name: str, session: SessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 200
):
    """Stored calibrations of the cable, newest first."""
    cable_row = get_cable(session, name)
    return [result_public(r, name) for r in history(session, cable_row, CalibrationRow, limit)]
