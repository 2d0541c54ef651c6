"""The dashboard's read views (service/api/views.py) on SQLite and PostgreSQL.

Demo data goes in through the API (records, one identification per day);
the views must give back exactly what was stored, and the spectrum's
numbers must be the model's own (identify_modes, modes), not a copy.
"""

from __future__ import annotations

from datetime import datetime

import numpy as np
import pytest

from model.cable import preset
from model.identification import identify_modes
from model.modes import modes
from service.db import RecordRow
from service.store import windows_of
from tests.browser.demo import CABLE, PRESET, conditions_of_day, load_demo


@pytest.fixture
def loaded(client):
    return load_demo(client, days=2, windows_per_day=2, calibrate=False)


def test_summary_overview_and_trends_give_back_what_is_stored(client, loaded):
    idents = client.get(f"/api/v1/cables/{CABLE}/identification").json()
    assert len(idents) == 2
    latest = max(idents, key=lambda d: d["id"])

    s = client.get(f"/api/v1/cables/{CABLE}/summary").json()
    assert s["name"] == CABLE
    assert s["records"]["count"] == 4
    last = client.get(f"/api/v1/cables/{CABLE}/records").json()["records"][-1]
    assert datetime.fromisoformat(s["records"]["last_start"]) == datetime.fromisoformat(
        last["start"]
    )
    assert s["records"]["last_conditions"] == conditions_of_day(1)
    assert s["identification"]["id"] == latest["id"]
    assert s["identification"]["modes"] == latest["modes"]
    assert s["identification"]["records"] == loaded.record_ids[1]
    assert s["calibration"] is None
    assert s["open_jobs"] == []
    assert s["counts"]["identifications"] == 2
    assert s["cable"]["m_kg_per_m"] == preset(PRESET).m_kg_per_m

    with_recs = client.get(f"/api/v1/cables/{CABLE}/summary", params={"records": 3}).json()
    all_recs = client.get(f"/api/v1/cables/{CABLE}/records").json()["records"]
    newest = [r["id"] for r in all_recs][::-1][:3]
    assert [r["id"] for r in with_recs["records"]["latest"]] == newest
    assert "axes_data" not in with_recs["records"]["latest"][0]
    assert client.get(f"/api/v1/cables/{CABLE}/summary", params={"records": -1}).status_code == 422

    ov = client.get("/api/v1/overview").json()
    assert [c["name"] for c in ov["cables"]] == [CABLE]
    assert ov["cables"][0] == s

    tr = client.get(f"/api/v1/cables/{CABLE}/trends").json()
    assert tr["count"] == 2
    by_key = {(sr["axis"], sr["n"]): sr for sr in tr["series"]}
    expected: dict[tuple[str, int], list[tuple[int, dict]]] = {}
    for doc in sorted(idents, key=lambda d: d["data_start"]):
        for m in doc["modes"]:
            expected.setdefault((m["axis"], m["n"]), []).append((doc["id"], m))
    assert set(by_key) == set(expected)
    for key, pts in expected.items():
        sr = by_key[key]
        assert sr["identification_id"] == [i for i, _ in pts]
        assert sr["frequency_hz"] == [m["frequency_hz"] for _, m in pts]
        assert sr["frequency_std_hz"] == [m["frequency_std_hz"] for _, m in pts]
        assert sr["damping_ratio"] == [m["damping_ratio"] for _, m in pts]
        assert sr["resolvable"] == [m["resolvable"] for _, m in pts]
        for i, t in zip(sr["identification_id"], sr["temperature_c"], strict=True):
            day = loaded.identification_ids.index(i)
            assert t == pytest.approx(conditions_of_day(day)["temperature_c"], abs=1e-12)
    # a time range keeps only the identifications whose data start in it
    day1 = min(d["data_start"] for d in idents if d["id"] == loaded.identification_ids[1])
    tr1 = client.get(f"/api/v1/cables/{CABLE}/trends", params={"start": day1}).json()
    assert tr1["count"] == 1
    assert all(sr["identification_id"] == [loaded.identification_ids[1]] for sr in tr1["series"])
    # a new identification is in the next answer (the remembered one is not reused)
    ans = client.post(
        f"/api/v1/cables/{CABLE}/identification", json={"record_ids": loaded.record_ids[0]}
    ).json()
    tr2 = client.get(f"/api/v1/cables/{CABLE}/trends").json()
    assert tr2["count"] == 3
    assert any(ans["id"] in sr["identification_id"] for sr in tr2["series"])


