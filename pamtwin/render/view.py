"""Drawing the testbed: :class:`ArmView` (one off-screen renderer, muscles coloured by pressure, ghost arms)
and :class:`Caption` (text lines on top of a frame)."""
from __future__ import annotations

import os
from typing import Sequence

import mujoco
import numpy as np

from pamtwin.extras import require
from pamtwin.render.backend import GLUnavailable, RenderError, process_backend
from pamtwin.units import pa_abs_to_bar_gauge, rad_to_deg

require("PIL", "video", "render")   # Pillow draws the captions: the 'video' extra
from PIL import Image, ImageDraw, ImageFont  # noqa: E402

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



class Caption:
    """Text lines on a darkened band at the top of a frame (Pillow's bundled font)."""

    def __init__(self, width: int, height: int, widest: str, n_lines: int):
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



def values_line(label: str, t: float, angle: float, ref: float | None, p: Sequence[float], atm: float) -> str:
    ref_txt = f"ref {rad_to_deg(ref):+7.2f}" if ref is not None else "ref    n/a"
    return (f"{label}t {t:6.3f} s  angle {rad_to_deg(angle):+7.2f}  {ref_txt} deg  "
            f"p1 {pa_abs_to_bar_gauge(p[0], atm):5.2f}  p2 {pa_abs_to_bar_gauge(p[1], atm):5.2f} bar g")


WHITE = (255, 255, 255)
GREY = (200, 205, 210)
ORANGE = (255, 170, 70)
