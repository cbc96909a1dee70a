// Live view: a control stream opened from the page (websocket /api/v1/robots/{id}/stream) and
// stepped at 20 or 50 Hz with the current pose; round-trip latency and status per reply. The
// stream is opened with a single-use ticket (POST /stream-tickets, token in the header), so the
// token never appears in a URL. Service metrics from GET /metrics (Prometheus text).

import { API, ApiError, api, apiRaw, getToken } from "./api.js";
import { S, subscribe } from "./state.js";
import { axes, el, extent, fmt, kvTable, polyline } from "./svg.js";

const $ = (id) => document.getElementById(id);
const WINDOW = 200;        // replies kept for the latency statistics and the chart
const METRICS_MS = 2000;

/** Prometheus text exposition -> [{name, labels, value}]. */
export function parseMetrics(text) {
  const out = [];
  for (const line of text.split("\n")) {
    if (!line || line[0] === "#") continue;
    const m = /^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{(.*)\})?\s+(\S+)/.exec(line);
    if (!m) continue;
    const labels = {};
    if (m[3]) {
      for (const kv of m[3].matchAll(/([a-zA-Z_][a-zA-Z0-9_]*)="((?:[^"\\]|\\.)*)"/g)) {
        labels[kv[1]] = kv[2];
      }
    }
    out.push({ name: m[1], labels, value: Number(m[4]) });
  }
  return out;
}

function total(samples, name, filter = () => true) {
  return samples.filter((s) => s.name === name && filter(s.labels))
    .reduce((acc, s) => acc + s.value, 0);
}

/** Quantile q of a Prometheus histogram summed over its label sets (bucket upper bound). */
function histogramQuantile(samples, name, q) {
  const buckets = new Map();
  for (const s of samples) {
    if (s.name !== name + "_bucket") continue;
    const le = s.labels.le === "+Inf" ? Infinity : Number(s.labels.le);
    buckets.set(le, (buckets.get(le) || 0) + s.value);
  }
  const les = [...buckets.keys()].sort((a, b) => a - b);
  const count = les.length ? buckets.get(les[les.length - 1]) : 0;
  if (!count) return null;
  for (const le of les) if (buckets.get(le) >= q * count) return le;
  return null;
}

export function summariseMetrics(samples) {
  const cycleCount = total(samples, "cdpr_stream_cycle_seconds_count");
  const cycleSum = total(samples, "cdpr_stream_cycle_seconds_sum");
  const jobsDone = {};
  for (const s of samples) {
    if (s.name === "cdpr_jobs_total") jobsDone[s.labels.state] = (jobsDone[s.labels.state] || 0) + s.value;
  }
  return {
    streamsOpen: total(samples, "cdpr_streams_open"),
    messages: total(samples, "cdpr_stream_messages_total"),
    errors: total(samples, "cdpr_stream_errors_total"),
    deadlineMisses: total(samples, "cdpr_stream_deadline_misses_total"),
    cycleMeanUs: cycleCount ? (cycleSum / cycleCount) * 1e6 : null,
    cycleP99Us: (() => { const v = histogramQuantile(samples, "cdpr_stream_cycle_seconds", 0.99);
      return v === null ? null : v * 1e6; })(),
    jobsQueued: total(samples, "cdpr_jobs_queued"),
    jobsRunning: total(samples, "cdpr_jobs_running"),
    jobsDone,
    httpRequests: total(samples, "cdpr_http_request_duration_seconds_count"),
    rssBytes: total(samples, "process_resident_memory_bytes"),
  };
}

export class LiveView {
  constructor(ctx) {
    this.ctx = ctx;
    this.ws = null;
    this.timer = null;
    this.metricsTimer = null;
    this.reset();
    $("live-start").addEventListener("click", () => this.open());
    $("live-stop").addEventListener("click", () => this.close("closed by the operator"));
    ctx.onTab((name) => {
      if (name === "live") this.startMetrics(); else this.stopMetrics();
    });
    subscribe((kind) => { if (kind === "robot" && this.ws) this.close("robot changed"); });
  }

