"""The dashboard end to end: a real service, demo data through the API, headless chromium.

Each view is checked against the API's own answer: the number of points,
vertices, bars and cells drawn equals the number of values the API gave.
Screenshots of every view go to test-artifacts/screenshots/.
"""

from __future__ import annotations

import importlib.util
import math
import re
import time

import pytest

from tests.browser.demo import CABLE, get, load_demo
from tests.browser.helpers import screenshot, start_server, stop_server, wait_rendered

pytestmark = pytest.mark.browser

COUNT_POINTS = """(sel) => {
  const p = document.querySelector(sel);
  if (!p) return -1;
  return (p.getAttribute('d').match(/h0/g) || []).length;
}"""
COUNT_VERTICES = """(sel) => {
  const p = document.querySelector(sel);
  if (!p) return -1;
  const d = p.getAttribute('d');
  return d === 'M0 0' ? 0 : (d.match(/[ML]/g) || []).length;
}"""


def finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def both(a, b) -> int:
    return sum(1 for x, y in zip(a, b, strict=True) if finite(x) and finite(y))


def test_overview_lists_cables_with_latest_state(page, server, demo, api):
    ov = get(api, "/api/v1/overview")
    (s,) = [c for c in ov["cables"] if c["name"] == CABLE]
    page.goto(server.url + "/")
    wait_rendered(page)
    card = page.locator(f'article.card[data-cable="{CABLE}"]')
    assert card.count() == 1
    modes = s["identification"]["modes"]
    rows = card.locator("table.modes-table tbody tr")
    assert rows.count() == len(modes) > 0
    for i in range(rows.count()):
        cells = rows.nth(i).locator("td")
        assert "±" in cells.nth(2).inner_text()  # frequency with its std
        damping = cells.nth(3).inner_text()
        assert "±" in damping or "not resolvable" in damping
    assert (
        s["records"]["last_start"][:16].replace("T", " ")
        in card.locator(".last-record").inner_text()
    )
    mass = card.locator(".mass").inner_text()
    assert "±" in mass and "kg/m" in mass
    screenshot(page, "01-overview")


def test_cable_view_spectrum_trends_and_calibration(page, server, demo, api):
    sp = get(api, f"/api/v1/cables/{CABLE}/spectrum")
    tr = get(api, f"/api/v1/cables/{CABLE}/trends")
    summ = get(api, f"/api/v1/cables/{CABLE}/summary")
    page.goto(f"{server.url}/#/cable/{CABLE}")
    wait_rendered(page)
    page.wait_for_selector("#spectrum-plot svg")

    # the averaged spectrum: one vertex per positive PSD value, one marker per peak
    n_psd = sum(
        1
        for f, p in zip(sp["frequency_hz"], sp["psd"], strict=True)
        if finite(f) and finite(p) and p > 0
    )
    assert page.evaluate(COUNT_VERTICES, "#spectrum-plot path.line") == n_psd > 100
    f_top = max(sp["frequency_hz"])
    n_ident = sum(1 for m in sp["identified"] if m["frequency_hz"] <= f_top)
    assert page.locator("#spectrum-plot g.vline.identified").count() == n_ident > 0
    assert page.locator("#spectrum-plot g.vline.predicted").count() == len(sp["predicted"]) > 0
    assert page.locator("#spectrum-peaks tbody tr").count() == len(sp["identified"])
    assert sp["model"]["source"] == "calibrated"

    # trends: the first series, then another one chosen with the mode buttons
    series = sorted(tr["series"], key=lambda s: (s["axis"], s["n"]))
    assert tr["count"] == len(demo.identification_ids)

    def check(s):
        label = f"{s['axis']}{s['n']}"
        assert page.locator(f'.modes button.on[data-mode="{label}"]').count() == 1
        n_f = sum(1 for v in s["frequency_hz"] if finite(v))
        n_z = sum(1 for v in s["damping_ratio"] if finite(v))
        assert page.evaluate(COUNT_POINTS, "#trend-f-time path.pts") == n_f
        assert page.evaluate(COUNT_POINTS, "#trend-f-temp path.pts") == both(
            s["frequency_hz"], s["temperature_c"]
        )
        assert page.evaluate(COUNT_POINTS, "#trend-f-wind path.pts") == both(
            s["frequency_hz"], s["wind_speed_ms"]
        )
        if n_z:
            assert page.evaluate(COUNT_POINTS, "#trend-z-time path.pts") == n_z
            assert page.evaluate(COUNT_POINTS, "#trend-z-wind path.pts") == both(
                s["damping_ratio"], s["wind_speed_ms"]
            )
        n_err = sum(
            1
            for v, e in zip(s["frequency_hz"], s["frequency_std_hz"], strict=True)
            if finite(v) and finite(e) and e > 0
        )
        d = page.get_attribute("#trend-f-time path.err", "d") or ""
        assert d.count("M") == n_err

    check(series[0])
    richest = max(series, key=lambda s: sum(1 for v in s["damping_ratio"] if finite(v)))
    page.click(f'.modes button[data-mode="{richest["axis"]}{richest["n"]}"]')
    check(richest)

    # calibration: one bar per calibrated mode, the mass with its std
    cal = summ["calibration"]
    assert page.locator("#calibration-plot rect.bar").count() == len(cal["modes"]) > 0
    assert page.locator("#calibration-modes tbody tr").count() == len(cal["modes"])
    assert "±" in page.locator("strong.mass").inner_text()
    screenshot(page, "02-cable-monitoring")


