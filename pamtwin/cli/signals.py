"""Interrupts of the commands that write: SIGTERM handled as Ctrl-C, and the one line an interrupted command prints.

The run loop (:func:`pamtwin.run.loop.catch_signals`) stops between two
control periods and finalizes its sinks; log writers finish their file
before a second signal is let through (:func:`pamtwin.outputs.deferred_signals`).
Around the rest of a command, :func:`interruptible` turns SIGTERM into the
same ``KeyboardInterrupt`` as Ctrl-C, so that ``finally`` blocks close what
was opened, and prints one line with the reason instead of a traceback; once
a command is interrupted, further interrupts are ignored until the process
exits (status 130, never killed by the second signal).
"""
from __future__ import annotations

import functools
import signal
import sys
from typing import Callable


def _term_as_interrupt(signum, frame):
    raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")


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
                return fn(args)
            except KeyboardInterrupt as exc:
                ignore_further_interrupts()
                sys.stderr.write(f"pamtwin: {command} {reason(exc)}; {after(args)}\n")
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
