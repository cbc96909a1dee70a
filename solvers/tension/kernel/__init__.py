"""The compiled hot path of the redundancy-2 polygon methods (barycenter, sotda_corners,
intermediate with the corner form): one gate, one entry to the compiled code, and the readers
of its records.

Modules (each imports only those above it):

    records    the kernel's calling convention: the robot, request and output records'
               named slots
    compiled   the numba kernel: W, partition, polygon clipping, SOTDA corners, verdict
               (``cycle_point`` model I, ``cycle_pulleys`` model II, ``batch_serial`` /
               ``batch_parallel``)
    data       :class:`KernelData` (per-robot record, buffers, bounds / probe caches on the
               context) and the one Python entry to the compiled code (``KernelData.run``,
               ``KernelData.run_batch``)
    plan       the one gate: :func:`kernel_plan` from the one method → mode table
    polygon    a kernel record as a :class:`Distribution` (``kernel_answer``,
               ``KernelDistribution``, rate limiting, details)
    lean       the lean entry of ``distribute`` (``distribute_lean``; the outcome it cannot
               answer goes to the full path, so the kernel runs once per call)
    stream     :class:`StreamSolver`, the stream's per-message solver
    warmup     :func:`warmup`: compile or load every kernel signature

This package file imports nothing, so the reference path (``solvers.tension.dispatch``) can
import its modules and ``stream`` can import the reference path without a cycle.
"""