def test_spectrum_of_selected_records(page, server, demo, api):
    chosen = [*demo.record_ids[0], demo.record_ids[1][0]]
    sp = get(api, f"/api/v1/cables/{CABLE}/spectrum", {"records": ",".join(map(str, chosen))})
    page.goto(f"{server.url}/#/cable/{CABLE}")
    wait_rendered(page)
    page.click(".records button:has-text('none')")
    for rid in chosen:
        page.check(f'.records input[value="{rid}"]')
    page.click("#show-spectrum")
    page.wait_for_function("location.hash.includes('records=')")
    shown = page.evaluate("new URLSearchParams(location.hash.split('?')[1]).get('records')")
    assert sorted(map(int, shown.split(","))) == sorted(chosen)
    wait_rendered(page)
    page.wait_for_selector("#spectrum-plot svg")
    title = page.locator("#spectrum-plot svg text.title").text_content()
    assert f"of {len(chosen)} records" in title
    n_psd = sum(1 for p in sp["psd"] if finite(p) and p > 0)
    assert page.evaluate(COUNT_VERTICES, "#spectrum-plot path.line") == n_psd
    assert page.locator("#spectrum-peaks tbody tr").count() == len(sp["identified"])


def test_api_errors_are_shown_in_words(page, server, demo):
    page.goto(f"{server.url}/#/cable/NO-SUCH-CABLE")
    wait_rendered(page)
    err = page.locator("#main .error").first.inner_text()
    assert "not found" in err and "NO-SUCH-CABLE" in err and "not registered" in err
    screenshot(page, "05-error-unknown-cable")
    page.goto(f"{server.url}/#/cable/{CABLE}?records=1,abc")
    wait_rendered(page)
    err = page.locator("#spectrum .error").inner_text()
    assert "records" in err and "'abc' is not a record id" in err
    page.goto(f"{server.url}/#/cable/{CABLE}?records=999999")
    wait_rendered(page)
    assert "999999" in page.locator("#spectrum .error").inner_text()


def test_api_key_entry(browser, tmp_path):
    key = "dash-test-read-key"
    srv = start_server(tmp_path, {"SHM_API_KEYS": f"{key}:read"})
    ctx = browser.new_context()
    pg = ctx.new_page()
    try:
        pg.goto(srv.url + "/")
        wait_rendered(pg)
        err = pg.locator("#main .error").inner_text()
        assert "API key required" in err
        pg.fill("#apikey", "wrong-key-123456")
        pg.click("#keyform button")
        wait_rendered(pg)
        pg.wait_for_selector("#main .error")
        assert "unknown API key" in pg.locator("#main .error").inner_text()
        pg.fill("#apikey", key)
        pg.click("#keyform button")
        pg.wait_for_selector("#main .panel.empty")
        assert "No cables registered" in pg.locator("#main").inner_text()
        assert pg.evaluate("localStorage.getItem('shm.apiKey')") == key
        pg.reload()
        wait_rendered(pg)
        assert pg.locator("#main .error").count() == 0
        screenshot(pg, "06-api-key")
    finally:
        ctx.close()
        stop_server(srv)


