"""Render jobs: what to render (:class:`RenderJob`), the result, and the job runner.

A scenario is rendered while it runs: :class:`FrameGrabber` is a sink of
the one run loop (:func:`pamtwin.run.loop.run_loop`).  A recorded log is
re-rendered at the frame times (interpolated).  :func:`render` picks the
GL backend (here or in a child process); see :mod:`pamtwin.render`.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import re
import signal
import sys
import time
from typing import Any, Sequence

import mujoco
import numpy as np

from pamtwin.errors import PamtwinError, SimulationDiverged
from pamtwin.log import read_log, resample
from pamtwin.outputs import check_log_output, check_output
from pamtwin.progress import Progress
from pamtwin.render import backend
from pamtwin.render.backend import GLUnavailable, RenderError
from pamtwin.render.video import STILL_SUFFIXES, VIDEO_SUFFIXES, FrameOutput, check_encoder
from pamtwin.render.view import COMPARE_GHOST_RGBA, GREY, ORANGE, WHITE, ArmView, values_line
from pamtwin.run.loop import LogSink, Sink, catch_signals, exit_status, loop_steps
from pamtwin.run.scenario import load_scenario, resolved
from pamtwin.run.session import session
from pamtwin.twin.core import DEFAULT_MODEL
from pamtwin.twin.posed import PosedModel

FPS_RANGE = (1.0, 240.0)
MIN_SIZE = 16


@dataclasses.dataclass
class RenderJob:
    """One render request (JSON-serialisable, so that a child process can run it).

    ``source`` is a bundled scenario name, a scenario YAML or a run log
    (``.mcap``); ``compare`` is a pair of logs (then ``source`` is None).
    ``frame`` set: write a PNG still of that time instead of a video.
    """
    out: str
    source: str | None = None
    compare: tuple[str, str] | None = None
    fps: float = 30.0
    width: int = 1280
    height: int = 720
    camera: str = "front"
    start: float | None = None
    end: float | None = None
    frame: float | None = None
    sets: tuple[str, ...] = ()
    duration: float | None = None
    params: str | None = None
    log_out: str | None = None
    progress: bool | None = None
    caption: bool = True

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, text: str) -> "RenderJob":
        d = json.loads(text)
        if d.get("compare") is not None:
            d["compare"] = tuple(d["compare"])
        d["sets"] = tuple(d.get("sets") or ())
        return cls(**d)


@dataclasses.dataclass
class RenderResult:
    path: str
    frames: int
    width: int
    height: int
    fps: float
    backend: str
    wall_s: float
    draw_s: float = 0.0      # scene update + GL render + read-back + caption
    sim_s: float = 0.0       # twin stepping (scenario renders)
    encode_s: float = 0.0    # time blocked writing to ffmpeg, and its finish
    first_t_s: float = 0.0
    last_t_s: float = 0.0

    @property
    def ms_per_frame(self) -> float:
        return 1e3 * self.wall_s / max(self.frames, 1)

    def line(self) -> str:
        what = "still" if self.path.lower().endswith(STILL_SUFFIXES) else "video"
        return (f"render: {self.frames} frame(s) {self.width}x{self.height}"
                + (f" at {self.fps:g} fps" if what == "video" else "")
                + f", t = {self.first_t_s:.3f}..{self.last_t_s:.3f} s, in {self.wall_s:.2f} s "
                f"({self.ms_per_frame:.1f} ms/frame: draw {1e3 * self.draw_s / max(self.frames, 1):.1f}, "
                f"sim {1e3 * self.sim_s / max(self.frames, 1):.1f}, encode {1e3 * self.encode_s / max(self.frames, 1):.1f}; "
                f"MUJOCO_GL={self.backend}) -> {self.path}")


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> ``(1280, 720)``."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise RenderError(f"--size = {text!r}: must be WIDTHxHEIGHT in pixels, e.g. 1280x720")
    return int(m.group(1)), int(m.group(2))


def frame_times(start: float, end: float, fps: float) -> np.ndarray:
    """Nominal frame times ``start + k / fps`` for every ``k >= 0`` with that time ``< end``."""
    n = max(0, int(math.ceil((end - start) * fps - 1e-6)))
    return start + np.arange(n, dtype=float) / fps


def _check_options(job: RenderJob, offsize: tuple[int, int], cameras: Sequence[str]) -> None:
    w, h = job.width, job.height
    ow, oh = offsize
    if w < MIN_SIZE or h < MIN_SIZE:
        raise RenderError(f"--size = {w}x{h}: width and height must be >= {MIN_SIZE} px")
    if w > ow or h > oh:
        raise RenderError(f"--size = {w}x{h}: larger than the model's off-screen buffer {ow}x{oh} "
                          f"(<visual><global offwidth offheight> in the MJCF); use at most {ow}x{oh}")
    if job.frame is None and (w % 2 or h % 2):
        raise RenderError(f"--size = {w}x{h}: width and height must be even for H.264 yuv420p video")
    if not (FPS_RANGE[0] <= job.fps <= FPS_RANGE[1]) or not math.isfinite(job.fps):
        raise RenderError(f"--fps = {job.fps:g}: must be in [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}]")
    if job.camera not in cameras:
        raise RenderError(f"--camera = {job.camera!r}: the model has no such camera; cameras: {', '.join(cameras)}")
    suffix = pathlib.Path(job.out).suffix.lower()
    allowed = STILL_SUFFIXES if job.frame is not None else VIDEO_SUFFIXES
    if suffix not in allowed:
        what = "--frame writes a PNG still" if job.frame is not None else "a video is H.264 MP4"
        raise RenderError(f"-o {job.out}: {what}; the file name must end in {', '.join(allowed)}")
    check_encoder(still=job.frame is not None)
    if (job.source is None) == (job.compare is None):
        raise RenderError("render: give either a SCENARIO or LOG.mcap, or --compare A.mcap B.mcap (not both)")
    if job.compare is not None or _is_log(job.source):
        for name, v in (("--log", job.log_out), ("--duration", job.duration), ("--params", job.params)):
            if v is not None:
                raise RenderError(f"{name}: only for rendering a scenario, not a recorded log")
        if job.sets:
            raise RenderError("--set: only for rendering a scenario, not a recorded log")
    for name, v in (("--start", job.start), ("--end", job.end), ("--frame", job.frame)):
        if v is not None and not math.isfinite(v):
            raise RenderError(f"{name} = {v}: must be a finite time in seconds")
    if job.start is not None and job.end is not None and job.end <= job.start:
        raise RenderError(f"--end = {job.end:g}: must be > --start = {job.start:g}")
    inputs = [job.source if job.source and pathlib.Path(job.source).exists() else None,
              *(job.compare or ()), job.params]
    check_output(job.out, inputs=inputs, flag="-o")
    if job.log_out is not None:
        check_log_output(job.log_out, inputs=[*inputs, job.out], flag="--log")


def _is_log(source: str | None) -> bool:
    return source is not None and pathlib.Path(source).suffix.lower() == ".mcap"


def render(job: RenderJob) -> RenderResult:
    """Carry out ``job`` with a working GL backend, in this process or in a child (see :mod:`pamtwin.render`)."""
    spec = mujoco.MjSpec.from_file(str(DEFAULT_MODEL))
    cams = [c.name for c in spec.cameras]
    _check_options(job, (spec.visual.global_.offwidth, spec.visual.global_.offheight), cams)
    order = backend.backend_order()
    tried: dict[str, str] = {}
    here = backend.process_backend()
    if here in order:
        try:
            return run_job(job, gl=here)
        except GLUnavailable as exc:
            tried[here] = str(exc)
    elif os.environ.get(backend.CHILD_ENV):
        raise GLUnavailable(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} in the render child")
    for b in order:
        if b in tried:
            continue
        ok, why = backend.probe_backend(b)
        if not ok:
            tried[b] = why
            continue
        return _run_child(job, b)
    raise backend.no_backend_error(tried)



def _run_child(job: RenderJob, gl: str) -> RenderResult:
    """``job`` in a render child with ``MUJOCO_GL=gl``; its result, or its error raised here."""
    if job.progress is None:
        job = dataclasses.replace(job, progress=sys.stderr.isatty())
    out, signum = backend.run_child(job.to_json(), gl)
    if signum:   # this process was interrupted: the child was told, and has stopped
        # what the child left (the log finalized or not, none at all) is for the caller to read back
        # (pamtwin.cli.signals.log_outcome), not to be assumed here
        raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")
    if "result" in out:
        return RenderResult(**out["result"])
    kind, msg = out.get("kind", "error"), out.get("error", f"render child (MUJOCO_GL={gl}) failed without a report")
    if kind == "diverged":
        exc = SimulationDiverged.__new__(SimulationDiverged)
        Exception.__init__(exc, msg)
        exc.t_s = out.get("t_s", math.nan)
        raise exc
    if kind == "interrupted":
        raise KeyboardInterrupt(msg)
    if kind == "gl":
        raise backend.no_backend_error({gl: msg})
    raise RenderError(msg)


def child_main(argv: Sequence[str]) -> int:
    """The render child (``python -m pamtwin.render JOB_JSON RESULT_PATH``): runs the job, writes its report."""
    job_text, res_path = argv[0], argv[1]

    def report(d: dict) -> None:
        pathlib.Path(res_path).write_text(json.dumps(d))

    def term(signum, frame):   # SIGTERM (from the parent) stops the child as Ctrl-C does
        raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")
    signal.signal(signal.SIGTERM, term)
    backend.watch_parent()
    try:
        res = run_job(RenderJob.from_json(job_text), gl=backend.process_backend())
        report({"result": dataclasses.asdict(res)})
        return 0
    except GLUnavailable as exc:
        report({"kind": "gl", "error": str(exc)})
        return 3
    except SimulationDiverged as exc:
        report({"kind": "diverged", "error": str(exc), "t_s": exc.t_s})
        return 1
    except PamtwinError as exc:
        report({"kind": "error", "error": str(exc)})
        return 2
    except KeyboardInterrupt as exc:
        report({"kind": "interrupted", "error": str(exc) or "interrupted by signal 2 (SIGINT)"})
        return 130
    except Exception as exc:  # noqa: BLE001 - a fault of the child: one line to the parent, not a traceback
        report({"kind": "error", "error": f"render child failed: {type(exc).__name__}: {exc}".splitlines()[0]})
        return 1



def run_job(job: RenderJob, gl: str | None = None) -> RenderResult:
    """Carry out ``job`` in this process (its GL backend must work: see :func:`render`)."""
    gl = gl or backend.process_backend()
    if job.compare is not None:
        return _render_logs(job, job.compare[0], job.compare[1], gl)
    if _is_log(job.source):
        return _render_logs(job, job.source, None, gl)
    return _render_scenario(job, gl)


def _times_for(job: RenderJob, t0: float, t1: float, what: str) -> np.ndarray:
    """Frame times in ``[t0, t1)`` per the job's --start/--end/--frame."""
    if job.frame is not None:
        if not (t0 - 1e-9 <= job.frame < t1):
            raise RenderError(f"--frame = {job.frame:g}: must be in [{t0:g}, {t1:g}) s, the span of {what}")
        return np.array([float(job.frame)])
    start = t0 if job.start is None else job.start
    end = t1 if job.end is None else job.end
    if not (t0 - 1e-9 <= start < t1):
        raise RenderError(f"--start = {start:g}: must be in [{t0:g}, {t1:g}) s, the span of {what}")
    if end > t1 + 1e-9:
        raise RenderError(f"--end = {end:g}: must be <= {t1:g} s, the end of {what}")
    times = frame_times(start, min(end, t1), job.fps)
    if not len(times):
        raise RenderError(f"--start/--end: [{start:g}, {end:g}) s holds no frame at {job.fps:g} fps")
    return times


