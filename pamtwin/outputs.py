"""Output files that never destroy an input or an existing file unless complete.

Every command that writes a file goes through :func:`check_output` (before
any work: the folder exists, the path is not a folder, not one of the
command's inputs) and :func:`atomic_output` (the file is written beside
the target under a temporary name and renamed into place when complete, so
an existing file is only ever replaced by a whole new one).  Run logs are
the one exception to "only when complete": a run that fails or is
interrupted still renames its finalized log into place, because that log
is readable and says in its ``pamtwin.status`` record why it stopped.
"""
from __future__ import annotations

import contextlib
import errno
import math
import os
import pathlib
import re
import signal
import tempfile
import time
from typing import Iterable, Iterator

from pamtwin.errors import PamtwinError


class OutputError(PamtwinError, ValueError):
    """An output path that cannot or must not be written."""


def _same_file(a: pathlib.Path, b: pathlib.Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def check_output(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (), flag: str = "-o",
                 folder: bool = False) -> pathlib.Path:
    """Check an output path before any work; return it as a Path.

    ``folder=True`` for an output folder (the command makes it and its missing parents).
    Raises :class:`OutputError` with one line naming the flag and the path.
    """
    p = pathlib.Path(path)
    for src in inputs:
        if src is not None and _same_file(p, pathlib.Path(src)):
            raise OutputError(f"{flag} {p}: is an input of this command ({src}); choose another output")
    parent = p.parent if str(p.parent) else pathlib.Path(".")
    existing = parent
    for anc in [parent, *parent.parents]:
        if anc.exists() and not anc.is_dir():
            raise OutputError(f"{flag} {p}: {anc} is a file, not a folder")
        if anc.exists():
            existing = anc
            break
    if folder:
        # an output folder is made with its missing parents, inside the nearest existing folder
        if p.exists() and not p.is_dir():
            raise OutputError(f"{flag} {p}: is a file; an output folder is expected")
        where = p if p.is_dir() else existing
        if not os.access(where, os.W_OK):
            raise OutputError(f"{flag} {p}: folder {where} is not writable")
        return p
    if not parent.is_dir():
        raise OutputError(f"{flag} {p}: folder {parent} does not exist")
    if p.is_dir():
        raise OutputError(f"{flag} {p}: is a folder; an output file is expected")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{flag} {p}: folder {parent} is not writable")
    return p


#: The first bytes of every MCAP file (the MCAP specification's magic).
MCAP_MAGIC = b"\x89MCAP0\r\n"


def is_mcap(path: str | os.PathLike) -> bool:
    """Does ``path`` begin like an MCAP file (a finished or a partial one)?"""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def is_finished_mcap(path: str | os.PathLike) -> bool:
    """Does ``path`` begin and end like a finished MCAP file (its footer closed by the magic again)?"""
    try:
        with open(path, "rb") as fh:
            if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                return False
            fh.seek(0, os.SEEK_END)
            if fh.tell() < 2 * len(MCAP_MAGIC):
                return False
            fh.seek(-len(MCAP_MAGIC), os.SEEK_END)
            return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def check_log_output(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (),
                     flag: str = "-o") -> pathlib.Path:
    """:func:`check_output` for a run log: an existing file is replaced only if it is an MCAP file (or empty).

    A run log never replaces a scenario, a parameter file, a CSV or any other
    file: the rule that keeps ``pamtwin run NAME`` (whose default output is
    ``NAME.mcap``) from overwriting whatever happens to have that name.
    """
    p = check_output(path, inputs, flag)
    if p.is_file() and p.stat().st_size > 0 and not is_mcap(p):
        raise OutputError(f"{flag} {p}: exists and is not an MCAP file; a run log replaces only an MCAP file "
                          f"(choose another output or remove it)")
    return p


_CSV_NAME = re.compile(r"[^\s,\"]+\Z")


def is_export_csv(path: str | os.PathLike) -> bool:
    """Does ``path`` begin like a CSV that ``pamtwin export`` writes: a first line ``t_s,FIELD,...`` of field names?"""
    try:
        with open(path, "rb") as fh:
            head = fh.readline(64 * 1024)
    except OSError:
        return False
    try:
        names = head.decode("utf-8-sig").rstrip("\r\n").split(",")
    except UnicodeDecodeError:
        return False
    return len(names) >= 2 and names[0] == "t_s" and all(_CSV_NAME.match(n) for n in names)


def check_csv_output(path: str | os.PathLike, inputs: Iterable[str | os.PathLike | None] = (),
                     flag: str = "-o") -> pathlib.Path:
    """:func:`check_output` for a CSV export: an existing file is replaced only if it is a CSV export (or empty).

    The rule of :func:`check_log_output` for CSV: ``export -o notes.txt`` never
    replaces a file that the export could not have written; one that it could
    (first line ``t_s,...``, field names only) is replaced by a complete file,
    written beside it and renamed (:func:`atomic_output`).
    """
    p = check_output(path, inputs, flag)
    if p.is_file() and p.stat().st_size > 0 and not is_export_csv(p):
        raise OutputError(f"{flag} {p}: exists and is not a CSV export (its first line is not a header "
                          f"t_s,FIELD,...); an export replaces only such a file (choose another output or remove it)")
    return p


@contextlib.contextmanager
def deferred_signals() -> Iterator[list[int]]:
    """Hold SIGINT and SIGTERM while an output is finalized; raise ``KeyboardInterrupt`` after, if one came.

    A signal arriving while a file is being finished (its index written, its
    rename) would otherwise leave it half written; here it only waits for the
    finalization to end.  Outside the main thread (where handlers cannot be
    set) the block runs as it is.
    """
    caught: list[int] = []
    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, lambda signum, frame: caught.append(signum))
        except ValueError:   # not the main thread
            pass
    try:
        yield caught
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if caught:
        raise KeyboardInterrupt(f"interrupted by signal {caught[0]} ({signal.Signals(caught[0]).name})")


