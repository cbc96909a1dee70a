"""The kernel's per-robot data (:class:`KernelData`, kept on the DistributionContext) and the
one Python entry to the compiled code: :meth:`KernelData.run` (one pose) and
:meth:`KernelData.run_batch` (many poses). Every kernel invocation of the package goes
through these two methods.

:class:`KernelData` holds the robot record (:func:`solvers.tension.kernel.records.pack_robot`,
built once per context), the output layout, the request buffer reused by every call of one
control loop, and the cached bounds and probe arrays (:meth:`KernelData.bounds`,
:meth:`KernelData.probe`).
"""

from __future__ import annotations

from typing import Any, cast

import numba
import numpy as np
import numpy.typing as npt

from models.drives import torque_per_tension
from models.robot import GRAVITY, Robot
from models.rotation import rotation_vector_to_matrix
from solvers.tension.continuity import DistributionContext
from solvers.tension.kernel import centry, compiled, records
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION, unit_direction
from solvers.tension.verdict import has_fixed_cable

Array = npt.NDArray[np.float64]

FD_STEP = 1e-6  # [m, rad], as models.stiffness._geometric_stiffness_fd
_NO_DIRECTION = object()  # KernelData's last tuple direction before any
_BM = compiled.MODE_BM


def kernel_array(a: Any) -> Array:
    """a as a writable, C-contiguous float64 array (a itself when it already is one).

    numba compiles one specialisation per argument type, and a read-only array (every array
    of a frozen Robot, e.g. ``robot.home_pose``) is another type than a writable one: passing
    one would compile the kernel again (tens of seconds) in the middle of a control loop."""
    if (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.flags.c_contiguous
        and a.flags.writeable
    ):
        return a
    return np.array(a, dtype=np.float64)


def kernel_request(
    pose: Array, wrench: Array | None = None, controller_force: Array | None = None
) -> Array:
    """The request record (``records``): pose (6,), wrench (6,) and controller force (6,)
    [m, rad, N, N·m], absent parts zero (or left off at the end)."""
    parts = [pose]
    if wrench is not None or controller_force is not None:
        parts.append(np.zeros(6) if wrench is None else wrench)
    if controller_force is not None:
        parts.append(controller_force)
    return np.concatenate(parts).astype(np.float64, copy=False)