def test_unknown_page_is_said(page, server):
    page.goto(f"{server.url}/#/nowhere")
    wait_rendered(page)
    assert re.search(r"No such page", page.locator("#main").inner_text())


def _follow_job(page, timeout_s: float = 120.0) -> tuple[list[float], str]:
    """Progress values the jobs tray showed for the newest job, until it ended."""
    row = page.locator("#jobs .job").last
    row.wait_for()
    seen: list[float] = []
    deadline = time.monotonic() + timeout_s
    state = ""
    while time.monotonic() < deadline:
        # both attributes in one read: the tray sets them together, and two reads
        # could see the progress of one poll and the state of the next
        p, state = row.evaluate("e => [e.dataset.progress ?? null, e.dataset.state ?? '']")
        if p is not None and (not seen or float(p) != seen[-1]):
            seen.append(float(p))
        if state in ("succeeded", "failed", "interrupted"):
            break
        page.wait_for_timeout(50)
    return seen, state


def test_wind_simulation_job_progress_envelope_and_series(page, server, demo, api):
    page.goto(f"{server.url}/#/cable/{CABLE}/wind")
    wait_rendered(page)
    # bad input is refused at the edge and said in words, nothing queued
    page.fill("#sim-scenario", "hurricane,U=-3")
    page.click("form.newjob button[type=submit]")
    err = page.locator("form.newjob .error")
    err.wait_for()
    assert "scenario" in err.inner_text()
    assert page.locator("#jobs .job").count() == 0
    # a real one: live progress in the jobs tray, then the result is shown
    page.fill("#sim-scenario", "fluctuating,U=12,TI=0.15,dir=90")
    page.fill("#sim-duration", "60")  # a few seconds of work: several progress reports
    page.click("form.newjob button[type=submit]")
    seen, state = _follow_job(page)
    assert state == "succeeded", seen
    assert seen[-1] == 1.0
    assert any(0.0 < p < 1.0 for p in seen), f"no intermediate progress shown: {seen}"
    assert seen == sorted(seen)
    page.wait_for_function("location.hash.includes('id=')")
    wait_rendered(page)
    page.wait_for_selector("#timeseries-plot svg")
    (sim,) = get(api, f"/api/v1/cables/{CABLE}/simulations")
    sm = sim["summary"]
    for k, axis in enumerate("xyz"):
        sel = f"#envelope-plot g.series:nth-of-type({k + 1}) path.line"
        assert page.evaluate(COUNT_VERTICES, sel) == len(sm["max_displacement_by_node_m"][axis])
    ts = get(api, f"/api/v1/cables/{CABLE}/simulations/{sim['id']}/series")
    assert ts["n_samples"] == sm["samples"]
    for k, axis in enumerate(sorted(ts["series"])):
        sel = f"#timeseries-plot g.series:nth-of-type({k + 1}) path.line"
        n = sum(1 for v in ts["series"][axis]["values"] if finite(v))
        assert page.evaluate(COUNT_VERTICES, sel) == n > 1000
    href = page.get_attribute("#mcap-link", "href")
    assert href == sim["mcap_href"]
    mcap = api.get(href)
    assert mcap.status_code == 200 and mcap.content[:5] == b"\x89MCAP"
    screenshot(page, "04-wind-scenario")


