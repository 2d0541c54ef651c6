// A cable's monitoring page: state, records, averaged spectrum with identified and
// predicted peaks, trends (time, temperature, wind), calibration residuals.
import { api, asList, fmtDamping, fmtPM, fmtSig, fmtTime, jobId } from "../api.js";
import { errorBox, h, notAvailableBox, section } from "../dom.js";
import { PALETTE, barChart, xyPlot } from "../plot.js";
import { cableHeader, cablePath } from "./common.js";
import { jobsList, massText, methodText, modesTable } from "./overview.js";

const AXIS_COLOR = { x: "#8e44ad", y: "#2a9d57", z: "#1f6fb4" };
const PLANE_AXIS = { out: "z", in: "y" };

function seriesKey(s) {
  return `${s.axis ?? ""}${s.n}`;
}

function summaryPanel(s, ctx, name) {
  const c = s.cable ?? {};
  const ident = s.identification;
  return section(
    "Latest state",
    h(
      "div.grid2",
      h(
        "dl.kv",
        h("dt", "last record"),
        h("dd.last-record", s.records?.last_start ? fmtTime(s.records.last_start) : "no records", h("span.muted", ` · ${s.records?.count ?? 0} records`)),
        h("dt", "calibrated mass"),
        h("dd.mass", massText(s.calibration)),
        h("dt", "given mass"),
        h("dd", c.m_kg_per_m != null ? `${fmtSig(c.m_kg_per_m, 6)} kg/m` : "—"),
        h("dt", "geometry"),
        h("dd", `L = ${fmtSig(c.L_m, 5)} m, R = ${fmtSig(c.R_m, 5)} m, L0 = ${fmtSig(c.L0_m, 6)} m`),
        h("dt", "section"),
        h("dd", `E = ${fmtSig(c.E_pa, 4)} Pa, A = ${fmtSig(c.A_m2, 4)} m², D = ${fmtSig(c.D_m, 3)} m`),
        h("dt", "sensor"),
        h("dd", c.sensor?.s_m != null ? `${fmtSig(c.sensor.s_m, 3)} m from the lower anchorage` : "—"),
        h("dt", "open jobs"),
        h("dd.open-jobs", jobsList(s.open_jobs, ctx, name)),
        h("dt", "identification"),
        h("dd", ident ? [`#${ident.id} · ${fmtTime(ident.created_at)} · ${ident.records?.length ?? "?"} records · `, methodText(ident.method)] : "none yet"),
      ),
      ident ? modesTable(ident.modes) : h("div.empty", "No identification yet."),
    ),
  );
}

function recordsPicker(records, selected, onApply, onIdentify) {
  const boxes = [];
  const rows = records.map((r) => {
    const cb = h("input", { type: "checkbox", value: r.id, checked: selected.has(String(r.id)) });
    boxes.push(cb);
    const cond = r.conditions ?? {};
    return h(
      "tr",
      h("td", cb),
      h("td", `#${r.id}`),
      h("td", fmtTime(r.start)),
      h("td", r.sample_rate_hz != null ? `${fmtSig(r.sample_rate_hz, 4)} Hz` : ""),
      h("td", Array.isArray(r.axes) ? r.axes.join(",") : r.axes ? Object.keys(r.axes).join(",") : ""),
      h("td", cond.temperature_c != null ? `${fmtSig(cond.temperature_c, 3)} °C` : ""),
      h("td", cond.wind_speed_ms != null ? `${fmtSig(cond.wind_speed_ms, 3)} m/s` : ""),
    );
  });
  const chosen = () => boxes.filter((b) => b.checked).map((b) => b.value);
  return h(
    "div.records",
    h(
      "div.reclist",
      h("table", h("thead", h("tr", h("th", ""), h("th", "record"), h("th", "start"), h("th", "rate"), h("th", "axes"), h("th", "temperature (logged mean)"), h("th", "wind (logged mean)"))), h("tbody", rows)),
    ),
    h(
      "div.toolbar",
      h("button", { type: "button", onclick: () => boxes.forEach((b) => (b.checked = true)) }, "all"),
      h("button", { type: "button", onclick: () => boxes.forEach((b) => (b.checked = false)) }, "none"),
      h("button#show-spectrum", { type: "button", onclick: () => onApply(chosen()) }, "Show spectrum of selected"),
      h("button#identify", { type: "button", onclick: () => onIdentify(chosen()) }, "Identify selected"),
    ),
  );
}

