"""Interrupts of the commands that write: SIGTERM handled as Ctrl-C, and the one line an interrupted command prints.

The run loop (:func:`pamtwin.run.loop.catch_signals`) stops between two
control periods and finalizes its sinks; log writers finish their file
before a second signal is let through (:func:`pamtwin.outputs.deferred_signals`).
Around the rest of a command, :func:`interruptible` turns SIGTERM into the
same ``KeyboardInterrupt`` as Ctrl-C, so that ``finally`` blocks close what
was opened, and prints one line with the reason instead of a traceback; once
a command is interrupted, further interrupts are ignored until the process
exits (status 130, never killed by the second signal).  What the line says
was left behind is found out, not assumed: :func:`log_outcome` reads the
log back, :func:`file_outcome` compares the output with its
:func:`snapshot` from the command's start.
"""
from __future__ import annotations

import functools
import os
import signal
import sys
from typing import Callable


#: :func:`snapshot` of a path whose state at the command's start is not known.
UNKNOWN = ("unknown",)


def snapshot(path) -> tuple | None:
    """What is at ``path`` now (device, inode, size, modification time), None if nothing: compared with a later
    snapshot, it tells whether a command wrote there."""
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def file_outcome(path, before=UNKNOWN) -> str:
    """What an interrupted command left at the output ``path``: "PATH was not written" or "PATH was written"
    (``before``: its :func:`snapshot` when the command started)."""
    now = snapshot(path)
    if now is None or (before is not UNKNOWN and now == before):
        return f"{path} was not written"
    if before is UNKNOWN:
        return f"{path} exists (from before the command, or written by it)"
    return f"{path} was written"


def log_outcome(path, before=UNKNOWN) -> str:
    """What an interrupted command left at the run log ``path``, read back (not what it meant to do).

    ``before``: the :func:`snapshot` of ``path`` when the command started.
    "no log was written", "the log PATH was finalized (status S, N samples)",
    "the log PATH was not finalized: N samples ... recoverable", or why it cannot be read.
    """
    if path is None:
        return "no log was written"
    now = snapshot(path)
    if now is None:
        return "no log was written"
    if before is not UNKNOWN and now == before:
        return f"no log was written ({path} is as it was)"
    from pamtwin.errors import PamtwinError
    from pamtwin.log import read_log
    try:
        log = read_log(path)
    except PamtwinError as exc:
        if "no messages on" in str(exc):       # a log made, then stopped before its first sample
            from pamtwin.outputs import is_finished_mcap
            how = "was finalized" if is_finished_mcap(path) else "was not finalized"
            return f"the log {path} {how} and holds no sample (it stopped before its first control period)"
        return f"the log {path} cannot be read back ({' '.join(str(exc).split())})"
    if log.recovered or log.status == "unfinished":
        return (f"the log {path} was not finalized (no status record): {len(log)} samples can be recovered "
                f"from its chunks")
    return f"the log {path} was finalized (status {log.status}, {len(log)} samples)"


#: The first SIGINT/SIGTERM this process got through :func:`_term_as_interrupt` (0: none yet).  An
#: interrupt that lands inside a C extension's import comes out of it as ImportError or SystemError,
#: not as KeyboardInterrupt; this says it was an interrupt all the same.
_received = [0]


def _term_as_interrupt(signum, frame):
    _received[0] = _received[0] or signum
    raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")


def interrupt_received() -> int:
    """The signal that interrupted this process (SIGINT or SIGTERM, through :func:`catch_startup`), 0 if none."""
    return _received[0]


def catch_startup() -> dict:
    """From a command's first line on, SIGINT and SIGTERM raise ``KeyboardInterrupt`` (and are recorded,
    :func:`interrupt_received`), so an interrupt while the modules are imported gives the one line and 130
    like any other.  A signal the parent set to be ignored stays ignored; returns the handlers replaced
    (for :func:`restore`).  Outside the main thread nothing changes."""
    _received[0] = 0
    old = {}
    for s, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
        try:
            h = signal.getsignal(s)
            if h in (default, _term_as_interrupt) or getattr(h, "pamtwin_interrupt", False):
                old[s] = signal.signal(s, _term_as_interrupt)
        except ValueError:   # not the main thread
            pass
    return old


def restore(old: dict) -> None:
    """Put back the handlers :func:`catch_startup` replaced (a program that called ``main()`` keeps its own)."""
    for s, h in old.items():
        try:
            signal.signal(s, h)
        except ValueError:
            pass


def reason(exc: BaseException) -> str:
    """Why a command stopped: the interrupt's message, or Ctrl-C."""
    return str(exc) or "interrupted by signal 2 (SIGINT)"


def interruptible(command: str, after: Callable[[object], str]):
    """Decorate a command function ``f(args) -> int``: SIGTERM as Ctrl-C; an interrupt prints
    ``pamtwin: COMMAND interrupted (REASON); AFTER(args)`` and returns 130."""
    def wrap(fn):
        @functools.wraps(fn)
        def run(args) -> int:
            try:
                old = signal.signal(signal.SIGTERM, _term_as_interrupt)
            except ValueError:   # not the main thread
                old = None
            try:
                try:
                    return fn(args)
                except Exception as exc:   # an interrupt that an import turned into ImportError: an interrupt
                    if not interrupt_received():
                        raise
                    raise KeyboardInterrupt(f"interrupted by signal {interrupt_received()} "
                                            f"({signal.Signals(interrupt_received()).name})") from exc
            except KeyboardInterrupt as exc:
                ignore_further_interrupts()
                why = reason(exc)
                why = why if why.startswith("interrupted") else f"interrupted: {why}"
                try:
                    left = after(args)
                except Exception as err:  # noqa: BLE001 - the line must still be printed
                    left = f"what was left behind could not be checked ({type(err).__name__}: {err})"
                sys.stderr.write(f"pamtwin: {command} {why}; {' '.join(str(left).split())}\n")
                return 130
            finally:
                if old is not None and signal.getsignal(signal.SIGTERM) is _term_as_interrupt:
                    signal.signal(signal.SIGTERM, old)
        return run
    return wrap


def ignore_further_interrupts() -> None:
    """The command was interrupted and everything is finalized: the process is ending with status 130,
    and a second Ctrl-C or SIGTERM (often sent right after the first) must not turn that into a kill."""
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(s, signal.SIG_IGN)
        except ValueError:   # not the main thread
            pass
    _forget_handled_interrupt()


def _forget_handled_interrupt() -> None:
    """CPython notes a KeyboardInterrupt that left code run through ``PyRun_String`` (as some extension
    modules run their Python parts at import) and, at exit, kills the process with SIGINT instead of
    returning the exit status, even when the interrupt was handled since: forget it, the command has
    handled its interrupt (CPython 3.8-3.11 name that flag; later versions keep it where it cannot be
    reached, and this does nothing)."""
    try:
        import ctypes
        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, ValueError, AttributeError, OSError):
        pass
