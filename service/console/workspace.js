// Workspace maps from background jobs: submit a slice (POST /robots/{id}/workspace/jobs), show
// the progress while it runs (GET /jobs/{id}), cancel it (DELETE /jobs/{id}), draw the result
// (GET /jobs/{id}/result) and the server's PNG (GET /jobs/{id}/plot.png, fetched with the token).
// Where the capability table serves orientation maps (spatial platforms), a synchronous
// maximum-tilt map of the same slice (POST /robots/{id}/workspace/orientation). With the
// clearance layer on, the maps also carry `clear` (no clearance of cables, platform and
// obstacles below the margin) and `feasible_and_clear`; the layer select picks what is drawn,
// and the obstacles' outlines in the slice plane are drawn over it.

import { api, apiRaw } from "./api.js";
import { hull2d, obstaclesOf, polygonD } from "./obstacles.js";
import { S, exitPoints, subscribe } from "./state.js";
import { axes, clear, el, extent, fmt, kvTable } from "./svg.js";

const $ = (id) => document.getElementById(id);
const PLANE = { x: [1, 2], y: [0, 2], z: [0, 1] };
const NAMES = ["x", "y", "z"];
const POLL_MS = 400;

/** {axis, value} of a slice result: the coordinate that is the same at every point. */
function sliceOf(result) {
  const pts = result.points || [];
  let best = 2;
  let spread = Infinity;
  for (let k = 0; k < 3; k++) {
    const vs = pts.map((p) => p[k]);
    const d = vs.length ? Math.max(...vs) - Math.min(...vs) : 0;
    if (d < spread) { spread = d; best = k; }
  }
  return { axis: NAMES[best], value: pts.length ? pts[0][best] : 0 };
}

export class WorkspaceView {
  constructor(ctx) {
    this.ctx = ctx;
    this.job = null;
    this.timer = null;
    this.result = null;
    this.imgUrl = null;
    $("ws-submit").addEventListener("click", () => this.submit());
    $("ws-cancel").addEventListener("click", () => this.cancel());
    $("ws-axis").addEventListener("change", () => this.defaultLevel());
    $("ws-jobs-refresh").addEventListener("click", () => this.listJobs());
    $("ow-submit").addEventListener("click", () => this.tiltMap());
    $("ws-layer").addEventListener("change", () => { if (this.result) this.draw(); });
    ctx.onTab((name) => { if (name === "workspace") this.listJobs(); });
    subscribe((kind) => {
      if (kind === "robot") this.robotChanged();
      if (kind === "pose" && this.result) this.draw();
    });
  }

  robotChanged() {
    const sel = $("ws-remove");
    sel.replaceChildren();
    const none = document.createElement("option");
    none.value = ""; none.textContent = "none";
    sel.appendChild(none);
    for (let i = 0; i < S.robot.cables; i++) {
      const o = document.createElement("option");
      o.value = String(i); o.textContent = `cable ${i + 1}`;
      sel.appendChild(o);
    }
    this.defaultLevel();
    this.result = null;
    clear($("ws-svg"));
    clear($("ow-svg"));
    $("ow-svg").setAttribute("hidden", "");  // an SVG element has no .hidden
    delete $("ow-svg").dataset.cells;
    if (this.ctx.activeTab() === "workspace") this.listJobs();
  }

  /** The robot's recent workspace jobs (GET /jobs?robot_id=): state, progress, show / cancel. */
  async listJobs() {
    if (!S.robot) return;
    let jobs;
    try {
      jobs = (await api(`/jobs?robot_id=${encodeURIComponent(S.robot.id)}&limit=20`)).jobs
        .filter((j) => j.kind === "workspace").slice(0, 8);
    } catch (err) {
      this.ctx.notice("jobs: " + this.ctx.describe(err));
      return;
    }
    const table = $("ws-jobs");
    table.replaceChildren();
    const head = document.createElement("tr");
    for (const h of ["job", "state", "progress", "submitted (UTC)", ""]) {
      const th = document.createElement("th"); th.textContent = h; head.appendChild(th);
    }
    table.appendChild(head);
    for (const j of jobs) {
      const tr = document.createElement("tr");
      tr.dataset.job = j.id;
      const pct = j.state === "succeeded" ? 100 : Math.round(100 * j.progress);
      for (const v of [j.id.slice(0, 8), j.state, `${pct} %`,
        (j.submitted_at || "").replace("T", " ").slice(0, 19)]) {
        const td = document.createElement("td"); td.textContent = v; tr.appendChild(td);
      }
      const td = document.createElement("td");
      if (j.state === "succeeded") {
        td.appendChild(this.button("show", () => this.showJob(j)));
      } else if (j.state === "queued" || j.state === "running") {
        td.appendChild(this.button("follow", () => this.follow(j)));
      }
      tr.appendChild(td);
      table.appendChild(tr);
    }
  }

