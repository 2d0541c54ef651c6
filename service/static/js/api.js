// The dashboard's only way to the service: its public HTTP API.
// API key (when the service has keys configured) kept in localStorage and sent
// in the header the service defines; errors turned into words; job polling.

export const API = "/api/v1";
export const API_KEY_HEADER = "X-API-Key";
const KEY_STORE = "shm.apiKey";

export function getApiKey() {
  try {
    return localStorage.getItem(KEY_STORE) ?? "";
  } catch {
    return "";
  }
}

export function setApiKey(key) {
  try {
    if (key) localStorage.setItem(KEY_STORE, key);
    else localStorage.removeItem(KEY_STORE);
  } catch {
    /* private mode: the key lives for this page only */
  }
}

/** An answer that is not 2xx, with the service's words for it. */
export class ApiError extends Error {
  constructor(status, detail, method, path) {
    super(describeDetail(status, detail));
    this.status = status;
    this.detail = detail;
    this.method = method;
    this.path = path;
  }

  /** True when the route itself does not exist on this server (FastAPI's bare 404). */
  get notAvailable() {
    return this.status === 404 && (this.detail === "Not Found" || this.detail == null);
  }
}

/** FastAPI/pydantic error details as a sentence: "field: reason; field: reason". */
export function describeDetail(status, detail) {
  let words;
  if (detail == null || detail === "") {
    words = "no detail given";
  } else if (typeof detail === "string") {
    words = detail;
  } else if (Array.isArray(detail)) {
    words = detail
      .map((d) => {
        if (typeof d !== "object" || d === null) return String(d);
        const loc = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body").join(".") : d.field ?? "";
        return loc ? `${loc}: ${d.msg ?? d.reason ?? JSON.stringify(d)}` : d.msg ?? JSON.stringify(d);
      })
      .join("; ");
  } else if (typeof detail === "object") {
    if (detail.field && (detail.reason || detail.message)) words = `${detail.field}: ${detail.reason ?? detail.message}`;
    else if (detail.message) words = detail.message;
    else words = JSON.stringify(detail);
  } else {
    words = String(detail);
  }
  const who =
    status === 401 ? "API key required (enter it at the top right)"
    : status === 403 ? "API key refused"
    : status === 404 ? "not found"
    : status === 409 ? "conflict"
    : status === 422 ? "the request was refused"
    : status >= 500 ? "the service failed (a defect; please report it)"
    : status === 0 ? "cannot reach the service"
    : `HTTP ${status}`;
  return `${who}: ${words}`;
}

/**
 * Call the API. Returns parsed JSON (or text for non-JSON answers).
 * Throws ApiError for non-2xx answers and for network failures (status 0).
 */
export async function api(path, { method = "GET", body, query, headers = {}, signal } = {}) {
  let url = path.startsWith("/") ? path : `${API}/${path}`;
  if (query) {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries(query)) {
      if (v === undefined || v === null || v === "" || (Array.isArray(v) && !v.length)) continue;
      q.set(k, Array.isArray(v) ? v.join(",") : String(v));
    }
    const s = q.toString();
    if (s) url += (url.includes("?") ? "&" : "?") + s;
  }
  const h = { Accept: "application/json", ...headers };
  const key = getApiKey();
  if (key) h[API_KEY_HEADER] = key;
  let payload;
  if (body !== undefined) {
    if (typeof body === "string") {
      payload = body;
    } else {
      payload = JSON.stringify(body);
      h["Content-Type"] = "application/json";
    }
  }
  let res;
  try {
    res = await fetch(url, { method, headers: h, body: payload, signal });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, `${err.message || err} (${method} ${url})`, method, url);
  }
  const type = res.headers.get("content-type") ?? "";
  let data = null;
  const text = await res.text();
  if (text && type.includes("json")) {
    try {
      data = JSON.parse(text);
    } catch {
      data = text;
    }
  } else {
    data = text;
  }
  if (!res.ok) {
    const detail = data && typeof data === "object" && "detail" in data ? data.detail : data || res.statusText;
    throw new ApiError(res.status, detail, method, url);
  }
  return data;
}

/** A list out of the common answer shapes: [..] or {items|cables|records|...: [..]}. */
export function asList(data, ...keys) {
  if (Array.isArray(data)) return data;
  if (data && typeof data === "object") {
    for (const k of [...keys, "items", "results", "data"]) {
      if (Array.isArray(data[k])) return data[k];
    }
  }
  return [];
}

