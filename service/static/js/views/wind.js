// Wind scenario: a simulation's displacement envelope along the cable, its time
// series, and the link to its MCAP file.
import { api, fmtSig } from "../api.js";
import { errorBox, h, notAvailableBox, section } from "../dom.js";
import { xyPlot } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

const COMP = { x: "#8e44ad", y: "#2a9d57", z: "#1f6fb4" };

function describe(obj) {
  if (obj == null) return "—";
  if (typeof obj !== "object") return String(obj);
  return Object.entries(obj)
    .filter(([, v]) => v !== null && v !== undefined && typeof v !== "object")
    .map(([k, v]) => `${k} = ${typeof v === "number" ? fmtSig(v, 4) : v}`)
    .join(", ");
}

/** The envelope along the cable: max |u| per node and axis (the job's summary). */
function drawEnvelope(where, sm) {
  const p = sm.p_m ?? [];
  const by = sm.max_displacement_by_node_m ?? {};
  const series = ["x", "y", "z"].filter((a) => Array.isArray(by[a])).map((a) => ({ label: `max |u${a}|`, x: p, y: by[a], color: COMP[a] }));
  xyPlot(where, {
    id: "envelope-plot",
    title: "Envelope: max displacement from the static state",
    xlabel: "unstretched distance from the lower anchorage p [m]",
    ylabel: "max |displacement| [m]",
    width: 560,
    height: 280,
    series,
    includeZeroY: true,
    emptyText: "the simulation did not store an envelope",
  });
}

function drawSeries(where, ts) {
  const series = Object.entries(ts.series ?? {}).map(([a, s]) => ({ label: `a${a}`, x: s.t_s, y: s.values, color: COMP[a], hover: false }));
  xyPlot(where, {
    id: "timeseries-plot",
    title: `${ts.quantity} (s = ${fmtSig(ts.s_m, 3)} m), ${ts.n_samples} samples at ${fmtSig(ts.sample_rate_hz, 4)} Hz${ts.decimated ? " — thinned for display (min/max per bucket)" : ""}`,
    xlabel: "time from the start [s]",
    ylabel: `acceleration [${ts.unit}]`,
    width: 560,
    height: 280,
    series,
  });
  const wind = (ts.wind ?? []).filter((w) => w.wind_speed_ms != null);
  if (wind.length > 1) {
    xyPlot(where, {
      id: "wind-plot",
      title: "mean wind speed per window of the field log",
      xlabel: "time from the start [s]",
      ylabel: "U [m/s]",
      width: 560,
      height: 200,
      series: [{ label: "U", x: wind.map((w) => w.t_s + w.duration_s / 2), y: wind.map((w) => w.wind_speed_ms), mode: "points", color: "#555" }],
    });
  }
}

export function drawSimulation(panel, item, name) {
  const r = item.result ?? item;
  const sm = r.summary;
  if (!sm) {
    panel.appendChild(h("div.panel.empty", `Simulation #${item.id}: ${item.state ?? "no"} result${item.error ? ` — ${item.error}` : ""}.`));
    return Promise.resolve();
  }
  const mcap = item.mcap_href ?? r.mcap_href;
  const lower = sm.anchorages?.lower;
  const upper = sm.anchorages?.upper;
  panel.appendChild(
    section(
      "Scenario and response (simulated: model outputs for the scenario, no measurement uncertainty)",
      h(
        "dl.kv",
        h("dt", "scenario"),
        h("dd", describe(r.scenario)),
        h("dt", "model"),
        h("dd", `${r.nodes ?? "?"} nodes, ${r.integrator ? `${r.integrator.method}, dt = ${fmtSig(r.integrator.dt_s, 3)} s` : ""}${r.dampers?.length ? `, dampers: ${r.dampers.map((d) => `s = ${fmtSig(d.s_m, 3)} m, c = ${fmtSig(d.c_ns_per_m, 3)} N·s/m`).join("; ")}` : ", no damper"}`),
        h("dt", "duration"),
        h("dd", `${fmtSig(sm.duration_s, 4)} s (${sm.samples} output steps)`),
        h("dt", "max displacement"),
        h("dd", `${fmtSig(sm.max_displacement_m, 3)} m at node ${sm.max_displacement_node}, t = ${fmtSig(sm.max_displacement_time_s, 4)} s${sm.max_dynamic_displacement_m != null ? `; about the mean-wind deflection ${fmtSig(sm.max_dynamic_displacement_m, 3)} m` : ""}`),
        sm.max_displacement_by_axis_m ? [h("dt", "by axis"), h("dd", Object.entries(sm.max_displacement_by_axis_m).map(([a, v]) => `${a}: ${fmtSig(v, 3)} m`).join(", "))] : null,
        lower ? [h("dt", "lower anchorage"), h("dd", `tension ${fmtSig(lower.tension_min_n / 1e6, 5)}–${fmtSig(lower.tension_max_n / 1e6, 5)} MN (static ${fmtSig(lower.static_tension_n / 1e6, 5)} MN)${lower.damage != null ? `, fatigue damage ${fmtSig(lower.damage, 3)}` : ""}`)] : null,
        upper ? [h("dt", "upper anchorage"), h("dd", `tension ${fmtSig(upper.tension_min_n / 1e6, 5)}–${fmtSig(upper.tension_max_n / 1e6, 5)} MN${upper.damage != null ? `, fatigue damage ${fmtSig(upper.damage, 3)}` : ""}`)] : null,
        h("dt", "field-log file"),
        h("dd", mcap ? h("a#mcap-link", { href: mcap, download: `${name}-simulation-${item.id}.mcap` }, `download MCAP (${fmtSig((r.mcap_bytes ?? 0) / 1e3, 3)} kB; same layout as a field log)`) : "no MCAP stored"),
      ),
    ),
  );
  const grid = h("div.grid2");
  panel.appendChild(section("Envelope and time series", grid));
  drawEnvelope(grid, sm);
  const right = h("div");
  grid.appendChild(right);
  if (!mcap) {
    right.appendChild(h("div.empty", "No MCAP stored: no time series to show."));
    return Promise.resolve();
  }
  return api(`${cablePath(name, "simulations")}/${encodeURIComponent(item.id)}/series`).then(
    (ts) => drawSeries(right, ts),
    (err) => right.appendChild(err.notAvailable ? notAvailableBox("Simulation time series (GET …/series)") : errorBox(err, "Time series")),
  );
}

export async function renderWind(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "wind"));
  const scenario = h("input#sim-scenario", { type: "text", size: 46, placeholder: "fluctuating,U=12,TI=0.15,dir=90 (empty: the service's default)" });
  const duration = h("input#sim-duration", { type: "number", min: 1, step: 1, value: 30, style: "width:6em" });
  const damper = h("input#sim-damper", { type: "text", size: 24, placeholder: "s=2,c=1.6e5,axis=z (optional)" });
  await storedResultsView(main, ctx, token, name, query, {
    title: "Simulations",
    kind: "wind simulation",
    route: "wind",
    listPath: cablePath(name, "simulations"),
    listKey: "simulations",
    postPath: cablePath(name, "simulations"),
    form: () => ({
      el: h("div.toolbar", h("label", "scenario ", scenario), h("label", "duration [s] ", duration), h("label", "damper ", damper)),
      body: () => {
        const b = { duration_s: Number(duration.value) };
        if (scenario.value.trim()) b.scenario = scenario.value.trim();
        if (damper.value.trim()) b.damper = damper.value.trim();
        return b;
      },
    }),
    draw: (panel, item) => drawSimulation(panel, item, name),
  });
}
