"""Identification and calibration on stored records: run the model, store, answer.

The API (``POST /api/v1/cables/{name}/identification`` and ``…/calibration``)
and any CLI that works on the database call these. The JSON documents are
built by :func:`identification_document` and :func:`calibration_document`,
which ``shm identify --json`` / ``shm calibrate --json`` may use so that the
CLI and the API answer alike.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from datetime import timedelta
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from model.cable import Cable, cable_from_dict, cable_to_dict
from model.calibration import calibrate_mass
from model.errors import ModelInputError
from model.modes import modes
from service.db import CableRow, CalibrationRow, IdentificationRow, RecordRow
from service.errors import NotFound
from service.records import RecordError
from service.serialize import to_jsonable
from service.store import cable_of, common_axes, select_records, windows_of

MAX_RECORDS = 5000
"""Most records one identification may use (a memory bound: 5000 x 960 x 3 float64 ~ 115 MB)."""


def _as_dict(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _as_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [_as_dict(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: _as_dict(v) for k, v in obj.items()}
    return obj


def identification_document(ident: Any, record_ids: Sequence[int] = ()) -> dict[str, Any]:
    """The API's identification answer (CONTRACT "Identification answer")."""
    return to_jsonable(
        {
            "modes": [_as_dict(m) for m in ident.modes],
            "method": ident.method,
            "records": list(record_ids),
            "fundamental_hz": ident.fundamental_hz,
            "axes": list(ident.axes),
            "n_windows": ident.n_windows,
            "window_s": ident.window_s,
            "sample_rate_hz": ident.sample_rate_hz,
            "spectrum": {"frequency_hz": ident.frequency_hz, "psd": ident.psd},
        }
    )


def calibration_document(cal: Any) -> dict[str, Any]:
    """The API's calibration answer for a ``Calibration`` (every field; the cable in its
    CONTRACT form)."""
    doc = {
        f.name: _as_dict(getattr(cal, f.name)) for f in dataclasses.fields(cal) if f.name != "cable"
    }
    doc["m_range_kg_per_m"] = list(cal.m_range_kg_per_m)
    doc["cable"] = cable_to_dict(cal.cable)
    return to_jsonable(doc)


def _selected(session: Session, cable_row: CableRow, sel: Mapping[str, Any]) -> list[RecordRow]:
    ids = sel.get("record_ids")
    if ids is not None and not ids:
        raise RecordError("record_ids", "empty list: give record ids, a time range, or neither")
    rows = select_records(
        session,
        cable_row,
        ids=ids,
        start=sel.get("start"),
        end=sel.get("end"),
        limit=MAX_RECORDS + 1 if ids is None else None,
    )
    if not rows:
        raise RecordError(
            "records",
            f"no stored records of cable {cable_row.name!r} in the selection "
            "(POST …/records or /api/v1/ingest/mcap first)",
        )
    if len(rows) > MAX_RECORDS:
        raise RecordError(
            "records", f"more than {MAX_RECORDS} records selected: narrow the time range"
        )
    return rows


def identify_records(rows: Sequence[RecordRow], options: Mapping[str, Any]):
    from model.identification import identify_modes

    windows, fs, axes = windows_of(rows)
    # Windows cut from one continuous stream (a field log) are joined back into
    # one record by the model: more resolution, no joints (they are contiguous).
    t0 = min(r.start for r in rows)
    return identify_modes(
        windows,
        fs,
        axes,
        start_s=[(r.start - t0).total_seconds() for r in rows],
        n_modes=options.get("n_modes"),
        f_max_hz=options.get("f_max_hz"),
        prior_hz=options.get("prior_hz"),
        prior_rel_std=options.get("prior_rel_std"),
    )


def _span(rows: Sequence[RecordRow]):
    start = min(r.start for r in rows)
    end = max(r.start + timedelta(seconds=r.n_samples / r.sample_rate_hz) for r in rows)
    return start, end


