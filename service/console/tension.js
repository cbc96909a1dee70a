// Tension view: the feasible polygon in the null-space coordinates λ (POST /polygon) with the
// barycenter, the stiffness-oriented solution (SOTDA) and the ν-intermediate point, and the
// cable tensions of the applied distribution (POST /distribute) as bars against their bounds.

import { axes, clear, el, extent, fmt } from "./svg.js";

const POLY_BOX = { x: 60, y: 16, w: 440, h: 370 };

/**
 * Draw a PolygonResponse and, when given, a ring at `applied` (the λ of the distribution the
 * console applies, from POST /distribute `details.lambda`); returns the path's `d` ('' when
 * empty).
 */
export function drawPolygon(svg, poly, applied = null) {
  clear(svg);
  const pts = poly.vertices || [];
  const marks = [["bm", poly.barycenter], ["so", poly.so], ["is", poly.intermediate]]
    .filter(([, s]) => s && s.lam);
  const xs = pts.map((v) => v[0]).concat(marks.map(([, s]) => s.lam[0]));
  const ys = pts.map((v) => v[1]).concat(marks.map(([, s]) => s.lam[1]));
  if (pts.length === 0) {
    axes(svg, POLY_BOX, [0, 1], [0, 1], { xlabel: "λ₁ [N]", ylabel: "λ₂ [N]" });
    el("text", { x: POLY_BOX.x + POLY_BOX.w / 2, y: POLY_BOX.y + POLY_BOX.h / 2,
      "text-anchor": "middle", class: "empty-msg", id: "polygon-empty" }, svg,
      `no feasible tensions (${poly.status})`);
    el("path", { id: "polygon-path", d: "", class: "poly" }, svg);
    return "";
  }
  const { X, Y } = axes(svg, POLY_BOX, extent(xs, 0.08), extent(ys, 0.08),
    { xlabel: "λ₁ [N]", ylabel: "λ₂ [N]", equal: true });
  const d = pts.map((v, i) => `${i ? "L" : "M"}${X(v[0]).toFixed(2)},${Y(v[1]).toFixed(2)}`)
    .join(" ") + (pts.length > 2 ? " Z" : "");
  el("path", { id: "polygon-path", d, class: "poly" }, svg);
  pts.forEach((v, i) => {
    el("circle", { cx: X(v[0]), cy: Y(v[1]), r: 3, class: "poly-corner" }, svg);
    const active = (poly.active && poly.active[i]) ? poly.active[i].join(", ") : "";
    el("title", {}, svg.lastChild, `corner ${i + 1}: λ = (${fmt(v[0])}, ${fmt(v[1])}) ${active}`);
  });
  const r = { bm: 6, so: 6, is: 5 };
  const names = { bm: "barycenter", so: "SOTDA", is: `ν-intermediate (ν = ${fmt(poly.nu, 2)})` };
  for (const [k, s] of marks) {
    const [cx, cy] = [X(s.lam[0]), Y(s.lam[1])];
    if (k === "so") {
      el("rect", { x: cx - r.so, y: cy - r.so, width: 2 * r.so, height: 2 * r.so, class: "pt-so",
        id: "pt-so" }, svg);
    } else {
      el("circle", { cx, cy, r: r[k], class: `pt-${k}`, id: `pt-${k}` }, svg);
    }
    el("title", {}, svg.lastChild, `${names[k]}: λ = (${fmt(s.lam[0])}, ${fmt(s.lam[1])})`);
  }
  if (applied && applied.length === 2 && applied.every(Number.isFinite)) {
    el("circle", { cx: X(applied[0]), cy: Y(applied[1]), r: 11, class: "applied", id: "pt-applied" },
      svg);
    el("title", {}, svg.lastChild, `applied: λ = (${fmt(applied[0])}, ${fmt(applied[1])})`);
  }
  return d;
}

/**
 * Bars of `tensions` against [tMin_i, tMax_i]; `markers`: {bm, so, is} tension vectors shown as
 * ticks next to the bars. The axis spans [min(0, t_min), 1.25 t_max]: a value outside it (a
 * negative or an over-limit tension of a non-feasible state) is drawn to the edge, dashed, with
 * a triangle at the edge pointing out and its value; bars outside their band are red. `state`
 * colours every bar: "ok" (blue), "warn" (amber: not feasible, no stop asked) or "bad" (red:
 * emergency stop). `tensions` null or missing values: no bar, "—" (nothing applicable).
 */
