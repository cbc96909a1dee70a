"""The two 3-DoF presets end to end: camera4 (4-cable point-mass camera robot over a stadium)
and planar4 (horizontal planar 4-cable robot, x, y, θ). Run:

    .venv/bin/python examples/07_3dof_robots.py [--out out] [--quick]

Writes PNGs under out/3dof/ and prints the numbers: tensions at the home poses (QP, closed
form, LP margin), the feasible fraction of the camera's height slice and of planar4's x–y map
at θ = 0 and for θ ∈ {−0.05, 0, 0.05} rad (every angle), a point-to-point move of planar4 in
x, y, θ sampled at 500 Hz with its minimal tension margin, and what the definition check says
about planar4 read with the natural (wrong) pairing of its separately listed platform points.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from models.definition import robot_from_dict
from models.presets import preset, preset_path
from solvers.tension import distribute
from solvers.trajectory import Limits, plan_point_to_point, sample
from solvers.workspace import compute_map, slice_points
from solvers.workspace.plots import save_png, slice_figure


def home_tensions(name: str, external: list[float]) -> dict[str, object]:
    robot = preset(name)
    out: dict[str, object] = {"pose": robot.home_pose.tolist(), "external_wrench": external}
    for method in ("qp_min_norm", "closed_form_improved", "lp_feasibility"):
        d = distribute(robot, robot.home_pose, external_wrench=external, method=method)
        out[method] = {"status": d.status.value, "tensions": np.round(d.tensions, 3).tolist()}
        if method == "lp_feasibility":
            out["lp_margin_N"] = d.details["lp_margin"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--quick", action="store_true", help="coarse maps (smoke test)")
    args = ap.parse_args()
    out = Path(args.out) / "3dof"
    n2 = (24, 16) if args.quick else (120, 80)
    report: dict[str, object] = {
        "camera4_home": home_tensions("camera4", [30.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        "planar4_home": home_tensions("planar4", [10.0, -5.0, 0.0, 0.0, 0.0, 0.2]),
    }
    cam = preset("camera4")
    cam_map = compute_map(cam, slice_points(cam, "z", 20.0, n2))
    save_png(
        slice_figure(cam, cam_map, title="camera4, z = 20 m, 20 kg"), out / "camera4_slice.png"
    )
    planar = preset("planar4")
    flat = compute_map(planar, slice_points(planar, "z", None, n2))
    save_png(slice_figure(planar, flat, title="planar4, θ = 0"), out / "planar4_theta0.png")
    turning = compute_map(
        planar,
        slice_points(planar, "z", None, n2),
        orientations=[[0, 0, -0.05], [0, 0, 0.0], [0, 0, 0.05]],
    )
    save_png(
        slice_figure(planar, turning, title="planar4, every θ in ±0.05 rad"),
        out / "planar4_theta_set.png",
    )
    report["workspace"] = {
        "camera4_z20_fraction": cam_map.feasible_fraction,
        "planar4_theta0_fraction": flat.feasible_fraction,
        "planar4_theta_set_fraction": turning.feasible_fraction,
    }
    move = plan_point_to_point(
        planar, planar.home_pose, [0.3, 0.2, 0, 0, 0, 0.05], Limits.uniform(0.5, 1.0, 10.0)
    )
    s = sample(planar, move, model="I")
    report["planar4_move"] = {
        "duration_s": move.duration,
        "samples": s.n,
        "feasibility": s.feasibility.value,
        "min_margin_N": s.min_margin,
    }
    unpaired = json.loads(preset_path("planar4").read_text(encoding="utf-8"))
    for c in unpaired["cables"]:
        del c["platform_point_index"]
    report["planar4_natural_pairing_warnings"] = list(robot_from_dict(unpaired).warnings)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2), encoding="utf-8")
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
