// Small SVG plots drawn by hand: axes with ticks, line and point series with
// error bars, vertical markers with bands, heat maps, horizontal bars.
//
// Every point drawn is one "M x y h0" segment of a <path class="pts">, every
// error bar one "M x y V y" segment of a <path class="err">, every line vertex
// one M/L command of a <path class="line">, every heat-map cell a
// <rect class="cell">, every bar a <rect class="bar">: the browser tests count
// those against the API's data. Values that are null or not finite are not drawn.

const NS = "http://www.w3.org/2000/svg";

export const PALETTE = [
  "#1f6fb4", "#d9622b", "#2a9d57", "#8e44ad", "#c0392b",
  "#16a2b8", "#b8860b", "#555555", "#e377c2", "#7f7f00",
];

function svgEl(tag, attrs = {}, parent = null) {
  const e = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v !== undefined && v !== null) e.setAttribute(k, String(v));
  }
  if (parent) parent.appendChild(e);
  return e;
}

function finite(v) {
  return typeof v === "number" && Number.isFinite(v);
}

/** Round, for tick labels, to a sensible number of characters. */
export function fmtTick(v, step) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return v.toExponential(step && Math.abs(step) < a ? 1 : 0);
  const decimals = step ? Math.max(0, Math.min(6, -Math.floor(Math.log10(Math.abs(step)) + 1e-9))) : 3;
  return v.toFixed(decimals);
}

/** About n "nice" ticks covering [lo, hi]. */
export function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo)) return { ticks: [lo], step: 1 };
  const raw = (hi - lo) / Math.max(1, n);
  const mag = 10 ** Math.floor(Math.log10(raw));
  const norm = raw / mag;
  const step = (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * mag;
  const ticks = [];
  for (let t = Math.ceil(lo / step - 1e-9) * step; t <= hi + step * 1e-9; t += step) {
    ticks.push(Math.abs(t) < step * 1e-9 ? 0 : t);
  }
  return { ticks, step };
}

function logTicks(lo, hi) {
  const a = Math.floor(Math.log10(lo));
  const b = Math.ceil(Math.log10(hi));
  const every = Math.max(1, Math.ceil((b - a) / 6));
  const ticks = [];
  for (let e = a; e <= b; e += every) {
    const t = 10 ** e;
    if (t >= lo * 0.999 && t <= hi * 1.001) ticks.push(t);
  }
  return ticks;
}

const DAY = 86400e3;

function timeTicks(lo, hi) {
  const span = hi - lo;
  const steps = [3600e3, 6 * 3600e3, DAY, 7 * DAY, 30 * DAY, 91 * DAY, 365 * DAY];
  const step = steps.find((s) => span / s <= 7) ?? 365 * DAY;
  const ticks = [];
  if (step >= 30 * DAY) {
    const d = new Date(lo);
    let y = d.getUTCFullYear();
    let m = d.getUTCMonth();
    const months = Math.round(step / (30 * DAY)) || 12;
    m = Math.ceil(m / months) * months;
    for (;;) {
      const t = Date.UTC(y + Math.floor(m / 12), m % 12, 1);
      if (t > hi) break;
      if (t >= lo) ticks.push(t);
      m += months;
    }
  } else {
    for (let t = Math.ceil(lo / step) * step; t <= hi; t += step) ticks.push(t);
  }
  const fmt = (t) => {
    const iso = new Date(t).toISOString();
    if (step >= 30 * DAY) return iso.slice(0, 7);
    if (step >= DAY) return iso.slice(0, 10);
    return iso.slice(5, 16).replace("T", " ");
  };
  return { ticks, fmt };
}

/** Ranges of the finite values in several arrays, padded a little. */
function extent(arrays, { log = false, pad = 0.04, includeZero = false } = {}) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const arr of arrays) {
    for (const v of arr) {
      if (!finite(v) || (log && v <= 0)) continue;
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
  }
  if (!finite(lo)) return null;
  if (includeZero && !log) {
    lo = Math.min(lo, 0);
    hi = Math.max(hi, 0);
  }
  if (log) {
    if (hi <= lo) {
      lo /= 2;
      hi *= 2;
    }
    return [lo / (hi / lo) ** pad, hi * (hi / lo) ** pad];
  }
  if (hi <= lo) {
    const d = Math.abs(lo) * 0.01 || 1;
    return [lo - d, hi + d];
  }
  const d = (hi - lo) * pad;
  return [includeZero && lo === 0 ? 0 : lo - d, hi + d];
}

