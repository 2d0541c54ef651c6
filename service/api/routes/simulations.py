"""Wind simulations of a cable: ``POST`` starts a job (202), ``GET`` lists and fetches results.

The job (``service.study_jobs.run_simulation``) stores a summary and the time
series as an MCAP field log, downloadable at ``…/simulations/{id}/mcap``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Response, status
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import select

from service.analysis import history, result_public
from service.api.deps import SessionDep
from service.api.schemas import AnalysisPublic, JobAccepted
from service.db import RecordRow, SimulationRow
from service.errors import NotFound
from service.jobs import submit
from service.store import get_cable
from service.study_jobs import DEFAULT_SIMULATION_SCENARIO, simulation_inputs

router = APIRouter(prefix="/cables/{name}/simulations", tags=["simulations"])


class SimulationCreate(BaseModel):
    """A wind scenario on the cable (scenario SPEC: docs/wind_and_dampers.md)."""

    model_config = ConfigDict(extra="forbid")
    scenario: str | dict[str, Any] = Field(
        DEFAULT_SIMULATION_SCENARIO,
        description="SPEC string, e.g. 'fluctuating,U=12,TI=0.15,dir=90', or SPEC keys",
    )
    duration_s: float | None = Field(None, gt=0, le=3600)
    from_conditions: Literal["design", "replay"] | None = Field(
        None, description="build the wind from the conditions of the cable's stored records"
    )
    nodes: int | None = Field(None, ge=5, le=2001)
    dt_s: float | None = Field(None, gt=0, le=0.1)
    sample_rate_hz: float = Field(60.0, gt=0, le=1000)
    damper: str | None = Field(None, description="s=METRES,c=NS_PER_M[,k=N_PER_M][,axis=z|y|both]")
    seed: int | None = Field(None, ge=0)
    start: datetime | None = Field(None, description="time stamp of the exported field log")


def stored_conditions(session, cable_row) -> list[dict[str, Any]]:
    """The conditions of a cable's records, oldest first (for ``from_conditions``)."""
    rows = session.scalars(
        select(RecordRow.conditions)
        .where(RecordRow.cable_id == cable_row.id)
        .order_by(RecordRow.start, RecordRow.id)
    )
    return [dict(c or {}) for c in rows]


@router.post("", response_model=JobAccepted, status_code=status.HTTP_202_ACCEPTED)
def create_simulation(name: str, body: SimulationCreate, session: SessionDep):
    """Start a simulation job; ``GET /api/v1/jobs/{job_id}`` follows it."""
    cable_row = get_cable(session, name)
    params: dict[str, Any] = {"cable": cable_row.params, **body.model_dump(exclude_none=True)}
    if body.start is not None:
        params["start"] = body.start.isoformat()
    if body.from_conditions:
        params["conditions"] = stored_conditions(session, cable_row)
    simulation_inputs(params)  # bad input -> 422 now, never a failed job
    row = submit(session, "simulation", params, cable_row.id)
    return {"job_id": row.id, "state": row.state, "href": f"/api/v1/jobs/{row.id}"}


def _public(row: SimulationRow, name: str) -> dict[str, Any]:
    doc = result_public(row, name)
    doc["params"] = {
        k: v for k, v in (row.params or {}).items() if k not in ("cable", "conditions")
    }
    doc["mcap_href"] = (
        f"/api/v1/cables/{name}/simulations/{row.id}/mcap" if row.mcap is not None else None
    )
    return doc


@router.get("", response_model=list[AnalysisPublic])
def list_simulations(
    name: str, session: SessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 200
):
    """Stored simulations of the cable, newest first."""
    cable_row = get_cable(session, name)
    return [_public(r, name) for r in history(session, cable_row, SimulationRow, limit)]


def _get(session, name: str, sim_id: int) -> SimulationRow:
    cable_row = get_cable(session, name)
    row = session.get(SimulationRow, sim_id)
    if row is None or row.cable_id != cable_row.id:
        raise NotFound(f"simulation {sim_id} not found for cable {name!r}")
    return row


@router.get("/{sim_id}", response_model=AnalysisPublic)
def get_simulation(name: str, sim_id: int, session: SessionDep):
    """One stored simulation: scenario, summary, link to its MCAP."""
    return _public(_get(session, name, sim_id), name)


@router.get("/{sim_id}/mcap", response_class=Response)
def get_simulation_mcap(name: str, sim_id: int, session: SessionDep):
    """The simulated time series as an MCAP field log (opens like a field log)."""
    row = _get(session, name, sim_id)
    if row.mcap is None:
        raise NotFound(f"simulation {sim_id} has no stored MCAP")
    return Response(
        content=row.mcap,
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="{name}-simulation-{sim_id}.mcap"'},
    )
