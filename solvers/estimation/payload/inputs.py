"""Input checks and the tension-noise model of the payload estimators.

Every check raises :class:`~models.errors.InvalidInputError` naming the wire field (or
:class:`~models.errors.UnsupportedError` for a robot the estimator cannot handle).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import as_poses
from models.robot import Robot
from solvers.estimation.payload.model import nominal_theta

Array = npt.NDArray[np.float64]

NOISE_MODELS = ("absolute", "relative")


def check_robot(robot: Robot) -> None:
    """The CoM needs moment rows: a rigid platform (dof 6)."""
    if robot.dof != 6:
        raise UnsupportedError("payload CoM estimation needs a rigid platform (dof 6)", "robot")


def validate(robot: Robot, poses: npt.ArrayLike, tensions: npt.ArrayLike) -> tuple[Array, Array]:
    """(X (N, 6), t (N, m)) from poses (6,) | (N, 6) and finite tensions (m,) | (N, m)."""
    X = as_poses(poses, "poses")
    t = np.asarray(tensions, dtype=float)
    X2 = X.reshape(-1, 6)
    t2 = t.reshape(-1, t.shape[-1]) if t.ndim >= 1 else t
    if t2.ndim != 2 or t2.shape != (X2.shape[0], robot.m):
        raise InvalidInputError(
            f"expected tensions of shape ({X2.shape[0]}, {robot.m}), got {t.shape}", "tensions"
        )
    if not np.all(np.isfinite(t2)):
        raise InvalidInputError("must be finite (no NaN or inf)", "tensions")
    return X2, t2


def single_or_none(
    robot: Robot, pose: npt.ArrayLike, tensions: npt.ArrayLike
) -> tuple[Array, Array] | None:
    """(X (6,), t (m,)) when they are one valid sample (cheap checks), else None."""
    X = np.asarray(pose, dtype=float)
    t = np.asarray(tensions, dtype=float)
    if X.shape == (6,) and t.shape == (robot.m,) and math.isfinite(float(X.sum()) + float(t.sum())):
        return X, t
    return None


def motion(value: npt.ArrayLike | None, n: int, field: str) -> Array | None:
    """Accelerations or twists (n, 6) (finite), or None."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float).reshape(-1, 6)
    if arr.shape[0] != n or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"expected finite shape ({n}, 6)", field)
    return arr


STD_RANGE = (1e-100, 1e100)  # admissible tension std [N] (absolute) or fraction (relative)


def absolute_noise_std(robot: Robot, std: float | npt.ArrayLike | None) -> tuple[Array, bool]:
    """σ_t (m,) [N] from a scalar or (m,) std, and whether its scale is known (None: ones,
    the scale to be estimated from the residuals)."""
    if std is None:
        return np.ones(robot.m), False
    s = np.broadcast_to(np.asarray(std, dtype=float), (robot.m,)).copy()
    # the estimators weigh by 1/σ²: σ must keep σ² and 1/σ² finite and non-zero
    if not np.all((s >= STD_RANGE[0]) & (s <= STD_RANGE[1])):
        raise InvalidInputError(f"must be in [{STD_RANGE[0]:g}, {STD_RANGE[1]:g}]", "tension_std")
    return s, True


def noise_std(
    robot: Robot, std: float | npt.ArrayLike | None, noise: str, t: Array
) -> tuple[Array, bool]:
    """σ_t per cable (m,) or per sample and cable (N, m) [N], and whether its scale is known.

    noise "absolute": σ_t = std [N] (scalar or (m,)); "relative": σ_t,k,i = std × |t_k,i| (std a
    fraction, e.g. 0.01 for 1 %), i.e. a noise proportional to the tension ``t`` (the estimators
    pass the measured tensions first, then the ones the estimate predicts:
    :func:`~solvers.estimation.payload.model.fitted_tensions`); with std None the shape
    (1 or |t|) is used and the scale is estimated from the residuals."""
    if noise not in NOISE_MODELS:
        raise InvalidInputError(
            f"unknown tension noise model '{noise}', expected one of {list(NOISE_MODELS)}",
            "tension_noise",
        )
    if noise == "absolute":
        return absolute_noise_std(robot, std)
    scale, known = absolute_noise_std(robot, 1.0 if std is None else std)
    shape = np.maximum(np.abs(t), 1e-9 * max(float(np.abs(t).max(initial=0.0)), 1.0))
    return scale * shape, (std is not None) and known


@lru_cache(maxsize=64)
def _defaults(robot: Robot) -> tuple[Array, Array, Array]:
    """(σ_t = 1 (m,), default prior θ (4,), box (3,)) of a robot, read-only, built once."""
    out = (np.ones(robot.m), nominal_theta(robot, None), np.array(robot.platform.box, dtype=float))
    for a in out:
        a.flags.writeable = False
    return out


def absolute_noise_setup(
    robot: Robot,
    std: float | npt.ArrayLike | None,
    prior_com: npt.ArrayLike | None,
    bounds: bool,
) -> tuple[Array, bool, Array, Array | None]:
    """(σ_t (m,), scale known, prior θ (4,), box (3,) or None without bounds) for the absolute
    noise model; the defaults of a robot are built once (the per-cycle call)."""
    if std is None and prior_com is None:
        sigma_t, prior, box = _defaults(robot)
        known = False
    else:
        sigma_t, known = absolute_noise_std(robot, std)
        prior = nominal_theta(robot, prior_com)
        box = np.asarray(robot.platform.box, dtype=float)
    return sigma_t, known, prior, box if bounds else None


def platform_box(robot: Robot, bounds: bool) -> Array | None:
    """The CoM box |s_k| ≤ box_k (3,) [m] of the bounds, None without bounds."""
    return np.asarray(robot.platform.box, dtype=float) if bounds else None
