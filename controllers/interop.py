"""python-control, imported where a design is turned into its objects."""
from __future__ import annotations


def python_control():
    """The ``control`` module, or an ImportError that names the package to install."""
    try:
        import control
    except ImportError:  # pragma: no cover - a dependency of the package
        raise ImportError("python-control is needed for this: pip install control") from None
    return control
