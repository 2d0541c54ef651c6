"""Read-only views the dashboard needs that the core API does not give.

Aggregations of what is stored (latest state of a cable, trends of the
identification history against time, temperature and wind), and the averaged
spectrum of chosen records with the identified and the model's predicted
peaks. Numerics are the model's: :func:`model.identification.identify_modes`
and :func:`model.modes.modes`; nothing here computes a frequency itself.

The functions take a session and return JSON-able dicts (a test or the CLI
can call them); the routes at the bottom are thin. The app factory includes
``router`` under ``/api/v1`` (``AREA_ROUTERS`` in :mod:`service.api.app`) and
serves the page and its assets (``service/static/``) at ``/``.
"""

from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime
from functools import lru_cache
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Path, Query, Response
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from model.cable import Cable
from service.analysis import identify_records, latest_calibration
from service.api.deps import SessionDep
from service.api.schemas import ID_MAX
from service.db import (
    RESULT_TABLES,
    CableRow,
    CalibrationRow,
    IdentificationRow,
    JobRow,
    RecordRow,
    SimulationRow,
)
from service.errors import BadRequest, NotFound
from service.store import (
    cable_of,
    cable_public,
    get_cable,
    select_records,
)

OPEN_STATES = ("queued", "running")
CONDITION_KEYS = ("temperature_c", "wind_speed_ms", "wind_direction_deg")
MAX_SPECTRUM_RECORDS = 500


def _iso(t: datetime | None) -> str | None:
    return None if t is None else t.isoformat().replace("+00:00", "Z")


def _num(v: Any) -> float | None:
    """A finite float or None (JSON has no NaN)."""
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _record_ids(row: IdentificationRow) -> list[int]:
    params = row.params or {}
    ids = params.get("record_ids") or params.get("records") or (row.result or {}).get("records")
    return [int(i) for i in ids or []]


def identification_public(row: IdentificationRow) -> dict[str, Any]:
    """A stored identification as the API gives it (its result plus id/time/records)."""
    res = dict(row.result or {})
    return {
        "id": row.id,
        "created_at": _iso(row.created_at),
        "data_start": _iso(row.data_start),
        "data_end": _iso(row.data_end),
        "method": res.get("method"),
        "modes": res.get("modes", []),
        "fundamental_hz": res.get("fundamental_hz"),
        "records": _record_ids(row),
    }


def calibration_public(row: CalibrationRow) -> dict[str, Any]:
    """A stored calibration: mass with its uncertainty and the per-mode residuals."""
    res = dict(row.result or {})
    return {
        "id": row.id,
        "created_at": _iso(row.created_at),
        "identification_id": row.identification_id,
        **{
            k: res.get(k)
            for k in (
                "m_kg_per_m",
                "m_std_kg_per_m",
                "m_range_kg_per_m",
                "tension_at_nominal_mass_n",
                "modes",
                "damping",
            )
        },
    }


def _job_public(j: JobRow) -> dict[str, Any]:
    return {"id": j.id, "kind": j.kind, "state": j.state, "progress": j.progress}


def cable_summary(session: Session, row: CableRow, latest_records: int = 0) -> dict[str, Any]:
    """Latest state of one cable at a glance.

    The latest identification (modes with their uncertainty), the latest
    calibration (mass ± std, residual per mode), the records' count and last
    start with its conditions, the jobs still open, and how many stored
    results of each study there are. With ``latest_records`` > 0, also that
    many newest records (newest first: id, start, sample rate, samples, axes,
    conditions), so that a page needs one call less.
    """
    n_rec, last_start = session.execute(
        select(func.count(RecordRow.id), func.max(RecordRow.start)).where(
            RecordRow.cable_id == row.id
        )
    ).one()
    last_conditions = None
    if last_start is not None:
        last_conditions = session.scalar(
            select(RecordRow.conditions)
            .where(RecordRow.cable_id == row.id, RecordRow.start == last_start)
            .limit(1)
        )
    ident = session.scalar(
        select(IdentificationRow)
        .where(IdentificationRow.cable_id == row.id)
        .order_by(IdentificationRow.created_at.desc(), IdentificationRow.id.desc())
        .limit(1)
    )
    cal = latest_calibration(session, row)
    jobs = session.scalars(
        select(JobRow)
        .where(JobRow.cable_id == row.id, JobRow.state.in_(OPEN_STATES))
        .order_by(JobRow.id)
    ).all()
    counts = {}
    for name, table in RESULT_TABLES.items():
        counts[name] = session.scalar(
            select(func.count(table.id)).where(table.cable_id == row.id)  # type: ignore[attr-defined]
        )
    records: dict[str, Any] = {
        "count": int(n_rec),
        "last_start": _iso(last_start),
        "last_conditions": last_conditions or None,
    }
    if latest_records > 0:
        newest = session.execute(
            select(
                RecordRow.id,
                RecordRow.start,
                RecordRow.sample_rate_hz,
                RecordRow.n_samples,
                RecordRow.axes,
                RecordRow.conditions,
            )
            .where(RecordRow.cable_id == row.id)
            .order_by(RecordRow.start.desc(), RecordRow.id.desc())
            .limit(latest_records)
        )
        records["latest"] = [
            {
                "id": rid,
                "start": _iso(start),
                "sample_rate_hz": fs,
                "n_samples": n,
                "axes": list(axes),
                "conditions": cond or {},
            }
            for rid, start, fs, n, axes, cond in newest
        ]
    return {
        "name": row.name,
        "cable": cable_public(row),
        "records": records,
        "identification": identification_public(ident) if ident else None,
        "calibration": calibration_public(cal) if cal else None,
        "open_jobs": [_job_public(j) for j in jobs],
        "counts": counts,
    }


