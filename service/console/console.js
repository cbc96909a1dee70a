// CDPR operator console: page shell, robot and definition view, pose/wrench controls and the
// tension view. Workspace jobs, the stop planner and the live view are in their own modules.

import { ApiError, api, coalesce, getToken, onModelTag, setToken } from "./api.js";
import { EstopView } from "./estop.js";
import { FrameView } from "./frame3d.js";
import { LiveView } from "./live.js";
import { cableClearances, obstaclesOf } from "./obstacles.js";
import { sagCurves } from "./sag.js";
import {
  POSE_LABELS, S, WRENCH_LABELS, anchorPoints, capability, emit, exitPoints, frameBox,
  gravityNorm, linearMasses, motionRows, onError, subscribe, tensionBounds,
} from "./state.js";
import { fmt, kvTable } from "./svg.js";
import { drawBars, drawPolygon } from "./tension.js";
import { WorkspaceView } from "./workspace.js";

const $ = (id) => document.getElementById(id);
const TABS = ["robot", "tension", "workspace", "estop", "live"];

// -- messages ------------------------------------------------------------------------------------
const banners = new Map();  // source -> text

/** Red banner for a status that asks for an emergency stop (null clears that source). */
export function setBanner(source, text) {
  if (text) banners.set(source, text); else banners.delete(source);
  const b = $("banner");
  b.textContent = [...banners.values()].join("  ·  ");
  b.hidden = banners.size === 0;
}

let noticeTimer = null;
export function notice(text) {
  const n = $("notice");
  n.textContent = text;
  n.hidden = !text;
  if (noticeTimer) clearTimeout(noticeTimer);
  if (text) noticeTimer = setTimeout(() => { n.hidden = true; }, 8000);
}

function describe(err) {
  if (err instanceof ApiError) return `${err.status} ${err.code}: ${err.message}`;
  return String(err && err.message ? err.message : err);
}

onError((err) => notice(describe(err)));

// -- token ---------------------------------------------------------------------------------------
function showToken() {
  $("token-state").textContent = getToken() ? "token set (this tab only)" : "no token";
}

function initToken() {
  const input = $("token-input");
  const use = () => {
    setToken(input.value.trim());
    input.value = "";
    showToken();
    notice(getToken() ? "token kept for this tab (sessionStorage), sent as a bearer header" : "");
    ensureRobots();
  };
  $("token-use").addEventListener("click", use);
  input.addEventListener("keydown", (e) => { if (e.key === "Enter") { e.preventDefault(); use(); } });
  $("token-forget").addEventListener("click", () => { setToken(null); showToken(); });
  showToken();
}

// -- tabs ----------------------------------------------------------------------------------------
let currentTab = "robot";
const tabListeners = [];

function showTab(name) {
  if (!TABS.includes(name)) name = "robot";
  currentTab = name;
  for (const t of TABS) {
    $("view-" + t).hidden = t !== name;
    $("tab-" + t).setAttribute("aria-selected", String(t === name));
  }
  if (window.location.hash !== "#" + name) window.history.replaceState(null, "", "#" + name);
  for (const fn of tabListeners) fn(name);
}

export function onTab(fn) { tabListeners.push(fn); }
export function activeTab() { return currentTab; }

function initTabs() {
  for (const t of TABS) $("tab-" + t).addEventListener("click", () => showTab(t));
  window.addEventListener("hashchange", () => showTab(window.location.hash.slice(1)));
}

// -- pose, wrench and options --------------------------------------------------------------------
const poseInputs = [];   // [range, number] per coordinate

function numberInput(value, step, onInput) {
  const n = document.createElement("input");
  n.type = "number";
  n.step = String(step);
  n.value = String(value);
  n.addEventListener("input", () => { const v = Number(n.value); if (Number.isFinite(v)) onInput(v); });
  return n;
}

