"""Routers, one per resource; each module exposes ``router`` (an ``APIRouter``)."""
