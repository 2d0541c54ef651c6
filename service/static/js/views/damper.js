// Damper study: the seed's Figs. 12-14 as maps (maximum displacement per upper node
// and lower position; restricted to the feasible lower points; feasibility-weighted
// score), the ranking and the recommendation.
import { fmtSig } from "../api.js";
import { h, section } from "../dom.js";
import { barChart, heatmap } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

function configLabel(c) {
  return `node ${c.upper_node} (s = ${fmtSig(c.s_m, 4)} m), lower point ${c.lower_point}`;
}

/** Whether a configuration's lower end satisfies the deck's limit (Fig. 13). */
function withinLimit(c) {
  if (typeof c.within_limit === "boolean") return c.within_limit;
  if (typeof c.feasible === "boolean") return c.feasible;
  const z = c.distance_to_plane_m ?? c.lower_z_m ?? c.z_m;
  if (typeof z === "number") return Math.abs(z) <= (c.limit_m ?? 3.0) + 1e-9;
  return (c.feasibility ?? 1) > 0;
}

function matrix(configs, nodes, points, value) {
  return points.map((p) => nodes.map((n) => {
    const c = configs.find((q) => q.upper_node === n && q.lower_point === p);
    return c ? value(c) : null;
  }));
}

function recCard(title, c, note) {
  if (!c) return h("div.card", h("h3", title), h("div.empty", "not given"));
  return h(
    "div.card",
    { dataset: { node: c.upper_node, point: c.lower_point } },
    h("h3", title),
    h("p.big", `upper node ${c.upper_node} · s = ${fmtSig(c.s_m, 4)} m · lower point ${c.lower_point}`),
    h(
      "dl.kv",
      h("dt", "max displacement"),
      h("dd", `${fmtSig(c.max_displacement_m, 3)} m (simulated, deterministic for the scenario)`),
      h("dt", "feasibility"),
      h("dd", fmtSig(c.feasibility, 3)),
      h("dt", "score"),
      h("dd", fmtSig(c.score, 3)),
      c.stress_range_mpa != null ? [h("dt", "stress range"), h("dd", `${fmtSig(c.stress_range_mpa, 3)} MPa`)] : null,
      c.fatigue_damage != null ? [h("dt", "fatigue damage"), h("dd", fmtSig(c.fatigue_damage, 3))] : null,
    ),
    note ? h("p.muted", note) : null,
  );
}

