"""Benchmark: a max-tilt orientation workspace fanned out over a real Dask cluster.

    .venv/bin/python bench/bench_workspace_dask.py [--poses 1e7] [--orientations-rings 9]
                                                   [--check-poses 2e4] [--no-service]
                                                   [--task-poses 262144] [--worker-profile]

Starts ``dask scheduler`` and ``dask worker`` processes (one thread each, PYTHONPATH = this
checkout, BLAS pinned to one thread; Dask's statistical profiler off unless
``--worker-profile``, its event-loop tick at 1 s and system monitor at 5 s unless
``--dask-defaults``: together ~4 % of a core per idle worker by default) on this machine,
loads the compiled kernel on every worker (as ``DaskExecutor`` does before a map), and
measures, in one run:

1. identical: a small map (``--check-poses``) computed serially in this process and on the
   cluster — bit-identical arrays (margin, feasibility, max tilt);
2. scaling: the ``--poses`` map (ROMP grid × a cone of 100 orientations: tilt ≤ 0.45 rad, 9 rings
   × 11 azimuths + upright) on 1 and on 2 worker processes: seconds, poses/s, poses/s per
   worker, and the ratio 2-worker / 1-worker throughput (ideal 2 × on 2 cores); plus the serial
   throughput of one process on a slice of the same map (``--serial-poses``, every k-th
   position) as the per-core reference, in wall and in CPU seconds;
3. the service: ``cdpr serve`` with CDPR_DASK_SCHEDULER, the same map as a REST job on 2 workers;
   one worker is SIGKILLed once the job passes 30 % (its nanny restarts it) and the job must still
   succeed with the same map as step 2; the service's RSS is sampled during the job (peak and
   baseline printed).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import signal  # noqa: E402
import socket  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from models.presets import preset  # noqa: E402
from solvers.workspace import (  # noqa: E402
    DaskExecutor,
    cone_set,
    grid_points,
    orientation_map,
)

ROOT = Path(__file__).resolve().parents[1]
DASK = str(Path(sys.executable).with_name("dask"))
TASK_POSES = 262_144  # ~0.3 s of one core per task with the compiled kernel
TOKEN = "bench-token-0123456789"


WORKER_PROFILE = False  # set by --worker-profile
DASK_DEFAULTS = False  # set by --dask-defaults
#: Dask's housekeeping, slowed down (docs/cluster.md): an idle worker then uses ~0.3 % of a core
#: instead of ~4 % (statistical profiler every 10 ms, event-loop tick every 20 ms, system
#: monitor every 0.5 s), which counts against every CPU-second of a map
QUIET_DASK = {
    "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s",
    "DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL": "5s",
}


def _env() -> dict[str, str]:
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }
    if not WORKER_PROFILE:
        env["DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED"] = "False"
    if not DASK_DEFAULTS:
        env |= QUIET_DASK
    return env


def _warm() -> None:
    import solvers.workspace

    solvers.workspace.warmup()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()


@contextlib.contextmanager
def scheduler() -> Iterator[str]:
    port = _free_port()
    proc = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield f"tcp://127.0.0.1:{port}"
    finally:
        _stop([proc])


@contextlib.contextmanager
def workers(address: str, n: int) -> Iterator[Any]:
    """``n`` ``dask worker`` processes (each a nanny + a one-thread worker); a client on them."""
    from distributed import Client

    procs = [
        subprocess.Popen(
            [
                DASK,
                "worker",
                address,
                "--nthreads",
                "1",
                "--nworkers",
                "1",
                "--no-dashboard",
                "--memory-limit",
                "0",
            ],
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for _ in range(n)
    ]
    try:
        with Client(address, set_as_default=False, timeout=60) as client:
            client.wait_for_workers(n, timeout=120)
            client.run(_warm)  # the imports and the compiled kernel, as a running service has
            yield client
            with contextlib.suppress(Exception):
                client.retire_workers(close_workers=True)
    finally:
        _stop(procs)


def the_map(poses: float, rings: int) -> tuple[Any, Any, Any]:
    """(robot, grid spec, tilt set) of about ``poses`` poses: ROMP grid × a tilt cone."""
    robot = preset("romp")
    tilts = cone_set(0.45, rings=rings, azimuths=11)
    n = max(1, int(poses) // tilts.size)
    side = max(1, round(n ** (1 / 3)))
    spec = grid_points(robot, (side, side, max(1, n // side**2)), inset=0.1)
    return robot, spec, tilts


def _same(a: Any, b: Any) -> bool:
    return (
        np.array_equal(a.wmap.margin, b.wmap.margin, equal_nan=True)
        and np.array_equal(a.wmap.feasible, b.wmap.feasible)
        and np.array_equal(a.max_tilt, b.max_tilt, equal_nan=True)
    )


def check_identical(address: str, poses: float, rings: int) -> None:
    robot, spec, tilts = the_map(poses, rings)
    serial = orientation_map(robot, spec, tilts, "max_tilt", executor="serial")
    with workers(address, 2) as client:
        dask = orientation_map(
            robot, spec, tilts, "max_tilt", executor=DaskExecutor(client=client, task_poses=2048)
        )
    n = spec.n * tilts.size
    print(
        f"[identical] {n} poses ({spec.n} points × {tilts.size} orientations): serial == "
        f"2 Dask workers bit for bit: {_same(serial, dask)}"
    )


def serial_rate(poses: float, rings: int, sample: float) -> tuple[float, float]:
    """(poses per wall second, poses per CPU second) of one process (this one) on ~``sample``
    poses spread over the whole map (every k-th point): the per-core reference, measured next
    to each cluster run (the host is shared)."""
    robot, spec, tilts = the_map(poses, rings)
    stride = max(1, spec.n * tilts.size // int(sample))
    part = spec.points[::stride]
    t0, c0 = time.perf_counter(), time.process_time()
    orientation_map(robot, part, tilts, "max_tilt", executor="serial")
    n = len(part) * tilts.size
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def _worker_cpu(client: Any) -> float:
    """CPU seconds used so far by all worker processes."""
    return float(sum(client.run(time.process_time).values()))


def scaling(address: str, poses: float, rings: int, task_poses: int, sample: float) -> Any:
    robot, spec, tilts = the_map(poses, rings)
    n = spec.n * tilts.size
    print(
        f"[scaling] ROMP grid {spec.shape} = {spec.n} points × {tilts.size} orientations "
        f"(tilt ≤ 0.45 rad) = {n:.3g} poses, {task_poses} poses per task; Dask profiler "
        f"{'on' if WORKER_PROFILE else 'off'}, housekeeping "
        f"{'default' if DASK_DEFAULTS else 'slowed (tick 1 s, monitor 5 s)'}"
    )
    rate, ref, per_cpu, cores = {}, {}, {}, {}
    result = None
    for k in (1, 2):
        ref[k] = serial_rate(poses, rings, sample)
        with workers(address, k) as client:
            load0, cpu0 = os.getloadavg()[0], _worker_cpu(client)
            t0 = time.perf_counter()
            result = orientation_map(
                robot,
                spec,
                tilts,
                "max_tilt",
                executor=DaskExecutor(client=client, task_poses=task_poses),
            )
            dt = time.perf_counter() - t0
            cpu = _worker_cpu(client) - cpu0
        rate[k], per_cpu[k], cores[k] = n / dt, n / cpu, cpu / dt
        print(
            f"  {k} worker{'s' if k > 1 else ' '}: {dt:7.1f} s  {rate[k]:9.4g} poses/s  "
            f"{rate[k] / k:9.4g} poses/s per worker; the workers got {cores[k]:.2f} cores "
            f"({per_cpu[k]:.4g} poses per CPU-s); serial next to it {ref[k][0]:.4g} poses/s, "
            f"{ref[k][1]:.4g} per CPU-s; load average {load0:.1f} -> {os.getloadavg()[0]:.1f}"
        )
    print(
        f"  scaling 2 / 1 workers: {rate[2] / rate[1]:.2f} × wall-clock throughput (ideal 2 × "
        f"on this 2-core host; bounded by the cores the workers got: {cores[1]:.2f} -> "
        f"{cores[2]:.2f}, ratio {cores[2] / cores[1]:.2f}); per CPU-second a worker does "
        f"{per_cpu[1] / ref[1][1]:.2f} × (1 worker) and {per_cpu[2] / ref[2][1]:.2f} × "
        f"(2 workers) the serial work"
    )
    assert result is not None
    print(
        f"  max tilt reached at {np.isfinite(result.max_tilt).mean():.1%} of the points, "
        f"the whole cone at {result.wmap.feasible_fraction:.1%}; "
        f"{result.wmap.lp_fallbacks} LP fallbacks"
    )
    return result


def _rss_kib(pid: int) -> tuple[int, int]:
    """(VmRSS, VmHWM) of a process [KiB]."""
    fields = dict(
        line.split(":", 1)
        for line in Path(f"/proc/{pid}/status").read_text().splitlines()
        if ":" in line
    )
    return int(fields["VmRSS"].split()[0]), int(fields["VmHWM"].split()[0])


def service_run(
    address: str, poses: float, rings: int, reference: Any, tmp: Path, task_poses: int
) -> None:
    import httpx

    robot, spec, tilts = the_map(poses, rings)
    port = _free_port()
    env = _env() | {
        "CDPR_DASK_SCHEDULER": address,
        "CDPR_TOKEN": TOKEN,
        "CDPR_MAX_GRID_POINTS": str(10**7),
        "CDPR_MAX_JOB_POSES": str(10**10),
        "CDPR_DB_PATH": str(tmp / "bench.sqlite3"),
        "CDPR_LOG_LEVEL": "warning",
        "CDPR_DASK_TASK_POSES": str(task_poses),
    }
    server = subprocess.Popen(
        [sys.executable, "-m", "service.cli.commands", "serve", "--port", str(port)],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    auth = {"Authorization": f"Bearer {TOKEN}"}
    try:
        with (
            workers(address, 2) as client,
            httpx.Client(base_url=f"http://127.0.0.1:{port}/api/v1", timeout=60) as http,
        ):
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                with contextlib.suppress(httpx.HTTPError):
                    if http.get("/ready").status_code == 200:
                        break
                time.sleep(0.3)
            base_rss = _rss_kib(server.pid)[0]
            box = spec.box
            body = {
                "region": {
                    "kind": "grid",
                    "shape": list(spec.shape),
                    "box": {"min": list(box[0]), "max": list(box[1])},
                },
                "kind": "max_tilt",
                "half_angle": 0.45,
                "rings": rings,
                "azimuths": 11,
            }
            t0 = time.perf_counter()
            job = http.post(
                "/robots/romp/workspace/orientation/jobs", json=body, headers=auth
            ).json()
            peak, killed = base_rss, None
            pids = client.run(os.getpid)
            while True:
                info = http.get(f"/jobs/{job['id']}").json()
                peak = max(peak, _rss_kib(server.pid)[0])
                if killed is None and info["progress"] > 0.3:
                    killed = sorted(pids.values())[0]
                    os.kill(killed, signal.SIGKILL)
                    print(
                        f"[service] SIGKILLed worker pid {killed} at "
                        f"{info['progress']:.0%} of the job"
                    )
                if info["state"] in ("succeeded", "failed", "cancelled"):
                    break
                time.sleep(0.25)
            dt = time.perf_counter() - t0
            print(
                f"[service] job {info['state']} in {dt:.1f} s "
                f"({spec.n * tilts.size / dt:.4g} poses/s incl. the lost worker), error: "
                f"{info['error']}"
            )
            if info["state"] == "succeeded":
                res = http.get(f"/jobs/{job['id']}/result").json()["result"]
                max_tilt = np.array([np.nan if t is None else t for t in res["max_tilt"]])
                same = (
                    np.array_equal(max_tilt, reference.max_tilt, equal_nan=True)
                    and res["feasible"] == reference.wmap.feasible.tolist()
                )
                print(
                    f"[service] result ({info['result_bytes'] / 1e6:.2f} MB stored) == the "
                    f"map of the scaling run: {same}"
                )
            hwm = _rss_kib(server.pid)[1]
            print(
                f"[service] RSS: {base_rss / 1024:.0f} MiB before the job, peak sampled "
                f"{peak / 1024:.0f} MiB during it (high-water mark {hwm / 1024:.0f} MiB); "
                f"{spec.n} points × {tilts.size} orientations"
            )
    finally:
        _stop([server])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=float, default=1e7, help="poses of the scaling map")
    ap.add_argument("--check-poses", type=float, default=2e4, help="poses of the identity check")
    ap.add_argument("--rings", type=int, default=9, help="tilt rings (× 11 azimuths + 1)")
    ap.add_argument("--no-service", action="store_true", help="skip the REST / SIGKILL part")
    ap.add_argument("--task-poses", type=int, default=TASK_POSES, help="poses per Dask task")
    ap.add_argument(
        "--serial-poses", type=float, default=3e5, help="poses of the serial per-core reference"
    )
    ap.add_argument(
        "--worker-profile",
        action="store_true",
        help="leave Dask's statistical profiler on in the workers",
    )
    ap.add_argument(
        "--dask-defaults",
        action="store_true",
        help="Dask's default event-loop tick and system-monitor intervals",
    )
    args = ap.parse_args()
    global WORKER_PROFILE, DASK_DEFAULTS
    WORKER_PROFILE, DASK_DEFAULTS = args.worker_profile, args.dask_defaults
    import tempfile

    print(
        f"host: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (other work "
        f"shares the cores); workers: dask worker --nthreads 1 (nanny)"
    )
    with scheduler() as address, tempfile.TemporaryDirectory() as tmp:
        check_identical(address, args.check_poses, args.rings)
        reference = scaling(address, args.poses, args.rings, args.task_poses, args.serial_poses)
        if not args.no_service:
            service_run(address, args.poses, args.rings, reference, Path(tmp), args.task_poses)
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