def test_spectrum_is_the_models(client, loaded, session):
    cable = preset(PRESET)
    # default: the latest identification's records and its stored spectrum
    sp = client.get(f"/api/v1/cables/{CABLE}/spectrum").json()
    assert sp["records"] == loaded.record_ids[1]
    assert sp["source"] == {"identification_id": loaded.identification_ids[1]}
    stored = client.get(f"/api/v1/cables/{CABLE}/identification").json()
    (latest,) = [d for d in stored if d["id"] == loaded.identification_ids[1]]
    assert sp["frequency_hz"] == latest["spectrum"]["frequency_hz"]
    assert [m["frequency_hz"] for m in sp["identified"]] == [
        m["frequency_hz"] for m in latest["modes"]
    ]
    f_top = max(sp["frequency_hz"])
    md = modes(cable, sp["model"]["modes_per_plane"])
    want = sorted((m.plane, m.n, m.frequency_hz) for m in md.modes if m.frequency_hz <= f_top)
    got = sorted((m["plane"], m["n"], m["frequency_hz"]) for m in sp["predicted"])
    assert got == want and len(got) > 4
    assert sp["model"]["source"] == "registered"

    # records no identification used: identified now, the same numbers as identify_modes
    ids = [*loaded.record_ids[0], loaded.record_ids[1][0]]
    sp2 = client.get(
        f"/api/v1/cables/{CABLE}/spectrum", params={"records": ",".join(map(str, ids))}
    ).json()
    assert sp2["source"] == {"identified_now": True}
    # in the service's order (by start): without ORDER BY, PostgreSQL may return them in
    # another order, and the joint fit then differs in the 12th digit
    rows = (
        session.query(RecordRow)
        .filter(RecordRow.id.in_(ids))
        .order_by(RecordRow.start, RecordRow.id)
        .all()
    )
    windows, fs, axes = windows_of(rows)
    t0 = min(r.start for r in rows)
    direct = identify_modes(
        windows, fs, axes, start_s=[(r.start - t0).total_seconds() for r in rows]
    )
    np.testing.assert_allclose(sp2["frequency_hz"], direct.frequency_hz, rtol=0, atol=0)
    np.testing.assert_allclose(sp2["psd"], direct.psd, rtol=1e-12)
    assert [m["frequency_hz"] for m in sp2["identified"]] == pytest.approx(
        [m.frequency_hz for m in direct.modes], rel=1e-12
    )
    assert sp2["n_windows"] == direct.n_windows
    # identifying for a view stores nothing
    assert len(client.get(f"/api/v1/cables/{CABLE}/identification").json()) == 2


def test_spectrum_predicts_with_the_calibrated_mass(client, loaded):
    cal = client.post(
        f"/api/v1/cables/{CABLE}/calibration",
        json={"identification_id": loaded.identification_ids[-1]},
    ).json()
    sp = client.get(f"/api/v1/cables/{CABLE}/spectrum").json()
    assert sp["model"] == {
        "source": "calibrated",
        "calibration_id": cal["id"],
        "m_kg_per_m": cal["m_kg_per_m"],
        "modes_per_plane": sp["model"]["modes_per_plane"],
    }
    md = modes(preset(PRESET).with_(m_kg_per_m=cal["m_kg_per_m"]), sp["model"]["modes_per_plane"])
    f_out = sorted(m["frequency_hz"] for m in sp["predicted"] if m["plane"] == "out")
    assert f_out == sorted(m.frequency_hz for m in md.modes if m.plane == "out")[: len(f_out)]
    s = client.get(f"/api/v1/cables/{CABLE}/summary").json()
    assert s["calibration"]["id"] == cal["id"]
    assert s["calibration"]["m_std_kg_per_m"] == cal["m_std_kg_per_m"]
    assert len(s["calibration"]["modes"]) == len(cal["modes"])


