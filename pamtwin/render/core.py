"""Off-screen rendering: videos (H.264 MP4) and stills (PNG) of twin runs and run logs.

What is drawn
-------------
The MJCF scene (``models/pam_arm.xml``) from one of its named cameras
(``front``, ``side``, ``track``), with

- each muscle (its tendon) coloured from blue (0 bar gauge) through violet
  (half the supply pressure) to red (the supply pressure), and drawn
  wider as its pressure grows (0.7 to 1.8 times the model's tendon width);
- a translucent green ghost of the arm at the reference angle (drawn only
  where the reference differs from the angle; a log without a reference has
  ``angle_ref_rad == angle_rad``);
- the payload only while one is attached (``payload_kg > 0``);
- a caption: time, angle, reference, both pressures in bar gauge;
- with ``--compare A.mcap B.mcap``: log A drawn solid, log B as a
  translucent orange ghost arm, both at the same times, a caption line each.

Frame timing
------------
Frames are taken at the nominal times ``t_k = start + k / fps`` for every
``k >= 0`` with ``t_k < end``; so a run of duration ``D`` gives ``D * fps``
frames.  While a scenario runs (1 kHz control periods ``t_j = j dt``), frame
``k`` is the state of the first control instant with ``t_j >= t_k``
(``t_j = ceil(t_k / dt) dt``): the state at the moment the control-period
clock crosses the frame time, less than one control period (1 ms) after
``t_k``.  The caption prints ``t_j``.  A recorded log (twin or hardware) is
re-rendered at exactly ``t_k``: angle, reference and pressures are linearly
interpolated between samples, the payload is held from the last sample at
or before ``t_k``.

GL backend
----------
Rendering is off-screen through ``mujoco.Renderer`` with ``MUJOCO_GL=egl``
(Mesa's software EGL without a GPU), with ``osmesa`` as fallback; the order
can be changed with ``PAMTWIN_RENDER_BACKENDS=osmesa,egl``.  MuJoCo binds
its GL backend when ``mujoco`` is first imported, and ``import pamtwin``
imports mujoco, so :func:`render` works like this: if this process was
started with ``MUJOCO_GL=egl`` (or ``osmesa``) it renders in process;
otherwise (or if that backend cannot create a context) it probes each
backend in a short subprocess and renders in a child process
(``python -m pamtwin.render``) started with the first backend that works.
If none works the error names the backends tried, why each failed and the
packages to install (``apt-get install libegl1 libgl1 libosmesa6``).  The
lower-level :class:`ArmView` renders in process only and raises
:class:`GLUnavailable` if this process's backend cannot render.

Cost
----
One ``Renderer`` and one frame buffer are reused for the whole video; the
floor reflection is switched off (a second scene pass, nearly invisible at
the floor's 5 % reflectance); shadows stay on.  Frames go to the bundled
ffmpeg of ``imageio-ffmpeg`` (libx264, yuv420p, ``-preset veryfast -crf
20``) through a pipe, so encoding runs in parallel with rendering.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import time
from typing import Any, Sequence

import numpy as np

from pamtwin.errors import PamtwinError, SimulationDiverged
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg

BACKENDS = ("egl", "osmesa")
BACKENDS_ENV = "PAMTWIN_RENDER_BACKENDS"
_CHILD_ENV = "PAMTWIN_RENDER_CHILD"
GL_PACKAGES = "libegl1 libgl1 libosmesa6"
FPS_RANGE = (1.0, 240.0)
MIN_SIZE = 16
VIDEO_SUFFIXES = (".mp4",)
STILL_SUFFIXES = (".png",)

#: Muscle colour (a cool-warm map): blue at 0 bar gauge, violet at half, red at the supply pressure.
LOW_RGBA = np.array([0.15, 0.30, 0.95, 1.0], dtype=np.float32)
MID_RGBA = np.array([0.72, 0.40, 0.80, 1.0], dtype=np.float32)
HIGH_RGBA = np.array([0.85, 0.05, 0.10, 1.0], dtype=np.float32)
#: Muscle width relative to the model's tendon width at 0 bar gauge and at the supply pressure.
WIDTH_SCALE = (0.7, 1.8)
REF_GHOST_RGBA = (0.15, 0.85, 0.30, 0.35)
COMPARE_GHOST_RGBA = (1.0, 0.55, 0.10, 0.45)
_GHOST_GEOMS = ("link",)
#: Ghosts are drawn slightly smaller than the arm: hidden inside it where they coincide, no z-fighting.
_GHOST_SCALE = 0.97


class RenderError(PamtwinError, RuntimeError):
    """A render request that cannot be carried out (bad option, size, camera, output...)."""


class GLUnavailable(RenderError):
    """No OpenGL context can be created with this process's backend."""


