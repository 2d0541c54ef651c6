// Diagnosis of the sim-to-real gap: where it lies (per mode and quantity), the
// candidate effects ranked with their held-out gap before and after, the verdict.
import { fmtPM, fmtSig } from "../api.js";
import { h, section, table } from "../dom.js";
import { barChart } from "../plot.js";
import { cableHeader, cablePath, storedResultsView } from "./common.js";

function pct(v) {
  return Number.isFinite(v) ? `${fmtSig(v, 3)} %` : "—";
}

// the answer's parameter_status: what a "± std" means when it is not the measurement's
const STATUS_TEXT = {
  not_separable: "not separable from the calibration: the std is the prior range's",
  at_prior_bound: "at the end of its prior range",
  prior_limited: "the std is mostly the prior range's, not the data's",
  weakly_identified: "weakly identified",
};

function paramsText(params, std, status, systematic) {
  if (!params || typeof params !== "object") return "—";
  const parts = Object.entries(params).map(([k, x]) => {
    const sd = std?.[k];
    const sy = systematic?.[k];
    const note = STATUS_TEXT[status?.[k]];
    if (typeof x !== "number") return `${k} = ${JSON.stringify(x)}`;
    let val = Number.isFinite(sd) ? `${k} = ${fmtPM(x, sd)}` : `${k} = ${fmtSig(x, 3)} (uncertainty not given)`;
    // the std's systematic part (in it), as `shm diagnose` prints it
    if (Number.isFinite(sd) && Number.isFinite(sy) && sy > 0) val += ` (systematic ${fmtSig(sy, 2)})`;
    return note ? `${val} (${note})` : val;
  });
  return parts.join(", ") || "—";
}

const QUANTITY = {
  frequency: ["frequency residual (measured − model)", "residual [%]", "%"],
  damping: ["damping residual (measured − model)", "residual [percentage points of ζ]", "pp"],
  peak: ["peaks the model does not explain", "excess over the noise [dB]", "dB"],
};

