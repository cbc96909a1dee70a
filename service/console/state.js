// The console's shared state: the selected robot, the pose and wrench the operator sets, the
// distribution options; views subscribe to changes.

export const POSE_LABELS = ["x", "y", "z", "φx", "φy", "φz"];
export const WRENCH_LABELS = ["fx", "fy", "fz", "mx", "my", "mz"];

export const S = {
  robot: null,        // RobotDetail (GET /robots/{id})
  active: null,       // ActiveModelOut (GET /robots/{id}/model): what computes the answers
  pose: [0, 0, 0, 0, 0, 0],
  wrench: [0, 0, 0, 0, 0, 0],  // external wrench w_e [N, N·m]
  method: "barycenter",
  nu: 0.5,
  model: "I",         // the geometric model sent; set to the robot's own on selection
  tMin: [],
  tMax: [],
  tensions: null,     // the applied distribution's tensions at the pose (for the frame colours)
};

const listeners = [];

/** fn(kind): kind is 'robot', 'model', 'pose', 'wrench', 'options' or 'tensions'. */
export function subscribe(fn) { listeners.push(fn); }

export function emit(kind) {
  for (const fn of listeners) {
    try { fn(kind); } catch (err) { reportError(err); }
  }
}

let errorSink = null;
export function onError(fn) { errorSink = fn; }
export function reportError(err) { if (errorSink) errorSink(err); }

function perCable(value, m, fallback) {
  if (Array.isArray(value)) return value.map(Number);
  const v = value === undefined || value === null ? fallback : Number(value);
  return Array(m).fill(v);
}

/** Per-cable tension bounds [N] from the definition's tension_limits (scalar or per cable). */
export function tensionBounds(robot) {
  const def = robot.definition || {};
  const lim = def.tension_limits || {};
  const m = robot.cables;
  return [perCable(lim.min, m, 0), perCable(lim.max, m, 1)];
}

/** The definition's frame box {min, max} [m], else the exit points' bounding box. */
export function frameBox(robot) {
  const def = robot.definition || {};
  if (def.frame && def.frame.min && def.frame.max) return { min: def.frame.min, max: def.frame.max };
  const pts = (def.cables || []).map((c) => c.exit_point);
  if (!pts.length) return null;
  const min = [0, 1, 2].map((k) => Math.min(...pts.map((p) => p[k])));
  const max = [0, 1, 2].map((k) => Math.max(...pts.map((p) => p[k])));
  return { min, max };
}

export function exitPoints(robot) {
  return ((robot.definition || {}).cables || []).map((c) => c.exit_point);
}

/** Platform points b_i (m,3) [m] in F_p: each cable's anchor_point, or the shared
 * platform_points by platform_point_index; a point mass (neither): the origin. */
export function anchorPoints(robot) {
  const def = robot.definition || {};
  const shared = def.platform_points || [];
  return (def.cables || []).map((c) => {
    if (Array.isArray(c.anchor_point)) return c.anchor_point;
    if (Number.isInteger(c.platform_point_index) && shared[c.platform_point_index]) {
      return shared[c.platform_point_index];
    }
    return [0, 0, 0];
  });
}

/** The pose and wrench coordinates (indices into the 6-vectors) a robot of `motion` moves
 * in: spatial all six, a point mass x, y, z, a planar platform x, y, θ (φz). */
export const MOTION_ROWS = { spatial: [0, 1, 2, 3, 4, 5], point_mass: [0, 1, 2], planar: [0, 1, 5] };

export function motionRows(robot) {
  return MOTION_ROWS[robot && robot.motion] || MOTION_ROWS.spatial;
}

/** One row of the robot's capability table (GET /robots/{id} `capabilities`): {capability,
 * served, reason, methods}; a row the answer lacks counts as served (an older server). */
export function capability(robot, key) {
  const row = ((robot && robot.capabilities) || []).find((c) => c.capability === key);
  return row || { capability: key, served: true, reason: null, methods: null };
}

/** Linear mass μ_i [kg/m] of every cable (scalar or per cable; 0 when not given). */
export function linearMasses(robot) {
  const mat = (robot.definition || {}).cable_material || {};
  return perCable(mat.linear_mass, robot.cables, 0);
}

/** |g| [m/s²] of the definition (default 9.81). */
export function gravityNorm(robot) {
  const g = (robot.definition || {}).gravity;
  if (Array.isArray(g) && g.length === 3) return Math.hypot(g[0], g[1], g[2]);
  if (Number.isFinite(g)) return Math.abs(g);
  return 9.81;
}
