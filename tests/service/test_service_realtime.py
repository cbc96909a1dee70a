"""Host tuning (service/realtime.py): CPU lists, pinning, the wake-up latency request, GC
freeze,
and their wiring into the settings, the job pool and the lifespan."""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import struct
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from service.app import create_app
from service.jobs.worker import worker_init
from service.realtime import (
    apply_host_tuning,
    freeze_gc,
    hold_dma_latency,
    leave_realtime,
    parse_cpus,
    pin_current_thread,
    rt_bandwidth,
    set_realtime_priority,
    tune_stream_thread,
)
from service.settings import Settings

linux_only = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux affinity")


@pytest.mark.parametrize(
    ("text", "cpus"),
    [
        ("0", {0}),
        ("0-3", {0, 1, 2, 3}),
        ("0,2-3", {0, 2, 3}),
        (" 1 , 5 ", {1, 5}),
        ("2-2", {2}),
    ],
)
def test_parse_cpus(text: str, cpus: set[int]) -> None:
    assert parse_cpus(text) == cpus


@pytest.mark.parametrize("text", ["", "a", "3-1", "-1", "0,,1", "1-x"])
def test_parse_cpus_rejects(text: str) -> None:
    with pytest.raises(ValueError, match="CPU"):
        parse_cpus(text)


def test_settings_name_the_bad_cpu_field() -> None:
    with pytest.raises(ValidationError) as info:
        Settings(stream_cpus="0-x")
    assert info.value.errors()[0]["loc"] == ("stream_cpus",)
    with pytest.raises(ValidationError) as info:
        Settings(cpu_dma_latency_us=-1)
    assert info.value.errors()[0]["loc"] == ("cpu_dma_latency_us",)


@linux_only
def test_job_cpus_default_to_the_cpus_the_stream_does_not_use() -> None:
    allowed = frozenset(os.sched_getaffinity(0))
    first = min(allowed)
    rest = allowed - {first}
    assert Settings(stream_cpus=str(first)).resolved_job_cpus() == (rest or None)
    assert Settings(stream_cpus=str(first), job_cpus=str(first)).resolved_job_cpus() == {first}
    assert Settings().resolved_job_cpus() is None


def test_hold_dma_latency_writes_an_int32_and_holds_until_released(tmp_path: Path) -> None:
    dev = tmp_path / "cpu_dma_latency"
    dev.touch()
    f = hold_dma_latency(7, device=str(dev))
    assert f is not None
    assert not f.closed
    assert struct.unpack("i", dev.read_bytes()) == (7,)
    f.close()
    assert hold_dma_latency(0, device=str(tmp_path / "missing" / "dev")) is None


@linux_only
def test_pinning_a_thread_restricts_it_and_its_children() -> None:
    import threading

    allowed = frozenset(os.sched_getaffinity(0))
    one = frozenset({min(allowed)})
    seen: dict[str, object] = {}

    def body() -> None:
        seen["ok"] = pin_current_thread(one, "test")
        inner = threading.Thread(target=lambda: seen.setdefault("child", os.sched_getaffinity(0)))
        inner.start()
        inner.join()
        seen["self"] = os.sched_getaffinity(0)

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == {"ok": True, "self": one, "child": one}
    assert frozenset(os.sched_getaffinity(0)) == allowed  # the calling thread is untouched
    assert pin_current_thread(frozenset({10_000}), "test") is False  # refused → False, logged


@linux_only
def test_job_workers_pin_themselves_to_the_job_cpus() -> None:
    one = frozenset({max(os.sched_getaffinity(0))})
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(
        1, mp_context=ctx, initializer=worker_init, initargs=(None, None, os.getpid(), 0, one)
    ) as pool:
        assert pool.submit(os.sched_getaffinity, 0).result(timeout=60) == one


@pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="Linux SCHED_IDLE")
def test_job_workers_run_under_sched_idle_when_configured() -> None:
    from service.jobs.scheduler import JobRunner

    assert Settings().job_sched_idle is False
    assert Settings(job_sched_idle=True).job_sched_idle is True
    ctx = mp.get_context("spawn")
    for idle, policy in ((True, os.SCHED_IDLE), (False, os.sched_getscheduler(0))):
        with ProcessPoolExecutor(
            1,
            mp_context=ctx,
            initializer=worker_init,
            initargs=(None, None, os.getpid(), 0, None, idle),
        ) as pool:
            assert pool.submit(os.sched_getscheduler, 0).result(timeout=60) == policy
    runner = JobRunner.from_settings(None, _StubMetrics(), Settings(job_sched_idle=True))  # type: ignore[arg-type]
    assert runner.sched_idle is True


