// Small SVG and formatting helpers (no inline styles: classes and presentation attributes only).

const NS = "http://www.w3.org/2000/svg";

export function el(tag, attrs = {}, parent = null, text = null) {
  const node = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v !== null && v !== undefined) node.setAttribute(k, String(v));
  }
  if (text !== null) node.textContent = text;
  if (parent) parent.appendChild(node);
  return node;
}

export function clear(node) {
  while (node.firstChild) node.removeChild(node.firstChild);
}

/** Linear map [d0, d1] -> [r0, r1]. */
export function linear(d0, d1, r0, r1) {
  const span = d1 - d0 || 1;
  const f = (v) => r0 + ((v - d0) / span) * (r1 - r0);
  f.domain = [d0, d1];
  return f;
}

/** About five round tick values covering [lo, hi]. */
export function ticks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / count;
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 2.5, 5, 10].map((s) => s * mag).find((s) => s >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
    out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return out;
}

export function fmt(v, digits = 3) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (typeof v !== "number") return String(v);
  if (v !== 0 && (Math.abs(v) >= 1e5 || Math.abs(v) < 1e-3)) return v.toExponential(2);
  return Number(v.toFixed(digits)).toString();
}

/** Fill a two-column table from [[label, value, cls?], ...]. */
export function kvTable(table, rows) {
  while (table.firstChild) table.removeChild(table.firstChild);
  for (const [k, v, cls] of rows) {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.textContent = k;
    const td = document.createElement("td");
    td.textContent = v;
    if (cls) td.className = cls;
    tr.append(th, td);
    table.appendChild(tr);
  }
}

/** A plot area with x/y axes, ticks and labels; returns the scales. */
export function axes(svg, box, xr, yr, { xlabel = "", ylabel = "", equal = false } = {}) {
  let [x0, x1] = xr;
  let [y0, y1] = yr;
  if (equal) {
    const sx = (x1 - x0) / box.w;
    const sy = (y1 - y0) / box.h;
    const s = Math.max(sx, sy) || 1;
    const cx = (x0 + x1) / 2;
    const cy = (y0 + y1) / 2;
    x0 = cx - (s * box.w) / 2; x1 = cx + (s * box.w) / 2;
    y0 = cy - (s * box.h) / 2; y1 = cy + (s * box.h) / 2;
  }
  const X = linear(x0, x1, box.x, box.x + box.w);
  const Y = linear(y0, y1, box.y + box.h, box.y);
  for (const t of ticks(x0, x1)) {
    el("line", { x1: X(t), x2: X(t), y1: box.y, y2: box.y + box.h, class: "gridline" }, svg);
    el("text", { x: X(t), y: box.y + box.h + 14, "text-anchor": "middle", class: "tick" }, svg,
      fmt(t));
  }
  for (const t of ticks(y0, y1)) {
    el("line", { x1: box.x, x2: box.x + box.w, y1: Y(t), y2: Y(t), class: "gridline" }, svg);
    el("text", { x: box.x - 4, y: Y(t) + 4, "text-anchor": "end", class: "tick" }, svg, fmt(t));
  }
  el("rect", { x: box.x, y: box.y, width: box.w, height: box.h, class: "axis" }, svg);
  if (xlabel) {
    el("text", { x: box.x + box.w / 2, y: box.y + box.h + 30, "text-anchor": "middle",
      class: "label" }, svg, xlabel);
  }
  if (ylabel) {
    el("text", { x: 12, y: box.y + box.h / 2, "text-anchor": "middle", class: "label",
      transform: `rotate(-90 12 ${box.y + box.h / 2})` }, svg, ylabel);
  }
  return { X, Y };
}

export function extent(values, pad = 0) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    if (v === null || v === undefined || !Number.isFinite(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!Number.isFinite(lo)) return [0, 1];
  if (hi - lo < 1e-12) { lo -= 0.5; hi += 0.5; }
  const p = (hi - lo) * pad;
  return [lo - p, hi + p];
}

export function polyline(points) {
  return points.map(([x, y]) => `${x.toFixed(1)},${y.toFixed(1)}`).join(" ");
}
