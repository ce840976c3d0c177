"""Exception types.  The CLI turns each into one line on stderr and exit status 2 (1 for a run that
diverged or failed: :class:`SimulationDiverged`, :class:`RunFailed`)."""
import re



class PamtwinError(Exception):
    """Base of every pamtwin error that is the user's input, not a bug."""


class ParameterError(PamtwinError, ValueError):
    """A parameter file or override is invalid."""


class ScenarioError(PamtwinError, ValueError):
    """A scenario file or override is invalid."""


class LogError(PamtwinError, ValueError):
    """A log file cannot be read as a pamtwin run log."""


class ReplayError(PamtwinError, ValueError):
    """A recording cannot be replayed in the requested mode (``pamtwin replay``, the testbed's or a robot's)."""


class ActionError(ScenarioError):
    """An action that a Gymnasium environment's ``step`` refuses (shape, dtype, not finite)."""


class RunFailed(PamtwinError, RuntimeError):
    """A run stopped by its controller: an error raised in a plug-in, or a command it must not give.

    The log is finalized with status ``failed``; the CLI says it in one line, exit status 1.
    """


class SimulationDiverged(PamtwinError, RuntimeError):
    """The simulation state became non-finite or left its physical range."""

    def __init__(self, t_s: float, what: str):
        self.t_s = t_s
        super().__init__(f"simulation diverged at t = {t_s:.4f} s: {what}")


def short(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters with an ellipsis: what an error message may quote of an input."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 1] + "\u2026"


def short_repr(value, limit: int = 60) -> str:
    """``repr(value)`` on one line (a 2-D array's rows joined by spaces), cut to ``limit`` characters (:func:`short`)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named
        text = f"<{type(value).__name__}>"
    return short(re.sub(r"\n\s*", " ", text), limit)


#: what a key may look like to be quoted in a message: a plain name (letters, digits, ``_ . - [ ]``, spaces,
#: parentheses, units' ``/ %``), no ``: $ = * "`` or control characters that mark a line of some other file
_PLAIN_KEY = re.compile(r"[\w .\-\[\]()/%+#]*\Z")


def key_name(key, limit: int = 40, what: str = "key") -> str:
    """A key of a user's file as an error message may quote it: a plain name, cut to ``limit`` characters
    (:func:`short`); anything else (a line of a password file read as a key) by its length only, so that
    no message echoes a file's content."""
    text = str(key)
    if _PLAIN_KEY.match(text):
        return short(text, limit)
    return f"<a {what} of {len(text)} characters that is not a name>"


def names_list(names, limit: int = 12, what: str = "column") -> str:
    """Names (a header's columns) as a message may list them: each by :func:`key_name`, at most ``limit``."""
    names = list(names)
    shown = ", ".join(key_name(n, what=what) for n in names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")