function buildPoseControls(robot) {
  const box = frameBox(robot);
  const holder = $("pose-controls");
  holder.replaceChildren();
  poseInputs.length = 0;
  const planar = robot.motion === "planar";
  motionRows(robot).forEach((k) => {
    const label = planar && k === 5 ? "θ" : POSE_LABELS[k];
    const angle = k >= 3;
    const lo = angle ? -0.6 : (box ? box.min[k] : -2);
    const hi = angle ? 0.6 : (box ? box.max[k] : 2);
    const step = 0.005;  // m or rad
    const row = document.createElement("div");
    row.className = "slider";
    const lab = document.createElement("label");
    lab.textContent = label;
    const range = document.createElement("input");
    range.type = "range";
    range.min = String(lo);
    range.max = String(hi);
    range.step = String(step);
    range.id = "pose-" + k;
    range.setAttribute("aria-label", `${label} [${angle ? "rad" : "m"}]`);
    const num = numberInput(S.pose[k], step, (v) => setPoseCoord(k, v, "number"));
    num.id = "pose-num-" + k;
    num.title = angle ? "rad" : "m";
    range.addEventListener("input", () => setPoseCoord(k, Number(range.value), "range"));
    lab.htmlFor = range.id;
    row.append(lab, range, num);
    holder.appendChild(row);
    poseInputs.push([range, num, k]);
  });
  showPose();
}

function showPose(except = null) {
  poseInputs.forEach(([range, num, k]) => {
    if (except !== "range") range.value = String(S.pose[k]);
    if (except !== "number") num.value = S.pose[k].toFixed(4).replace(/\.?0+$/, "") || "0";
  });
}

function setPoseCoord(k, v, source) {
  S.pose = S.pose.slice();
  S.pose[k] = v;
  showPose(source);
  emit("pose");
}

export function setPose(pose) {
  S.pose = pose.slice();
  showPose();
  emit("pose");
}

/** The external wrench's inputs: the components the robot's motion balances (a point mass
 * fx, fy, fz; a planar platform fx, fy, mz; spatial all six); the others stay 0. */
function buildWrenchControls(robot) {
  const holder = $("wrench-controls");
  holder.replaceChildren();
  S.wrench = [0, 0, 0, 0, 0, 0];
  motionRows(robot).forEach((k) => {
    const label = WRENCH_LABELS[k];
    const lab = document.createElement("label");
    lab.textContent = label;
    const n = numberInput(S.wrench[k], k < 3 ? 10 : 1, (v) => {
      S.wrench = S.wrench.slice();
      S.wrench[k] = v;
      emit("wrench");
    });
    n.id = "wrench-" + k;
    n.title = k < 3 ? "N" : "N·m";
    lab.htmlFor = n.id;
    holder.append(lab, n);
  });
}

function initOptions() {
  $("method-select").addEventListener("change", (e) => {
    S.method = e.target.value;
    showStreamMethod();
    emit("options");
  });
  $("model-select").addEventListener("change", (e) => { S.model = e.target.value; emit("options"); });
  $("nu-input").addEventListener("input", (e) => {
    S.nu = Number(e.target.value);
    $("nu-out").textContent = S.nu.toFixed(2);
    emit("options");
  });
  $("pose-home").addEventListener("click", () => { if (S.robot) setPose(S.robot.home_pose); });
}

// -- robots --------------------------------------------------------------------------------------
let robotsLoaded = false;

async function loadRobots() {
  const list = await api("/robots");
  const sel = $("robot-select");
  sel.replaceChildren();
  for (const r of list.robots) {
    const o = document.createElement("option");
    o.value = r.id;
    o.textContent = `${r.id} (v${r.version})`;
    sel.appendChild(o);
  }
  if (list.robots.length) await selectRobot(list.robots[0].id);
  else notice("no robots in the registry");
  robotsLoaded = true;
  document.body.dataset.ready = "true";
}

/** Load the robot list (again after a token was entered, when the first try was refused). */
async function ensureRobots() {
  if (robotsLoaded) return;
  try {
    await loadRobots();
  } catch (err) {
    notice("cannot load the robots: " + describe(err));
  }
}

async function selectRobot(id) {
  const path = `/robots/${encodeURIComponent(id)}`;
  const [robot, active] = await Promise.all([api(path), api(`${path}/model`)]);
  S.robot = robot;
  S.active = active;
  S.model = active.geometric_model;  // the robot's own (II with swivel pulleys)
  $("model-select").value = S.model;
  [S.tMin, S.tMax] = tensionBounds(robot);
  S.pose = robot.home_pose.slice();
  S.tensions = null;
  S.distribution = null;
  lastGeometry = null;  // the previous robot's: never drawn with this one's cables
  lastClearance = null;
  const motion = { spatial: "spatial", point_mass: "point mass", planar: "planar" }[robot.motion]
    || robot.motion;
  $("robot-summary").textContent =
    `${robot.kind}, ${motion}, ${robot.cables} cables, ${robot.dof} DoF, redundancy `
    + `${robot.redundancy}${robot.cable_model === "catenary" ? ", catenary cables" : ""}`;
  document.body.dataset.motion = robot.motion || "spatial";
  document.body.dataset.cables = String(robot.cables);
  document.body.dataset.redundancy = String(robot.redundancy);
  document.body.dataset.cableModel = robot.cable_model || "straight";
  if (frameView) frameView.setMotion(robot.motion || "spatial");
  buildPoseControls(robot);
  buildWrenchControls(robot);
  buildMethods(robot);
  showCapabilities(robot);
  showDefinition(robot);
  showActiveModel(false);
  emit("robot");
}