class FrameGrabber:
    """A sink of the run loop: draws the twin at the first control instant ``t_j >= t_k`` of each frame time.

    ``take`` holds the control step ``j`` of each frame.  ``busy_s`` is the
    wall time spent drawing and handing frames to ``frames`` (the rest of
    the loop is simulation).
    """

    def __init__(self, twin, view: ArmView, frames: FrameOutput, take: Sequence[int], head: str,
                 atmospheric_pa: float, show_ref: bool, bar: Progress):
        self.twin, self.view, self.frames, self.bar = twin, view, frames, bar
        self.take = [int(j) for j in take]
        self.head, self.atm, self.show_ref = head, atmospheric_pa, show_ref
        self.k = 0      # the control step of the next sample
        self.fi = 0     # the next frame
        self.next_take = self.take[0] if self.take else math.inf
        self.draw_s = self.busy_s = self.encode_s = 0.0

    def write(self, smp: dict) -> None:
        k = self.k
        self.k = k + 1
        nf = len(self.take)
        while self.fi < nf and k >= self.next_take:
            t_draw = time.perf_counter()
            ps = (smp["p1_pa"], smp["p2_pa"])
            ref = smp["angle_ref_rad"]
            lines = ((self.head, GREY), (values_line("", smp["t_s"], smp["angle_rad"], ref if self.show_ref else None,
                                                     ps, self.atm), WHITE))
            rgb = self.view.draw(self.twin.data, ps, ref, (), lines)
            t_enc = time.perf_counter()
            self.draw_s += t_enc - t_draw
            self.frames.write(rgb)
            self.fi += 1
            self.next_take = self.take[self.fi] if self.fi < nf else math.inf
            self.bar.update(self.fi, f"{self.fi}/{nf} frames")
            self.busy_s += time.perf_counter() - t_draw

    def close(self, status: str, reason: str, t_end_s: float) -> None:
        self.encode_s = _close_frames(self.frames, status == "complete")


