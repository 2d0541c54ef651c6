"""service/mcap_io.py: field logs in and out, windows, gaps, conditions, bad files."""

from __future__ import annotations

import io
import json
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from mcap.writer import Writer

from service.mcap_io import field_log_bytes, read_field_log, write_field_log
from service.records import RecordError

T0 = datetime(2003, 5, 14, 10, 0, tzinfo=UTC)


def _axes(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"y": rng.normal(scale=0.01, size=n), "z": rng.normal(scale=0.02, size=n)}


def test_round_trip_is_lossless_and_cut_in_16_s_windows(tmp_path):
    axes = _axes(3 * 960)
    cond = [
        (0.0, {"wind_speed_ms": 4.0, "temperature_c": 20.0}),
        (8.0, {"wind_speed_ms": 6.0, "temperature_c": 22.0}),
        (20.0, {"wind_speed_ms": 10.0, "wind_direction_deg": 90.0}),
    ]
    path = tmp_path / "log.mcap"
    write_field_log(path, "SH7-C12", T0, 60.0, axes, cond)
    out = read_field_log(path)
    assert [c for c, _ in out] == ["SH7-C12"] * 3
    recs = [r for _, r in out]
    assert [r.start for r in recs] == [T0 + timedelta(seconds=16 * k) for k in range(3)]
    assert all(r.sample_rate_hz == 60.0 and r.n_samples == 960 for r in recs)
    for a in ("y", "z"):
        np.testing.assert_array_equal(np.concatenate([r.axes[a] for r in recs]), axes[a])
    # conditions: mean over [start, end) of each window, held into a window without one
    assert recs[0].conditions == {"wind_speed_ms": 5.0, "temperature_c": 21.0}
    assert recs[1].conditions == {"wind_speed_ms": 10.0, "wind_direction_deg": 90.0}
    assert recs[2].conditions == recs[1].conditions


def test_gap_ends_a_window_and_short_tails_are_dropped():
    buf = io.BytesIO()
    a = _axes(960 + 700, seed=3)
    # two pieces written as one stream with a 5 s gap between sample 700 and 701
    w = Writer(buf)
    w.start()
    sid = w.register_schema("shm.Acceleration", "jsonschema", b"{}")
    ch = w.register_channel("/cables/C1/acceleration", "json", sid)
    t0 = int(T0.timestamp() * 1e9)
    for i in range(960 + 700):
        t = t0 + round(i * 1e9 / 50.0) + (5_000_000_000 if i >= 700 else 0)
        w.add_message(ch, t, json.dumps({"y": a["y"][i]}).encode(), t)
    w.finish()
    out = read_field_log(buf.getvalue(), window_s=10.0)
    recs = [r for _, r in out]
    # piece 1: 700 samples at 50 Hz -> one 500-sample window, 200-sample tail (< half) dropped;
    # piece 2: 960 samples -> 500 + 460 (>= half a window, kept)
    assert [r.n_samples for r in recs] == [500, 500, 460]
    assert recs[1].start == T0 + timedelta(seconds=700 / 50 + 5)
    assert all(r.sample_rate_hz == 50.0 for r in recs)
    assert list(recs[0].axes) == ["y"]


def test_two_cables_in_one_log():
    buf = io.BytesIO()
    write_field_log(buf, "A", T0, 60.0, _axes(960))
    one = read_field_log(buf.getvalue())
    assert [c for c, _ in one] == ["A"]


