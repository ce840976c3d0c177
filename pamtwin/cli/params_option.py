"""The parameter-file options every command that builds a twin shares: ``--params FILE`` or ``--profile NAME``."""
from __future__ import annotations


def add_params_options(parser, help_params: str = "parameter file (default: the bench profile, models/testbed/params/bench.yaml)") -> None:
    """Add ``--params`` and ``--profile`` (one or the other)."""
    from pamtwin.params import PROFILES
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--params", help=help_params)
    g.add_argument("--profile", choices=tuple(PROFILES),
                   help="a bundled parameter profile: bench (the default: the real bench's non-idealities) or "
                        "ideal (the twin without them)")


def params_file(args, robot: str | None = None):
    """The parameter file the options name (``None``: the default); ``--profile`` is ``robot``'s profile."""
    if getattr(args, "profile", None):
        if robot is not None:
            from pamtwin.robot import load_robot
            return str(load_robot(robot).profile_path(args.profile))
        from pamtwin.params import profile_path
        return str(profile_path(args.profile))
    return args.params