def test_views_name_what_is_wrong(client, cable):
    for path in ("summary", "trends", "spectrum"):
        r = client.get(f"/api/v1/cables/NOPE/{path}")
        assert r.status_code == 404, path
        assert "NOPE" in r.json()["detail"]
    r = client.get(f"/api/v1/cables/{CABLE}/spectrum", params={"records": "1,abc"})
    assert r.status_code == 422
    assert r.json()["detail"].startswith("records: 'abc' is not a record id")
    r = client.get(f"/api/v1/cables/{CABLE}/spectrum", params={"records": "999"})
    assert r.status_code == 404 and "999" in r.json()["detail"]
    r = client.get(f"/api/v1/cables/{CABLE}/spectrum")
    assert r.status_code == 422 and "no identification" in r.json()["detail"]
    many = ",".join(str(i) for i in range(1, 502))
    r = client.get(f"/api/v1/cables/{CABLE}/spectrum", params={"records": many})
    assert r.status_code == 422 and "at most 500" in r.json()["detail"]
    r = client.get(f"/api/v1/cables/{CABLE}/trends", params={"start": "yesterday"})
    assert r.status_code == 422 and "start" in r.json()["detail"]
    # an empty cable: empty trends, a summary that says so
    assert client.get(f"/api/v1/cables/{CABLE}/trends").json() == {
        "cable": CABLE,
        "count": 0,
        "series": [],
    }
    s = client.get(f"/api/v1/cables/{CABLE}/summary").json()
    assert s["records"] == {"count": 0, "last_start": None, "last_conditions": None}
    assert s["identification"] is None and s["calibration"] is None


def test_views_need_a_read_key_when_keys_are_set(make_client):
    c = make_client(api_keys="dash-read-key1:read")
    assert c.get("/api/v1/overview").status_code == 401
    ok = c.get("/api/v1/overview", headers={"X-API-Key": "dash-read-key1"})
    assert ok.status_code == 200 and ok.json() == {"cables": []}
    # the page itself loads without a key (the key is typed into it)
    page = c.get("/")
    assert page.status_code == 200 and "js/app.js" in page.text


def _store_simulation(session, cable_id: int, mcap: bytes | None) -> int:
    from service.db import SimulationRow

    row = SimulationRow(cable_id=cable_id, params={}, result={"summary": {}}, mcap=mcap)
    session.add(row)
    session.commit()
    return row.id


def test_simulation_series_is_the_stored_field_log(client, cable, session):
    from datetime import UTC

    from service.mcap_io import field_log_bytes

    fs, n = 60.0, 2400  # 40 s: three 16-s windows of the field log, the last one short
    t = np.arange(n) / fs
    axes = {"y": 0.01 * np.sin(2 * np.pi * 1.47 * t), "z": 0.02 * np.cos(2 * np.pi * 2.9 * t)}
    axes["z"][1234] = 0.5  # a spike: thinning must keep it
    start = datetime(2024, 6, 1, 12, 0, tzinfo=UTC)
    mcap = field_log_bytes(CABLE, start, fs, axes, [(0.0, {"wind_speed_ms": 12.0})])
    sim_id = _store_simulation(session, cable["id"], mcap)

    url = f"/api/v1/cables/{CABLE}/simulations/{sim_id}/series"
    full = client.get(url, params={"max_points": 5000}).json()
    assert full["n_samples"] == n and not full["decimated"]
    assert set(full["series"]) == {"y", "z"}
    for a, v in axes.items():
        np.testing.assert_allclose(full["series"][a]["values"], v, rtol=0, atol=1e-15)
        np.testing.assert_allclose(full["series"][a]["t_s"], t, rtol=0, atol=1e-9)
    assert full["s_m"] == preset(PRESET).sensor_s_m
    assert [w["wind_speed_ms"] for w in full["wind"]] == [12.0] * len(full["wind"])

    thin = client.get(url, params={"max_points": 400}).json()
    assert thin["decimated"] and thin["n_samples"] == n
    for a, v in axes.items():
        vals = np.array(thin["series"][a]["values"])
        ts = np.array(thin["series"][a]["t_s"])
        assert len(vals) <= 400 + 2 * n // 200  # buckets of min and max, plus the tail
        assert vals.max() == v.max() and vals.min() == v.min()  # the envelope survives
        assert np.all(np.diff(ts) > 0)  # still in time order
        idx = np.rint(ts * fs).astype(int)
        np.testing.assert_array_equal(vals, v[idx])  # only real samples

    # what is wrong is named
    other = _store_simulation(session, cable["id"], None)
    r = client.get(f"/api/v1/cables/{CABLE}/simulations/{other}/series")
    assert r.status_code == 404 and "no stored MCAP" in r.json()["detail"]
    r = client.get(f"/api/v1/cables/{CABLE}/simulations/99999/series")
    assert r.status_code == 404 and "99999" in r.json()["detail"]
    client.post("/api/v1/cables", json={"name": "OTHER", "preset": PRESET})
    r = client.get(f"/api/v1/cables/OTHER/simulations/{sim_id}/series")
    assert r.status_code == 404 and "OTHER" in r.json()["detail"]
    r = client.get(url, params={"max_points": 5})
    assert r.status_code == 422 and "max_points" in r.json()["detail"]
