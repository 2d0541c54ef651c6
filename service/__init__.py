"""The edges of the stay-cable service: HTTP API, database, ingestion, jobs, CLI."""