def overview(session: Session) -> dict[str, Any]:
    """Every registered cable's summary, by name."""
    rows = session.scalars(select(CableRow).order_by(CableRow.name)).all()
    return {"cables": [cable_summary(session, r) for r in rows]}


def _mean_conditions(conds: Iterable[Mapping[str, Any] | None]) -> dict[str, float | None]:
    sums = dict.fromkeys(CONDITION_KEYS, 0.0)
    ns = dict.fromkeys(CONDITION_KEYS, 0)
    for c in conds:
        for k in CONDITION_KEYS:
            v = _num((c or {}).get(k))
            if v is not None:
                sums[k] += v
                ns[k] += 1
    return {k: (sums[k] / ns[k] if ns[k] else None) for k in CONDITION_KEYS}


def trends(
    session: Session,
    row: CableRow,
    *,
    start: datetime | None = None,
    end: datetime | None = None,
) -> dict[str, Any]:
    """The identification history of a cable as one series per (axis, mode).

    Each identification contributes one point per mode it found, at the start
    of its data, with the mean temperature and wind speed of its records
    (None when the records did not log them). Columnar, so that a year of
    daily results is one small document.
    """
    # only the modes and the record ids of each result: the stored spectra stay in the database
    q = select(
        IdentificationRow.id,
        IdentificationRow.data_start,
        IdentificationRow.created_at,
        IdentificationRow.result["modes"],
        IdentificationRow.result["records"],
    ).where(IdentificationRow.cable_id == row.id)
    if start is not None:
        q = q.where(IdentificationRow.data_start >= start)
    if end is not None:
        q = q.where(IdentificationRow.data_start < end)
    idents = session.execute(q.order_by(IdentificationRow.data_start, IdentificationRow.id)).all()
    wanted: set[int] = set()
    per_ident: list[list[int]] = []
    for *_, ids in idents:
        ids = [int(i) for i in ids or []]
        per_ident.append(ids)
        wanted.update(ids)
    conditions: dict[int, Mapping[str, Any]] = {}
    wanted_list = sorted(wanted)
    for k in range(0, len(wanted_list), 900):  # SQLite's bound-parameter limit
        chunk = wanted_list[k : k + 900]
        for rid, cond in session.execute(
            select(RecordRow.id, RecordRow.conditions).where(
                RecordRow.cable_id == row.id, RecordRow.id.in_(chunk)
            )
        ):
            conditions[rid] = cond or {}
    series: dict[tuple[str, int], dict[str, list[Any]]] = {}
    fields = (
        "frequency_hz",
        "frequency_std_hz",
        "damping_ratio",
        "damping_std",
        "damping_upper_bound",
    )
    for (iid, data_start, created_at, modes, _), ids in zip(idents, per_ident, strict=True):
        cond = _mean_conditions(conditions.get(i) for i in ids)
        when = _iso(data_start or created_at)
        for m in modes or []:
            key = (str(m.get("axis") or ""), int(m.get("n", 0)))
            s = series.get(key)
            if s is None:
                s = {
                    k: []
                    for k in (
                        "identification_id",
                        "time",
                        *fields,
                        "resolvable",
                        "temperature_c",
                        "wind_speed_ms",
                    )
                }
                series[key] = s
            s["identification_id"].append(iid)
            s["time"].append(when)
            for f in fields:
                s[f].append(_num(m.get(f)))
            s["resolvable"].append(bool(m.get("resolvable", m.get("damping_ratio") is not None)))
            s["temperature_c"].append(cond["temperature_c"])
            s["wind_speed_ms"].append(cond["wind_speed_ms"])
    out = [{"axis": a, "n": n, **s} for (a, n), s in sorted(series.items())]
    return {"cable": row.name, "count": len(idents), "series": out}