# ---- options ---------------------------------------------------------------------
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


def _is_log(source: str | None) -> bool:
    return source is not None and pathlib.Path(source).suffix.lower() == ".mcap"


# ---- GL backend ------------------------------------------------------------------
def process_backend() -> str:
    """The GL backend mujoco bound in this process: 'egl', 'osmesa', 'glfw', ... or 'none'."""
    import mujoco
    cls = getattr(mujoco, "GLContext", None)
    if cls is None:
        cls = getattr(getattr(mujoco, "gl_context", None), "GLContext", None)
    mod = getattr(cls, "__module__", "") or ""
    parts = mod.split(".")
    if len(parts) >= 2 and parts[0] == "mujoco" and parts[1] in ("egl", "osmesa", "glfw", "cgl", "wgl"):
        return parts[1]
    return "none"  # no backend, or the placeholder mujoco installs when the backend's import failed


def backend_order() -> tuple[str, ...]:
    text = os.environ.get(BACKENDS_ENV, "").strip()
    if not text:
        return BACKENDS
    out = tuple(b.strip().lower() for b in text.split(",") if b.strip())
    bad = [b for b in out if b not in BACKENDS]
    if bad or not out:
        raise RenderError(f"{BACKENDS_ENV} = {text!r}: must be a comma list of {', '.join(BACKENDS)}")
    return out


def _backend_env(backend: str) -> dict:
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    env["PYOPENGL_PLATFORM"] = backend
    return env


_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><visual><global offwidth="32" offheight="32"/></visual>'
                                   '<worldbody><geom type="sphere" size="1"/></worldbody></mujoco>')
r = mujoco.Renderer(m, 32, 32)
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r.update_scene(d)
r.render()
r.close()
print("ok")
"""
_probe_cache: dict[str, tuple[bool, str]] = {}


def probe_backend(backend: str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Can a fresh process render with ``MUJOCO_GL=backend``?  ``(ok, reason)``; cached per process."""
    if backend in _probe_cache:
        return _probe_cache[backend]
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE], env=_backend_env(backend), capture_output=True,
                             text=True, timeout=timeout_s)
        ok = res.returncode == 0 and "ok" in res.stdout
        lines = [ln.strip() for ln in res.stderr.splitlines() if ln.strip()]
        reason = "" if ok else (lines[-1] if lines else f"exit status {res.returncode}")
    except subprocess.TimeoutExpired:
        ok, reason = False, f"no answer within {timeout_s:g} s"
    _probe_cache[backend] = (ok, reason)
    return ok, reason


def _no_backend_error(tried: dict[str, str]) -> RenderError:
    what = "; ".join(f"MUJOCO_GL={b}: {why}" for b, why in tried.items())
    return RenderError(f"no OpenGL backend can render off-screen (tried {what}); install Mesa's EGL/OSMesa, e.g. "
                       f"`apt-get install {GL_PACKAGES}`")


