// Diagnosis of the sim-to-real gap: where it lies (per mode and quantity), the
// candidate effects ranked with their held-out gap before and after, the verdict.
import { fmtSig } from "../api.js";
import { h, section, table } from "../dom.js";
import { barChart } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

function pct(v) {
  return Number.isFinite(v) ? `${fmtSig(v, 3)} %` : "—";
}

export function drawDiagnosis(panel, item) {
  const r = item.result ?? item;
  if (!r.verdict && !r.effects) {
    panel.appendChild(h("div.panel.empty", `Diagnosis #${item.id}: ${item.state ?? "no"} result${item.error ? ` — ${item.error}` : ""}.`));
    return;
  }
  const v = r.verdict ?? {};
  const conf = v.confidence;
  panel.appendChild(
    section(
      "Verdict",
      h(
        "p.verdict#verdict",
        { dataset: { effect: v.effect ?? "" } },
        v.effect === "none" ? "No candidate explains the gap better than the measurement noise does." : h("span", "Most likely effect: ", h("strong", v.effect ?? "—")),
        Number.isFinite(conf) ? h("span.muted", ` (confidence ${fmtSig(conf * 100, 3)} %)`) : null,
      ),
      v.parameters || v.explanation ? h("p.muted", v.explanation ?? JSON.stringify(v.parameters)) : null,
      r.baseline
        ? h(
            "p",
            "Gap of the baseline model: frequency RMS ",
            h("strong", pct(r.baseline.frequency_rms_pct)),
            r.baseline.frequency_rms_std_pct != null ? ` ± ${fmtSig(r.baseline.frequency_rms_std_pct, 2)} %` : "",
            ", damping RMS ",
            h("strong", pct(r.baseline.damping_rms_pct)),
            r.baseline.damping_rms_std_pct != null ? ` ± ${fmtSig(r.baseline.damping_rms_std_pct, 2)} %` : "",
            r.baseline.noise_floor_pct != null ? h("span.muted", ` · noise floor ${pct(r.baseline.noise_floor_pct)}`) : null,
          )
        : null,
    ),
  );
  const where = r.where ?? [];
  const wp = section("Where the gap lies (model residual per mode and quantity)");
  panel.appendChild(wp);
  const byQ = {};
  for (const w of where) (byQ[w.quantity ?? "?"] ??= []).push(w);
  const grid = h("div.grid2");
  wp.appendChild(grid);
  if (!where.length) grid.appendChild(h("div.empty", "no residuals given"));
  for (const [q, ws] of Object.entries(byQ)) {
    const sorted = [...ws].sort((a, b) => (a.axis ?? "").localeCompare(b.axis ?? "") || a.mode - b.mode);
    barChart(grid, {
      id: `where-${q}`,
      title: `${q} residual (measured − model)`,
      labelWidth: 90,
      items: sorted.map((w) => ({ label: `${w.axis ?? ""}${w.mode}`, values: [w.residual_pct], errors: [w.residual_std_pct ?? w.std_pct ?? null] })),
      unit: "residual [%]",
      fmt: (x) => `${fmtSig(x, 2)} %`,
    });
  }
  const effects = r.effects ?? [];
  const ep = section("Candidate effects, best first: held-out gap before and after fitting each");
  panel.appendChild(ep);
  barChart(ep, {
    id: "effects-plot",
    title: "held-out gap [%]",
    labelWidth: 170,
    items: effects.map((e) => ({ label: e.effect, values: [e.holdout_gap_before, e.holdout_gap_after] })),
    keys: ["before", "after"],
    colors: ["#b0b7c0", "#2a9d57"],
    unit: "held-out gap [%]",
    fmt: (x) => fmtSig(x, 3),
  });
  ep.appendChild(
    table(
      ["rank", "effect", "parameters", "gap before", "gap after", "shrink", "evidence"],
      effects.map((e, i) => [
        String(i + 1),
        e.effect,
        e.parameters ? Object.entries(e.parameters).map(([k, x]) => `${k} = ${typeof x === "number" ? fmtSig(x, 3) : JSON.stringify(x)}${e.parameters_std?.[k] != null ? ` ± ${fmtSig(e.parameters_std[k], 2)}` : ""}`).join(", ") || "—" : "—",
        fmtSig(e.holdout_gap_before, 3),
        fmtSig(e.holdout_gap_after, 3),
        pct(e.shrink_pct),
        fmtSig(e.evidence, 3),
      ]),
      { cls: "effects" },
    ),
  );
}

export async function renderDiagnosis(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "diagnosis"));
  const recs = h("input#diag-records", { type: "text", size: 40, placeholder: "record ids, e.g. 1,2,3 (empty: the service's default)" });
  await storedResultsView(main, ctx, token, name, query, {
    title: "Diagnoses",
    kind: "diagnosis",
    route: "diagnosis",
    listPath: cablePath(name, "diagnoses"),
    listKey: "diagnoses",
    postPath: cablePath(name, "diagnosis"),
    form: () => ({
      el: h("div.toolbar", h("label", "records ", recs)),
      body: () => {
        const ids = recs.value.split(",").map((x) => x.trim()).filter(Boolean).map(Number);
        return ids.length ? { records: ids } : {};
      },
    }),
    draw: drawDiagnosis,
  });
}
