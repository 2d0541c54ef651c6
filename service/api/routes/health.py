"""``GET /api/v1/health``: liveness and database reachability (no key needed)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

from service import __version__
from service.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
def health(request: Request):
    settings = request.app.state.settings
    try:
        with request.app.state.sessionmaker() as s:
            s.execute(text("SELECT 1"))
        db = "ok"
    except Exception as exc:  # the point of the endpoint
        db = f"unreachable: {type(exc).__name__}"
    body = {
        "status": "ok" if db == "ok" else "degraded",
        "database": db,
        "version": __version__,
        "open_access": not settings.keys,
    }
    return JSONResponse(body, status_code=200 if db == "ok" else 503)
