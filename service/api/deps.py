"""Dependencies shared by the routers (``Annotated`` aliases, as in the FastAPI template).

- ``SessionDep``: a database session for the request (closed afterwards).
- ``SettingsDep``: the app's :class:`service.config.Settings`.
- ``require_scope(scope)``: a dependency refusing the request without a key
  of that scope (401 no/unknown key, 403 key without the scope) when keys
  are configured. The app applies ``read`` to GET and ``write`` to every
  other method globally; admin-only routes add ``AdminDep``.
"""

from __future__ import annotations

import hmac
from collections.abc import Callable, Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session

from service.config import SCOPES, Settings

_OPEN_PATHS = ("/api/v1/health",)


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


def get_session(request: Request) -> Iterator[Session]:
    with request.app.state.sessionmaker() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]
SettingsDep = Annotated[Settings, Depends(get_settings_dep)]


def api_key_of(request: Request) -> str | None:
    """The key from ``X-API-Key`` or ``Authorization: Bearer …``."""
    key = request.headers.get("x-api-key")
    if key:
        return key.strip()
    auth = request.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    return None


def scope_of_key(keys: dict[str, str], key: str) -> str | None:
    """The scope of ``key``, compared in constant time against EVERY configured key.

    A dict lookup (or ``==``) returns sooner the earlier the first differing
    byte, which leaks a key byte by byte to a patient client; ``hmac.compare_digest``
    on the UTF-8 bytes does not (and accepts any characters a header may carry).
    """
    given = key.encode("utf-8", "surrogateescape")
    found = None
    for candidate, scope in keys.items():
        if hmac.compare_digest(given, candidate.encode("utf-8")):
            found = scope
    return found


def check_scope(request: Request, needed: str) -> str | None:
    """Raise 401/403 unless the request's key grants ``needed``; returns the key's scope."""
    settings: Settings = request.app.state.settings
    keys = settings.keys
    if not keys:
        return None
    key = api_key_of(request)
    if key is None:
        if needed == "read" and settings.public_read:
            return None
        raise HTTPException(
            401,
            "an API key is required (header X-API-Key or Authorization: Bearer)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    scope = scope_of_key(keys, key)
    if scope is None:
        raise HTTPException(401, "unknown API key", headers={"WWW-Authenticate": "Bearer"})
    if SCOPES.index(scope) < SCOPES.index(needed):
        raise HTTPException(403, f"this API key has scope {scope!r}; {needed!r} is needed")
    return scope


def authorize(request: Request) -> None:
    """Global dependency: GET/HEAD need ``read``, other methods ``write``."""
    if request.url.path in _OPEN_PATHS:
        return
    needed = "read" if request.method in ("GET", "HEAD", "OPTIONS") else "write"
    check_scope(request, needed)


def require_scope(scope: str) -> Callable[[Request], None]:
    """A dependency that needs ``scope`` (e.g. ``Depends(require_scope("admin"))``)."""

    def dep(request: Request) -> None:
        check_scope(request, scope)

    return dep


AdminDep = Depends(require_scope("admin"))