const METHOD_NAMES = {
  barycenter: "barycenter", sotda_corners: "SOTDA (corners)", sotda_grid: "SOTDA (grid)",
  sotda_exact: "SOTDA (exact)", intermediate: "ν-intermediate", qp_min_norm: "QP min-norm",
  qp_reference: "QP to a reference", qp_stiffness: "QP stiffness-weighted",
  lp_feasibility: "LP feasibility", analytic_centre: "analytic centre",
  analytic_centre_weighted: "analytic centre (weighted)", smooth_slack: "smooth slack",
  pseudo_inverse: "pseudo-inverse", closed_form: "closed form",
  closed_form_improved: "closed form (improved)",
};
const PREFERRED = ["barycenter", "qp_min_norm", "closed_form_improved"];

/** The methods select: the distribution methods the capability table serves for this robot
 * (`distribute` row, `methods`); the current method kept when served, else barycenter,
 * else the first served. */
function buildMethods(robot) {
  const row = capability(robot, "distribute");
  const served = row.methods || Object.keys(METHOD_NAMES);
  const sel = $("method-select");
  sel.replaceChildren();
  for (const m of served) {
    const o = document.createElement("option");
    o.value = m;
    o.textContent = METHOD_NAMES[m] || m;
    sel.appendChild(o);
  }
  if (!served.includes(S.method)) S.method = PREFERRED.find((m) => served.includes(m)) || served[0];
  sel.value = S.method;
  const refused = Object.keys(METHOD_NAMES).filter((m) => !served.includes(m));
  $("method-note").textContent = refused.length
    ? `not served for this robot: ${refused.join(", ")}` + (row.reason ? ` (${row.reason})` : "")
      + (robot.cable_model === "catenary" ? "; the sagging statics has no stiffness-oriented "
        + "choice" : "")
    : "";
  $("nu-row").hidden = !served.includes("intermediate");
}

/** What the stream serves for this robot and the chosen method (Live tab). */
function streamVerdict(robot) {
  const row = capability(robot, "stream");
  if (!row.served) return { ok: false, reason: row.reason };
  if (robot.cable_model === "catenary") {
    return { ok: false, reason: "catenary cables cost tens of ms per message, beyond a control "
      + "cycle: the stream refuses them at open (the Tensions tab answers by POST /distribute)" };
  }
  if (row.methods && !row.methods.includes(S.method)) {
    return { ok: false, reason: `the stream does not serve ${S.method} for this robot`
      + (row.reason ? ` (${row.reason})` : "") + `; it serves ${row.methods.join(", ")}` };
  }
  return { ok: true, reason: null };
}

function showStreamMethod() {
  if (!S.robot) return;
  const v = streamVerdict(S.robot);
  S.streamRefusal = v.ok ? null : v.reason;
  const box = $("live-refused");
  box.textContent = v.ok ? "" : `Stream not served: ${v.reason}`;
  box.hidden = v.ok;
  $("live-start").disabled = !v.ok;
}