def parse_record_ids(text: str | None) -> list[int] | None:
    """``"1,2,5"`` -> ``[1, 2, 5]``; None or empty -> None; else a 422 naming ``records``."""
    if text is None or not text.strip():
        return None
    ids = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            ids.append(int(part))
        except ValueError:
            raise BadRequest(
                f"records: {part!r} is not a record id (give ids like 1,2,3)"
            ) from None
    if len(ids) > MAX_SPECTRUM_RECORDS:
        raise BadRequest(f"records: at most {MAX_SPECTRUM_RECORDS} records per spectrum")
    return ids


def model_cable(session: Session, row: CableRow) -> tuple[Cable, dict[str, Any]]:
    """The cable the predictions use: the latest calibrated mass if any, else as registered."""
    cable = cable_of(row)
    cal = latest_calibration(session, row)
    m = _num((cal.result or {}).get("m_kg_per_m")) if cal else None
    if m is not None and m > 0:
        return cable.with_(m_kg_per_m=m), {
            "source": "calibrated",
            "calibration_id": cal.id,
            "m_kg_per_m": m,
        }
    return cable, {"source": "registered", "m_kg_per_m": cable.m_kg_per_m}


@lru_cache(maxsize=32)
def _predicted_modes(cable: Cable, n_modes: int) -> tuple[dict[str, Any], ...]:
    """The model's modes of ``cable`` (frozen, hashable), remembered per process."""
    from model.modes import modes as model_modes

    return tuple(
        {
            "n": int(m.n),
            "plane": m.plane,
            "frequency_hz": float(m.frequency_hz),
            "damping_ratio": _num(m.damping_ratio),
        }
        for m in model_modes(cable, n_modes).modes
    )


def _stored_identification(
    session: Session, row: CableRow, rows: Sequence[RecordRow]
) -> IdentificationRow | None:
    """The newest stored identification of exactly these records that kept its spectrum."""
    ids = sorted(r.id for r in rows)
    start = min(r.start for r in rows)
    candidates = session.scalars(
        select(IdentificationRow)
        .where(IdentificationRow.cable_id == row.id, IdentificationRow.data_start == start)
        .order_by(IdentificationRow.id.desc())
        .limit(20)
    )
    for cand in candidates:
        res = cand.result or {}
        if sorted(_record_ids(cand)) == ids and isinstance(res.get("spectrum"), Mapping):
            return cand
    return None


def spectrum(session: Session, row: CableRow, record_ids: Sequence[int] | None) -> dict[str, Any]:
    """Averaged spectrum of the chosen records, its identified peaks and the model's.

    The records default to those of the latest identification. When a stored
    identification used exactly these records, its spectrum and peaks are
    given (``source`` says which); otherwise the records are identified now,
    without storing, by :func:`service.analysis.identify_records` (the API's own path). The
    predicted frequencies are :func:`model.modes.modes` of the cable with its
    latest calibrated mass, up to the spectrum's highest frequency.
    """
    if record_ids is None:
        latest = session.scalar(
            select(IdentificationRow)
            .where(IdentificationRow.cable_id == row.id)
            .order_by(IdentificationRow.created_at.desc(), IdentificationRow.id.desc())
            .limit(1)
        )
        record_ids = _record_ids(latest) if latest else []
        if not record_ids:
            raise BadRequest(
                "records: none given and the cable has no identification to take them from"
            )
    rows = select_records(session, row, ids=record_ids)
    stored = _stored_identification(session, row, rows)
    if stored is not None:
        res = stored.result
        doc = {
            "source": {"identification_id": stored.id},
            "axes": list(res.get("axes") or []),
            "sample_rate_hz": _num(res.get("sample_rate_hz")),
            "n_windows": res.get("n_windows"),
            "window_s": _num(res.get("window_s")),
            "method": res.get("method"),
            "fundamental_hz": _num(res.get("fundamental_hz")),
            "frequency_hz": [_num(x) for x in res["spectrum"].get("frequency_hz", [])],
            "psd": [_num(x) for x in res["spectrum"].get("psd", [])],
            "identified": [_mode_public(m) for m in res.get("modes", [])],
        }
    else:
        ident = identify_records(rows, {})
        doc = {
            "source": {"identified_now": True},
            "axes": list(ident.axes),
            "sample_rate_hz": float(ident.sample_rate_hz),
            "n_windows": int(ident.n_windows),
            "window_s": float(ident.window_s),
            "method": ident.method,
            "fundamental_hz": _num(ident.fundamental_hz),
            "frequency_hz": [float(x) for x in ident.frequency_hz],
            "psd": [_num(x) for x in ident.psd],
            "identified": [_mode_public(m) for m in ident.modes],
        }
    f = [x for x in doc["frequency_hz"] if x is not None]
    f_top = max(f) if f else 0.0
    cable, model_info = model_cable(session, row)
    n_want = max([m["n"] for m in doc["identified"]] + [0])
    n_modes = max(4, n_want + 2)
    predicted = [dict(m) for m in _predicted_modes(cable, n_modes) if m["frequency_hz"] <= f_top]
    return {
        "cable": row.name,
        "records": [r.id for r in rows],
        **doc,
        "predicted": predicted,
        "model": {**model_info, "modes_per_plane": n_modes},
    }