  button(label, onClick) {
    const b = document.createElement("button");
    b.type = "button"; b.className = "small"; b.textContent = label;
    b.addEventListener("click", onClick);
    return b;
  }

  /** Show a finished job's map (its slice axis is read off the points). */
  async showJob(job) {
    this.stopPolling();
    this.job = job;
    this.request_ = null;
    delete $("ws-svg").dataset.cells;
    this.show(job);
    $("ws-cancel").disabled = true;
    try {
      await this.fetchResult(job);
    } catch (err) {
      this.ctx.notice("job result: " + this.ctx.describe(err));
    }
  }

  /** Poll a queued or running job listed in the table (progress, cancel). */
  follow(job) {
    this.stopPolling();
    this.job = job;
    this.request_ = null;
    this.show(job);
    $("ws-cancel").disabled = false;
    this.timer = setInterval(() => this.poll(), POLL_MS);
  }

  defaultLevel() {
    const k = NAMES.indexOf($("ws-axis").value);
    if (S.robot) $("ws-value").value = String(Number(S.pose[k].toFixed(4)));
  }

  request() {
    const n = Math.max(2, Math.min(1000, Math.round(Number($("ws-n").value) || 24)));
    const body = {
      region: { kind: "slice", axis: $("ws-axis").value, value: Number($("ws-value").value),
        shape: [n, n] },
      orientations: [S.pose.slice(3)], model: S.model, plot: true, include_points: true,
      wrench_closure: $("ws-closure").checked,
    };
    const rc = $("ws-remove").value;
    if (rc !== "") body.remove_cable = Number(rc);
    Object.assign(body, this.interference());
    if (S.wrench.some((v) => v !== 0)) body.external_wrench_box = { min: S.wrench, max: S.wrench };
    return body;
  }

  /** The clearance-layer fields of a request ({} when the layer is off). */
  interference() {
    if (!$("ws-interference").checked) return {};
    const mm = Number($("ws-margin").value);
    return { interference: true, interference_margin: Number.isFinite(mm) ? mm / 1000 : 0 };
  }

  async submit() {
    if (!S.robot) return;
    this.stopPolling();
    try {
      const body = this.request();
      this.request_ = body;
      const job = await api(`/robots/${encodeURIComponent(S.robot.id)}/workspace/jobs`,
        { method: "POST", body });
      this.job = job;
      this.robotId = S.robot.id;
      $("ws-cancel").disabled = false;
      this.show(job);
      this.timer = setInterval(() => this.poll(), POLL_MS);
    } catch (err) {
      this.ctx.notice("workspace job: " + this.ctx.describe(err));
    }
  }

  stopPolling() {
    if (this.timer !== null) clearInterval(this.timer);
    this.timer = null;
  }

  async poll() {
    if (!this.job || this.polling) return;
    this.polling = true;
    try {
      const job = await api(`/jobs/${encodeURIComponent(this.job.id)}`);
      this.job = job;
      this.show(job);
      if (["succeeded", "failed", "cancelled"].includes(job.state)) {
        this.stopPolling();
        $("ws-cancel").disabled = true;
        if (job.state === "succeeded") await this.fetchResult(job);
        this.listJobs();
      }
    } catch (err) {
      this.stopPolling();
      $("ws-cancel").disabled = true;
      this.ctx.notice("job: " + this.ctx.describe(err));
    } finally {
      this.polling = false;
    }
  }

