"""Trajectory benchmarks: `.venv/bin/python bench/bench_trajectory.py`.

1. ROMP pick-and-place path (60 s, A→E→A) sampled at 500 Hz (30,001 samples) with model II
   lengths, motor positions/velocities and feedforward torques (Eq. 4.1 + 4.3) — target ≤ 1 s;
   with and without the per-sample tension distribution. Reference method measured in the same
   run: a per-sample Python loop over ruckig's at_time + models calls (one pose at a time).
2. Emergency-stop planning (controlled, time-optimal, no feasibility scan): median and p99 of
   single-call times over 3000 plans — target ≤ 200 µs. References in the same run: the naive
   implementation (fresh ruckig objects per plan, eager numpy profile + metrics; the code before
   the fast path) and the bare ruckig calculate() of the same input (lower bound).
"""

from __future__ import annotations

import time

import numpy as np
from ruckig import ControlInterface, InputParameter, Ruckig, Synchronization
from ruckig import Trajectory as RuckigTrajectory

from models.drives import feedforward_torque, motor_positions
from models.kinematics import cable_lengths
from models.presets import preset
from solvers.trajectory import (
    MotionState,
    StopPlan,
    plan_emergency_stop,
    plan_path,
    reference_limits,
    reference_path,
    sample,
)


def best_of(fn, repeat: int = 3) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    romp = preset("romp")
    lim, T = reference_limits("romp_pick_and_place")
    t0 = time.perf_counter()
    traj = plan_path(romp, reference_path("romp_pick_and_place"), lim, duration=T)
    t_plan = time.perf_counter() - t0
    print(
        f"plan_path ROMP pick-and-place (incl. duration fit): {t_plan * 1e3:.2f} ms, "
        f"duration {traj.duration:.3f} s"
    )

    s = sample(romp, traj, model="II", feasibility=False)
    n = s.n
    t_ff = best_of(lambda: sample(romp, traj, model="II", feasibility=False))
    t_all = best_of(lambda: sample(romp, traj, model="II", feasibility=True, mass=366.0))
    print(f"sample {n} samples, model II + feedforward:            {t_ff:.3f} s  (target ≤ 1 s)")
    print(f"sample {n} samples, model II + feedforward + tensions: {t_all:.3f} s")

    # reference: per-sample loop, one pose at a time (what a naive controller-side loop does)
    k_ref = 1500
    times = s.time[:k_ref]

    def loop() -> None:
        for t in times:
            X, Xd, Xdd, _ = traj.euler_derivatives(np.array([t]))
            L = cable_lengths(romp, X[0], "II")
            motor_positions(romp, L)
            feedforward_torque(romp, X[0], Xd[0], Xdd[0], model="II")

    t_loop = best_of(loop, 1) * n / k_ref
    print(
        f"reference per-sample loop (extrapolated from {k_ref}):   {t_loop:.3f} s  "
        f"-> vectorised is {t_loop / t_ff:.0f}x faster"
    )

    r266 = romp.with_platform(romp.platform.with_mass(266.0))
    state = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    reps = 3000

    def fast() -> StopPlan:
        return plan_emergency_stop(r266, state, "time_optimal", 10.0, 10.0, feasibility=False)

    def naive() -> tuple[float, np.ndarray, float]:
        """The previous implementation: fresh ruckig objects and input per plan, eager numpy
        profile extraction, numpy stop metrics (same outputs)."""
        from models.errors import InvalidInputError
        from solvers.trajectory import _ruckig
        from solvers.trajectory._euler import body_to_euler_rates

        for name, v in (
            ("state.pose", state.pose),
            ("state.twist", state.twist),
            ("state.acceleration", state.acceleration),
        ):
            arr = np.asarray(v, dtype=float)
            if arr.shape != (6,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError("bad", field=name)
        Xd, Xdd = body_to_euler_rates(state.pose, state.twist, state.acceleration)
        inp = _ruckig.make_input(
            state.pose,
            Xd,
            Xdd,
            np.full(6, 1e3),
            np.full(6, 10.0),
            np.full(6, 10.0),
            interface=ControlInterface.Velocity,
            synchronization=Synchronization.Phase,
        )
        otg, tr = Ruckig(6), RuckigTrajectory(6)
        otg.calculate(inp, tr)
        prof = _ruckig.extract_profile(tr)
        S = prof.starts[:3]
        if np.array_equal(S, np.broadcast_to(S[:1], S.shape)):
            A = prof.a[:3].T
        else:
            A = prof.evaluate(S.ravel())[2]
        final = prof.p[:, -1].copy()
        peak = float(np.sqrt((A[:, :3] ** 2).sum(axis=1).max()))
        return float(np.linalg.norm(final[:3] - prof.p[:3, 0])), final, peak

    inp = InputParameter(6)
    inp.control_interface = ControlInterface.Velocity
    inp.synchronization = Synchronization.Phase
    inp.current_position = list(state.pose)
    inp.current_velocity = list(state.twist)
    inp.current_acceleration = [0.0] * 6
    inp.max_velocity = [1e3] * 6
    inp.max_acceleration = [10.0] * 6
    inp.max_jerk = [10.0] * 6
    otg, tr = Ruckig(6), RuckigTrajectory(6)

    def bare() -> object:
        return otg.calculate(inp, tr)

    plan = fast()
    ref = naive()
    assert abs(plan.stop_distance - ref[0]) < 1e-12
    assert abs(plan.peak_deceleration - ref[2]) < 1e-12
    stats = {}
    for name, fn in (
        ("plan_emergency_stop", fast),
        ("naive reference", naive),
        ("bare ruckig calculate", bare),
    ):
        for _ in range(100):
            fn()
        ts = np.empty(reps)
        for k in range(reps):  # interleaved timing of single calls
            t0 = time.perf_counter()
            fn()
            ts[k] = time.perf_counter() - t0
        stats[name] = (float(np.median(ts)) * 1e6, float(np.percentile(ts, 99)) * 1e6)
    print(
        f"controlled stop planning (time_optimal, no scan), {reps} plans each, single-call timing:"
    )
    for name, (med, p99) in stats.items():
        print(f"  {name:24s} median {med:7.1f} µs   p99 {p99:7.1f} µs")
    f_med, f_p99 = stats["plan_emergency_stop"]
    n_med, n_p99 = stats["naive reference"]
    print(
        f"  -> target ≤ 200 µs: median {f_med:.1f} µs, p99 {f_p99:.1f} µs; "
        f"{n_med / f_med:.1f}x faster than the naive reference (median), "
        f"{n_p99 / f_p99:.1f}x (p99); {f_med / stats['bare ruckig calculate'][0]:.0f}x "
        "the bare ruckig calculate"
    )
    t_scan = best_of(lambda: plan_emergency_stop(r266, state, "window", 10.0, 10.0, 0.5), 5)
    print(
        f"plan_emergency_stop window 500 ms with feasibility scan (251 samples): "
        f"{t_scan * 1e3:.2f} ms"
    )
    t_imm = best_of(lambda: plan_emergency_stop(r266, state, "immediate"), 1)
    print(
        f"plan_emergency_stop immediate (elasto-dynamic RK4, 0.6 s at 0.5 ms): {t_imm * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()
