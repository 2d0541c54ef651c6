"""Cables: register (preset or full form), list, get."""

from __future__ import annotations

from fastapi import APIRouter, status
from sqlalchemy import select

from service.api.deps import SessionDep
from service.api.schemas import CableCreate, CablePublic
from service.db import CableRow
from service.store import cable_public, get_cable, register_cable

router = APIRouter(prefix="/cables", tags=["cables"])


@router.post("", response_model=CablePublic, status_code=status.HTTP_201_CREATED)
def create_cable(body: CableCreate, session: SessionDep):
    """Register a cable: ``{"name": "SH7-C12", "preset": "papaloapan-sh7-c12"}`` or the full form.

    409 when the name is taken, 422 naming the field when the cable is not physical.
    """
    row = register_cable(session, body.model_dump(exclude_none=True))
    session.commit()
    return cable_public(row)


@router.get("", response_model=list[CablePublic])
def list_cables(session: SessionDep):
    return [cable_public(r) for r in session.scalars(select(CableRow).order_by(CableRow.name))]


@router.get("/{name}", response_model=CablePublic)
def read_cable(name: str, session: SessionDep):
    return cable_public(get_cable(session, name))
