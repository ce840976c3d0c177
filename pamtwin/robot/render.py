"""Videos and stills of any robot of the package but the testbed, drawn from its run log, pose only.

A scenario is first run into a log (``--log`` keeps it) by its robot's stage
(:func:`pamtwin.robot.run.run_robot_scenario`); a log is drawn at the
frame times from its per-joint and per-muscle topics (contract v2): the model compiled without its physics,
each joint set to its angle (interpolated linearly), or the whole pose from the joint angles where the
robot's code says how (its ``log_view``: the Delta's closed chains, its plate reference marked and its
plate error in the caption), the muscles coloured and widened by pressure as everywhere else, the payload
shown while it is on.  ``--compare A B`` draws B's robot as a translucent ghost over A's.  The GL
backend is chosen as for the testbed: this process's if it renders, else a child process
(``python -m pamtwin.robot.render``) with the first backend that does.
"""
from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import tempfile
import time

import mujoco
import numpy as np

from pamtwin.log.robot import read_robot
from pamtwin.render import backend
from pamtwin.render.backend import GLUnavailable, RenderError
from pamtwin.render.jobs import RenderJob, RenderResult, frame_times, job_child_main, render_with_backend
from pamtwin.render.video import FrameOutput
from pamtwin.render.view import HIGH_RGBA, LOW_RGBA, MID_RGBA, REF_GHOST_RGBA, WIDTH_SCALE, Caption

__all__ = ["RobotView", "render_joints", "run_joints_job"]

WHITE, GREY = (255, 255, 255), (200, 200, 200)


class RobotView:
    """One off-screen renderer of a robot's model, reused frame after frame: the muscles (the tendons of
    ``muscles``) coloured and widened by pressure, an optional marker (a reference) and a ghost."""

    def __init__(self, model, width: int, height: int, camera: str, atm: float, full_scale_pa: float,
                 muscles, caption: bool = True):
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
        self.tendons = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, n) for n in muscles]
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


def _robot_of_log(log):
    from pamtwin.robot import load_robot
    raw = log.metadata.get("pamtwin", {}).get("robot")
    name = json.loads(raw)["name"] if raw else None
    if name is None:
        raise RenderError(f"{log.path}: no robot description in its metadata (not a robot's run log)")
    return load_robot(name)


def _posed(path):
    from pamtwin.log.reader import read_log
    log = read_log(path)
    rl = read_robot(log)
    if rl is None:
        raise RenderError(f"{path}: no /pam/joint topics (a log of the contract's version 2 is needed)")
    return log, rl


def _own_view(spec, model, log, times):
    """The robot's own poses, marker and caption (its code's ``log_view``), or None: joints set, qpos0 else."""
    from pamtwin.robot.driver import own_stage
    own = own_stage(spec, "log_view")
    return own(model, log, times) if own is not None else None