def _close_frames(frames: FrameOutput, ok: bool) -> float:
    """``frames.close(ok)``; a video dropped before its first frame (an early interrupt) without the encoder's
    warning on stderr ("No frames have been written"): it is not written, and the command's one line says so."""
    if ok or frames.n:
        return frames.close(ok)
    import logging
    quiet = logging.getLogger("imageio_ffmpeg")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        return frames.close(ok)
    finally:
        quiet.setLevel(level)


def _render_scenario(job: RenderJob, gl: str) -> RenderResult:
    # Signals are caught from the start: one that comes while the job is set up (a busy machine makes
    # that last) is only recorded, and stops the job before the log is made, or, once the log exists,
    # between two control periods with the log finalized; never halfway through the log's creation.
    with catch_signals() as caught:
        return _render_scenario_caught(job, gl, caught)


def _render_scenario_caught(job: RenderJob, gl: str, caught) -> RenderResult:
    wall0 = time.perf_counter()
    sc = load_scenario(job.source, job.sets, duration_s=job.duration)
    with session(sc, job.params) as s:
        return _render_session(job, gl, caught, sc, s, wall0)


def _render_session(job: RenderJob, gl: str, caught, sc, s, wall0: float) -> RenderResult:
    twin, driver, n, p = s.twin, s.driver, s.n_steps, s.params
    dt = p.sim.control_dt_s
    times = _times_for(job, 0.0, n * dt, f"scenario {sc.name} (duration_s; --duration changes it)")
    # frame k is taken at the first control instant t_j = j dt >= t_k
    take = np.ceil(times / dt - 1e-6).astype(np.int64)
    if take[-1] > n - 1:  # only for --frame in the last control period
        raise RenderError(f"--frame = {times[-1]:g}: the last simulated instant is {(n - 1) * dt:g} s")
    n_run = n if job.log_out else int(take[-1]) + 1
    atm = p.gas.atmospheric_pa
    view = None
    try:
        widest = values_line("", 100.0, -1.0, -1.0, [p.valve.supply_pa] * 2, atm)
        view = ArmView(twin.model, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm,
                       caption_lines=2 if job.caption else 0, widest_caption=widest)
        caught.check()               # a signal during the set-up: stop before any output exists
        frames = FrameOutput(job.out, job.width, job.height, job.fps, still=job.frame is not None)
        sinks: list[Sink] = []
        try:
            caught.check()
            if job.log_out:
                sinks.append(LogSink(job.log_out, resolved(sc), p.to_dict()))
            bar = Progress(len(times), f"render {sc.name}", enabled=job.progress)
            grab = FrameGrabber(twin, view, frames, take, f"{sc.name}  (twin, {sc.kind})", atm,
                                sc.kind == "closed-loop", bar)
        except BaseException as exc:
            _close_frames(frames, False)
            for s in sinks:          # the log, if it was made: finalized with why it stopped
                s.close(*exit_status(exc), 0.0)
            raise
        sinks.append(grab)
        t_loop = time.perf_counter()
        with bar:                    # the one loop, under the signals caught above (run_loop's own catch)
            for _ in loop_steps(twin, driver, n_run, sinks, caught=caught):
                pass
        sim_s = time.perf_counter() - t_loop - grab.busy_s
    finally:
        if view is not None:
            view.close()
    return RenderResult(job.out, frames.n, job.width, job.height, job.fps, gl, time.perf_counter() - wall0,
                        draw_s=grab.draw_s, sim_s=sim_s, encode_s=grab.encode_s, first_t_s=float(take[0] * dt),
                        last_t_s=float(take[-1] * dt))


