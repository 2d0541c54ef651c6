// Dashboard shell: routing (#/...), API key entry, health, the jobs tray.
import { API, ApiError, api, getApiKey, jobFailed, jobFinished, jobState, pollJob, setApiKey } from "./api.js";
import { clear, errorBox, h } from "./dom.js";
import { renderCable } from "./views/cable.js";
import { renderDamper } from "./views/damper.js";
import { renderDiagnosis } from "./views/diagnosis.js";
import { renderOverview } from "./views/overview.js";
import { renderWind } from "./views/wind.js";

const main = document.getElementById("main");
const jobsTray = document.getElementById("jobs");
const banner = document.getElementById("banner");
let renderToken = 0;

/** Parse location.hash: #/cable/NAME/view?x=y -> {parts, query}. */
export function route() {
  const raw = location.hash.replace(/^#\/?/, "");
  const [path, qs] = raw.split("?");
  const parts = path.split("/").filter(Boolean).map(decodeURIComponent);
  return { parts, query: new URLSearchParams(qs ?? "") };
}

export function navigate(hash) {
  if (location.hash === hash) render();
  else location.hash = hash;
}

/** Show an error in the banner (errors are never swallowed). */
export function showError(err, context) {
  clear(banner).appendChild(errorBox(err, context));
  banner.hidden = false;
}

function clearBanner() {
  clear(banner);
  banner.hidden = true;
}

const ctx = {
  navigate,
  showError,
  trackJob,
  // true while the view that asked is still the one on screen
  current: (token) => token === renderToken,
};

async function render() {
  const token = ++renderToken;
  clearBanner();
  const { parts, query } = route();
  clear(main);
  main.setAttribute("aria-busy", "true");
  document.querySelectorAll("nav.tabs a").forEach((a) => a.classList.remove("active"));
  try {
    if (parts.length === 0) {
      document.title = "Stay cables — SHM dashboard";
      await renderOverview(main, ctx, token);
    } else if (parts[0] === "cable" && parts[1]) {
      const name = parts[1];
      const view = parts[2] ?? "monitoring";
      document.title = `${name} — ${view} — SHM dashboard`;
      const renderers = { monitoring: renderCable, damper: renderDamper, diagnosis: renderDiagnosis, wind: renderWind };
      const fn = renderers[view];
      if (!fn) throw new Error(`no such view: ${view}`);
      await fn(main, ctx, token, name, query);
    } else {
      main.appendChild(h("div.error", `No such page: #/${parts.join("/")}. `, h("a", { href: "#/" }, "Back to the cables")));
    }
  } catch (err) {
    if (token === renderToken) main.appendChild(errorBox(err, "This page could not be shown"));
  } finally {
    if (token === renderToken) {
      main.setAttribute("aria-busy", "false");
      main.dataset.rendered = String(token);
    }
  }
}

// ---------- jobs tray: every job this browser started, polled until it ends ----------

const JOB_STORE = "shm.jobs";
const tracked = new Map();

function savedJobs() {
  try {
    return JSON.parse(sessionStorage.getItem(JOB_STORE) ?? "[]");
  } catch {
    return [];
  }
}

function saveJobs() {
  const list = [...tracked.values()].filter((j) => !j.finished).map((j) => ({ id: j.id, label: j.label, cable: j.cable }));
  try {
    sessionStorage.setItem(JOB_STORE, JSON.stringify(list));
  } catch {
    /* ignore */
  }
}

/**
 * Follow a job until it ends: a row in the jobs tray with a live progress bar.
 * onDone(job) runs when it ends (also on failure; job.error then says why).
 */
export function trackJob(id, { label = "job", cable = null, onDone } = {}) {
  id = String(id);
  if (tracked.has(id)) {
    if (onDone) tracked.get(id).onDone.push(onDone);
    return tracked.get(id);
  }
  const bar = h("progress", { max: 1, value: 0 });
  const pct = h("span.pct", "queued");
  const msg = h("span.jobmsg");
  const row = h("div.job", { "data-job": id }, h("span.jobname", `${label} (job #${id})`), bar, pct, msg);
  jobsTray.appendChild(row);
  jobsTray.hidden = false;
  const entry = { id, label, cable, row, onDone: onDone ? [onDone] : [], finished: false };
  tracked.set(id, entry);
  saveJobs();
  pollJob(
    id,
    (job) => {
      const p = typeof job.progress === "number" ? job.progress : 0;
      bar.value = Math.max(0, Math.min(1, p));
      row.dataset.state = jobState(job);
      row.dataset.progress = String(p);
      pct.textContent = `${jobState(job)} ${Math.round(p * 100)} %`;
      msg.textContent = job.message ?? "";
      if (jobFinished(job)) {
        entry.finished = true;
        saveJobs();
        if (jobFailed(job)) {
          row.classList.add("failed");
          msg.textContent = `failed: ${typeof job.error === "string" ? job.error : JSON.stringify(job.error ?? "no reason given")}`;
        } else {
          row.classList.add("done");
          setTimeout(() => row.remove(), 20000);
        }
        for (const f of entry.onDone) f(job);
      }
    },
    {
      onError: (err) => {
        msg.textContent = err.message;
        if (err instanceof ApiError && err.status === 404) {
          entry.finished = true;
          row.classList.add("failed");
          saveJobs();
        }
      },
    },
  ).catch(() => {});
  return entry;
}

// ---------- header: API key, health ----------

function setupKey() {
  const input = document.getElementById("apikey");
  const form = document.getElementById("keyform");
  input.value = getApiKey();
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    setApiKey(input.value.trim());
    document.getElementById("keystate").textContent = input.value.trim() ? "key saved" : "no key";
    render();
    checkHealth();
  });
  document.getElementById("keystate").textContent = getApiKey() ? "key saved" : "no key";
}

async function checkHealth() {
  const el = document.getElementById("health");
  try {
    const hlt = await api(`${API}/health`);
    const db = hlt?.database ?? hlt?.db;
    const ok = (hlt?.status ?? "ok") === "ok" && (db === undefined || db === "ok" || db === true || db?.ok !== false);
    el.textContent = ok ? "service ok" : `service: ${JSON.stringify(hlt)}`;
    el.className = ok ? "ok" : "bad";
  } catch (err) {
    el.textContent = err.message;
    el.className = "bad";
  }
}

window.addEventListener("hashchange", render);
setupKey();
for (const j of savedJobs()) trackJob(j.id, { label: j.label, cable: j.cable });
checkHealth();
render();
