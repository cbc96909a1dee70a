"""Thesis reference cases (docs/tension_reference.md) with the numbers this model gives.

Assumptions: ROWC preset (E = 100 GPa, S = 0.81 mm², dead lengths 0, model I); δw_e = 30 N
along y; the ROWC line x ∈ [0.5, 2.5] m at y = 0.35, z = 0.59. The thesis' absolute
displacements (14.4 mm BM along the path) are ≈ 7× ours and its reductions larger (5.5 % at
150 N, 19 % at 400 N vs 0.9 % and 3.9 % here); the trend — SOTDA gains more when t_max is
raised — is reproduced. Our K agrees with a nonlinear elasto-static solve (test_sotda.py).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from models.kinematics import wrench_matrix
from solvers.tension import DistributionContext, distribute, feasible_polygon

# rerun under a generic compile target by the test command (scripts/test.sh)
pytestmark = pytest.mark.portable

WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
P0 = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
G = np.array([0, 0, -14 * 9.81, 0, 0, 0.0])


def _cases():
    path = Path(__file__).resolve().parents[3] / "examples" / "05_tension_reference_cases.py"
    spec = importlib.util.spec_from_file_location("tension_cases", path)
    assert spec
    assert spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_tab_4_6_static_pose(rowc):
    """Fig. 4.8 (gravity only) and Fig. 4.36 (30 N): polygon, BM, SO numbers."""
    W = wrench_matrix(rowc, P0)
    pg = feasible_polygon(W, G, 10, 150)
    assert pg.vertices.shape[0] == 8
    np.testing.assert_allclose(
        pg.barycenter_tensions, [70.61, 80.60, 80.60, 70.61, 73.22, 82.43, 82.43, 73.22], atol=0.01
    )
    pw = feasible_polygon(W, G + WATER, 10, 150)
    assert pw.vertices.shape[0] == 6
    np.testing.assert_allclose(
        pw.barycenter_tensions,
        [67.26, 106.87, 51.28, 72.93, 78.88, 51.33, 110.44, 66.47],
        atol=0.01,
    )
    so = distribute(rowc, P0, external_wrench=WATER, method="sotda_exact", direction=WATER)
    np.testing.assert_allclose(
        so.tensions, [52.87, 66.13, 10.0, 59.38, 63.69, 10.0, 68.61, 52.09], atol=0.01
    )
    assert so.details["bm_displacement"] * 1e3 == pytest.approx(2.0701, abs=1e-4)
    assert so.details["displacement"] * 1e3 == pytest.approx(2.0541, abs=1e-4)
    # cables 3 and 6 (1-based) are the active bounds at the SO corner
    assert set(np.flatnonzero(so.tensions <= 10 + 1e-9)) == {2, 5}


def test_rowc_line_bm_vs_so(rowc):
    """Fig. 4.38–4.39: along the line SO < BM everywhere; the gain grows with t_max."""
    mod = _cases()
    res = mod.line_case(rowc, 41)  # as in docs/tension_reference.md
    r150, r400 = res["tmax_150"], res["tmax_400"]
    assert r150["reduction_mean_pct"] == pytest.approx(0.86, abs=0.05)
    assert r400["reduction_mean_pct"] == pytest.approx(3.95, abs=0.1)
    assert r400["reduction_mean_pct"] > 3 * r150["reduction_mean_pct"]
    assert r150["reduction_min_pct"] > 0
    assert r400["reduction_min_pct"] > 0
    assert r150["corner_gap_max_mm"] <= 1e-9  # App. D: the optimum is a corner here
    assert r150["bm_mean_mm"] == pytest.approx(1.62, abs=0.02)


def test_overwhelming_force_empties_polygon(rowc):
    """Fig. 5.8: the polygon area decreases monotonically and empties at |w_e,y| ≈ 90.5 N."""
    mod = _cases()
    res = mod.sweep_case(rowc)
    assert res["empty_at_wy_negative_N"] == pytest.approx(-90.51, abs=0.05)
    assert res["empty_at_wy_positive_N"] == pytest.approx(90.51, abs=0.05)
    a = np.array(res["area_N2"])
    assert np.all(np.diff(a) < 0)
    assert np.all(np.diff(res["bm_so_distance_N"]) < 0)  # BM, SO and IS converge
    ctx = DistributionContext(rowc)
    d = distribute(
        rowc,
        [1.5, 0.35, 1.2, 0, 0, 0],
        external_wrench=[0, -91, 0, 0, 0, 0],
        method="intermediate",
        nu=0.9,
        context=ctx,
    )
    assert d.status.value == "infeasible"
    assert d.action == "emergency_stop"


@pytest.mark.parametrize("mass", [366.0, 615.0])
def test_romp_pick_and_place_model_ii(romp, mass):
    """design §6.3 path from A = [−0.3, −1.4, 1.0], model II: every sample feasible."""
    mod = _cases()
    path = mod.romp_path(25)
    r = romp.with_platform(romp.platform.with_mass(mass))
    ctx = DistributionContext(r)
    for X in path:
        for method in ("barycenter", "qp_min_norm"):
            d = distribute(r, X, method=method, model="II", context=ctx)
            assert d.status.value == "feasible", (X, method)
            assert d.scaled_residual <= 1e-9
            assert d.margin > 100.0


def test_example_polygon_plot_runs(tmp_path, monkeypatch):
    """examples/01_rowc_polygon.py runs (smoke) and writes its PNG."""
    path = Path(__file__).resolve().parents[3] / "examples" / "01_rowc_polygon.py"
    spec = importlib.util.spec_from_file_location("tension_example_01", path)
    assert spec
    assert spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "OUT", tmp_path)
    mod.main()
    assert (tmp_path / "tension_rowc_polygon.png").stat().st_size > 1000
