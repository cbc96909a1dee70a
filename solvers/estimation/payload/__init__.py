"""Payload mass and centre-of-mass estimation from cable tensions (thesis §2.7, Eq. 2.56–2.57).

With gravity the only external wrench, static equilibrium W t + w_g = 0 gives

    w_g(m, s) = [m a ; (R h) × a],   a = g = [0, 0, −9.81],   h = m s  (s: CoM in F_p),

which is *linear* in θ = [m, h_x, h_y, h_z]: w_g = G(R, a) θ. So each sample gives six linear
equations G θ = y with y = −W t (W from the desired or estimated pose, model I or II), solved as
a generalised least-squares problem weighted by the tension-noise covariance
Σ_y = W diag(σ_t²) Wᵀ. The estimator accumulates the information H = Σ Gᵀ Σ_y⁻¹ G and
f = Σ Gᵀ Σ_y⁻¹ y (per sample, over a window, or recursively with a forgetting factor) and solves a
4×4 system; the covariance of θ is H⁻¹ (known σ_t) or σ̂² H⁻¹ with σ̂² = rss / (6 N − rank H)
from the residuals. Noise model (``tension_noise``): "absolute" (σ_t [N] per cable, the same in
every sample) or "relative" (σ_t,k,i = ρ |t_k,i|, ρ = tension_std, e.g. 0.01: force sensors
whose noise scales with the load). When the noise is proportional to the tension, the absolute
model weights the cables wrongly and its std is optimistic (≈ 8–10 % at 1 % noise, 5 poses,
measured against Monte Carlo); the relative model's std matches the spread (≈ 1 %, 10 000 runs).
The relative model's weights use the tensions the estimate predicts
(:func:`~.model.fitted_tensions`, iterated): weights from the measured tensions correlate with
their noise and bias the mass low (−2 kg at 5 %); the predicted ones leave no measurable bias.

Single static sample (the per-cycle path): only rows 2–4 of G are non-zero and they depend on θ
through u = [m, (R h)_x, (R h)_y] alone, G θ = E B u with the constant
B = g [[−1, 0, 0], [0, 0, −1], [0, 1, 0]]. The GLS estimate of μ = B u is the conditional mean
μ̂ = y₃ − Σ₃ₒ Σₒₒ⁻¹ yₒ (o = rows 0, 1, 5) with covariance C = Σ₃₃ − Σ₃ₒ Σₒₒ⁻¹ Σₒ₃: one 3×3 solve.
The CoM component along the vertical, (R h)_z, stays at the prior:
θ = J u + n (n·θ_prior) with J = [[1, 0, 0], [0, R₀ᵀ, R₁ᵀ]], n = [0, R₂ᵀ] (R_k row k of R), and
cov θ = J B⁻¹ C B⁻ᵀ Jᵀ = H⁺. All of it (W from the symbolic IGM included) is one compiled CasADi
Function evaluated through ``Function.buffer()`` (≈1 µs call overhead); the recursive estimator
adds LAPACK dsyevd on H and a second compiled Function. The numpy version of the same algebra
(W from :mod:`models.fastpath`) is the fallback when a bound is violated (bounded QP) or the
compiled geometry is singular.

Inertial compensation (accelerations v̇ = [p̈, ω̇], optionally twists v = [ṗ, ω], all in F_b):
the cables produce W t = 𝕀_p v̇ + C v − w_g (:func:`models.dynamics.dynamic_wrench`). Every term
that involves only m and MS = R h is linear in θ and kept exactly:

    force   m (p̈ − g) + (ω̇ × + [ω]ₓ²) R h,        moment   (R h) × (p̈ − g) + I_P ω̇ + ω × I_P ω.

The rotational inertia about P, I_P = R I_G Rᵀ − [R h]ₓ² / m, is *not* linear in θ (it depends on
the inertia tensor and on h h ᵀ / m). Approximation: I_P is taken as known, that of the robot's
nominal platform (``robot.platform``: mass, CoM, inertia; the parallel-axis term included), so
only the payload's contribution to the rotational inertia about P is neglected. The known part is
evaluated with ``dynamic_wrench`` itself: b = dynamic_wrench(nominal) + G θ_nominal = [0 ;
I_P ω̇ + ω × I_P ω], and y = −W t + b. ``inertia_passes`` > 0 (batch estimate) re-evaluates b at
the current estimate (``dynamic_wrench(mass=m̂, com=ŝ)``, i.e. models.dynamics' convention that
the inertia tensor scales with the mass) and re-solves: a fixed point that removes the
approximation when the payload follows that convention.

Observability: without roll/pitch, R h × a does not involve the vertical component of R h, so
z_G (more generally the CoM component along the vertical seen in F_p) is unobservable. The
estimator detects the null space of H, keeps the unobservable part at the prior (the robot's
nominal CoM) and reports those components as UNOBSERVABLE (std = inf).

Bounds: m ≥ ``min_mass`` and the CoM inside the platform box |s_k| ≤ box_k, i.e. the linear
constraints −box_k m ≤ h_k ≤ box_k m. Only when the unconstrained estimate violates them, the
bounded convex QP in θ is solved with CasADi (qpOASES), built once and reused.

Modules (one concept each; this package re-exports the public API):

* :mod:`.model` — result types and statuses, the regressor G, the per-sample information;
* :mod:`.inputs` — input checks, the tension-noise model, priors;
* :mod:`.uncertainty` — observability, noise scale, the delta method, the mass guard;
* :mod:`.solve` — one information set: minimum deviation from the prior, the bounded QP;
* :mod:`.compiled` — the compiled per-cycle Functions and their named output slots;
* :mod:`.one_shot` — :func:`estimate_payload` (one estimate over N samples);
* :mod:`.window` — :func:`estimate_payload_series` (per sample or sliding window);
* :mod:`.recursive` — :class:`RecursivePayloadEstimator` (forgetting factor);
* :mod:`.torques` — :func:`tensions_from_torques`.
"""

from solvers.estimation.payload.model import (
    Observability,
    PayloadEstimate,
    PayloadSeries,
    PayloadStatus,
    regressor,
)
from solvers.estimation.payload.one_shot import estimate_payload
from solvers.estimation.payload.recursive import RecursivePayloadEstimator
from solvers.estimation.payload.torques import tensions_from_torques
from solvers.estimation.payload.window import estimate_payload_series

__all__ = [
    "Observability",
    "PayloadEstimate",
    "PayloadSeries",
    "PayloadStatus",
    "RecursivePayloadEstimator",
    "estimate_payload",
    "estimate_payload_series",
    "regressor",
    "tensions_from_torques",
]