function makeScale(domain, range, log) {
  const [d0, d1] = domain;
  const [r0, r1] = range;
  if (log) {
    const l0 = Math.log10(d0);
    const l1 = Math.log10(d1);
    return (v) => r0 + ((Math.log10(v) - l0) / (l1 - l0)) * (r1 - r0);
  }
  return (v) => r0 + ((v - d0) / (d1 - d0)) * (r1 - r0);
}

function emptyBox(container, text, cls = "plot-empty") {
  const div = document.createElement("div");
  div.className = cls;
  div.textContent = text;
  container.appendChild(div);
  return div;
}

function tooltip() {
  let tip = document.getElementById("plot-tooltip");
  if (!tip) {
    tip = document.createElement("div");
    tip.id = "plot-tooltip";
    tip.className = "tooltip";
    document.body.appendChild(tip);
  }
  return tip;
}

/**
 * An x-y plot.
 *
 * opts: {title, xlabel, ylabel, xtype: "linear"|"time", ytype: "linear"|"log",
 *   width, height, includeZeroY,
 *   series: [{label, color, x: [], y: [], yerr?: [], mode: "line"|"points", dash?}],
 *   vlines: [{x, label, color, dash, band?: [lo, hi]}], hlines: [{y, label, color, dash}],
 *   hint?: (seriesIdx, i) => string,
 *   emptyText}
 * Returns the <svg> (or the empty-state element).
 */
