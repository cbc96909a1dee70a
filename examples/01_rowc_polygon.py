"""ROWC feasible polygon at the Tab. 4.6 pose with BM, SO (corners/exact) and IS (ν = 0.5),
coloured by the displacement δp_y under δw_e = 30 N along y (Fig. 4.8 / 4.36 / 4.9). Run:

    .venv/bin/python examples/01_rowc_polygon.py      # writes out/tension_rowc_polygon.png
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.kinematics import wrench_matrix  # noqa: E402
from models.presets import preset  # noqa: E402
from solvers.tension import distribute, feasible_polygon, sotda  # noqa: E402
from solvers.tension.stiffness_affine import affine_stiffness, unit_direction  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]


def main() -> None:
    rowc = preset("rowc")
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    W = wrench_matrix(rowc, X)
    w = np.array([0, 30.0, -14 * 9.81, 0, 0, 0])
    P = feasible_polygon(W, w, 10, 150)  # orthonormal (SVD) basis
    probe, d = unit_direction(WATER)
    st = affine_stiffness(rowc, X, P.particular, P.null_basis, probe, d)
    gr = sotda.grid(P, st, 120)
    so = sotda.exact(P, st)
    lam_is = sotda.intermediate(P.barycenter, so.lam, 0.5)
    fig, ax = plt.subplots(figsize=(7, 5.5))
    pts, vals = np.asarray(gr.info["points"]), np.asarray(gr.info["values"]) * 1e3
    sc = ax.scatter(pts[:, 0], pts[:, 1], c=vals, s=6, cmap="viridis")
    fig.colorbar(sc, label="δp_y [mm] for δw_y = 30 N")
    V = np.vstack([P.vertices, P.vertices[:1]])
    ax.plot(V[:, 0], V[:, 1], "k-")
    for k, (v, lab) in enumerate(zip(P.vertices, P.active_labels())):
        ax.annotate(f"{k}: {lab[0]},{lab[1]}", v, fontsize=7)
    ax.plot(*P.barycenter, "ro", label="BM (area centroid)")
    ax.plot(*P.vertices.mean(axis=0), "rx", label="vertex mean (not used)")
    ax.plot(*so.lam, "m*", ms=14, label="SO (exact = best corner)")
    ax.plot(*lam_is, "cs", label="IS, ν = 0.5")
    ax.set_xlabel("λ₁ [N]")
    ax.set_ylabel("λ₂ [N]")
    ax.set_title("ROWC, p = [1.5, 0.35, 0.59], w_e = 30 N along y, t ∈ [10, 150] N")
    ax.legend(fontsize=8, loc="lower left")
    OUT.mkdir(exist_ok=True)
    fig.tight_layout()
    fig.savefig(OUT / "tension_rowc_polygon.png", dpi=110)
    dist = distribute(rowc, X, external_wrench=WATER, method="intermediate", nu=0.5)
    print("IS tensions [N]:", np.round(dist.tensions, 2), dist.status.value)
    print("wrote", OUT / "tension_rowc_polygon.png")


if __name__ == "__main__":
    main()