def run_joints_job(job: RenderJob, gl: str) -> RenderResult:
    """Render a joint-space robot's scenario or log(s) in this process (its GL backend must work)."""
    wall0 = time.perf_counter()
    if job.compare is None and not str(job.source).lower().endswith(".mcap"):
        tmp = None
        out = job.log_out
        if out is None:
            tmp = tempfile.TemporaryDirectory()
            out = str(pathlib.Path(tmp.name) / f"{pathlib.Path(str(job.source)).stem}.mcap")
        try:
            t_sim = time.perf_counter()
            from pamtwin.robot.run import load_robot_scenario, run_robot_scenario
            run_robot_scenario(load_robot_scenario(job.source, job.sets, job.duration), out, params=job.params,
                               progress=False)
            sim_s = time.perf_counter() - t_sim
            res = run_joints_job(dataclasses.replace(job, source=out, log_out=None), gl)
        finally:
            if tmp is not None:
                tmp.cleanup()
        return dataclasses.replace(res, sim_s=sim_s, wall_s=time.perf_counter() - wall0)
    log, rl = _posed(job.compare[0] if job.compare else job.source)
    other = _posed(job.compare[1]) if job.compare else None
    spec = _robot_of_log(log)
    setup_p = log.json_meta("params") or {}
    atm = float(setup_p.get("gas", {}).get("atmospheric_pa", 101325.0))
    supply = float(setup_p.get("valve", {}).get("supply_pa", atm + 6e5))
    t = rl.joints[next(iter(spec.joints))]["t_s"]
    lo, hi = float(t[0]), float(t[-1])
    if other is not None:
        tb = other[1].joints[next(iter(spec.joints))]["t_s"]
        lo, hi = max(lo, float(tb[0])), min(hi, float(tb[-1]))
    t0 = job.start if job.start is not None else lo
    t1 = job.end if job.end is not None else hi
    times = np.array([job.frame]) if job.frame is not None else frame_times(t0, t1, job.fps)
    if len(times) == 0 or times[0] < lo - 1e-9 or times[-1] > hi + 1e-9:
        raise RenderError(f"frame times {t0:g}..{t1:g} s: must lie in the log's {lo:g}..{hi:g} s")
    model = mujoco.MjModel.from_xml_path(str(spec.scene_path))     # pose only: no physics attached
    ix = spec.indices(model)
    data = mujoco.MjData(model)
    ghost = mujoco.MjData(model) if other is not None else None

    def angles(r):
        return np.stack([np.interp(times, r.joints[j]["t_s"], r.joints[j]["q_rad"]) for j in spec.joints], 1)
    th = angles(rl)
    th_b = angles(other[1]) if other is not None else None
    pres = np.stack([np.interp(times, rl.muscles[m]["t_s"], rl.muscles[m]["p_pa"]) for m in spec.muscles], 1)
    payload = np.interp(times, log.signals["t_s"], log.signals["payload_kg"]) if "payload_kg" in log.signals else \
        np.zeros(len(times))
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == ix.payload_body]
    rgba0 = {g: model.geom_rgba[g].copy() for g in geoms}
    extra = _own_view(spec, model, log, times)
    others = _own_view(spec, model, other[0], times) if other is not None and extra is not None else None
    view = RobotView(model, job.width, job.height, job.camera, atm, supply - atm, list(spec.muscles), job.caption)
    frames = FrameOutput(job.out, job.width, job.height, job.fps, still=job.frame is not None)
    draw_s, ok = 0.0, False
    head = (f"{log.path.name}  ({spec.name} {log.source or 'log'})" if other is None else
            f"{log.path.name} (solid) vs {other[0].path.name} (ghost)")
    try:
        try:
            for i, tf in enumerate(times):
                t_draw = time.perf_counter()
                for g in geoms:
                    model.geom_rgba[g] = rgba0[g] if payload[i] > 0 else [*rgba0[g][:3], 0.0]
                for d, q, own in ((data, th[i], extra), (ghost, None if th_b is None else th_b[i], others)):
                    if d is None:
                        continue
                    if own is not None:
                        d.qpos[:] = own.qpos(q)
                    else:
                        d.qpos[:] = model.qpos0
                        d.qpos[list(ix.qpos_adr)] = q
                    mujoco.mj_kinematics(model, d)
                    mujoco.mj_comPos(model, d)
                    mujoco.mj_camlight(model, d)       # the cameras and lights at this pose
                    mujoco.mj_tendon(model, d)
                said = extra.caption(i, pres[i], atm) if extra is not None else "  ".join(
                    f"{j} {np.degrees(th[i, k]):.2f} deg" for k, j in enumerate(spec.joints))
                lines = ((head, GREY), (f"t = {tf:.3f} s  {said}", WHITE))
                frames.write(view.draw(data, pres[i], None if extra is None else extra.marker(i), lines, ghost))
                draw_s += time.perf_counter() - t_draw
            ok = True
        finally:
            encode_s = frames.close(ok)
    finally:
        view.close()
    return RenderResult(job.out, frames.n, job.width, job.height, job.fps, gl, time.perf_counter() - wall0,
                        draw_s=draw_s, encode_s=encode_s, first_t_s=float(times[0]), last_t_s=float(times[-1]))


def render_joints(job: RenderJob) -> RenderResult:
    """Carry out a joint-space robot's render job with a working GL backend, here or in a child process."""
    return render_with_backend(job, run_joints_job, "pamtwin.robot.render", "render")


def main(argv=None) -> int:
    """The render child: ``python -m pamtwin.robot.render JOB_JSON``; prints its result as JSON."""
    return job_child_main(run_joints_job, argv)


if __name__ == "__main__":
    sys.exit(main())
