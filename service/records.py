"""Acceleration records (one window each): parse and validate JSON and CSV.

The wire forms are CONTRACT.md's "Acceleration record". Everything is
checked at this edge and a :class:`RecordError` names the field at fault
(``"axes.z: length 959 differs from axes.y (960)"``); the API answers 422
with that text, the CLI exits with status 2. Samples leave this module as
float64 arrays in m/s² (``units: "g"`` is converted with g = 9.80665 m/s²).

Whether a window is long enough and sampled fast enough for a given cable is
the model's question (``model.identification.check_window``), asked by the
service when the record is stored against a cable.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from model.cable import G
from model.errors import ModelInputError

AXES = ("x", "y", "z")
"""Axis names in the CONTRACT frame, in storage order."""

UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m/s²": 1.0, "g": G}
"""Accepted ``units`` and their factor to m/s²."""

CONDITION_FIELDS = ("wind_speed_ms", "wind_direction_deg", "temperature_c")
"""Known environmental conditions (CONTRACT.md), all optional."""

MAX_SAMPLES = 2_000_000
"""Upper bound on samples per axis in one record (a window, not a campaign)."""

_FLOAT_MAX = float(np.finfo(np.float64).max)

MAX_ABS_ACCELERATION = 1.0e5
"""Largest |sample| accepted [m/s²] (about 10 000 g: beyond any accelerometer on a cable;
larger values are unit errors and would overflow the spectra)."""

_RECORD_FIELDS = ("start", "sample_rate_hz", "units", "axes", "conditions", "source")
_MAX_SOURCE = 500


class RecordError(ModelInputError):
    """A record that cannot be used; ``field`` names the offending input."""


@dataclass(frozen=True)
class RecordIn:
    """One validated acceleration window.

    Attributes
    ----------
    start: time of the first sample (timezone-aware, UTC).
    sample_rate_hz: sampling rate [Hz].
    axes: axis name (``"x"``, ``"y"``, ``"z"``) -> samples [m/s²], equal lengths,
        in the order x, y, z.
    conditions: mean wind speed [m/s], direction [deg], temperature [°C] (any subset).
    source: free text (logger id, file name), or None.
    """

    start: datetime
    sample_rate_hz: float
    axes: dict[str, np.ndarray]
    conditions: dict[str, float] = field(default_factory=dict)
    source: str | None = None

    @property
    def n_samples(self) -> int:
        """Samples per axis."""
        return len(next(iter(self.axes.values())))

    @property
    def duration_s(self) -> float:
        """Window length n / fs [s]."""
        return self.n_samples / self.sample_rate_hz

    def window(self) -> tuple[np.ndarray, tuple[str, ...]]:
        """The model's form: an ``(n_axes, n_samples)`` array and its axis names."""
        names = tuple(self.axes)
        return np.vstack([self.axes[a] for a in names]), names


