"""Sagging cables on ROMP and camera4, side by side: does sag matter here? Run:

    .venv/bin/python examples/11_sag.py [--out out] [--quick]

For each robot (the presets with the catenary cable model and their illustrative linear
masses) at its home pose: the anchor tensions of the straight model and of the catenary
(barycenter), the exit tensions, the unstrained lengths of both models, the sag ratios and the
chord–tangent angles; the forward kinematics round trip from the catenary's lengths; a
workspace slice with and without sag; and the verdict of ``sag_negligible`` over that slice
against 1 % in tension and 1 mm in length. Writes out/sag/sag_side_by_side.png and
out/sag/sag.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from models.forward_kinematics_sag import forward_kinematics_sag
from models.kinematics import cable_geometry
from models.presets import preset, sagging_preset
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag
from solvers.workspace import compute_map, slice_points
from solvers.workspace.sag import sag_negligible, sag_workspace

SLICES = {"romp": (1.0, 0.0), "camera4": (20.0, 1.0)}  # height z [m], inset [m]


def side_by_side(name: str, shape: tuple[int, int]) -> dict[str, Any]:
    robot, straight = sagging_preset(name), preset(name)
    X = robot.home_pose
    d0 = distribute(
        straight, X, model=robot.own_model, context=DistributionContext(straight, use_kernel=False)
    )
    s = distribute_sag(robot, X)
    assert s.cables is not None, s.distribution.message
    c = s.cables.catenary
    chords = cable_geometry(straight, X, robot.own_model).lengths  # incl. the sheave wrap
    L0 = (chords + robot.dead_lengths) / (1.0 + d0.tensions / robot.stiffness_coefficients)
    fk = forward_kinematics_sag(robot, s.cables.unstrained_lengths)
    z, inset = SLICES[name]
    spec = slice_points(robot, "z", z, shape, inset=inset)
    flat = compute_map(straight, spec, model=robot.own_model, executor="serial")
    ws = sag_workspace(robot, spec)
    verdict = sag_negligible(robot, spec, tension_tolerance=0.01, length_tolerance=1e-3)
    return {
        "tensions_straight": d0.tensions.tolist(),
        "tensions_catenary": s.distribution.tensions.tolist(),
        "exit_tensions": c.tension_exit.tolist(),
        "lengths_straight": L0.tolist(),
        "lengths_catenary": s.cables.unstrained_lengths.tolist(),
        "sag_ratio": c.sag_ratio.tolist(),
        "chord_tangent_angle_deg": np.degrees(c.chord_tangent_angle).tolist(),
        "fixed_point": {"iterations": s.iterations, "evaluations": s.evaluations},
        "fk_round_trip_m": float(np.abs(fk.pose[:3] - X[:3]).max()),
        "fk_status": fk.status.value,
        "slice": {
            "z": z,
            "shape": list(shape),
            "feasible_straight": float(np.mean(flat.feasible)),
            "feasible_catenary": ws.fraction,
        },
        "negligible": verdict.negligible,
        "worst_tension_error": verdict.worst_tension,
        "worst_length_error_m": verdict.worst_length,
        "verdict": verdict.reason,
    }


def figure(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for col, (name, r) in enumerate(results.items()):
        k = np.arange(len(r["tensions_straight"]))
        ax = axes[0, col]
        ax.bar(k - 0.2, r["tensions_straight"], 0.4, label="straight")
        ax.bar(k + 0.2, r["tensions_catenary"], 0.4, label="catenary (anchor)")
        ax.set_title(f"{name}: anchor tensions [N]")
        ax.set_xlabel("cable")
        ax.legend()
        ax = axes[1, col]
        dL = 1e3 * (np.array(r["lengths_catenary"]) - np.array(r["lengths_straight"]))
        ax.bar(k, dL)
        ax.set_title(f"{name}: unstrained length, catenary − straight [mm]")
        ax.set_xlabel("cable")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out")
    parser.add_argument("--quick", action="store_true", help="3 × 3 slices")
    args = parser.parse_args()
    out = Path(args.out) / "sag"
    out.mkdir(parents=True, exist_ok=True)
    shape = (3, 3) if args.quick else (6, 5)
    results = {name: side_by_side(name, shape) for name in ("romp", "camera4")}
    for name, r in results.items():
        print(f"--- {name}")
        for key in (
            "tensions_straight",
            "tensions_catenary",
            "exit_tensions",
            "lengths_straight",
            "lengths_catenary",
            "sag_ratio",
            "chord_tangent_angle_deg",
        ):
            print(f"{key:24s} " + " ".join(f"{v:10.5g}" for v in r[key]))
        print(f"forward kinematics round trip {r['fk_round_trip_m']:.2e} m ({r['fk_status']})")
        sl = r["slice"]
        print(
            f"slice z = {sl['z']} m {tuple(sl['shape'])}: feasible straight "
            f"{sl['feasible_straight']:.0%}, with sag {sl['feasible_catenary']:.0%}"
        )
        print(f"sag negligible (1 %, 1 mm): {r['negligible']}: {r['verdict']}")
    (out / "sag.json").write_text(json.dumps(results, indent=1))
    figure(results, out / "sag_side_by_side.png")
    print(f"wrote {out / 'sag.json'} and {out / 'sag_side_by_side.png'}")


if __name__ == "__main__":
    main()