def render(job: RenderJob) -> RenderResult:
    """Carry out ``job`` with a working GL backend, in this process or in a child (see the module doc)."""
    import mujoco
    from pamtwin.twin.core import DEFAULT_MODEL
    spec = mujoco.MjSpec.from_file(str(DEFAULT_MODEL))
    cams = [c.name for c in spec.cameras]
    _check_options(job, (spec.visual.global_.offwidth, spec.visual.global_.offheight), cams)
    order = backend_order()
    tried: dict[str, str] = {}
    here = process_backend()
    if here in order:
        try:
            return run_job(job, backend=here)
        except GLUnavailable as exc:
            tried[here] = str(exc)
    elif os.environ.get(_CHILD_ENV):
        raise GLUnavailable(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} in the render child")
    for b in order:
        if b in tried:
            continue
        ok, why = probe_backend(b)
        if not ok:
            tried[b] = why
            continue
        return _run_child(job, b)
    raise _no_backend_error(tried)


def _run_child(job: RenderJob, backend: str) -> RenderResult:
    fd, res_path = tempfile.mkstemp(prefix="pamtwin-render-", suffix=".json")
    os.close(fd)
    try:
        env = _backend_env(backend)
        env[_CHILD_ENV] = "1"
        if job.progress is None:
            job = dataclasses.replace(job, progress=sys.stderr.isatty())
        subprocess.run([sys.executable, "-m", "pamtwin.render", job.to_json(), res_path], env=env, check=False)
        try:
            out = json.loads(pathlib.Path(res_path).read_text() or "{}")
        except ValueError:
            out = {}
    finally:
        try:
            os.unlink(res_path)
        except OSError:
            pass
    if "result" in out:
        return RenderResult(**out["result"])
    kind, msg = out.get("kind", "error"), out.get("error", f"render child (MUJOCO_GL={backend}) failed without a report")
    if kind == "diverged":
        exc = SimulationDiverged.__new__(SimulationDiverged)
        Exception.__init__(exc, msg)
        exc.t_s = out.get("t_s", math.nan)
        raise exc
    if kind == "interrupted":
        raise KeyboardInterrupt(msg)
    if kind == "gl":
        raise _no_backend_error({backend: msg})
    raise RenderError(msg)


def child_main(argv: Sequence[str]) -> int:
    job_text, res_path = argv[0], argv[1]

    def report(d: dict) -> None:
        pathlib.Path(res_path).write_text(json.dumps(d))
    try:
        res = run_job(RenderJob.from_json(job_text), backend=process_backend())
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
        report({"kind": "interrupted", "error": str(exc) or "interrupted"})
        return 130