class _LogTrack:
    """A run log resampled at the frame times."""

    def __init__(self, path: str):
        self.log = read_log(path)
        self.name = pathlib.Path(path).name
        s = self.log.signals
        self.t = s["t_s"]
        if len(self.t) > 1 and not np.all(np.diff(self.t) > 0):
            raise RenderError(f"{path}: t_s is not strictly increasing")
        step = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1e-3
        self.t0, self.t1 = float(self.t[0]), float(self.t[-1]) + step
        if "payload_kg" not in s:   # a log without the field (a hand-written loop's): the parameters' payload
            s = dict(s, payload_kg=np.full(len(self.t), _log_params(self.log).arm.payload_kg))
        self.s = s

    def at(self, times: np.ndarray) -> dict[str, np.ndarray]:
        s, t = self.s, self.t
        out = {k: resample(t, s[k], times) for k in ("angle_rad", "angle_ref_rad", "p1_pa", "p2_pa")}
        out["payload_kg"] = resample(t, s["payload_kg"], times, hold=True)
        # a reference is shown only where the log has one (the contract: equal to the angle otherwise)
        out["has_ref"] = resample(t, np.abs(s["angle_ref_rad"] - s["angle_rad"]), times, hold=True) > 1e-12
        return out


def _log_params(log):
    from pamtwin.params import load_params, params_from_dict
    raw = log.json_meta("params")
    return params_from_dict(raw) if raw else load_params()