/** Each tab shows what this robot is served: a refused surface shows the table's reason. */
function showCapabilities(robot) {
  const poly = capability(robot, "polygon");
  const sag = robot.cable_model === "catenary";
  $("polygon-title").textContent = !poly.served ? "Feasible set"
    : (robot.redundancy === 2 ? "Feasible polygon" : `Feasible set (redundancy ${robot.redundancy})`);
  $("polygon-refused").hidden = poly.served && !sag;
  $("polygon-refused").textContent = !poly.served ? `Not served for this robot: ${poly.reason}`
    : (sag ? "Catenary cables: the feasible set of straight cables does not hold for sagging "
      + "ones (their directions depend on the tensions); the bars are the sagging statics'." : "");
  const drawn = poly.served && !sag && robot.redundancy === 2;
  $("polygon-svg").toggleAttribute("hidden", !drawn);  // an SVG element has no .hidden
  $("polygon-legend").hidden = !drawn;
  const orient = capability(robot, "orientation_workspace");
  $("ow-panel").dataset.served = String(orient.served);
  $("ow-refused").hidden = orient.served;
  $("ow-refused").textContent = orient.served ? "" : `Not served for this robot: ${orient.reason}`;
  $("ow-form").hidden = !orient.served;
  $("ow-legend").hidden = !orient.served;
  const axis = $("ws-axis");
  for (const o of axis.options) o.disabled = robot.motion === "planar" && o.value !== "z";
  if (robot.motion === "planar") axis.value = "z";
  const dir = $("es-dir");
  for (const o of dir.options) o.disabled = robot.motion === "planar" && o.value === "z";
  if (robot.motion === "planar" && dir.value === "z") dir.value = "x";
  const traj = capability(robot, "trajectory");
  $("es-refused").hidden = traj.served;
  $("es-refused").textContent = traj.served ? "" : `Not served for this robot: ${traj.reason}`;
  $("es-plan").disabled = !traj.served;
  const ws = capability(robot, "workspace");
  $("ws-refused").hidden = ws.served;
  $("ws-refused").textContent = ws.served ? "" : `Not served for this robot: ${ws.reason}`;
  $("ws-submit").disabled = !ws.served;
  showStreamMethod();
}

const MODEL_NAMES = { I: "I (point exits)", II: "II (swivel pulleys)" };

/** The active model in the header and the side panel; `changed`: it just moved. */
function showActiveModel(changed) {
  const a = S.active;
  if (!a) return;
  const tag = $("active-model");
  const payload = a.payload ? `payload v${a.payload_version}` : "no payload";
  tag.textContent = `${S.robot.id} v${a.robot_version} · ${payload} · ${fmt(a.total_mass)} kg `
    + `· model ${a.geometric_model}`;
  tag.dataset.tag = a.tag;
  tag.classList.toggle("changed", changed);
  if (changed) tag.title = `the model changed to ${a.tag}: every answer now comes from it`;
  $("model-own").textContent = `robot's own: ${a.geometric_model}`;
}

/** The model that computes the answers moved (a payload set, a calibration applied, a
 * rollback — here or by another client): re-read it, show it, recompute the views. */
const followModel = coalesce(async () => {
  if (!S.robot) return;
  const path = `/robots/${encodeURIComponent(S.robot.id)}`;
  let robot, active;
  try {
    [robot, active] = await Promise.all([api(path), api(`${path}/model`)]);
  } catch (err) {
    notice(describe(err));
    return;
  }
  if (!S.robot || robot.id !== S.robot.id) return;
  const ownBefore = S.active ? S.active.geometric_model : null;
  S.robot = robot;
  S.active = active;
  if (S.model === ownBefore) {  // following the robot's own: keep following it
    S.model = active.geometric_model;
    $("model-select").value = S.model;
  }
  [S.tMin, S.tMax] = tensionBounds(robot);
  showDefinition(robot);
  showActiveModel(true);
  emit("model");
}, 50);

/** A model tag seen in an answer (X-CDPR-Model) or a stream reply (`model`). */
export function seenModel(tag) {
  if (!S.robot || !S.active || !tag || tag === S.active.tag) return;
  if (!tag.startsWith(S.robot.id + "@")) return;
  followModel();
}

function showDefinition(robot) {
  const def = robot.definition || {};
  const box = frameBox(robot);
  const platform = def.platform || {};
  const drives = def.drives || {};
  const a = S.active;
  const own = a ? a.geometric_model : null;
  const payload = a && a.payload
    ? `v${a.payload_version}: ${fmt(a.payload.mass)} kg at [${a.payload.com.map((v) => fmt(v)).join(", ")}] m`
    : "none";
  kvTable($("robot-table"), [
    ["id / version", `${robot.id} / v${a ? a.robot_version : robot.version}`
      + `${robot.preset ? " (preset)" : ""}`],
    ["active model", a ? a.tag : "–"],
    ["payload", payload],
    ["total mass [kg]", a ? `${fmt(a.total_mass)} (platform ${fmt(platform.mass)})` : fmt(platform.mass)],
    ["kind", `${robot.kind}, ${robot.motion || "spatial"}, ${robot.dof} DoF`],
    ["cable model", robot.cable_model === "catenary"
      ? `catenary (μ = ${[...new Set(linearMasses(robot).map((v) => fmt(v, 4)))].join(", ")} kg/m)`
      : "straight"],
    ["cables m", `${robot.cables} (redundancy ${robot.redundancy})`],
    ["frame box [m]", box ? `[${box.min.map((v) => fmt(v)).join(", ")}] – [${box.max.map((v) => fmt(v)).join(", ")}]` : "–"],
    ["tension bounds [N]", `${fmt(Math.min(...S.tMin))} … ${fmt(Math.max(...S.tMax))}`],
    ["winch radius [m] / gear", `${fmt(drives.winch_radius)} / ${fmt(drives.gear_ratio)}`],
    ["geometric model", own ? `${MODEL_NAMES[own]}: the robot's own` : "–"],
    ["home pose", robot.home_pose.map((v) => fmt(v)).join(", ")],
  ]);
}

