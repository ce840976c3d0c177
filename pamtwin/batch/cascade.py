"""The batch's closed-loop members in C: readout, sensor noise, compiled cascade and command, one call a period.

Per control period the batch's Python loop would, per member, read the
twin (:meth:`Member.readout`), run its driver
(:class:`~pamtwin.run.drivers.ClosedLoopDriver`: the sensors, the noise,
the cascade's C step through ctypes), build its :class:`Command`, update
its error peak and write the saturated command into the member's row.
:class:`MemberCascades` does all of that for every member it holds in one
call of ``pam_batch_period`` (:mod:`pamtwin.twin.native`'s
``pam_kernel.c``), from the batch's state arrays: no Python object per
member and period.

Which members: a closed-loop member whose driver runs the compiled cascade
(``ClosedLoopDriver.native``: ``controller.runtime: native``, or its
default where the C step is exact, as in a single run) whose sinks are its
error peak and at most an :class:`AngleTrace` (no log, no collector: a
sweep's points, benchmarks); the C writes a traced member's angle of every
period and its pressures of the last.  Every
other member (open loop, the PID cascade, the Python cascade, a member
with sinks) keeps the Python path; both kinds share one batch.

Why the same bits as the driver in Python: the C reads the values the
Python reads (the joint's ``qpos``/``qvel``, each pressure sensor as
:meth:`~pamtwin.twin.core.Twin.sensor_pressures_pa` reads it: its lag
state, the valve-end node or the muscle's pressure by the kernel's own
``pressure`` law, plus its offset) and repeats the driver's operations in
order (noise added, the encoder's rounding, the saturation and the valve's
play of :meth:`Member.command`), built without fused multiply-adds as the
kernel is.  The noise is the member's own generator's: a block of
:data:`BLOCK` periods of standard normals drawn at once
(``Generator.standard_normal(n)`` gives the same numbers as ``n`` calls of
``standard_normal()``) in the order the driver draws them.  The cascade's
step is the driver's own library and state (its :class:`NativeCascade`),
called through its ``pam_cascade_period``.  ``tests/test_batch.py`` pins
the readout to the Python one and the members to single runs.
"""
from __future__ import annotations

import ctypes
from typing import Sequence

import mujoco.batch
import numpy as np

from pamtwin.run.drivers import ClosedLoopDriver
from pamtwin.twin import native

__all__ = ["BLOCK", "AngleTrace", "MemberCascades", "runs_in_c"]

#: Control periods of sensor noise drawn at once per member.
BLOCK = 1024


class AngleTrace:
    """A sink that keeps a run's times (s), angle references and angles (rad) per control period, and its
    last sample's angle and muscle pressures (``last``: ``angle_rad``, ``p1_pa``, ``p2_pa``), as lists.

    What a sweep's point needs (:mod:`pamtwin.campaigns.worker`).  In Python it takes the samples; a
    member in C (:class:`MemberCascades`) fills it at the end of its run from the C period's record,
    with no sample built: the same values (``t = k dt``, the driver's reference, the true angle, the
    readout's pressures).
    """

    def __init__(self):
        self.t: list[float] = []
        self.ref: list[float] = []
        self.angle: list[float] = []
        self.last: dict = {}

    def write(self, smp: dict) -> None:
        self.t.append(smp["t_s"])
        self.ref.append(smp["angle_ref_rad"])
        self.angle.append(smp["angle_rad"])
        self.last = smp

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        pass


def runs_in_c(m) -> bool:
    """Whether member ``m`` of a batch may run its period in C (see the module): its sinks are its error
    peak and at most an :class:`AngleTrace`."""
    d = m.driver
    return (type(d) is ClosedLoopDriver and d.native is not None and m.n_muscles == 2
            and d.native.ctrl.torque_loop.loop_break is None
            and all(s is m.peak or type(s) is AngleTrace for s in m.sinks)
            and sum(type(s) is AngleTrace for s in m.sinks) <= 1)


