"""Streaming payload estimation: information-form recursive least squares with forgetting."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.fastpath import kernel
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.estimation.payload.compiled import POST, STATIC, PostBuffer, StaticBuffer, scalar
from solvers.estimation.payload.inputs import (
    absolute_noise_std,
    check_robot,
    motion,
    platform_box,
    single_or_none,
    validate,
)
from solvers.estimation.payload.linalg import eigh, spd_solve
from solvers.estimation.payload.model import (
    PayloadEstimate,
    information,
    nominal_theta,
    static_G3,
    static_sample,
)
from solvers.estimation.payload.solve import inside, solve_information
from solvers.estimation.payload.uncertainty import (
    estimate_from_covariance,
    finish,
    information_scale,
    inverse_mass,
    no_data_estimate,
    noise_variance,
    observability_status,
    observable_components,
    observable_directions,
)
from solvers.estimation.sag import check_tension_at

Array = npt.NDArray[np.float64]

_MINUS_ONE = np.array([-1.0])


class RecursivePayloadEstimator:
    """Streaming estimator: recursive (information-form) least squares with forgetting.

    H ← λ H + Gᵀ Σ⁻¹ G, f ← λ f + Gᵀ Σ⁻¹ y per sample; the estimate solves H θ = f (4×4), so
    each update is O(1) and exact for λ = 1 (equal to ``estimate_payload`` over all samples).
    The effective memory is 1 / (1 − λ) samples. Not thread-safe: one instance per stream.

    Residuals (``update`` and ``estimate`` report the same): ``residual`` = ‖G θ − y‖_∞ of the
    latest sample under the current estimate; ``residual_rms`` = the forgetting-weighted RMS of
    the per-sample residual norm ‖G_k θ − y_k‖₂ over the memory, √(Σ λʲ ‖r‖² / Σ λʲ), kept
    exactly from unweighted accumulators (Σ λʲ GᵀG, Gᵀy, yᵀy).
    """

    def __init__(
        self,
        robot: Robot,
        forgetting: float = 0.99,
        model: GeometricModel = "I",
        *,
        bounds: bool = True,
        tension_std: float | npt.ArrayLike | None = None,
        min_mass: float = 1e-3,
        prior_com: npt.ArrayLike | None = None,
        tension_at: str = "exit",
    ) -> None:
        """``tension_at``: where a sagging robot's tensions are measured, "exit" or "anchor"
        (:func:`~.one_shot.estimate_payload`); its samples take the vectorised path."""
        if not 0.0 < forgetting <= 1.0:
            raise InvalidInputError("must be in (0, 1]", "forgetting")
        check_robot(robot)
        self.tension_at = check_tension_at(tension_at)
        self.robot = robot
        self.model = argcheck.geometric_model(model)
        self.forgetting = float(forgetting)
        self.bounds = bounds
        self.min_mass = min_mass
        self._sigma_t, self._known = absolute_noise_std(robot, tension_std)
        self._s2 = self._sigma_t**2
        self._nis2 = -1.0 / self._s2
        self._prior = nominal_theta(robot, prior_com)
        self._box = platform_box(robot, bounds)
        self._kernel = kernel(robot, self.model)
        self._make_buffers(np.zeros((2, 5, 5)))
        self.reset()

    def _make_buffers(self, K: Array) -> None:
        self._buffer = StaticBuffer(self.robot, self.model)
        self._buffer.s2[:] = self._s2
        self._buffer.prior[:] = self._prior
        self._post = PostBuffer()
        self._post.prior[:] = self._prior
        self._post.K[...] = K
        self._K = self._post.K  # the accumulated information lives in the buffer's input

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_buffer"], state["_post"]  # CasADi FunctionBuffers do not pickle
        state["_K"] = self._K.copy()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_buffers(state["_K"])

    def reset(self) -> None:
        """Forget every sample."""
        # Augmented information, weighted (K[0]) and unweighted (K[1]):
        # K = Σ λʲ [G | y]ᵀ Q [G | y] (5×5, Q = Σ_y⁻¹ resp. I), so H = K[:4, :4], f = K[:4, 4],
        # yᵀQy = K[4, 4], and the residual quadratic form at θ is θₐᵀ K θₐ with θₐ = [θ, −1].
        self._K[...] = 0.0
        self._count = 0.0
        self._last: tuple[Array, Array, float] | None = None  # latest (G (k,4), y (k,), ‖yₒ‖∞)

    @property
    def samples(self) -> float:
        """Effective number of samples in memory (Σ λ^k)."""
        return self._count

    def update(
        self,
        pose: npt.ArrayLike,
        tensions: npt.ArrayLike,
        acceleration: npt.ArrayLike | None = None,
        twist: npt.ArrayLike | None = None,
    ) -> PayloadEstimate:
        """Add one sample (pose (6,), tensions (m,), optional acceleration [p̈, ω̇] (6,) and twist
        [ṗ, ω] (6,), F_b) and re-estimate. A static sample is one compiled CasADi evaluation
        (FunctionBuffer) plus a 4×4 numpy solve; with a motion, the vectorised numpy path."""
        single = None
        if acceleration is None and twist is None and not self.robot.sags:
            single = single_or_none(self.robot, pose, tensions)
        if single is not None and self._buffer(single[0], single[1]):
            out = self._buffer.out
            new = out[STATIC.K].reshape(2, 5, 5)
            self._last = (
                out[STATIC.G3].reshape(3, 4).copy(),
                out[STATIC.y][2:5].copy(),
                scalar(out, STATIC.yo_max),
            )
            n_new = 1.0
        elif single is not None:  # numpy fallback (singular model-II geometry in the compiled path)
            new = self._static_information(single[0], single[1])
            n_new = 1.0
        else:
            X, t = validate(self.robot, pose, tensions)
            acc = motion(acceleration, X.shape[0], "acceleration")
            tw = motion(twist, X.shape[0], "twist")
            info = information(
                self.robot, X, t, self.model, self._sigma_t, acc, tw, tension_at=self.tension_at
            )
            new = info.augmented()
            self._last = (info.G.reshape(-1, 4), info.y.reshape(-1), 0.0)
            n_new = float(X.shape[0])
        lam = self.forgetting
        if lam != 1.0:
            self._K *= lam
        self._K += new
        self._count = lam * self._count + n_new
        return self.estimate()

    def _static_information(self, X: Array, t: Array) -> Array:
        """Augmented information (2, 5, 5) of one static sample in numpy (the compiled
        Function's K); records the sample's residual pieces."""
        new = np.empty((2, 5, 5))
        st = static_sample(self._kernel, X, t, self._s2, self._nis2)
        y = st.y
        Ga = np.empty((3, 5))
        Ga[:, :4] = static_G3(st.R)
        Ga[:, 4] = st.mu
        np.matmul(Ga.T, spd_solve(st.C, Ga), out=new[0])
        new[0, 4, 4] += st.wrss
        Gy = Ga.copy()
        Gy[:, 4] = y3 = y[2:5]
        np.matmul(Gy.T, Gy, out=new[1])
        yo0, yo1, yo5 = float(y[0]), float(y[1]), float(y[5])
        new[1, 4, 4] += yo0 * yo0 + yo1 * yo1 + yo5 * yo5
        self._last = (Gy[:, :4], y3, max(abs(yo0), abs(yo1), abs(yo5)))
        return new

    def _latest_residual(self, theta: Array) -> float:
        """‖G θ − y‖_∞ of the latest sample."""
        assert self._last is not None
        G, y, yo = self._last
        return max(max(map(abs, (y - G @ theta).tolist())), yo)

    def estimate(self) -> PayloadEstimate:
        """Current estimate without adding a sample (residuals as in the class docstring)."""
        if self._count == 0.0 or self._last is None:
            return no_data_estimate()
        fast = self._estimate_compiled()
        if fast is not None:
            return fast
        K = self._K[0]
        solved = solve_information(K[:4, :4], K[:4, 4], self._prior, self._box, self.min_mass)
        th = np.concatenate((solved.theta, _MINUS_ONE))
        rss, uss = ((self._K @ th) @ th).tolist()
        dof = 6 * self._count - solved.rank
        return finish(
            solved,
            noise_variance(max(rss, 0.0), dof, self._known),
            self._latest_residual(solved.theta),
            self._count,
            math.sqrt(max(uss, 0.0) / self._count),
        )

    def _estimate_compiled(self) -> PayloadEstimate | None:
        """estimate() through LAPACK dsyevd + one compiled evaluation; None when a bound is
        violated (the generic path has the bounded QP)."""
        pb = self._post
        H = self._K[0, :4, :4]
        c = information_scale(float(H[0, 0]))
        lam, V = eigh(H * (1.0 / c))
        lam_l = lam.tolist()
        keep = observable_directions(lam_l)
        pb.V[...] = V
        pb.w[:] = [1.0 / (v * c) if k else 0.0 for v, k in zip(lam_l, keep, strict=True)]
        pb.eval()
        out = pb.out
        theta = out[POST.theta].copy()
        if self._box is not None and not inside(theta, self._box, self.min_mass):
            return None
        rank = sum(keep)
        dof = 6 * self._count - rank
        rss, uss = out[POST.fit].tolist()
        sigma2 = noise_variance(max(rss, 0.0), dof, self._known)
        cov = out[POST.covms].reshape(4, 4) * sigma2
        m = float(theta[0])
        return estimate_from_covariance(
            m,
            theta[1:] * inverse_mass(m),
            cov,
            np.array(observable_components(V, keep)),
            observability_status(rank == 4),
            residual=self._latest_residual(theta),
            sigma2=sigma2,
            samples=self._count,
            residual_rms=math.sqrt(max(uss, 0.0) / self._count),
        )
