"""The command line, one module per command group; :func:`main` is the ``pamtwin`` entry point."""
from pamtwin.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
