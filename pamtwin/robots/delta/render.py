"""Videos and stills of a Delta scenario (``pamtwin render delta-pick-place -o delta.mp4``), off-screen.

The Delta twin runs its scenario through the one loop; a sink draws it at
the frame times (as :mod:`pamtwin.render` does for the testbed: frame ``k``
is the first control instant ``t_j >= start + k / fps``) with the six
muscles coloured and widened by pressure (the testbed's colour map), a
translucent green sphere at the plate's reference and a caption (time,
plate error, axis 1's pressures).  A Delta run *log* (one with
``/pam/plate``) is drawn at exactly the frame times: the joint angles and
pressures of ``/pam/axis/*`` interpolated linearly, the robot assembled at
those angles.  The GL backend is chosen as for the testbed: this process's
if it is EGL or OSMesa, else a child process (``python -m
pamtwin.robots.delta.render``) with the first backend that renders.
"""
from __future__ import annotations

import sys
import time

import mujoco
import numpy as np

from pamtwin.robots.delta.params import muscle_names
from pamtwin.robots.delta.run import delta_log_sinks
from pamtwin.robots.delta.scenario import load_delta_scenario
from pamtwin.robots.delta.twin import DeltaTwin
from pamtwin.render import backend
from pamtwin.render.backend import GLUnavailable, RenderError
from pamtwin.render.jobs import RenderJob, RenderResult, frame_times, job_child_main, render_with_backend
from pamtwin.render.video import FrameOutput
from pamtwin.run.loop import run_loop
from pamtwin.render.view import HIGH_RGBA, LOW_RGBA, MID_RGBA, REF_GHOST_RGBA, WIDTH_SCALE, Caption

WHITE, GREY = (255, 255, 255), (200, 200, 200)


class DeltaView:
    """One off-screen renderer of the Delta model, reused frame after frame."""

    def __init__(self, model, width: int, height: int, camera: str, atm: float, full_scale_pa: float,
                 caption: bool = True, muscles=None):
        ow, oh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > ow or height > oh:
            raise RenderError(f"--size = {width}x{height}: larger than the model's off-screen buffer {ow}x{oh}")
        cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        if camera not in cams:
            raise RenderError(f"--camera = {camera!r}: the model has no such camera; cameras: {', '.join(cams)}")
        if backend.process_backend() == "none":
            raise GLUnavailable("mujoco found no usable GL backend in this process")
        try:
            self.r = mujoco.Renderer(model, height, width)
        except Exception as exc:  # EGL/OSMesa report failures as several exception types
            raise GLUnavailable(f"cannot create an off-screen context ({type(exc).__name__})") from None
        self.r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.model, self.camera, self.atm, self.full = model, camera, atm, max(full_scale_pa, 1.0)
        self.buf = np.empty((height, width, 3), dtype=np.uint8)
        self.tendons = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, n) for n in (muscles or muscle_names())]
        self.width0 = [float(model.tendon_width[i]) for i in self.tendons]
        self.caption = Caption(width, height, "t = 10.000 s  plate error 100.00 mm  axis 1: 6.00 / 6.00 bar", 2) \
            if caption else None
        self.ghost = np.asarray(REF_GHOST_RGBA, dtype=np.float32)

    def close(self) -> None:
        try:
            self.r.close()
        except Exception:
            pass

    def draw(self, data, pressures_pa, ref_world=None, lines=(), ghost=None) -> np.ndarray:
        """A frame of ``data``; ``ghost`` (another MjData of the model) is drawn over it, translucent."""
        self.r.update_scene(data, camera=self.camera)
        sc = self.r.scene
        if ghost is not None:       # the second log's robot: its moving bodies only, as a green ghost
            n0 = sc.ngeom
            mujoco.mjv_addGeoms(self.model, ghost, mujoco.MjvOption(), mujoco.MjvPerturb(),
                                int(mujoco.mjtCatBit.mjCAT_DYNAMIC), sc)
            for i in range(n0, sc.ngeom):
                sc.geoms[i].rgba[:] = self.ghost
                sc.geoms[i].objtype = int(mujoco.mjtObj.mjOBJ_UNKNOWN)   # not restyled as a muscle below
        style = {}
        for k, tid in enumerate(self.tendons):
            x = min(max((pressures_pa[k] - self.atm) / self.full, 0.0), 1.0)
            rgba = LOW_RGBA + (MID_RGBA - LOW_RGBA) * (2 * x) if x < 0.5 else MID_RGBA + (HIGH_RGBA - MID_RGBA) * (2 * x - 1)
            style[tid] = (rgba, self.width0[k] * (WIDTH_SCALE[0] + (WIDTH_SCALE[1] - WIDTH_SCALE[0]) * x))
        for i in range(sc.ngeom):
            g = sc.geoms[i]
            if g.objtype == int(mujoco.mjtObj.mjOBJ_TENDON) and g.objid in style:
                rgba, w = style[g.objid]
                g.rgba[:] = rgba
                g.size[0] = g.size[1] = w
        if ref_world is not None and sc.ngeom < sc.maxgeom:
            g = sc.geoms[sc.ngeom]
            mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_SPHERE), np.array([0.012, 0, 0]),
                                np.asarray(ref_world, float), np.eye(3).ravel(), self.ghost)
            g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)
            sc.ngeom += 1
        self.r.render(out=self.buf)
        if self.caption is not None and lines:
            self.caption.draw(self.buf, lines)
        return self.buf