def test_damper_study_maps_ranking_and_recommendation(page, server, demo, api):
    page.goto(f"{server.url}/#/cable/{CABLE}/damper")
    wait_rendered(page)
    page.fill("#study-duration", "20")
    page.select_option("#study-td", "none")
    page.click("form.newjob button[type=submit]")
    _seen, state = _follow_job(page, 300)
    assert state == "succeeded"
    page.wait_for_function("location.hash.includes('id=')")
    wait_rendered(page)
    page.wait_for_selector("#map-score svg")
    (study,) = get(api, f"/api/v1/cables/{CABLE}/damper-studies")
    configs = study["configurations"]
    n = sum(1 for c in configs if finite(c["max_displacement_m"]))
    assert page.locator("#map-all rect.cell").count() == n == len(configs)
    outside = sum(1 for c in configs if not c["within_limit"])
    assert page.locator("#map-feasible rect.cell.dim").count() == outside > 0
    assert page.locator("#map-score rect.cell").count() == len(configs)
    assert page.locator("#ranking rect.bar").count() == min(12, len(configs))
    rec = study["recommendation"]
    card = page.locator("#recommendation .card").first
    assert card.get_attribute("data-node") == str(rec["upper_node"])
    assert card.get_attribute("data-point") == str(rec["lower_point"])
    # the map cell of the recommendation is the one outlined in Fig. 14
    assert page.locator("#map-score rect.mark").count() == 1
    screenshot(page, "03-damper-study")


def test_diagnosis_view(page, server, demo, api):
    page.goto(f"{server.url}/#/cable/{CABLE}/diagnosis")
    wait_rendered(page)
    if importlib.util.find_spec("service.api.routes.diagnosis") is None:
        # this build has no diagnosis routes: the view says so, in words
        box = page.locator(".notavail")
        assert "not available from this server" in box.inner_text()
        screenshot(page, "07-diagnosis-not-available")
        return
    page.click("form.newjob button[type=submit]")  # small: answered at once, no job
    page.wait_for_function("location.hash.includes('id=')", timeout=300_000)
    wait_rendered(page)
    page.wait_for_selector("#verdict")
    (diag,) = get(api, f"/api/v1/cables/{CABLE}/diagnosis")
    n_eff = len(diag["effects"])
    assert page.locator("table.effects tbody tr").count() == n_eff
    # the std's systematic part (temperature_tension's α) is shown where there is one
    for i, e in enumerate(diag["effects"]):
        sy = [v for v in (e.get("parameter_std_systematic") or {}).values() if finite(v) and v > 0]
        cell = page.locator("table.effects tbody tr").nth(i).locator("td").nth(2).inner_text()
        assert ("systematic" in cell) == bool(sy), (e["effect"], cell)
    assert any(
        finite(v) and v > 0
        for e in diag["effects"]
        for v in (e.get("parameter_std_systematic") or {}).values()
    )
    bars = sum(
        1
        for e in diag["effects"]
        for k in ("holdout_gap_before", "holdout_gap_after")
        if finite(e[k])
    )
    assert page.locator("#effects-plot rect.bar").count() == bars
    n_where = sum(
        1 for w in diag["where"] if w["quantity"] == "frequency" and finite(w["residual_pct"])
    )
    assert page.locator("#where-frequency rect.bar").count() == n_where
    assert page.get_attribute("#verdict", "data-effect") == diag["verdict"]["effect"]
    screenshot(page, "07-diagnosis")


def test_identify_selected_records_from_the_page(page, server, demo, api):
    before = get(api, f"/api/v1/cables/{CABLE}/trends")["count"]
    chosen = demo.record_ids[2][:2]
    page.goto(f"{server.url}/#/cable/{CABLE}")
    wait_rendered(page)
    page.click(".records button:has-text('none')")
    for rid in chosen:
        page.check(f'.records input[value="{rid}"]')
    page.click("#identify")
    page.wait_for_function("location.hash.includes('records=')")
    wait_rendered(page)
    page.wait_for_selector("#spectrum-plot svg")
    newest = max(get(api, f"/api/v1/cables/{CABLE}/identification"), key=lambda d: d["id"])
    assert sorted(newest["records"]) == sorted(chosen)
    sp = get(api, f"/api/v1/cables/{CABLE}/spectrum", {"records": ",".join(map(str, chosen))})
    assert sp["source"] == {"identification_id": newest["id"]}
    assert page.locator("#spectrum-peaks tbody tr").count() == len(newest["modes"])
    assert get(api, f"/api/v1/cables/{CABLE}/trends")["count"] == before + 1
    checked = page.eval_on_selector_all(".records input:checked", "els => els.map(e => +e.value)")
    assert sorted(checked) == sorted(chosen)