def _mode_public(m: Any) -> dict[str, Any]:
    """An identified mode (dataclass or stored dict) in the API's form."""
    get = m.get if isinstance(m, Mapping) else lambda k, d=None: getattr(m, k, d)
    return {
        "n": int(get("n")),
        "axis": get("axis"),
        "frequency_hz": _num(get("frequency_hz")),
        "frequency_std_hz": _num(get("frequency_std_hz")),
        "damping_ratio": _num(get("damping_ratio")),
        "damping_std": _num(get("damping_std")),
        "resolvable": bool(get("resolvable", get("damping_ratio") is not None)),
        "damping_upper_bound": _num(get("damping_upper_bound")),
    }


def _decimate_minmax(
    t: np.ndarray, v: np.ndarray, max_points: int
) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` samples keeping each bucket's minimum and maximum in time order
    (a plot of the result has the same envelope as one of every sample)."""
    n = v.size
    if n <= max_points:
        return t, v
    per = math.ceil(n / (max_points // 2))
    nb = n // per
    body = v[: nb * per].reshape(nb, per)
    lo = body.argmin(axis=1)
    hi = body.argmax(axis=1)
    pair = np.sort(np.stack([lo, hi], axis=1), axis=1) + (np.arange(nb) * per)[:, None]
    idx = pair.ravel()
    if nb * per < n:  # the tail, whole
        idx = np.concatenate([idx, np.arange(nb * per, n)])
    return t[idx], v[idx]


def simulation_series(
    session: Session, row: CableRow, sim_id: int, max_points: int = 4000
) -> dict[str, Any]:
    """The time series of a stored simulation, read back from its MCAP field log.

    What the log holds: the acceleration at the cable's sensor (x, y, z) and
    the wind's mean speed per window. Long series are thinned for display to
    at most ``max_points`` samples per axis by keeping each bucket's minimum
    and maximum (``decimated`` says so; the MCAP has every sample).
    """
    from service.mcap_io import read_field_log

    sim = session.get(SimulationRow, sim_id)
    if sim is None or sim.cable_id != row.id:
        raise NotFound(f"simulation {sim_id} not found for cable {row.name!r}")
    if sim.mcap is None:
        raise NotFound(f"simulation {sim_id} has no stored MCAP field log (no time series)")
    windows = [rec for name, rec in read_field_log(sim.mcap) if name == row.name]
    if not windows:
        raise NotFound(f"simulation {sim_id}'s field log has no stream of cable {row.name!r}")
    t0 = windows[0].start
    axes = sorted({a for w in windows for a in w.axes})
    t_all = np.concatenate(
        [(w.start - t0).total_seconds() + np.arange(_n(w)) / w.sample_rate_hz for w in windows]
    )
    series = {}
    for a in axes:
        v = np.concatenate([w.axes.get(a, np.full(_n(w), np.nan)) for w in windows])
        ts, vs = _decimate_minmax(t_all, v, max_points)
        series[a] = {"t_s": [float(x) for x in ts], "values": [_num(x) for x in vs]}
    return {
        "simulation_id": sim.id,
        "quantity": "acceleration at the sensor",
        "unit": "m/s²",
        "s_m": cable_of(row).sensor_s_m,
        "start": _iso(t0),
        "sample_rate_hz": float(windows[0].sample_rate_hz),
        "n_samples": int(t_all.size),
        "decimated": bool(t_all.size > max_points),
        "series": series,
        "wind": [
            {
                "t_s": (w.start - t0).total_seconds(),
                "duration_s": _n(w) / w.sample_rate_hz,
                **{k: _num(v) for k, v in (w.conditions or {}).items()},
            }
            for w in windows
        ],
    }


def _n(rec: Any) -> int:
    return len(next(iter(rec.axes.values())))


# --- routes --------------------------------------------------------------------------

router = APIRouter(tags=["dashboard"])


def _json_default(obj: Any) -> Any:
    if isinstance(obj, datetime):
        return _iso(obj)
    if isinstance(obj, np.generic):
        return _num(obj) if isinstance(obj, np.floating) else obj.item()
    raise TypeError(f"not JSON: {type(obj).__name__}")


def _json(doc: dict[str, Any]) -> Response:
    """The document as JSON, without FastAPI's generic encoder (the views build plain
    JSON types: str, finite float or None, int, bool, list, dict), which costs more than
    the query for a year of trends."""
    body = json.dumps(doc, allow_nan=False, separators=(",", ":"), default=_json_default)
    return Response(body, media_type="application/json")


@router.get("/overview")
def read_overview(session: SessionDep) -> Response:
    """Every cable's latest state at a glance (what the dashboard's first page shows)."""
    return _json(overview(session))


@router.get("/cables/{name}/summary")
def read_summary(
    name: str,
    session: SessionDep,
    records: Annotated[int, Query(ge=0, le=1000, description="newest records to list")] = 0,
) -> Response:
    """Latest identification and calibration, record count and last start, open jobs
    (and the newest ``records`` records' metadata)."""
    return _json(cable_summary(session, get_cable(session, name), records))


_TRENDS_CACHE: OrderedDict[tuple, bytes] = OrderedDict()
_TRENDS_CACHE_SIZE = 16
_TRENDS_LOCK = threading.Lock()


def _trends_body(
    session: Session, row: CableRow, start: datetime | None, end: datetime | None
) -> bytes:
    """The trends document as JSON bytes, remembered while the cable's history is unchanged.

    Identifications and records are history (rows are added, never changed), so
    the count, the newest id and the newest creation time of the cable's
    identifications say whether a remembered answer is still the answer.
    """
    q = select(
        func.count(IdentificationRow.id),
        func.max(IdentificationRow.id),
        func.max(IdentificationRow.created_at),
    ).where(IdentificationRow.cable_id == row.id)
    state = tuple(session.execute(q).one())
    key = (session.get_bind().url.render_as_string(), row.id, row.created_at, state, start, end)
    with _TRENDS_LOCK:
        body = _TRENDS_CACHE.get(key)
        if body is not None:
            _TRENDS_CACHE.move_to_end(key)
            return body
    body = _json(trends(session, row, start=start, end=end)).body
    with _TRENDS_LOCK:
        _TRENDS_CACHE[key] = body
        while len(_TRENDS_CACHE) > _TRENDS_CACHE_SIZE:
            _TRENDS_CACHE.popitem(last=False)
    return body


@router.get("/cables/{name}/trends")
def read_trends(
    name: str,
    session: SessionDep,
    start: datetime | None = None,
    end: datetime | None = None,
) -> Response:
    """The identification history as one series per (axis, mode), with the records'
    mean temperature and wind speed; optionally data starting in ``[start, end)``."""
    body = _trends_body(session, get_cable(session, name), start, end)
    return Response(body, media_type="application/json")


@router.get("/cables/{name}/simulations/{sim_id}/series")
def read_simulation_series(
    name: str,
    sim_id: Annotated[int, Path(ge=1, le=ID_MAX)],
    session: SessionDep,
    max_points: Annotated[int, Query(ge=100, le=100_000)] = 4000,
) -> Response:
    """A simulation's time series (sensor acceleration, wind) read back from its MCAP."""
    return _json(simulation_series(session, get_cable(session, name), sim_id, max_points))


@router.get("/cables/{name}/spectrum")
def read_spectrum(
    name: str,
    session: SessionDep,
    records: Annotated[str | None, Query(description="record ids, e.g. 1,2,3")] = None,
) -> Response:
    """Averaged spectrum of the records with the identified and the predicted peaks."""
    return _json(spectrum(session, get_cable(session, name), parse_record_ids(records)))


__all__ = [
    "cable_summary",
    "calibration_public",
    "identification_public",
    "model_cable",
    "overview",
    "parse_record_ids",
    "router",
    "simulation_series",
    "spectrum",
    "trends",
]
