"""Field logs in MCAP: read them into record windows, write simulations the same way.

Layout (CONTRACT.md "Field logs"): per cable, topic
``/cables/{name}/acceleration`` (message encoding ``json``, schema
``shm.Acceleration`` in ``jsonschema``), one message a sample
``{"x": …, "y": …, "z": …}`` (any subset) in m/s² with ``log_time`` = the
sample's time in ns since the Unix epoch; and ``/cables/{name}/conditions``
(schema ``shm.Conditions``) at any rate.

Reading cuts each cable's stream into windows of ``window_s`` (16 s): a
gap (a step longer than 1.5 sampling periods) ends a window, a piece
shorter than half a window is dropped. Conditions are averaged over each
window's ``[start, end)``; a window without a conditions message inside
takes the last one logged before it (within ``hold_s``).

The ``mcap`` package ships no JSON decoder; messages are decoded here with
``json.loads``. Files are always written chunked and indexed (zstd), via
try/finally because ``Writer`` has no context manager.
"""

from __future__ import annotations

import io
import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, IndexType, Writer

from service.records import AXES, CONDITION_FIELDS, RecordError, RecordIn, make_record

ACCEL_SCHEMA = "shm.Acceleration"
COND_SCHEMA = "shm.Conditions"
_TOPIC = re.compile(r"^/cables/(?P<name>[^/]+)/(?P<kind>acceleration|conditions)$")

ACCEL_JSONSCHEMA = {
    "title": ACCEL_SCHEMA,
    "description": "one accelerometer sample in m/s^2, CONTRACT frame (y up, z out of plane)",
    "type": "object",
    "properties": {a: {"type": "number"} for a in AXES},
    "additionalProperties": False,
}
COND_JSONSCHEMA = {
    "title": COND_SCHEMA,
    "description": "conditions: wind speed m/s, wind direction deg, air temperature C",
    "type": "object",
    "properties": {c: {"type": "number"} for c in CONDITION_FIELDS},
    "additionalProperties": False,
}


def acceleration_topic(cable_name: str) -> str:
    """``/cables/{name}/acceleration``."""
    return f"/cables/{cable_name}/acceleration"


def conditions_topic(cable_name: str) -> str:
    """``/cables/{name}/conditions``."""
    return f"/cables/{cable_name}/conditions"


@dataclass
class _Stream:
    t_ns: list[int] = field(default_factory=list)
    raw: list[bytes] = field(default_factory=list)
    samples: list[dict[str, float]] = field(default_factory=list)
    cond_t_ns: list[int] = field(default_factory=list)
    cond_raw: list[bytes] = field(default_factory=list)
    cond: list[dict[str, float]] = field(default_factory=list)


def _decode(data: bytes, topic: str, log_time: int) -> dict[str, Any]:
    try:
        msg = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordError("mcap", f"{topic} at log_time {log_time}: not JSON ({exc})") from None
    if not isinstance(msg, dict):
        raise RecordError("mcap", f"{topic} at log_time {log_time}: message is not a JSON object")
    return msg


def _decode_all(raws: list[bytes], topic: str, times: list[int]) -> list[dict[str, Any]]:
    """All messages of a topic at once (one ``json.loads`` of a joined array), or
    message by message to name the bad one."""
    try:
        out = json.loads(b"[" + b",".join(raws) + b"]")
        if len(out) == len(raws) and all(type(m) is dict for m in out):
            return out
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        pass
    return [_decode(d, topic, t) for d, t in zip(raws, times, strict=True)]


def _open(stream_or_bytes: bytes | bytearray | IO[bytes] | str | Path) -> IO[bytes]:
    if isinstance(stream_or_bytes, (bytes, bytearray, memoryview)):
        return io.BytesIO(bytes(stream_or_bytes))
    if isinstance(stream_or_bytes, (str, Path)):
        return io.BytesIO(Path(stream_or_bytes).read_bytes())
    return stream_or_bytes


