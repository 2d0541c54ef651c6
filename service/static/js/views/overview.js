// The cables at a glance: latest identification, calibrated mass, last record, open jobs.
import { API, api, asList, fmtDamping, fmtPM, fmtSig, fmtTime } from "../api.js";
import { errorBox, h, notAvailableBox } from "../dom.js";

export function modesTable(modes) {
  if (!modes?.length) return h("div.empty", "no modes identified");
  const sorted = [...modes].sort((a, b) => (a.axis ?? "").localeCompare(b.axis ?? "") || a.n - b.n);
  return h(
    "table.modes-table",
    h("thead", h("tr", h("th", "mode"), h("th", "axis"), h("th.num", "frequency"), h("th.num", "damping ζ"))),
    h(
      "tbody",
      sorted.map((m) =>
        h(
          "tr",
          { dataset: { n: m.n, axis: m.axis ?? "" } },
          h("td", String(m.n)),
          h("td", m.axis ?? "—"),
          h("td.num", fmtPM(m.frequency_hz, m.frequency_std_hz, "Hz")),
          h("td.num", fmtDamping(m)),
        ),
      ),
    ),
  );
}

/** The method's first clause, the whole of it on hover. */
export function methodText(method) {
  if (!method) return h("span.muted", "method not given");
  const short = String(method).split(/[(;]/)[0].trim();
  return h("span.method", { title: method }, short.length < String(method).length ? `${short} …` : short);
}

export function massText(cal) {
  if (!cal) return "not calibrated";
  const range = cal.m_range_kg_per_m;
  const r = Array.isArray(range) && range.length === 2 ? ` (range ${fmtSig(range[0], 4)}–${fmtSig(range[1], 4)})` : "";
  return `${fmtPM(cal.m_kg_per_m, cal.m_std_kg_per_m, "kg/m")}${r}`;
}

export function jobsList(jobs, ctx, cable) {
  if (!jobs?.length) return h("span.muted", "none");
  return h(
    "span",
    jobs.map((j) => {
      ctx.trackJob(j.id, { label: j.kind ?? "job", cable });
      return h("span.badge.warn", { dataset: { job: j.id } }, `${j.kind ?? "job"} #${j.id} ${j.state ?? ""} ${Math.round((j.progress ?? 0) * 100)} %`);
    }),
  );
}

function card(s, ctx) {
  const name = s.name;
  const ident = s.identification;
  const rec = s.records ?? {};
  return h(
    "article.card",
    { dataset: { cable: name } },
    h("h2", h("a", { href: `#/cable/${encodeURIComponent(name)}` }, name)),
    h(
      "dl.kv",
      h("dt", "last record"),
      h("dd.last-record", rec.last_start ? fmtTime(rec.last_start) : "no records", rec.count != null ? h("span.muted", ` · ${rec.count} records`) : null),
      h("dt", "calibrated mass"),
      h("dd.mass", massText(s.calibration)),
      h("dt", "nominal mass"),
      h("dd", s.cable?.m_kg_per_m != null ? `${fmtSig(s.cable.m_kg_per_m, 6)} kg/m (given)` : "—"),
      h("dt", "open jobs"),
      h("dd.open-jobs", jobsList(s.open_jobs, ctx, name)),
      h("dt", "identified"),
      h("dd", ident ? [`${fmtTime(ident.created_at)} · ${ident.records?.length ?? "?"} records · `, methodText(ident.method)] : "not yet"),
    ),
    ident ? modesTable(ident.modes) : h("div.empty", "No identification yet: open the cable and identify its records."),
    h(
      "div.toolbar",
      h("a", { href: `#/cable/${encodeURIComponent(name)}` }, "monitoring"),
      h("a", { href: `#/cable/${encodeURIComponent(name)}/damper` }, "damper study"),
      h("a", { href: `#/cable/${encodeURIComponent(name)}/diagnosis` }, "diagnosis"),
      h("a", { href: `#/cable/${encodeURIComponent(name)}/wind` }, "wind scenario"),
    ),
  );
}

export async function renderOverview(main, ctx, token) {
  main.appendChild(h("h1", "Cables"));
  let summaries;
  try {
    const data = await api(`${API}/overview`);
    summaries = asList(data, "cables");
  } catch (err) {
    if (!err.notAvailable) throw err;
    // An older server without the overview: list the cables only.
    main.appendChild(notAvailableBox("Cable summaries (GET /api/v1/overview)"));
    const cables = asList(await api(`${API}/cables`), "cables");
    summaries = cables.map((c) => ({ name: c.name, cable: c }));
  }
  if (!ctx.current(token)) return;
  if (!summaries.length) {
    main.appendChild(
      h("div.panel.empty", "No cables registered yet. Register one with POST /api/v1/cables (e.g. {\"name\": \"SH7-C12\", \"preset\": \"papaloapan-sh7-c12\"}) or run `shm demo`."),
    );
    return;
  }
  const grid = h("div.cards#cables");
  for (const s of summaries) {
    try {
      grid.appendChild(card(s, ctx));
    } catch (err) {
      grid.appendChild(errorBox(err, s.name));
    }
  }
  main.appendChild(grid);
}