# ---- drawing ---------------------------------------------------------------------
class Caption:
    """Text lines on a darkened band at the top of a frame (Pillow's bundled font)."""

    def __init__(self, width: int, height: int, widest: str, n_lines: int):
        from PIL import ImageFont
        size = max(8, int(round(height / 30)))
        while True:
            try:
                font = ImageFont.load_default(size=size)
            except TypeError:  # Pillow < 10.1: fixed bitmap font
                font = ImageFont.load_default()
                break
            if size <= 8 or font.getlength(widest) <= width - 12:
                break
            size -= 1
        self.font = font
        self.size = size
        self.line_h = int(size * 1.25) + 1
        self.pad = max(3, size // 3)
        self.band = min(height, n_lines * self.line_h + 2 * self.pad)

    def draw(self, img: np.ndarray, lines: Sequence[tuple[str, tuple[int, int, int]]]) -> None:
        from PIL import Image, ImageDraw
        strip = img[:self.band]
        np.right_shift(strip, 1, out=strip)  # darken the band to half
        pil = Image.fromarray(strip)
        d = ImageDraw.Draw(pil)
        for i, (text, colour) in enumerate(lines):
            d.text((self.pad + 2, self.pad + i * self.line_h), text, fill=colour, font=self.font)
        strip[...] = np.asarray(pil)


class ArmView:
    """One off-screen renderer for a twin model, reused frame after frame.

    ``draw(data, pressures_pa, ref_angle_rad, ghosts, lines)`` returns the
    frame (an internal buffer, overwritten by the next call).
    """

    def __init__(self, model, width: int, height: int, camera: str, atmospheric_pa: float, full_scale_pa: float,
                 caption_lines: int = 2, widest_caption: str = ""):
        import mujoco
        self.mj = mujoco
        self.model = model
        ow, oh = model.vis.global_.offwidth, model.vis.global_.offheight
        if width > ow or height > oh:
            raise RenderError(f"--size = {width}x{height}: larger than the model's off-screen buffer {ow}x{oh} "
                              f"(<visual><global offwidth offheight> in the MJCF); use at most {ow}x{oh}")
        cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        if camera not in cams:
            raise RenderError(f"--camera = {camera!r}: the model has no such camera; cameras: {', '.join(cams)}")
        self.camera = camera
        backend = process_backend()
        if backend == "none":
            raise GLUnavailable(f"mujoco found no usable GL backend in this process "
                                f"(MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r})")
        try:
            self.r = mujoco.Renderer(model, height, width)
        except Exception as exc:  # EGL/OSMesa report failures as several exception types
            text = str(exc).strip().splitlines()
            raise GLUnavailable(f"cannot create an off-screen context ({type(exc).__name__}: "
                                f"{text[0] if text else ''})") from None
        self.width, self.height = width, height
        self.buf = np.empty((height, width, 3), dtype=np.uint8)
        sc = self.r.scene
        sc.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.opt = mujoco.MjvOption()
        self.atm = atmospheric_pa
        self.full = max(full_scale_pa, 1.0)
        self.tendons = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, n) for n in ("muscle_1", "muscle_2")]
        self.tendon_width = [float(model.tendon_width[i]) if i >= 0 else 0.01 for i in self.tendons]
        self.ghost_ids = [g for g in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in _GHOST_GEOMS)
                          if g >= 0]
        self.payload_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "payload")
        self.scratch = mujoco.MjData(model)
        self.caption = Caption(width, height, widest_caption, caption_lines) if caption_lines else None
        self._tendon_obj = int(mujoco.mjtObj.mjOBJ_TENDON)
        self._ghost_rgba = {}

    def close(self) -> None:
        try:
            self.r.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _style_muscles(self, pressures_pa: Sequence[float]) -> None:
        sc = self.r.scene
        style = []
        for k, tid in enumerate(self.tendons):
            p = pressures_pa[k] if k < len(pressures_pa) else self.atm
            x = (p - self.atm) / self.full
            x = 0.0 if not x > 0.0 else (1.0 if x > 1.0 else x)
            w = self.tendon_width[k] * (WIDTH_SCALE[0] + (WIDTH_SCALE[1] - WIDTH_SCALE[0]) * x)
            rgba = LOW_RGBA + (MID_RGBA - LOW_RGBA) * (2 * x) if x < 0.5 else MID_RGBA + (HIGH_RGBA - MID_RGBA) * (2 * x - 1)
            style.append((tid, rgba, w))
        tobj = self._tendon_obj
        for i in range(sc.ngeom):
            g = sc.geoms[i]
            if g.objtype != tobj:
                continue
            for tid, rgba, w in style:
                if g.objid == tid:
                    g.rgba[:] = rgba
                    g.size[0] = w
                    g.size[1] = w
                    break

    def _add_ghost(self, angle_rad: float, payload_kg: float, rgba) -> None:
        mj, m, d, sc = self.mj, self.model, self.scratch, self.r.scene
        d.qpos[0] = angle_rad
        mj.mj_kinematics(m, d)
        key = tuple(rgba)
        col = self._ghost_rgba.get(key)
        if col is None:
            col = self._ghost_rgba[key] = np.asarray(rgba, dtype=np.float32)
        ids = list(self.ghost_ids)
        if payload_kg > 0 and self.payload_geom >= 0:
            ids.append(self.payload_geom)
        for gid in ids:
            if sc.ngeom >= sc.maxgeom:
                return
            g = sc.geoms[sc.ngeom]
            mj.mjv_initGeom(g, int(m.geom_type[gid]), m.geom_size[gid] * _GHOST_SCALE, d.geom_xpos[gid],
                            d.geom_xmat[gid], col)
            g.category = int(mj.mjtCatBit.mjCAT_DECOR)
            sc.ngeom += 1

    def draw(self, data, pressures_pa: Sequence[float], ref_angle_rad: float | None = None,
             ghosts: Sequence[tuple[float, float, tuple]] = (),
             lines: Sequence[tuple[str, tuple[int, int, int]]] = ()) -> np.ndarray:
        self.r.update_scene(data, camera=self.camera, scene_option=self.opt)
        self._style_muscles(pressures_pa)
        if ref_angle_rad is not None and abs(ref_angle_rad - float(data.qpos[0])) > 1e-9:
            self._add_ghost(ref_angle_rad, 0.0, REF_GHOST_RGBA)
        for angle, payload, rgba in ghosts:
            self._add_ghost(angle, payload, rgba)
        self.r.render(out=self.buf)
        if self.caption is not None and lines:
            self.caption.draw(self.buf, lines)
        return self.buf


