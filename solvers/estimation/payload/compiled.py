"""The compiled per-cycle path: CasADi Functions evaluated through ``Function.buffer()``.

A FunctionBuffer call costs ~1 µs where an ordinary CasADi call with numpy conversion costs
15–50 µs. Each Function returns one flat float vector; :class:`StaticSlots` and
:class:`PostSlots` name its blocks (the layout is checked against the expressions when the
Function is built), so no reader indexes the output by a bare offset.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable
from functools import lru_cache
from typing import NamedTuple, cast

import casadi as ca
import numpy as np
import numpy.typing as npt

from models.kinematics import GeometricModel
from models.robot import GRAVITY, Robot
from solvers.estimation.casadi_models import Sym, geometry_sym, rotation_xyz
from solvers.estimation.payload.model import B_INV
from solvers.estimation.payload.uncertainty import MASS_GUARD

Array = npt.NDArray[np.float64]


def _consecutive(*sizes: int) -> list[slice]:
    """Back-to-back slices of the given sizes, from 0."""
    stops = list(itertools.accumulate(sizes))
    return [slice(stop - size, stop) for size, stop in zip(sizes, stops, strict=True)]


class StaticSlots(NamedTuple):
    """Blocks of the static Function's output (matrices row-major)."""

    theta: slice  # (4,) single-sample θ = [m, h] ((R h)_z at the prior)
    covms: slice  # (4, 4) covariance of [m, s] for σ = 1 (unobservable parts not yet masked)
    fit: slice  # (3,) [wrss = yₒᵀ Σₒₒ⁻¹ yₒ, ‖r‖_∞ at θ, ‖r‖² at θ]
    K: slice  # (2, 5, 5) augmented information, weighted / unweighted
    G3: slice  # (3, 4) rows 2–4 of G
    y: slice  # (6,) −W t
    R: slice  # (9,) rotation
    yo_max: slice  # (1,) max |yₒ|


class PostSlots(NamedTuple):
    """Blocks of the recursive estimator's post-processing Function's output."""

    theta: slice  # (4,) θ
    covms: slice  # (4, 4) covariance of [m, s] for σ = 1
    fit: slice  # (2,) residual quadratic forms θₐᵀ K θₐ [weighted K[0], unweighted K[1]]


STATIC = StaticSlots(*_consecutive(4, 16, 3, 50, 12, 6, 9, 1))
POST = PostSlots(*_consecutive(4, 16, 2))


def scalar(out: Array, slot: slice) -> float:
    """The value of a one-element slot of a flat output."""
    return float(out[slot.start])


def _pack(slots: StaticSlots | PostSlots, **parts: Sym) -> Sym:
    """The flat output vector of ``parts`` (given in slot order, sizes checked)."""
    assert tuple(parts) == slots._fields
    for slot, part in zip(slots, parts.values(), strict=True):
        assert part.numel() == slot.stop - slot.start, slot
    return ca.vertcat(*(ca.vec(p) for p in parts.values()))


def _inverse_mass_sym(mass: Sym) -> Sym:
    """Symbolic 1 / :func:`~solvers.estimation.payload.uncertainty.guarded_mass`."""
    return ca.if_else(ca.fabs(mass) > MASS_GUARD, 1.0 / mass, 1.0 / MASS_GUARD)


def _delta_covariance(theta: Sym, cov_theta: Sym) -> Sym:
    """Covariance (4, 4) of [m, s] from that of θ (delta method through s = h / m)."""
    mi = _inverse_mass_sym(theta[0])
    com = theta[1:] * mi
    Jd = ca.vertcat(ca.horzcat(1, 0, 0, 0), ca.horzcat(-com * mi, mi * ca.SX.eye(3)))
    return Jd @ cov_theta @ Jd.T