  show(job) {
    const bar = $("ws-progress");
    bar.value = job.state === "succeeded" ? 1 : job.progress;
    const pct = Math.round((job.state === "succeeded" ? 1 : job.progress) * 100);
    let text = `job ${job.id.slice(0, 8)}: ${job.state} ${pct} %`;
    if (job.state === "running" && job.eta_s !== null && job.eta_s !== undefined) {
      text += `, ETA ${fmt(job.eta_s, 1)} s`;
    }
    if (job.state === "queued" && job.cost) {
      text += ` (${job.cost.queued_ahead} ahead, ≈ ${fmt(job.cost.estimated_s, 1)} s of work)`;
    }
    if (job.error) text += ` — ${job.error}`;
    $("ws-state").textContent = text;
    $("ws-state").dataset.state = job.state;
  }

  async cancel() {
    if (!this.job) return;
    try {
      const job = await api(`/jobs/${encodeURIComponent(this.job.id)}`, { method: "DELETE" });
      this.job = job;
      this.show(job);
      if (job.state !== "queued" && job.state !== "running") {
        this.stopPolling();
        $("ws-cancel").disabled = true;
      }
    } catch (err) {
      this.ctx.notice("cancel: " + this.ctx.describe(err));
    }
  }

  async fetchResult(job) {
    const res = await api(`/jobs/${encodeURIComponent(job.id)}/result`);
    this.result = res.result;
    if (!this.request_) this.request_ = { region: sliceOf(this.result) };
    this.draw();
    const r = this.result;
    kvTable($("ws-table"), [
      ["job", `${job.id} (${job.state})`],
      ["slice", `${this.request_.region.axis} = ${fmt(this.request_.region.value)} m, `
        + `${r.shape.join(" × ")} points`],
      ["feasible fraction", `${fmt(100 * r.feasible_fraction, 1)} %`],
      ...(r.clear_fraction === null || r.clear_fraction === undefined ? [] : [
        ["clear fraction", `${fmt(100 * r.clear_fraction, 1)} % (margin `
          + `${fmt(1000 * r.interference_margin, 2)} mm)`],
        ["feasible ∧ clear", `${fmt(100 * r.feasible_and_clear_fraction, 1)} %`],
      ]),
      ["feasible area [m²]", fmt(r.feasible_area)],
      ["LP fallbacks", String(r.lp_fallbacks)],
      ["server time [s]", fmt(r.elapsed_s, 2)],
    ]);
    try {
      const blob = await apiRaw(`/jobs/${encodeURIComponent(job.id)}/plot.png`, "blob");
      if (this.imgUrl) URL.revokeObjectURL(this.imgUrl);
      this.imgUrl = URL.createObjectURL(blob);
      const img = $("ws-img");
      img.src = this.imgUrl;
      img.hidden = false;
    } catch (err) {
      this.ctx.notice("plot: " + this.ctx.describe(err));
    }
  }

