// 3-D frame drawing: orthographic projection with drag-to-rotate (z up, base frame F_b).
//
// Points come from the service only: the definition's exit points A_i and frame box, and the
// geometry at the pose (POST /robots/{id}/geometry): effective exit points A'_i and the anchors
// R b_i, drawn at p + R b_i. The platform is drawn by joining each anchor to its nearest
// anchors (distances are the same in F_p and F_b), so no rotation is computed here. A point
// mass is one point (its cables meet there); a planar robot is drawn in its plane (the flat
// frame box, seen from above at first). Sagging cables (catenary robots) are drawn as the
// curves of sag.js when the scene has them, straight chords otherwise. The cell's obstacles
// (obstacles.js) are drawn as their outlines; the cables are coloured by their tension or, when
// the scene says so, by their clearance at the pose (POST /robots/{id}/clearance).

import { CLEARANCE_COLOURS, clearanceClass, hull2d, polygonD } from "./obstacles.js";
import { clear, el } from "./svg.js";

const W = 640;
const H = 480;

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function dist(a, b) { const d = sub(a, b); return Math.hypot(d[0], d[1], d[2]); }

/** Pairs (i, j) joining each anchor to its three nearest others (deduplicated). */
export function platformEdges(anchors) {
  const n = anchors.length;
  const seen = new Set();
  const edges = [];
  for (let i = 0; i < n; i++) {
    const order = [...Array(n).keys()].filter((j) => j !== i)
      .sort((a, b) => dist(anchors[i], anchors[a]) - dist(anchors[i], anchors[b]));
    for (const j of order.slice(0, Math.min(3, n - 1))) {
      if (dist(anchors[i], anchors[j]) < 1e-9) continue;
      const key = i < j ? `${i}-${j}` : `${j}-${i}`;
      if (!seen.has(key)) { seen.add(key); edges.push([i, j]); }
    }
  }
  return edges;
}

/** Colour of a tension between its bounds: green (t_min) -> amber -> red (t_max). */
export function tensionColour(t, lo, hi) {
  if (t === null || t === undefined || !Number.isFinite(t)) return "#90a4ae";
  const r = Math.max(0, Math.min(1, (t - lo) / ((hi - lo) || 1)));
  const c0 = [46, 125, 50]; const c1 = [249, 168, 37]; const c2 = [198, 40, 40];
  const [a, b, f] = r < 0.5 ? [c0, c1, r * 2] : [c1, c2, (r - 0.5) * 2];
  const mix = a.map((v, k) => Math.round(v + (b[k] - v) * f));
  return `rgb(${mix[0]},${mix[1]},${mix[2]})`;
}