@lru_cache(maxsize=64)
def _static_function(robot: Robot, model: GeometricModel) -> ca.Function:
    """F(X (6), t (m), σ_t² (m), θ_prior (4)) -> flat vector, blocks :data:`STATIC`.

    The Schur-complement GLS of one static sample (:class:`~.model.StaticSample`), its
    augmented information K = [[G | μ̂]ᵀ C⁻¹ [G | μ̂] + wrss e₅e₅ᵀ, [G | y]ᵀ[G | y]] (rows 2–4 of
    G only) and the single-sample estimate θ = J u + n (n·θ_prior)."""
    m = robot.m
    X = ca.SX.sym("X", 6)
    t = ca.SX.sym("t", m)
    s2 = ca.SX.sym("s2", m)
    prior = ca.SX.sym("prior", 4)
    _, _, W = geometry_sym(robot, X, model)
    R = rotation_xyz(X[3:6])
    Wp = ca.vertcat(W[0, :], W[1, :], W[5, :], W[2, :], W[3, :], W[4, :])
    Sig = (Wp @ ca.diag(s2)) @ Wp.T
    yp = -(Wp @ t)
    yo, y3 = yp[:3], yp[3:]
    sol = ca.solve(Sig[:3, :3], ca.horzcat(Sig[:3, 3:], yo))
    D = Sig[3:, :3] @ sol
    C = Sig[3:, 3:] - D[:, :3]
    C = 0.5 * (C + C.T)
    r3 = D[:, 3]
    mu = y3 - r3
    wrss = ca.dot(yo, sol[:, 3])
    g = GRAVITY
    G3 = ca.vertcat(
        ca.horzcat(-g, 0, 0, 0), ca.horzcat(0, -g * R[1, :]), ca.horzcat(0, g * R[0, :])
    )
    Ga = ca.horzcat(G3, mu)
    e5 = ca.DM.zeros(5, 5)
    e5[4, 4] = 1.0
    Kw = Ga.T @ ca.solve(C, Ga) + wrss * e5
    Gy = ca.horzcat(G3, y3)
    Ku = Gy.T @ Gy + ca.dot(yo, yo) * e5
    Binv = ca.DM(B_INV)
    u = Binv @ mu
    vz = ca.dot(R[2, :].T, prior[1:])
    h = R[0, :].T * u[1] + R[1, :].T * u[2] + R[2, :].T * vz
    theta = ca.vertcat(u[0], h)
    J = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(ca.SX.zeros(3, 1), R[0, :].T, R[1, :].T))
    JB = J @ Binv
    covms = _delta_covariance(theta, JB @ C @ JB.T)
    r = ca.vertcat(yo, r3)
    out = _pack(
        STATIC,
        theta=theta,
        covms=covms.T,
        fit=ca.vertcat(wrss, ca.mmax(ca.fabs(r)), ca.dot(r, r)),
        K=ca.vertcat(ca.vec(Kw.T), ca.vec(Ku.T)),
        G3=G3.T,
        y=ca.vertcat(yp[0], yp[1], yp[3:6], yp[2]),
        R=R.T,
        yo_max=ca.mmax(ca.fabs(yo)),
    )
    return ca.Function(f"payload_static_{model}", [X, t, s2, prior], [out])


_Bind = Callable[[int, memoryview], None]


def _bind(
    fun: ca.Function, args: tuple[Array, ...], out: Array
) -> tuple[ca.FunctionBuffer, Callable[[], None]]:
    """(FunctionBuffer, its eval) reading ``args`` and writing ``out`` in place."""
    buf, evaluate = fun.buffer()
    # The casadi stubs declare a size argument the runtime binding does not take.
    set_arg, set_res = cast(_Bind, buf.set_arg), cast(_Bind, buf.set_res)
    for k, a in enumerate(args):
        set_arg(k, a.data)
    set_res(0, out.data)
    return buf, evaluate