def _collect(stream: IO[bytes]) -> dict[str, _Stream]:
    streams: dict[str, _Stream] = {}
    found_topics: set[str] = set()
    try:
        reader = make_reader(stream, validate_crcs=True)
        reader.get_header()
        channels: dict[int, tuple[_Stream, str]] = {}
        # file order (cheap), sorted by log_time per stream afterwards
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            known = channels.get(channel.id)
            if known is None:
                found_topics.add(channel.topic)
                m = _TOPIC.match(channel.topic)
                if m is None:
                    continue
                if channel.message_encoding != MessageEncoding.JSON:
                    raise RecordError(
                        "mcap",
                        f"{channel.topic}: message encoding {channel.message_encoding!r}, "
                        "expected 'json'",
                    )
                expected = ACCEL_SCHEMA if m["kind"] == "acceleration" else COND_SCHEMA
                if schema is not None and schema.name and schema.name != expected:
                    raise RecordError(
                        "mcap", f"{channel.topic}: schema {schema.name!r}, expected {expected!r}"
                    )
                known = channels[channel.id] = (streams.setdefault(m["name"], _Stream()), m["kind"])
            s, kind = known
            if kind == "acceleration":
                s.t_ns.append(message.log_time)
                s.raw.append(message.data)
            else:
                s.cond_t_ns.append(message.log_time)
                s.cond_raw.append(message.data)
        for name, s in streams.items():
            for times, topic in (
                (s.t_ns, acceleration_topic(name)),
                (s.cond_t_ns, conditions_topic(name)),
            ):
                if times and max(times) > _INT64_MAX:
                    raise RecordError(
                        topic,
                        f"log_time {max(times)} ns lies after the year 2262 (ns since the Unix "
                        "epoch expected)",
                    )
            s.samples = _decode_all(s.raw, acceleration_topic(name), s.t_ns)
            s.cond = _decode_all(s.cond_raw, conditions_topic(name), s.cond_t_ns)
            s.raw, s.cond_raw = [], []
    except RecordError:
        raise
    except (McapError, EOFError, ValueError, KeyError, IndexError, OSError) as exc:
        raise RecordError(
            "mcap", f"truncated or corrupt MCAP file ({type(exc).__name__}: {exc})"
        ) from None
    except Exception as exc:
        raise RecordError(
            "mcap", f"truncated or corrupt MCAP file ({type(exc).__name__}: {exc})"
        ) from None
    if not any(s.t_ns for s in streams.values()):
        raise RecordError(
            "mcap",
            "no /cables/{name}/acceleration messages (topics found: "
            + (", ".join(sorted(found_topics)) or "none")
            + ")",
        )
    return streams


_INT64_MAX = 2**63 - 1