  /** The largest feasible tilt on the slice of the form (rings 0 … half-angle, 8 directions,
   * the current yaw): POST /workspace/orientation, drawn as cells shaded by the tilt. */
  async tiltMap() {
    if (!S.robot) return;
    const robot = S.robot;
    const n = Math.max(2, Math.min(14, Math.round(Number($("ow-n").value) || 10)));
    const half = Math.max(0.05, Math.min(1.4, Number($("ow-angle").value) || 0.3));
    const axis = $("ws-axis").value;
    const body = {
      kind: "max_tilt", half_angle: half, rings: 3, azimuths: 8, yaws: [S.pose[5]],
      region: { kind: "slice", axis, value: Number($("ws-value").value), shape: [n, n] },
      model: S.model, include_points: true, ...this.interference(),
    };
    const byClear = body.interference === true && $("ws-layer").value !== "feasible";
    $("ow-state").textContent = "computing…";
    let res;
    try {
      res = await api(`/robots/${encodeURIComponent(robot.id)}/workspace/orientation`,
        { method: "POST", body });
    } catch (err) {
      $("ow-state").textContent = "not computed";
      this.ctx.notice("tilt map: " + this.ctx.describe(err));
      return;
    }
    if (S.robot !== robot) return;
    const svg = $("ow-svg");
    svg.removeAttribute("hidden");
    clear(svg);
    const [a, b] = PLANE[axis];
    const pts = res.points || [];
    const us = pts.map((p) => p[a]);
    const vs = pts.map((p) => p[b]);
    const step = (xs) => {
      const u = [...new Set(xs.map((x) => x.toFixed(9)))].map(Number).sort((p, q) => p - q);
      return u.length > 1 ? u[1] - u[0] : 0.1;
    };
    const [da, db] = [step(us), step(vs)];
    const box = { x: 56, y: 12, w: 450, h: 380 };
    const { X, Y } = axes(svg, box, extent(us.concat([Math.min(...us) - da / 2,
      Math.max(...us) + da / 2])), extent(vs.concat([Math.min(...vs) - db / 2,
      Math.max(...vs) + db / 2])), { xlabel: `${NAMES[a]} [m]`, ylabel: `${NAMES[b]} [m]`,
      equal: true });
    const cw = Math.abs(X(da) - X(0)) + 0.5;
    const ch = Math.abs(Y(0) - Y(db)) + 0.5;
    const tilts = (byClear ? res.max_clear_tilt : res.max_tilt) || [];
    svg.dataset.layer = byClear ? "max_clear_tilt" : "max_tilt";
    $("ow-legend").querySelector(".item").lastChild.textContent = byClear
      ? "feasible and clear up to a tilt (darker: up to the whole cone)"
      : "feasible up to a tilt (darker: up to the whole cone)";
    pts.forEach((p, i) => {
      const t = tilts[i];
      const attrs = { x: X(p[a]) - cw / 2, y: Y(p[b]) - ch / 2, width: cw, height: ch };
      if (t === null || t === undefined) {
        el("rect", { ...attrs, class: "cell-off" }, svg);
      } else {
        const f = Math.max(0.15, Math.min(1, t / half));
        const g = [Math.round(200 - 154 * f), Math.round(230 - 105 * f), Math.round(201 - 151 * f)];
        el("rect", { ...attrs, fill: `rgb(${g.join(",")})`, class: "cell-on tilt-cell" }, svg);
      }
      el("title", {}, svg.lastChild, t === null || t === undefined ? "not even upright"
        : `largest ${byClear ? "feasible and clear" : "feasible"} tilt ${fmt(t, 3)} rad`);
    });
    el("circle", { cx: X(S.pose[a]), cy: Y(S.pose[b]), r: 6, class: "here" }, svg);
    svg.dataset.cells = String(pts.length);
    const reached = res.tilt_reached_fraction || [];
    $("ow-state").textContent = `${res.n_orientations} orientations × ${res.n_points} points: `
      + `upright feasible at ${fmt(100 * (reached[0] || 0), 1)} %, `
      + `the whole cone (${fmt(half, 2)} rad) at ${fmt(100 * res.feasible_fraction, 1)} %`
      + (res.clear_fraction === null || res.clear_fraction === undefined ? ""
        : `; clear at every orientation at ${fmt(100 * res.clear_fraction, 1)} %`
          + (byClear ? " (drawn: the largest feasible and clear tilt)" : ""));
  }