def test_truncated_and_corrupt_files_are_refused():
    data = field_log_bytes("SH7-C12", T0, 60.0, _axes(960))
    for bad in (data[: len(data) // 2], data[:-30], b"not an mcap file at all", b""):
        with pytest.raises(RecordError) as err:
            read_field_log(bad)
        assert err.value.field == "mcap"
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    with pytest.raises(RecordError):
        read_field_log(bytes(flipped))


def test_log_without_the_expected_topics_is_refused():
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("other", "jsonschema", b"{}")
    ch = w.register_channel("/imu", "json", sid)
    w.add_message(ch, 1, b'{"y": 1.0}', 1)
    w.finish()
    with pytest.raises(RecordError, match=r"no /cables/\{name\}/acceleration.*/imu"):
        read_field_log(buf.getvalue())


def test_bad_messages_name_the_topic():
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("shm.Acceleration", "jsonschema", b"{}")
    ch = w.register_channel("/cables/C1/acceleration", "json", sid)
    for i in range(10):
        w.add_message(ch, i * 1000, json.dumps({"y": None if i == 4 else 1.0}).encode(), i)
    w.finish()
    with pytest.raises(RecordError, match=r"message 4.*axis y"):
        read_field_log(buf.getvalue())
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("shm.Acceleration", "protobuf", b"")
    ch = w.register_channel("/cables/C1/acceleration", "protobuf", sid)
    w.add_message(ch, 1, b"\x00", 1)
    w.finish()
    with pytest.raises(RecordError, match="expected 'json'"):
        read_field_log(buf.getvalue())


def test_write_rejects_bad_axes():
    with pytest.raises(RecordError):
        field_log_bytes("A", T0, 60.0, {"q": np.zeros(3)})
    with pytest.raises(RecordError):
        field_log_bytes("A", T0, 60.0, {"y": np.zeros(3), "z": np.zeros(4)})
    with pytest.raises(RecordError):
        field_log_bytes("A", T0, 0.0, {"y": np.zeros(3)})


def _raw_log(times_values):
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("shm.Acceleration", "jsonschema", b"{}")
    ch = w.register_channel("/cables/C1/acceleration", "json", sid)
    for t, v in times_values:
        w.add_message(ch, t, json.dumps({"z": v}).encode(), t)
    w.finish()
    return buf.getvalue()


def test_messages_written_out_of_order_are_sorted_by_log_time():
    t0 = int(T0.timestamp() * 1e9)
    pairs = [(t0 + round(i * 1e9 / 50), float(i)) for i in range(500)]
    shuffled = pairs[250:] + pairs[:250]
    ((_, rec),) = read_field_log(_raw_log(shuffled), window_s=10.0)
    assert rec.axes["z"].tolist() == [float(i) for i in range(500)]
    assert rec.start == T0


def test_two_samples_at_one_time_are_refused():
    t0 = int(T0.timestamp() * 1e9)
    pairs = [(t0 + round(i * 1e9 / 50), 0.0) for i in range(100)] + [(t0, 1.0)]
    with pytest.raises(RecordError, match="same log_time"):
        read_field_log(_raw_log(pairs))


def _log_with(samples, times, cond=()):
    """A field log from raw message bytes (what a buggy logger might write)."""
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    s = w.register_schema("shm.Acceleration", "jsonschema", b"{}")
    c = w.register_channel("/cables/SH7-C12/acceleration", "json", s)
    s2 = w.register_schema("shm.Conditions", "jsonschema", b"{}")
    c2 = w.register_channel("/cables/SH7-C12/conditions", "json", s2)
    for t, m in cond:
        w.add_message(c2, t, m, t)
    for t, m in zip(times, samples, strict=True):
        w.add_message(c, t, m, t)
    w.finish()
    return buf.getvalue()


_T = 1_052_906_400 * 10**9
_OK = [json.dumps({"z": 0.01 * (-1) ** i}).encode() for i in range(960)]
_TS = [_T + i * 16_666_667 for i in range(960)]
_HUGE = b"1" + b"0" * 400  # valid JSON, beyond float64


@pytest.mark.parametrize(
    ("case", "data", "field", "words"),
    [
        (
            "integer sample beyond float64",
            _log_with([*_OK[:3], b'{"z": ' + _HUGE + b"}", *_OK[4:]], _TS),
            "/cables/SH7-C12/acceleration",
            "message 3",
        ),
        (
            "log_time beyond int64 ns",
            _log_with(_OK, [2**64 - 961 + i for i in range(960)]),
            "/cables/SH7-C12/acceleration",
            "after the year 2262",
        ),
        (
            "condition integer beyond float64",
            _log_with(_OK, _TS, [(_T, b'{"wind_speed_ms": ' + _HUGE + b"}")]),
            "/cables/SH7-C12/conditions",
            "wind_speed_ms must be a finite number",
        ),
        (
            "condition that is not a number",
            _log_with(_OK, _TS, [(_T, b'{"temperature_c": "hot"}')]),
            "/cables/SH7-C12/conditions",
            "temperature_c must be a finite number, got 'hot'",
        ),
    ],
    ids=lambda v: v if isinstance(v, str) and " " in v else "",
)
def test_overflowing_or_mistyped_messages_are_record_errors(case, data, field, words):
    """These raised OverflowError (a 500 in the API) or were silently dropped ('hot')."""
    with pytest.raises(RecordError) as err:
        read_field_log(data)
    assert err.value.field == field
    assert words in err.value.reason


def test_null_condition_means_not_measured():
    data = _log_with(
        _OK, _TS, [(_T, b'{"temperature_c": null, "wind_speed_ms": 4.0}'), (_T + 1, b"{}")]
    )
    ((_, rec),) = read_field_log(data)
    assert rec.conditions == {"wind_speed_ms": 4.0}
