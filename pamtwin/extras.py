"""The optional parts of pamtwin: each library outside the core is imported through :func:`require`.

The core install (``pip install pamtwin``) runs the twin and its controllers
(``run``, the logs, ``metrics``, ``compare``, ``replay``, ``fit``, ``synth``,
``calibrate``, the live view).  Each extra of ``pyproject.toml`` adds one part:

=========  ===================================  ==========================================
extra      for                                  installs
=========  ===================================  ==========================================
video      ``render`` (MP4, PNG still)          imageio-ffmpeg, Pillow
plots      PNG figures (``compare --plot``,     matplotlib
           ``fit --plot``, ``report``)
sweep      ``sweep`` (campaigns on Dask, with   dask[distributed], matplotlib
           their summary figures)
gym        :mod:`pamtwin.envs`, ``bench``       gymnasium
control    designs as python-control objects    control
           (``to_statespace``,
           ``to_transfer_functions``)
solvers    SCS, the H-infinity synthesis's      scs
           fallback SDP solver
all        every extra above
=========  ===================================  ==========================================

Where one is missing, :func:`require` raises :class:`MissingExtra`, which the
command line reports as one line naming the extra, with exit status 2::

    pamtwin: error: render needs the 'video' extra: pip install 'pamtwin[video]'
"""
from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from pamtwin.errors import PamtwinError

#: extra -> the top-level modules it provides (pyproject.toml's ``[project.optional-dependencies]``).
EXTRAS: dict[str, tuple[str, ...]] = {
    "video": ("imageio_ffmpeg", "PIL"),
    "plots": ("matplotlib",),
    "sweep": ("distributed", "dask", "matplotlib"),
    "gym": ("gymnasium",),
    "control": ("control",),
    "solvers": ("scs",),
}


class MissingExtra(PamtwinError, ImportError):
    """A library of an extra is not installed; the message names the extra that brings it."""

    def __init__(self, what: str, extra: str, module: str):
        super().__init__(f"{what} needs the {extra!r} extra: pip install 'pamtwin[{extra}]'", name=module)
        self.extra = extra


def require(module: str, extra: str, what: str) -> ModuleType:
    """Import ``module`` (a library of ``extra``) and return it, or raise :class:`MissingExtra`.

    ``what`` is the feature that needs it, as the message's subject ("render", "sweep").
    """
    if extra not in EXTRAS:
        raise ValueError(f"extra {extra!r}: not one of {', '.join(EXTRAS)}")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(what, extra, module) from exc


def check(module: str, extra: str, what: str) -> None:
    """Raise :class:`MissingExtra` unless top-level ``module`` is installed (found, not imported: a check
    before the work that will import it)."""
    if extra not in EXTRAS:
        raise ValueError(f"extra {extra!r}: not one of {', '.join(EXTRAS)}")
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise MissingExtra(what, extra, module)