// -- geometry and tensions at the pose -----------------------------------------------------------
let frameView = null;
let lastGeometry = null;
let lastClearance = null;  // per cable {value [m], label} at the pose (POST /clearance)
let lastPolygonD = null;

function poseBody() {
  return { pose: S.pose, model: S.model };
}

async function updateGeometry() {
  if (!S.robot) return;
  const id = encodeURIComponent(S.robot.id);
  const body = poseBody();
  const g = await api(`/robots/${id}/geometry`, { method: "POST", body });
  if (!S.robot || encodeURIComponent(S.robot.id) !== id) return;
  lastGeometry = g;
  lastGeometry.pose = body.pose;
  drawFrame();
  cableTable();
}

/** Every cable's clearance at the pose (POST /robots/{id}/clearance, every pair): the smallest
 * over the pairs it is in, with that pair. A pose the service cannot check leaves none. */
async function updateClearance() {
  if (!S.robot) return;
  const robot = S.robot;
  const pose = S.pose.slice();
  let resp = null;
  try {
    resp = await api(`/robots/${encodeURIComponent(robot.id)}/clearance`,
      { method: "POST", body: { poses: [pose], model: S.model, detail: "pairs" } });
  } catch (_) { resp = null; }
  if (S.robot !== robot) return;
  lastClearance = resp ? cableClearances(resp, robot.cables) : null;
  const svg = $("frame-svg");
  if (resp) {
    svg.dataset.clearancePose = String(pose);  // the pose of the colours drawn (tests read it)
    svg.dataset.worstClearance = resp.worst === null ? "" : String(resp.worst);
    svg.dataset.interference = String(resp.interference);
  } else {
    delete svg.dataset.clearancePose;
  }
  drawFrame();
  cableTable();
}

/** Lengths, motor angles, the applied tensions and the clearances per cable at the pose. */
function cableTable() {
  const g = lastGeometry;
  if (!g) return;
  const t = S.tensions;
  const cl = lastClearance;
  const table = $("cable-table");
  table.replaceChildren();
  const head = document.createElement("tr");
  for (const h of ["cable", "length [m]", "motor [rad]", `tension [N] (${S.method})`,
    "clearance [mm]", "nearest"]) {
    const th = document.createElement("th"); th.textContent = h; head.appendChild(th);
  }
  table.appendChild(head);
  g.lengths.forEach((l, i) => {
    const tr = document.createElement("tr");
    const c = cl && cl[i] ? cl[i] : { value: null, label: null };
    [String(i + 1), fmt(l, 4), fmt(g.motor_positions[i], 4), t ? fmt(t[i], 1) : "–",
      c.value === null ? "–" : fmt(1000 * c.value, 2), c.label || "–"]
      .forEach((v) => { const td = document.createElement("td"); td.textContent = v; tr.appendChild(td); });
    table.appendChild(tr);
  });
}

const obstacleCache = new WeakMap();
function obstaclesFor(robot) {
  if (!obstacleCache.has(robot)) obstacleCache.set(robot, obstaclesOf(robot));
  return obstacleCache.get(robot);
}

function drawFrame() {
  if (!S.robot || !frameView) return;
  const g = lastGeometry && lastGeometry.lengths.length === S.robot.cables ? lastGeometry : null;
  frameView.set({
    exits: exitPoints(S.robot), box: frameBox(S.robot), pose: S.pose, geometry: g,
    platformAnchors: platformAnchorsOf(S.robot), tensions: S.tensions, tMin: S.tMin, tMax: S.tMax,
    sag: sagOf(), obstacles: obstaclesFor(S.robot), colourBy: $("cable-colour").value,
    clearance: lastClearance && lastClearance.length === S.robot.cables ? lastClearance : null,
    margin: 0,
  });
  const byClearance = $("cable-colour").value === "clearance";
  $("legend-tension").hidden = byClearance;
  $("legend-clearance").hidden = !byClearance;
  $("legend-obstacles").hidden = obstaclesFor(S.robot).length === 0;
}

