// Tiny DOM helpers shared by the views.
import { ApiError } from "./api.js";

/** h("div.card#id", {attrs, onclick}, child, ...) -> HTMLElement. */
export function h(spec, attrs = {}, ...children) {
  if (attrs === null || typeof attrs !== "object" || attrs instanceof Node || Array.isArray(attrs)) {
    children.unshift(attrs);
    attrs = {};
  }
  const m = /^([a-z0-9]+)?((?:[.#][\w-]+)*)$/i.exec(spec);
  const el = document.createElement(m?.[1] || "div");
  for (const part of (m?.[2] ?? "").match(/[.#][\w-]+/g) ?? []) {
    if (part[0] === ".") el.classList.add(part.slice(1));
    else el.id = part.slice(1);
  }
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on") && typeof v === "function") el.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (k === "value") el.value = v;
    else if (k === "checked") el.checked = Boolean(v);
    else el.setAttribute(k, v === true ? "" : String(v));
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const c of children.flat(Infinity)) {
    if (c === null || c === undefined || c === false) continue;
    el.appendChild(c instanceof Node ? c : document.createTextNode(String(c)));
  }
}

export function clear(el) {
  while (el.firstChild) el.removeChild(el.firstChild);
  return el;
}

/** An error shown in words inside `where` (and returned). */
export function errorBox(err, context = "") {
  const msg = err instanceof ApiError ? err.message : `${err?.message ?? err}`;
  const where = err instanceof ApiError ? ` (${err.method} ${err.path})` : "";
  return h(
    "div.error",
    { role: "alert" },
    h("strong", context ? `${context}: ` : "Error: "),
    msg,
    h("span.muted", where),
  );
}

/** The explicit state of a view whose API this server does not offer. */
export function notAvailableBox(what) {
  return h(
    "div.notavail",
    { role: "status" },
    h("strong", `${what}: not available from this server.`),
    " The service answered 404 for this route; this build of the service does not offer it.",
  );
}

export function section(title, ...children) {
  return h("section.panel", h("h2", title), ...children);
}

export function table(columns, rows, { cls = "" } = {}) {
  return h(
    `table${cls ? `.${cls}` : ""}`,
    h("thead", h("tr", columns.map((c) => h("th", c)))),
    h("tbody", rows.map((r) => h("tr", r.map((c) => h("td", c ?? "—"))))),
  );
}
