"""The FastAPI application: ``create_app(settings)``; ``app`` for ``uvicorn service.api.app:app``.

At start-up (lifespan): jobs left running by a previous process are marked
``interrupted``; the scheduled ingestion of ``SHM_INGEST_DIR`` starts; and
the service says loudly (log, stderr) when it runs without API keys. The
schema is NOT made here: ``shm serve`` migrates before starting.
"""

from __future__ import annotations

import logging
import os
import sys
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DataError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from model.errors import ConvergenceError, ModelInputError
from service import __version__
from service.config import Settings, get_settings
from service.db import sessionmaker_for
from service.errors import ServiceError

log = logging.getLogger("shm.api")

API_PREFIX = "/api/v1"


class BodyLimit:
    """Pure ASGI middleware: 413 for a body above ``max_bytes`` (declared or streamed)."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None:
            try:
                too_big = int(declared) > self.max_bytes
            except ValueError:
                too_big = False
            if too_big:
                await self._refuse(send)
                return
        seen = 0
        refused = False

        async def limited_receive() -> Message:
            nonlocal seen, refused
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    refused = True
                    raise _TooLarge
            return message

        started = False
        replaced = False

        async def tracking_send(message: Message) -> None:
            # FastAPI turns any error while reading a body for pydantic into its own
            # 400 "error parsing the body": once over the limit, answer 413 instead.
            nonlocal started, replaced
            if replaced:
                return
            if message["type"] == "http.response.start":
                started = True
                if refused:
                    replaced = True
                    await self._refuse(send)
                    return
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await self._refuse(send)
        except Exception:
            if refused and not started:
                await self._refuse(send)
            else:
                raise

    async def _refuse(self, send: Send) -> None:
        body = (
            b'{"detail":"request body larger than the limit of %d bytes (SHM_MAX_BODY_BYTES)"}'
            % self.max_bytes
        )
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


def _error(status: int, detail: Any, **extra: Any) -> JSONResponse:
    return JSONResponse(jsonable_encoder({"detail": detail, **extra}), status_code=status)


def _first_line(obj: object) -> str:
    return str(obj).strip().splitlines()[0] if str(obj).strip() else type(obj).__name__


def _raised_binding_parameters(exc: BaseException) -> bool:
    """True when ``exc`` came out of SQLAlchemy/the driver binding a statement's parameters
    (SQLite: "Python int too large to convert to SQLite INTEGER")."""
    tb = exc.__traceback__
    last = None
    while tb is not None:
        last = tb.tb_frame.f_code.co_filename
        tb = tb.tb_next
    return last is not None and f"{os.sep}sqlalchemy{os.sep}" in last


def _install_handlers(app: FastAPI) -> None:
    @app.exception_handler(ServiceError)
    async def service_error(_: Request, exc: ServiceError) -> JSONResponse:
        return _error(exc.status, exc.detail, **exc.extra)

    @app.exception_handler(ModelInputError)
    async def model_input_error(_: Request, exc: ModelInputError) -> JSONResponse:
        return _error(422, str(exc), field=exc.field)

    @app.exception_handler(ConvergenceError)
    async def convergence_error(_: Request, exc: ConvergenceError) -> JSONResponse:
        return _error(422, f"the model did not converge for this input: {exc}")

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        parts = []
        for e in errors:
            loc = ".".join(str(p) for p in e.get("loc", ()) if p != "body")
            parts.append(f"{loc}: {e.get('msg')}" if loc else str(e.get("msg")))
        return _error(422, "; ".join(parts) or "invalid request", errors=errors)

    @app.exception_handler(DataError)
    async def data_error(_: Request, exc: DataError) -> JSONResponse:
        # PostgreSQL refused a value of the request (an id beyond bigint, NUL in text):
        # the sender's fault, but the route should have refused it first - log it.
        log.warning("database refused a request value: %s", exc.orig)
        return _error(
            422,
            f"a value of the request is out of range for the database ({_first_line(exc.orig)})",
        )

    @app.exception_handler(OverflowError)
    async def overflow_error(request: Request, exc: OverflowError) -> JSONResponse:
        if not _raised_binding_parameters(exc):
            raise exc  # an overflow in the service's own arithmetic is a defect: 500
        log.warning("database driver refused a request value: %s", exc)
        return _error(422, f"a number of the request is out of range for the database ({exc})")

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        resp = _error(exc.status_code, exc.detail)
        if exc.headers:
            resp.headers.update(exc.headers)
        return resp


def create_app(settings: Settings | None = None) -> FastAPI:
    """The API for ``settings`` (default: from the environment)."""
    from service import jobs, scheduler
    from service.api.deps import authorize
    from service.api.routes import analysis, cables, health, ingest, records
    from service.api.routes import jobs as jobs_routes

    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        with app.state.sessionmaker() as s:
            n = jobs.mark_interrupted(s)
        if n:
            log.warning("%d job(s) left by a previous process marked interrupted", n)
        if not settings.keys:
            msg = (
                "WARNING: SHM_API_KEYS is not set: the service runs OPEN - anyone who can "
                "reach it can write. Set SHM_API_KEYS=key:write,... for production."
            )
            print(msg, file=sys.stderr, flush=True)
        scan = None
        if settings.ingest_dir is not None:
            scan = scheduler.FolderScanner(
                settings.ingest_dir,
                app.state.sessionmaker,
                interval_s=settings.ingest_interval_s,
                window_s=settings.window_s,
            )
            scan.start()
        app.state.scanner = scan
        try:
            yield
        finally:
            if scan is not None:
                scan.stop()
            jobs.shutdown_local(settings.database_url)

    app = FastAPI(
        title="stay-cable-shm",
        version=__version__,
        description="Structural-health monitoring of stay cables: records, field logs, "
        "identification, calibration, simulations, damper studies, diagnosis.",
        lifespan=lifespan,
        dependencies=[Depends(authorize)],
        openapi_url=f"{API_PREFIX}/openapi.json",
        docs_url=f"{API_PREFIX}/docs",
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.sessionmaker = sessionmaker_for(settings.database_url)
    _install_handlers(app)
    for module in (health, cables, records, ingest, analysis, jobs_routes):
        app.include_router(module.router, prefix=API_PREFIX)
    for extra in _area_routers():
        app.include_router(extra, prefix=API_PREFIX)
    _mount_dashboard(app)
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    return app


STATIC_DIR = Path(__file__).resolve().parent.parent / "static"


def _mount_dashboard(app: FastAPI) -> None:
    """Serve the dashboard (``service/static/``, vendored assets only) at ``/``."""
    if (STATIC_DIR / "index.html").exists():
        from fastapi.staticfiles import StaticFiles

        app.mount("/", StaticFiles(directory=STATIC_DIR, html=True), name="dashboard")


AREA_ROUTERS = (
    "service.api.routes.simulations",
    "service.api.routes.damper_studies",
    "service.api.routes.diagnosis",
    "service.api.routes.dashboard",
    "service.api.views",  # DASH: the dashboard's read views (service/api/views.py)
)
"""Routers of the other areas, included when their module exists (see docs/architecture.md)."""


def _area_routers() -> list:
    import importlib

    out = []
    for name in AREA_ROUTERS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        out.append(module.router)
    return out


def __getattr__(name: str) -> Any:  # ``uvicorn service.api.app:app``
    if name == "app":
        return create_app()
    raise AttributeError(name)