export function xyPlot(container, opts) {
  const width = opts.width ?? 560;
  const height = opts.height ?? 260;
  const m = { l: 64, r: 14, t: opts.title ? 26 : 10, b: 42 };
  const series = opts.series ?? [];
  const vlines = opts.vlines ?? [];
  const logY = opts.ytype === "log";
  const ys = [];
  for (const s of series) {
    ys.push(s.y);
    if (s.yerr) {
      ys.push(s.y.map((v, i) => (finite(v) && finite(s.yerr[i]) ? v + s.yerr[i] : null)));
      ys.push(s.y.map((v, i) => (finite(v) && finite(s.yerr[i]) ? v - s.yerr[i] : null)));
    }
  }
  for (const hl of opts.hlines ?? []) ys.push([hl.y]);
  const xs = series.map((s) => s.x);
  if (opts.vlinesInRange !== false) {
    xs.push(vlines.flatMap((v) => [v.x, ...(v.band ?? [])]));
  }
  let xDom = opts.xdomain ?? extent(xs, { pad: 0.02 });
  if (xDom && opts.xtype === "time" && xDom[1] - xDom[0] < 2 * 3600e3) {
    // one point in time (or a few within an hour): a day around it
    const mid = (xDom[0] + xDom[1]) / 2;
    xDom = [mid - DAY / 2, mid + DAY / 2];
  }
  let yDom = opts.ydomain ?? extent(ys, { log: logY, includeZero: opts.includeZeroY });
  if (yDom && logY && opts.robustLog) {
    // a log axis from the 1st percentile: a near-zero DC bin must not squash the peaks
    const pos = ys.flat().filter((v) => finite(v) && v > 0).sort((a, b) => a - b);
    const p1 = pos[Math.floor(pos.length * 0.01)];
    if (p1 > yDom[0]) yDom = [p1 / 3, yDom[1]];
  }
  const wrap = document.createElement("figure");
  wrap.className = "plot";
  if (opts.id) wrap.id = opts.id;
  container.appendChild(wrap);
  if (!xDom || !yDom) {
    if (opts.title) {
      const cap = document.createElement("figcaption");
      cap.textContent = opts.title;
      wrap.appendChild(cap);
    }
    emptyBox(wrap, opts.emptyText ?? "no data");
    return wrap;
  }
  const svg = svgEl("svg", {
    viewBox: `0 0 ${width} ${height}`,
    width: "100%",
    class: "xy",
    role: "img",
    "aria-label": opts.title ?? "",
  });
  wrap.appendChild(svg);
  const X = makeScale(xDom, [m.l, width - m.r], false);
  const Y = makeScale(yDom, [height - m.b, m.t], logY);
  const clipId = `clip${Math.random().toString(36).slice(2, 9)}`;
  const defs = svgEl("defs", {}, svg);
  svgEl("rect", { x: m.l, y: m.t, width: width - m.l - m.r, height: height - m.t - m.b }, svgEl("clipPath", { id: clipId }, defs));

  // axes and grid
  const gAx = svgEl("g", { class: "axes" }, svg);
  svgEl("rect", { x: m.l, y: m.t, width: width - m.l - m.r, height: height - m.t - m.b, class: "frame" }, gAx);
  let xt;
  if (opts.xtype === "time") {
    const { ticks, fmt } = timeTicks(xDom[0], xDom[1]);
    xt = ticks.map((t) => [t, fmt(t)]);
  } else {
    const { ticks, step } = niceTicks(xDom[0], xDom[1], Math.round((width - m.l - m.r) / 80));
    xt = ticks.map((t) => [t, fmtTick(t, step)]);
  }
  for (const [t, label] of xt) {
    const x = X(t);
    svgEl("line", { x1: x, x2: x, y1: m.t, y2: height - m.b, class: "grid" }, gAx);
    svgEl("text", { x, y: height - m.b + 14, class: "tick", "text-anchor": "middle" }, gAx).textContent = label;
  }
  let yt;
  if (logY) {
    yt = logTicks(yDom[0], yDom[1]).map((t) => [t, t.toExponential(0)]);
  } else {
    const { ticks, step } = niceTicks(yDom[0], yDom[1], Math.round((height - m.t - m.b) / 40));
    yt = ticks.map((t) => [t, fmtTick(t, step)]);
  }
  for (const [t, label] of yt) {
    const y = Y(t);
    svgEl("line", { x1: m.l, x2: width - m.r, y1: y, y2: y, class: "grid" }, gAx);
    svgEl("text", { x: m.l - 5, y: y + 4, class: "tick", "text-anchor": "end" }, gAx).textContent = label;
  }
  if (opts.xlabel) {
    svgEl("text", { x: (m.l + width - m.r) / 2, y: height - 6, class: "label", "text-anchor": "middle" }, gAx).textContent = opts.xlabel;
  }
  if (opts.ylabel) {
    svgEl("text", {
      x: -(m.t + height - m.b) / 2, y: 14, class: "label", "text-anchor": "middle", transform: "rotate(-90)",
    }, gAx).textContent = opts.ylabel;
  }
  if (opts.title) {
    svgEl("text", { x: m.l, y: 16, class: "title" }, gAx).textContent = opts.title;
  }

  const plotArea = svgEl("g", { "clip-path": `url(#${clipId})` }, svg);
  // vertical markers (identified / predicted peaks)
  for (const v of vlines) {
    const g = svgEl("g", { class: `vline ${v.cls ?? ""}`.trim(), "data-x": v.x }, plotArea);
    if (v.band && finite(v.band[0]) && finite(v.band[1])) {
      const x0 = X(v.band[0]);
      const x1 = X(v.band[1]);
      svgEl("rect", { x: Math.min(x0, x1), y: m.t, width: Math.max(1, Math.abs(x1 - x0)), height: height - m.t - m.b, fill: v.color, opacity: 0.15 }, g);
    }
    const x = X(v.x);
    svgEl("line", { x1: x, x2: x, y1: m.t, y2: height - m.b, stroke: v.color, "stroke-dasharray": v.dash ?? null, "stroke-width": 1.3 }, g);
    if (v.label) {
      svgEl("text", { x: x + 3, y: m.t + 11 + (v.labelRow ?? 0) * 11, class: "vlabel", fill: v.color }, g).textContent = v.label;
    }
  }

  // horizontal references (e.g. the model's frequency)
  for (const hl of opts.hlines ?? []) {
    if (!finite(hl.y)) continue;
    const y = Y(hl.y);
    const g = svgEl("g", { class: "hline", "data-y": hl.y }, plotArea);
    svgEl("line", { x1: m.l, x2: width - m.r, y1: y, y2: y, stroke: hl.color ?? "#555", "stroke-dasharray": hl.dash ?? "5 3", "stroke-width": 1.2 }, g);
    const ly = y - m.t < 14 ? y + 11 : y - 3; // below the line when it is near the top
    if (hl.label) svgEl("text", { x: width - m.r - 4, y: ly, class: "vlabel", "text-anchor": "end", fill: hl.color ?? "#555" }, g).textContent = hl.label;
  }

  // series
  const hits = [];
  series.forEach((s, si) => {
    const color = s.color ?? PALETTE[si % PALETTE.length];
    const g = svgEl("g", { class: "series", "data-label": s.label ?? "" }, plotArea);
    if (s.yerr) {
      let d = "";
      for (let i = 0; i < s.x.length; i++) {
        const x = s.x[i];
        const y = s.y[i];
        const e = s.yerr[i];
        if (!finite(x) || !finite(y) || !finite(e) || e <= 0) continue;
        const lo = logY ? Math.max(y - e, yDom[0]) : y - e;
        d += `M${X(x).toFixed(1)} ${Y(lo).toFixed(1)}V${Y(y + e).toFixed(1)}`;
      }
      if (d) svgEl("path", { d, class: "err", stroke: color }, g);
    }
    if (s.mode === "points") {
      let d = "";
      for (let i = 0; i < s.x.length; i++) {
        const x = s.x[i];
        const y = s.y[i];
        if (!finite(x) || !finite(y) || (logY && y <= 0)) continue;
        const px = X(x);
        const py = Y(y);
        d += `M${px.toFixed(1)} ${py.toFixed(1)}h0`;
        hits.push([px, py, si, i]);
      }
      svgEl("path", { d: d || "M0 0", class: "pts", stroke: color, "data-series": s.label ?? "" }, g);
    } else {
      let d = "";
      let pen = false;
      for (let i = 0; i < s.x.length; i++) {
        const x = s.x[i];
        const y = s.y[i];
        if (!finite(x) || !finite(y) || (logY && y <= 0)) {
          pen = false;
          continue;
        }
        const px = X(x);
        const py = Y(y);
        d += `${pen ? "L" : "M"}${px.toFixed(1)} ${py.toFixed(1)}`;
        pen = true;
        if (s.hover !== false) hits.push([px, py, si, i]);
      }
      svgEl("path", { d: d || "M0 0", class: "line", stroke: color, "stroke-dasharray": s.dash ?? null, "data-series": s.label ?? "" }, g);
    }
  });

  // legend
  const labelled = series.filter((s) => s.label);
  const legendItems = [...labelled.map((s) => ({ label: s.label, color: s.color ?? PALETTE[series.indexOf(s) % PALETTE.length], dash: s.dash, mode: s.mode })), ...(opts.legendExtra ?? [])];
  if (legendItems.length > 1 || opts.legendExtra) {
    const lg = document.createElement("div");
    lg.className = "legend";
    for (const it of legendItems) {
      const span = document.createElement("span");
      const sw = document.createElement("i");
      sw.className = it.mode === "points" ? "sw dot" : it.dash ? "sw dash" : "sw";
      sw.style.setProperty("--c", it.color);
      span.append(sw, document.createTextNode(it.label));
      lg.appendChild(span);
    }
    wrap.appendChild(lg);
  }

  // hover: nearest point within 12 px
  if (hits.length) {
    const tip = tooltip();
    const pt = svg.createSVGPoint ? svg.createSVGPoint() : null;
    const cursor = svgEl("circle", { r: 4, class: "cursor", visibility: "hidden" }, svg);
    svg.addEventListener("mousemove", (ev) => {
      if (!pt || !svg.getScreenCTM()) return;
      pt.x = ev.clientX;
      pt.y = ev.clientY;
      const p = pt.matrixTransform(svg.getScreenCTM().inverse());
      let best = null;
      let bd = 144;
      for (const h of hits) {
        const d = (h[0] - p.x) ** 2 + (h[1] - p.y) ** 2;
        if (d < bd) {
          bd = d;
          best = h;
        }
      }
      if (!best) {
        tip.style.display = "none";
        cursor.setAttribute("visibility", "hidden");
        return;
      }
      const [px, py, si, i] = best;
      const s = series[si];
      cursor.setAttribute("cx", px);
      cursor.setAttribute("cy", py);
      cursor.setAttribute("visibility", "visible");
      const text = opts.hint
        ? opts.hint(si, i)
        : `${s.label ? `${s.label}: ` : ""}${opts.xtype === "time" ? new Date(s.x[i]).toISOString().slice(0, 16).replace("T", " ") : fmtTick(s.x[i])}, ${fmtTick(s.y[i])}`;
      tip.textContent = text;
      tip.style.display = "block";
      tip.style.left = `${ev.pageX + 12}px`;
      tip.style.top = `${ev.pageY - 10}px`;
    });
    svg.addEventListener("mouseleave", () => {
      tip.style.display = "none";
      cursor.setAttribute("visibility", "hidden");
    });
  }
  return wrap;
}

