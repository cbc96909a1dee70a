// Emergency-stop planner: strategy and limits, from the current pose moving at a set speed
// (POST /robots/{id}/emergency-stop with include_samples); stop distance and time, and the speed,
// travel and tension profiles when the plan has samples.

import { api } from "./api.js";
import { S } from "./state.js";
import { axes, el, extent, fmt, kvTable, polyline } from "./svg.js";

const $ = (id) => document.getElementById(id);

export class EstopView {
  constructor(ctx) {
    this.ctx = ctx;
    $("es-plan").addEventListener("click", () => this.plan());
    $("es-strategy").addEventListener("change", () => {
      $("es-window").disabled = $("es-strategy").value !== "window";
    });
  }

  request() {
    const speed = Number($("es-speed").value) || 0;
    const k = ["x", "y", "z"].indexOf($("es-dir").value);
    const twist = [0, 0, 0, 0, 0, 0];
    twist[k] = speed;
    const body = {
      state: { pose: S.pose, twist }, strategy: $("es-strategy").value,
      max_jerk: Number($("es-jerk").value), max_acceleration: Number($("es-acc").value),
      model: S.model, feasibility: true, include_samples: true,
    };
    if (body.strategy === "window") body.window = Number($("es-window").value);
    return body;
  }

  async plan() {
    if (!S.robot) return;
    try {
      const res = await api(`/robots/${encodeURIComponent(S.robot.id)}/emergency-stop`,
        { method: "POST", body: this.request() });
      this.show(res);
    } catch (err) {
      this.ctx.notice("emergency stop: " + this.ctx.describe(err));
    }
  }

  show(res) {
    const ok = res.status === "feasible" || res.status === "not_checked";
    const rows = [
      ["strategy", res.strategy],
      ["status", res.status, ok ? "good" : "bad"],
      ["stop distance", `${fmt(res.stop_distance * 1000, 1)} mm`],
      ["stop time", `${fmt(res.stop_time * 1000, 0)} ms`],
      ["peak deceleration [m/s²]", fmt(res.peak_deceleration, 2)],
      ["limits used (jerk, accel.)", `${fmt(res.max_jerk)} m/s³, ${fmt(res.max_acceleration)} m/s²`
        + (res.scale !== 1 ? ` (scale ${fmt(res.scale)})` : "")],
      ["tensions along the stop", res.feasibility, res.feasibility === "infeasible" ? "bad" : ""],
      ["min. tension margin [N]", fmt(res.min_margin, 1)],
      ["stop pose", res.stop_pose.map((v) => fmt(v)).join(", ")],
    ];
    if (res.window_met !== null && res.window_met !== undefined) {
      rows.push(["window met", res.window_met ? "yes" : "no", res.window_met ? "good" : "bad"]);
    }
    if (res.worst_time !== null && res.worst_time !== undefined) {
      rows.push(["worst tension sample", `t = ${fmt(res.worst_time * 1000, 0)} ms`
        + (res.worst_cable ? `, cable ${res.worst_cable}` : "")]);
    }
    for (const v of res.violations || []) rows.push(["violation", v, "bad"]);
    if (res.hold) rows.push(["hold tensions", res.hold.feasible ? "feasible" : "none"]);
    if (res.message) rows.push(["message", res.message]);
    kvTable($("es-table"), rows);
    $("es-table").dataset.distance = String(res.stop_distance);
    this.ctx.setBanner("estop", ok ? null
      : `stop plan ${res.status.toUpperCase()} (${res.strategy})` + (res.message ? `: ${res.message}` : ""));
    this.plot(res.samples);
  }

  plot(s) {
    const svg = $("es-svg");
    svg.replaceChildren();
    if (!s || !s.time || s.time.length < 2) {
      el("text", { x: 280, y: 200, "text-anchor": "middle", class: "label" }, svg,
        "no sampled profile for this strategy");
      return;
    }
    const t = s.time;
    const p0 = s.pose[0];
    const speed = s.twist.map((v) => Math.hypot(v[0], v[1], v[2]));
    const travel = s.pose.map((p) => 1000 * Math.hypot(p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]));
    const tr = extent(t);
    const panels = [
      { y: 10, label: "speed [m/s]", series: [speed] },
      { y: 145, label: "travel [mm]", series: [travel] },
      { y: 280, label: "tension [N]", series: transpose(s.tensions), bounds: true },
    ];
    for (const p of panels) {
      const box = { x: 64, y: p.y, w: 476, h: 100 };
      const flat = p.series.flat().concat(p.bounds ? [...S.tMin, ...S.tMax] : []);
      const { X, Y } = axes(svg, box, tr, extent(flat, 0.05), {
        xlabel: p.y === 280 ? "time [s]" : "", ylabel: "" });
      el("text", { x: box.x + 6, y: box.y + 14, class: "label" }, svg, p.label);
      if (p.bounds) {
        for (const v of [Math.min(...S.tMin), Math.max(...S.tMax)]) {
          el("line", { x1: box.x, x2: box.x + box.w, y1: Y(v), y2: Y(v), class: "bound-line" }, svg);
        }
      }
      p.series.forEach((ys, k) => {
        const pts = [];
        ys.forEach((y, i) => { if (y !== null && Number.isFinite(y)) pts.push([X(t[i]), Y(y)]); });
        el("polyline", { points: polyline(pts), class: `series s${k % 8}` }, svg);
      });
    }
  }
}

function transpose(rows) {
  if (!rows || !rows.length) return [];
  return rows[0].map((_, j) => rows.map((r) => (r === null ? null : r[j])));
}
