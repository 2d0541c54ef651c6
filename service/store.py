"""What the API and the CLI do with the database: cables, records, ingestion.

One implementation of each operation; ``service/api`` and ``service/cli``
both call these. Functions take a SQLAlchemy ``Session`` and leave the
transaction to the caller unless they say otherwise (ingestion of a file
commits exactly one transaction per file).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime
from functools import lru_cache
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from model.cable import PRESETS, Cable, cable_from_dict, cable_to_dict, preset
from model.errors import ModelInputError
from service.db import (
    CableRow,
    IngestedFile,
    RecordRow,
    content_hash,
    pack_samples,
    unpack_samples,
)
from service.errors import Conflict, NotFound
from service.records import AXES, RecordError, RecordIn, read_record_bytes

# --- cables --------------------------------------------------------------------------


def cable_of(row: CableRow) -> Cable:
    """The model's :class:`Cable` for a stored cable."""
    return cable_from_dict(row.params)


def cable_public(row: CableRow) -> dict[str, Any]:
    """The CONTRACT form of a stored cable, plus id, preset and created_at."""
    return {"id": row.id, **row.params, "preset": row.preset, "created_at": row.created_at}


CABLE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")
"""A cable name: it is a URL path segment (``/cables/{name}``) and an MCAP topic segment
(``/cables/{name}/acceleration``), so no ``/``, spaces or control characters."""


def check_cable_name(name: Any) -> str:
    """``name`` if it is a valid cable name, else ``ModelInputError("name", …)``."""
    if not isinstance(name, str) or CABLE_NAME.fullmatch(name) is None:
        raise ModelInputError(
            "name",
            f"{name!r} is not a cable name: 1-200 of A-Z a-z 0-9 . _ -, starting with a "
            "letter or digit (it appears in URLs and MCAP topics)",
        )
    return name


def get_cable(session: Session, name: str) -> CableRow:
    """The registered cable ``name``, or :class:`NotFound` (404)."""
    row = None
    if "\x00" not in name:  # PostgreSQL refuses NUL in text; such a name is never registered
        row = session.scalar(select(CableRow).where(CableRow.name == name))
    if row is None:
        raise NotFound(f"cable {name!r} is not registered (POST /api/v1/cables first)")
    return row


def find_cable(session: Session, name: str) -> CableRow | None:
    """The registered cable ``name`` or None."""
    if "\x00" in name:
        return None
    return session.scalar(select(CableRow).where(CableRow.name == name))


def cable_from_request(body: Mapping[str, Any]) -> tuple[Cable, str | None]:
    """A cable from a request: ``{"name", "preset"}`` or the full CONTRACT form.

    A preset may be given with overrides (``{"name": "C2", "preset": …, "m_kg_per_m": 40}``).
    Raises ``ModelInputError`` naming the field.
    """
    if not isinstance(body, Mapping):
        raise ModelInputError("body", "a cable must be a JSON object")
    data = dict(body)
    preset_name = data.pop("preset", None)
    if preset_name is not None:
        if not isinstance(preset_name, str) or preset_name not in PRESETS:
            raise ModelInputError(
                "preset", f"unknown preset {preset_name!r} (known: {', '.join(sorted(PRESETS))})"
            )
        base = cable_to_dict(preset(preset_name))
        base.update({k: v for k, v in data.items() if v is not None})
        data = base
    check_cable_name(data.get("name"))
    return cable_from_dict(data), preset_name


def register_cable(session: Session, body: Mapping[str, Any]) -> CableRow:
    """Register a cable (flushes); a name already taken is :class:`Conflict` (409)."""
    cable, preset_name = cable_from_request(body)
    existing = find_cable(session, cable.name)
    if existing is not None:
        raise Conflict(f"cable {cable.name!r} is already registered", cable_id=existing.id)
    row = CableRow(name=cable.name, preset=preset_name, params=cable_to_dict(cable))
    try:
        with session.begin_nested():
            session.add(row)
    except IntegrityError:  # registered concurrently by another request
        raise Conflict(f"cable {cable.name!r} is already registered") from None
    return row


