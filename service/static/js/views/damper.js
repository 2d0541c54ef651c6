// Damper study: the seed's Figs. 12-14 as maps (maximum displacement per upper node
// and lower position; restricted to the feasible lower points; feasibility-weighted
// score), the ranking and the recommendation.
import { fmtSig } from "../api.js";
import { h, section, table } from "../dom.js";
import { barChart, heatmap } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

/** A dict as "key = value, …" (scalars only; nulls left out). */
function describe(obj) {
  if (obj == null) return "—";
  if (typeof obj !== "object") return String(obj);
  if (obj.note && typeof obj.note === "string") return `${obj.reading ?? ""} ${obj.note}`.trim();
  return Object.entries(obj)
    .filter(([, v]) => v !== null && v !== undefined && typeof v !== "object")
    .map(([k, v]) => `${k} = ${typeof v === "number" ? fmtSig(v, 4) : v}`)
    .join(", ");
}

function nodeText(c) {
  return c.seed_node != null ? `node ${c.upper_node} (seed's ${c.seed_node})` : `node ${c.upper_node}`;
}

function configLabel(c) {
  return `${nodeText(c)}, s = ${fmtSig(c.s_m, 4)} m, lower point ${c.lower_point}`;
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
    h("p.big", `upper ${nodeText(c)} · s = ${fmtSig(c.s_m, 4)} m · lower point ${c.lower_point}`),
    h(
      "dl.kv",
      h("dt", "max displacement"),
      h("dd", `${fmtSig(c.max_displacement_m, 3)} m (simulated for the scenario; a model output, no measurement uncertainty)`),
      c.performance != null ? [h("dt", "performance"), h("dd", `${fmtSig(c.performance * 100, 3)} % less than without a damper`)] : null,
      h("dt", "feasibility"),
      h("dd", fmtSig(c.feasibility, 3)),
      h("dt", "score"),
      h("dd", fmtSig(c.score, 3)),
      c.length_m != null ? [h("dt", "damper"), h("dd", `length ${fmtSig(c.length_m, 3)} m, upper end ${fmtSig(c.height_m, 3)} m above the deck, ${fmtSig(c.angle_to_cable_deg, 3)}° to the cable`)] : null,
      c.c_ns_per_m != null ? [h("dt", "dashpot"), h("dd", `c = ${fmtSig(c.c_ns_per_m, 3)} N·s/m${c.k_n_per_m ? `, k = ${fmtSig(c.k_n_per_m, 3)} N/m` : ""}`)] : null,
      c.peak_damper_force_n != null ? [h("dt", "peak damper force"), h("dd", `${fmtSig(c.peak_damper_force_n / 1e3, 3)} kN`)] : null,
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
      h(
        "div.grid3#recommendation",
        recCard("Recommended (feasibility-weighted)", rec, "Fig. 14: the best score among lower ends within the deck's limit."),
        recCard("Best unconstrained", best, "Fig. 12's optimum: ignores the damper's size and the deck's limits."),
        r.best_within_limit ? recCard("Best within the deck's limit", r.best_within_limit, "Fig. 13's optimum: displacement only, no feasibility weighting.") : null,
      ),
      h(
        "dl.kv",
        r.baseline?.max_displacement_m != null ? [h("dt", "without a damper"), h("dd", `max displacement ${fmtSig(r.baseline.max_displacement_m, 3)} m`)] : null,
        r.damper ? [h("dt", "damper"), h("dd", describe(r.damper))] : null,
        r.objective ? [h("dt", "objective"), h("dd", r.objective)] : null,
        r.evaluated ? [h("dt", "evaluated by"), h("dd", r.evaluated)] : null,
        r.weights ? [h("dt", "feasibility weights"), h("dd", Object.entries(r.weights).map(([k, v]) => `${k} = ${v}`).join(", "))] : null,
        r.scenario ? [h("dt", "scenario"), h("dd", describe(r.scenario))] : null,
      ),
    ),
  );
  const disp = section("Maximum displacement per upper node and lower position (seed Figs. 12-13)");
  panel.appendChild(disp);
  const seedOf = (n) => configs.find((c) => c.upper_node === n)?.seed_node;
  const xlabel = `upper-end node, numbered from the deck${seedOf(nodes[0]) != null ? " (tooltip: the seed's number)" : ""}; below: s [m]`;
  const colSub = nodes.map((n) => fmtSig(sOf(n), 3));
  heatmap(disp, {
    id: "map-all",
    title: "Fig. 12: all configurations — max displacement [m]",
    rows, cols, colSub, xlabel, ylabel: "lower end", minWidth: 560,
    values: matrix(configs, nodes, points, (c) => c.max_displacement_m),
    lowIsGood: true, unit: "m", fmt: (v) => fmtSig(v, 3),
    mark: mark(best, "best"),
    cellHint: (ri, ci) => {
      const c = configs.find((q) => q.upper_node === nodes[ci] && q.lower_point === points[ri]);
      return `${configLabel(c)}\nmax displacement ${fmtSig(c.max_displacement_m, 3)} m${c.within_limit === false ? "\noutside the deck's limit" : ""}`;
    },
  });
  const feasible = configs.filter(withinLimit);
  function hintFor(text) {
    return (ri, ci) => {
      const c = configs.find((q) => q.upper_node === nodes[ci] && q.lower_point === points[ri]);
      return `${configLabel(c)}\n${text(c)}`;
    };
  }
  heatmap(disp, {
    id: "map-feasible",
    title: "Fig. 13: lower end within the deck's limit — max displacement [m] (greyed: outside)",
    rows, cols, colSub, xlabel, ylabel: "lower end", minWidth: 560,
    values: matrix(configs, nodes, points, (c) => c.max_displacement_m),
    dim: matrix(configs, nodes, points, (c) => !withinLimit(c)),
    lowIsGood: true, unit: "m", fmt: (v) => fmtSig(v, 3),
    cellHint: hintFor((c) => `max displacement ${fmtSig(c.max_displacement_m, 3)} m${c.within_limit === false ? " — outside the deck's limit" : ""}`),
    mark: r.best_within_limit ? mark(r.best_within_limit, "best") : feasible.length ? mark(feasible.reduce((a, b) => (b.max_displacement_m < a.max_displacement_m ? b : a)), "best") : [],
  });
  const sc = section("Feasibility-weighted ranking (seed Fig. 14)");
  panel.appendChild(sc);
  heatmap(sc, {
    id: "map-score",
    title: `Fig. 14: feasibility-weighted score (${lowScoreIsGood ? "lower" : "higher"} is better)`,
    rows, cols, colSub, xlabel, ylabel: "lower end", minWidth: 560,
    values: matrix(configs, nodes, points, (c) => c.score),
    lowIsGood: lowScoreIsGood, fmt: (v) => fmtSig(v, 2),
    cellHint: hintFor((c) => `score ${fmtSig(c.score, 3)} = performance ${fmtSig(c.performance, 3)} × feasibility ${fmtSig(c.feasibility, 3)}`),
    mark: mark(rec, "rec"),
  });
  const ranked = [...configs].filter((c) => Number.isFinite(c.score)).sort((a, b) => (lowScoreIsGood ? a.score - b.score : b.score - a.score)).slice(0, 12);
  const grid = h("div.grid2");
  sc.appendChild(grid);
  barChart(grid, {
    id: "ranking",
    title: "Top configurations by score",
    labelWidth: 120,
    width: 480,
    items: ranked.map((c) => ({ label: `node ${c.upper_node} · pt ${c.lower_point}`, values: [c.score] })),
    fmt: (v) => fmtSig(v, 3),
  });
  grid.appendChild(
    table(
      ["rank", "upper node", "lower point", "score", "performance", "feasibility", "max displacement"],
      ranked.map((c, i) => [
        String(c.rank ?? i + 1),
        nodeText(c),
        String(c.lower_point),
        fmtSig(c.score, 3),
        c.performance != null ? `${fmtSig(c.performance * 100, 3)} %` : "—",
        fmtSig(c.feasibility, 3),
        `${fmtSig(c.max_displacement_m, 3)} m`,
      ]),
      { cls: "ranking" },
    ),
  );
}

