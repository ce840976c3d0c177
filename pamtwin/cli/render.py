"""Subcommands of `pamtwin` (see pamtwin.cli): ``render``.

::

    pamtwin render SCENARIO|LOG.mcap -o OUT.mp4 [--fps 30] [--size 1280x720] [--camera front]
                   [--start S] [--end S] [--frame T (PNG still to -o OUT.png)]
    pamtwin render --compare A.mcap B.mcap -o OUT.mp4     # A solid, B as a translucent ghost

Rendering is off-screen (``MUJOCO_GL=egl``, ``osmesa`` as fallback; see
:mod:`pamtwin.render` for how the backend is chosen and how frames are timed).
"""
from __future__ import annotations

import argparse
import json

from pamtwin.cli.params_option import add_params_options, params_file
from pamtwin.cli.signals import UNKNOWN, file_outcome, interruptible, log_outcome, snapshot

_EPILOG = """\
frames: nominal times start + k/fps below end (D*fps frames for D seconds); a scenario frame shows the state at
the first 1 ms control instant >= its time, a log frame is interpolated at exactly its time.
GL: renders with MUJOCO_GL=egl (then osmesa) in this process when it was started with one of them, else in a
child process; PAMTWIN_RENDER_BACKENDS=osmesa,egl changes the order.
"""


def _left_behind(args) -> str:
    """What an interrupted render left: the video (compared with what was there before) and the log, read back."""
    said = file_outcome(args.output, getattr(args, "out_before", UNKNOWN))
    if args.log:
        said += "; " + log_outcome(args.log, getattr(args, "log_before", UNKNOWN))
    return said


def _is_joint_robot(source) -> bool:
    """A joint-space robot's scenario, or a run log whose metadata names such a robot."""
    from pamtwin.robot.scenario import is_joint_scenario, joint_robots
    if source is None:
        return False
    if not str(source).lower().endswith(".mcap"):
        return is_joint_scenario(source)
    import json
    import pathlib
    if not pathlib.Path(source).is_file():
        return False
    from pamtwin.log.reader import read_metadata
    robot = read_metadata(source).get("pamtwin", {}).get("robot")
    try:
        return bool(robot) and json.loads(robot).get("name") in joint_robots()
    except ValueError:     # not JSON: the testbed's renderer says what is wrong with the file
        return False


@interruptible("render", _left_behind)
def _cmd_render(args) -> int:
    args.out_before, args.log_before = snapshot(args.output), snapshot(args.log)
    from pamtwin.cli.delta import is_delta
    from pamtwin.render import RenderJob, parse_size
    first = args.source if args.compare is None else args.compare[0]
    robot, progress = None, False            # the robots' renderers draw without a progress bar
    if _is_joint_robot(first):
        from pamtwin.robot.render import render_joints as renderer
        robot = _robot_of(first)
    elif is_delta(args.source) if args.compare is None else (args.source is None and is_delta(first)):
        from pamtwin.robot.render import render_joints as renderer
        robot = "delta"
    else:
        from pamtwin.render import render as renderer
        progress = False if args.no_progress else None
    width, height = parse_size(args.size)
    job = RenderJob(out=args.output, source=args.source, compare=tuple(args.compare) if args.compare else None,
                    fps=args.fps, width=width, height=height, camera=args.camera, start=args.start, end=args.end,
                    frame=args.frame, sets=tuple(args.set or ()), duration=args.duration,
                    params=params_file(args, robot=robot), log_out=args.log, progress=progress,
                    caption=not args.no_caption)
    res = renderer(job)
    if args.json:
        import dataclasses
        d = dataclasses.asdict(res)
        d["ms_per_frame"] = res.ms_per_frame
        print(json.dumps(d, indent=2))
    else:
        print(res.line())
    return 0


def _robot_of(source) -> str | None:
    """The robot of a joint-space robot's scenario or log (its name), for ``--profile``."""
    if str(source).lower().endswith(".mcap"):
        return None                        # a log is drawn from its own parameters
    from pamtwin.robot.scenario import load_joint_scenario
    return load_joint_scenario(source).robot


def add_parsers(sub) -> None:
    """Add this module's subcommands to the `pamtwin` parser."""
    r = sub.add_parser("render", help="render a scenario or a run log to an H.264 MP4 (or a PNG still), off-screen",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("source", nargs="?", metavar="SCENARIO|LOG.mcap",
                   help="bundled scenario, scenario YAML (rendered while it runs) or run log .mcap (twin or hardware)")
    r.add_argument("-o", "--output", required=True, help="output .mp4 (or .png with --frame)")
    r.add_argument("--compare", nargs=2, metavar=("A.mcap", "B.mcap"),
                   help="two logs at the same times: A solid, B as a translucent ghost")
    r.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    r.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT, even, at most the model's offscreen "
                                                      "buffer 1920x1080 (default 1280x720)")
    r.add_argument("--camera", default="front", help="model camera: front, side, track (default front)")
    r.add_argument("--start", type=float, help="first frame time, s (default: start of the run/log)")
    r.add_argument("--end", type=float, help="frames before this time, s (default: end of the run/log)")
    r.add_argument("--frame", type=float, metavar="T", help="write a PNG still of time T to -o instead of a video")
    r.add_argument("--duration", type=float, help="scenario: override duration_s, s")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="scenario: override a key (as `pamtwin run`)")
    add_params_options(r, "scenario: parameter file (default models/testbed/params/bench.yaml)")
    r.add_argument("--log", metavar="RUN.mcap", help="scenario: also write the run log (the whole duration)")
    r.add_argument("--no-caption", action="store_true", help="no text caption")
    r.add_argument("-q", "--quiet", "--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    r.add_argument("--json", action="store_true", help="print the result (frames, timings) as JSON")
    r.set_defaults(func=_cmd_render)
