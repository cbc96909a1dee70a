"""Compiled (numba) per-cable solves of the elastic catenary (same formulas as
:mod:`models.catenary`, step for step, so the results agree to rounding).

The reference functions in :mod:`models.catenary` are vectorised numpy over the m cables: a
solve costs some 40 numpy calls per Newton step, which dominates for the 4…8 cables of one
pose. Here each cable is a plain scalar loop: Newton on Irvine's two equations with their exact
Jacobian (the flexibility ∂(x, z)/∂(H, V_B)), the cancellation-free forms of the module doc of
:mod:`models.catenary`, the same damping and tolerance. Every entry takes arrays (m,) of one
length and fills output arrays (m,); symbols and units as in :mod:`models.catenary`
(x span [m], z height [m], τ tension [N], w weight [N/m], E S axial rigidity [N], L unstrained
length [m], H and V_B the anchor force components [N], θ the anchor angle [rad]).

All functions are ``@njit(cache=True)``; compiled code is cached in ``__pycache__``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
F = TypeVar("F", bound=Callable[..., Any])


def jit(fn: F) -> F:
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(fn))


@jit
def asinh_term(H: float, VB: float, L: float, w: float) -> float:
    """(1 / w) [asinh(V_A / H) − asinh(V_B / H)] [m/N] without cancellation."""
    p = (VB + w * L) / H
    q = VB / H
    rp = math.sqrt(1.0 + p * p)
    rq = math.sqrt(1.0 + q * q)
    if p * q > 0:
        delta_over_w = (L / H) * (p + q) / (p * rq + q * rp)
        delta = w * delta_over_w
        over_w = delta_over_w
    else:
        delta = p * rq - q * rp
        over_w = delta / w
    ratio = math.asinh(delta) / delta if delta != 0.0 else 1.0
    return ratio * over_w


@jit
def end(H: float, VB: float, L: float, w: float, EA: float) -> tuple[float, float]:
    """(x, z) [m] of the point at unstrained arc length L from the anchor."""
    VA = VB + w * L
    tA = math.hypot(H, VA)
    tB = math.hypot(H, VB)
    x = H * L / EA + H * asinh_term(H, VB, L, w)
    z = (VB * L + 0.5 * w * L * L) / EA + L * (VA + VB) / (tA + tB)
    return x, z


@jit
def flexibility(H: float, VB: float, L: float, w: float, EA: float) -> tuple[float, float, float]:
    """(f_xx, f_xz, f_zz) of ∂(x, z)/∂(H, V_B) at fixed L [m/N] (symmetric)."""
    VA = VB + w * L
    tA = math.hypot(H, VA)
    tB = math.hypot(H, VB)
    if VA * VB > 0:
        sin_d = H * H * L * (VA + VB) / (VA * tB + VB * tA) / (tA * tB)
    else:
        sin_d = (VA * tB - VB * tA) / w / (tA * tB)
    cos_d = -H * L * (VA + VB) / (tA * tB * (tA + tB))
    return L / EA + asinh_term(H, VB, L, w) - sin_d, cos_d, L / EA + sin_d


@jit
def from_tension(
    x: Array,
    z: Array,
    tau: Array,
    w: Array,
    EA: Array,
    theta0: Array,
    L0: Array,
    use_start: bool,
    tol_rel: float,
    max_it: int,
    theta: Array,
    L: Array,
    converged: npt.NDArray[np.bool_],
) -> int:
    """Newton on (θ, L) per cable (``models.catenary.solve_from_tension``): fills θ, L and
    converged (m,); returns the largest number of steps a cable took."""
    limit = 0.5 * math.pi * (1.0 - 1e-12)
    most = 0
    for i in range(x.size):
        chord = math.hypot(x[i], z[i])
        if use_start:
            th, Li = theta0[i], L0[i]
        else:
            th, Li = math.atan2(z[i], x[i]), chord / (1.0 + tau[i] / EA[i])
        tol = tol_rel * (chord + 1.0)
        ok = False
        steps = 0
        for _ in range(max_it + 1):
            H, VB = tau[i] * math.cos(th), tau[i] * math.sin(th)
            xe, ze = end(H, VB, Li, w[i], EA[i])
            rx, rz = xe - x[i], ze - z[i]
            if abs(rx) <= tol and abs(rz) <= tol:
                ok = True
                break
            if steps == max_it:
                break
            steps += 1
            fxx, fxz, fzz = flexibility(H, VB, Li, w[i], EA[i])
            VA = VB + w[i] * Li
            tA = math.hypot(H, VA)
            a = -VB * fxx + H * fxz
            c = -VB * fxz + H * fzz
            b = H / EA[i] + H / tA
            d = VA / EA[i] + VA / tA
            det = a * d - b * c
            if det == 0.0 or not math.isfinite(det):
                dth, dL = 0.0, 0.0
            else:
                dth = -(d * rx - b * rz) / det
                dL = -(-c * rx + a * rz) / det
                if not (math.isfinite(dth) and math.isfinite(dL)):
                    dth, dL = 0.0, 0.0
            s = min(1.0, 0.2 / max(abs(dth), 1e-300))
            if Li + s * dL < 0.5 * Li:
                s = 0.5 * Li / max(abs(dL), 1e-300)
            th = min(max(th + s * dth, -limit), limit)
            Li = Li + s * dL
        theta[i], L[i], converged[i] = th, Li, ok
        most = max(most, steps)
    return most


@jit
def anchor_angle_rate(H: Array, VB: Array, L: Array, w: Array, EA: Array, out: Array) -> None:
    """dθ_B/dτ_B [rad/N] per cable at fixed ends into ``out`` (m,): how the tangent at the
    anchor turns with the anchor tension (L free). The implicit function theorem on the ends
    (x, z)(θ, L; τ) = const with :func:`from_tension`'s Jacobian ∂(x, z)/∂(θ, L) and
    ∂(x, z)/∂τ = flexibility · (cos θ, sin θ); 0 where that Jacobian is singular."""
    for i in range(H.size):
        out[i] = _angle_rate(H[i], VB[i], L[i], w[i], EA[i])


@jit
def wrench_column_rate(
    H: Array, VB: Array, L: Array, w: Array, EA: Array, e_h: Array, e_z: Array, b: Array, out: Array
) -> None:
    """d/dτ_B,i of the wrench matrix's column i, [u_i ; b_i × u_i] [1/N], into ``out`` (6, m):
    u = cos θ e_h + sin θ e_z turns by (−sin θ e_h + cos θ e_z) dθ_B/dτ_B
    (:func:`anchor_angle_rate`); e_h (m, 3), e_z (3,), b = R b_i (m, 3) [m]."""
    for i in range(H.size):
        r = _angle_rate(H[i], VB[i], L[i], w[i], EA[i])
        tau = math.hypot(H[i], VB[i])
        s_, c_ = -VB[i] / tau * r, H[i] / tau * r
        u0 = s_ * e_h[i, 0] + c_ * e_z[0]
        u1 = s_ * e_h[i, 1] + c_ * e_z[1]
        u2 = s_ * e_h[i, 2] + c_ * e_z[2]
        out[0, i], out[1, i], out[2, i] = u0, u1, u2
        out[3, i] = b[i, 1] * u2 - b[i, 2] * u1
        out[4, i] = b[i, 2] * u0 - b[i, 0] * u2
        out[5, i] = b[i, 0] * u1 - b[i, 1] * u0


@jit
def _angle_rate(h: float, vb: float, Li: float, wi: float, EAi: float) -> float:
    """dθ_B/dτ_B [rad/N] of one cable (:func:`anchor_angle_rate`)."""
    tau = math.hypot(h, vb)
    ct, st = h / tau, vb / tau
    fxx, fxz, fzz = flexibility(h, vb, Li, wi, EAi)
    VA = vb + wi * Li
    tA = math.hypot(h, VA)
    a = -vb * fxx + h * fxz  # ∂x/∂θ
    c = -vb * fxz + h * fzz  # ∂z/∂θ
    b = h / EAi + h / tA  # ∂x/∂L
    d = VA / EAi + VA / tA  # ∂z/∂L
    p = fxx * ct + fxz * st  # ∂x/∂τ
    q = fxz * ct + fzz * st  # ∂z/∂τ
    det = a * d - b * c
    r = -(d * p - b * q) / det if det != 0.0 else 0.0
    return r if math.isfinite(r) else 0.0


@jit
def from_length(
    x: Array,
    z: Array,
    L: Array,
    w: Array,
    EA: Array,
    tol_rel: float,
    max_it: int,
    H_out: Array,
    VB_out: Array,
    converged: npt.NDArray[np.bool_],
) -> int:
    """Newton on (H, V_B) per cable (``models.catenary.solve_from_length``): fills H, V_B and
    converged (m,); returns the largest number of steps a cable took."""
    most = 0
    for i in range(x.size):
        chord = math.hypot(x[i], z[i])
        Li, wi, EAi = L[i], w[i], EA[i]
        if chord > Li * (1.0 + 1e-9):  # taut: the straight elastic cable along the chord
            t0 = EAi * (chord / Li - 1.0) + 0.5 * wi * Li
            H = t0 * x[i] / chord
            VB = t0 * z[i] / chord - 0.5 * wi * Li
        else:  # slack: Irvine's parabolic estimate
            lam = math.sqrt(max(3.0 * ((Li * Li - z[i] * z[i]) / (x[i] * x[i]) - 1.0), 0.04))
            H = abs(wi * x[i] / (2.0 * lam))
            VB = 0.5 * wi * (z[i] / math.tanh(lam) + Li) - wi * Li
        tol = tol_rel * (chord + 1.0)
        ok = False
        steps = 0
        for _ in range(max_it + 1):
            xe, ze = end(H, VB, Li, wi, EAi)
            rx, rz = xe - x[i], ze - z[i]
            if abs(rx) <= tol and abs(rz) <= tol:
                ok = True
                break
            if steps == max_it:
                break
            steps += 1
            fxx, fxz, fzz = flexibility(H, VB, Li, wi, EAi)
            det = fxx * fzz - fxz * fxz
            dH = -(fzz * rx - fxz * rz) / det
            dV = -(-fxz * rx + fxx * rz) / det
            scale = 0.5 * H / max(abs(dH), 1e-300) if H + dH < 0.5 * H else 1.0
            H = H + scale * dH
            VB = VB + scale * dV
        H_out[i], VB_out[i], converged[i] = H, VB, ok
        most = max(most, steps)
    return most


@jit
def mid_span_sag(
    span: Array,
    height: Array,
    H: Array,
    VB: Array,
    L: Array,
    w: Array,
    EA: Array,
    max_it: int,
    out: Array,
) -> None:
    """Mid-span sag [m] per cable (``models.catenary.Catenary.sag``) into ``out`` (m,)."""
    for i in range(span.size):
        if not span[i] > 0:
            out[i] = 0.0
            continue
        half = 0.5 * span[i]
        s = 0.5 * L[i]
        for _ in range(max_it):
            xs, _zs = end(H[i], VB[i], s, w[i], EA[i])
            tau = math.hypot(H[i], VB[i] + w[i] * s)
            step = (xs - half) / (H[i] / tau + H[i] / EA[i])
            s = min(max(s - step, 0.0), L[i])
            if abs(step) <= 1e-15 * (L[i] + 1.0):
                break
        _xs, zs = end(H[i], VB[i], s, w[i], EA[i])
        out[i] = 0.5 * height[i] - zs


@jit
def minimum_tension(span: Array, height: Array, weight: Array, out: Array) -> None:
    """The smallest anchor tension [N] of an inextensible catenary B → A per cable
    (``models.catenary.minimum_tension``: golden section on log a) into ``out`` (m,)."""
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    for i in range(span.size):
        x = max(span[i], 1e-12)
        h, wi = height[i], weight[i]
        chord = math.hypot(x, h)
        lo = math.log(chord) - 8.0
        hi = math.log(chord) + 12.0
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        fc, fd = _hang(c, x, h, wi), _hang(d, x, h, wi)
        for _ in range(60):
            if fc < fd:
                hi = d
            else:
                lo = c
            c, d = hi - g * (hi - lo), lo + g * (hi - lo)
            fc, fd = _hang(c, x, h, wi), _hang(d, x, h, wi)
        out[i] = min(fc, fd)


@jit
def _hang(log_a: float, x: float, h: float, w: float) -> float:
    a = math.exp(log_a)
    sh = math.sinh(x / (2.0 * a))
    if not math.isfinite(sh):
        return math.inf
    xi = a * math.asinh(h / (2.0 * a * sh)) - 0.5 * x
    r = xi / a
    if abs(r) > 700.0:
        return math.inf
    return w * a * math.cosh(r)


__all__ = [
    "anchor_angle_rate",
    "asinh_term",
    "end",
    "flexibility",
    "from_length",
    "from_tension",
    "mid_span_sag",
    "minimum_tension",
    "wrench_column_rate",
]