def _render_logs(job: RenderJob, path_a: str, path_b: str | None, gl: str) -> RenderResult:
    wall0 = time.perf_counter()
    a = _LogTrack(path_a)
    b = _LogTrack(path_b) if path_b else None
    t0, t1 = (a.t0, a.t1) if b is None else (max(a.t0, b.t0), min(a.t1, b.t1))
    if t1 <= t0:
        raise RenderError(f"--compare: the logs do not overlap in time ({a.name} {a.t0:g}..{a.t1:g} s, "
                          f"{b.name} {b.t0:g}..{b.t1:g} s)")
    times = _times_for(job, t0, t1, "the log" if b is None else "the logs' common span")
    p = _log_params(a.log)
    atm = p.gas.atmospheric_pa
    A = a.at(times)
    B = b.at(times) if b is not None else None
    twin = PosedModel(p)              # pose only: the model with the parameters' geometry, no physics
    m, d = twin.model, twin.data
    view = sink = None
    ok = False
    draw_s = 0.0
    try:
        widest = values_line("B ", 100.0, -1.0, -1.0, [p.valve.supply_pa] * 2, atm)
        n_lines = 2 if b is None else 3
        view = ArmView(m, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm,
                       caption_lines=n_lines if job.caption else 0, widest_caption=widest)
        sink = FrameOutput(job.out, job.width, job.height, job.fps, still=job.frame is not None)
        if b is None:
            head = f"{a.name}  ({a.log.source or 'log'})"
        else:
            head = f"A {a.name} ({a.log.source or 'log'}, solid)  vs  B {b.name} ({b.log.source or 'log'}, ghost)"
        bar = Progress(len(times), f"render {a.name}", enabled=job.progress)
        payload = None
        with catch_signals() as caught, bar:
            for i, t in enumerate(times):
                caught.check()
                t_draw = time.perf_counter()
                kg = float(A["payload_kg"][i])
                if kg != payload:
                    twin.set_payload(kg)
                    payload = kg
                d.qpos[0] = A["angle_rad"][i]
                d.qvel[0] = 0.0
                mujoco.mj_fwdPosition(m, d)
                pa = (A["p1_pa"][i], A["p2_pa"][i])
                ref = float(A["angle_ref_rad"][i]) if A["has_ref"][i] else None
                lines = [(head, GREY), (values_line("A " if b else "", t, A["angle_rad"][i], ref, pa, atm), WHITE)]
                ghosts = ()
                if B is not None:
                    pb = (B["p1_pa"][i], B["p2_pa"][i])
                    refb = float(B["angle_ref_rad"][i]) if B["has_ref"][i] else None
                    lines.append((values_line("B ", t, B["angle_rad"][i], refb, pb, atm), ORANGE))
                    ghosts = ((float(B["angle_rad"][i]), float(B["payload_kg"][i]), COMPARE_GHOST_RGBA),)
                rgb = view.draw(d, pa, ref, ghosts, lines)
                draw_s += time.perf_counter() - t_draw
                sink.write(rgb)
                bar.update(i + 1, f"{i + 1}/{len(times)} frames")
        ok = True
    finally:
        enc_s = _close_frames(sink, ok) if sink is not None else 0.0
        if view is not None:
            view.close()
        twin.close()
    return RenderResult(job.out, sink.n, job.width, job.height, job.fps, gl, time.perf_counter() - wall0,
                        draw_s=draw_s, encode_s=enc_s, first_t_s=float(times[0]), last_t_s=float(times[-1]))