function drawSpectrum(where, sp) {
  const f = sp.frequency_hz ?? [];
  const series = [];
  if (sp.psd_by_axis && typeof sp.psd_by_axis === "object") {
    for (const [ax, p] of Object.entries(sp.psd_by_axis)) {
      series.push({ label: `PSD ${ax}`, x: f, y: p, color: AXIS_COLOR[ax], hover: true });
    }
  } else {
    series.push({ label: `PSD (${(sp.axes ?? []).join("+")})`, x: f, y: sp.psd ?? [], color: "#333" });
  }
  const vlines = [];
  for (const m of sp.identified ?? []) {
    const std = m.frequency_std_hz;
    vlines.push({
      x: m.frequency_hz,
      band: Number.isFinite(std) ? [m.frequency_hz - std, m.frequency_hz + std] : null,
      color: "#d9622b",
      label: `${m.axis ?? ""}${m.n}`,
      labelRow: m.axis === "z" ? 1 : 0,
      cls: "identified",
    });
  }
  for (const m of sp.predicted ?? []) {
    vlines.push({ x: m.frequency_hz, color: m.plane === "in" ? "#2a9d57" : "#1f6fb4", dash: "4 3", cls: "predicted", label: null });
  }
  const fmax = f.length ? f[f.length - 1] : undefined;
  xyPlot(where, {
    id: "spectrum-plot",
    title: `Averaged spectrum of ${sp.records?.length ?? "?"} records (${sp.n_windows ?? "?"} windows of ${fmtSig(sp.window_s, 3)} s)`,
    xlabel: "frequency [Hz]",
    ylabel: "PSD [(m/s²)²/Hz]",
    ytype: "log",
    robustLog: true,
    width: 1100,
    height: 320,
    series,
    vlines: vlines.filter((v) => fmax === undefined || v.x <= fmax),
    vlinesInRange: false,
    legendExtra: [
      { label: "identified peak (band ± std)", color: "#d9622b" },
      { label: "model, out of plane (z)", color: "#1f6fb4", dash: true },
      { label: "model, in plane (y)", color: "#2a9d57", dash: true },
    ],
  });
  const model = sp.model ?? {};
  const pred = sp.predicted ?? [];
  const rows = (sp.identified ?? []).map((m) => {
    const plane = m.axis === "y" ? "in" : "out";
    const p = pred.find((q) => q.n === m.n && q.plane === plane);
    return h(
      "tr",
      h("td", `${m.axis ?? ""}${m.n}`),
      h("td.num", fmtPM(m.frequency_hz, m.frequency_std_hz, "Hz")),
      h("td.num", fmtDamping(m)),
      h("td.num", p ? `${fmtSig(p.frequency_hz, 5)} Hz` : "—"),
      h("td.num", p ? fmtPM(((m.frequency_hz - p.frequency_hz) / p.frequency_hz) * 100, (m.frequency_std_hz / p.frequency_hz) * 100, "%") : "—"),
    );
  });
  where.appendChild(
    h(
      "div.grid2",
      h(
        "table#spectrum-peaks",
        h("thead", h("tr", h("th", "peak"), h("th.num", "identified f"), h("th.num", "damping ζ"), h("th.num", "model f"), h("th.num", "difference"))),
        h("tbody", rows),
      ),
      h("p.muted", `Model peaks: ${model.source ?? "model"} cable, m = ${fmtSig(model.m_kg_per_m, 5)} kg/m${model.note ? `; ${model.note}` : ""}. The model's numbers are predictions (no measurement uncertainty); the difference column is identified minus model.`),
    ),
  );
}