class KernelData:
    """Per-robot kernel inputs kept on the DistributionContext: the robot record
    (``records.pack_robot``), the output layout, and cached bounds / probe arrays."""

    def __init__(self, robot: Robot, free: tuple[tuple[int, int], npt.NDArray[np.int64]]):
        m = robot.m
        self.m = m
        self.torque = np.array(torque_per_tension(robot), dtype=float)
        # rotations exp([±h e_j]x) of central differences (F_b, left product): a slot of the
        # record; the kernel's model II ∂W/∂X is analytic
        fd_rotations = np.array(
            [
                rotation_vector_to_matrix(s * FD_STEP * np.eye(3)[j])
                for s in (1.0, -1.0)
                for j in range(3)
            ]
        )
        self.robot = records.pack_robot(
            robot.exit_points,
            robot.anchor_points,
            robot.stiffness_coefficients,
            robot.dead_lengths,
            self.torque,
            robot.platform.mass * np.asarray(robot.platform.com, dtype=float),
            robot.pulley_axis,
            robot.pulley_radius,
            fd_rotations,
            float(robot.platform.mass * GRAVITY),
            GRAVITY,
            FD_STEP,
            (int(free[0][0]), int(free[0][1])),
            free[1],
        )
        self.layout = records.output_layout(m)
        self.point = not robot.has_pulleys
        self._dirs: dict[tuple[float, ...], Array] = {}
        self._last_dir: object = _NO_DIRECTION  # the last tuple direction and its probe
        self._last_probe: Array | None = None
        self._bounds: tuple[Array, Array, Array, int] | None = None
        self.default_probe = self.probe(DEFAULT_DIRECTION)
        self._entries = (compiled.cycle_pulleys, compiled.cycle_point)  # by point model
        self._request = np.zeros(records.REQUEST_SIZE)  # reused by every call (one loop)
        self._request6, self.request12 = self._request[:6], self._request[:12]
        # the request's parts as views (``view[...] = x`` is the cheapest copy numpy has)
        self.parts = (self._request[0:6], self._request[6:12], self._request[12:18])
        lay = self.layout
        self.size = lay.size
        #: the result's arrays in the output record: tensions, motor torques, wrench
        self.fields = (
            slice(lay.tensions, lay.tensions + m),
            slice(lay.torques, lay.torques + m),
            slice(lay.wrench, lay.wrench + 6),
        )
        #: the compiled entry points :meth:`run` calls, by point model (None until its first
        #: call, which goes through numba's dispatcher)
        self._direct: list[Any] = [None, None]
        #: (method, model) -> the kernel's plan or None (``kernel.plan.kernel_plan``)
        self.plans: dict[tuple[Any, Any], Any] = {}
        #: the C entry's state of this robot (``kernel.centry``; None when that entry is off):
        #: its kernel cfuncs are set by :meth:`run`'s first call of each point model
        self.c_entry = centry.new_state(self.robot, self._request, self.default_probe, m, self.size)

    def fill_request(self, pose: Any, wrench: Any, controller_force: Any) -> Array | None:
        """The request record pose | wrench | controller force (``records``; absent trailing
        parts left off) in this context's buffer, reused by the next call; None when a part
        is not 6 numbers (the caller's full validation decides)."""
        pose_part, wrench_part, force_part = self.parts
        try:
            if len(pose) != 6:
                return None
            pose_part[...] = pose
            if controller_force is None:
                if wrench is None:
                    return self._request6
                if len(wrench) != 6:
                    return None
                wrench_part[...] = wrench
                return self.request12
            if wrench is None:
                wrench_part[...] = 0.0
            elif len(wrench) == 6:
                wrench_part[...] = wrench
            else:
                return None
            if len(controller_force) != 6:
                return None
            force_part[...] = controller_force
        except (TypeError, ValueError):
            return None
        return self._request

    def probe(self, direction: Any) -> Array:
        """probe_d (2, 6): the probe wrench δw and its unit vector d (``unit_direction``),
        cached for tuple / list directions (raises InvalidInputError for a bad direction)."""
        if direction is self._last_dir:  # a tuple cannot change: its identity is its value
            return self._last_probe  # type: ignore[return-value]
        key = tuple(direction) if isinstance(direction, tuple | list) else None
        if key is not None:
            try:
                hit = self._dirs.get(key)
            except TypeError:  # an unhashable entry: unit_direction names it
                return np.array(unit_direction(direction), dtype=np.float64)
            if hit is None:
                hit = np.array(unit_direction(direction), dtype=np.float64)
                if len(self._dirs) < 64:
                    self._dirs[key] = hit
            if type(direction) is tuple:
                self._last_dir, self._last_probe = direction, hit
            return hit
        return np.array(unit_direction(direction), dtype=np.float64)

    def mode_probe(self, mode: int, direction: Any) -> Array:
        """The probe of a kernel mode: the default one for the barycenter (which has none),
        else :meth:`probe` of ``direction``."""
        return self.default_probe if mode == compiled.MODE_BM else self.probe(direction)

    def bounds(self, lo: Array, hi: Array) -> tuple[Array, int]:
        """(bounds (2, m) = [t_min, t_max], fixed: 1 if a cable has t_min = t_max within the
        verdict band), kept for the last (lo, hi) pair of arrays (the context's own)."""
        cached = self._bounds
        if cached is None or cached[0] is not lo or cached[1] is not hi:
            cached = (lo, hi, np.array([lo, hi], dtype=np.float64), int(has_fixed_cable(lo, hi)))
            self._bounds = cached
        return cached[2], cached[3]

    def run(
        self,
        point_model: bool,
        request: Array,
        mode: int,
        nu: float,
        gravity: int,
        lo: Array,
        hi: Array,
        direction: Any,
        out: Array | None = None,
    ) -> tuple[Array, int, Array]:
        """One kernel cycle into ``out`` (an output record, ``records.output_layout``; None: a
        fresh one): (out, code, probe_d).

        Arguments of fixed types only: request a writable C-contiguous float64 (6,), (12,)
        or (18,) array (this context's buffer from :meth:`fill_request`, or
        :func:`kernel_array`), mode and gravity ints, nu a float, lo and hi (m,) kernel
        arrays (:meth:`bounds`, cached for the last pair), ``direction`` the SOTDA direction
        (:meth:`mode_probe`: raises InvalidInputError for a bad one). The compiled entry point
        of that signature is called directly (numba's dispatcher would find the same one from
        the argument types on every call); the dispatcher makes the first call (compiling or
        loading it)."""
        if mode == _BM:
            probe_d = self.default_probe
        elif direction is self._last_dir:  # a tuple cannot change: its identity is its value
            probe_d = self._last_probe  # type: ignore[assignment]
        else:
            probe_d = self.probe(direction)
        cached = self._bounds
        if cached is None or cached[0] is not lo or cached[1] is not hi:
            self.bounds(lo, hi)
            cached = self._bounds
            assert cached is not None
        bounds, fixed = cached[2], cached[3]
        if out is None:
            out = np.empty(self.size)
        point = point_model or self.point
        direct = self._direct[point]
        if direct is not None:
            return (
                out,
                direct(self.robot, request, bounds, probe_d, mode, nu, gravity, fixed, out),
                probe_d,
            )
        entry = self._entries[point]
        args = (self.robot, request, bounds, probe_d, mode, nu, gravity, fixed, out)
        code = entry(*args)
        found = cast(Any, entry).overloads.get(tuple(numba.typeof(a) for a in args))
        if found is not None:
            self._direct[point] = found.entry_point
            if self.c_entry is not None:  # the same cycle as a C function, for the C entry
                self.c_entry.set_cycle(centry.cycle_address())
        return out, code, probe_d

    def run_batch(
        self,
        poses: Array,
        ws: Array,
        bounds: Array,
        probe_d: Array,
        mode: int,
        nu: float,
        fixed: int,
        point_model: bool,
        parallel: bool = False,
    ) -> tuple[Array, Array]:
        """The kernel over N poses (N, 6) balancing ws (N, 6): (T (N, m), headers
        (N, N_HEADER): each pose's output-record header, ``records.O_*`` slots)."""
        n = poses.shape[0]
        T = np.empty((n, self.m))
        headers = np.empty((n, records.N_HEADER))
        fn = compiled.batch_parallel if parallel else compiled.batch_serial
        fn(
            kernel_array(poses),
            kernel_array(ws),
            self.robot,
            bounds,
            probe_d,
            mode,
            float(nu),
            fixed,
            int(not (point_model or self.point)),
            T,
            headers,
        )
        return T, headers


def kernel_data(ctx: DistributionContext) -> KernelData | None:
    """The context's KernelData (built on first use), None unless dof 6 and redundancy 2."""
    kd = ctx.kernel_data
    if kd is None:
        fp = ctx.free_pair() if ctx.robot.dof == 6 else None
        if fp is None:
            return None
        kd = KernelData(ctx.robot, fp)
        ctx.kernel_data = kd
    assert isinstance(kd, KernelData)
    return kd


__all__ = ["FD_STEP", "KernelData", "kernel_array", "kernel_data", "kernel_request"]