# ---- Python conveniences ---------------------------------------------------------
def render_scenario(scenario: str, out: str | pathlib.Path, **options: Any) -> RenderResult:
    """Render a scenario (bundled name or YAML) while it runs; options as :class:`RenderJob` fields."""
    return render(RenderJob(out=str(out), source=str(scenario), **options))


def render_log(log: str | pathlib.Path, out: str | pathlib.Path, compare: str | pathlib.Path | None = None,
               **options: Any) -> RenderResult:
    """Re-render a run log (twin or hardware); with ``compare``, that log as a ghost over this one."""
    if compare is not None:
        return render(RenderJob(out=str(out), compare=(str(log), str(compare)), **options))
    return render(RenderJob(out=str(out), source=str(log), **options))



def render_with_backend(job: RenderJob, run_job, module: str, what: str = "render") -> RenderResult:
    """Carry out ``job`` with ``run_job(job, gl)`` under a working GL backend: this process's if it renders,
    else a child process (``python -m MODULE JOB_JSON``, whose ``main`` is :func:`job_child_main`) with the
    first backend that does (the robots' own renderers; the testbed's has its own, older protocol)."""
    order = backend.backend_order()
    here = backend.process_backend()
    tried: dict[str, str] = {}
    if here in order:
        try:
            return run_job(job, here)
        except GLUnavailable as exc:
            tried[here] = str(exc)
    for b in order:
        if b in tried:
            continue
        ok, why = backend.probe_backend(b)
        if not ok:
            tried[b] = why
            continue
        import subprocess
        res = subprocess.run([sys.executable, "-m", module, job.to_json()], env=backend.backend_env(b),
                             capture_output=True, text=True)
        out = json.loads(res.stdout.strip().splitlines()[-1]) if res.stdout.strip() else {}
        if "result" in out:
            return RenderResult(**out["result"])
        if res.returncode == 130:
            raise KeyboardInterrupt("interrupted")
        raise RenderError(out.get("error") or f"{what} child failed: {res.stderr.strip().splitlines()[-1:]}")
    raise backend.no_backend_error(tried)


def job_child_main(run_job, argv=None) -> int:
    """A render child's ``main``: runs the job of its JSON argument, prints its result (or error) as JSON."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        res = run_job(RenderJob.from_json(argv[0]), backend.process_backend())
        print(json.dumps({"result": dataclasses.asdict(res)}))
        return 0
    except KeyboardInterrupt:
        print(json.dumps({"error": "interrupted"}))
        return 130
    except PamtwinError as exc:
        print(json.dumps({"error": str(exc)}))
        return 2