def temporary_beside(target: pathlib.Path) -> pathlib.Path:
    """A new empty file beside ``target`` (same folder, hidden ``.NAME.*.part``), with an ordinary file's mode."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent or ".")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes it private; the output is an ordinary file
    return pathlib.Path(tmp)


#: The errors of a write that found no room: a full disk, a quota, a file-size limit.
DISK_FULL = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, keep_on_error: bool = False) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block completes.

    On an exception the temporary file is removed (the target is left as it
    was), unless ``keep_on_error``: then it is renamed into place too (run
    logs, which are finalized with a status record before this happens).
    """
    target = pathlib.Path(path)
    try:
        tmp_path = temporary_beside(target)
    except OSError as exc:
        if exc.errno in DISK_FULL:
            raise OutputError(f"{target}: cannot be written: {exc.strerror}; nothing was written") from None
        raise
    try:
        yield tmp_path
    except OSError as exc:
        tmp_path.unlink(missing_ok=True)
        if exc.errno in DISK_FULL:      # a full disk: one line naming the output, the old file as it was
            kept = f"; {target} was kept as it was" if target.exists() else ""
            raise OutputError(f"{target}: cannot be written: {exc.strerror}; the partial file was removed"
                              f"{kept}") from None
        raise
    except BaseException:
        if keep_on_error and tmp_path.exists() and tmp_path.stat().st_size > 0:
            os.replace(tmp_path, target)
        else:
            tmp_path.unlink(missing_ok=True)
        raise
    else:
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists() and tmp_path != target:
            tmp_path.unlink(missing_ok=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # another user's process: alive
        return True
    except (OverflowError, ValueError):
        return False
    return True


def _lock_holder(lock: pathlib.Path) -> int | None:
    """The pid in a lock file; None where it holds none (empty, unreadable, not a number)."""
    try:
        text = lock.read_text(encoding="ascii", errors="replace")[:32].strip()
    except OSError:
        return None
    return int(text) if text.isdigit() and 0 < int(text) < 2**31 else None


#: seconds for which a lock file that holds no pid yet is taken for one being written by its owner
_LOCK_GRACE_S = 10.0


class FileLock:
    """A lock file made atomically (``O_CREAT | O_EXCL``) that holds the owner's pid.

    :meth:`acquire` refuses with :class:`OutputError` (``message``, naming the
    holder's pid and the lock file) while another live process holds it; a
    lock whose pid is dead (a process killed before it could remove it) is
    taken over.  :meth:`release` removes it if it is still this process's.
    Use as a context manager: the lock is removed however the block ends
    (an interrupt included).
    """

    def __init__(self, path: str | os.PathLike, message: str):
        self.path = pathlib.Path(path)
        self.message = message
        self.held = False

    def _create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        try:
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError as exc:          # a full disk: no lock file left behind
            os.close(fd)
            self.path.unlink(missing_ok=True)
            raise OutputError(f"lock file {self.path}: cannot be written: {exc.strerror or exc}") from None
        os.close(fd)
        return True

    def acquire(self) -> "FileLock":
        for _ in range(5):
            if self._create():
                self.held = True
                return self
            pid = _lock_holder(self.path)
            if pid is None:
                try:
                    age = time.time() - self.path.stat().st_mtime
                except FileNotFoundError:
                    continue                      # released meanwhile: try again
                if age < _LOCK_GRACE_S:           # its owner has made it and not yet written its pid
                    raise OutputError(f"{self.message} (lock file {self.path}, being made)")
            elif pid == os.getpid() or _pid_alive(pid):
                raise OutputError(f"{self.message} (pid {pid}; lock file {self.path})")
            # stale: its owner is gone.  Take it over by renaming it away (atomic, so of two processes
            # taking over the same stale lock only one moves it) and making a new one.
            stale = self.path.with_name(f"{self.path.name}.stale.{os.getpid()}")
            try:
                os.rename(self.path, stale)
            except FileNotFoundError:
                continue
            moved = _lock_holder(stale)
            if moved != pid:        # not the stale lock read above: a new owner's, put it back
                try:
                    os.link(stale, self.path)
                except FileExistsError:
                    pass
                stale.unlink(missing_ok=True)
                raise OutputError(f"{self.message} (pid {moved}; lock file {self.path})")
            stale.unlink(missing_ok=True)
        raise OutputError(f"{self.message} (lock file {self.path}: could not be taken)")

    def release(self) -> None:
        if self.held:
            self.held = False
            if _lock_holder(self.path) == os.getpid():
                self.path.unlink(missing_ok=True)

    def __enter__(self) -> "FileLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def save_figure(fig, path: str | os.PathLike, dpi: float = 100) -> pathlib.Path:
    """Save a Matplotlib figure as a PNG atomically (beside, then rename)."""
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return pathlib.Path(path)


def write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
    """Write a whole text file atomically (beside, then rename)."""
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")
    return pathlib.Path(path)


def jsonable(x):
    """``x`` as JSON can hold it: NaN and infinities as null, numpy arrays and scalars as lists and
    numbers, tuples as lists, keys as strings (what every ``--json`` output and report.json print)."""
    if hasattr(x, "tolist") and not isinstance(x, (str, bytes)):   # numpy arrays and scalars
        x = x.tolist()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x
