"""SOTDA: stiffness kernel, exact ≤ corners ≤ barycenter, ν monotone, elasto-static check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.kinematics import cable_geometry, cable_lengths, wrench_matrix
from models.rotation import perturb_pose
from models.stiffness import stiffness_matrix
from solvers.tension import DistributionContext, distribute
from solvers.tension.stiffness_affine import stiffness_blocks_point

PROBE = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
WATER = PROBE


def test_point_kernel_matches_models_stiffness(rowc):
    rng = np.random.default_rng(1)
    for _ in range(5):
        X = rowc.home_pose + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.2, 0.2, 3)]
        g = cable_geometry(rowc, X)
        t = rng.uniform(10, 150, 8)
        S = stiffness_matrix(rowc, X, t)
        Kp, Ka = stiffness_blocks_point(
            g.unit_vectors, g.anchors, g.lengths, rowc.stiffness_coefficients / g.lengths, t[None]
        )
        np.testing.assert_allclose(Kp, S.K_p, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(Ka[0], S.K_a, atol=1e-9)


def test_rotated_kernel_matches_models_stiffness(rowc):
    """The hot-path form K(λ) = K0 + λ1 K1 + λ2 K2 equals models.stiffness at t_p + N λ."""
    from solvers.tension.continuity import DistributionContext
    from solvers.tension.stiffness_affine import affine_stiffness_rotated, unit_direction

    ctx = DistributionContext(rowc)
    rng = np.random.default_rng(2)
    probe, d = unit_direction(PROBE)
    for _ in range(5):
        X = rowc.home_pose + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.2, 0.2, 3)]
        W, l = ctx.wrench_and_lengths(X, "I")
        R, b = ctx.anchors(X)
        t_p, N = rng.uniform(10, 100, 8), rng.normal(size=(8, 2))
        A = affine_stiffness_rotated(
            ctx.platform_blocks, R, W, W[:3].T, b, l, ctx.cable_stiffness(l), t_p, N, probe, d
        )
        lam = rng.normal(size=2) * 10
        K = stiffness_matrix(rowc, X, t_p + N @ lam).K
        np.testing.assert_allclose(A.matrix(lam), K, atol=1e-8 * np.abs(K).max())


def _all(robot, X, **kw):
    out = {}
    for m in ("barycenter", "sotda_corners", "sotda_exact", "sotda_grid"):
        out[m] = distribute(robot, X, external_wrench=WATER, method=m, direction=PROBE, **kw)
    return out


@pytest.mark.parametrize("t_max", [150.0, 400.0])
@pytest.mark.parametrize("x", [0.8, 1.5, 2.2])
def test_exact_le_corners_le_barycenter_rowc_line(rowc, x, t_max):
    """Along the ROWC line: |δp| exact ≤ corners ≤ barycenter; grid ≥ exact (App. D)."""
    d = _all(rowc, [x, 0.35, 0.59, 0, 0, 0], t_max=t_max)
    bm = d["sotda_corners"].details["bm_displacement"]
    co = d["sotda_corners"].details["displacement"]
    ex = d["sotda_exact"].details["displacement"]
    gr = d["sotda_grid"].details["displacement"]
    assert abs(ex) <= abs(co) + 1e-15
    assert abs(co) <= abs(bm)
    assert abs(ex) <= abs(gr) + 1e-15
    # App. D (t_max = 150 N): grid and corner answers within 3e-4 mm; the 100 x 100 grid is
    # coarser on the larger 400 N polygon
    assert abs(gr - co) <= (3e-7 if t_max == 150.0 else 2e-6)
    for v in d.values():
        assert v.scaled_residual <= 1e-9


@settings(max_examples=15)
@given(
    x=st.floats(0.5, 2.5),
    z=st.floats(0.45, 1.5),
    wy=st.floats(-40, 40),
    ux=st.floats(-1, 1),
    uy=st.floats(-1, 1),
)
def test_exact_never_worse_than_corners(rowc, x, z, wy, ux, uy):
    """Property: the exact optimum is ≤ the corner answer and ≤ every grid point."""
    X = [x, 0.35, z, 0, 0, 0]
    probe = [ux, 1.0, 0.0, 0.0, 0.0, uy]
    ext = [0, wy, 0, 0, 0, 0]
    ex = distribute(rowc, X, external_wrench=ext, method="sotda_exact", direction=probe)
    if not ex.feasible:
        return
    co = distribute(rowc, X, external_wrench=ext, method="sotda_corners", direction=probe)
    gr = distribute(rowc, X, external_wrench=ext, method="sotda_grid", direction=probe)
    assert abs(ex.details["displacement"]) <= abs(co.details["displacement"]) * (1 + 1e-12)
    assert abs(ex.details["displacement"]) <= abs(gr.details["displacement"]) * (1 + 1e-12)


def test_nu_monotone_between_bm_and_so(rowc):
    """ν ↦ |δp_y(IS)| decreases from BM (ν = 0) towards SO (ν → 1)."""
    X = [1.5, 0.35, 0.59, 0, 0, 0]
    vals = [
        distribute(
            rowc, X, external_wrench=WATER, method="intermediate", nu=nu, direction=PROBE
        ).details["displacement"]
        for nu in np.linspace(0, 0.99, 12)
    ]
    assert np.all(np.diff(np.abs(vals)) < 0)
    bm = distribute(rowc, X, external_wrench=WATER, method="sotda_corners", direction=PROBE)
    assert vals[0] == pytest.approx(bm.details["bm_displacement"], rel=1e-12)
    assert vals[-1] == pytest.approx(bm.details["displacement"], rel=2e-3)


def _equilibrium_twist(robot, X0, t0, w, dw):
    """Newton solve of W(X) t(X) + w + δw = 0 with linear elastic cables around (X0, t0)."""
    l0 = cable_lengths(robot, X0)
    k = robot.stiffness_coefficients / (l0 + robot.dead_lengths)

    def F(tw):
        X = perturb_pose(X0, tw)
        return wrench_matrix(robot, X) @ (t0 + k * (cable_lengths(robot, X) - l0)) + w + dw

    tw = np.zeros(6)
    for _ in range(30):
        f = F(tw)
        if np.abs(f).max() < 1e-11:
            break
        J = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1e-7
            J[:, j] = (F(tw + e) - F(tw - e)) / 2e-7
        tw = tw - np.linalg.solve(J, f)
    return tw


@pytest.mark.parametrize("method", ["barycenter", "sotda_corners", "intermediate"])
def test_displacement_matches_elastostatic_equilibrium(rowc, method):
    """δp_d from K⁻¹ δw equals the nonlinear elasto-static solve for a small δw (linear regime)."""
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    scale = 1e-3
    d = distribute(
        rowc,
        X,
        external_wrench=WATER,
        method="sotda_corners" if method == "barycenter" else method,
        nu=0.5,
        direction=np.array(PROBE) * scale,
    )
    t, disp = d.tensions, d.details["displacement"]
    if method == "barycenter":  # the SO call also reports the barycenter's displacement
        t, disp = d.details["polygon"].barycenter_tensions, d.details["bm_displacement"]
    tw = _equilibrium_twist(rowc, X, t, d.wrench, np.array(PROBE) * scale)
    assert tw[1] == pytest.approx(disp, rel=1e-4)


def test_exact_form_reports_corner_gap(rowc):
    X = [1.5, 0.35, 0.59, 0, 0, 0]
    ex = distribute(rowc, X, external_wrench=WATER, method="sotda_exact", direction=PROBE)
    co = distribute(rowc, X, external_wrench=WATER, method="sotda_corners", direction=PROBE)
    gap = abs(co.details["displacement"]) - abs(ex.details["displacement"])
    assert -1e-15 <= gap <= 1e-9  # at the Tab. 4.6 pose the optimum is a corner (to rounding)
    assert ex.details["corner_gap"] == pytest.approx(gap, abs=1e-15)


def test_context_so_form_exact(rowc):
    ctx = DistributionContext(rowc, so_form="exact")
    d = distribute(
        rowc, rowc.home_pose, external_wrench=WATER, method="intermediate", nu=0.9, context=ctx
    )
    assert d.details["so_form"] == "exact"


@pytest.mark.parametrize("method", ["sotda_corners", "intermediate"])
def test_displacement_matches_models_elastostatics(rowc, method):
    """Same check against models.elastostatics (symmetric ±δw equilibria around X0)."""
    from models.elastostatics import cables_at, displacement

    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    probe = np.array(PROBE) * 1e-2
    d = distribute(rowc, X, external_wrench=WATER, method=method, nu=0.5, direction=probe)
    cables = cables_at(rowc, X, d.tensions)
    dX = displacement(rowc, cables, X, probe, external=WATER)
    assert dX[1] == pytest.approx(d.details["displacement"], rel=1e-5)
