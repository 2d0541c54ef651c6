"""``GET /api/v1/jobs/{id}``: state, progress 0..1, result or error of a long job."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from service.api.deps import SessionDep
from service.api.schemas import ID_MAX, JobPublic
from service.db import JobRow
from service.errors import NotFound
from service.jobs import job_public

router = APIRouter(prefix="/jobs", tags=["jobs"])


@router.get("/{job_id}", response_model=JobPublic)
def read_job(job_id: Annotated[int, Path(le=ID_MAX)], session: SessionDep):
    row = session.get(JobRow, job_id)
    if row is None:
        raise NotFound(f"job {job_id} not found")
    return job_public(row)
