// Pieces shared by the cable views: the tab bar, the list/pick of stored results.
import { API, api, asList, fmtTime, jobFailed, jobId } from "../api.js";
import { errorBox, h, notAvailableBox } from "../dom.js";

export const TABS = [
  ["monitoring", "Monitoring"],
  ["damper", "Damper study"],
  ["diagnosis", "Diagnosis"],
  ["wind", "Wind scenario"],
];

export function cableHeader(name, active) {
  const enc = encodeURIComponent(name);
  return [
    h("h1", h("a", { href: "#/" }, "Cables"), " / ", name),
    h(
      "nav.tabs",
      TABS.map(([key, label]) =>
        h("a", { href: key === "monitoring" ? `#/cable/${enc}` : `#/cable/${enc}/${key}`, class: key === active ? "active" : null, "data-tab": key }, label),
      ),
    ),
  ];
}

export function cablePath(name, ...rest) {
  return [`${API}/cables/${encodeURIComponent(name)}`, ...rest].join("/");
}

/**
 * A stored-results view (damper studies, diagnoses, simulations): list them, pick one
 * (latest by default, or ?id=), render it; a form to start a new one as a job.
 *
 * spec: {title, listPath, itemPath?(id), postPath, kind, route, form(): {el, body()}, draw(panel, item)}
 * The list answers whole stored results, newest first (service.analysis.result_public).
 */
export async function storedResultsView(main, ctx, token, name, query, spec) {
  let items;
  try {
    items = asList(await api(spec.listPath), spec.listKey ?? "items");
  } catch (err) {
    if (err.notAvailable) {
      main.appendChild(notAvailableBox(`${spec.title} (GET ${spec.listPath.replace(/^\/api\/v1/, "/api/v1")})`));
      items = null;
    } else {
      throw err;
    }
  }
  if (!ctx.current(token)) return;

  // the form that starts a new one
  const form = spec.form();
  const status = h("div.status");
  const submit = h("button", { type: "submit" }, `Start ${spec.kind}`);
  const formEl = h(
    "form.panel.newjob",
    {
      onsubmit: async (ev) => {
        ev.preventDefault();
        status.replaceChildren();
        submit.disabled = true;
        try {
          const ans = await api(spec.postPath, { method: "POST", body: form.body() });
          const id = jobId(ans);
          if (id === undefined) {
            // answered at once: show it
            status.appendChild(h("div.muted", `${spec.kind} done.`));
            ctx.navigate(`#/cable/${encodeURIComponent(name)}/${spec.route}${ans?.id != null ? `?id=${ans.id}` : ""}`);
            return;
          }
          status.appendChild(h("div.muted", `${spec.kind} started as job #${id}; progress above.`));
          ctx.trackJob(id, {
            label: spec.kind,
            cable: name,
            onDone: (job) => {
              if (!ctx.current(token)) return;
              if (jobFailed(job)) {
                status.replaceChildren(errorBox(new Error(typeof job.error === "string" ? job.error : JSON.stringify(job.error)), `${spec.kind} job #${id} failed`));
                return;
              }
              const rid = job.result?.stored?.id ?? job.result?.id;
              ctx.navigate(`#/cable/${encodeURIComponent(name)}/${spec.route}${rid != null ? `?id=${rid}` : ""}`);
            },
          });
        } catch (err) {
          status.appendChild(errorBox(err, `Could not start the ${spec.kind}`));
        } finally {
          submit.disabled = false;
        }
      },
    },
    h("h2", `New ${spec.kind}`),
    form.el,
    h("div.toolbar", submit),
    status,
  );

  if (items === null) {
    main.appendChild(formEl);
    return;
  }
  const sorted = [...items].sort((a, b) => (b.id ?? 0) - (a.id ?? 0));
  const want = query.get("id");
  const chosen = want ? sorted.find((it) => String(it.id) === want) : sorted[0];
  const picker = h(
    "select#pick",
    {
      onchange: (ev) => ctx.navigate(`#/cable/${encodeURIComponent(name)}/${spec.route}?id=${ev.target.value}`),
    },
    sorted.map((it) => h("option", { value: it.id, selected: chosen && String(it.id) === String(chosen.id) }, `#${it.id} · ${fmtTime(it.created_at)}${it.label ? ` · ${it.label}` : ""}`)),
  );
  main.appendChild(h("div.toolbar", h("label", `${spec.title}: `), sorted.length ? picker : h("span.muted", "none stored yet")));
  const panel = h("div.result");
  main.appendChild(panel);
  main.appendChild(formEl);
  if (!chosen) {
    panel.appendChild(
      want
        ? errorBox(new Error(`${spec.kind} #${want} is not one of ${name}'s (${sorted.length} stored)`), "Not found")
        : h("div.panel.empty", `No ${spec.kind} stored for ${name} yet: start one below.`),
    );
    return;
  }
  // the list carries whole results (service.analysis.result_public)
  const item = spec.itemPath ? await api(spec.itemPath(chosen.id)) : chosen;
  if (!ctx.current(token)) return;
  await spec.draw(panel, item);
}