export function drawBars(svg, tensions, tMin, tMax, markers = {}, state = "ok") {
  clear(svg);
  const m = tMax.length;
  const values = Array.from({ length: m }, (_, i) =>
    (tensions && Number.isFinite(tensions[i])) ? tensions[i] : null);
  const box = { x: 56, y: 12, w: 450, h: 260 };
  const hi = Math.max(...tMax) * 1.25;
  const lo = Math.min(0, ...tMin);
  const { Y } = axes(svg, box, [0, 1], [lo, hi], { ylabel: "tension [N]" });
  // hide the x ticks of the unit axis: cables are labelled below
  for (const t of svg.querySelectorAll("text.tick")) {
    if (Number(t.getAttribute("y")) > box.y + box.h) t.remove();
  }
  svg.classList.remove("bars-warn", "bars-bad");
  if (state !== "ok") svg.classList.add(`bars-${state}`);
  svg.dataset.state = state;
  const slot = box.w / m;
  const bw = Math.min(34, slot * 0.5);
  for (let i = 0; i < m; i++) {
    const cx = box.x + slot * (i + 0.5);
    el("rect", { x: cx - slot * 0.42, y: Y(tMax[i]), width: slot * 0.84,
      height: Math.max(0, Y(tMin[i]) - Y(tMax[i])), class: "band" }, svg);
    el("line", { x1: cx - slot * 0.42, x2: cx + slot * 0.42, y1: Y(tMin[i]), y2: Y(tMin[i]),
      class: "bound" }, svg);
    el("line", { x1: cx - slot * 0.42, x2: cx + slot * 0.42, y1: Y(tMax[i]), y2: Y(tMax[i]),
      class: "bound" }, svg);
    const t = values[i];
    el("text", { x: cx, y: box.y + box.h + 14, "text-anchor": "middle", class: "tick" }, svg,
      String(i + 1));
    if (t === null) {
      el("text", { x: cx, y: Y(0) - 4, "text-anchor": "middle", class: "tick" }, svg, "—");
      continue;
    }
    const out = !(t >= tMin[i] - 1e-6 && t <= tMax[i] + 1e-6);
    const shown = Math.min(hi, Math.max(lo, t));
    const clipped = shown !== t;
    const [y0, y1] = [Y(0), Y(shown)];
    el("rect", { x: cx - bw / 2, y: Math.min(y0, y1), width: bw, height: Math.abs(y0 - y1),
      class: "bar" + (out ? " out" : "") + (clipped ? " clipped" : ""), "data-cable": i + 1,
      "data-tension": String(t) }, svg);
    el("title", {}, svg.lastChild,
      `cable ${i + 1}: ${fmt(t, 1)} N in [${fmt(tMin[i], 1)}, ${fmt(tMax[i], 1)}] N`
      + (clipped ? " (outside the axis: drawn to its edge)" : ""));
    if (clipped) {
      const up = t > hi;
      const yE = up ? box.y : box.y + box.h;
      const d = up ? `M${cx - 7},${yE + 8} L${cx + 7},${yE + 8} L${cx},${yE} Z`
        : `M${cx - 7},${yE - 8} L${cx + 7},${yE - 8} L${cx},${yE} Z`;
      el("path", { d, class: "clip-marker", "data-cable": i + 1 }, svg);
      el("title", {}, svg.lastChild, `cable ${i + 1}: ${fmt(t, 1)} N, off the chart`);
    }
    for (const k of ["bm", "so", "is"]) {
      const v = markers[k];
      if (!v || !Number.isFinite(v[i])) continue;
      el("line", { x1: cx + bw / 2 + 2, x2: cx + bw / 2 + 10, y1: Y(v[i]), y2: Y(v[i]),
        class: `marker-${k}` }, svg);
    }
    const labelY = t >= 0 ? Math.max(box.y + 10, Y(shown) - 4) : Math.min(box.y + box.h - 2,
      Y(shown) + 12);
    el("text", { x: cx, y: clipped && t > hi ? box.y + 20 : labelY, "text-anchor": "middle",
      class: "tick" }, svg, fmt(t, 0));
  }
  if (state !== "ok") {
    el("text", { x: box.x + box.w, y: box.y - 2, "text-anchor": "end",
      class: `bars-state ${state}`, id: "bars-state" }, svg,
      state === "bad" ? "not applicable: emergency stop" : "not feasible");
  }
  el("text", { x: box.x + box.w / 2, y: box.y + box.h + 32, "text-anchor": "middle",
    class: "label" }, svg, Object.values(markers).some((v) => v)
    ? "cable  (band: [t_min, t_max]; ticks: barycenter / SOTDA / IS)"
    : "cable  (band: [t_min, t_max])");
}
