"""The edges of the stay-cable service: HTTP API, database, ingestion, jobs, CLI."""

__version__ = "0.1.0"
