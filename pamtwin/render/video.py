"""Where frames go: an H.264 MP4 (through imageio-ffmpeg's bundled ffmpeg) or one PNG still.

Both libraries are the ``video`` extra (:mod:`pamtwin.extras`): without them, importing this module
(and so :mod:`pamtwin.render`) raises :class:`~pamtwin.extras.MissingExtra`, which names it.
"""
from __future__ import annotations

import os
import pathlib
import tempfile
import time

import numpy as np

from pamtwin.extras import check, require
from pamtwin.outputs import atomic_output
from pamtwin.render.backend import RenderError

Image = require("PIL.Image", "video", "render")

VIDEO_SUFFIXES = (".mp4",)
STILL_SUFFIXES = (".png",)


def mp4_complete(path: str | os.PathLike) -> bool:
    """Is ``path`` a whole MP4: top-level boxes that end exactly at the end of the file, ``ftyp``,
    ``moov`` and ``mdat`` among them?  A file cut short (a full disk, ffmpeg stopped) is not."""
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            seen, pos = set(), 0
            while pos < size:
                fh.seek(pos)
                head = fh.read(16)
                if len(head) < 8:
                    return False
                n, kind = int.from_bytes(head[:4], "big"), head[4:8]
                if n == 1:
                    if len(head) < 16:
                        return False
                    n = int.from_bytes(head[8:16], "big")
                elif n == 0:
                    n = size - pos
                if n < 8 or pos + n > size:
                    return False
                seen.add(kind)
                pos += n
            return pos == size and {b"ftyp", b"moov", b"mdat"} <= seen
    except OSError:
        return False


def _ffmpeg_line(log) -> str:
    """The last line ffmpeg printed (its ``[out#0/mp4 @ 0x...]`` prefix dropped), at most 100 characters."""
    try:
        log.seek(0)
        lines = [ln.strip() for ln in log.read()[-4096:].decode("utf-8", "replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    if not lines:
        return ""
    line = lines[-1].split("] ", 1)[-1] if lines[-1].startswith("[") else lines[-1]
    return line if len(line) <= 100 else line[:99] + "\u2026"


class Mp4Writer:
    """H.264 (yuv420p) through imageio-ffmpeg's bundled ffmpeg; written beside the target, checked, then renamed.

    ffmpeg's messages go to a temporary file, not the user's terminal; :meth:`close` replaces the
    target only if ffmpeg exited with status 0 and the file is a whole MP4 (:func:`mp4_complete`),
    and raises :class:`RenderError` (one line: ffmpeg's last message, the partial file removed, an
    existing target kept) otherwise: on a full disk ffmpeg cannot write its index, and the file
    left would not play.
    """

    def __init__(self, path: pathlib.Path, width: int, height: int, fps: float):
        imageio_ffmpeg = require("imageio_ffmpeg", "video", "render")
        self.path = path
        self.tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
        self.gen = imageio_ffmpeg.write_frames(str(self.tmp), (width, height), fps=fps, codec="libx264",
                                               pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None,
                                               macro_block_size=1, ffmpeg_log_level="error",
                                               output_params=["-preset", "veryfast", "-crf", "20",
                                                              "-movflags", "+faststart"])
        self.log = tempfile.TemporaryFile()
        saved = os.dup(2)
        try:   # ffmpeg is started by the first send, and its stderr is ours at that moment: a file instead
            os.dup2(self.log.fileno(), 2)
            self.gen.send(None)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        frame = getattr(self.gen, "gi_frame", None)
        self.proc = frame.f_locals.get("p") if frame is not None else None   # the ffmpeg process, to read its status
        self.seconds = 0.0

    def _failed(self, why: str) -> RenderError:
        line = _ffmpeg_line(self.log)
        kept = f"; {self.path} was kept as it was" if self.path.exists() else ""
        return RenderError(f"-o {self.path}: the video could not be written: {why}"
                           f"{f' ({line})' if line else ''}; the partial file was removed{kept}")

    def write(self, rgb: np.ndarray) -> None:
        t0 = time.perf_counter()
        try:
            self.gen.send(rgb)
        except OSError:            # ffmpeg stopped (its pipe closed): say why, in one line
            self.gen.close()
            self.tmp.unlink(missing_ok=True)
            status = getattr(self.proc, "returncode", None)
            raise self._failed("ffmpeg stopped" + (f" (exit status {status})" if status is not None else "")) \
                from None
        self.seconds += time.perf_counter() - t0

    def close(self, ok: bool) -> None:
        t0 = time.perf_counter()
        error = None
        try:
            self.gen.close()
        finally:
            self.seconds += time.perf_counter() - t0
            if ok and self.tmp.exists():
                status = getattr(self.proc, "returncode", 0)
                if status != 0:
                    error = self._failed(f"ffmpeg exited with status {status}")
                elif not mp4_complete(self.tmp):
                    error = self._failed("the file ffmpeg wrote is not a whole MP4")
                else:
                    os.replace(self.tmp, self.path)
            elif ok:
                error = self._failed("ffmpeg wrote no file")
            self.tmp.unlink(missing_ok=True)
            self.log.close()
        if error is not None:
            raise error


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