def ensure_cable(session: Session, body: Mapping[str, Any]) -> tuple[CableRow, bool]:
    """Register the cable unless one of that name exists; returns (row, created)."""
    cable, _ = cable_from_request(body)
    existing = find_cable(session, cable.name)
    if existing is not None:
        return existing, False
    return register_cable(session, body), True


# --- records -------------------------------------------------------------------------


@lru_cache(maxsize=64)
def _first_mode_estimate_hz(params_json: str) -> float:
    """Taut-string fundamental of a stored cable (for the window usability check)."""
    from model.static import static_state
    from model.theory import taut_string_hz

    cable = cable_from_dict(json.loads(params_json))
    st = static_state(cable)
    return float(taut_string_hz(1, st.mean_tension_n, cable.m_kg_per_m, st.stretched_length_m)[0])


def check_usable(cable_row: CableRow, rec: RecordIn) -> None:
    """Refuse (422) a window that cannot resolve the cable's first mode.

    Uses ``model.identification.check_window``: the Nyquist frequency must be
    above the cable's first mode (taut-string estimate f1 from the static
    tension) and the window must hold enough periods of 0.9 f1.
    """
    from model.identification import check_window

    f1 = _first_mode_estimate_hz(json.dumps(cable_row.params, sort_keys=True))
    kwargs = {"f_low_hz": 0.9 * f1, "f_high_hz": f1}
    try:
        check_window(rec.sample_rate_hz, rec.n_samples, **kwargs)
    except ModelInputError as exc:
        raise RecordError(exc.field, exc.reason) from None


def _insert(session: Session):
    dialect = session.get_bind().dialect.name
    if dialect == "postgresql":
        return postgresql.insert(RecordRow)
    if dialect == "sqlite":
        return sqlite.insert(RecordRow)
    raise RuntimeError(f"unsupported database {dialect!r} (SQLite or PostgreSQL)")


def record_values(cable_row: CableRow, rec: RecordIn) -> dict[str, Any]:
    """Column values for storing ``rec`` under ``cable_row``."""
    window, names = rec.window()
    axes = "".join(names)
    return {
        "cable_id": cable_row.id,
        "start": rec.start,
        "sample_rate_hz": float(rec.sample_rate_hz),
        "n_samples": rec.n_samples,
        "axes": axes,
        "samples": pack_samples(window),
        "content_hash": content_hash(cable_row.name, rec.start, axes, window),
        "conditions": dict(rec.conditions),
        "source": rec.source,
    }


@dataclass(frozen=True)
class Stored:
    """Outcome of storing one record: its id and whether it is new."""

    id: int
    new: bool
    start: datetime


def store_records(
    session: Session,
    items: Sequence[tuple[CableRow, RecordIn]],
    *,
    ingest_file_id: int | None = None,
) -> list[Stored]:
    """Store records, each at most once by content (in the caller's transaction).

    ``INSERT … ON CONFLICT (content_hash) DO NOTHING``: two concurrent
    requests with the same content cannot both store it; the loser gets the
    existing id back with ``new=False``.
    """
    out: list[Stored] = []
    for cable_row, rec in items:
        values = record_values(cable_row, rec)
        values["ingest_file_id"] = ingest_file_id
        stmt = (
            _insert(session)
            .values(**values)
            .on_conflict_do_nothing(index_elements=["content_hash"])
            .returning(RecordRow.id)
        )
        new_id = session.execute(stmt).scalar()
        if new_id is not None:
            out.append(Stored(int(new_id), True, rec.start))
        else:
            old = session.scalar(
                select(RecordRow.id).where(RecordRow.content_hash == values["content_hash"])
            )
            out.append(Stored(int(old), False, rec.start))
    return out