def _in_fifo_thread(body: Callable[[], object]) -> object:
    """Run ``body`` in a thread at SCHED_FIFO 1 (no reset on fork: what ``chrt -f`` gives a
    server and everything it starts); skips the test without CAP_SYS_NICE."""
    import threading

    seen: dict[str, object] = {}

    def run() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        except OSError:
            seen["refused"] = True
            return
        seen["value"] = body()

    t = threading.Thread(target=run)
    t.start()
    t.join()
    if seen.get("refused"):
        pytest.skip("no CAP_SYS_NICE here")
    return seen["value"]


@linux_only
def test_leave_realtime_resets_a_fifo_thread_only() -> None:
    def body() -> tuple[int, bool, int, bool]:
        before = os.sched_getscheduler(0)
        return before, leave_realtime(), os.sched_getscheduler(0), leave_realtime()

    before, changed, after, again = _in_fifo_thread(body)  # type: ignore[misc]
    assert before == os.SCHED_FIFO
    assert changed is True
    assert after == os.SCHED_OTHER
    assert again is False  # ordinary already: nothing to do
    assert leave_realtime() is False  # this (ordinary) thread is left alone


@linux_only
def test_job_workers_leave_an_inherited_realtime_policy() -> None:
    """A server started at SCHED_FIFO (``chrt -f``) hands the policy to the processes it
    spawns; its job workers go back to ordinary scheduling, with their niceness."""
    ctx = mp.get_context("spawn")

    def body() -> tuple[int, int]:
        with ProcessPoolExecutor(
            1, mp_context=ctx, initializer=worker_init, initargs=(None, None, os.getpid(), 3)
        ) as pool:
            policy = pool.submit(os.sched_getscheduler, 0).result(timeout=60)
            nice = pool.submit(os.nice, 0).result(timeout=60)
        return policy, nice

    policy, nice = _in_fifo_thread(body)  # type: ignore[misc]
    assert policy == os.SCHED_OTHER
    assert nice == os.nice(0) + 3


class _StubMetrics:
    """What JobRunner's constructor touches on its metrics (gauges with a function)."""

    class _Gauge:
        def set_function(self, f: object) -> None:
            pass

    jobs_queued = jobs_running = db_bytes = _Gauge()


def test_freeze_gc_moves_objects_to_the_permanent_generation() -> None:
    try:
        assert freeze_gc() > 0
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


def test_apply_host_tuning_without_configuration_changes_nothing() -> None:
    before = sys.getswitchinterval()
    tuning = apply_host_tuning(None, None)
    tune_stream_thread(tuning, None, None)
    assert tuning.as_dict() == {
        "stream_cpus": None,
        "http_cpus": None,
        "job_cpus": None,
        "stream_port": None,
        "cpu_dma_latency_us": None,
        "gil_switch_interval_us": None,
        "stream_rt_priority": None,
        "stream_prewarm_us": None,
        "stream_busy_poll_us": None,
        "kernel_rt_bandwidth": None,
        "gc_frozen_objects": 0,
    }
    assert sys.getswitchinterval() == before
    tuning.release()


@pytest.mark.parametrize(
    ("runtime", "period", "share"),
    [("950000\n", "1000000\n", 0.95), ("-1\n", "1000000\n", None), ("x", "1000000", None)],
)
def test_rt_bandwidth_reads_the_kernels_real_time_budget(
    tmp_path: Path, runtime: str, period: str, share: float | None
) -> None:
    (tmp_path / "sched_rt_runtime_us").write_text(runtime)
    (tmp_path / "sched_rt_period_us").write_text(period)
    assert rt_bandwidth(str(tmp_path)) == share
    assert rt_bandwidth(str(tmp_path / "missing")) is None


def test_switch_interval_is_set_and_recorded() -> None:
    before = sys.getswitchinterval()
    try:
        tuning = apply_host_tuning(None, 250.0)
        assert sys.getswitchinterval() == pytest.approx(250e-6)
        assert tuning.switch_interval_us == 250.0
    finally:
        sys.setswitchinterval(before)