class DeltaFrames:
    """A sink of the one loop: draws the Delta twin at the first control instant of each frame time."""

    def __init__(self, twin: DeltaTwin, driver, view: DeltaView, frames: FrameOutput, take, head: str):
        self.twin, self.driver, self.view, self.frames, self.head = twin, driver, view, frames, head
        self.take = [int(j) for j in take]
        self.k = self.fi = 0
        self.draw_s = self.encode_s = 0.0

    def write(self, smp: dict) -> None:
        k = self.k
        self.k += 1
        while self.fi < len(self.take) and k >= self.take[self.fi]:
            t0 = time.perf_counter()
            tw = self.twin
            ref = getattr(self.driver, "last", None)
            x = tw.plate_m()
            err = 0.0 if ref is None else 1e3 * float(np.linalg.norm(x - np.asarray(ref.plate_m)))
            p = [smp[f"p{i}_pa"] for i in range(1, 7)]
            atm = self.view.atm
            lines = ((self.head, GREY), (f"t = {smp['t_s']:.3f} s  plate error {err:.2f} mm  axis 1: "
                                         f"{(p[0] - atm) / 1e5:.2f} / {(p[1] - atm) / 1e5:.2f} bar", WHITE))
            world = None if ref is None else np.asarray(ref.plate_m) + tw.base_pos
            self.frames.write(self.view.draw(tw.data, p, world, lines))
            self.draw_s += time.perf_counter() - t0
            self.fi += 1

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        self.encode_s = self.frames.close(status == "complete")


def _read_delta_log(path, twin):
    from pamtwin.config import to_plain
    from pamtwin.robots.delta.log import read_delta
    from pamtwin.log.reader import read_log
    log = read_log(path)
    d = read_delta(log)
    if d is None:
        raise RenderError(f"{path}: no /pam/plate topic (not a Delta run log)")
    logged = (log.json_meta("params") or {}).get("delta")
    if logged is not None and logged != to_plain(twin.setup.delta):
        raise RenderError(f"{path}: its Delta parameters differ from models/delta/params/ideal.yaml's; drawing a "
                          f"Delta of other dimensions from its log is not built")
    return log, d