class MemberCascades:
    """The C period of ``members`` (rows of ``batch``): see the module.

    ``control=False`` only reads (:meth:`read`): the joint state and the sensors, for the tests and an
    observation of the whole batch.
    """

    def __init__(self, batch: mujoco.batch.Batch, members: Sequence, control: bool = True):
        lib = native.library()
        self.members = list(members)
        self.run = lib.pam_batch_period
        n = len(self.members)
        self.records = (native.MemberRecord * max(n, 1))()
        h = self.handle = native.BatchHandle()
        h.members = ctypes.addressof(self.records)
        h.control = int(control)
        self._arrays = {}
        for field, name, stride in (("qpos", "qpos", "sq"), ("qvel", "qvel", "sv"), ("act", "act", "sa"),
                                    ("ctrl", "ctrl", "sc"), ("alen", "actuator_length", "sl")):
            a = self._arrays[field] = batch.bind(name)
            if a.dtype != np.float64 or a.strides[1] != 8 or a.strides[0] % 8:
                raise RuntimeError(f"the batch's {name} is not rows of float64")
            setattr(h, field, a.ctypes.data)
            setattr(h, stride, a.strides[0] // 8)
        self._noise: list[np.ndarray | None] = [None] * n
        #: whether a member's sensors read a muscle's pressure from its length (``actuator_length``, current
        #: after MuJoCo's position stage); not with a sensor lag, an elastic attachment or the valve-end node
        self.needs_lengths = False
        self._traces: list = []      # per member: (its AngleTrace, the angles' buffer the C writes) or None
        for j, m in enumerate(self.members):
            r = self.records[j]
            r.m, r.row = m.model._address, m.index
            ph = m.physics
            r.at_valve = int(ph.sensor_at_valve)
            r.any_offset = int(ph.any_sensor_offset)
            for i, o in enumerate(ph.sensor_offset):
                r.offset[i] = o
            r.umax, r.play_width = m._umax, m._play_width
            at_valve = (m.driver.sensor_at_valve if control else ph.sensor_at_valve)
            if not (ph.sensor_lag or ph.elastic or (at_valve and all(ph.two_node))):
                self.needs_lengths = True
            tr = [s for s in m.sinks if type(s) is AngleTrace] if control else []
            self._traces.append((tr[0], np.zeros(m.n_steps)) if tr else None)
            if tr:
                r.trace = self._traces[-1][1].ctypes.data
                if not ph.elastic:
                    self.needs_lengths = True     # the pressures of its last sample
            d = m.driver if control else None
            if d is not None:
                r.at_valve = int(d.sensor_at_valve)
                nc = d.native
                r.cascade = ctypes.cast(nc.run, ctypes.c_void_p).value
                r.call, r.io = ctypes.addressof(nc.call), ctypes.addressof(nc.io)
                r.ref, r.n_ref = nc.ref.ctypes.data, len(nc.ref)
                r.angle_std, r.p_std, r.quantum = d.angle_std, d.p_std, d.quantum
                r.nnoise = (1 if d.angle_std else 0) + (2 if d.p_std else 0)
        self._active = np.arange(n, dtype=np.int32)
        self.set_active(range(n))
        self.time_s = 0.0        # wall time in the C periods
        self.member_periods = 0

    def set_active(self, positions) -> None:
        """The members (positions in :attr:`members`) of the coming periods."""
        self._active = np.ascontiguousarray(np.fromiter(positions, dtype=np.int32))
        self.handle.active = self._active.ctypes.data
        self.handle.nactive = len(self._active)

    def reset(self) -> None:
        """Take each member's held commands, valve play and error peak (after its driver's reset)."""
        for r, m in zip(self.records, self.members):
            for i in range(m.n_muscles):
                r.last_u[i], r.play[i] = m._last_u[i], m._play[i]
            r.peak = m.peak.max_abs_rad if m.peak is not None else 0.0
        self.handle.k0 = -BLOCK

    def _draw(self, k: int) -> None:
        for j, (r, m) in enumerate(zip(self.records, self.members)):
            if r.nnoise:
                z = m.driver.rng.standard_normal(BLOCK * r.nnoise)
                self._noise[j] = z           # kept alive: the C reads it
                r.noise = z.ctypes.data
        self.handle.k0 = k

    def period(self, k: int, t: float) -> None:
        """Control period ``k`` (``t = k dt``) of the active members: their commands are in the batch's ``ctrl``.

        Raises as the member's driver would where its cascade fails."""
        h = self.handle
        if k - h.k0 >= BLOCK:
            self._draw(k)
        h.k, h.t = k, t
        bad = self.run(ctypes.byref(h))
        if bad:
            if bad < 0:
                raise RuntimeError("the native kernel has no physics registered for a batch member's model")
            for j in self._active.tolist():
                rc = self.records[j].status
                if rc:
                    self.members[j].driver.native.check(rc)
        self.member_periods += h.nactive

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The active members' joint angles (rad), velocities (rad/s) and sensed pressures (Pa, (n, muscles))
        at the current state (the noise-free readout the controllers see)."""
        h = self.handle
        control, h.control = h.control, 0
        try:
            if self.run(ctypes.byref(h)) < 0:
                raise RuntimeError("the native kernel has no physics registered for a batch member's model")
        finally:
            h.control = control
        rs = [self.records[j] for j in self._active.tolist()]
        nm = max((self.members[j].n_muscles for j in self._active.tolist()), default=0)
        return (np.array([r.angle for r in rs]), np.array([r.velocity for r in rs]),
                np.array([list(r.sensed[:nm]) for r in rs]).reshape(len(rs), nm))

    def finish(self) -> None:
        """Give each member back its held commands, valve play and error peak, and its driver the
        controller's step count and time (the C periods' time, shared evenly)."""
        per = self.time_s / self.member_periods if self.member_periods else 0.0
        for j, (r, m) in enumerate(zip(self.records, self.members)):
            n = m.n_muscles
            m._last_u, m._play = list(r.last_u[:n]), list(r.play[:n])
            if m.peak is not None:
                m.peak.max_abs_rad = r.peak
            d = m.driver
            if isinstance(d, ClosedLoopDriver):
                d.ctrl_steps = m.step_count
                d.ctrl_time_s = per * m.step_count
            traced = self._traces[j] if j < len(self._traces) else None
            if traced is not None and m.step_count:
                tr, angles = traced
                n, dt = m.step_count, m.control_dt_s
                tr.t = [k * dt for k in range(n)]
                tr.ref = d.ref_list[:n]
                tr.angle = angles[:n].tolist()
                tr.last = {"angle_rad": tr.angle[-1], "p1_pa": r.pressure[0], "p2_pa": r.pressure[1]}