  reset() {
    this.seq = 0;
    this.sent = new Map();
    this.rtts = [];
    this.replies = 0;
    this.errors = 0;
    this.emergency = 0;
    this.last = null;
    this.openedAt = 0;
  }

  state(text) {
    $("live-state").textContent = text;
  }

  async streamUrl(robotId) {
    const proto = window.location.protocol === "https:" ? "wss:" : "ws:";
    const base = `${proto}//${window.location.host}${API}/robots/${encodeURIComponent(robotId)}/stream`;
    const params = new URLSearchParams({ encoding: "json", method: S.method, nu: String(S.nu),
      model: S.model });
    try {
      const t = await api("/stream-tickets", { method: "POST", body: { robot_id: robotId } });
      params.set("ticket", t.ticket);
    } catch (err) {
      // a server without tickets: the ?token= fallback (never the page's own URL)
      if (!(err instanceof ApiError) || err.status !== 404 || !getToken()) throw err;
      params.set("token", getToken());
    }
    return `${base}?${params}`;
  }

  async open() {
    if (!S.robot || this.ws) return;
    this.reset();
    $("live-start").disabled = true;
    this.state("opening…");
    let url;
    try {
      url = await this.streamUrl(S.robot.id);
    } catch (err) {
      $("live-start").disabled = false;
      this.state("closed");
      this.ctx.notice("stream ticket: " + this.ctx.describe(err));
      return;
    }
    this.session = { method: S.method, nu: S.nu, model: S.model };  // the stream's defaults
    const ws = new WebSocket(url, "cdpr.v1.json");
    this.ws = ws;
    ws.addEventListener("open", () => {
      this.openedAt = performance.now();
      this.state(`open (${S.robot.id}, ${$("live-rate").value} Hz)`);
      $("live-stop").disabled = false;
      const period = 1000 / Number($("live-rate").value);
      this.timer = setInterval(() => this.step(), period);
    });
    ws.addEventListener("message", (e) => this.onReply(e.data));
    ws.addEventListener("close", (e) => {
      if (this.timer !== null) clearInterval(this.timer);
      this.timer = null;
      this.ws = null;
      $("live-start").disabled = false;
      $("live-stop").disabled = true;
      const why = e.reason ? `: ${e.reason}` : "";
      this.state(`closed (code ${e.code}${why})`);
      if (e.code !== 1000 && e.code !== 1005) this.ctx.notice(`stream closed: code ${e.code}${why}`);
      this.ctx.setBanner("stream", null);
    });
  }

  close(reason) {
    if (this.ws) this.ws.close(1000, reason);
  }

  step() {
    const ws = this.ws;
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    const now = performance.now();
    for (const [seq, t0] of this.sent) if (now - t0 > 2000) this.sent.delete(seq);  // lost
    if (this.sent.size >= 2) return;  // keep at most two in flight: no backlog
    const seq = this.seq++;
    const msg = { seq, pose: S.pose };
    if (S.wrench.some((v) => v !== 0)) msg.external_wrench = S.wrench;
    // options changed in the side panel since the open: per-message overrides
    if (S.method !== this.session.method) msg.method = S.method;
    if (S.nu !== this.session.nu) msg.nu = S.nu;
    if (S.model !== this.session.model) msg.model = S.model;
    this.sent.set(seq, now);
    ws.send(JSON.stringify(msg));
  }

  onReply(data) {
    const now = performance.now();
    let r;
    try { r = JSON.parse(data); } catch (_) { this.errors++; return; }
    const t0 = this.sent.get(r.seq);
    if (t0 !== undefined) {
      this.sent.delete(r.seq);
      this.rtts.push(now - t0);
      if (this.rtts.length > WINDOW) this.rtts.shift();
    }
    this.replies++;
    if (r.model) this.ctx.seenModel(r.model);  // model_changed: the console follows it
    if (r.error) this.errors++;
    if (r.action === "emergency_stop") this.emergency++;
    this.last = r;
    this.ctx.setBanner("stream", r.action === "emergency_stop"
      ? `STREAM: ${String(r.status).toUpperCase()} — action: emergency_stop` : null);
    if (this.replies % 5 === 1 || this.replies < 5) this.render();
  }