def record_in(row: RecordRow) -> RecordIn:
    """The stored record back as a :class:`RecordIn` (samples exact)."""
    names = tuple(row.axes)
    window = unpack_samples(row.samples, len(names), row.n_samples)
    return RecordIn(
        start=row.start,
        sample_rate_hz=row.sample_rate_hz,
        axes={a: window[i] for i, a in enumerate(names)},
        conditions=dict(row.conditions or {}),
        source=row.source,
    )


def record_summary(row: RecordRow, cable_name: str | None = None) -> dict[str, Any]:
    """A record's metadata without samples (for lists)."""
    out = {
        "id": row.id,
        "cable_id": row.cable_id,
        "start": row.start,
        "sample_rate_hz": row.sample_rate_hz,
        "n_samples": row.n_samples,
        "duration_s": row.n_samples / row.sample_rate_hz,
        "axes": list(row.axes),
        "conditions": row.conditions or {},
        "source": row.source,
        "content_hash": row.content_hash,
        "created_at": row.created_at,
    }
    if cable_name is not None:
        out["cable"] = cable_name
    return out


_ID_MAX = 2**31 - 1  # id columns are INTEGER (32-bit on PostgreSQL)


def select_records(
    session: Session,
    cable_row: CableRow,
    *,
    ids: Sequence[int] | None = None,
    start: datetime | None = None,
    end: datetime | None = None,
    limit: int | None = None,
    offset: int = 0,
) -> list[RecordRow]:
    """Records of a cable by ids, or those starting in ``[start, end)``, oldest first.

    Ids that do not exist or belong to another cable are :class:`NotFound`.
    """
    q = select(RecordRow).where(RecordRow.cable_id == cable_row.id)
    if ids is not None:
        ids = [int(i) for i in ids]
        # an id no id column holds cannot exist (and would overflow the driver)
        ok = [i for i in ids if 1 <= i <= _ID_MAX]
        rows = list(session.scalars(q.where(RecordRow.id.in_(ok)).order_by(RecordRow.start)))
        missing = sorted(set(ids) - {r.id for r in rows})
        if missing:
            raise NotFound(
                f"record(s) {', '.join(map(str, missing))} not found for cable {cable_row.name!r}"
            )
        return rows
    if start is not None:
        q = q.where(RecordRow.start >= start)
    if end is not None:
        q = q.where(RecordRow.start < end)
    q = q.order_by(RecordRow.start, RecordRow.id).offset(offset)
    if limit is not None:
        q = q.limit(limit)
    return list(session.scalars(q))


# --- ingestion of a file -------------------------------------------------------------


@dataclass
class IngestReport:
    """What ingesting one file did."""

    name: str
    sha256: str
    records: list[dict[str, Any]] = field(default_factory=list)
    n_new: int = 0
    n_duplicate: int = 0
    already_ingested: bool = False
    file_id: int | None = None

    @property
    def message(self) -> str:
        """One line for a person."""
        if self.already_ingested:
            return f"{self.name}: already ingested (file {self.file_id}); nothing new stored"
        if self.n_new == 0:
            return f"{self.name}: nothing new: all {self.n_duplicate} window(s) were stored before"
        dup = f", {self.n_duplicate} already stored" if self.n_duplicate else ""
        return f"{self.name}: {self.n_new} new record(s) stored{dup}"

    def as_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "file": self.name,
            "sha256": self.sha256,
            "file_id": self.file_id,
            "new": self.n_new,
            "duplicates": self.n_duplicate,
            "already_ingested": self.already_ingested,
            "records": [
                {**r, "start": r["start"].isoformat().replace("+00:00", "Z")}
                if isinstance(r.get("start"), datetime)
                else r
                for r in self.records
            ],
            "message": self.message,
        }