class StaticBuffer:
    """A FunctionBuffer of the static Function with its own input/output arrays (one per thread
    or per estimator: not thread-safe). Inputs X (6,), t (m,), s2 = σ_t² (m,), prior (4,);
    output ``out`` (blocks :data:`STATIC`)."""

    def __init__(self, robot: Robot, model: GeometricModel) -> None:
        fun = _static_function(robot, "II" if model == "II" and robot.has_pulleys else "I")
        self.X = np.zeros(6)
        self.t = np.zeros(robot.m)
        self.s2 = np.ones(robot.m)
        self.prior = np.zeros(4)
        self.out = np.zeros(STATIC[-1].stop)
        self._buf, self._eval = _bind(fun, (self.X, self.t, self.s2, self.prior), self.out)

    def __call__(self, X: Array, t: Array) -> bool:
        """Evaluate at (X, t) with the stored σ_t² and prior; False if the result is not finite
        (e.g. an anchor on a swivel axis: the caller falls back to the numpy path)."""
        self.X[:] = X
        self.t[:] = t
        self._eval()
        return math.isfinite(float(self.out.sum()))


@lru_cache(maxsize=1)
def _post_function() -> ca.Function:
    """F(K (2·25), V (16), w (4), θ_prior (4)) -> flat vector, blocks :data:`POST`.

    For the recursive estimator: cov_θ = V diag(w) Vᵀ (w = 1/λ on the observable
    eigen-directions, 0 on the null space), θ = θ_p + cov_θ (f − H θ_p), covms = the delta
    method (σ = 1), rss / uss = θₐᵀ K θₐ (θₐ = [θ, −1], weighted / unweighted). Row-major."""
    Kin = ca.SX.sym("K", 50)
    Vin = ca.SX.sym("V", 16)
    w = ca.SX.sym("w", 4)
    prior = ca.SX.sym("prior", 4)
    Kw = ca.reshape(Kin[:25], 5, 5).T
    Ku = ca.reshape(Kin[25:], 5, 5).T
    V = ca.reshape(Vin, 4, 4).T
    H, f = Kw[:4, :4], Kw[:4, 4]
    cov_theta = (V @ ca.diag(w)) @ V.T
    theta = prior + cov_theta @ (f - H @ prior)
    ta = ca.vertcat(theta, -1.0)
    out = _pack(
        POST,
        theta=theta,
        covms=_delta_covariance(theta, cov_theta).T,
        fit=ca.vertcat(ca.dot(ta, Kw @ ta), ca.dot(ta, Ku @ ta)),
    )
    return ca.Function("payload_post", [Kin, Vin, w, prior], [out])


class PostBuffer:
    """FunctionBuffer of the post-processing Function; ``K`` (2, 5, 5) is the recursive
    estimator's own state (its accumulated information), ``V`` (4, 4), ``w`` (4,), ``prior``
    (4,) the other inputs, ``out`` (blocks :data:`POST`); ``eval()`` evaluates."""

    def __init__(self) -> None:
        self.K = np.zeros((2, 5, 5))
        self.V = np.zeros((4, 4))
        self.w = np.zeros(4)
        self.prior = np.zeros(4)
        self.out = np.zeros(POST[-1].stop)
        self._buf, self._eval = _bind(
            _post_function(), (self.K, self.V, self.w, self.prior), self.out
        )

    def eval(self) -> None:
        """Evaluate with the current inputs into ``out``."""
        self._eval()


_TLS = threading.local()


def thread_buffer(robot: Robot, model: GeometricModel) -> StaticBuffer:
    """This thread's StaticBuffer for (robot, model) (a small per-thread cache)."""
    cache: dict[tuple[int, str], tuple[Robot, StaticBuffer]] | None = getattr(_TLS, "c", None)
    if cache is None:
        cache = _TLS.c = {}
    key = (id(robot), model)
    hit = cache.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1]
    if len(cache) > 32:
        cache.clear()
    buf = StaticBuffer(robot, model)
    cache[key] = (robot, buf)
    return buf
