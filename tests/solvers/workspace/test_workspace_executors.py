"""Executors give identical maps: serial == process pool == Dask (threads and processes)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from distributed import Client, LocalCluster

from models.presets import preset
from solvers.workspace import (
    DaskExecutor,
    MapStatus,
    ProcessExecutor,
    compute_map,
    grid_points,
)


@pytest.fixture(scope="module")
def case():
    robot = preset("romp")
    spec = grid_points(robot, (12, 12, 8))
    kw = {
        "orientations": np.array([[0, 0, 0], [0.1, 0, 0]]),
        "chunk_size": 256,
        "acceleration_box": (-np.full(6, 0.2), np.full(6, 0.2)),
    }
    return robot, spec, kw, compute_map(robot, spec, executor="serial", **kw)


def _same(a, b):
    np.testing.assert_array_equal(a.margin, b.margin)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    np.testing.assert_array_equal(a.per_orientation_margin, b.per_orientation_margin)
    assert a.status is b.status is MapStatus.COMPLETE


def test_process_pool_equals_serial(case):
    robot, spec, kw, ref = case
    seen: list[float] = []
    got = compute_map(
        robot, spec, executor=ProcessExecutor(max_workers=2), progress=seen.append, **kw
    )
    _same(got, ref)
    assert seen[-1] == 1.0
    assert seen == sorted(seen)


def test_dask_threads_equals_local(case):
    robot, spec, kw, ref = case
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        _same(compute_map(robot, spec, executor=DaskExecutor(client=client), **kw), ref)
        # a scheduler address string selects Dask too
        _same(compute_map(robot, spec, executor=cluster.scheduler_address, **kw), ref)


def test_dask_processes_equals_local_and_cancels(case):
    robot, spec, kw, ref = case
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        _same(compute_map(robot, spec, executor=DaskExecutor(client=client), **kw), ref)
        cancel = threading.Event()

        def stop(fraction: float) -> None:
            if fraction > 0.2:
                cancel.set()

        single = dict(kw, orientations=None)  # points count as evaluated once all K are done
        full = compute_map(robot, spec, executor="serial", **single)
        part = compute_map(
            robot,
            spec,
            executor=DaskExecutor(client=client, window=2),
            progress=stop,
            cancel=cancel,
            **single,
        )
        assert part.status is MapStatus.CANCELLED
        assert 0 < part.evaluated.sum() < spec.n
        ok = part.evaluated
        np.testing.assert_array_equal(part.margin[ok], full.margin[ok])