class _Mp4Writer:
    """H.264 (yuv420p) through imageio-ffmpeg's bundled ffmpeg; written to a temporary name, then renamed."""

    def __init__(self, path: pathlib.Path, width: int, height: int, fps: float):
        try:
            import imageio_ffmpeg
        except ImportError:
            raise RenderError("video output needs the package imageio-ffmpeg (pip install imageio-ffmpeg)") from None
        self.path = path
        self.tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
        self.gen = imageio_ffmpeg.write_frames(str(self.tmp), (width, height), fps=fps, codec="libx264",
                                               pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None,
                                               macro_block_size=1, ffmpeg_log_level="error",
                                               output_params=["-preset", "veryfast", "-crf", "20",
                                                              "-movflags", "+faststart"])
        self.gen.send(None)
        self.seconds = 0.0

    def write(self, rgb: np.ndarray) -> None:
        t0 = time.perf_counter()
        self.gen.send(rgb)
        self.seconds += time.perf_counter() - t0

    def close(self, ok: bool) -> None:
        t0 = time.perf_counter()
        try:
            self.gen.close()
        finally:
            self.seconds += time.perf_counter() - t0
            if ok and self.tmp.exists():
                os.replace(self.tmp, self.path)
            else:
                try:
                    self.tmp.unlink()
                except OSError:
                    pass


class _Sink:
    """Where frames go: an MP4, or one PNG still."""

    def __init__(self, job: RenderJob):
        self.path = pathlib.Path(job.out)
        if not self.path.parent.is_dir():
            raise RenderError(f"-o {job.out}: folder {self.path.parent} does not exist")
        self.still = job.frame is not None
        self.video = None if self.still else _Mp4Writer(self.path, job.width, job.height, job.fps)
        self.n = 0

    def write(self, rgb: np.ndarray) -> None:
        if self.still:
            from PIL import Image
            Image.fromarray(rgb).save(self.path)
        else:
            self.video.write(rgb)
        self.n += 1

    def close(self, ok: bool) -> float:
        if self.video is not None:
            self.video.close(ok)
            return self.video.seconds
        return 0.0


def _values_line(label: str, t: float, angle: float, ref: float | None, p: Sequence[float], atm: float) -> str:
    ref_txt = f"ref {rad_to_deg(ref):+7.2f}" if ref is not None else "ref    n/a"
    return (f"{label}t {t:6.3f} s  angle {rad_to_deg(angle):+7.2f}  {ref_txt} deg  "
            f"p1 {pa_abs_to_bar_gauge(p[0], atm):5.2f}  p2 {pa_abs_to_bar_gauge(p[1], atm):5.2f} bar g")


_WHITE = (255, 255, 255)
_GREY = (200, 205, 210)
_ORANGE = (255, 170, 70)


