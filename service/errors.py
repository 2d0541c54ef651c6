"""Errors of the service layer and the HTTP status each one means.

The API turns them into ``{"detail": ...}`` answers (service/api/app.py);
the CLI into exit status 2 (bad input) or 1.
"""

from __future__ import annotations

from typing import Any


class ServiceError(Exception):
    """Base: ``status`` is the HTTP code, ``detail`` the message, ``extra`` more JSON fields."""

    status = 400

    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra


class NotFound(ServiceError):
    """Something named in the request does not exist (404)."""

    status = 404


class Conflict(ServiceError):
    """The request collides with what is stored, e.g. a duplicate record (409)."""

    status = 409


class BadRequest(ServiceError):
    """Unusable request that is not a field validation error (422)."""

    status = 422