@pytest.mark.parametrize(
    ("v", "s", "unit", "scale", "text"),
    [
        (1.43752, 0.00213, "Hz", 1, "1.4375 ± 0.0021 Hz"),
        (0.0078, 0.001, "%", 100, "0.78 ± 0.10 %"),
        (36.0004, 0.0751, "kg/m", 1, "36.000 ± 0.075 kg/m"),
        (154025.0, 217777.0, "", 1, "150000 ± 220000"),
        (1.202e-5, 4.2e-7, "", 1, "(1.202 ± 0.042)e-5"),
        (2.7e6, 1.2e4, "N", 1, "(2.700 ± 0.012)e6 N"),
        (1.5, None, "Hz", 1, "1.5000 Hz (uncertainty not given)"),
    ],
)
def test_numbers_carry_their_uncertainty(page, server, v, s, unit, scale, text):
    page.goto(server.url + "/")
    got = page.evaluate(
        "async ([v, s, unit, scale]) => (await import('/js/api.js')).fmtPM(v, s, unit, {scale})",
        [v, s, unit, scale],
    )
    assert got == text


def test_damping_not_resolvable_is_said(page, server):
    page.goto(server.url + "/")
    fmt = "async (m) => (await import('/js/api.js')).fmtDamping(m)"
    m = {"damping_ratio": None, "resolvable": False, "damping_upper_bound": 0.0123}
    assert page.evaluate(fmt, m) == "not resolvable (ζ < 1.2 %)"
    assert page.evaluate(fmt, {"damping_ratio": None, "resolvable": False}) == "not resolvable"
    m = {"damping_ratio": 0.0052, "damping_std": 0.0011, "resolvable": True}
    assert page.evaluate(fmt, m) == "0.52 ± 0.11 %"


def test_a_cable_with_records_only_then_calibrated_from_the_page(page, server, demo, api):
    """What `shm demo` leaves: records, no identification. The page still shows the
    spectrum (of the newest records, identified for the view), says there are no trends,
    and calibrates from all records when asked."""
    bare = load_demo(api, days=1, windows_per_day=4, identify=False, calibrate=False, cable="BARE")
    page.goto(f"{server.url}/#/cable/BARE")
    wait_rendered(page)
    page.wait_for_selector("#spectrum-plot svg")
    sp = get(
        api, "/api/v1/cables/BARE/spectrum", {"records": ",".join(map(str, bare.record_ids[0]))}
    )
    assert sp["source"] == {"identified_now": True}
    assert "of 4 records" in page.locator("#spectrum-plot svg text.title").text_content()
    assert page.locator("#spectrum-peaks tbody tr").count() == len(sp["identified"])
    assert "No identification results stored yet" in page.locator("#main").inner_text()
    assert get(api, "/api/v1/cables/BARE/identification") == []
    page.click("#calibrate")
    page.wait_for_selector("#calibration-plot rect.bar", timeout=120_000)
    summ = get(api, "/api/v1/cables/BARE/summary")
    cal = summ["calibration"]
    assert page.locator("#calibration-plot rect.bar").count() == len(cal["modes"]) > 0
    assert summ["identification"] is not None  # identified first, and kept
    assert "±" in page.locator("strong.mass").inner_text()
    screenshot(page, "08-records-only-then-calibrated")


def test_every_view_of_an_empty_cable_says_so(page, server, api):
    """A cable with nothing stored: every view renders its empty state (no JS error)."""
    r = api.post("/api/v1/cables", json={"name": "EMPTY", "preset": "papaloapan-sh7-c12"})
    assert r.status_code in (201, 409), r.text
    expect = {
        "": [
            "No records stored for this cable.",
            "No identification results stored yet",
            "Not calibrated yet.",
        ],
        "/damper": ["No damper study stored for EMPTY yet"],
        "/diagnosis": ["No diagnosis stored for EMPTY yet"],
        "/wind": ["No wind simulation stored for EMPTY yet"],
    }
    for view, texts in expect.items():
        page.goto(f"{server.url}/#/cable/EMPTY{view}")
        wait_rendered(page)
        body = page.locator("#main").inner_text()
        for t in texts:
            assert t in body, (view, t)
        assert page.locator("#main .error").count() == 0, view