/** A perceptual colour ramp (viridis, 9 stops), t in [0, 1]. */
const VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962", "#addc30", "#fde725"];
export function ramp(t) {
  const x = Math.max(0, Math.min(1, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const f = x - i;
  const a = VIRIDIS[i];
  const b = VIRIDIS[i + 1];
  const ch = (h, k) => parseInt(h.slice(1 + 2 * k, 3 + 2 * k), 16);
  const c = [0, 1, 2].map((k) => Math.round(ch(a, k) + (ch(b, k) - ch(a, k)) * f));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

/**
 * A heat map: rows x cols of values (null = not evaluated).
 *
 * opts: {title, rows: [label], cols: [label], values: [[v]], xlabel, ylabel, unit,
 *   fmt: v => string, lowIsGood: bool, dim: [[bool]] (cells greyed, e.g. infeasible),
 *   mark: [[r, c, label]] (outlined cells), cellHint: (r, c) => string}
 */
export function heatmap(container, opts) {
  const rows = opts.rows;
  const cols = opts.cols;
  const cw = opts.cellWidth ?? 54;
  const ch = opts.cellHeight ?? 24;
  const m = { l: 76, r: 90, t: opts.title ? 30 : 10, b: opts.colSub ? 56 : 44 };
  const width = Math.max(m.l + cols.length * cw + m.r, opts.minWidth ?? 0);
  const height = m.t + rows.length * ch + m.b;
  const wrap = document.createElement("figure");
  wrap.className = "plot heat";
  if (opts.id) wrap.id = opts.id;
  container.appendChild(wrap);
  const flat = opts.values.flat().filter(finite);
  if (!flat.length) {
    emptyBox(wrap, opts.emptyText ?? "no data");
    return wrap;
  }
  let lo = Math.min(...flat);
  let hi = Math.max(...flat);
  if (hi <= lo) hi = lo + (Math.abs(lo) || 1) * 1e-6;
  const fmt = opts.fmt ?? ((v) => fmtTick(v, (hi - lo) / 100));
  const svg = svgEl("svg", { viewBox: `0 0 ${width} ${height}`, width: "100%", class: "heatmap", role: "img", "aria-label": opts.title ?? "" });
  svg.style.maxWidth = `${width * 1.25}px`;
  wrap.appendChild(svg);
  if (opts.title) svgEl("text", { x: m.l, y: 18, class: "title" }, svg).textContent = opts.title;
  const tip = tooltip();
  rows.forEach((rl, r) => {
    svgEl("text", { x: m.l - 6, y: m.t + r * ch + ch / 2 + 4, class: "tick", "text-anchor": "end" }, svg).textContent = rl;
    cols.forEach((cl, c) => {
      const v = opts.values[r]?.[c];
      const x = m.l + c * cw;
      const y = m.t + r * ch;
      if (!finite(v)) {
        svgEl("rect", { x, y, width: cw - 1, height: ch - 1, class: "nocell" }, svg);
        return;
      }
      let t = (v - lo) / (hi - lo);
      if (opts.lowIsGood) t = 1 - t;
      const dim = opts.dim?.[r]?.[c];
      const rect = svgEl("rect", {
        x, y, width: cw - 1, height: ch - 1, fill: dim ? "#e2e4e7" : ramp(t), class: dim ? "cell dim" : "cell",
        "data-row": r, "data-col": c, "data-value": v,
      }, svg);
      const txt = svgEl("text", { x: x + cw / 2, y: y + ch / 2 + 4, class: "cellv", "text-anchor": "middle", fill: dim ? "#8a9097" : t > 0.55 ? "#111" : "#fff" }, svg);
      txt.textContent = fmt(v);
      rect.addEventListener("mousemove", (ev) => {
        tip.textContent = opts.cellHint ? opts.cellHint(r, c) : `${rl}, ${cl}: ${fmt(v)} ${opts.unit ?? ""}`;
        tip.style.display = "block";
        tip.style.left = `${ev.pageX + 12}px`;
        tip.style.top = `${ev.pageY - 10}px`;
      });
      rect.addEventListener("mouseleave", () => {
        tip.style.display = "none";
      });
    });
  });
  cols.forEach((cl, c) => {
    svgEl("text", { x: m.l + c * cw + cw / 2, y: m.t + rows.length * ch + 14, class: "tick", "text-anchor": "middle" }, svg).textContent = cl;
    if (opts.colSub?.[c] != null) {
      svgEl("text", { x: m.l + c * cw + cw / 2, y: m.t + rows.length * ch + 26, class: "tick sub", "text-anchor": "middle" }, svg).textContent = opts.colSub[c];
    }
  });
  for (const [r, c, label] of opts.mark ?? []) {
    svgEl("rect", { x: m.l + c * cw - 1, y: m.t + r * ch - 1, width: cw + 1, height: ch + 1, class: "mark" }, svg);
    if (label) svgEl("text", { x: m.l + c * cw + cw - 3, y: m.t + r * ch + 9, class: "marklabel", "text-anchor": "end" }, svg).textContent = label;
  }
  if (opts.xlabel) svgEl("text", { x: m.l + (cols.length * cw) / 2, y: height - 8, class: "label", "text-anchor": "middle" }, svg).textContent = opts.xlabel;
  if (opts.ylabel) {
    svgEl("text", { x: -(m.t + (rows.length * ch) / 2), y: 14, class: "label", "text-anchor": "middle", transform: "rotate(-90)" }, svg).textContent = opts.ylabel;
  }
  // colour bar
  const bx = m.l + cols.length * cw + 16;
  const bh = rows.length * ch;
  const nSteps = 24;
  for (let k = 0; k < nSteps; k++) {
    const t = 1 - k / (nSteps - 1);
    svgEl("rect", { x: bx, y: m.t + (k * bh) / nSteps, width: 12, height: bh / nSteps + 0.5, fill: ramp(opts.lowIsGood ? 1 - t : t) }, svg);
  }
  svgEl("text", { x: bx + 16, y: m.t + 9, class: "tick" }, svg).textContent = fmt(hi);
  svgEl("text", { x: bx + 16, y: m.t + bh, class: "tick" }, svg).textContent = fmt(lo);
  if (opts.unit) svgEl("text", { x: bx, y: m.t + bh + 16, class: "tick" }, svg).textContent = opts.unit;
  return wrap;
}

/**
 * Horizontal bars, one group per item, one bar per value in the group.
 *
 * opts: {title, items: [{label, values: [v], errors?: [e]}], keys: [legend label],
 *   unit, fmt, fmtErr, suffix (after value ± error), colors}
 */
export function barChart(container, opts) {
  const items = opts.items;
  const keys = opts.keys ?? [""];
  const bh = opts.barHeight ?? 14;
  const gh = keys.length * bh + 8;
  const hasErr = items.some((it) => (it.errors ?? []).some((e) => finite(e) && e > 0));
  const m = { l: opts.labelWidth ?? 170, r: hasErr ? 120 : 70, t: opts.title ? 28 : 8, b: 34 };
  const width = opts.width ?? 560;
  const height = m.t + items.length * gh + m.b;
  const wrap = document.createElement("figure");
  wrap.className = "plot bars";
  if (opts.id) wrap.id = opts.id;
  container.appendChild(wrap);
  const vals = items.flatMap((it) => it.values.map((v, k) => (finite(v) ? v + (it.errors?.[k] ?? 0) : null)));
  const vals2 = items.flatMap((it) => it.values.map((v, k) => (finite(v) ? v - (it.errors?.[k] ?? 0) : null)));
  const dom = extent([vals, vals2], { includeZero: true, pad: 0.05 });
  if (!items.length || !dom) {
    emptyBox(wrap, opts.emptyText ?? "no data");
    return wrap;
  }
  const svg = svgEl("svg", { viewBox: `0 0 ${width} ${height}`, width: "100%", class: "barchart", role: "img", "aria-label": opts.title ?? "" });
  svg.style.maxWidth = `${Math.round(width * 1.15)}px`;
  wrap.appendChild(svg);
  const X = makeScale(dom, [m.l, width - m.r], false);
  if (opts.title) svgEl("text", { x: 8, y: 18, class: "title" }, svg).textContent = opts.title;
  const { ticks, step } = niceTicks(dom[0], dom[1], 5);
  for (const t of ticks) {
    svgEl("line", { x1: X(t), x2: X(t), y1: m.t, y2: height - m.b, class: t === 0 ? "zero" : "grid" }, svg);
    svgEl("text", { x: X(t), y: height - m.b + 14, class: "tick", "text-anchor": "middle" }, svg).textContent = fmtTick(t, step);
  }
  if (opts.unit) svgEl("text", { x: (m.l + width - m.r) / 2, y: height - 6, class: "label", "text-anchor": "middle" }, svg).textContent = opts.unit;
  const colors = opts.colors ?? PALETTE;
  const fmt = opts.fmt ?? ((v) => fmtTick(v, step / 10));
  items.forEach((it, i) => {
    const y0 = m.t + i * gh + 4;
    svgEl("text", { x: m.l - 6, y: y0 + (keys.length * bh) / 2 + 4, class: "tick", "text-anchor": "end" }, svg).textContent = it.label;
    it.values.forEach((v, k) => {
      if (!finite(v)) return;
      const x0 = X(0);
      const x1 = X(v);
      const y = y0 + k * bh;
      svgEl("rect", { x: Math.min(x0, x1), y, width: Math.max(1, Math.abs(x1 - x0)), height: bh - 2, fill: colors[k % colors.length], class: "bar", "data-value": v }, svg);
      const e = it.errors?.[k];
      if (finite(e) && e > 0) {
        svgEl("path", { d: `M${X(v - e)} ${y + bh / 2 - 1}H${X(v + e)}`, class: "err", stroke: "#222" }, svg);
      }
      const label = `${fmt(v)}${finite(e) && e > 0 ? ` ± ${(opts.fmtErr ?? fmt)(e)}` : ""}${opts.suffix ?? ""}`;
      svgEl("text", { x: Math.max(x0, x1) + 4 + (finite(e) ? Math.abs(X(v + e) - X(v)) : 0), y: y + bh - 4, class: "tick" }, svg).textContent = label;
    });
  });
  if (keys.length > 1) {
    const lg = document.createElement("div");
    lg.className = "legend";
    keys.forEach((k, i) => {
      const span = document.createElement("span");
      const sw = document.createElement("i");
      sw.className = "sw box";
      sw.style.setProperty("--c", colors[i % colors.length]);
      span.append(sw, document.createTextNode(k));
      lg.appendChild(span);
    });
    wrap.appendChild(lg);
  }
  return wrap;
}
