// Wind scenario: a simulation's displacement envelope along the cable, its time
// series, and the link to its MCAP file.
import { API, fmtSig } from "../api.js";
import { h, section } from "../dom.js";
import { xyPlot } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

const COMP = { x: "#8e44ad", y: "#2a9d57", z: "#1f6fb4" };

function pick(obj, ...keys) {
  for (const k of keys) if (obj && obj[k] !== undefined) return obj[k];
  return undefined;
}

export function drawSimulation(panel, item) {
  const r = item.result ?? item;
  const env = r.envelope;
  const ts = r.time_series ?? r.timeseries;
  if (!env && !ts) {
    panel.appendChild(h("div.panel.empty", `Simulation #${item.id}: ${item.state ?? "no"} result${item.error ? ` — ${item.error}` : ""}.`));
    return;
  }
  const mcap = item.mcap_url ?? r.mcap_url ?? (item.id != null ? `${API}/simulations/${encodeURIComponent(item.id)}/mcap` : null);
  panel.appendChild(
    section(
      "Scenario",
      h(
        "dl.kv",
        h("dt", "scenario"),
        h("dd", r.scenario ?? item.params?.scenario ?? JSON.stringify(item.params ?? {})),
        h("dt", "duration"),
        h("dd", pick(r, "duration_s") != null ? `${fmtSig(r.duration_s, 4)} s` : "—"),
        r.max_displacement_m != null ? [h("dt", "max displacement"), h("dd", `${fmtSig(r.max_displacement_m, 3)} m (simulated)`)] : null,
        r.max_tension_n != null ? [h("dt", "max tension"), h("dd", `${fmtSig(r.max_tension_n / 1e6, 4)} MN`)] : null,
        r.fatigue_damage != null ? [h("dt", "fatigue damage"), h("dd", fmtSig(r.fatigue_damage, 3))] : null,
        h("dt", "field-log file"),
        h("dd", mcap ? h("a#mcap-link", { href: mcap, download: `simulation-${item.id}.mcap` }, "download MCAP (same layout as a field log)") : "—"),
      ),
    ),
  );
  const grid = h("div.grid2");
  panel.appendChild(section("Envelope and time series", grid));
  if (env) {
    const s = env.s_m ?? env.p_m ?? [];
    const series = [];
    for (const [key, label] of [["max_abs_m", "max |u|"], ["max_displacement_m", "max |u|"], ["max_z_m", "max |z|"], ["max_y_m", "max |y|"], ["max_x_m", "max |x|"], ["min_m", "min"], ["max_m", "max"]]) {
      if (Array.isArray(env[key])) series.push({ label, x: s, y: env[key], color: COMP[key.slice(4, 5)] ?? undefined });
    }
    for (const comp of ["x", "y", "z"]) {
      const e = env[comp];
      if (e && typeof e === "object") {
        if (Array.isArray(e.max_m)) series.push({ label: `${comp} max`, x: s, y: e.max_m, color: COMP[comp] });
        if (Array.isArray(e.min_m)) series.push({ label: `${comp} min`, x: s, y: e.min_m, color: COMP[comp], dash: "4 3" });
      }
    }
    xyPlot(grid, { id: "envelope-plot", title: "Displacement envelope along the cable", xlabel: "s along the cable from the lower anchorage [m]", ylabel: "displacement [m]", width: 540, height: 280, series, includeZeroY: true });
  }
  if (ts) {
    const t = ts.t_s ?? [];
    const series = [];
    for (const [k, v] of Object.entries(ts)) {
      if (k === "t_s" || !Array.isArray(v)) continue;
      const comp = k.match(/(?:^|_)([xyz])(?:_|$)/)?.[1];
      series.push({ label: k, x: t, y: v, color: COMP[comp] });
    }
    const where = ts.s_m != null ? ` at s = ${fmtSig(ts.s_m, 4)} m` : ts.node != null ? ` at node ${ts.node}` : "";
    xyPlot(grid, { id: "timeseries-plot", title: `Time series${where}`, xlabel: "time [s]", ylabel: ts.unit ?? "displacement [m]", width: 540, height: 280, series });
  }
}

export async function renderWind(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "wind"));
  const scenario = h("input#sim-scenario", { type: "text", size: 50, placeholder: "scenario SPEC" });
  const duration = h("input#sim-duration", { type: "number", min: 1, step: 1, value: 30, style: "width:6em" });
  await storedResultsView(main, ctx, token, name, query, {
    title: "Simulations",
    kind: "wind simulation",
    route: "wind",
    listPath: cablePath(name, "simulations"),
    listKey: "simulations",
    postPath: cablePath(name, "simulations"),
    form: () => ({
      el: h("div.toolbar", h("label", "scenario ", scenario), h("label", "duration [s] ", duration)),
      body: () => {
        const b = { duration_s: Number(duration.value) };
        if (scenario.value.trim()) b.scenario = scenario.value.trim();
        return b;
      },
    }),
    draw: drawSimulation,
  });
}
