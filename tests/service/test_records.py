"""service/records.py: JSON and CSV records, validation naming the field."""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime

import numpy as np
import pytest

from model.cable import G
from service.records import (
    RecordError,
    parse_record_csv,
    parse_record_json,
    read_record_file,
    record_to_json,
)


def _body(n: int = 960, **over):
    rng = np.random.default_rng(1)
    body = {
        "start": "2003-05-14T10:00:00Z",
        "sample_rate_hz": 60.0,
        "units": "m/s^2",
        "axes": {"y": rng.normal(size=n).tolist(), "z": rng.normal(size=n).tolist()},
        "conditions": {"wind_speed_ms": 6.1, "wind_direction_deg": 90.0, "temperature_c": 27.5},
        "source": "logger-7",
    }
    body.update(over)
    return body


def test_json_round_trip_is_exact():
    body = _body()
    rec = parse_record_json(body)
    assert rec.start == datetime(2003, 5, 14, 10, tzinfo=UTC)
    assert rec.sample_rate_hz == 60.0 and rec.n_samples == 960 and rec.duration_s == 16.0
    assert list(rec.axes) == ["y", "z"]
    assert rec.axes["z"].tolist() == body["axes"]["z"]
    again = parse_record_json(record_to_json(rec))
    assert (again.start, again.sample_rate_hz, again.conditions, again.source) == (
        rec.start,
        rec.sample_rate_hz,
        rec.conditions,
        rec.source,
    )
    assert all(np.array_equal(again.axes[a], rec.axes[a]) for a in rec.axes)
    w, names = rec.window()
    assert w.shape == (2, 960) and names == ("y", "z")


def test_units_g_converted_to_si():
    rec = parse_record_json(_body(n=10, units="g", axes={"y": [1.0] * 10}))
    assert rec.axes["y"][0] == pytest.approx(G, rel=1e-15)


def test_naive_start_is_utc_and_offsets_are_converted():
    rec = parse_record_json(_body(n=4, axes={"y": [0, 1, 2, 3]}, start="2003-05-14T05:00:00-05:00"))
    assert rec.start == datetime(2003, 5, 14, 10, tzinfo=UTC)
    rec = parse_record_json(_body(n=4, axes={"y": [0, 1, 2, 3]}, start="2003-05-14T10:00:00"))
    assert rec.start.tzinfo is not None and rec.start.hour == 10


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        (
            {"axes": {"y": [0.0] * 960, "z": [0.0] * 959}},
            "axes.z",
            "length 959 differs from axes.y (960)",
        ),
        ({"axes": {"y": [0.0, math.nan, 1.0]}}, "axes.y[1]", "finite"),
        ({"axes": {"y": [0.0, math.inf, 1.0]}}, "axes.y[1]", "finite"),
        ({"axes": {"y": [0.0, "a", 1.0]}}, "axes.y[1]", "number"),
        ({"axes": {"y": [0.0, True, 1.0]}}, "axes.y[1]", "number"),
        ({"axes": {"w": [0.0, 1.0]}}, "axes.w", "unknown axis"),
        ({"axes": {}}, "axes", "one to three"),
        ({"axes": {"y": [1.0]}}, "axes.y", "at least 2"),
        ({"axes": {"y": [[1.0, 2.0]]}}, "axes.y[0]", "number"),
        ({"units": "mm/s^2"}, "units", "unknown units"),
        ({"sample_rate_hz": 0}, "sample_rate_hz", "> 0"),
        ({"sample_rate_hz": "60"}, "sample_rate_hz", "number"),
        ({"start": "yesterday"}, "start", "ISO 8601"),
        ({"start": None}, "start", "required"),
        ({"conditions": {"wind_speed_kmh": 3.0}}, "conditions.wind_speed_kmh", "unknown condition"),
        ({"conditions": {"wind_speed_ms": -1.0}}, "conditions.wind_speed_ms", ">= 0"),
        ({"conditions": {"temperature_c": 300.0}}, "conditions.temperature_c", "°C"),
        ({"conditions": {"wind_direction_deg": 400.0}}, "conditions.wind_direction_deg", "0..360"),
        ({"sample_rate": 60.0}, "sample_rate", "unknown field"),
        ({"source": 5}, "source", "string"),
    ],
)
def test_json_bad_input_names_the_field(change, field, words):
    with pytest.raises(RecordError) as err:
        parse_record_json(_body(**change))
    assert err.value.field == field
    assert words in str(err.value)


