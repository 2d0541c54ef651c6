"""Identification and calibration endpoints: the model's answer on stored records, as history."""

from __future__ import annotations

from datetime import timedelta

import numpy as np
import pytest

from model.cable import preset
from model.identification import identify_modes
from model.synthetic import synthetic_windows
from tests.service.helpers import T0

N_WIN = 6


@pytest.fixture
def synthetic(client, cable):
    syn = synthetic_windows(preset("papaloapan-sh7-c12"), n_windows=N_WIN, seed=3)
    ids = []
    for k, w in enumerate(syn.windows):
        body = {
            "start": (T0 + timedelta(seconds=16 * k)).isoformat(),
            "sample_rate_hz": syn.sample_rate_hz,
            "axes": {a: w[i].tolist() for i, a in enumerate(syn.axes)},
            "conditions": {"temperature_c": 20.0 + k},
        }
        r = client.post("/api/v1/cables/SH7-C12/records", json=body)
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    return syn, ids


def test_identification_from_all_records_is_the_models_answer(client, synthetic):
    syn, ids = synthetic
    r = client.post("/api/v1/cables/SH7-C12/identification", json={})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["records"] == ids and doc["n_windows"] == N_WIN and doc["cable"] == "SH7-C12"
    # the stored windows are contiguous: the service joins them as the model does
    direct = identify_modes(syn.windows, syn.sample_rate_hz, syn.axes, start_s=syn.start_s)
    assert doc["method"] == direct.method
    assert len(doc["modes"]) == len(direct.modes) > 0
    for got, want in zip(doc["modes"], direct.modes, strict=True):
        # lossless storage: the same numbers as the model on the original arrays
        assert (got["n"], got["axis"], got["resolvable"]) == (want.n, want.axis, want.resolvable)
        assert got["frequency_hz"] == want.frequency_hz
        assert got["frequency_std_hz"] == want.frequency_std_hz
        assert got["damping_ratio"] == want.damping_ratio
    f1 = syn.true_frequencies_hz["z"][0]
    assert doc["fundamental_hz"] == pytest.approx(f1, rel=0.01)
    assert len(doc["spectrum"]["frequency_hz"]) == len(doc["spectrum"]["psd"])
    assert doc["data_start"].startswith("2003-05-14T10:00:00")


def test_identification_by_ids_and_time_range_and_history(client, synthetic):
    _, ids = synthetic
    by_ids = client.post(
        "/api/v1/cables/SH7-C12/identification", json={"record_ids": ids[:3], "n_modes": 3}
    )
    assert by_ids.status_code == 201, by_ids.text
    assert by_ids.json()["records"] == ids[:3]
    assert max(m["n"] for m in by_ids.json()["modes"]) <= 3
    end = (T0 + timedelta(seconds=16 * 4 - 1)).isoformat()
    by_range = client.post(
        "/api/v1/cables/SH7-C12/identification",
        json={"start": T0.isoformat(), "end": end},
    )
    assert by_range.json()["records"] == ids[:4]
    hist = client.get("/api/v1/cables/SH7-C12/identification").json()
    assert [h["id"] for h in hist] == [by_range.json()["id"], by_ids.json()["id"]]
    assert hist[1]["params"]["record_ids"] == ids[:3]
    r = client.post(
        "/api/v1/cables/SH7-C12/identification",
        json={"record_ids": ids[:1], "start": T0.isoformat()},
    )
    assert r.status_code == 422


def test_identification_refuses_mixed_sample_rates(client, synthetic):
    _, ids = synthetic
    t = np.arange(2000) / 100.0
    body = {
        "start": "2004-01-01T00:00:00Z",
        "sample_rate_hz": 100.0,
        "axes": {"z": (0.01 * np.sin(2 * np.pi * 1.47 * t)).tolist()},
    }
    other = client.post("/api/v1/cables/SH7-C12/records", json=body).json()["id"]
    r = client.post("/api/v1/cables/SH7-C12/identification", json={"record_ids": [ids[0], other]})
    assert r.status_code == 422 and "different sample rates" in r.json()["detail"]


def test_calibration_from_records_and_from_frequencies(client, synthetic):
    from model.calibration import calibrate_mass

    r = client.post("/api/v1/cables/SH7-C12/calibration", json={"plane": "out"})
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["identification_id"] is not None
    assert doc["m_kg_per_m"] == pytest.approx(36.7584, rel=0.05)
    for key in ("m_std_kg_per_m", "m_range_kg_per_m", "modes", "cable"):
        assert key in doc
    freqs = [[1, 1.4684, 0.002], [2, 2.9368, 0.003], [3, 4.4052, 0.004]]
    r = client.post("/api/v1/cables/SH7-C12/calibration", json={"frequencies": freqs})
    assert r.status_code == 201, r.text
    direct = calibrate_mass(preset("papaloapan-sh7-c12"), [tuple(f) for f in freqs], plane="out")
    assert r.json()["m_kg_per_m"] == pytest.approx(direct.m_kg_per_m, rel=1e-12)
    again = client.post(
        "/api/v1/cables/SH7-C12/calibration", json={"identification_id": doc["identification_id"]}
    )
    assert again.status_code == 201
    assert again.json()["m_kg_per_m"] == pytest.approx(doc["m_kg_per_m"], rel=1e-12)
    hist = client.get("/api/v1/cables/SH7-C12/calibration").json()
    assert len(hist) == 3
    r = client.post("/api/v1/cables/SH7-C12/calibration", json={"identification_id": 99999})
    assert r.status_code == 404