/** The sagging cables at the pose (catenary robots with an applicable answer), else null. */
function sagOf() {
  const g = lastGeometry;
  const d = S.distribution;
  const svg = $("frame-svg");
  if (!g || !d || S.robot.cable_model !== "catenary" || !d.tensions
      || String(g.pose) !== String(d.pose)) {
    delete svg.dataset.sagPose;
    return null;
  }
  svg.dataset.sagPose = String(d.pose);  // the pose of the curves drawn (tests read it)
  const p = S.pose;
  const anchors = g.anchors.map((a) => [p[0] + a[0], p[1] + a[1], p[2] + a[2]]);
  return sagCurves(g.exit_points, anchors, (d.details || {}).catenary, d.tensions,
    linearMasses(S.robot), gravityNorm(S.robot));
}

const anchorCache = new WeakMap();
function platformAnchorsOf(robot) {
  if (!anchorCache.has(robot)) anchorCache.set(robot, anchorPoints(robot));
  return anchorCache.get(robot);
}

function wrenchBody() {
  const body = { pose: S.pose, model: S.model, nu: S.nu };
  if (S.wrench.some((v) => v !== 0)) body.external_wrench = S.wrench;
  return body;
}

async function updateTension() {
  if (!S.robot) return;
  const robot = S.robot;
  const id = encodeURIComponent(robot.id);
  const twoRedundant = robot.redundancy === 2;
  // the feasible set where the table serves it (straight cables: a catenary robot's set
  // depends on its tensions); the λ-plane drawing needs two coordinates
  const served = capability(robot, "polygon").served && robot.cable_model !== "catenary";
  const body = { ...wrenchBody(), method: S.method };
  const [poly, dist] = await Promise.all([
    served
      ? api(`/robots/${id}/polygon`, { method: "POST", body: { ...wrenchBody(), sotda: "sotda_corners" } })
      : Promise.resolve(null),
    api(`/robots/${id}/distribute`, { method: "POST", body }),
  ]);
  if (S.robot !== robot) return;  // another robot was selected meanwhile
  S.distribution = { ...dist, pose: body.pose };
  S.tensions = dist.feasible ? dist.tensions : null;
  const svg = $("polygon-svg");
  if (poly && !twoRedundant) {
    svg.replaceChildren();
    const lam = (p) => (p && p.lam ? p.lam.map((v) => fmt(v, 1)).join(", ") : "–");
    kvTable($("polygon-table"), [
      ["kind / status", `${poly.kind} / ${poly.status}`, poly.kind === "empty" ? "bad" : ""],
      ["redundancy / dimension", `${poly.redundancy} / ${poly.dimension}`],
      ["corners / facets", `${poly.vertices.length} / ${poly.facets.length}`],
      ["size in λ", poly.volume === null ? "–" : fmt(poly.volume, 1)],
      ["barycenter λ", lam(poly.barycenter)],
      ["SOTDA λ", lam(poly.so)],
      ["drawing", `the λ-plane needs redundancy 2 (this robot: ${robot.redundancy}): `
        + "the set is listed, the tensions drawn as bars"],
    ]);
  } else if (poly) {
    lastPolygonD = drawPolygon(svg, poly, dist.details ? dist.details.lambda : null);
    svg.dataset.revision = String(Number(svg.dataset.revision || 0) + 1);
    kvTable($("polygon-table"), [
      ["kind / status", `${poly.kind} / ${poly.status}`, poly.kind === "empty" ? "bad" : ""],
      ["corners", String(poly.vertices.length)],
      ["area [N²]", fmt(poly.area, 1)],
      ["barycenter λ", poly.barycenter.lam ? poly.barycenter.lam.map((v) => fmt(v, 1)).join(", ") : "–"],
      ["SOTDA λ", poly.so && poly.so.lam ? poly.so.lam.map((v) => fmt(v, 1)).join(", ") : "–"],
      ["ν-intermediate λ", poly.intermediate && poly.intermediate.lam ?
        poly.intermediate.lam.map((v) => fmt(v, 1)).join(", ") : "–"],
    ]);
  } else {
    svg.replaceChildren();
    const cat = dist.details && dist.details.catenary;
    kvTable($("polygon-table"), cat && Array.isArray(cat.sag_ratio) ? [
      ["fixed point", `${cat.iterations} passes, ${cat.evaluations} evaluations`
        + (cat.converged ? "" : " (not settled)"), cat.converged ? "" : "bad"],
      ["largest sag ratio", `${fmt(100 * Math.max(...cat.sag_ratio), 2)} %`],
      ["largest chord–tangent angle [°]",
        fmt((180 / Math.PI) * Math.max(...cat.chord_tangent_angle), 2)],
      ["exit tensions [N]", cat.exit_tensions.map((v) => fmt(v, 1)).join(", ")],
    ] : []);
  }
  const markers = poly && twoRedundant ? {
    bm: poly.barycenter.lam ? poly.barycenter.tensions : null,
    so: poly.so ? poly.so.tensions : null,
    is: poly.intermediate ? poly.intermediate.tensions : null,
  } : {};
  // the reply rule: only an applicable answer carries tensions; a stop shows its diagnostic
  // solution (never the command), drawn red, or, for a singular pose, empty bars
  const barState = dist.action === "emergency_stop" ? "bad" : (dist.feasible ? "ok" : "warn");
  const shown = dist.tensions || dist.diagnostic_tensions || null;
  drawBars($("bars-svg"), shown, S.tMin, S.tMax, markers, barState);
  $("bars-svg").dataset.robot = robot.id;
  $("tension-method").textContent = `(${dist.method})`;
  const bad = dist.action === "emergency_stop";
  kvTable($("distribution-table"), [
    ["status", dist.status, bad ? "bad" : "good"],
    ["action", dist.action, bad ? "bad" : ""],
    ["bars show", dist.tensions ? "the command" : (dist.diagnostic_tensions
      ? "diagnostic tensions (not a command)" : "no tensions"), bad ? "bad" : ""],
    ["residual ‖W t + w‖∞ [N]", fmt(dist.residual)],
    ["margin to t_min / t_max [N]", `${fmt(dist.margin_min, 1)} / ${fmt(dist.margin_max, 1)}`],
    ["wrench balanced [N, N·m]", dist.wrench.map((v) => fmt(v, 1)).join(", ")],
    ["server compute [µs]", fmt(dist.compute_us, 0)],
    ["message", dist.message || "–"],
  ]);
  cableTable();
  setBanner("tension", bad
    ? `${dist.status.toUpperCase()} at this pose and wrench (${dist.method}) — action: emergency_stop`
      + (dist.message ? ` — ${dist.message}` : "")
    : null);
  drawFrame();
}