// service/jobs.py: queued, running, succeeded, failed, interrupted
const TERMINAL_OK = new Set(["succeeded", "done", "success", "finished", "completed"]);
const TERMINAL_BAD = new Set(["failed", "interrupted", "error", "cancelled", "canceled"]);

export function jobState(job) {
  return String(job?.state ?? job?.status ?? "unknown").toLowerCase();
}

export function jobFinished(job) {
  const s = jobState(job);
  return TERMINAL_OK.has(s) || TERMINAL_BAD.has(s);
}

export function jobFailed(job) {
  return TERMINAL_BAD.has(jobState(job));
}

export function jobId(answer) {
  return answer?.job_id ?? answer?.job?.id ?? (answer?.kind && answer?.state ? answer.id : undefined);
}

/**
 * Poll GET /jobs/{id} until the job ends; onUpdate(job) after each poll.
 * Returns the final job. Network or API errors are passed to onError and polling
 * continues (with back-off) unless the job is unknown (404).
 */
export async function pollJob(id, onUpdate, { interval = 400, maxInterval = 3000, onError, signal } = {}) {
  let wait = interval;
  for (;;) {
    if (signal?.aborted) throw new DOMException("aborted", "AbortError");
    let job;
    try {
      job = await api(`${API}/jobs/${encodeURIComponent(id)}`, { signal });
      wait = interval;
    } catch (err) {
      if (err.name === "AbortError") throw err;
      onError?.(err);
      if (err.status === 404 || err.status === 401 || err.status === 403) throw err;
      wait = Math.min(maxInterval, wait * 2);
    }
    if (job) {
      onUpdate?.(job);
      if (jobFinished(job)) return job;
    }
    await new Promise((r) => setTimeout(r, wait));
  }
}

// ---------- numbers with their uncertainty ----------

function finite(v) {
  return typeof v === "number" && Number.isFinite(v);
}

/** v to about `sig` significant digits, as text. */
export function fmtSig(v, sig = 4) {
  if (!finite(v)) return "—";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-4) return v.toExponential(sig - 1);
  const decimals = Math.max(0, sig - 1 - Math.floor(Math.log10(a)));
  return v.toFixed(Math.min(decimals, 10));
}

/**
 * "v ± s unit", s rounded to two significant digits and v to the same place.
 * scale multiplies both (e.g. 100 for a ratio shown in %).
 */
export function fmtPM(v, s, unit = "", { scale = 1 } = {}) {
  if (!finite(v)) return "—";
  const u = unit ? ` ${unit}` : "";
  const x = v * scale;
  if (!finite(s) || s < 0) return `${fmtSig(x, 5)}${u} (uncertainty not given)`;
  const e = s * scale;
  if (e === 0) return `${fmtSig(x, 6)} ± 0${u}`;
  const big = Math.max(Math.abs(x), e);
  if (big >= 1e6 || big < 1e-3) {
    // a common power of ten: (1.202 ± 0.042)e-5
    const p = Math.floor(Math.log10(big));
    const m = 10 ** p;
    const place = Math.floor(Math.log10(e / m)) - 1;
    const d = Math.max(0, Math.min(10, -place));
    return `(${(x / m).toFixed(d)} ± ${(e / m).toFixed(d)})e${p}${u}`;
  }
  const place = Math.floor(Math.log10(e)) - 1; // two significant digits of e
  if (place >= 0) {
    const q = 10 ** place;
    return `${Math.round(x / q) * q} ± ${Math.round(e / q) * q}${u}`;
  }
  const d = Math.min(-place, 10);
  return `${x.toFixed(d)} ± ${e.toFixed(d)}${u}`;
}

/** A mode's damping as text: "ζ ± s %" or "not resolvable (ζ < bound %)". */
export function fmtDamping(mode) {
  if (!mode) return "—";
  const z = mode.damping_ratio;
  if (mode.resolvable === false || !finite(z)) {
    const ub = mode.damping_upper_bound;
    return finite(ub) ? `not resolvable (ζ < ${fmtSig(ub * 100, 2)} %)` : "not resolvable";
  }
  return fmtPM(z, mode.damping_std, "%", { scale: 100 });
}

export function fmtTime(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return String(iso);
  return d.toISOString().slice(0, 16).replace("T", " ") + " UTC";
}
