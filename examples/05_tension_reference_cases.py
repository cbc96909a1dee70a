"""Thesis reference cases for the tension distribution (docs/tension_reference.md). Run:

    .venv/bin/python examples/05_tension_reference_cases.py [--quick]

Writes out/tension_reference.json and PNGs under out/ and prints the numbers.

Assumptions (see docs/tension_reference.md): ROWC preset (Tab. 1.4/1.5, 14 kg, E = 100 GPa,
S = 0.81 mm², dead lengths 0, pulleys neglected), model I; δw_e = w_e = 30 N along y (Tab. 4.6);
ROWC line x ∈ [0.5, 2.5] m at y = 0.35 m, z = 0.59 m (the Tab. 4.6 pose is its midpoint);
overwhelming force at p = [1.5, 0.35, 1.2] (§5.4); ROMP path start A = [−0.3, −1.4, 1.0] m,
model II, t ∈ [100, 2667] N.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Robot
from solvers.tension import DistributionContext, distribute, feasible_polygon

OUT = Path(__file__).resolve().parents[1] / "out"
WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
P0 = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


def static_case(rowc: Robot) -> dict[str, object]:
    """Tab. 4.6 pose: gravity-only polygon (Fig. 4.8) and the 30 N case (Fig. 4.36)."""
    W = wrench_matrix(rowc, P0)
    g = np.array([0, 0, -14 * 9.81, 0, 0, 0.0])
    pg = feasible_polygon(W, g, 10, 150)
    pw = feasible_polygon(W, g + WATER, 10, 150)
    res: dict[str, object] = {
        "gravity_only": {
            "corners": int(pg.vertices.shape[0]),
            "area_N2": pg.area,
            "bm_tensions": pg.barycenter_tensions.round(2).tolist(),
            "active": pg.active_labels(),
        },
        "water_30N": {
            "corners": int(pw.vertices.shape[0]),
            "area_N2": pw.area,
            "bm_tensions": pw.barycenter_tensions.round(2).tolist(),
            "active": pw.active_labels(),
        },
    }
    d = {
        m: distribute(rowc, P0, external_wrench=WATER, method=m, direction=WATER)
        for m in ("sotda_corners", "sotda_exact", "sotda_grid")
    }
    grid = d["sotda_grid"]
    # the grid's points: max displacement over the polygon (Fig. 4.36 amplitude)
    from solvers.tension import sotda
    from solvers.tension.stiffness_affine import affine_stiffness, unit_direction

    poly = grid.details["polygon"]
    probe, dd = unit_direction(WATER)
    st = affine_stiffness(rowc, np.array(P0), poly.particular, poly.null_basis, probe, dd)
    gr = sotda.grid(poly, st, 100)
    vals = np.asarray(gr.info["values"])
    bm = d["sotda_corners"].details["bm_displacement"]
    res["sotda"] = {
        "bm_dp_mm": bm * 1e3,
        "so_corners_dp_mm": d["sotda_corners"].details["displacement"] * 1e3,
        "so_exact_dp_mm": d["sotda_exact"].details["displacement"] * 1e3,
        "so_grid_dp_mm": grid.details["displacement"] * 1e3,
        "max_dp_mm": float(vals.max()) * 1e3,
        "amplitude_mm": float(vals.max() - vals.min()) * 1e3,
        "reduction_pct": 100 * (1 - d["sotda_exact"].details["displacement"] / bm),
        "corner_gap_mm": (
            d["sotda_corners"].details["displacement"] - d["sotda_exact"].details["displacement"]
        )
        * 1e3,
        "so_tensions": d["sotda_corners"].tensions.round(2).tolist(),
        "kp_only_dp_mm": float(
            np.linalg.solve(
                __import__("models.stiffness", fromlist=["x"])
                .stiffness_matrix(rowc, P0, d["sotda_corners"].tensions)
                .K_p,
                WATER,
            )[1]
        )
        * 1e3,
    }
    return res


def line_case(rowc: Robot, n: int) -> dict[str, Any]:
    """Fig. 4.38–4.40: BM vs SO displacement along the line, t_max = 150 N and 400 N."""
    xs = np.linspace(0.5, 2.5, n)
    out: dict[str, object] = {"x": xs.tolist()}
    for tmax in (150.0, 400.0):
        bm, so, co, mx, T_bm, T_so = [], [], [], [], [], []
        for x in xs:
            X = [x, 0.35, 0.59, 0, 0, 0]
            e = distribute(
                rowc, X, external_wrench=WATER, method="sotda_exact", direction=WATER, t_max=tmax
            )
            c = distribute(
                rowc, X, external_wrench=WATER, method="sotda_corners", direction=WATER, t_max=tmax
            )
            bm.append(e.details["bm_displacement"])
            so.append(e.details["displacement"])
            co.append(c.details["displacement"])
            mx.append(
                float(np.max(c.details["so_evaluations"] and np.abs(_corner_values(rowc, X, tmax))))
            )
            T_bm.append(e.details["polygon"].barycenter_tensions)
            T_so.append(c.tensions)
        bm_a, so_a = np.array(bm), np.array(so)
        out[f"tmax_{int(tmax)}"] = {
            "bm_mean_mm": float(bm_a.mean() * 1e3),
            "so_mean_mm": float(so_a.mean() * 1e3),
            "max_mean_mm": float(np.mean(mx) * 1e3),
            "reduction_mean_pct": float(100 * (1 - so_a.mean() / bm_a.mean())),
            "reduction_min_pct": float(100 * np.min(1 - so_a / bm_a)),
            "reduction_max_pct": float(100 * np.max(1 - so_a / bm_a)),
            "corner_gap_max_mm": float(np.max(np.abs(np.array(co) - so_a)) * 1e3),
            "bm": bm,
            "so": so,
            "max": mx,
            "saturated_so": sorted(
                {
                    f"t{i + 1}"
                    for t in T_so
                    for i in np.flatnonzero((t <= 10 + 1e-6) | (t >= tmax - 1e-6))
                }
            ),
            "T_bm": np.array(T_bm).tolist(),
            "T_so": np.array(T_so).tolist(),
        }
    return out


def _corner_values(rowc: Robot, X: list[float], tmax: float) -> np.ndarray:
    """δp_y at every polygon corner (the largest is the 'maximum' curve of Fig. 4.38)."""
    from solvers.tension import sotda

    d = distribute(
        rowc, X, external_wrench=WATER, method="sotda_corners", direction=WATER, t_max=tmax
    )
    from solvers.tension.stiffness_affine import affine_stiffness, unit_direction

    poly = d.details["polygon"]
    probe, dd = unit_direction(WATER)
    st = affine_stiffness(rowc, np.array(X), poly.particular, poly.null_basis, probe, dd)
    return np.asarray(sotda.corners(poly, st).info["corner_values"])


def sweep_case(rowc: Robot) -> dict[str, object]:
    """Fig. 5.8: polygon area vs lateral wrench at p = [1.5, 0.35, 1.2]; where it empties."""
    X = np.array([1.5, 0.35, 1.2, 0, 0, 0])
    W = wrench_matrix(rowc, X)
    g = np.array([0, 0, -14 * 9.81, 0, 0, 0.0])

    def area(wy: float) -> float:
        P = feasible_polygon(W, g + [0, wy, 0, 0, 0, 0], 10, 150)
        return -1.0 if P.is_empty else P.area

    def threshold(sign: float) -> float:
        lo, hi = 0.0, 1000.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if area(sign * mid) < 0:
                hi = mid
            else:
                lo = mid
        return sign * lo

    neg, pos = threshold(-1.0), threshold(1.0)
    wys = np.linspace(0.0, neg, 11)
    areas = [area(w) for w in wys]
    ctx = DistributionContext(rowc)
    gaps = []
    for w in wys[:-1]:
        d = distribute(
            rowc, X, external_wrench=[0, w, 0, 0, 0, 0], method="intermediate", nu=0.9, context=ctx
        )
        P = d.details["polygon"]
        gaps.append(
            float(np.linalg.norm(P.tensions_at(d.details["so_lambda"]) - P.barycenter_tensions))
        )
    return {
        "empty_at_wy_negative_N": neg,
        "empty_at_wy_positive_N": pos,
        "wy": wys.tolist(),
        "area_N2": areas,
        "bm_so_distance_N": gaps,
    }


def romp_path(n_per_segment: int = 60) -> np.ndarray:
    """design §6.3 pick-and-place A→B→C→D→E, sampled geometrically (positions, zero rotation).

    A = [−0.3, −1.4, 1.0]; AB 0.2 m up; BC: +0.3 z, +0.3 x, +1.4 y with z rising as a
    quarter-sine (horizontal tangent at C); CD: −0.3 z, +0.3 x, +1.4 y, mirrored; DE 0.2 m down.
    """
    A = np.array([-0.3, -1.4, 1.0])
    B = A + [0, 0, 0.2]
    C = B + [0.3, 1.4, 0.3]
    D = C + [0.3, 1.4, -0.3]
    E = D + [0, 0, -0.2]
    s = np.linspace(0, 1, n_per_segment)
    seg = [A + s[:, None] * (B - A)]
    bc = B + s[:, None] * (C - B)
    bc[:, 2] = B[2] + 0.3 * np.sin(0.5 * np.pi * s)
    cd = C + s[:, None] * (D - C)
    cd[:, 2] = C[2] - 0.3 * (1 - np.cos(0.5 * np.pi * s))
    seg += [bc[1:], cd[1:], (D + s[:, None] * (E - D))[1:]]
    P = np.vstack(seg)
    return np.hstack([P, np.zeros_like(P)])


def romp_case(n_per_segment: int = 60) -> dict[str, object]:
    romp = preset("romp")
    path = romp_path(n_per_segment)
    out: dict[str, object] = {"samples": int(path.shape[0])}
    for mass in (366.0, 615.0):
        r = romp.with_platform(romp.platform.with_mass(mass))
        ctx = DistributionContext(r)
        st, margins, tmax = [], [], []
        for X in path:
            d = distribute(r, X, method="barycenter", model="II", context=ctx)
            st.append(d.status.value)
            margins.append(d.margin)
            tmax.append(float(d.tensions.max()))
        out[f"{int(mass)}kg"] = {
            "all_feasible": all(s == "feasible" for s in st),
            "min_margin_N": float(min(margins)),
            "max_tension_N": float(max(tmax)),
        }
    return out


def plots(static: dict, line: dict, sweep: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    OUT.mkdir(exist_ok=True)
    x = np.array(line["x"])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=False)
    for ax, key in zip(axes, ("tmax_150", "tmax_400")):
        c = line[key]
        ax.plot(x, np.array(c["bm"]) * 1e3, label="BM")
        ax.plot(x, np.array(c["so"]) * 1e3, label="SO (min)")
        ax.plot(x, np.array(c["max"]) * 1e3, "--", label="max over corners")
        ax.set_title(f"ROWC line, δw_y = 30 N, t_max = {key[5:]} N")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("δp_y [mm]")
        ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "tension_rowc_line_displacement.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, k, title in ((axes[0], "T_bm", "BM"), (axes[1], "T_so", "SO corners")):
        T = np.array(line["tmax_150"][k])
        for i in range(T.shape[1]):
            ax.plot(x, T[:, i], label=f"t{i + 1}")
        ax.set_title(f"{title} tensions along the line (t_max = 150 N)")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("t [N]")
    axes[1].legend(ncol=4, fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "tension_rowc_line_tensions.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(sweep["wy"], sweep["area_N2"], "o-")
    ax.set_xlabel("w_e,y [N]")
    ax.set_ylabel("polygon area [N²]")
    ax.set_title("ROWC overwhelming force, p = [1.5, 0.35, 1.2]")
    fig.tight_layout()
    fig.savefig(OUT / "tension_rowc_overwhelming.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    rowc = preset("rowc")
    static = static_case(rowc)
    line = line_case(rowc, 11 if args.quick else 41)
    sweep = sweep_case(rowc)
    romp = romp_case(20 if args.quick else 60)
    OUT.mkdir(exist_ok=True)
    summary = {
        "static": static,
        "sweep": sweep,
        "romp": romp,
        "line": {
            k: {kk: vv for kk, vv in v.items() if not isinstance(vv, list) or kk == "saturated_so"}
            for k, v in line.items()
            if k != "x"
        },
    }
    (OUT / "tension_reference.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    plots(static, line, sweep)


if __name__ == "__main__":
    main()