function drawTrends(where, tr, state, rerender, predicted = []) {
  const series = tr.series ?? [];
  if (!series.length) {
    where.appendChild(h("div.empty", "No identification results stored yet: trends appear once records are identified."));
    return;
  }
  series.sort((a, b) => (a.axis ?? "").localeCompare(b.axis ?? "") || a.n - b.n);
  const key = state.mode && series.some((s) => seriesKey(s) === state.mode) ? state.mode : seriesKey(series[0]);
  const s = series.find((x) => seriesKey(x) === key);
  where.appendChild(
    h(
      "div.toolbar.modes",
      h("span", "mode: "),
      series.map((x) =>
        h("button", { type: "button", class: seriesKey(x) === key ? "on" : null, "data-mode": seriesKey(x), onclick: () => rerender(seriesKey(x)) }, `${x.axis ?? ""}${x.n}`),
      ),
      h("span.muted", ` ${tr.count ?? s.time.length} identifications`),
    ),
  );
  const t = s.time.map((v) => (typeof v === "number" ? v : Date.parse(v)));
  const zeta = s.damping_ratio.map((v) => (v == null ? null : v * 100));
  const zstd = (s.damping_std ?? []).map((v) => (v == null ? null : v * 100));
  const ub = (s.damping_upper_bound ?? []).map((v, i) => (s.damping_ratio[i] == null && v != null ? v * 100 : null));
  const nUnres = s.damping_ratio.filter((v) => v == null).length;
  const color = AXIS_COLOR[s.axis] ?? PALETTE[0];
  const label = `${s.axis ?? ""}${s.n}`;
  const fSeries = (x) => [{ label: `f ${label}`, x, y: s.frequency_hz, yerr: s.frequency_std_hz, mode: "points", color }];
  const plane = s.axis === "y" ? "in" : "out";
  const model = predicted.find((p) => p.n === s.n && p.plane === plane);
  const hlines = model ? [{ y: model.frequency_hz, label: `model ${fmtSig(model.frequency_hz, 5)} Hz`, color: "#666" }] : [];
  const zSeries = (x) => [
    { label: `ζ ${label}`, x, y: zeta, yerr: zstd, mode: "points", color },
    ...(ub.some((v) => v != null) ? [{ label: "upper bound (not resolvable)", x, y: ub, mode: "points", color: "#bbbbbb" }] : []),
  ];
  const hintF = (x, xfmt) => (si, i) => `${fmtTime(s.time[i])}\n${xfmt(x[i])}\nf = ${fmtPM(s.frequency_hz[i], s.frequency_std_hz?.[i], "Hz")}`;
  const hintZ = (x, xfmt) => (si, i) => `${fmtTime(s.time[i])}\n${xfmt(x[i])}\nζ = ${fmtDamping({ damping_ratio: s.damping_ratio[i], damping_std: s.damping_std?.[i], resolvable: s.damping_ratio[i] != null, damping_upper_bound: s.damping_upper_bound?.[i] })}`;
  const fmtT = (v) => fmtTime(new Date(v).toISOString());
  const fmtC = (v) => (v == null ? "temperature not logged" : `${fmtSig(v, 3)} °C`);
  const fmtW = (v) => (v == null ? "wind not logged" : `${fmtSig(v, 3)} m/s`);
  const grid = h("div.grid3#trends");
  where.appendChild(grid);
  const W = 460;
  const H = 230;
  xyPlot(grid, { id: "trend-f-time", hlines, title: `frequency ${label} over time`, xtype: "time", xlabel: "time (UTC)", ylabel: "f [Hz]", width: W, height: H, series: fSeries(t), hint: hintF(t, fmtT) });
  xyPlot(grid, { id: "trend-f-temp", hlines, title: `frequency ${label} against temperature`, xlabel: "temperature [°C]", ylabel: "f [Hz]", width: W, height: H, series: fSeries(s.temperature_c), hint: hintF(s.temperature_c, fmtC), emptyText: "no temperature in the records' conditions" });
  xyPlot(grid, { id: "trend-f-wind", hlines, title: `frequency ${label} against wind speed`, xlabel: "wind speed [m/s]", ylabel: "f [Hz]", width: W, height: H, series: fSeries(s.wind_speed_ms), hint: hintF(s.wind_speed_ms, fmtW), emptyText: "no wind speed in the records' conditions" });
  const zt = nUnres ? ` (${nUnres} unresolved)` : "";
  xyPlot(grid, { id: "trend-z-time", title: `damping ${label} over time${zt}`, xtype: "time", xlabel: "time (UTC)", ylabel: "ζ [%]", width: W, height: H, series: zSeries(t), hint: hintZ(t, fmtT), includeZeroY: true, emptyText: "damping not resolvable in any record" });
  xyPlot(grid, { id: "trend-z-temp", title: `damping ${label} against temperature`, xlabel: "temperature [°C]", ylabel: "ζ [%]", width: W, height: H, series: zSeries(s.temperature_c), hint: hintZ(s.temperature_c, fmtC), includeZeroY: true, emptyText: "no damping or no temperature" });
  xyPlot(grid, { id: "trend-z-wind", title: `damping ${label} against wind speed`, xlabel: "wind speed [m/s]", ylabel: "ζ [%]", width: W, height: H, series: zSeries(s.wind_speed_ms), hint: hintZ(s.wind_speed_ms, fmtW), includeZeroY: true, emptyText: "no damping or no wind speed" });
}