def test_calibration_from_records_identifies_them_once(client, synthetic, monkeypatch):
    """It identified the records, stored that, then identified the same records again."""
    import model.identification

    calls = []
    real = model.identification.identify_modes

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(model.identification, "identify_modes", counting)
    r = client.post("/api/v1/cables/SH7-C12/calibration", json={"plane": "out"})
    assert r.status_code == 201, r.text
    assert len(calls) == 1
    ident = client.get("/api/v1/cables/SH7-C12/identification").json()
    assert [i["id"] for i in ident] == [r.json()["identification_id"]]


def test_identification_prior_rel_std_is_passed_and_validated(client, synthetic):
    """``prior_rel_std`` reaches the model (stored with the params); out of range or
    without ``prior_hz`` it is a 422 naming the field, and nothing is stored."""
    syn, _ = synthetic
    url = "/api/v1/cables/SH7-C12/identification"
    prior = [float(f) for f in syn.true_frequencies_hz["z"][:6]]
    for body, needle in (
        ({"prior_rel_std": 0.0, "prior_hz": prior}, "prior_rel_std"),
        ({"prior_rel_std": 0.5, "prior_hz": prior}, "prior_rel_std"),
        ({"prior_rel_std": 0.01}, "needs prior_hz"),
    ):
        r = client.post(url, json=body)
        assert r.status_code == 422 and needle in r.json()["detail"], r.text
        assert "prior_rel_std" in r.json()["detail"]
    assert client.get(url).json() == []
    r = client.post(url, json={"prior_hz": prior, "prior_rel_std": 0.01, "n_modes": 6})
    assert r.status_code == 201, r.text
    direct = identify_modes(
        syn.windows, syn.sample_rate_hz, syn.axes, start_s=syn.start_s, n_modes=6,
        prior_hz=prior, prior_rel_std=0.01,
    )  # fmt: skip
    got = [(m["n"], m["axis"], m["frequency_hz"]) for m in r.json()["modes"]]
    assert got == [(m.n, m.axis, m.frequency_hz) for m in direct.modes]
    assert client.get(url).json()[0]["params"]["prior_rel_std"] == 0.01


def test_identification_model_prior_from_the_newest_calibration(client, synthetic):
    """``model_prior``: without a calibration the stored cable's model frequencies, no std;
    after one, the calibrated model's with its ``frequency_rel_std`` — resolved into the
    stored params (reproducible after later calibrations) and the model's own answer on
    them. With ``prior_hz`` it is a 422 naming ``model_prior``, nothing stored."""
    from service.analysis import model_prior_hz

    syn, _ = synthetic
    url = "/api/v1/cables/SH7-C12/identification"
    r = client.post(url, json={"model_prior": True, "prior_hz": [1.0, 2.0]})
    assert r.status_code == 422 and "model_prior" in r.json()["detail"], r.text
    assert client.get(url).json() == []

    r = client.post(url, json={"model_prior": True, "n_modes": 6})
    assert r.status_code == 201, r.text
    p = r.json()["params"]
    nominal = model_prior_hz(preset("papaloapan-sh7-c12"), syn.axes)
    assert p["prior_hz"] == pytest.approx(nominal, rel=1e-12)
    assert "prior_rel_std" not in p and p["prior_source"].startswith("cable")

    cal = client.post("/api/v1/cables/SH7-C12/calibration", json={"plane": "out"})
    assert cal.status_code == 201, cal.text
    cal = cal.json()
    assert 0.005 <= cal["frequency_rel_std"] < 0.05
    r = client.post(url, json={"model_prior": True, "n_modes": 6})
    assert r.status_code == 201, r.text
    p = r.json()["params"]
    # the answer's "cable" is the name; the calibrated cable is the nominal one at its
    # mass with the fitted nodal damping (which moves the damped frequencies by ~1e-4)
    c_node = max(cal["damping"]["nodal"]["c_node_kg_per_s"], 0.0)
    assert cal["damping"]["resolvable"]
    calibrated = model_prior_hz(
        preset("papaloapan-sh7-c12").with_(m_kg_per_m=cal["m_kg_per_m"], c_node_kg_per_s=c_node),
        syn.axes,
    )
    assert p["prior_hz"] == pytest.approx(calibrated, rel=1e-12)
    assert p["prior_hz"] != pytest.approx(nominal, rel=1e-6)  # the mass moved
    assert p["prior_rel_std"] == cal["frequency_rel_std"]
    assert p["prior_source"] == f"calibration {cal['id']}"
    direct = identify_modes(
        syn.windows, syn.sample_rate_hz, syn.axes, start_s=syn.start_s, n_modes=6,
        prior_hz=p["prior_hz"], prior_rel_std=p["prior_rel_std"],
    )  # fmt: skip
    got = [(m["n"], m["axis"], m["frequency_hz"]) for m in r.json()["modes"]]
    assert got == [(m.n, m.axis, m.frequency_hz) for m in direct.modes]
    # a stated std wins over the calibration's
    r = client.post(url, json={"model_prior": True, "prior_rel_std": 0.02, "n_modes": 6})
    assert r.status_code == 201 and r.json()["params"]["prior_rel_std"] == 0.02