  render() {
    const r = this.last;
    const sorted = this.rtts.slice().sort((a, b) => a - b);
    const q = (p) => (sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(p * sorted.length))] : null);
    const mean = sorted.length ? sorted.reduce((a, b) => a + b, 0) / sorted.length : null;
    const secs = (performance.now() - this.openedAt) / 1000;
    kvTable($("live-table"), [
      ["replies", String(this.replies)],
      ["reply rate [Hz]", secs > 0 ? fmt(this.replies / secs, 1) : "–"],
      ["last seq", r ? String(r.seq) : "–"],
      ["status / action", r ? `${r.status} / ${r.action}` : "–", r && r.action === "emergency_stop" ? "bad" : "good"],
      ["round trip last / mean [ms]", sorted.length ? `${fmt(this.rtts[this.rtts.length - 1], 2)} / ${fmt(mean, 2)}` : "–"],
      ["round trip p95 / max [ms]", sorted.length ? `${fmt(q(0.95), 2)} / ${fmt(sorted[sorted.length - 1], 2)}` : "–"],
      ["server compute [µs]", r && r.compute_us !== undefined ? fmt(r.compute_us, 0) : "–"],
      ["tensions [N]", r && r.tensions ? r.tensions.map((v) => fmt(v, 0)).join(", ")
        : (r && r.diagnostic_tensions ? "none (diagnostic: "
          + r.diagnostic_tensions.map((v) => fmt(v, 0)).join(", ") + ")" : "–")],
      ["error replies / emergency stops", `${this.errors} / ${this.emergency}`],
    ]);
    $("live-table").dataset.replies = String(this.replies);
    const svg = $("live-svg");
    svg.replaceChildren();
    if (this.rtts.length > 1) {
      const box = { x: 50, y: 8, w: 460, h: 150 };
      const { X, Y } = axes(svg, box, [0, this.rtts.length - 1], [0, extent(this.rtts)[1] * 1.1],
        { xlabel: "last replies", ylabel: "RTT [ms]" });
      el("polyline", { points: polyline(this.rtts.map((v, i) => [X(i), Y(v)])), class: "rtt" }, svg);
    }
  }

  startMetrics() {
    this.stopMetrics();
    this.fetchMetrics();
    this.metricsTimer = setInterval(() => this.fetchMetrics(), METRICS_MS);
  }

  stopMetrics() {
    if (this.metricsTimer !== null) clearInterval(this.metricsTimer);
    this.metricsTimer = null;
  }

  async fetchMetrics() {
    if (this.fetching) return;
    this.fetching = true;
    try {
      const m = summariseMetrics(parseMetrics(await apiRaw("/metrics")));
      const done = Object.entries(m.jobsDone).map(([k, v]) => `${k} ${v}`).join(", ") || "none";
      kvTable($("metrics-table"), [
        ["streams open", String(m.streamsOpen)],
        ["stream messages answered", String(m.messages)],
        ["stream cycle mean / p99 [µs]", `${fmt(m.cycleMeanUs, 0)} / ${m.cycleP99Us === null ? "–" : "≤ " + fmt(m.cycleP99Us, 0)}`],
        ["deadline misses (2 ms)", String(m.deadlineMisses), m.deadlineMisses > 0 ? "bad" : "good"],
        ["stream error replies", String(m.errors)],
        ["jobs queued / running", `${m.jobsQueued} / ${m.jobsRunning}`],
        ["jobs finished", done],
        ["HTTP requests", String(m.httpRequests)],
        ["server memory (RSS)", `${fmt(m.rssBytes / 2 ** 20, 0)} MiB`],
      ]);
      $("metrics-table").dataset.loaded = "true";
      $("metrics-table").dataset.streams = String(m.streamsOpen);
      $("metrics-time").textContent = `(${new Date().toLocaleTimeString()})`;
    } catch (err) {
      this.ctx.notice("metrics: " + this.ctx.describe(err));
    } finally {
      this.fetching = false;
    }
  }
}