# ---- jobs ------------------------------------------------------------------------
def _signals_raise():
    """SIGTERM/SIGINT -> ``Interrupted`` while rendering, as ``pamtwin run`` does (if the runner offers it)."""
    import pamtwin.run.loop as runner
    f = getattr(runner, "_signals_raise", None)
    return f() if f is not None else contextlib.nullcontext()


def run_job(job: RenderJob, backend: str | None = None) -> RenderResult:
    """Carry out ``job`` in this process (its GL backend must work: see :func:`render`)."""
    backend = backend or process_backend()
    if job.compare is not None:
        return _render_logs(job, job.compare[0], job.compare[1], backend)
    if _is_log(job.source):
        return _render_logs(job, job.source, None, backend)
    return _render_scenario(job, backend)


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


def _render_scenario(job: RenderJob, backend: str) -> RenderResult:
    from pamtwin.log.runlog import RunLogWriter
    from pamtwin.progress import Progress
    from pamtwin.run.loop import apply_command, control_period, exit_status, prepare, scenario_params
    from pamtwin.run.scenario import load_scenario, resolved
    from pamtwin.twin.core import Twin

    wall0 = time.perf_counter()
    sc = load_scenario(job.source, job.sets, duration_s=job.duration)
    p = scenario_params(sc, job.params)
    dt = p.sim.control_dt_s
    n = int(math.floor(sc.duration_s / dt + 1e-9))
    times = _times_for(job, 0.0, n * dt, f"scenario {sc.name} (duration_s; --duration changes it)")
    # frame k is taken at the first control instant t_j = j dt >= t_k
    take = np.ceil(times / dt - 1e-6).astype(np.int64)
    if take[-1] > n - 1:  # only for --frame in the last control period
        raise RenderError(f"--frame = {times[-1]:g}: the last simulated instant is {(n - 1) * dt:g} s")
    n_run = n if job.log_out else int(take[-1]) + 1
    atm = p.gas.atmospheric_pa
    twin = Twin(p)
    view = sink = writer = None
    ok = False
    status, reason = "complete", ""
    k = 0
    sim_s = draw_s = 0.0
    try:
        widest = _values_line("", 100.0, -1.0, -1.0, [p.valve.supply_pa] * 2, atm)
        view = ArmView(twin.model, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm,
                       caption_lines=2 if job.caption else 0, widest_caption=widest)
        driver = prepare(sc, twin, p)
        sink = _Sink(job)
        writer = RunLogWriter(job.log_out, resolved(sc), p.to_dict()) if job.log_out else None
        head = f"{sc.name}  (twin, {sc.kind})"
        bar = Progress(len(times), f"render {sc.name}", enabled=job.progress)
        fi, nf = 0, len(times)
        next_take = int(take[0])
        with _signals_raise(), bar:
            t_sim = time.perf_counter()
            for k in range(n_run):
                t = k * dt
                smp, cmd = control_period(driver, twin, t, writer)
                while fi < nf and k >= next_take:
                    t_draw = time.perf_counter()
                    sim_s += t_draw - t_sim
                    ps = (smp["p1_pa"], smp["p2_pa"])
                    lines = ((head, _GREY), (_values_line("", t, smp["angle_rad"], smp["angle_ref_rad"]
                                                          if sc.kind == "closed-loop" else None, ps, atm), _WHITE))
                    rgb = view.draw(twin.data, ps, smp["angle_ref_rad"], (), lines)
                    t_enc = time.perf_counter()
                    draw_s += t_enc - t_draw
                    sink.write(rgb)
                    fi += 1
                    next_take = int(take[fi]) if fi < nf else n_run + 1
                    bar.update(fi, f"{fi}/{nf} frames")
                    t_sim = time.perf_counter()
                apply_command(twin, cmd)
            k = n_run
            sim_s += time.perf_counter() - t_sim
        ok = True
    except BaseException as exc:
        status, reason = exit_status(exc)
        raise
    finally:
        enc_s = sink.close(ok) if sink is not None else 0.0
        if writer is not None:
            writer.close(status=status, reason=reason, t_end_s=k * dt)
        if view is not None:
            view.close()
        twin.close()
    return RenderResult(job.out, sink.n, job.width, job.height, job.fps, backend, time.perf_counter() - wall0,
                        draw_s=draw_s, sim_s=sim_s, encode_s=enc_s, first_t_s=float(take[0] * dt),
                        last_t_s=float(take[-1] * dt))


