"""``python -m pamtwin``: the command line, with SIGINT and SIGTERM caught from its first line on.

The handler is set before the command line's modules are imported, so that
an interrupt in the first fraction of a second (NumPy, MuJoCo loading)
gives the one line and exit status 130 that any interrupt gives, never a
traceback from an import.
"""
import signal
import sys

_got = []


def _startup_interrupt(signum, frame):
    _got.append(signum)
    raise KeyboardInterrupt(f"interrupted by signal {signum} ({signal.Signals(signum).name})")


_startup_interrupt.pamtwin_interrupt = True     # pamtwin.cli.signals.catch_startup takes over from it
for _s, _default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
    if signal.getsignal(_s) is _default:      # a signal the parent ignores stays ignored
        signal.signal(_s, _startup_interrupt)

try:
    from pamtwin.cli.main import main
except (KeyboardInterrupt, Exception) as _exc:
    if not (_got or isinstance(_exc, KeyboardInterrupt)):
        raise
    for _s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_s, signal.SIG_IGN)
    _n = _got[0] if _got else signal.SIGINT
    sys.stderr.write(f"pamtwin: interrupted by signal {_n} ({signal.Signals(_n).name}) while starting; "
                     f"nothing was run or written\n")
    sys.exit(130)

sys.exit(main())