def _finite_number(v: Any) -> bool:
    """A JSON number that is a finite float64 (not a bool, not an integer beyond float64)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer such as 10**400
        return False


def _axes_matrix(name: str, s: _Stream) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    t = np.asarray(s.t_ns, dtype=np.int64)
    order = np.argsort(t, kind="stable")
    if np.any(order[1:] < order[:-1]):  # not written in time order: sort
        t = t[order]
        s.samples = [s.samples[i] for i in order]
    names = tuple(a for a in AXES if a in s.samples[0])
    if not names:
        raise RecordError(
            f"{acceleration_topic(name)}", f"first message has none of x, y, z: {s.samples[0]!r}"
        )
    out = np.empty((len(names), len(t)), dtype=np.float64)
    for i, msg in enumerate(s.samples):
        for j, a in enumerate(names):
            v = msg.get(a)
            if not _finite_number(v):
                raise RecordError(
                    f"{acceleration_topic(name)}",
                    f"message {i} (log_time {t[i]}): axis {a} must be a finite number, "
                    f"got {repr(v)[:40]}",
                )
            out[j, i] = v
        if len(msg) != len(names) and any(a in msg for a in AXES if a not in names):
            raise RecordError(
                f"{acceleration_topic(name)}",
                f"message {i} (log_time {t[i]}): axes {sorted(msg)} differ from the first "
                f"message's {list(names)}",
            )
    if np.any(np.diff(t) == 0):
        i = int(np.flatnonzero(np.diff(t) == 0)[0])
        raise RecordError(f"{acceleration_topic(name)}", f"two samples at the same log_time {t[i]}")
    return t, out, names


def _mean_conditions(name: str, s: _Stream, t0: int, t1: int, hold_ns: int) -> dict[str, float]:
    if not s.cond_t_ns:
        return {}
    ct = np.asarray(s.cond_t_ns, dtype=np.int64)
    inside = np.flatnonzero((ct >= t0) & (ct < t1))
    if inside.size == 0:
        before = np.flatnonzero((ct < t0) & (ct >= t0 - hold_ns))
        if before.size == 0:
            return {}
        inside = before[-1:]
    out: dict[str, float] = {}
    for key in CONDITION_FIELDS:
        vals = []
        for i in inside:
            v = s.cond[i].get(key)
            if v is None:  # not measured in this message
                continue
            if not _finite_number(v):
                raise RecordError(
                    f"{conditions_topic(name)}",
                    f"message at log_time {s.cond_t_ns[i]}: {key} must be a finite number, "
                    f"got {repr(v)[:40]}",
                )
            vals.append(float(v))
        if vals:
            out[key] = float(np.mean(vals))
    return out


def _ns_to_datetime(t_ns: int) -> datetime:
    return datetime(1970, 1, 1, tzinfo=UTC) + timedelta(microseconds=int(t_ns) // 1000)


def read_field_log(
    stream_or_bytes: bytes | IO[bytes] | str | Path,
    *,
    window_s: float = 16.0,
    hold_s: float = 600.0,
) -> list[tuple[str, RecordIn]]:
    """Windows of every cable in an MCAP field log, as ``(cable_name, RecordIn)``.

    Parameters
    ----------
    stream_or_bytes: the file's bytes, a seekable binary stream, or a path.
    window_s: window length [s] (CONTRACT: 16 s); a gap ends a window earlier.
    hold_s: how far back a conditions message is held for a window without one.

    Raises
    ------
    RecordError
        ``field="mcap"`` for a truncated/corrupt file or one without
        acceleration topics; the topic for bad messages.
    """
    if not (isinstance(window_s, (int, float)) and math.isfinite(window_s) and window_s > 0):
        raise RecordError("window_s", f"must be a number > 0, got {window_s!r}")
    streams = _collect(_open(stream_or_bytes))
    out: list[tuple[str, RecordIn]] = []
    for name in sorted(streams):
        s = streams[name]
        if not s.t_ns:
            continue
        if len(s.t_ns) < 2:
            raise RecordError(acceleration_topic(name), "a single sample is not a record")
        t, data, names = _axes_matrix(name, s)
        dt = np.diff(t)
        step = float(np.median(dt))
        breaks = np.flatnonzero(dt > 1.5 * step) + 1
        bounds = [0, *breaks.tolist(), len(t)]
        for a, b in itertools.pairwise(bounds):
            if b - a < 2:
                continue
            # the rate of this contiguous piece, from its whole span (ns clock, no drift)
            fs = float(np.round((b - a - 1) * 1e9 / float(t[b - 1] - t[a]), 6))
            n_win = max(round(window_s * fs), 2)
            for w0 in range(a, b, n_win):
                w1 = min(w0 + n_win, b)
                if w1 - w0 < max(n_win // 2, 2):
                    continue
                t_end = int(t[w0] + round((w1 - w0) * 1e9 / fs))
                rec = make_record(
                    _ns_to_datetime(int(t[w0])),
                    fs,
                    {a_: data[j, w0:w1].copy() for j, a_ in enumerate(names)},
                    conditions=_mean_conditions(name, s, int(t[w0]), t_end, int(hold_s * 1e9)),
                )
                out.append((name, rec))
    return out


def _to_ns(start: datetime) -> int:
    if start.tzinfo is None:
        start = start.replace(tzinfo=UTC)
    delta = start - datetime(1970, 1, 1, tzinfo=UTC)
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def write_field_log(
    out: IO[bytes] | str | Path,
    cable_name: str,
    start: datetime,
    sample_rate_hz: float,
    axes: Mapping[str, np.ndarray],
    conditions: Sequence[tuple[float, Mapping[str, float]]] = (),
) -> None:
    """Write one cable's acceleration (and conditions) as an MCAP field log.

    Parameters
    ----------
    out: a path, or a binary stream (left open).
    cable_name: the cable's name (topic ``/cables/{name}/...``).
    start: time of the first sample (naive = UTC).
    sample_rate_hz: sampling rate [Hz]; sample i is logged at
        ``start + round(i / fs)`` ns.
    axes: ``{"x"|"y"|"z": samples in m/s²}``, equal lengths.
    conditions: ``(t_s, {"wind_speed_ms": …, …})`` pairs, ``t_s`` in seconds
        after ``start``.
    """
    if not (isinstance(sample_rate_hz, (int, float)) and sample_rate_hz > 0):
        raise RecordError("sample_rate_hz", f"must be > 0, got {sample_rate_hz!r}")
    names = [a for a in AXES if a in axes]
    if not names or set(axes) - set(AXES):
        raise RecordError("axes", 'must be one to three of "x", "y", "z"')
    arrays = [np.asarray(axes[a], dtype=np.float64).ravel() for a in names]
    n = len(arrays[0])
    if any(len(v) != n for v in arrays):
        raise RecordError("axes", "equal lengths required")
    t0 = _to_ns(start)
    t_ns = t0 + np.round(np.arange(n) * (1e9 / float(sample_rate_hz))).astype(np.int64)
    cond = sorted(((t0 + round(ts * 1e9), dict(c)) for ts, c in conditions), key=lambda p: p[0])
    stacked = np.vstack(arrays).T.tolist()

    close = isinstance(out, (str, Path))
    stream: IO[bytes] = open(out, "wb") if close else out
    try:
        writer = Writer(
            stream,
            chunk_size=256 * 1024,
            compression=CompressionType.ZSTD,
            index_types=IndexType.ALL,
        )
        writer.start(profile="", library="stay-cable-shm")
        accel_schema = writer.register_schema(
            ACCEL_SCHEMA, SchemaEncoding.JSONSchema, json.dumps(ACCEL_JSONSCHEMA).encode()
        )
        cond_schema = writer.register_schema(
            COND_SCHEMA, SchemaEncoding.JSONSchema, json.dumps(COND_JSONSCHEMA).encode()
        )
        accel_ch = writer.register_channel(
            acceleration_topic(cable_name),
            MessageEncoding.JSON,
            accel_schema,
            metadata={"units": "m/s^2", "sample_rate_hz": repr(float(sample_rate_hz))},
        )
        cond_ch = writer.register_channel(
            conditions_topic(cable_name), MessageEncoding.JSON, cond_schema
        )
        ci = 0
        for i, row in enumerate(stacked):
            ti = int(t_ns[i])
            while ci < len(cond) and cond[ci][0] <= ti:
                tc, c = cond[ci]
                writer.add_message(cond_ch, tc, json.dumps(c).encode(), tc, sequence=ci)
                ci += 1
            payload = json.dumps(dict(zip(names, row, strict=True))).encode()
            writer.add_message(accel_ch, ti, payload, ti, sequence=i)
        for tc, c in cond[ci:]:
            writer.add_message(cond_ch, tc, json.dumps(c).encode(), tc, sequence=ci)
            ci += 1
        writer.finish()
    finally:
        if close:
            stream.close()


def field_log_bytes(
    cable_name: str,
    start: datetime,
    sample_rate_hz: float,
    axes: Mapping[str, np.ndarray],
    conditions: Sequence[tuple[float, Mapping[str, float]]] = (),
) -> bytes:
    """:func:`write_field_log` into memory."""
    buf = io.BytesIO()
    write_field_log(buf, cable_name, start, sample_rate_hz, axes, conditions)
    return buf.getvalue()


__all__ = [
    "ACCEL_SCHEMA",
    "COND_SCHEMA",
    "acceleration_topic",
    "conditions_topic",
    "field_log_bytes",
    "read_field_log",
    "write_field_log",
]
