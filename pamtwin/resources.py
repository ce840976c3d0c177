"""Data files of the package: the MJCF model and parameter file, bundled scenarios and campaigns.

An installed wheel holds them inside the package (``pamtwin/models/``,
``models/testbed/scenarios/``, ``pamtwin/campaigns/``) and they are found with
:mod:`importlib.resources`, wherever the package lies.  The model files
live at the top of the repository (``models/``), which the wheel maps to
``pamtwin/models``; a checkout used in place (``pip install -e`` or the
checkout on ``PYTHONPATH``) has no ``pamtwin/models``, so that one folder
falls back to the checkout's ``models/``.  MuJoCo and the YAML reader open
files by path, so the package must lie on the file system (pip installs it
so), not in a zip archive.
"""
from __future__ import annotations

import importlib.resources
import os
import pathlib

#: data folder inside the package -> the folder of a checkout that holds it when it is not installed
_CHECKOUT_FOLDERS = {"models": "models"}


def data_path(*parts: str) -> pathlib.Path:
    """The path of a data file or folder of the package, e.g. ``data_path("models", "testbed", "scene.xml")``.

    >>> data_path("campaigns").name
    'campaigns'
    >>> data_path("models", "testbed", "params", "bench.yaml").is_file()
    True
    """
    root = importlib.resources.files("pamtwin")
    if not isinstance(root, os.PathLike):
        raise RuntimeError(f"pamtwin lies in {root}, not on the file system; install it with pip")
    pkg = pathlib.Path(os.fspath(root))
    if parts and not (pkg / parts[0]).exists() and parts[0] in _CHECKOUT_FOLDERS:
        pkg = pkg.parent / _CHECKOUT_FOLDERS[parts[0]]
        parts = parts[1:]
    return pkg.joinpath(*parts)