def parse_file(
    name: str, data: bytes, *, window_s: float = 16.0, default_cable: str | None = None
) -> list[tuple[str, RecordIn]]:
    """Records of a file's bytes with their cable names (JSON/CSV/MCAP by suffix).

    A record whose file names no cable takes ``default_cable``; with neither
    it is refused (never stored under a guessed cable).
    """
    if name.lower().endswith(".mcap"):
        from service.mcap_io import read_field_log

        items: list[tuple[str | None, RecordIn]] = list(read_field_log(data, window_s=window_s))
    else:
        items = read_record_bytes(name, data)
    out: list[tuple[str, RecordIn]] = []
    for cable, rec in items:
        cable = cable or default_cable
        if not cable:
            raise RecordError(
                "cable", f"{name}: the file names no cable (add \"cable\" / '# cable:' or --cable)"
            )
        if not rec.source:
            rec = replace(rec, source=name)
        out.append((cable, rec))
    if not out:
        raise RecordError("file", f"{name}: no complete window in the file")
    return out


def ingest_bytes(
    session: Session,
    name: str,
    data: bytes,
    *,
    window_s: float = 16.0,
    default_cable: str | None = None,
) -> IngestReport:
    """Ingest one file in ONE transaction (committed here): all its records or none.

    The file is known by its SHA-256: the same content twice stores nothing
    new and says so. Every cable it names must be registered (else 404,
    nothing stored); every window must be usable (else 422, nothing stored).
    """
    sha = hashlib.sha256(data).hexdigest()
    report = IngestReport(name=name, sha256=sha)
    seen = session.scalar(select(IngestedFile).where(IngestedFile.sha256 == sha))
    if seen is not None:
        report.already_ingested = True
        report.file_id = seen.id
        return report
    items = parse_file(name, data, window_s=window_s, default_cable=default_cable)
    cables: dict[str, CableRow] = {}
    for cable_name, _ in items:
        if cable_name not in cables:
            cables[cable_name] = get_cable(session, cable_name)
    for cable_name, rec in items:
        check_usable(cables[cable_name], rec)
    try:
        file_row = IngestedFile(sha256=sha, name=name[-1000:], size_bytes=len(data))
        session.add(file_row)
        try:
            session.flush()
        except IntegrityError:  # the same file ingested concurrently: it won, we store nothing
            session.rollback()
            seen = session.scalar(select(IngestedFile).where(IngestedFile.sha256 == sha))
            report.already_ingested = True
            report.file_id = seen.id if seen is not None else None
            return report
        stored = store_records(
            session, [(cables[c], r) for c, r in items], ingest_file_id=file_row.id
        )
        file_row.n_records = len(stored)
        file_row.n_new = sum(s.new for s in stored)
        session.commit()
    except Exception:
        session.rollback()
        raise
    report.file_id = file_row.id
    report.n_new = file_row.n_new
    report.n_duplicate = len(stored) - file_row.n_new
    report.records = [
        {"id": s.id, "cable": c, "start": s.start, "new": s.new}
        for s, (c, _) in zip(stored, items, strict=True)
    ]
    return report


def common_axes(rows: Sequence[RecordRow]) -> tuple[str, ...]:
    """The axes every selected record has, in x, y, z order (none in common: 422)."""
    axes_sets = {r.axes for r in rows}
    common = tuple(a for a in AXES if all(a in s for s in axes_sets))
    if not common:
        raise RecordError("records", "the selected records share no axis")
    return common


def windows_of(rows: Sequence[RecordRow]) -> tuple[list[np.ndarray], float, tuple[str, ...]]:
    """The model's input from stored records: windows, the common rate, the common axes.

    Records of different rates or axes cannot be averaged together: 422.
    """
    if not rows:
        raise RecordError("records", "no records selected")
    rates = {r.sample_rate_hz for r in rows}
    if len(rates) > 1:
        raise RecordError(
            "records", f"records at different sample rates {sorted(rates)}: select one rate"
        )
    common = common_axes(rows)
    windows = []
    for r in rows:
        rec = record_in(r)
        windows.append(np.vstack([rec.axes[a] for a in common]))
    return windows, rates.pop(), common
