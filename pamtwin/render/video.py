"""Where frames go: an H.264 MP4 (through imageio-ffmpeg's bundled ffmpeg) or one PNG still.

Both libraries are the ``video`` extra (:mod:`pamtwin.extras`): without them, importing this module
(and so :mod:`pamtwin.render`) raises :class:`~pamtwin.extras.MissingExtra`, which names it.
"""
from __future__ import annotations

import os
import pathlib
import time

import numpy as np

from pamtwin.extras import check, require
from pamtwin.outputs import atomic_output
from pamtwin.render.backend import RenderError

Image = require("PIL.Image", "video", "render")

VIDEO_SUFFIXES = (".mp4",)
STILL_SUFFIXES = (".png",)


class Mp4Writer:
    """H.264 (yuv420p) through imageio-ffmpeg's bundled ffmpeg; written to a temporary name, then renamed."""

    def __init__(self, path: pathlib.Path, width: int, height: int, fps: float):
        imageio_ffmpeg = require("imageio_ffmpeg", "video", "render")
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


def check_encoder(still: bool) -> None:
    """Before any work: an MP4 needs imageio-ffmpeg (a PNG still only Pillow, imported above)."""
    if not still:
        check("imageio_ffmpeg", "video", "render")


class FrameOutput:
    """Where frames go: an MP4, or one PNG still."""

    def __init__(self, out: str | pathlib.Path, width: int, height: int, fps: float, still: bool):
        self.path = pathlib.Path(out)
        if not self.path.parent.is_dir():
            raise RenderError(f"-o {out}: folder {self.path.parent} does not exist")
        self.still = still
        self.video = None if self.still else Mp4Writer(self.path, width, height, fps)
        self.n = 0

    def write(self, rgb: np.ndarray) -> None:
        if self.still:
            with atomic_output(self.path) as tmp:   # an existing PNG is replaced only by a whole one
                Image.fromarray(rgb).save(tmp, format="PNG")
        else:
            self.video.write(rgb)
        self.n += 1

    def close(self, ok: bool) -> float:
        if self.video is not None:
            self.video.close(ok)
            return self.video.seconds
        return 0.0

