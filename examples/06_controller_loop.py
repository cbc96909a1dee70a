"""Closed-loop simulation of the thesis' control experiments (ch. 4–5) with tables and PNGs.

    .venv/bin/python examples/06_controller_loop.py            # full: 60 s trajectories (~10 min)
    .venv/bin/python examples/06_controller_loop.py --quick    # smoke test (~1 min)
    .venv/bin/python examples/06_controller_loop.py --robot planar4   # a planar robot (~30 s)
    .venv/bin/python examples/06_controller_loop.py --url http://127.0.0.1:8000 --token T
                                                                # the ROWC part through the service

Writes out/simulation/report.md (out/simulation/quick/ with --quick): RMS/STD/MAX |e_q| per
motor over the second half, platform z error, PCE vs PC2+, ROWC jet BM/SO/IS(ν), emergency
stops, hand push; and PNG figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulation import plots, scenarios, statistics  # noqa: E402
from simulation.controllers import SMLParameters, twisting_bounds, twisting_conditions  # noqa: E402
from simulation.motors import default_drives  # noqa: E402

OUT = ROOT / "out" / "simulation"


def _romp(
    args: tuple[str, str, str, float, bool, float | None],
) -> tuple[tuple[str, str, str], Any]:
    arch, ctrl, load, each_way, back, horizon = args
    rec = scenarios.romp_pick_and_place(
        arch, ctrl, load, each_way=each_way, back=back, horizon=horizon
    )
    return (arch, ctrl, load), rec


def romp_part(quick: bool, report: list[str], workers: int) -> None:
    each_way = 30.0
    back = not quick
    loads = ["MP", "MPM2"] if quick else list(scenarios.LOADS)
    archs = ["PC1", "PC2"] if quick else ["PC1", "PC2", "PC3"]
    horizon = 8.0 if quick else None
    cases = [
        (a, c, ld, each_way, back, horizon) for a in archs for c in ("PD", "SML") for ld in loads
    ]
    cases += [
        (a, "SML", ld, each_way, back, horizon)
        for a in ("PC2+", "PCE")
        for ld in (["MP", "MPM2"] if quick else ["MP", "MPM1", "MPM2"])
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        results = dict(pool.map(_romp, cases))
    wall = time.perf_counter() - t0
    sim_s = sum(r.times[-1] for r in results.values())
    half = (float(next(iter(results.values())).times[-1]) / 2, None)
    window = (half[0], float(next(iter(results.values())).times[-1]))
    report.append(f"## ROMP pick-and-place ({'quick: first 8 s' if quick else '30 s + 30 s'})\n")
    report.append(
        f"{len(results)} runs, {sim_s:.0f} simulated s in {wall:.0f} s wall "
        f"({workers} processes). Statistics over "
        f"t = {window[0]:.0f}–{window[1]:.0f} s.\n"
    )
    rows = []
    stats_by_arch: dict[str, dict[str, Any]] = {}
    for (a, c, ld), rec in results.items():
        js = statistics.joint_statistics(rec, window)
        z = statistics.platform_error(rec, 2, window)
        s = statistics.summary(rec, window)
        rows.append(
            [
                f"{a}-{c}",
                ld,
                float(js["rms"].max()),
                float(js["std"].max()),
                float(js["max_abs"].max()),
                int(np.argmax(js["max_abs"])) + 1,
                z["mean"],
                z["rms"],
                z["std"],
                "-" if s["alpha_mean"] is None else round(s["alpha_mean"], 3),
                "-" if s["mass_estimate_mean"] is None else round(s["mass_estimate_mean"], 1),
            ]
        )
        stats_by_arch.setdefault(f"{a}-{c}", {})[ld] = js
    report.append(
        statistics.format_table(
            rows,
            [
                "architecture",
                "load",
                "max RMS e_q [deg]",
                "max STD [deg]",
                "MAX |e_q| [deg]",
                "worst motor",
                "e_z mean [mm]",
                "e_z RMS [mm]",
                "e_z STD [mm]",
                "mean α",
                "mean m̂ [kg]",
            ],
        )
    )
    report.append("\nPer-motor RMS / STD / MAX |e_q| [deg] (Fig. 4.17/4.19/4.23 analogue):\n")
    for label, per_load in stats_by_arch.items():
        for ld, js in per_load.items():
            report.append(
                f"- {label} {ld}: RMS {np.round(js['rms'], 2).tolist()}, "
                f"MAX {np.round(js['max_abs'], 2).tolist()}"
            )
        plots.joint_statistics_bars(
            per_load, OUT / f"romp_eq_stats_{label}.png", title=f"{label}: e_q over the second half"
        )
    for a in archs:
        for c in ("PD", "SML"):
            recs = {f"{a}-{c} {ld}": results[(a, c, ld)] for ld in loads}
            plots.joint_error(
                recs,
                OUT / f"romp_eq4_{a}_{c}.png",
                title=f"{a}-{c}: Motor 4 position error (Fig. 4.15/4.18/4.22)",
            )
            plots.platform_axis_error(
                recs, OUT / f"romp_ez_{a}_{c}.png", title=f"{a}-{c}: platform z error (Fig. 4.27)"
            )
    heavy = "MPM2"
    plots.all_joint_errors(
        results[("PC1", "SML", heavy)],
        OUT / "romp_eq_all_PC1_SML.png",
        title="PC1-SML, 615 kg: all motors (Fig. 4.13)",
    )
    plots.tensions(
        results[("PC1", "PD", heavy)],
        OUT / "romp_tensions_PC1_PD.png",
        title="PC1-PD, 615 kg: tensions (Fig. 4.14)",
    )
    plots.controller_output(
        {f"PC2-{c}": results[("PC2", c, heavy)] for c in ("PD", "SML")},
        OUT / "romp_torque_PC2.png",
        title="PC2, 615 kg: motor 4 torque",
    )
    pce_loads = ["MP", "MPM2"] if quick else ["MP", "MPM1", "MPM2"]
    recs = {
        f"{a} {scenarios.LOADS[ld]:.0f} kg": results[(a, "SML", ld)]
        for a in ("PC2+", "PCE")
        for ld in pce_loads
    }
    plots.platform_axis_error(
        recs, OUT / "romp_pce_vs_pc2plus.png", title="P height error: PC2+ vs PCE (Fig. 4.34)"
    )
    z_means = {k: statistics.platform_error(r, 2, window)["mean"] for k, r in recs.items()}
    spread = {}
    for a in ("PC2+", "PCE"):
        vals = [v for k, v in z_means.items() if k.startswith(a + " ")]
        spread[a] = max(vals) - min(vals)
    report.append(
        f"\nPCE vs PC2+ (SML), mean z error over the window [mm]: "
        f"{ {k: round(v, 2) for k, v in z_means.items()} }; spread across loads: "
        f"PC2+ {spread['PC2+']:.1f} mm, PCE {spread['PCE']:.1f} mm "
        f"(thesis: ≈ 15–20 mm vs within 4 mm).\n"
    )
    plots.bar_summary(
        z_means,
        OUT / "romp_pce_means.png",
        "mean e_z [mm]",
        "Mean z error, PC2+ vs PCE (Fig. 4.35)",
    )
    # twisting conditions (Eq. 4.33, 4.36) from the PC2-SML MP run
    rec = results[("PC2", "SML", loads[0])]
    sd = rec.sigma_dot if rec.sigma_dot is not None else np.zeros((1, 8))
    sdd = np.gradient(sd, rec.times, axis=0)
    robot = scenarios.romp_robot()
    drv = default_drives(robot)
    mass = scenarios.LOADS[loads[0]]
    ud = rec.u_dot if rec.u_dot is not None else np.zeros_like(sd)
    a_M, b_m, b_M = twisting_bounds(drv.inertia, drv.ratio, mass, sdd[10:], ud[10:])
    tw = twisting_conditions(SMLParameters(), a_M, b_m, b_M)
    report.append(
        f"Twisting conditions (Eq. 4.33/4.36) with bounds estimated from PC2-SML "
        f"{loads[0]}: a_M = {tw.a_M:.3g}, b_m = {tw.b_m:.3g}, b_M = {tw.b_M:.3g} "
        f"(deg/s² per N·m/s): K1 > K2 > 0 {tw.gains_ordered}, (K1−K2) b_m > a_M "
        f"{tw.reaching}, twisting {tw.twisting}, energy K1 ε_σ + K2 ε_σ̇ = "
        f"{tw.energy_lhs:g} < K1 − K2 = {tw.energy_rhs:g}: {tw.energy}.\n"
    )


def rowc_part(quick: bool, report: list[str], url: str | None, token: str | None) -> None:
    report.append("## ROWC under the 30 N water jet (TC2-PD)\n")
    dur = 4.0 if quick else None
    recs = {}
    rows = []
    for label, method, nu in (
        ("BM", "barycenter", 0.0),
        ("IS ν=0.5", "intermediate", 0.5),
        ("IS ν=0.9", "intermediate", 0.9),
        ("SO", "sotda_corners", 0.0),
    ):
        src = scenarios.stream_source(url, token, "rowc") if url else None
        try:
            hold = scenarios.rowc_jet(
                method, nu, line=False, duration=3.0, jet_start=0.5, source=src
            )
            line = scenarios.rowc_jet(method, nu, line=True, duration=dur, source=src)
        finally:
            if src is not None:
                src.close()
        recs[label] = line
        s_hold = statistics.jet_summary(hold)
        mk = line.times > 1.0
        dy_line = (line.pose[mk, 1] - line.pose_d[mk, 1]) * 1e3
        js = statistics.joint_statistics(line, (1.0, float(line.times[-1])))
        rows.append(
            [
                label,
                s_hold["dy_mm"],
                float(dy_line.mean()),
                float(dy_line.max()),
                float(np.nanmin(line.distribution)),
                float(np.nanmax(line.distribution)),
                float(js["max_abs"].max()),
                bool(line.feasible.all()),
            ]
        )
    report.append(
        statistics.format_table(
            rows,
            [
                "TDA",
                "static δp_y [mm]",
                "line mean δp_y [mm]",
                "line max δp_y [mm]",
                "min t_TDA [N]",
                "max t_TDA [N]",
                "MAX |e_q| [deg]",
                "all feasible",
            ],
        )
    )
    report.append(
        "\n(thesis simulation, stiffness only: BM 14.4 mm, SO 13.6 mm; measured static "
        "50 N: −24.8 % from ν = 0 to 0.9; here the PD compliance is in the loop.)\n"
    )
    plots.platform_axis_error(
        recs,
        OUT / "rowc_jet_dy.png",
        axis=1,
        title="ROWC line under the 30 N jet: y displacement of P",
    )
    for label, rec in recs.items():
        plots.tensions(
            rec,
            OUT / f"rowc_tensions_{label.replace(' ', '').replace('=', '')}.png",
            bounds=(10.0, 150.0),
            distributed=True,
            title=f"ROWC TC2-PD {label}: tensions (Fig. 4.40/4.44)",
        )
    plots.bar_summary(
        {r[0]: r[1] for r in rows},
        OUT / "rowc_jet_static.png",
        "δp_y [mm]",
        "Static y displacement under 30 N vs TDA (Fig. 4.42)",
    )


def stop_part(report: list[str]) -> None:
    report.append("## Emergency stops (ROMP MPNC, 0.4 m/s along −y, request at 1 s)\n")
    recs, rows = {}, []
    for strategy in ("immediate", "soft"):
        rec, fig = scenarios.emergency_stop(strategy)
        recs[strategy] = rec
        rows.append(
            [
                strategy,
                fig["travel"] * 1e3,
                fig["stop_time"],
                100 * fig["peak_tension_increase"],
                fig["max_tension"],
            ]
        )
    report.append(
        statistics.format_table(
            rows, ["strategy", "travel [mm]", "stop time [s]", "peak Δt [%]", "max t [N]"]
        )
    )
    report.append(
        "\n(thesis: immediate ≈ 7 mm in ≈ 0.1 s, peaks +66 %; soft +88 mm more, +15 %.)\n"
    )
    plots.stop_comparison(recs, OUT / "estop.png")
    push = scenarios.hand_push(duration=10.0)
    k = int(round(push.stop_time / 0.002)) if np.isfinite(push.stop_time) else len(push.times)
    force = 20.0 * max(push.stop_time - 1.0, 0.0)
    report.append(
        f"\nHand push (§5.4, TC2 IS ν = 0.9, 20 N/s along −y): emergency stop at "
        f"t = {push.stop_time:.3f} s (push ≈ {force:.0f} N); TDA tensions before it in "
        f"[{np.nanmin(push.distribution[:k]):.2f}, "
        f"{np.nanmax(push.distribution[:k]):.2f}] N, "
        f"true tensions in [{np.nanmin(push.tensions[100:k]):.1f}, "
        f"{np.nanmax(push.tensions[100:k]):.1f}] N (bounds 10–150 N).\n"
    )
    plots.tensions(
        push,
        OUT / "hand_push_tensions.png",
        bounds=(10.0, 150.0),
        distributed=True,
        title="ROWC hand push until the polygon empties (Fig. 5.7)",
    )


def planar_part(robot: str, report: list[str]) -> None:
    """A 3-DoF planar platform in TC2 with PD along a line and back, turning on the way."""
    rec = scenarios.planar_line(robot)
    err = rec.pose - rec.pose_d
    report.append(f"\n## {robot}: TC2 + PD along a line in the plane and back\n")
    report.append(
        "| max error x, y [mm] | max error θ [mrad] | off-plane motion | feasible | "
        "tensions [N] |\n|---|---|---|---|---|"
    )
    report.append(
        f"| {1e3 * np.abs(err[:, :2]).max():.3f} | {1e3 * np.abs(err[:, 5]).max():.3f} "
        f"| {np.abs(rec.pose[:, 2:5] - rec.pose[0, 2:5]).max():.1e} "
        f"| {100 * rec.feasible.mean():.0f} % | [{rec.tensions.min():.1f}, "
        f"{rec.tensions.max():.1f}] |"
    )
    plots.tensions(
        rec,
        OUT / f"{robot}_tensions.png",
        distributed=True,
        title=f"{robot}: TC2 tensions along the line",
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short horizons (smoke test)")
    ap.add_argument("--url", default=None, help="service URL for the ROWC part (else in-process)")
    ap.add_argument("--token", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--robot",
        default=None,
        choices=["planar4"],
        help="run the closed loop on this 3-DoF preset only",
    )
    args = ap.parse_args()
    global OUT
    if args.quick:  # keep the full report apart from the smoke test's
        OUT = OUT / "quick"
    if args.robot:
        OUT = OUT / args.robot
    OUT.mkdir(parents=True, exist_ok=True)
    report = ["# Closed-loop simulation report (simulation/, thesis ch. 4–5)\n"]
    t0 = time.perf_counter()
    if args.robot:
        planar_part(args.robot, report)
        (OUT / "report.md").write_text("\n".join(report), encoding="utf-8")
        print("\n".join(report))
        return 0
    romp_part(args.quick, report, args.workers)
    rowc_part(args.quick, report, args.url, args.token)
    stop_part(report)
    report.append(f"\nTotal wall time {time.perf_counter() - t0:.0f} s.\n")
    (OUT / "report.md").write_text("\n".join(report), encoding="utf-8")
    print("\n".join(report))
    print(f"\nwrote {OUT / 'report.md'} and {len(list(OUT.glob('*.png')))} PNGs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