def _jsonable_params(params: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in params.items():
        if v is None:
            continue
        out[k] = v.isoformat() if hasattr(v, "isoformat") else v
    return to_jsonable(out)


def identify_stored(
    session: Session, cable_row: CableRow, params: Mapping[str, Any]
) -> IdentificationRow:
    """Identify modes from stored records (by ``record_ids`` or ``[start, end)``); store it."""
    return _identify_and_store(session, cable_row, params)[0]


PRIOR_MODES = 12
"""Model frequencies a prior lists (n = 1..12: the 16-s window's band at 60 Hz holds ≈ 10)."""


def model_prior_hz(cable: Cable, axes: Sequence[str], n: int = PRIOR_MODES) -> list[float]:
    """The cable model's frequencies n = 1..``n`` as an identification prior: the
    out-of-plane family when the records have the z axis, else the in-plane one."""
    plane = "out" if "z" in axes else "in"
    return [float(f) for f in modes(cable, n).frequencies(plane)]


def calibration_prior(
    calibration: Mapping[str, Any], axes: Sequence[str]
) -> tuple[list[float], float | None]:
    """Prior frequencies and their relative 1σ from a calibration's document (a stored
    calibration's result, or ``shm calibrate --json``): the calibrated cable's model
    frequencies and
    ``frequency_rel_std`` (None in answers made before it existed)."""
    cable = cable_from_dict(calibration["cable"])
    std = calibration.get("frequency_rel_std")
    return model_prior_hz(cable, axes), (float(std) if std else None)


def latest_calibration(session: Session, cable_row: CableRow) -> CalibrationRow | None:
    """The cable's newest stored calibration, if any."""
    return session.scalar(
        select(CalibrationRow)
        .where(CalibrationRow.cable_id == cable_row.id)
        .order_by(CalibrationRow.created_at.desc(), CalibrationRow.id.desc())
        .limit(1)
    )


def with_model_prior(
    session: Session, cable_row: CableRow, params: Mapping[str, Any], rows: Sequence[RecordRow]
) -> dict[str, Any]:
    """``params`` with ``model_prior`` resolved into ``prior_hz`` and ``prior_rel_std``:
    from the cable's newest calibration (its calibrated model and stated frequency std)
    when there is one, else from the stored cable (no std: the nominal model's is not
    known). A ``prior_rel_std`` the user gave wins. Without ``model_prior``: unchanged."""
    out = dict(params)
    if not out.pop("model_prior", False):
        return out
    if out.get("prior_hz") is not None:
        raise ModelInputError("model_prior", "give prior_hz or model_prior, not both")
    axes = common_axes(rows)
    cal = latest_calibration(session, cable_row)
    if cal is not None:
        prior, std = calibration_prior(cal.result, axes)
        out["prior_source"] = f"calibration {cal.id}"
    else:
        prior, std = model_prior_hz(cable_of(cable_row), axes), None
        out["prior_source"] = "cable (nominal, uncalibrated)"
    out["prior_hz"] = prior
    if out.get("prior_rel_std") is None and std is not None:
        out["prior_rel_std"] = std
    return out


def _identify_and_store(
    session: Session, cable_row: CableRow, params: Mapping[str, Any]
) -> tuple[IdentificationRow, Any, list[RecordRow]]:
    """:func:`identify_stored`, also giving the ``Identification`` and the records used.
    The stored ``params`` hold the resolved prior (``model_prior``), so the result can
    be reproduced after later calibrations."""
    rows = _selected(session, cable_row, params)
    params = with_model_prior(session, cable_row, params, rows)
    ident = identify_records(rows, params)
    start, end = _span(rows)
    row = IdentificationRow(
        cable_id=cable_row.id,
        params=_jsonable_params(params),
        result=identification_document(ident, [r.id for r in rows]),
        data_start=start,
        data_end=end,
    )
    session.add(row)
    session.flush()
    return row, ident, rows


def calibrate_stored(
    session: Session, cable_row: CableRow, params: Mapping[str, Any]
) -> CalibrationRow:
    """Recalibrate the cable's mass from measured frequencies, a stored identification, or
    records (identified first, that identification stored too); store the calibration."""
    cable = cable_of(cable_row)
    plane = params.get("plane", "out")
    ident_id = params.get("identification_id")
    start = end = None
    if params.get("frequencies"):
        identified: Any = [(int(n), float(f), float(s)) for n, f, s in params["frequencies"]]
    else:
        if ident_id is not None:
            stored = session.get(IdentificationRow, ident_id)
            if stored is None or stored.cable_id != cable_row.id:
                raise NotFound(f"identification {ident_id} not found for cable {cable_row.name!r}")
            sel = {**stored.params, "record_ids": stored.result.get("records")}
            rows = _selected(session, cable_row, sel)
            identified = identify_records(rows, stored.params)
        else:
            ident_row, identified, rows = _identify_and_store(session, cable_row, params)
            ident_id = ident_row.id
        start, end = _span(rows)
    cal = calibrate_mass(cable, identified, bin_width_hz=params.get("bin_width_hz"), plane=plane)
    row = CalibrationRow(
        cable_id=cable_row.id,
        identification_id=ident_id,
        params=_jsonable_params(params),
        result=calibration_document(cal),
        data_start=start,
        data_end=end,
    )
    session.add(row)
    session.flush()
    return row


def history(session: Session, cable_row: CableRow, table: type, limit: int = 200) -> list:
    """Stored results of a cable, newest first."""
    return list(
        session.scalars(
            select(table)
            .where(table.cable_id == cable_row.id)
            .order_by(table.created_at.desc(), table.id.desc())
            .limit(limit)
        )
    )


def result_public(row: Any, cable_name: str) -> dict[str, Any]:
    """A stored result as answered by the API: the result document plus id, cable, times."""
    doc = dict(row.result)
    doc.update(
        {
            "id": row.id,
            "cable": cable_name,
            "created_at": row.created_at,
            "params": row.params,
        }
    )
    for extra in ("data_start", "data_end", "identification_id", "job_id"):
        if hasattr(row, extra):
            doc[extra] = getattr(row, extra)
    return doc
