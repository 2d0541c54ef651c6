"""Damper placement studies: ``POST`` starts a job (202) with progress, ``GET`` lists / fetches.

The job (``service.study_jobs.run_damper_study_job``) stores the ranked
configurations with their objectives, the best unconstrained configuration
and the recommendation (docs/wind_and_dampers.md).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, status
from pydantic import BaseModel, ConfigDict, Field

from service.analysis import history, result_public
from service.api.deps import SessionDep
from service.api.routes.simulations import stored_conditions
from service.api.schemas import AnalysisPublic, JobAccepted
from service.db import DamperStudyRow
from service.errors import NotFound
from service.jobs import submit
from service.store import get_cable
from service.study_jobs import DEFAULT_STUDY_SCENARIO, study_inputs

router = APIRouter(prefix="/cables/{name}/damper-studies", tags=["damper studies"])


class DamperStudyCreate(BaseModel):
    """A damper placement sweep (every option: docs/wind_and_dampers.md)."""

    model_config = ConfigDict(extra="forbid")
    scenario: str | dict[str, Any] = Field(DEFAULT_STUDY_SCENARIO, description="wind SPEC")
    duration_s: float | None = Field(None, gt=0, le=3600)
    from_conditions: Literal["design", "replay"] | None = None
    every: int | None = Field(None, ge=1, description="upper end at every k-th node (1 = all)")
    points: list[int] | None = Field(None, description="lower points 0-9 (default all)")
    spacing_m: float | None = Field(None, gt=0, description="ring spacing; default = height")
    z_limit_m: float = Field(3.0, gt=0, description="lower end within this of the plane")
    deck_y_m: float = 0.0
    damper: str | None = Field(None, description="optimal | table-si | table-kgf | c=..,k=..")
    weights: dict[str, float] | None = None
    objective: Literal["dynamic_displacement", "displacement", "stress_range"] = (
        "dynamic_displacement"
    )
    nodes: int | None = Field(None, ge=5, le=2001)
    time_domain: str = Field("auto", description="auto | all | none | top:K")
    dt_s: float = Field(0.025, gt=0, le=0.1)
    output_every: int = Field(2, ge=1)
    seed: int | None = Field(None, ge=0)


@router.post("", response_model=JobAccepted, status_code=status.HTTP_202_ACCEPTED)
def create_damper_study(name: str, body: DamperStudyCreate, session: SessionDep):
    """Start a damper study job; ``GET /api/v1/jobs/{job_id}`` gives progress and the result."""
    cable_row = get_cable(session, name)
    params: dict[str, Any] = {"cable": cable_row.params, **body.model_dump(exclude_none=True)}
    if body.from_conditions:
        params["conditions"] = stored_conditions(session, cable_row)
    study_inputs(params)  # bad input -> 422 now
    row = submit(session, "damper_study", params, cable_row.id)
    return {"job_id": row.id, "state": row.state, "href": f"/api/v1/jobs/{row.id}"}


def _public(row: DamperStudyRow, name: str) -> dict[str, Any]:
    doc = result_public(row, name)
    doc["params"] = {
        k: v for k, v in (row.params or {}).items() if k not in ("cable", "conditions")
    }
    return doc


@router.get("", response_model=list[AnalysisPublic])
def list_damper_studies(
    name: str, session: SessionDep, limit: Annotated[int, Query(ge=1, le=1000)] = 200
):
    """Stored damper studies of the cable, newest first."""
    cable_row = get_cable(session, name)
    return [_public(r, name) for r in history(session, cable_row, DamperStudyRow, limit)]


@router.get("/{study_id}", response_model=AnalysisPublic)
def get_damper_study(name: str, study_id: int, session: SessionDep):
    """One stored damper study."""
    cable_row = get_cable(session, name)
    row = session.get(DamperStudyRow, study_id)
    if row is None or row.cable_id != cable_row.id:
        raise NotFound(f"damper study {study_id} not found for cable {name!r}")
    return _public(row, name)
