"""Videos and stills of a joint-space robot (:mod:`pamtwin.robot.scenario`), drawn from its run log, pose only.

A scenario is first run into a log (``--log`` keeps it); a log is drawn at the frame times from its
per-joint and per-muscle topics (contract v2): the model compiled without its physics, each joint set to its
angle (interpolated linearly), the muscles coloured and widened by pressure as everywhere else, the
payload shown while it is on.  ``--compare A B`` draws B's robot as a translucent ghost over A's.  The GL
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

from pamtwin.robots.delta.render import GREY, WHITE, DeltaView
from pamtwin.log.robot import read_robot
from pamtwin.render.backend import RenderError
from pamtwin.render.jobs import RenderJob, RenderResult, frame_times, job_child_main, render_with_backend
from pamtwin.render.video import FrameOutput

__all__ = ["render_joints", "run_joints_job"]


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


def run_joints_job(job: RenderJob, gl: str) -> RenderResult:
    """Render a joint-space robot's scenario or log(s) in this process (its GL backend must work)."""
    wall0 = time.perf_counter()
    if job.compare is None and not str(job.source).lower().endswith(".mcap"):
        from pamtwin.robot.run import run_joint_scenario
        from pamtwin.robot.scenario import load_joint_scenario
        sc = load_joint_scenario(job.source, job.sets, duration_s=job.duration)
        tmp = None
        out = job.log_out
        if out is None:
            tmp = tempfile.TemporaryDirectory()
            out = str(pathlib.Path(tmp.name) / f"{sc.name}.mcap")
        try:
            t_sim = time.perf_counter()
            run_joint_scenario(sc, out, params=job.params, progress=False)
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
    view = DeltaView(model, job.width, job.height, job.camera, atm, supply - atm, job.caption,
                     muscles=list(spec.muscles))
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
                for d, q in ((data, th[i]), (ghost, None if th_b is None else th_b[i])):
                    if d is None:
                        continue
                    d.qpos[:] = model.qpos0
                    d.qpos[list(ix.qpos_adr)] = q
                    mujoco.mj_kinematics(model, d)
                    mujoco.mj_comPos(model, d)
                    mujoco.mj_camlight(model, d)       # the cameras and lights at this pose
                    mujoco.mj_tendon(model, d)
                lines = ((head, GREY), (f"t = {tf:.3f} s  " + "  ".join(
                    f"{j} {np.degrees(th[i, k]):.2f} deg" for k, j in enumerate(spec.joints)), WHITE))
                frames.write(view.draw(data, pres[i], None, lines, ghost))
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