export function drawDiagnosis(panel, item) {
  const r = item.result ?? item;
  if (!r.verdict && !r.effects) {
    panel.appendChild(h("div.panel.empty", `Diagnosis #${item.id}: ${item.state ?? "no"} result${item.error ? ` — ${item.error}` : ""}.`));
    return;
  }
  const v = r.verdict ?? {};
  const conf = v.confidence;
  const effects = r.effects ?? [];
  const best = effects.find((e) => (e.effects ?? [e.effect]).join("+") === (v.effects ?? [v.effect]).join("+")) ?? null;
  const b = r.baseline ?? {};
  panel.appendChild(
    section(
      "Verdict",
      h(
        "p.verdict#verdict",
        { dataset: { effect: v.effect ?? "" } },
        v.effect === "none"
          ? "No candidate explains the gap better than the measurement noise does."
          : h("span", "Most likely: ", h("strong", (v.effects ?? [v.effect]).join(" + "))),
        Number.isFinite(conf) ? h("span.muted", ` (posterior probability ${fmtSig(conf * 100, 3)} %)`) : null,
      ),
      v.effect !== "none" && v.parameters ? h("p", "Fitted: ", paramsText(v.parameters, v.parameter_std ?? best?.parameter_std, v.parameter_status ?? best?.parameter_status, v.parameter_std_systematic ?? best?.parameter_std_systematic)) : null,
      Number.isFinite(v.shrink_pct) ? h("p", `Held-out gap shrinks by ${fmtSig(v.shrink_pct, 3)} % with it.`) : null,
      h(
        "dl.kv",
        h("dt", "baseline gap, frequency"),
        h("dd", `RMS ${pct(b.frequency_rms_pct)}${Number.isFinite(b.frequency_noise_rms_pct) ? ` (measurement noise alone: ${pct(b.frequency_noise_rms_pct)})` : ""}`),
        h("dt", "baseline gap, damping"),
        h("dd", Number.isFinite(b.damping_rms_pp) ? `RMS ${fmtSig(b.damping_rms_pp, 3)} pp of ζ (${pct(b.damping_rms_pct)} of the model's)${Number.isFinite(b.damping_noise_rms_pp) ? `; noise alone ${fmtSig(b.damping_noise_rms_pp, 3)} pp` : ""}` : pct(b.damping_rms_pct)),
        r.n_windows != null ? [h("dt", "data"), h("dd", `${r.n_windows} blocks of records, ${r.n_observations ?? "?"} observations, ${r.folds ?? "?"}-fold held-out check`)] : null,
      ),
    ),
  );
  const where = r.where ?? [];
  const wp = section("Where the gap lies (residual of the calibrated baseline per mode and quantity, ± its standard error)");
  panel.appendChild(wp);
  const byQ = {};
  for (const w of where) (byQ[w.quantity ?? "?"] ??= []).push(w);
  const grid = h("div.grid3");
  wp.appendChild(grid);
  if (!where.length) grid.appendChild(h("div.empty", "no residuals given"));
  for (const [q, ws] of Object.entries(byQ)) {
    const [title, unit, u] = QUANTITY[q] ?? [q, "residual", ""];
    const sorted = q === "peak" ? [...ws].sort((a, c) => a.frequency_hz - c.frequency_hz) : [...ws].sort((a, c) => (a.axis ?? "").localeCompare(c.axis ?? "") || a.mode - c.mode);
    barChart(grid, {
      id: `where-${q}`,
      title,
      labelWidth: 90,
      width: 420,
      items: sorted.map((w) => ({
        label: `${q === "peak" ? `${fmtSig(w.frequency_hz, 4)} Hz` : `${w.axis ?? ""}${w.mode}`}${w.significant ? " *" : ""}`,
        values: [q === "peak" ? w.excess_db : w.residual_pct],
        errors: [w.residual_std_pct ?? null],
      })),
      unit: `${unit}; * significant`,
      fmt: (x) => fmtSig(x, 2),
      suffix: ` ${u}`,
    });
  }
  const ep = section("Candidate effects, best first: held-out gap before and after fitting each");
  panel.appendChild(ep);
  const unit = effects.find((e) => e.gap_unit)?.gap_unit ?? "%";
  barChart(ep, {
    id: "effects-plot",
    title: `held-out gap of the ${effects.find((e) => e.gap_quantity)?.gap_quantity ?? ""} [${unit}]`,
    labelWidth: 200,
    width: 640,
    items: effects.map((e) => ({ label: (e.effects?.length ? e.effects : [e.effect]).join(" + "), values: [e.holdout_gap_before, e.holdout_gap_after] })),
    keys: ["before", "after"],
    colors: ["#b0b7c0", "#2a9d57"],
    unit: `held-out gap [${unit}]`,
    fmt: (x) => fmtSig(x, 3),
  });
  ep.appendChild(
    table(
      ["rank", "effect", "fitted parameters (± std)", "gap before", "gap after", "shrink", "evidence (ln)", "flags"],
      effects.map((e, i) => [
        String(i + 1),
        (e.effects?.length ? e.effects : [e.effect]).join(" + "),
        paramsText(e.parameters, e.parameter_std, e.parameter_status, e.parameter_std_systematic),
        fmtSig(e.holdout_gap_before, 3),
        fmtSig(e.holdout_gap_after, 3),
        pct(e.shrink_pct),
        fmtSig(e.evidence, 3),
        (e.flags ?? []).join(", ") || "—",
      ]),
      { cls: "effects" },
    ),
  );
}

export async function renderDiagnosis(main, ctx, token, name, query) {
  main.append(...cableHeader(name, "diagnosis"));
  const recs = h("input#diag-records", { type: "text", size: 40, placeholder: "record ids, e.g. 1,2,3 (empty: all of the cable's)" });
  const asJob = h("input#diag-job", { type: "checkbox" });
  await storedResultsView(main, ctx, token, name, query, {
    title: "Diagnoses",
    kind: "diagnosis",
    route: "diagnosis",
    listPath: cablePath(name, "diagnosis"),
    postPath: cablePath(name, "diagnosis"),
    form: () => ({
      el: h("div.toolbar", h("label", "records ", recs), h("label", asJob, " run as a job (the service decides by size otherwise)")),
      body: () => {
        const ids = recs.value.split(",").map((x) => x.trim()).filter(Boolean).map(Number);
        const b = ids.length ? { record_ids: ids } : {};
        if (asJob.checked) b.job = true;
        return b;
      },
    }),
    draw: drawDiagnosis,
  });
}