# --- field checks --------------------------------------------------------------------


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RecordError(name, f"must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond float64 (JSON allows 10**400)
        raise RecordError(name, "must be finite, got an integer beyond float64") from None
    if not math.isfinite(value):
        raise RecordError(name, f"must be finite, got {value!r}")
    return value


def parse_start(value: Any, name: str = "start") -> datetime:
    """An ISO 8601 time; a time without an offset is taken as UTC. Returns UTC."""
    if isinstance(value, datetime):
        dt = value
    elif isinstance(value, str) and value.strip():
        text = value.strip()
        if text.endswith(("Z", "z")):
            text = text[:-1] + "+00:00"
        try:
            dt = datetime.fromisoformat(text)
        except ValueError:
            raise RecordError(
                name, f"not an ISO 8601 time (e.g. 2003-05-14T10:00:00Z): {value!r}"
            ) from None
    else:
        raise RecordError(name, f"must be an ISO 8601 time string, got {value!r}")
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    try:
        return dt.astimezone(UTC)
    except OverflowError:  # 0001-01-01T00:00+14:00 or 9999-12-31T23:59-12:00
        raise RecordError(name, f"{value!r} lies outside the years 1..9999 in UTC") from None


def _sample_rate(value: Any, name: str = "sample_rate_hz") -> float:
    fs = _number(value, name)
    if fs <= 0:
        raise RecordError(name, f"must be > 0, got {fs!r}")
    return fs


def _units(value: Any) -> float:
    if value is None:
        return 1.0
    if not isinstance(value, str) or value.strip() not in UNITS:
        raise RecordError("units", f"unknown units {value!r} (accepted: m/s^2, g)")
    return UNITS[value.strip()]


def _conditions(value: Any, prefix: str = "conditions.") -> dict[str, float]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise RecordError(prefix.rstrip("."), "must be an object")
    out: dict[str, float] = {}
    for key, v in value.items():
        name = f"{prefix}{key}"
        if key not in CONDITION_FIELDS:
            raise RecordError(name, f"unknown condition (known: {', '.join(CONDITION_FIELDS)})")
        if v is None:
            continue
        out[key] = _number(v, name)
    _check_condition_ranges(out, prefix)
    return out


def _check_condition_ranges(cond: Mapping[str, float], prefix: str) -> None:
    if cond.get("wind_speed_ms", 0.0) < 0:
        raise RecordError(f"{prefix}wind_speed_ms", f"must be >= 0, got {cond['wind_speed_ms']}")
    if not 0.0 <= cond.get("wind_direction_deg", 0.0) <= 360.0:
        raise RecordError(
            f"{prefix}wind_direction_deg", f"must lie in 0..360, got {cond['wind_direction_deg']}"
        )
    if not -80.0 <= cond.get("temperature_c", 0.0) <= 80.0:
        raise RecordError(
            f"{prefix}temperature_c",
            f"{cond['temperature_c']} °C is not an air temperature (°C expected, -80..80)",
        )


def _source(value: Any) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise RecordError("source", f"must be a string, got {value!r}")
    if len(value) > _MAX_SOURCE:
        raise RecordError("source", f"longer than {_MAX_SOURCE} characters")
    if "\x00" in value:  # PostgreSQL text cannot hold it
        raise RecordError("source", "must not contain NUL characters")
    return value


def _axis_array(values: Any, name: str) -> np.ndarray:
    if isinstance(values, np.ndarray):
        arr = np.asarray(values, dtype=np.float64).ravel()
    else:
        if not isinstance(values, (list, tuple)):
            raise RecordError(name, "must be an array of numbers")
        if len(values) > MAX_SAMPLES:
            raise RecordError(name, f"more than {MAX_SAMPLES} samples in one record")
        # exact types: no strings ("1.5"), null, booleans or nested arrays taken as numbers
        numeric = (float, int)
        bad = next((i for i, v in enumerate(values) if type(v) not in numeric), None)
        if bad is not None:
            v = values[bad]
            if not (
                isinstance(v, (float, int, np.floating, np.integer)) and not isinstance(v, bool)
            ):
                raise RecordError(f"{name}[{bad}]", f"must be a number, got {v!r}")
        try:
            arr = np.array(values, dtype=np.float64)
        except OverflowError:  # an integer beyond float64 (JSON allows 10**400)
            i = next(i for i, v in enumerate(values) if abs(v) > _FLOAT_MAX)
            raise RecordError(
                f"{name}[{i}]", "must be finite, got an integer beyond float64"
            ) from None
    return _check_samples(arr, name)


def _check_samples(arr: np.ndarray, name: str) -> np.ndarray:
    """Refuse non-finite samples and magnitudes no accelerometer reports (after units)."""
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise RecordError(
            f"{name}[{i}]", f"must be finite, got {arr[i]!r} ({bad.size} non-finite samples)"
        )
    big = np.flatnonzero(np.abs(arr) > MAX_ABS_ACCELERATION)
    if big.size:
        i = int(big[0])
        raise RecordError(
            f"{name}[{i}]",
            f"{arr[i]:.6g} m/s² is not a cable acceleration (|a| <= {MAX_ABS_ACCELERATION:g} m/s²)",
        )
    return arr


def make_record(
    start: Any,
    sample_rate_hz: Any,
    axes: Mapping[str, Any],
    *,
    units: Any = None,
    conditions: Any = None,
    source: Any = None,
) -> RecordIn:
    """Validate the parts of a record and build a :class:`RecordIn` (m/s², UTC).

    Raises :class:`RecordError` naming the field: unknown or missing axes,
    unequal lengths, non-finite samples, unknown units, bad conditions.
    """
    t0 = parse_start(start)
    fs = _sample_rate(sample_rate_hz)
    factor = _units(units)
    if not isinstance(axes, Mapping) or not axes:
        raise RecordError("axes", 'must be an object with one to three of "x", "y", "z"')
    unknown = [a for a in axes if a not in AXES]
    if unknown:
        raise RecordError(f"axes.{unknown[0]}", 'unknown axis (allowed: "x", "y", "z")')
    arrays: dict[str, np.ndarray] = {}
    first: str | None = None
    for a in AXES:
        if a not in axes:
            continue
        arr = _axis_array(axes[a], f"axes.{a}")
        if first is not None and len(arr) != len(arrays[first]):
            raise RecordError(
                f"axes.{a}", f"length {len(arr)} differs from axes.{first} ({len(arrays[first])})"
            )
        first = first or a
        arrays[a] = _check_samples(arr * factor, f"axes.{a}") if factor != 1.0 else arr
    n = len(arrays[first])  # type: ignore[index]
    if n < 2:
        raise RecordError(f"axes.{first}", f"needs at least 2 samples, got {n}")
    return RecordIn(
        start=t0,
        sample_rate_hz=fs,
        axes=arrays,
        conditions=_conditions(conditions),
        source=_source(source),
    )


# --- JSON ----------------------------------------------------------------------------


def load_json(data: str | bytes, name: str = "body", prefix: str = "") -> Any:
    """``json.loads`` whose every failure is a :class:`RecordError` naming ``name``.

    Besides syntax errors: bytes that are not UTF-8 and documents nested too
    deeply for the parser (``RecursionError``) are the sender's fault too.
    """
    try:
        return json.loads(data)
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, an int of > 4300 digits
        raise RecordError(name, f"{prefix}not valid JSON ({exc})") from None
    except RecursionError:
        raise RecordError(name, f"{prefix}JSON nested too deeply") from None


def parse_record_json(data: Mapping) -> RecordIn:
    """Validate one record in CONTRACT.md's JSON form.

    Required: ``start``, ``sample_rate_hz``, ``axes``; optional ``units``
    (``m/s^2`` default, or ``g``), ``conditions``, ``source``. Unknown keys
    are refused so that a misspelt field is not silently dropped.
    """
    if not isinstance(data, Mapping):
        raise RecordError("body", "a record must be a JSON object")
    unknown = sorted(set(data) - set(_RECORD_FIELDS))
    if unknown:
        raise RecordError(unknown[0], f"unknown field (allowed: {', '.join(_RECORD_FIELDS)})")
    for key in ("start", "sample_rate_hz", "axes"):
        if key not in data or data[key] is None:
            raise RecordError(key, "is required")
    return make_record(
        data["start"],
        data["sample_rate_hz"],
        data["axes"],
        units=data.get("units"),
        conditions=data.get("conditions"),
        source=data.get("source"),
    )


def record_to_json(rec: RecordIn) -> dict[str, Any]:
    """The CONTRACT JSON form of a record (m/s²); ``parse_record_json`` reads it back."""
    return {
        "start": rec.start.isoformat().replace("+00:00", "Z"),
        "sample_rate_hz": rec.sample_rate_hz,
        "units": "m/s^2",
        "axes": {a: v.tolist() for a, v in rec.axes.items()},
        "conditions": dict(rec.conditions),
        "source": rec.source,
    }


# --- CSV -----------------------------------------------------------------------------

_CSV_HEADER_KEYS = ("start", "sample_rate_hz", "units", "source", "cable", *CONDITION_FIELDS)


def parse_record_csv_with_cable(text: str) -> tuple[RecordIn, str | None]:
    """:func:`parse_record_csv` and the cable named by a ``# cable:`` line (or None)."""
    return _parse_csv(text)


def _parse_csv(text: str) -> tuple[RecordIn, str | None]:
    if not isinstance(text, str) or not text.strip():
        raise RecordError("csv", "empty body")
    meta: dict[str, str] = {}
    lines = text.splitlines()
    body_start = 0
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            body_start = i
            break
        content = stripped[1:].strip()
        if not content:
            continue
        if ":" not in content:
            raise RecordError(f"csv line {i + 1}", f"header line must be '# key: value': {line!r}")
        key, value = (s.strip() for s in content.split(":", 1))
        if key not in _CSV_HEADER_KEYS:
            raise RecordError(
                f"csv header {key!r}", f"unknown key (known: {', '.join(_CSV_HEADER_KEYS)})"
            )
        meta[key] = value
    else:
        raise RecordError("csv", "no header row (expected e.g. 't_s,y,z')")
    reader = csv.reader(io.StringIO("\n".join(lines[body_start:])))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise RecordError("csv", "no header row (expected e.g. 't_s,y,z')") from None
    allowed = ("t_s", *AXES)
    for h in header:
        if h not in allowed:
            raise RecordError(
                f"csv column {h!r}", "unknown column (allowed: t_s, x, y, z; e.g. 't_s,y,z')"
            )
    if len(set(header)) != len(header):
        raise RecordError("csv header", f"repeated column in {','.join(header)}")
    axes_cols = [h for h in header if h in AXES]
    if not axes_cols:
        raise RecordError("csv header", "no axis column (x, y or z)")
    rows: list[list[float]] = []
    for lineno, row in enumerate(reader, start=body_start + 2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise RecordError(
                f"csv line {lineno}", f"{len(row)} values, the header has {len(header)} columns"
            )
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise RecordError(f"csv line {lineno}", f"not a number in {','.join(row)!r}") from None
        for h, v in zip(header, values, strict=True):
            if not math.isfinite(v):
                raise RecordError(f"csv line {lineno}", f"column {h} must be finite, got {v}")
        rows.append(values)
        if len(rows) > MAX_SAMPLES:
            raise RecordError("csv", f"more than {MAX_SAMPLES} rows in one record")
    if len(rows) < 2:
        raise RecordError("csv", f"needs at least 2 sample rows, got {len(rows)}")
    table = np.array(rows, dtype=np.float64)
    cols = {h: table[:, j] for j, h in enumerate(header)}
    fs: float | None = None
    if "sample_rate_hz" in meta:
        try:
            fs = float(meta["sample_rate_hz"])
        except ValueError:
            raise RecordError(
                "sample_rate_hz", f"not a number: {meta['sample_rate_hz']!r}"
            ) from None
        fs = _sample_rate(fs)
    if "t_s" in cols:
        t = cols["t_s"]
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            raise RecordError("t_s", f"must increase; row {i + 2} is not after row {i + 1}")
        mean_dt = (t[-1] - t[0]) / (len(t) - 1)
        if np.max(np.abs(dt - mean_dt)) > 0.01 * mean_dt:
            i = int(np.argmax(np.abs(dt - mean_dt)))
            raise RecordError(
                "t_s",
                f"not uniformly sampled (step {dt[i]:.6g} s at row {i + 2}, mean {mean_dt:.6g} s)",
            )
        fs_t = 1.0 / mean_dt
        if fs is None:
            fs = float(np.round(fs_t, 6))
        elif abs(fs_t - fs) > 0.01 * fs:
            raise RecordError(
                "sample_rate_hz",
                f"header says {fs} Hz but the t_s column is sampled at {fs_t:.6g} Hz",
            )
    if fs is None:
        raise RecordError("sample_rate_hz", "give a '# sample_rate_hz: ...' header or a t_s column")
    if "start" not in meta:
        raise RecordError("start", "is required (a '# start: 2003-05-14T10:00:00Z' header line)")
    cond: dict[str, float] = {}
    for key in CONDITION_FIELDS:
        if key in meta and meta[key] != "":
            try:
                cond[key] = float(meta[key])
            except ValueError:
                raise RecordError(key, f"not a number: {meta[key]!r}") from None
    rec = make_record(
        meta["start"],
        fs,
        {a: cols[a] for a in axes_cols},
        units=meta.get("units"),
        conditions=cond,
        source=meta.get("source"),
    )
    return rec, meta.get("cable") or None


def parse_record_csv(text: str) -> RecordIn:
    """Validate one record in CONTRACT.md's CSV form.

    Optional ``# key: value`` header lines (``start``, ``sample_rate_hz``,
    ``units``, ``wind_speed_ms``, ``wind_direction_deg``, ``temperature_c``,
    also ``source`` and ``cable``), then a header row ``t_s,x,y,z`` (any
    subset of the axes; ``t_s`` may be left out when ``sample_rate_hz`` is
    given), one row a sample. ``t_s`` must be uniformly spaced (1 %).
    """
    return _parse_csv(text)[0]


# --- files ---------------------------------------------------------------------------


def _json_records(data: Any) -> list[tuple[str | None, RecordIn]]:
    items = data if isinstance(data, list) else [data]
    out: list[tuple[str | None, RecordIn]] = []
    for i, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise RecordError(f"[{i}]" if isinstance(data, list) else "body", "must be an object")
        item = dict(item)
        cable = item.pop("cable", None)
        if cable is not None and not isinstance(cable, str):
            raise RecordError("cable", f"must be a cable name, got {cable!r}")
        try:
            out.append((cable, parse_record_json(item)))
        except RecordError as exc:
            if isinstance(data, list):
                raise RecordError(f"[{i}].{exc.field}", exc.reason) from None
            raise
    return out


def read_record_bytes(name: str, data: bytes) -> list[tuple[str | None, RecordIn]]:
    """Records of a file's content, told apart by the name's suffix (.json/.csv/.mcap)."""
    suffix = Path(name).suffix.lower()
    if suffix == ".mcap":
        from service.mcap_io import read_field_log

        return [(c, r) for c, r in read_field_log(data)]
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise RecordError("file", f"{name}: not UTF-8 text") from None
    if suffix == ".json":
        parsed = load_json(text, "file", f"{name}: ")
        return _json_records(parsed)
    if suffix == ".csv":
        rec, cable = _parse_csv(text)
        return [(cable, rec)]
    raise RecordError("file", f"{name}: unknown file type (expected .json, .csv or .mcap)")


def read_record_file(path: Path) -> list[tuple[str | None, RecordIn]]:
    """The records in a JSON, CSV or MCAP file, each with its cable name if the file gives one.

    JSON: one record object or a list of them, each optionally with a
    ``"cable"`` key. CSV: one record, cable from a ``# cable: NAME`` line.
    MCAP: every window of every ``/cables/{name}/acceleration`` topic.
    The source of a record that has none is the file name.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordError("file", f"cannot read {path}: {exc.strerror or exc}") from None
    out = read_record_bytes(path.name, data)
    from dataclasses import replace

    return [(c, r if r.source else replace(r, source=path.name)) for c, r in out]


__all__ = [
    "AXES",
    "CONDITION_FIELDS",
    "RecordError",
    "RecordIn",
    "make_record",
    "parse_record_csv",
    "parse_record_csv_with_cable",
    "parse_record_json",
    "parse_start",
    "read_record_bytes",
    "read_record_file",
    "record_to_json",
]
