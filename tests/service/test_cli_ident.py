"""`shm identify` and `shm calibrate` (CONTRACT.md): JSON shapes, tables, exit codes."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest

from model.cable import preset
from model.calibration import continuum_frequencies_hz
from model.synthetic import synthetic_windows
from service.cli import main
from service.mcap_io import write_field_log
from service.records import make_record, record_to_json

CABLE = preset("papaloapan-sh7-c12")
T0 = dt.datetime(2003, 5, 14, 10, tzinfo=dt.UTC)
M_TRUE = CABLE.m_kg_per_m * 1.02


def run(capsys, *argv):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse refuses the arguments
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def records():
    f = {p: continuum_frequencies_hz(CABLE, M_TRUE, 8, p)[0] for p in ("in", "out")}
    return synthetic_windows(CABLE, n_windows=12, axes=("y", "z"), frequencies_hz=f, seed=7)


@pytest.fixture
def json_file(tmp_path, records):
    docs = []
    for w, s in zip(records.windows, records.start_s, strict=True):
        rec = make_record(T0 + dt.timedelta(seconds=float(s)), 60.0, {"y": w[0], "z": w[1]})
        docs.append({**record_to_json(rec), "cable": "SH7-C12"})
    path = tmp_path / "windows.json"
    path.write_text(json.dumps(docs))
    return path


def test_identify_json_is_the_api_answer(capsys, json_file, records):
    code, out, err = run(capsys, "identify", json_file, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert {"modes", "method", "records"} <= set(doc)
    z = {m["n"]: m for m in doc["modes"] if m["axis"] == "z"}
    for n in (2, 3, 4, 5):
        m = z[n]
        assert {
            "n",
            "frequency_hz",
            "frequency_std_hz",
            "damping_ratio",
            "damping_std",
            "axis",
            "resolvable",
        } <= set(m)
        assert (
            abs(m["frequency_hz"] - records.true_frequencies_hz["z"][n - 1])
            < 4 * m["frequency_std_hz"]
        )
    assert doc["n_windows"] == 12 and doc["cable"] == "SH7-C12"
    assert "identifying" in err  # progress on stderr, stdout is one JSON document


def test_identify_table_and_mcap(capsys, tmp_path, records):
    x = np.concatenate(records.windows, axis=1)
    path = tmp_path / "log.mcap"
    write_field_log(path, "SH7-C12", T0, 60.0, {"y": x[0], "z": x[1]})
    code, out, err = run(capsys, "identify", path, "--cable", "papaloapan-sh7-c12")
    assert code == 0, err
    assert "fundamental" in out and "zeta 95% [%]" in out
    assert len([ln for ln in out.splitlines() if ln.strip().startswith(("3 ", "4 "))]) >= 2


def test_calibrate_from_records(capsys, json_file):
    code, out, err = run(capsys, "calibrate", "papaloapan-sh7-c12", json_file, "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert {"m_kg_per_m", "m_std_kg_per_m", "m_range_kg_per_m", "modes"} <= set(doc)
    assert doc["m_kg_per_m"] == pytest.approx(M_TRUE, rel=0.01)
    assert all({"n", "measured_hz", "model_hz"} <= set(m) for m in doc["modes"])
    # the mesh correction per mode: the FD chain is softer, more so for higher modes
    disc = [m["discretisation_pct"] for m in sorted(doc["modes"], key=lambda m: m["n"])]
    assert all(d < 0 for d in disc) and disc[-1] < disc[0]
    # the cable argument may be left out (default preset): same answer
    code, out2, _ = run(capsys, "calibrate", json_file, "--json")
    assert code == 0 and json.loads(out2)["m_kg_per_m"] == pytest.approx(doc["m_kg_per_m"])


def test_calibrate_table1_frequencies(capsys):
    code, out, err = run(
        capsys, "calibrate", "--frequencies", "1.4375", "2.875", "4.3125", "--json"
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["source"]["bin_width_hz"] == 0.0625  # assumed: 16-s FFT bins
    lo, hi = doc["m_range_kg_per_m"]
    assert lo < doc["m_kg_per_m"] < hi
    for m in doc["modes"]:
        assert abs(m["model_hz"] - m["measured_hz"]) < 0.03125
    code, out, _ = run(capsys, "calibrate", "--frequencies", "1.4375", "2.875", "--std", "0.005")
    assert code == 0 and "mass per unit length" in out and "residual" in out
    code, out, _ = run(
        capsys,
        "calibrate",
        "--frequencies",
        "2.875",
        "4.3125",
        "--mode-numbers",
        "2",
        "3",
        "--json",
    )
    assert code == 0 and [m["n"] for m in json.loads(out)["modes"]] == [2, 3]


@pytest.mark.parametrize(
    "argv",
    [
        ["identify", "/nonexistent/file.json"],
        ["identify", "notes.txt"],
        ["calibrate"],
        ["calibrate", "--frequencies", "1.4", "2.8", "--mode-numbers", "1"],
        ["calibrate", "--frequencies", "1.4", "--std", "-1"],
        ["calibrate", "--frequencies", "0.2"],
        ["calibrate", "no-such-preset", "--frequencies", "1.4"],
        ["calibrate", "--frequencies", "abc"],
    ],
)
def test_bad_input_exits_2_with_a_reason(capsys, tmp_path, argv):
    if "notes.txt" in argv:
        (tmp_path / "notes.txt").write_text("hello")
        argv = [str(tmp_path / "notes.txt") if a == "notes.txt" else a for a in argv]
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == "" and err.strip()


def test_calibrate_files_and_frequencies_together_is_bad_input(capsys, json_file):
    code, _, err = run(capsys, "calibrate", json_file, "--frequencies", "1.4")
    assert code == 2 and "not both" in err


def test_records_with_nan_are_refused(capsys, tmp_path):
    doc = {
        "start": "2003-05-14T10:00:00Z",
        "sample_rate_hz": 60.0,
        "axes": {"z": [0.0] * 959 + ["nan"]},
    }
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    code, _, err = run(capsys, "identify", path)
    assert code == 2 and err


def test_identify_table_marks_series_frequencies():
    """A frequency taken from the harmonic series (overlapping modes) is marked ``~``
    and explained in the header; a table without one carries neither."""
    from model.identification import Identification, IdentifiedMode
    from service.cli.ident_cmds import _identification_table

    def ident(source: str) -> Identification:
        m = IdentifiedMode(
            n=3, frequency_hz=4.4123, frequency_std_hz=0.02, damping_ratio=0.07,
            damping_std=0.01, axis="z", resolvable=True, frequency_source=source,
        )  # fmt: skip
        return Identification(
            modes=(m,), method="test", frequency_hz=np.zeros(2), psd=np.zeros(2), axes=("z",),
            n_windows=1, window_s=16.0, sample_rate_hz=60.0, fundamental_hz=1.47,
        )  # fmt: skip

    series, own = _identification_table(ident("series")), _identification_table(ident("mode"))
    assert "4.4123~" in series and "harmonic series" in series
    assert "4.4123~" not in own and "harmonic series" not in own and "4.4123" in own


def test_identify_table_marks_series_prior_frequencies():
    """A frequency fitted with the prior's f0 (``"series_prior"``) is marked ``~p`` and
    the header gives the data's share of f0's information; a plain series mode keeps
    ``~`` without that line."""
    from model.identification import Identification, IdentifiedMode
    from service.cli.ident_cmds import _identification_table

    def ident(source: str, share: float | None) -> Identification:
        m = IdentifiedMode(
            n=3, frequency_hz=4.4123, frequency_std_hz=0.02, damping_ratio=0.07,
            damping_std=0.01, axis="z", resolvable=True, frequency_source=source,
            frequency_data_share=share,
        )  # fmt: skip
        return Identification(
            modes=(m,), method="test", frequency_hz=np.zeros(2), psd=np.zeros(2), axes=("z",),
            n_windows=1, window_s=16.0, sample_rate_hz=60.0, fundamental_hz=1.47,
        )  # fmt: skip

    sp, s = (
        _identification_table(ident("series_prior", 0.42)),
        _identification_table(ident("series", None)),
    )
    assert "4.4123~p" in sp and "42-42 % of f0's information from the data" in sp
    assert "left out of the calibration" in sp
    assert "4.4123~p" not in s and "4.4123~" in s and "prior's f0" not in s
    unknown = _identification_table(ident("series_prior", None))
    assert "an unknown share" in unknown


def test_identify_prior_rel_std_needs_the_cable_prior_and_a_range(capsys, json_file):
    """``--prior-rel-std`` without a model prior (blind) or outside (0, 0.2] exits 2 naming
    the field; with the preset's prior it runs."""
    code, _, err = run(capsys, "identify", json_file, "--prior-rel-std", "0.01")
    assert code == 2 and "prior_rel_std" in err and "needs prior_hz" in err
    code, _, err = run(
        capsys, "identify", json_file, "--cable", "papaloapan-sh7-c12", "--prior-rel-std", "0.5"
    )
    assert code == 2 and "prior_rel_std" in err
    code, out, err = run(
        capsys, "identify", json_file, "--cable", "papaloapan-sh7-c12", "--prior-rel-std", "0.01",
        "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["modes"]


def test_identify_with_a_calibration_as_prior(capsys, json_file, tmp_path):
    """``--calibration FILE`` (the answer of ``shm calibrate --json``): its calibrated
    model's frequencies and stated std are the prior, as ``--cable`` + ``--prior-rel-std``
    would give them; bad files and conflicting options exit 2 naming ``--calibration``."""
    from model.cable import cable_from_dict
    from model.identification import identify_modes
    from service.analysis import model_prior_hz

    code, out, err = run(capsys, "calibrate", "papaloapan-sh7-c12",
                         json_file, "--json")  # fmt: skip
    assert code == 0, err
    cal = json.loads(out)
    std = cal["frequency_rel_std"]
    assert 0.005 <= std < 0.05
    cal_file = tmp_path / "cal.json"
    cal_file.write_text(out)
    code, out, err = run(capsys, "identify", json_file, "--calibration", cal_file, "--json")
    assert code == 0, err
    got = [(m["n"], m["axis"], m["frequency_hz"]) for m in json.loads(out)["modes"]]
    recs = json.loads(json_file.read_text())
    windows = [np.stack([np.asarray(d["axes"][a]) for a in ("y", "z")]) for d in recs]
    starts = [16.0 * k for k in range(len(windows))]
    direct = identify_modes(
        windows, 60.0, ("y", "z"), start_s=starts,
        prior_hz=model_prior_hz(cable_from_dict(cal["cable"]), ("y", "z")), prior_rel_std=std,
    )  # fmt: skip
    assert got == [(m.n, m.axis, m.frequency_hz) for m in direct.modes]

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"modes": []}))
    for argv, needle in (
        (("--calibration", tmp_path / "missing.json"), "does not exist"),
        (("--calibration", bad), "not a calibration answer"),
        (("--calibration", cal_file, "--cable", "papaloapan-sh7-c12"), "not both"),
        (("--calibration", cal_file, "--no-prior"), "--no-prior"),
    ):
        code, _, err = run(capsys, "identify", json_file, *argv)
        assert code == 2 and "--calibration" in err and needle in err, err