class _LogTrack:
    """A run log resampled at the frame times."""

    def __init__(self, path: str):
        from pamtwin.log.runlog import read_log
        self.log = read_log(path)
        self.name = pathlib.Path(path).name
        s = self.log.signals
        self.t = s["t_s"]
        if len(self.t) > 1 and not np.all(np.diff(self.t) > 0):
            raise RenderError(f"{path}: t_s is not strictly increasing")
        step = float(np.median(np.diff(self.t))) if len(self.t) > 1 else 1e-3
        self.t0, self.t1 = float(self.t[0]), float(self.t[-1]) + step
        self.s = s

    def at(self, times: np.ndarray) -> dict[str, np.ndarray]:
        s, t = self.s, self.t
        out = {k: np.interp(times, t, s[k]) for k in ("angle_rad", "angle_ref_rad", "p1_pa", "p2_pa")}
        idx = np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, len(t) - 1)
        out["payload_kg"] = s["payload_kg"][idx]
        # a reference is shown only where the log has one (the contract: equal to the angle otherwise)
        out["has_ref"] = np.abs(s["angle_ref_rad"] - s["angle_rad"])[idx] > 1e-12
        return out


def _log_params(log):
    from pamtwin.params import load_params, params_from_dict
    raw = log.json_meta("params")
    return params_from_dict(raw) if raw else load_params()


def _render_logs(job: RenderJob, path_a: str, path_b: str | None, backend: str) -> RenderResult:
    from pamtwin.progress import Progress
    from pamtwin.twin.core import Twin
    import mujoco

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
    twin = Twin(p)
    m, d = twin.model, twin.data
    view = sink = None
    ok = False
    draw_s = 0.0
    try:
        widest = _values_line("B ", 100.0, -1.0, -1.0, [p.valve.supply_pa] * 2, atm)
        n_lines = 2 if b is None else 3
        view = ArmView(m, job.width, job.height, job.camera, atm, p.valve.supply_pa - atm,
                       caption_lines=n_lines if job.caption else 0, widest_caption=widest)
        sink = _Sink(job)
        if b is None:
            head = f"{a.name}  ({a.log.source or 'log'})"
        else:
            head = f"A {a.name} ({a.log.source or 'log'}, solid)  vs  B {b.name} ({b.log.source or 'log'}, ghost)"
        bar = Progress(len(times), f"render {a.name}", enabled=job.progress)
        payload = None
        with _signals_raise(), bar:
            for i, t in enumerate(times):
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
                lines = [(head, _GREY), (_values_line("A " if b else "", t, A["angle_rad"][i], ref, pa, atm), _WHITE)]
                ghosts = ()
                if B is not None:
                    pb = (B["p1_pa"][i], B["p2_pa"][i])
                    refb = float(B["angle_ref_rad"][i]) if B["has_ref"][i] else None
                    lines.append((_values_line("B ", t, B["angle_rad"][i], refb, pb, atm), _ORANGE))
                    ghosts = ((float(B["angle_rad"][i]), float(B["payload_kg"][i]), COMPARE_GHOST_RGBA),)
                rgb = view.draw(d, pa, ref, ghosts, lines)
                draw_s += time.perf_counter() - t_draw
                sink.write(rgb)
                bar.update(i + 1, f"{i + 1}/{len(times)} frames")
        ok = True
    finally:
        enc_s = sink.close(ok) if sink is not None else 0.0
        if view is not None:
            view.close()
        twin.close()
    return RenderResult(job.out, sink.n, job.width, job.height, job.fps, backend, time.perf_counter() - wall0,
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

