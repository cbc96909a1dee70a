// Sagging cables for the frame view: the catenary of each cable from the figures of a
// /distribute answer of a robot with `cable_model: catenary` (`details.catenary`).
//
// One cable hangs in the vertical plane through its anchor B (on the platform) and its exit
// point A. With x the horizontal distance from B towards A, the anchor tension τ_B and the
// tangent's elevation θ_B = β − α (β the chord's elevation, α the answer's chord–tangent
// angle: a hanging cable leaves both ends below its chord), H = τ_B cos θ_B, V_B = τ_B sin θ_B
// and w = μ |g| the weight per length, the inextensible catenary is
//
//     z(x) = (H / w) [cosh(w x / H + a) − cosh(a)],  a = asinh(V_B / H).
//
// The cable's stretch (τ / E S, 1e-4 on camera4) is left out of the drawing; the curve is
// closed on A by a linear correction of z over the span (its size is `closure`). The mid-span
// sag of the drawn curve (vertical distance from the chord at half the span) is returned next
// to the answer's own figure (sag ratio × chord) so the two can be compared.

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }

/**
 * The drawn cable from B (3) to A (3) [m, F_b, z up].
 * tauB [N]: anchor tension; angle [rad]: chord–tangent angle at the anchor; w [N/m]: weight
 * per length; n: segments. Returns {points: (n+1, 3) [m] from B to A, sag [m]: the drawn
 * curve's mid-span sag, closure [m]: the end correction, straight: true when drawn as the
 * chord (no weight, a vertical cable or figures missing)}.
 */
export function catenaryCurve(B, A, tauB, angle, w, n = 32) {
  const d = sub(A, B);
  const span = Math.hypot(d[0], d[1]);
  const chord = Math.hypot(span, d[2]);
  const straight = () => ({
    points: Array.from({ length: n + 1 }, (_, k) => B.map((v, j) => v + (d[j] * k) / n)),
    sag: 0, closure: 0, straight: true,
  });
  if (!(w > 0) || !(tauB > 0) || !Number.isFinite(angle) || span < 1e-9 * Math.max(1, chord)) {
    return straight();
  }
  const eh = [d[0] / span, d[1] / span];
  const beta = Math.atan2(d[2], span);
  const theta = beta - Math.abs(angle);
  const H = tauB * Math.cos(theta);
  const VB = tauB * Math.sin(theta);
  if (!(H > 0)) return straight();
  const a = Math.asinh(VB / H);
  const c = H / w;
  const zOf = (x) => c * (Math.cosh(x / c + a) - Math.cosh(a));
  const closure = d[2] - zOf(span);
  const z = (x) => zOf(x) + (closure * x) / span;
  const points = [];
  for (let k = 0; k <= n; k++) {
    const x = (span * k) / n;
    points.push([B[0] + eh[0] * x, B[1] + eh[1] * x, B[2] + z(x)]);
  }
  const sag = d[2] / 2 - z(span / 2);
  return { points, sag, closure, straight: false };
}

/**
 * Per-cable curves for a catenary answer. exits (m,3), anchors (m,3) at the pose [m];
 * catenary: the answer's `details.catenary`; tensions (m) [N] at the anchors; mu (m) [kg/m];
 * g [m/s²]. Returns (m) {points, sag, answerSag, closure, straight} or null when the answer
 * has no sag figures (no catenary settled).
 */
export function sagCurves(exits, anchors, catenary, tensions, mu, g) {
  if (!catenary || !Array.isArray(catenary.chord_tangent_angle) || !Array.isArray(tensions)) {
    return null;
  }
  return exits.map((A, i) => {
    const B = anchors[i];
    const curve = catenaryCurve(B, A, tensions[i], catenary.chord_tangent_angle[i], mu[i] * g);
    const chord = Math.hypot(...sub(A, B));
    const ratio = (catenary.sag_ratio || [])[i];
    return { ...curve, answerSag: Number.isFinite(ratio) ? ratio * chord : null };
  });
}