export async function renderDamper(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "damper"));
  const scenario = h("input#scenario", { type: "text", size: 46, placeholder: "wind SPEC (empty: the service's default)" });
  const duration = h("input#study-duration", { type: "number", min: 1, step: 1, placeholder: "default", style: "width:6em" });
  const damper = h("input#study-damper", { type: "text", size: 18, placeholder: "optimal | table-kgf | c=..,k=.." });
  const td = h("select#study-td", h("option", { value: "auto" }, "auto"), h("option", { value: "none" }, "none (screening only)"), h("option", { value: "all" }, "all"));
  await storedResultsView(main, ctx, token, name, query, {
    title: "Damper studies",
    kind: "damper study",
    route: "damper",
    listPath: cablePath(name, "damper-studies"),
    listKey: "damper_studies",
    postPath: cablePath(name, "damper-studies"),
    form: () => ({
      el: h(
        "div.toolbar",
        h("label", "scenario ", scenario),
        h("label", "duration [s] ", duration),
        h("label", "damper ", damper),
        h("label", "time-domain check ", td),
      ),
      body: () => {
        const b = { time_domain: td.value };
        if (scenario.value.trim()) b.scenario = scenario.value.trim();
        if (duration.value) b.duration_s = Number(duration.value);
        if (damper.value.trim()) b.damper = damper.value.trim();
        return b;
      },
    }),
    draw: drawDamperStudy,
  });
}