function drawCalibration(where, cal) {
  if (!cal) {
    where.appendChild(h("div.empty", "Not calibrated yet."));
    return;
  }
  const modes = [...(cal.modes ?? [])].sort((a, b) => (a.plane ?? "").localeCompare(b.plane ?? "") || a.n - b.n);
  const items = modes.map((m) => {
    const pct = m.residual_pct ?? ((m.measured_hz - m.model_hz) / m.model_hz) * 100;
    const err = m.measured_std_hz != null && m.model_hz ? (m.measured_std_hz / m.model_hz) * 100 : null;
    return { label: `${PLANE_AXIS[m.plane] ?? m.plane ?? ""}${m.n} (${m.plane ?? "?"})`, values: [pct], errors: [err] };
  });
  const plotBox = h("div");
  where.appendChild(
    h(
      "div.grid2",
      h(
        "div",
        h("p", "Calibrated mass: ", h("strong.mass", massText(cal)), cal.tension_at_nominal_mass_n != null ? h("span.muted", ` · tension at the given mass ${fmtSig(cal.tension_at_nominal_mass_n / 1e6, 4)} MN`) : null),
        h(
          "table#calibration-modes",
          h("thead", h("tr", h("th", "mode"), h("th.num", "measured"), h("th.num", "model"), h("th.num", "residual"))),
          h(
            "tbody",
            modes.map((m) =>
              h("tr", h("td", `${m.n} ${m.plane ?? ""}`), h("td.num", fmtPM(m.measured_hz, m.measured_std_hz, "Hz")), h("td.num", `${fmtSig(m.model_hz, 6)} Hz`), h("td.num", m.measured_std_hz != null && m.model_hz ? fmtPM(m.residual_pct, (m.measured_std_hz / m.model_hz) * 100, "%") : `${fmtSig(m.residual_pct, 2)} %`)),
            ),
          ),
        ),
        h("p.muted", "Residual = (measured − model)/model with the calibrated mass; bars: ± the measured frequency's std in %."),
      ),
      plotBox,
    ),
  );
  barChart(plotBox, { id: "calibration-plot", title: "Calibration residual per mode", items, unit: "residual [%]", fmt: (v) => fmtSig(v, 2), suffix: " %" });
}

/** A promise that never rejects: {ok, value} or {ok: false, err}. */
function settle(promise) {
  return promise.then((value) => ({ ok: true, value }), (err) => ({ ok: false, err }));
}

function showFailure(where, err, what) {
  if (err.notAvailable) where.appendChild(notAvailableBox(what));
  else where.appendChild(errorBox(err, what));
}

