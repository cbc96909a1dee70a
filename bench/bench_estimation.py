"""Benchmarks of solvers.estimation (payload, forward kinematics, self-calibration).

Run: .venv/bin/python bench/bench_estimation.py
Prints each figure with its target and a ratio against a reference method measured in the same
run (numpy lstsq for the payload, scipy least_squares for FK and calibration).

``--sag``: payload estimation and self-calibration on simulated data with sagging cables
(camera4, ROMP), straight vs catenary model: mass and CoM errors, reported std, χ²; exit-point,
l_0 and position errors of the calibrations (docs/estimation.md, "Sagging cables"), and the
catenary estimate's cost against the straight one's in the same run, and the per-sample cost
of a recursive payload session, catenary vs straight (``--sag --session``: that figure only).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from models.kinematics import GeometricModel, cable_lengths, wrench_matrix
from models.presets import preset
from models.robot import Robot
from models.statics import gravity_wrench
from solvers.estimation import (
    ForwardKinematics,
    RecursivePayloadEstimator,
    calibrate,
    estimate_payload,
    estimate_payload_series,
    ipopt_available,
    simulate_calibration_data,
)
from solvers.estimation.calibration import THESIS_TABLE_FIXED, parse_fixed


def timeit(fn: Callable[[], object], repeat: int) -> float:
    """Best-of-3 mean time per call [s]."""
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeat)
    return float(best)


def payload_data(n: int) -> tuple[np.ndarray, np.ndarray]:
    robot = preset("romp")
    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), np.zeros((n, 3))]
    W = wrench_matrix(robot, X, "II")
    w = gravity_wrench(robot, X, 615.0, [0.09, 0.01, 0.0])
    t_ref = np.full(robot.m, 1000.0)
    rhs = np.einsum("nij,j->ni", W, t_ref) + w
    T = t_ref - np.einsum("nij,nj->ni", np.linalg.pinv(W), rhs) + rng.normal(0, 5.0, (n, 8))
    return X, T


def interleaved(
    fns: dict[str, Callable[[], object]], number: int, rounds: int = 15
) -> dict[str, float]:
    """Best per-call time [s] of each function over ``rounds`` interleaved rounds (so a load
    spike on the shared VM hits every candidate alike)."""
    best = dict.fromkeys(fns, np.inf)
    for fn in fns.values():
        fn()
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / number)
    return best


def _payload_calls(
    robot: Robot,
    model: str,
    X: np.ndarray,
    T: np.ndarray,
    tilted: np.ndarray,
    rec: RecursivePayloadEstimator,
    rec_t: RecursivePayloadEstimator,
) -> tuple[Callable[[], object], Callable[[], object], Callable[[], object]]:
    ks = iter(range(10**9))

    def single() -> object:
        return estimate_payload(robot, X[0], T[0], model=model)

    def level() -> object:  # same level sample again: H stays rank 3 (z_G unobservable)
        return rec.update(X[0], T[0])

    def varied() -> object:  # tilted samples: H full rank
        return rec_t.update(tilted[next(ks) % len(tilted)], T[0])

    return single, level, varied


def bench_payload() -> None:
    robot = preset("romp")
    X, T = payload_data(500)
    tilted = X.copy()
    tilted[:, 3:] = np.random.default_rng(1).uniform(-0.15, 0.15, (500, 3))

    def reference() -> object:  # plain least squares on the three informative rows
        W = wrench_matrix(robot, X[0], "II")
        y = -(W @ T[0])
        G = np.zeros((6, 3))
        G[2, 0], G[3, 2], G[4, 1] = -9.81, -9.81, 9.81
        return np.linalg.lstsq(G, y, rcond=None)

    fns: dict[str, Callable[[], object]] = {"reference": reference}
    for model in ("I", "II"):
        rec = RecursivePayloadEstimator(robot, forgetting=0.99, model=model)
        rec_t = RecursivePayloadEstimator(robot, forgetting=0.99, model=model)
        for k in range(20):
            rec_t.update(tilted[k], T[k])
        fns[f"single {model}"], fns[f"update {model} level"], fns[f"update {model} tilted"] = (
            _payload_calls(robot, model, X, T, tilted, rec, rec_t)
        )
    best = interleaved(fns, 200)
    ref = best.pop("reference")
    print(f"payload reference (numpy lstsq, models.kinematics W, model II): {ref * 1e6:.1f} µs")
    for name, sec in best.items():
        what = (
            "estimate_payload, one sample"
            if name.startswith("single")
            else "RecursivePayloadEstimator.update"
        )
        print(
            f"payload {what:33s} [{name:16s}]: {sec * 1e6:6.1f} µs (target ≤ 100 µs), "
            f"ratio to reference {sec / ref:.2f}"
        )
    series = timeit(lambda: estimate_payload_series(robot, X, T, model="II"), 3) / len(X)
    print(f"payload per sample (series of 500): {series * 1e6:6.1f} µs  (target ≤ 100 µs)")
    window = timeit(lambda: estimate_payload(robot, X, T, model="II"), 10)
    upd = best["update II level"]
    print(
        f"payload window of 500 samples: {window * 1e3:8.2f} ms;  500 recursive updates "
        f"{500 * upd * 1e3:.1f} ms (ratio {window / (500 * upd):.2f})"
    )
    acc = np.c_[np.random.default_rng(2).uniform(-1, 1, (500, 6))]
    moving = timeit(
        lambda: estimate_payload(robot, X, T, model="II", accelerations=acc, twists=acc), 5
    )
    rec_m = RecursivePayloadEstimator(robot, forgetting=0.99, model="II")
    upd_m = timeit(lambda: rec_m.update(X[0], T[0], acc[0], acc[0]), 100)
    print(
        f"payload with inertial compensation: window of 500 {moving * 1e3:.2f} ms; "
        f"recursive update {upd_m * 1e6:.0f} µs (generic path, models.dynamics)"
    )


def bench_fk() -> None:
    robot = preset("romp")
    models: tuple[GeometricModel, ...] = ("I", "II")
    for model in models:
        fk = ForwardKinematics(robot, model)
        path = np.c_[
            np.zeros(400), np.linspace(-0.4, 0.4, 400), np.full(400, 1.5), np.zeros((400, 3))
        ]
        L = cable_lengths(robot, path, model)
        fk.reset(path[0])
        t0 = time.perf_counter()
        for lm in L:
            fk.solve(lm)
        per = (time.perf_counter() - t0) / len(L)

        def scipy_fk(
            k: int = 200, model: GeometricModel = model, L: np.ndarray = L, path: np.ndarray = path
        ) -> object:
            return least_squares(
                lambda x: cable_lengths(robot, x, model) - L[k],
                path[k - 1],
                method="lm",
                xtol=1e-12,
            )

        ref = timeit(scipy_fk, 20)
        print(
            f"FK model {model} warm-started: {per * 1e6:8.1f} µs / call (target ≤ 500 µs)   "
            f"scipy least_squares {ref * 1e6:.0f} µs, ratio {per / ref:.3f}"
        )


def bench_calibration() -> None:
    for model in ("M1", "M2", "M3"):
        sim = simulate_calibration_data(model)
        calibrate(sim.robot, sim.data, model, max_iterations=1)  # build the CasADi functions
        t0 = time.perf_counter()
        res = calibrate(sim.robot, sim.data, model)
        wall = time.perf_counter() - t0
        print(
            f"self-calibration {model}/{model} (thesis case, 30 poses, 206 unknowns): "
            f"{wall:6.2f} s (target ≤ 5 s), {res.iterations} iterations, cost {res.cost:.1e} m²"
        )
    # reference: scipy least_squares (finite differences) on the well-posed M2 case
    sim = simulate_calibration_data("M2")
    rob, d = sim.robot, sim.data
    calibrate(rob, d, "M2", known_orientations=True, max_iterations=1)  # build
    t0 = time.perf_counter()
    calibrate(rob, d, "M2", known_orientations=True)
    mine = time.perf_counter() - t0
    fixed = list(parse_fixed(THESIS_TABLE_FIXED, rob.m))
    free = [k for k in range(3 * rob.m) if k not in fixed]
    a0 = np.asarray(d.exit_points_guess).ravel()

    def residual(x: np.ndarray) -> np.ndarray:
        a = a0.copy()
        a[free] = x[: len(free)]
        P = x[len(free) + rob.m :].reshape(-1, 3)
        r = replace(rob, exit_points=a.reshape(rob.m, 3))
        lengths = cable_lengths(r, np.c_[P, d.pose_guesses[:, 3:]], "II")
        return (lengths - (x[len(free) : len(free) + rob.m] + d.delta_lengths)).ravel()

    x0 = np.concatenate([a0[free], d.initial_lengths_guess, d.pose_guesses[:, :3].ravel()])
    t0 = time.perf_counter()
    least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    ref = time.perf_counter() - t0
    print(
        f"self-calibration M2, known orientations (116 unknowns): {mine:.3f} s   scipy "
        f"least_squares {ref:.3f} s, ratio {mine / ref:.3f}"
    )
    if ipopt_available():  # bounded alternative (A within ±0.5 m of the guess, l_0 > 0)
        for ko in (True, False):
            calibrate(rob, d, "M2", known_orientations=ko, solver="ipopt")  # build
            t0 = time.perf_counter()
            r_ip = calibrate(rob, d, "M2", known_orientations=ko, solver="ipopt")
            t_ip = time.perf_counter() - t0
            t0 = time.perf_counter()
            r_lm = calibrate(rob, d, "M2", known_orientations=ko)
            t_lm = time.perf_counter() - t0
            err = np.abs(r_ip.exit_points - sim.true_exit_points).max()
            err_lm = np.abs(r_lm.exit_points - sim.true_exit_points).max()
            print(
                f"self-calibration M2 ipopt (bounded, known orientations={ko}): {t_ip:.2f} s, "
                f"{r_ip.iterations} iterations, {r_ip.status.value}, cost {r_ip.cost:.1e} m², "
                f"max|D_A| {err * 1e3:.2g} mm;  LM {t_lm:.2f} s, max|D_A| {err_lm * 1e3:.2g} mm "
                f"(ratio {t_ip / t_lm:.1f})"
            )


def bench_sag_payload(draws: int = 200) -> None:
    """Straight vs catenary estimation of the same exit-tension readings (solvers.estimation.
    sag_sim): noise-free bias, then σ_t noise over ``draws`` seeded draws."""
    from models.presets import sagging_preset
    from solvers.estimation.sag_sim import compare_models, sag_payload_data, straight_twin

    tilts = np.radians([[0, 0, 0], [15, 0, 0], [0, 15, 0], [0, 0, 15], [10, 10, 10]])
    cases = {
        "ROMP (steel 0.056 kg/m), 615 kg, 5 poses (Fig. 2.16 tilts)": (
            sagging_preset("romp"),
            np.c_[np.tile([0.0, 0.0, 1.5], (5, 1)), tilts],
            615.0,
            (0.09, 0.01, -0.12),
            8.0,
        ),
        "camera4 (aramid 0.072 kg/m), 20 kg, 5 positions": (
            sagging_preset("camera4"),
            np.array(
                [
                    [0, 0, 20, 0, 0, 0],
                    [20, 10, 10, 0, 0, 0],
                    [-20, 10, 30, 0, 0, 0],
                    [10, -20, 5, 0, 0, 0],
                    [-30, -15, 20, 0, 0, 0],
                ],
                dtype=float,
            ),
            20.0,
            (0.0, 0.0, 0.0),
            0.5,
        ),
    }
    print(
        "| case | model | noise-free mass error | σ_t | mass bias | mass RMS error | "
        "reported std | CoM RMS error | σ̂²/σ² |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, (robot, X, mass, com, sigma) in cases.items():
        data = sag_payload_data(robot, X, mass, com)
        exact = compare_models(robot, data, 1e-12, 1)
        res = compare_models(robot, data, sigma, draws, seed=5)
        for name in ("straight", "catenary"):
            e, z = res[name], exact[name]
            com_txt = "—" if np.isnan(e.com_rms) else f"{e.com_rms * 1e3:.2f} mm"
            com0 = "" if np.isnan(z.com_rms) else f", CoM {z.com_rms * 1e3:.2g} mm"
            print(
                f"| {label} | {name} | {z.mass_bias:+.3g} kg{com0} | {sigma:g} N | "
                f"{e.mass_bias:+.3g} kg | {e.mass_rms:.3g} kg | {e.std_mass:.3g} kg | "
                f"{com_txt} | {e.chi2:.3g} |"
            )
        twin = straight_twin(robot)
        times = interleaved(
            {
                "straight": partial(_estimate, twin, data, sigma),
                "catenary": partial(_estimate, robot, data, sigma),
            },
            number=20,
            rounds=5,
        )
        print(
            f"  {label}: one estimate over {X.shape[0]} samples, catenary "
            f"{times['catenary'] * 1e6:.0f} µs, straight {times['straight'] * 1e6:.0f} µs "
            f"(ratio {times['catenary'] / times['straight']:.1f})"
        )


def bench_sag_calibration() -> None:
    """Straight vs catenary self-calibration of the same simulated sag data (solvers.
    estimation.sag_sim.compare_calibrations): 30 seeded random positions, known orientations,
    guesses ±2 cm (exit points) and ±5 cm (positions)."""
    from models.presets import sagging_preset
    from solvers.estimation.sag_sim import compare_calibrations

    rng = np.random.default_rng(0)
    cases = {
        "camera4, M1": (
            sagging_preset("camera4"),
            np.c_[rng.uniform([-45, -28, 5], [45, 28, 35], (30, 3)), np.zeros((30, 3))],
            "M1",
            ("A2x", "A2y", "A2z", "A3x", "A3z", "A4z"),
            (0.0, 1e-4, 1e-3),
        ),
        "ROMP, M3": (
            sagging_preset("romp"),
            np.c_[rng.uniform([-0.6, -0.6, 0.4], [0.6, 0.6, 1.6], (30, 3)), np.zeros((30, 3))],
            "M3",
            ("A2x", "A2y", "A2z", "A3y", "A3z", "A4z"),
            (0.0, 1e-5, 1e-4),
        ),
    }
    print(
        "| case | σ | model | status | rank | residual std | max exit-point error | "
        "max l_0 error | max position error | expected max exit-point std | time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for label, (robot, X, model, fixed, noises) in cases.items():
        for sigma in noises:
            t0 = time.perf_counter()
            res = compare_calibrations(
                robot, X, model, fixed, encoder_noise=sigma, known_orientations=True
            )
            dt = time.perf_counter() - t0
            for name, e in res.items():
                print(
                    f"| {label} | {sigma * 1e3:g} mm | {name} | {e.status} | {e.rank} | "
                    f"{e.residual_std * 1e3:.3g} mm | {e.max_exit_point_error * 1e3:.3g} mm | "
                    f"{e.max_initial_length_error * 1e3:.3g} mm | "
                    f"{e.max_position_error * 1e3:.3g} mm | {e.max_exit_point_std * 1e3:.3g} mm "
                    f"| {dt:.1f} s (both) |"
                )


def bench_sag_session(samples: int = 200, rounds: int = 3) -> None:
    """Per-sample cost of a recursive payload session (``RecursivePayloadEstimator.update``,
    the work of one sample of POST estimation/sessions/{id}/samples) for ROMP with catenary
    cables against the same robot with straight cables, alternate rounds in the same run:
    the same poses, each model's own exit readings of 615 kg (sag data for the catenary)."""
    from models.presets import sagging_preset
    from solvers.estimation.sag_sim import sag_payload_data, straight_twin

    sag = sagging_preset("romp")
    straight = straight_twin(sag)
    rng = np.random.default_rng(0)
    X = np.c_[
        rng.uniform([-0.5, -0.5, 0.6], [0.5, 0.5, 1.5], (samples, 3)),
        rng.uniform(-0.15, 0.15, (samples, 3)),
    ]
    data = sag_payload_data(sag, X, 615.0, (0.09, 0.01, -0.12), model="I")
    t_straight = np.array(
        [
            np.linalg.lstsq(
                wrench_matrix(straight, X[k], "I"),
                -gravity_wrench(straight, X[k], 615.0, np.array([0.09, 0.01, -0.12])),
                rcond=None,
            )[0]
            for k in range(samples)
        ]
    )
    feeds = {"straight": (straight, t_straight), "catenary": (sag, data.exit_tensions)}

    def run(name: str) -> float:
        robot, t = feeds[name]
        est = RecursivePayloadEstimator(robot, 1.0, "I", tension_std=5.0)
        est.update(X[0], t[0])  # warm the compiled parts
        t0 = time.perf_counter()
        for k in range(1, samples):
            est.update(X[k], t[k])
        return (time.perf_counter() - t0) / (samples - 1)

    best = {"straight": float("inf"), "catenary": float("inf")}
    for _ in range(max(2, rounds)):
        for name in ("straight", "catenary"):
            best[name] = min(best[name], run(name))
    print(
        f"\n== payload session sample, ROMP, {samples} samples, best of {max(2, rounds)} rounds =="
    )
    for name, v in best.items():
        print(f"  {name:9s} {v * 1e6:9.1f} µs/sample")
    print(f"  ratio catenary/straight: {best['catenary'] / best['straight']:.1f}")


def _estimate(robot: Robot, data: Any, std: float) -> object:
    """One estimate of ``data``'s exit readings (spatial or point-mass estimator)."""
    from solvers.estimation.payload.reduced import estimate_payload_reduced

    if robot.dof == 6:
        return estimate_payload(
            robot, data.poses, data.exit_tensions, model=data.model, tension_std=std
        )
    return estimate_payload_reduced(robot, data.poses, data.exit_tensions, tension_std=std)


if __name__ == "__main__":
    import sys

    if "--sag" in sys.argv:
        if "--session" not in sys.argv:
            bench_sag_payload()
            bench_sag_calibration()
        bench_sag_session()
        raise SystemExit(0)
    bench_payload()
    bench_fk()
    bench_calibration()