const refresh = coalesce(async () => {
  try {
    await Promise.all([updateTension(), updateGeometry(), updateClearance()]);
  } catch (err) {
    notice(describe(err));
  }
}, 30);

subscribe((kind) => {
  if (kind === "robot" || kind === "model" || kind === "pose" || kind === "wrench"
      || kind === "options") refresh();
});

/** The `d` of the last polygon drawn (tests read it through the DOM as well). */
export function polygonPath() { return lastPolygonD; }

// -- start ---------------------------------------------------------------------------------------
async function main() {
  initToken();
  initTabs();
  initOptions();
  buildWrenchControls();
  frameView = new FrameView($("frame-svg"));
  $("cable-colour").addEventListener("change", () => drawFrame());
  onModelTag(seenModel);
  const ctx = { notice, setBanner, describe, onTab, activeTab, seenModel };
  new WorkspaceView(ctx);
  new EstopView(ctx);
  new LiveView(ctx);
  const sel = $("robot-select");
  sel.addEventListener("change", () => selectRobot(sel.value).catch((e) => notice(describe(e))));
  showTab(window.location.hash.slice(1) || "robot");
  await ensureRobots();
  // a change made elsewhere shows within seconds even when this page sends nothing; every
  // answer's X-CDPR-Model header and the stream's replies say it sooner
  setInterval(() => {
    if (S.robot && document.visibilityState === "visible") {
      api(`/robots/${encodeURIComponent(S.robot.id)}/model`)
        .then((active) => seenModel(active.tag)).catch(() => {});
    }
  }, MODEL_POLL_MS);
}

const MODEL_POLL_MS = 5000;

main();