def test_json_missing_required_field():
    body = _body()
    del body["sample_rate_hz"]
    with pytest.raises(RecordError, match="sample_rate_hz: is required"):
        parse_record_json(body)
    with pytest.raises(RecordError, match="body"):
        parse_record_json([1, 2])  # type: ignore[arg-type]


CSV = """# start: 2003-05-14T10:00:00Z
# sample_rate_hz: 60
# units: m/s^2
# wind_speed_ms: 6.1
# temperature_c: 27.5
t_s,y,z
0.0,0.001,-0.002
0.0166666667,0.002,0.003
0.0333333333,-0.001,0.0
0.05,0.0,0.001
"""


def test_csv_parses_header_and_columns():
    rec = parse_record_csv(CSV)
    assert rec.sample_rate_hz == 60.0 and rec.n_samples == 4
    assert rec.axes["z"].tolist() == [-0.002, 0.003, 0.0, 0.001]
    assert rec.conditions == {"wind_speed_ms": 6.1, "temperature_c": 27.5}


def test_csv_rate_from_t_s_alone():
    text = CSV.replace("# sample_rate_hz: 60\n", "")
    assert parse_record_csv(text).sample_rate_hz == pytest.approx(60.0, rel=1e-6)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (CSV.replace("0.05,0.0,0.001", "0.05,0.0"), "csv line 10"),
        (CSV.replace("0.05,0.0,0.001", "0.05,abc,0.001"), "csv line 10"),
        (CSV.replace("0.05,0.0,0.001", "0.05,nan,0.001"), "csv line 10"),
        (CSV.replace("t_s,y,z", "t_s,y,q"), "csv column 'q'"),
        (CSV.replace("t_s,y,z", "t_s"), "csv header"),
        (CSV.replace("# units: m/s^2", "# units: furlongs"), "units"),
        (CSV.replace("# units: m/s^2", "# colour: red"), "csv header 'colour'"),
        (CSV.replace("# start: 2003-05-14T10:00:00Z\n", ""), "start"),
        (CSV.replace("# sample_rate_hz: 60", "# sample_rate_hz: 100"), "sample_rate_hz"),
        (CSV.replace("0.0333333333", "0.04"), "t_s"),
        (CSV.replace("0.0333333333", "0.01"), "t_s"),
        ("", "csv"),
        ("# start: 2003-05-14T10:00:00Z\n", "csv"),
        ("t_s,y\n0,1\n", "csv"),
    ],
)
def test_csv_malformed_names_the_place(text, field):
    with pytest.raises(RecordError) as err:
        parse_record_csv(text)
    assert err.value.field == field, str(err.value)


def test_read_record_file_json_list_csv_and_unknown(tmp_path):
    one = _body(n=8, axes={"y": list(range(8))})
    p = tmp_path / "a.json"
    p.write_text(json.dumps([{**one, "cable": "SH7-C12"}, one]))
    out = read_record_file(p)
    assert [c for c, _ in out] == ["SH7-C12", None]
    assert out[0][1].source == "logger-7"
    q = tmp_path / "b.csv"
    q.write_text("# cable: SH7-C12\n" + CSV)
    ((cable, rec),) = read_record_file(q)
    assert cable == "SH7-C12" and rec.source == "b.csv"
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps([one, {**one, "units": "bogus"}]))
    with pytest.raises(RecordError, match=r"\[1\]\.units"):
        read_record_file(bad)
    with pytest.raises(RecordError, match="unknown file type"):
        (tmp_path / "d.txt").write_text("x")
        read_record_file(tmp_path / "d.txt")
    with pytest.raises(RecordError, match="not valid JSON"):
        (tmp_path / "e.json").write_text("{")
        read_record_file(tmp_path / "e.json")
    with pytest.raises(RecordError, match="cannot read"):
        read_record_file(tmp_path / "missing.json")


@pytest.mark.parametrize("bad", ["1.5", None, [1.0], {"v": 1}])
def test_json_samples_must_be_numbers_not_lookalikes(bad):
    with pytest.raises(RecordError) as err:
        parse_record_json(_body(axes={"y": [0.0, 1.0, bad, 2.0]}))
    assert err.value.field == "axes.y[2]" and "must be a number" in err.value.reason
