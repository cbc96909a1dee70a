// Obstacles and clearances for the console: the cell's solids from the robot definition
// (box, cylinder, sphere, mesh hull), the outline of each under a projection, and the colour of
// a cable by its clearance (POST /robots/{id}/clearance at the shown pose).
//
// Every obstacle is convex, so its outline under an orthographic projection is the 2-D convex
// hull of the projected points of its surface: a box's 8 corners, a mesh's hull vertices, and
// samples of a cylinder's two rims and of a sphere.

const RING = 32;  // samples of a rim or a sphere's circle

/** R = Rz·Ry·Rx of XYZ Euler angles [rad] (the definition's convention), as rows. */
export function eulerMatrix(e) {
  const [a, b, c] = e || [0, 0, 0];
  const [ca, sa, cb, sb, cc, sc] = [Math.cos(a), Math.sin(a), Math.cos(b), Math.sin(b),
    Math.cos(c), Math.sin(c)];
  return [
    [cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
    [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
    [-sb, cb * sa, cb * ca],
  ];
}

function apply(R, v) {
  return [0, 1, 2].map((k) => R[k][0] * v[0] + R[k][1] * v[1] + R[k][2] * v[2]);
}

function perpendicular(axis) {
  const n = Math.hypot(...axis) || 1;
  const a = axis.map((v) => v / n);
  const t = Math.abs(a[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
  const u = [a[1] * t[2] - a[2] * t[1], a[2] * t[0] - a[0] * t[2], a[0] * t[1] - a[1] * t[0]];
  const nu = Math.hypot(...u);
  const uu = u.map((v) => v / nu);
  const w = [a[1] * uu[2] - a[2] * uu[1], a[2] * uu[0] - a[0] * uu[2], a[0] * uu[1] - a[1] * uu[0]];
  return [a, uu, w];
}

/** Points (k, 3) [m, F_b] of an obstacle's surface whose projected hull is its outline, and
 * its edges (pairs of indices) worth drawing for depth (a box's 12 edges, a cylinder's rims).
 * null for an entry the console cannot read (a mesh given only as a file name). */
export function obstacleSolid(ob) {
  const kind = ob.shape;
  if (kind === "box") {
    const R = eulerMatrix(ob.orientation);
    const h = ob.half_extents;
    const pts = [];
    for (const i of [-1, 1]) for (const j of [-1, 1]) for (const k of [-1, 1]) {
      const d = apply(R, [i * h[0], j * h[1], k * h[2]]);
      pts.push([ob.centre[0] + d[0], ob.centre[1] + d[1], ob.centre[2] + d[2]]);
    }
    const edges = [];
    for (let a = 0; a < 8; a++) for (let b = a + 1; b < 8; b++) {
      const diff = a ^ b;
      if (diff === 1 || diff === 2 || diff === 4) edges.push([a, b]);
    }
    return { points: pts, edges };
  }
  if (kind === "cylinder") {
    const [a, u, w] = perpendicular(ob.axis || [0, 0, 1]);
    const half = ob.length / 2;
    const pts = [];
    const edges = [];
    for (const s of [-1, 1]) {
      const c = ob.centre.map((v, k) => v + s * half * a[k]);
      const start = pts.length;
      for (let n = 0; n < RING; n++) {
        const t = (2 * Math.PI * n) / RING;
        pts.push(c.map((v, k) => v + ob.radius * (Math.cos(t) * u[k] + Math.sin(t) * w[k])));
        edges.push([start + n, start + ((n + 1) % RING)]);
      }
    }
    return { points: pts, edges };
  }
  if (kind === "sphere") {
    const pts = [];
    const n = 4 * RING;  // a Fibonacci sphere: its projected hull is the circle to < 1 %
    for (let i = 0; i < n; i++) {
      const z = 1 - (2 * (i + 0.5)) / n;
      const r = Math.sqrt(1 - z * z);
      const t = i * Math.PI * (3 - Math.sqrt(5));
      pts.push([ob.centre[0] + ob.radius * r * Math.cos(t),
        ob.centre[1] + ob.radius * r * Math.sin(t), ob.centre[2] + ob.radius * z]);
    }
    return { points: pts, edges: [] };
  }
  if (kind === "mesh" && Array.isArray(ob.vertices)) {
    const pose = ob.pose || [0, 0, 0, 0, 0, 0];
    const R = eulerMatrix(pose.slice(3));
    const s = ob.scale === undefined ? 1 : ob.scale;
    const pts = ob.vertices.map((v) => {
      const d = apply(R, [v[0] * s, v[1] * s, v[2] * s]);
      return [d[0] + pose[0], d[1] + pose[1], d[2] + pose[2]];
    });
    return { points: pts, edges: [] };
  }
  return null;
}

/** The definition's obstacles as {name, shape, points, edges} (unreadable entries left out). */
export function obstaclesOf(robot) {
  const list = ((robot && robot.definition) || {}).obstacles || [];
  const out = [];
  for (const ob of list) {
    const solid = obstacleSolid(ob);
    if (solid) out.push({ name: ob.name, shape: ob.shape, ...solid });
  }
  return out;
}

/** 2-D convex hull (Andrew's monotone chain) of points [[x, y], …], counter-clockwise. */
export function hull2d(points) {
  const p = [...points].sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (p.length < 3) return p;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const lower = [];
  for (const q of p) {
    while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop();
    lower.push(q);
  }
  const upper = [];
  for (let i = p.length - 1; i >= 0; i--) {
    const q = p[i];
    while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop();
    upper.push(q);
  }
  return lower.slice(0, -1).concat(upper.slice(0, -1));
}

/** SVG path `d` of a closed polygon [[x, y], …]. */
export function polygonD(pts) {
  return pts.map((q, k) => `${k ? "L" : "M"}${q[0].toFixed(2)},${q[1].toFixed(2)}`).join(" ") + " Z";
}

/** Clearance classes [m] above the margin: < NEAR is "near", < SAFE "close", else "clear". */
export const NEAR = 0.005;
export const SAFE = 0.02;
export const CLEARANCE_COLOURS = {
  interference: "#c62828", near: "#ef6c00", close: "#f9a825", clear: "#2e7d32", none: "#90a4ae",
};

/** The class of a clearance c [m] against the margin [m]. */
export function clearanceClass(c, margin = 0) {
  if (c === null || c === undefined || !Number.isFinite(c)) return "none";
  if (c < margin) return "interference";
  if (c < margin + NEAR) return "near";
  if (c < margin + SAFE) return "close";
  return "clear";
}

/** A pair's label with the cables numbered as the console shows them (1-based): the service's
 * 'cables[0]–column' reads 'cable 1–column'. */
export function pairLabel(label) {
  return String(label).replace(/cables\[(\d+)\]/g, (_, k) => `cable ${Number(k) + 1}`);
}

/** Per cable (m): its smallest clearance [m] over every pair it is in and that pair's label,
 * from a ClearanceResponse of one pose with detail 'pairs'. */
export function cableClearances(resp, m) {
  const out = Array.from({ length: m }, () => ({ value: null, label: null }));
  const pose = resp && resp.poses && resp.poses[0];
  if (!pose || !pose.clearances) return out;
  resp.pairs.forEach((pair, k) => {
    const c = pose.clearances[k];
    for (const i of pair.cables) {
      if (i < m && (out[i].value === null || c < out[i].value)) out[i] = { value: c, label: pairLabel(pair.label) };
    }
  });
  return out;
}
