"""python-control, imported where a design is turned into its objects."""
from __future__ import annotations


def python_control():
    """The ``control`` module, or :class:`~pamtwin.extras.MissingExtra` naming the ``control`` extra."""
    from pamtwin.extras import require
    return require("control", "control", "a design as a python-control object")