  draw() {
    const svg = $("ws-svg");
    clear(svg);
    const r = this.result;
    if (!r || !r.points) return;
    if (r.kind !== "slice") {
      el("text", { x: 260, y: 220, "text-anchor": "middle", class: "label" }, svg,
        `${r.kind} map of ${r.n_points} poses: see the server plot`);
      return;
    }
    const axis = this.request_.region.axis;
    const [a, b] = PLANE[axis];
    const us = r.points.map((p) => p[a]);
    const vs = r.points.map((p) => p[b]);
    const uniq = (xs) => [...new Set(xs.map((x) => x.toFixed(9)))].map(Number).sort((p, q) => p - q);
    const ua = uniq(us);
    const ub = uniq(vs);
    const da = ua.length > 1 ? ua[1] - ua[0] : 0.1;
    const db = ub.length > 1 ? ub[1] - ub[0] : 0.1;
    const exits = exitPoints(S.robot);
    const [u0, u1] = extent(us.concat(exits.map((p) => p[a])));
    const [v0, v1] = extent(vs.concat(exits.map((p) => p[b])));
    const box = { x: 56, y: 12, w: 450, h: 380 };
    const { X, Y } = axes(svg, box, [u0 - da / 2, u1 + da / 2], [v0 - db / 2, v1 + db / 2],
      { xlabel: `${NAMES[a]} [m]`, ylabel: `${NAMES[b]} [m]`, equal: true });
    const margins = (r.margin || []).filter((m) => m !== null && m > 0);
    const mmax = margins.length ? Math.max(...margins) : 1;
    const cw = Math.abs(X(da) - X(0)) + 0.5;
    const ch = Math.abs(Y(0) - Y(db)) + 0.5;
    const want = $("ws-layer").value;
    const layer = want !== "feasible" && Array.isArray(r[want]) ? want : "feasible";
    const mask = r[layer];
    const LAYER_FILL = { clear: "rgb(21,101,192)", feasible_and_clear: "rgb(106,27,154)" };
    r.points.forEach((p, i) => {
      const x = X(p[a]) - cw / 2;
      const y = Y(p[b]) - ch / 2;
      if (mask[i] && layer === "feasible") {
        const m = r.margin ? r.margin[i] : null;
        const f = m === null ? 1 : Math.max(0.15, Math.min(1, m / mmax));
        const g = [Math.round(200 - 154 * f), Math.round(230 - 105 * f), Math.round(201 - 151 * f)];
        el("rect", { x, y, width: cw, height: ch, fill: `rgb(${g.join(",")})`, class: "cell-on" }, svg);
      } else if (mask[i]) {
        el("rect", { x, y, width: cw, height: ch, fill: LAYER_FILL[layer], class: "cell-on" }, svg);
      } else {
        el("rect", { x, y, width: cw, height: ch, class: "cell-off" }, svg);
      }
      if (r.worst_clearance && r.worst_clearance[i] !== null && r.worst_clearance[i] !== undefined) {
        el("title", {}, svg.lastChild, `worst clearance ${fmt(1000 * r.worst_clearance[i], 2)} mm`
          + (r.worst_clearance[i] >= r.interference_margin ? " or more" : ""));
      }
    });
    svg.dataset.layer = layer;
    const value = this.request_.region.value;
    for (const ob of obstaclesOf(S.robot)) {
      const k = 3 - a - b;  // the slice axis: outline where the solid spans the level
      const along = ob.points.map((q) => q[k]);
      const cut = Math.min(...along) <= value && value <= Math.max(...along);
      el("path", { d: polygonD(hull2d(ob.points.map((q) => [X(q[a]), Y(q[b])]))),
        class: cut ? "obstacle" : "obstacle obstacle-off", "data-obstacle": ob.name }, svg);
      el("title", {}, svg.lastChild, `obstacle ${ob.name}` + (cut ? "" : " (not in this slice)"));
    }
    exitPoints(S.robot).forEach((p, i) => {
      el("circle", { cx: X(p[a]), cy: Y(p[b]), r: 4, class: "exit-pt" }, svg);
      el("text", { x: X(p[a]) + 6, y: Y(p[b]) - 5, class: "tick" }, svg, `A${i + 1}`);
    });
    el("circle", { cx: X(S.pose[a]), cy: Y(S.pose[b]), r: 6, class: "here" }, svg);
    const LEGEND = { feasible: ["feas", "feasible (darker: more margin)"],
      clear: ["clear-layer", "clear"], feasible_and_clear: ["both-layer", "feasible ∧ clear"] };
    const [cls, text] = LEGEND[layer];
    const item = $("ws-legend-layer");
    item.replaceChildren();
    const swatch = document.createElement("span");
    swatch.className = `lg ${cls}`;
    item.append(swatch, text);
    const fraction = layer === "feasible" ? r.feasible_fraction : r[`${layer}_fraction`];
    $("ws-caption").textContent = `(${axis} = ${fmt(this.request_.region.value)} m, `
      + `${fmt(100 * r.feasible_fraction, 1)} % feasible`
      + (layer === "feasible" ? ")" : `, ${fmt(100 * fraction, 1)} % ${text})`);
    svg.dataset.cells = String(r.points.length);
  }
}
