"""Trajectory benchmarks: `.venv/bin/python bench/bench_trajectory.py`.

1. ROMP pick-and-place path (60 s, A→E→A) sampled at 500 Hz (30,001 samples) with model II
   lengths, motor positions/velocities and feedforward torques (Eq. 4.1 + 4.3) — target ≤ 1 s;
   with and without the per-sample tension distribution. Reference method measured in the same
   run: a per-sample Python loop over ruckig's at_time + models calls (one pose at a time).
2. Emergency-stop planning (controlled, time-optimal, no feasibility scan) in µs per plan —
   target ≤ 200 µs. Reference: the bare ruckig calculate() of the same input (lower bound).
"""

from __future__ import annotations

import time

import numpy as np
from ruckig import ControlInterface, InputParameter, Ruckig
from ruckig import Trajectory as RuckigTrajectory

from models.drives import feedforward_torque, motor_positions
from models.kinematics import cable_lengths
from models.presets import preset
from solvers.trajectory import (
    MotionState,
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
    print(f"plan_path ROMP pick-and-place (incl. duration fit): {t_plan * 1e3:.2f} ms, "
          f"duration {traj.duration:.3f} s")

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
    print(f"reference per-sample loop (extrapolated from {k_ref}):   {t_loop:.3f} s  "
          f"-> vectorised is {t_loop / t_ff:.0f}x faster")

    r266 = romp.with_platform(romp.platform.with_mass(266.0))
    state = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    reps = 2000
    for _ in range(50):
        plan_emergency_stop(r266, state, "time_optimal", 10.0, 10.0, feasibility=False)
    t_stop = best_of(lambda: [plan_emergency_stop(r266, state, "time_optimal", 10.0, 10.0,
                                                  feasibility=False) for _ in range(reps)])
    inp = InputParameter(6)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position = list(state.pose)
    inp.current_velocity = list(state.twist)
    inp.current_acceleration = [0.0] * 6
    inp.max_velocity = [1e3] * 6
    inp.max_acceleration = [10.0] * 6
    inp.max_jerk = [10.0] * 6
    otg, tr = Ruckig(6), RuckigTrajectory(6)
    t_bare = best_of(lambda: [otg.calculate(inp, tr) for _ in range(reps)])
    print(f"plan_emergency_stop time_optimal (no scan): {t_stop / reps * 1e6:.1f} µs/plan "
          f"(target ≤ 200 µs); bare ruckig calculate {t_bare / reps * 1e6:.1f} µs "
          f"(ratio {t_stop / t_bare:.0f}x)")
    t_scan = best_of(lambda: plan_emergency_stop(r266, state, "window", 10.0, 10.0, 0.5), 5)
    print(f"plan_emergency_stop window 500 ms with feasibility scan (251 samples): "
          f"{t_scan * 1e3:.2f} ms")
    t_imm = best_of(lambda: plan_emergency_stop(r266, state, "immediate"), 1)
    print(f"plan_emergency_stop immediate (elasto-dynamic RK4, 0.6 s at 0.5 ms): "
          f"{t_imm * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