export async function renderCable(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "monitoring"));
  // everything that does not depend on another answer is asked at once
  const asked = query.get("records")?.split(",").filter(Boolean) ?? [];
  const pSummary = settle(api(cablePath(name, "summary"), { query: { records: 200 } }));
  const pTrends = settle(api(cablePath(name, "trends")));
  let pSpectrum = settle(api(cablePath(name, "spectrum"), { query: { records: asked } }));

  const sum = await pSummary;
  if (!ctx.current(token)) return;
  let s;
  if (sum.ok) {
    s = sum.value;
  } else if (sum.err.notAvailable) {
    main.appendChild(notAvailableBox("Cable summary (GET …/summary)"));
    s = { name, cable: await api(cablePath(name)) };
  } else {
    throw sum.err;
  }
  main.appendChild(summaryPanel(s, ctx, name));
  const specPanel = section("Averaged spectrum of selected records");
  const trendPanel = section("Frequency and damping trends");
  const calPanel = section("Calibration residual per mode");
  main.append(specPanel, trendPanel, calPanel);

  // records and spectrum
  // the newest records come with the summary; an older server: ask the records route
  const total = s.records?.count ?? 0;
  const recAns = Array.isArray(s.records?.latest)
    ? { ok: true, value: s.records.latest }
    : await settle(api(`${cablePath(name, "records")}?limit=200&offset=${Math.max(0, total - 200)}`));
  if (!ctx.current(token)) return;
  if (!recAns.ok) showFailure(specPanel, recAns.err, "Records");
  const records = recAns.ok ? [...asList(recAns.value, "records")].sort((a, b) => String(b.start).localeCompare(String(a.start))) : [];
  let selected = asked;
  if (!selected.length) {
    selected = (s.identification?.records ?? []).map(String);
    if (!selected.length && records.length) {
      // no identification to take them from: the latest records
      selected = records.slice(0, 8).map((r) => String(r.id));
      pSpectrum = settle(api(cablePath(name, "spectrum"), { query: { records: selected } }));
    }
  }
  const specArea = h("div#spectrum");
  const actionStatus = h("div.status");
  const identify = async (ids) => {
    actionStatus.replaceChildren(h("div.muted", `identifying ${ids.length ? `${ids.length} records` : "all records"}…`));
    try {
      const ans = await api(cablePath(name, "identification"), { method: "POST", body: ids.length ? { record_ids: ids.map(Number) } : {} });
      const jid = jobId(ans);
      if (jid !== undefined) {
        ctx.trackJob(jid, { label: "identification", cable: name, onDone: () => ctx.current(token) && ctx.navigate(location.hash) });
        actionStatus.appendChild(h("div.muted", `identification running as job #${jid}`));
      } else {
        ctx.navigate(`#/cable/${encodeURIComponent(name)}?records=${ids.join(",")}`);
      }
    } catch (err) {
      actionStatus.replaceChildren(errorBox(err, "Identification refused"));
    }
  };
  if (records.length) {
    specPanel.appendChild(
      recordsPicker(records, new Set(selected), (ids) => ctx.navigate(`#/cable/${encodeURIComponent(name)}?records=${ids.join(",")}`), identify),
    );
  } else if (recAns.ok) {
    specPanel.appendChild(h("div.empty", "No records stored for this cable."));
  }
  specPanel.append(actionStatus, specArea);
  let predicted = [];
  if (selected.length) {
    const sp = await pSpectrum;
    if (!ctx.current(token)) return;
    if (sp.ok) {
      drawSpectrum(specArea, sp.value);
      predicted = sp.value.predicted ?? [];
    } else {
      showFailure(specArea, sp.err, "Spectrum");
    }
  }

  // trends
  const tr = await pTrends;
  if (!ctx.current(token)) return;
  if (!tr.ok) {
    showFailure(trendPanel, tr.err, "Trends");
  } else {
    const area = h("div");
    trendPanel.appendChild(area);
    const state = { mode: query.get("mode") };
    const redraw = (mode) => {
      state.mode = mode;
      area.replaceChildren();
      drawTrends(area, tr.value, state, redraw, predicted);
    };
    redraw(state.mode);
  }

  // calibration
  const calStatus = h("div.status");
  calPanel.appendChild(
    h(
      "div.toolbar",
      h(
        "button#calibrate",
        {
          type: "button",
          onclick: async () => {
            calStatus.replaceChildren(h("div.muted", "calibrating…"));
            try {
              const body = s.identification?.id != null ? { identification_id: s.identification.id } : {};
              const ans = await api(cablePath(name, "calibration"), { method: "POST", body });
              const jid = jobId(ans);
              if (jid !== undefined) ctx.trackJob(jid, { label: "calibration", cable: name, onDone: () => ctx.navigate(location.hash) });
              else ctx.navigate(location.hash);
            } catch (err) {
              calStatus.replaceChildren(errorBox(err, "Calibration refused"));
            }
          },
        },
        s.identification ? `Calibrate mass from identification #${s.identification.id}` : "Calibrate mass from all records (identified first)",
      ),
    ),
    calStatus,
  );
  drawCalibration(calPanel, s.calibration);
}