export function drawDamperStudy(panel, item) {
  const r = item.result ?? item;
  const configs = r.configurations ?? [];
  if (!configs.length) {
    panel.appendChild(h("div.panel.empty", `Study #${item.id}: ${item.state ?? "no"} result${item.error ? ` — ${item.error}` : ""}.`));
    return;
  }
  const nodes = [...new Set(configs.map((c) => c.upper_node))].sort((a, b) => a - b);
  const points = [...new Set(configs.map((c) => c.lower_point))].sort((a, b) => a - b);
  const sOf = (n) => configs.find((c) => c.upper_node === n)?.s_m;
  const cols = nodes.map((n) => `${n}`);
  const rows = points.map((p) => `point ${p}`);
  const best = r.best_unconstrained;
  const rec = r.recommendation;
  const at = (c) => (c ? [points.indexOf(c.lower_point), nodes.indexOf(c.upper_node)] : null);
  const mark = (c, label) => (c && at(c)[0] >= 0 && at(c)[1] >= 0 ? [[...at(c), label]] : []);
  const scores = configs.map((c) => c.score).filter((v) => Number.isFinite(v));
  const lowScoreIsGood = rec && Number.isFinite(rec.score) ? rec.score <= Math.min(...scores) + 1e-12 : false;

  panel.appendChild(
    section(
      "Recommendation",
      h("div.grid3#recommendation", recCard("Recommended (feasibility-weighted)", rec, r.recommendation_note ?? null), recCard("Best unconstrained", best, "Fig. 12's optimum: ignores the size and the deck's limits.")),
      r.feasibility_note || r.feasibility ? h("p.muted", `Feasibility: ${r.feasibility_note ?? JSON.stringify(r.feasibility)}`) : null,
      item.params ? h("p.muted", `Parameters: ${JSON.stringify(item.params)}`) : null,
    ),
  );
  const disp = section("Maximum displacement per upper node and lower position (seed Figs. 12-13)");
  panel.appendChild(disp);
  const xlabel = `upper node (s along the cable: ${nodes.map((n) => fmtSig(sOf(n), 3)).join(", ")} m)`;
  heatmap(disp, {
    id: "map-all",
    title: "Fig. 12: all configurations — max displacement [m]",
    rows, cols, xlabel, ylabel: "lower end",
    values: matrix(configs, nodes, points, (c) => c.max_displacement_m),
    lowIsGood: true, unit: "m", fmt: (v) => fmtSig(v, 2),
    mark: mark(best, "best"),
    cellHint: (ri, ci) => {
      const c = configs.find((q) => q.upper_node === nodes[ci] && q.lower_point === points[ri]);
      return `${configLabel(c)}\nmax displacement ${fmtSig(c.max_displacement_m, 3)} m`;
    },
  });
  const feasible = configs.filter(withinLimit);
  heatmap(disp, {
    id: "map-feasible",
    title: "Fig. 13: lower end within the deck's limit — max displacement [m] (greyed: outside)",
    rows, cols, xlabel, ylabel: "lower end",
    values: matrix(configs, nodes, points, (c) => c.max_displacement_m),
    dim: matrix(configs, nodes, points, (c) => !withinLimit(c)),
    lowIsGood: true, unit: "m", fmt: (v) => fmtSig(v, 2),
    mark: feasible.length ? mark(feasible.reduce((a, b) => (b.max_displacement_m < a.max_displacement_m ? b : a)), "best") : [],
  });
  const sc = section("Feasibility-weighted ranking (seed Fig. 14)");
  panel.appendChild(sc);
  heatmap(sc, {
    id: "map-score",
    title: `Fig. 14: feasibility-weighted score (${lowScoreIsGood ? "lower" : "higher"} is better)`,
    rows, cols, xlabel, ylabel: "lower end",
    values: matrix(configs, nodes, points, (c) => c.score),
    lowIsGood: lowScoreIsGood, fmt: (v) => fmtSig(v, 2),
    mark: mark(rec, "rec"),
  });
  const ranked = [...configs].filter((c) => Number.isFinite(c.score)).sort((a, b) => (lowScoreIsGood ? a.score - b.score : b.score - a.score)).slice(0, 12);
  barChart(sc, {
    id: "ranking",
    title: "Top configurations by score",
    labelWidth: 150,
    items: ranked.map((c) => ({ label: `node ${c.upper_node} · pt ${c.lower_point}`, values: [c.score, c.feasibility] })),
    keys: ["score", "feasibility"],
    fmt: (v) => fmtSig(v, 3),
  });
}

export async function renderDamper(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "damper"));
  const scenario = h("input#scenario", { type: "text", size: 50, placeholder: "scenario SPEC (empty: the service's default)" });
  const c = h("input#damper-c", { type: "text", size: 14, placeholder: "c [N·s/m] (optional)" });
  await storedResultsView(main, ctx, token, name, query, {
    title: "Damper studies",
    kind: "damper study",
    route: "damper",
    listPath: cablePath(name, "damper-studies"),
    listKey: "damper_studies",
    postPath: cablePath(name, "damper-studies"),
    form: () => ({
      el: h("div.toolbar", h("label", "scenario ", scenario), h("label", "damper c ", c)),
      body: () => {
        const b = {};
        if (scenario.value.trim()) b.scenario = scenario.value.trim();
        if (c.value.trim()) b.c_ns_per_m = Number(c.value);
        return b;
      },
    }),
    draw: drawDamperStudy,
  });
}