@linux_only
def test_realtime_priority_resets_for_new_threads() -> None:
    """SCHED_FIFO on the stream thread only; threads it starts are SCHED_OTHER again."""
    import threading

    seen: dict[str, object] = {}

    def body() -> None:
        seen["ok"] = set_realtime_priority(10)
        seen["self"] = os.sched_getscheduler(0)
        inner = threading.Thread(target=lambda: seen.setdefault("child", os.sched_getscheduler(0)))
        inner.start()
        inner.join()

    t = threading.Thread(target=body)
    t.start()
    t.join()
    if not seen["ok"]:
        pytest.skip("no CAP_SYS_NICE here")
    assert seen["self"] == os.SCHED_FIFO | os.SCHED_RESET_ON_FORK
    assert seen["child"] == os.SCHED_OTHER


@linux_only
def test_lifespan_applies_and_releases_the_tuning(tmp_path: Path) -> None:
    cpus = ",".join(str(c) for c in sorted(os.sched_getaffinity(0)))
    app = create_app(
        Settings(
            db_path=tmp_path / "db.sqlite3", stream_cpus=cpus, cpu_dma_latency_us=0, gc_freeze=False
        )
    )
    with TestClient(app) as client:
        assert client.get("/api/v1/ready").status_code == 200
        tuning = app.state.cdpr.tuning
        assert tuning.stream_cpus == sorted(os.sched_getaffinity(0))
        # the latency request needs write access to /dev/cpu_dma_latency (root); else None
        can_write = os.access("/dev/cpu_dma_latency", os.W_OK)
        assert (tuning.dma_latency_us == 0) is can_write
    assert tuning.dma_latency_us is None  # released at shutdown


def test_realtime_profile_puts_the_stream_on_its_own_cpu() -> None:
    from service.realtime import realtime_profile

    p = realtime_profile(8000)
    assert p["stream_port"] == 8001
    assert p["stream_rt_priority"] == 50
    assert p["cpu_dma_latency_us"] == 0
    assert p["stream_prewarm_us"] == 300.0
    assert "stream_busy_poll_us" not in p  # it would burn the stream CPU
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(allowed) >= 2:
        assert p["stream_cpus"] == str(allowed[0])
        assert parse_cpus(str(p["http_cpus"])) == set(allowed[1:])
        assert p["job_cpus"] == p["http_cpus"]
    Settings(**p)  # type: ignore[arg-type]  (a valid configuration)


def test_cdpr_serve_realtime_fills_only_what_is_not_set(monkeypatch: pytest.MonkeyPatch) -> None:
    import service.server
    from service.cli.commands import main

    seen: list[Settings] = []
    monkeypatch.setattr(service.server, "serve", lambda s: seen.append(s) or 0)
    monkeypatch.setenv("CDPR_STREAM_RT_PRIORITY", "20")  # the environment wins over the profile
    assert main(["serve", "--port", "9000", "--realtime"]) == 0
    s = seen[-1]
    assert (s.port, s.stream_port, s.stream_rt_priority, s.cpu_dma_latency_us) == (
        9000,
        9001,
        20,
        0,
    )
    assert main(["serve", "--stream-port", "7001", "--realtime"]) == 0
    assert seen[-1].stream_port == 7001  # an explicit flag wins too
    assert main(["serve"]) == 0
    assert seen[-1].stream_port is None  # nothing of the profile without --realtime


@linux_only
def test_the_model_watch_thread_runs_just_below_a_realtime_stream_loop() -> None:
    """Started from a SCHED_FIFO loop thread (priority 5), the watch thread re-reads at
    SCHED_FIFO 4: an ordinary task cannot preempt it while it holds the interpreter's lock;
    started from an ordinary thread, it stays ordinary."""
    import threading

    from service.stream.model_watch import ModelWatch

    def watch_policy() -> tuple[int, int]:
        seen: list[tuple[int, int]] = []
        got = threading.Event()

        def refresh(robot_id: str) -> None:
            seen.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))
            got.set()

        watch = ModelWatch(refresh, 0.001)
        with watch.watching("rowc"):
            assert got.wait(30)
        return seen[0]

    def in_loop_thread() -> tuple[int, int]:
        set_realtime_priority(5)  # as the stream loop's thread: FIFO with reset on fork
        return watch_policy()

    policy, priority = _in_fifo_thread(in_loop_thread)  # type: ignore[misc]
    assert policy & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO
    assert priority == 4
    assert watch_policy() == (os.SCHED_OTHER, 0)
