"""Database: typed SQLAlchemy 2.0 tables, engine and sessions.

The schema is made only by the Alembic migrations in ``migrations/``
(``shm db upgrade``; ``shm serve`` runs it first); this module never calls
``create_all``. Every table shares one ``MetaData`` with a naming
convention so that constraint names are the same on SQLite and PostgreSQL
and migrations can refer to them.

Result tables of the studies (``identifications``, ``calibrations``,
``simulations``, ``damper_studies``, ``diagnoses``) share one shape,
:class:`ResultMixin`: ``cable_id``, ``job_id`` (nullable), ``created_at``,
``params`` (JSON, what was asked) and ``result`` (JSON, the answer). They
are history: rows are added, never updated, so trends over time can be
drawn per cable.
"""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np
import zstandard
from sqlalchemy import (
    JSON,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    TypeDecorator,
    create_engine,
    event,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.engine import Engine
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

JSONType = JSON().with_variant(JSONB(), "postgresql")


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite stores naive UTC)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value.astimezone(UTC)


def utcnow() -> datetime:
    """Now, timezone-aware UTC."""
    return datetime.now(UTC)


class Base(DeclarativeBase):
    """Declarative base: one MetaData with the naming convention, JSON for dicts."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map: ClassVar = {
        dict[str, Any]: JSONType,
        list[Any]: JSONType,
        datetime: UTCDateTime,
    }


class CableRow(Base):
    """A registered cable: its JSON form (CONTRACT "Cable") and the preset it came from."""

    __tablename__ = "cables"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    preset: Mapped[str | None] = mapped_column(String(100))
    params: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class RecordRow(Base):
    """One acceleration window, samples lossless (float64, zstd), unique by content."""

    __tablename__ = "records"
    __table_args__ = (Index("ix_records_cable_start", "cable_id", "start"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"))
    start: Mapped[datetime]
    sample_rate_hz: Mapped[float] = mapped_column(Float)
    n_samples: Mapped[int] = mapped_column(Integer)
    axes: Mapped[str] = mapped_column(String(3))
    samples: Mapped[bytes] = mapped_column(LargeBinary)
    content_hash: Mapped[str] = mapped_column(String(64), unique=True)
    conditions: Mapped[dict[str, Any]] = mapped_column(default=dict)
    source: Mapped[str | None] = mapped_column(String(500))
    ingest_file_id: Mapped[int | None] = mapped_column(
        ForeignKey("ingested_files.id", ondelete="SET NULL")
    )
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class IngestedFile(Base):
    """A file taken in by ``shm ingest`` or the scheduled scan, unique by content."""

    __tablename__ = "ingested_files"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    name: Mapped[str] = mapped_column(String(1000))
    size_bytes: Mapped[int] = mapped_column(Integer)
    n_records: Mapped[int] = mapped_column(Integer, default=0)
    n_new: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class JobRow(Base):
    """A long piece of work: state queued/running/succeeded/failed/interrupted."""

    __tablename__ = "jobs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(100))
    state: Mapped[str] = mapped_column(String(20), default="queued", index=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    params: Mapped[dict[str, Any]]
    result: Mapped[dict[str, Any] | None]
    error: Mapped[str | None] = mapped_column(Text)
    cable_id: Mapped[int | None] = mapped_column(ForeignKey("cables.id", ondelete="SET NULL"))
    executor: Mapped[str | None] = mapped_column(String(200))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]
    updated_at: Mapped[datetime | None]


class ResultMixin:
    """Columns shared by the result-history tables."""

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    params: Mapped[dict[str, Any]]
    result: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class IdentificationRow(ResultMixin, Base):
    """Modal identification of a set of records (``params.record_ids``)."""

    __tablename__ = "identifications"
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    data_start: Mapped[datetime | None]
    data_end: Mapped[datetime | None]


class CalibrationRow(ResultMixin, Base):
    """Mass recalibration against the model."""

    __tablename__ = "calibrations"
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    identification_id: Mapped[int | None] = mapped_column(
        ForeignKey("identifications.id", ondelete="SET NULL")
    )
    data_start: Mapped[datetime | None]
    data_end: Mapped[datetime | None]


class SimulationRow(ResultMixin, Base):
    """A wind scenario; the response as an MCAP field log (bytes) or a path."""

    __tablename__ = "simulations"
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    mcap: Mapped[bytes | None] = mapped_column(LargeBinary)
    mcap_path: Mapped[str | None] = mapped_column(String(1000))


class DamperStudyRow(ResultMixin, Base):
    """A damper placement sweep and its recommendation."""

    __tablename__ = "damper_studies"
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))


class DiagnosisRow(ResultMixin, Base):
    """A sim-to-real gap diagnosis."""

    __tablename__ = "diagnoses"
    cable_id: Mapped[int] = mapped_column(ForeignKey("cables.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))


RESULT_TABLES: dict[str, type[Base]] = {
    "identifications": IdentificationRow,
    "calibrations": CalibrationRow,
    "simulations": SimulationRow,
    "damper_studies": DamperStudyRow,
    "diagnoses": DiagnosisRow,
}
"""Result-history tables by name (see docs/architecture.md, "Jobs and results")."""


# --- samples -------------------------------------------------------------------------

_ZSTD_LEVEL = 9


def pack_samples(window: np.ndarray) -> bytes:
    """``(n_axes, n)`` float64 -> zstd-compressed little-endian bytes (lossless)."""
    raw = np.ascontiguousarray(window, dtype="<f8").tobytes()
    return zstandard.ZstdCompressor(level=_ZSTD_LEVEL).compress(raw)


def unpack_samples(blob: bytes, n_axes: int, n_samples: int) -> np.ndarray:
    """Inverse of :func:`pack_samples`: an ``(n_axes, n_samples)`` float64 array."""
    raw = zstandard.ZstdDecompressor().decompress(blob, max_output_size=8 * n_axes * n_samples)
    return np.frombuffer(raw, dtype="<f8").reshape(n_axes, n_samples).copy()


def content_hash(cable_name: str, start: datetime, axes: str, window: np.ndarray) -> str:
    """SHA-256 over cable, start (UTC, µs), axis names and the float64 samples."""
    h = hashlib.sha256()
    h.update(cable_name.encode())
    h.update(b"\x00")
    h.update(start.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ").encode())
    h.update(b"\x00")
    h.update(axes.encode())
    h.update(b"\x00")
    h.update(np.ascontiguousarray(window, dtype="<f8").tobytes())
    return h.hexdigest()


# --- engine --------------------------------------------------------------------------


def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


def make_engine(url: str) -> Engine:
    """An engine for ``url``; SQLite gets WAL, foreign keys and a 30 s busy timeout."""
    if url.startswith("sqlite"):
        engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False})
        event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)


@lru_cache(maxsize=8)
def engine_for(url: str) -> Engine:
    """One engine per URL per process."""
    return make_engine(url)


@lru_cache(maxsize=8)
def sessionmaker_for(url: str) -> sessionmaker:
    """One session factory per URL per process (``expire_on_commit=False``)."""
    return sessionmaker(engine_for(url), expire_on_commit=False)


__all__ = [
    "RESULT_TABLES",
    "Base",
    "CableRow",
    "CalibrationRow",
    "DamperStudyRow",
    "DiagnosisRow",
    "IdentificationRow",
    "IngestedFile",
    "JobRow",
    "RecordRow",
    "ResultMixin",
    "SimulationRow",
    "content_hash",
    "engine_for",
    "make_engine",
    "pack_samples",
    "sessionmaker_for",
    "unpack_samples",
    "utcnow",
]