export class FrameView {
  constructor(svg) {
    this.svg = svg;
    this.yaw = -0.75;
    this.pitch = 0.32;
    this.zoom = 1;
    this.scene = null;
    let drag = null;
    svg.addEventListener("pointerdown", (e) => {
      drag = { x: e.clientX, y: e.clientY, yaw: this.yaw, pitch: this.pitch };
      svg.setPointerCapture(e.pointerId);
      svg.classList.add("dragging");
    });
    svg.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.yaw = drag.yaw + (e.clientX - drag.x) * 0.01;
      this.pitch = Math.max(-1.5, Math.min(1.5, drag.pitch + (e.clientY - drag.y) * 0.01));
      this.draw();
    });
    const end = () => { drag = null; svg.classList.remove("dragging"); };
    svg.addEventListener("pointerup", end);
    svg.addEventListener("pointercancel", end);
    svg.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.zoom = Math.max(0.3, Math.min(5, this.zoom * (e.deltaY < 0 ? 1.1 : 1 / 1.1)));
      this.draw();
    }, { passive: false });
  }

  /** The default view for a robot of `motion`: a planar robot from above (its plane), the
   * others from the side. */
  setMotion(motion) {
    this.motion = motion;
    this.yaw = motion === "planar" ? -0.35 : -0.75;
    this.pitch = motion === "planar" ? 1.1 : 0.32;
    this.zoom = 1;
    this.svg.dataset.motion = motion;
  }

  /**
   * scene: { exits: (m,3) A_i, box: {min, max} | null, pose: (6), geometry: GeometryResponse |
   * null, platformAnchors: (m,3) b_i, tensions: (m) | null, tMin: (m), tMax: (m),
   * sag: (m) curves of sag.js | null (catenary cables), obstacles: [{name, shape, points,
   * edges}] (obstacles.js), colourBy: "tension" | "clearance", clearance: (m) {value [m],
   * label} | null, margin [m] }
   */
  set(scene) {
    this.scene = scene;
    if (!this.edgesFor || this.edgesFor !== scene.platformAnchors) {
      this.edges = platformEdges(scene.platformAnchors);
      this.edgesFor = scene.platformAnchors;
      const pts = [...scene.exits];
      if (scene.box) pts.push(scene.box.min, scene.box.max);
      for (const ob of scene.obstacles || []) pts.push(...ob.points);
      const lo = [0, 1, 2].map((k) => Math.min(...pts.map((p) => p[k])));
      const hi = [0, 1, 2].map((k) => Math.max(...pts.map((p) => p[k])));
      this.centre = lo.map((v, k) => (v + hi[k]) / 2);
      this.radius = Math.max(0.05, dist(lo, hi) / 2);
    }
    this.draw();
  }

  project(p) {
    const [x, y, z] = sub(p, this.centre);
    const cy = Math.cos(this.yaw); const sy = Math.sin(this.yaw);
    const cp = Math.cos(this.pitch); const sp = Math.sin(this.pitch);
    const x1 = cy * x - sy * y;
    const y1 = sy * x + cy * y;
    const up = y1 * sp + z * cp;
    const s = (0.55 * Math.min(W, H) / this.radius) * this.zoom;
    return [W / 2 + s * x1, H / 2 - s * up];
  }

  line(a, b, attrs) {
    const [x1, y1] = this.project(a);
    const [x2, y2] = this.project(b);
    return el("line", { x1, y1, x2, y2, ...attrs }, this.svg);
  }

  draw() {
    const svg = this.svg;
    clear(svg);
    const sc = this.scene;
    if (!sc) return;
    if (sc.box) this.drawBox(sc.box);
    const o = [0, 0, sc.box ? sc.box.min[2] : 0];
    const len = this.radius * 0.18;
    this.line(o, [o[0] + len, o[1], o[2]], { class: "axis-x" });
    this.line(o, [o[0], o[1] + len, o[2]], { class: "axis-y" });
    this.line(o, [o[0], o[1], o[2] + len], { class: "axis-z" });
    for (const ob of sc.obstacles || []) this.drawObstacle(ob);
    const g = sc.geometry;
    const p = sc.pose.slice(0, 3);
    if (g) {
      const anchors = g.anchors.map((a) => [p[0] + a[0], p[1] + a[1], p[2] + a[2]]);
      g.exit_points.forEach((a, i) => {
        const t = sc.tensions ? sc.tensions[i] : null;
        const cl = sc.clearance ? sc.clearance[i] : null;
        const byClearance = sc.colourBy === "clearance";
        const stroke = byClearance
          ? CLEARANCE_COLOURS[clearanceClass(cl ? cl.value : null, sc.margin || 0)]
          : tensionColour(t, sc.tMin[i], sc.tMax[i]);
        const curve = sc.sag ? sc.sag[i] : null;
        if (curve && !curve.straight) {
          const d = curve.points.map((q, k) => {
            const [x, y] = this.project(q);
            return `${k ? "L" : "M"}${x.toFixed(2)},${y.toFixed(2)}`;
          }).join(" ");
          el("path", { d, class: "cable-sag", stroke, "data-cable": i + 1,
            "data-sag": curve.sag.toFixed(6),
            "data-answer-sag": curve.answerSag === null ? "" : curve.answerSag.toFixed(6) }, svg);
          el("title", {}, svg.lastChild, `cable ${i + 1}: mid-span sag ${curve.sag.toFixed(3)} m`
            + (curve.answerSag === null ? "" : ` (answer: ${curve.answerSag.toFixed(3)} m)`));
        } else {
          this.line(a, anchors[i], { class: "cable-line", stroke, "data-cable": i + 1 });
        }
        const node = svg.lastChild;
        if (cl && cl.value !== null) {
          node.setAttribute("data-clearance", cl.value.toFixed(6));
          el("title", {}, node, `cable ${i + 1}: clearance ${(1000 * cl.value).toFixed(2)} mm`
            + ` (${cl.label})`);
        }
      });
      for (const [i, j] of this.edges) this.line(anchors[i], anchors[j], { class: "platform-edge" });
      anchors.forEach((b, i) => {
        const [x, y] = this.project(b);
        el("circle", { cx: x, cy: y, r: 3.5, class: "anchor-pt" }, svg);
        el("title", {}, svg.lastChild, `B${i + 1} = [${b.map((v) => v.toFixed(3)).join(", ")}] m`);
      });
      const [cx, cy] = this.project(p);
      if (this.motion === "point_mass") {
        el("circle", { cx, cy, r: 6, class: "platform-pt" }, svg);
        el("title", {}, svg.lastChild, `point mass at [${p.map((v) => v.toFixed(3)).join(", ")}] m`);
      }
      el("circle", { cx, cy, r: 3, class: "centre-pt" }, svg);
    }
    sc.exits.forEach((a, i) => {
      const [x, y] = this.project(a);
      el("circle", { cx: x, cy: y, r: 5, class: "exit-pt" }, svg);
      el("title", {}, svg.lastChild, `A${i + 1} = [${a.map((v) => v.toFixed(3)).join(", ")}] m`);
      el("text", { x: x + 7, y: y - 6, class: "tick" }, svg, `A${i + 1}`);
    });
  }

  /** An obstacle's outline (the hull of its projected surface points) and its edges. */
  drawObstacle(ob) {
    const flat = ob.points.map((q) => this.project(q));
    const d = polygonD(hull2d(flat));
    el("path", { d, class: "obstacle", "data-obstacle": ob.name, "data-shape": ob.shape }, this.svg);
    el("title", {}, this.svg.lastChild, `obstacle ${ob.name} (${ob.shape})`);
    for (const [i, j] of ob.edges) {
      el("line", { x1: flat[i][0], y1: flat[i][1], x2: flat[j][0], y2: flat[j][1],
        class: "obstacle-edge" }, this.svg);
    }
    const c = flat.reduce((acc, q) => [acc[0] + q[0] / flat.length, acc[1] + q[1] / flat.length], [0, 0]);
    el("text", { x: c[0], y: c[1], class: "obstacle-label", "text-anchor": "middle" }, this.svg, ob.name);
  }

  drawBox(box) {
    const [a, b] = [box.min, box.max];
    const c = (i, j, k) => [i ? b[0] : a[0], j ? b[1] : a[1], k ? b[2] : a[2]];
    const n = 6;
    for (let s = 1; s < n; s++) {  // floor grid
      const fx = a[0] + ((b[0] - a[0]) * s) / n;
      const fy = a[1] + ((b[1] - a[1]) * s) / n;
      this.line([fx, a[1], a[2]], [fx, b[1], a[2]], { class: "floor" });
      this.line([a[0], fy, a[2]], [b[0], fy, a[2]], { class: "floor" });
    }
    const edges = [
      [c(0, 0, 0), c(1, 0, 0)], [c(0, 1, 0), c(1, 1, 0)], [c(0, 0, 1), c(1, 0, 1)], [c(0, 1, 1), c(1, 1, 1)],
      [c(0, 0, 0), c(0, 1, 0)], [c(1, 0, 0), c(1, 1, 0)], [c(0, 0, 1), c(0, 1, 1)], [c(1, 0, 1), c(1, 1, 1)],
      [c(0, 0, 0), c(0, 0, 1)], [c(1, 0, 0), c(1, 0, 1)], [c(0, 1, 0), c(0, 1, 1)], [c(1, 1, 0), c(1, 1, 1)],
    ];
    for (const [p, q] of edges) this.line(p, q, { class: "frame-edge" });
    if (this.motion === "planar") {
      const [x, y] = this.project([b[0], a[1], a[2]]);
      el("text", { x: x + 6, y: y + 14, class: "tick", id: "plane-label" }, this.svg,
        `plane z = ${a[2]} m (x, y, θ)`);
    }
  }
}
