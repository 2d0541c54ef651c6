"""The HTTP API (FastAPI): ``create_app`` in :mod:`service.api.app`, one router per resource."""