def run_delta_log_job(job: RenderJob, gl: str) -> RenderResult:
    """Render a Delta run log in this process (its GL backend must work); with ``job.compare`` the first
    log solid and the second as a translucent ghost over it, on the times both cover."""
    wall0 = time.perf_counter()
    twin = DeltaTwin()
    view = None
    try:
        log, d = _read_delta_log(job.compare[0] if job.compare else job.source, twin)
        other = _read_delta_log(job.compare[1], twin) if job.compare else None
        t = d.plate["t_s"]
        if other is not None:
            tb = other[1].plate["t_s"]
            t = t[(t >= tb[0] - 1e-12) & (t <= tb[-1] + 1e-12)]
            if len(t) < 1:
                raise RenderError(f"--compare: {job.compare[0]} and {job.compare[1]} share no time")
        t0 = job.start if job.start is not None else float(t[0])
        t1 = job.end if job.end is not None else float(t[-1])
        times = np.array([job.frame]) if job.frame is not None else frame_times(t0, t1, job.fps)
        if len(times) == 0 or times[0] < t[0] - 1e-9 or times[-1] > t[-1] + 1e-9:
            raise RenderError(f"frame times {t0:g}..{t1:g} s: must lie in the log's {t[0]:g}..{t[-1]:g} s")
        axes = list(d.axes.values())
        th = np.stack([np.interp(times, ax["t_s"], ax["angle_rad"]) for ax in axes], 1)
        pres = np.stack([np.interp(times, ax["t_s"], ax[f]) for ax in axes for f in ("pa_pa", "pb_pa")], 1)
        ref = np.stack([np.interp(times, t, d.plate[f]) for f in ("x_ref_m", "y_ref_m", "z_ref_m")], 1)
        err = 1e3 * np.linalg.norm(np.stack([np.interp(times, t, d.plate[f]) for f in ("x_m", "y_m", "z_m")], 1)
                                   - ref, axis=1)
        payload = np.interp(times, t, d.plate["payload_kg"])
        p = twin.setup.params
        atm = p.gas.atmospheric_pa
        view = DeltaView(twin.model, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm, job.caption)
        frames = FrameOutput(job.out, job.width, job.height, job.fps, still=job.frame is not None)
        m, dat = twin.model, twin.data
        ghost, th_b = None, None
        if other is not None:
            ghost = mujoco.MjData(m)
            th_b = np.stack([np.interp(times, ax["t_s"], ax["angle_rad"]) for ax in other[1].axes.values()], 1)
        draw_s, ok = 0.0, False
        try:
            for i, tf in enumerate(times):
                t_draw = time.perf_counter()
                twin.set_payload(float(payload[i]))
                dat.qpos[:] = twin.assembled_qpos(th[i])
                mujoco.mj_kinematics(m, dat)
                mujoco.mj_comPos(m, dat)
                mujoco.mj_tendon(m, dat)
                if ghost is not None:
                    ghost.qpos[:] = twin.assembled_qpos(th_b[i])
                    mujoco.mj_kinematics(m, ghost)
                    mujoco.mj_comPos(m, ghost)
                    mujoco.mj_tendon(m, ghost)
                head = (f"{log.path.name}  (Delta {log.source or 'log'})" if other is None else
                        f"{log.path.name} (solid) vs {other[0].path.name} (ghost)")
                lines = ((head, GREY),
                         (f"t = {tf:.3f} s  plate error {err[i]:.2f} mm  axis 1: {(pres[i, 0] - atm) / 1e5:.2f} / "
                          f"{(pres[i, 1] - atm) / 1e5:.2f} bar", WHITE))
                frames.write(view.draw(dat, pres[i], ref[i] + twin.base_pos, lines, ghost))
                draw_s += time.perf_counter() - t_draw
            ok = True
        finally:
            encode_s = frames.close(ok)
    finally:
        if view is not None:
            view.close()
        twin.close()
    return RenderResult(job.out, frames.n, job.width, job.height, job.fps, gl, time.perf_counter() - wall0,
                        draw_s=draw_s, encode_s=encode_s, first_t_s=float(times[0]), last_t_s=float(times[-1]))


def run_delta_job(job: RenderJob, gl: str) -> RenderResult:
    """Render a Delta scenario or a Delta run log in this process (its GL backend must work)."""
    if job.compare or str(job.source).lower().endswith(".mcap"):
        return run_delta_log_job(job, gl)
    wall0 = time.perf_counter()
    from pamtwin.run.session import session
    sc = load_delta_scenario(job.source, job.sets, duration_s=job.duration)
    s = session(sc, job.params)
    twin, driver, n = s.twin, s.driver, s.n_steps
    view = None
    try:
        dt = twin.control_dt_s
        t0 = job.start if job.start is not None else 0.0
        t1 = job.end if job.end is not None else n * dt
        times = np.array([job.frame]) if job.frame is not None else frame_times(t0, t1, job.fps)
        if len(times) == 0 or times[-1] > (n - 1) * dt + 1e-9 or times[0] < 0:
            raise RenderError(f"frame times {t0:g}..{t1:g} s: must lie in the run's 0..{(n - 1) * dt:g} s")
        take = np.ceil(times / dt - 1e-6).astype(np.int64)
        p = twin.setup.params
        atm = p.gas.atmospheric_pa
        view = DeltaView(twin.model, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm, job.caption)
        frames = FrameOutput(job.out, job.width, job.height, job.fps, still=job.frame is not None)
        sinks: list = []
        if job.log_out:
            sinks += delta_log_sinks(job.log_out, sc, twin.setup, twin, driver)
        grab = DeltaFrames(twin, driver, view, frames, take, f"{sc.name}  (Delta twin, {sc.controller.type})")
        sinks.append(grab)
        t_loop = time.perf_counter()
        run_loop(twin, driver, n if job.log_out else int(take[-1]) + 1, sinks)
        sim_s = time.perf_counter() - t_loop - grab.draw_s
    finally:
        if view is not None:
            view.close()
        s.close()
    return RenderResult(job.out, frames.n, job.width, job.height, job.fps, gl, time.perf_counter() - wall0,
                        draw_s=grab.draw_s, sim_s=sim_s, encode_s=grab.encode_s, first_t_s=float(take[0] * dt),
                        last_t_s=float(take[-1] * dt))


def render_delta(job: RenderJob) -> RenderResult:
    """Carry out a Delta render job with a working GL backend, here or in a child process."""
    return render_with_backend(job, run_delta_job, "pamtwin.robots.delta.render", "Delta render")


def main(argv=None) -> int:
    """The render child: ``python -m pamtwin.robots.delta.render JOB_JSON``; prints its result as JSON."""
    return job_child_main(run_delta_job, argv)


if __name__ == "__main__":
    sys.exit(main())
