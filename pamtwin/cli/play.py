"""``pamtwin play LOG --live``: stream a recorded run log (twin or hardware) to Foxglove.

The log's samples go out on ``/pam/sample`` as recorded (NaN = absent, as
``null``), with its per-joint and per-muscle topics, over the Foxglove WebSocket protocol, paced
by the samples' times; ``/tf``, ``/scene`` and ``/events`` are drawn from
the testbed model of the log's parameters, or, for a robot's log, its own
recorded ``/tf`` and ``/scene`` (and a robot's own topics) are streamed as
recorded (``--pace`` 1.0 = real time).  The address actually
bound (``ws://127.0.0.1:PORT``; ``--port 0`` takes a free one) is printed as
soon as the server listens; ``--wait`` holds the first sample until a viewer
has subscribed (``--wait-timeout S``: exit 2 after S seconds without one).
It ends at the end of the log (exit status 0), or when the last client
leaves or on Ctrl-C or SIGTERM (exit status 130, as every interrupted
command).  It writes no file.
"""
from __future__ import annotations

import math
import sys

from pamtwin.cli.signals import interruptible
from pamtwin.log.contract import contract_order, fill_required
from pamtwin.log.live import DEFAULT_HOST, DEFAULT_PORT, LiveOptions, LiveServer


def play(path, options: LiveOptions, on_ready=None, wait_for_client_s: float = 0.0) -> dict:
    """Stream the log at ``path``; returns ``{"samples": n, "status": ..., "reason": ..., "port": ..., "t_end_s": ...}``.

    ``status`` is ``complete`` (the whole log was played) or ``interrupted``
    (Ctrl-C, SIGTERM inside the loop, or the last client left: ``reason``
    says which).  ``on_ready(port)`` is called once the server listens (and,
    with ``options.wait``, a viewer has subscribed); ``wait_for_client_s``
    then waits up to that long for a first subscription and plays anyway.
    An interrupt before the first sample (while the log is read or while
    waiting for a viewer) propagates as ``KeyboardInterrupt``, the server stopped.
    """
    from pamtwin.log import read_log
    from pamtwin.log.scene import scene_for
    from pamtwin.log.writer import RunStream
    from pamtwin.params import load_params, params_from_dict
    from pamtwin.run.loop import catch_signals
    from pamtwin.twin.posed import PosedModel

    from pamtwin.robot.replay import is_robot_log
    log = read_log(path)
    robot_log = is_robot_log(log)
    scene = None
    if not robot_log:         # a robot's log streams its own recorded /tf and /scene (_recorded)
        raw = log.json_meta("params")
        p = params_from_dict(raw) if raw else load_params()
        twin = PosedModel(p)      # pose only: the 3D view needs the model, not its physics
        try:
            atm = p.gas.atmospheric_pa
            scene = scene_for(twin, atm, p.valve.supply_pa - atm)
        finally:
            twin.close()
    scenario = log.json_meta("scenario") or {}
    signals = dict(log.signals)
    fill_required(signals, len(log))      # a field the log has as null throughout is read as absent
    keys = contract_order(signals)
    cols = [signals[k].tolist() for k in keys]
    stream = RunStream(scene, label=f"play {getattr(log.path, 'name', path)}"
                       + (f" ({scenario['name']})" if isinstance(scenario, dict) and scenario.get("name") else ""))
    recorded = _recorded(log, stream, robot_log)
    n, status, reason, t_end = 0, "complete", "", 0.0
    try:
        server = LiveServer(stream.context, options)   # announces its address, waits for a viewer if asked
    except BaseException as exc:
        stream.close("interrupted" if isinstance(exc, KeyboardInterrupt) else "failed", str(exc), 0.0)
        raise
    try:
        if on_ready is not None:
            on_ready(server.port)
        if wait_for_client_s:
            server.wait_for_client(wait_for_client_s)
        with catch_signals() as caught:
            for row in zip(*cols):
                if caught.signum:
                    caught.check()
                smp = dict(zip(keys, row))
                if not smp["t_s"] == smp["t_s"]:
                    continue
                stream.write_sample(smp)
                recorded(smp["t_s"])
                t_end = smp["t_s"]
                n += 1
                server.check(t_end)
    except KeyboardInterrupt as exc:   # Ctrl-C, SIGTERM or the client left (ClientDisconnected)
        status, reason = "interrupted", str(exc) or "interrupted by signal 2 (SIGINT)"
    finally:
        try:
            stream.close(status, reason, t_end)
        finally:
            server.close()
    return {"samples": n, "status": status, "reason": reason, "port": server.port,
            "t_end_s": t_end if math.isfinite(t_end) else None}


def _message_time(msg) -> float | None:
    """A recorded message's time, s: its ``t_s``, or a Foxglove message's first ``timestamp`` (``/tf``, ``/scene``)."""
    if isinstance(msg.get("t_s"), (int, float)):
        return float(msg["t_s"])
    for key in ("transforms", "entities"):
        items = msg.get(key)
        if isinstance(items, list) and items and isinstance(items[0], dict):
            ts = items[0].get("timestamp")
            if isinstance(ts, dict):
                return float(ts.get("sec", 0)) + 1e-9 * float(ts.get("nsec", 0))
    return None


def _recorded(log, stream, robot_log: bool):
    """``upto(t)``: stream the log's recorded messages up to time ``t``: the per-joint and per-muscle ones
    (contract v2) and, of a robot's log, every other topic it recorded (its ``/tf``, ``/scene``, a robot's own
    such as the Delta's ``/pam/plate``), as recorded."""
    import orjson
    from pamtwin.log.robot import JOINT_SCHEMA, JOINT_SCHEMA_NAME, JOINT_TOPIC, MUSCLE_SCHEMA, MUSCLE_SCHEMA_NAME
    from pamtwin.log.scene import EVENTS_TOPIC
    queues = []
    for topic, rows in log.extra.items():
        joint, muscle = topic.startswith(JOINT_TOPIC[:-2]), topic.startswith("/pam/muscle/")
        if not (joint or muscle or (robot_log and topic != EVENTS_TOPIC)):
            continue
        timed = sorted(((t, r) for r in rows if isinstance(r, dict) for t in [_message_time(r)] if t is not None),
                       key=lambda x: x[0])
        schema = (JOINT_SCHEMA_NAME, JOINT_SCHEMA) if joint else (MUSCLE_SCHEMA_NAME, MUSCLE_SCHEMA) if muscle else ()
        queues.append([timed, 0, stream.channel(topic, *schema)])

    def upto(t: float) -> None:
        for q in queues:
            rows, i, log_fn = q
            while i < len(rows) and rows[i][0] <= t:
                log_fn(orjson.dumps(rows[i][1]), int(round(rows[i][0] * 1e9)))
                i += 1
            q[1] = i
    return upto


def _played(args) -> str:
    res = getattr(args, "played", None)
    if res is None:
        return "no sample was played"
    return f"{res['samples']} samples were played (to t = {res['t_end_s'] or 0.0:.3f} s); no file is written"


@interruptible("play", _played)
def _cmd_play(args) -> int:
    if not args.live and not (args.wait or args.wait_timeout is not None):
        sys.stderr.write("pamtwin: error: play: --live is required (the only output of play is the live view)\n")
        return 2
    wait = args.wait or args.wait_timeout is not None

    def announce(url: str) -> None:
        waiting = ""
        if wait:
            waiting = "; waiting for a viewer to subscribe" + (
                f" (up to {args.wait_timeout:g} s)" if args.wait_timeout is not None else " (Ctrl-C to stop)")
        print(f"serving {args.log} on {url} (Foxglove: Open connection, Foxglove WebSocket){waiting}", flush=True)
    opts = LiveOptions(args.host, args.port, args.pace, wait=wait, wait_timeout_s=args.wait_timeout,
                       announce=announce)
    res = play(args.log, opts)
    if res["status"] != "complete":      # the client left, or Ctrl-C/SIGTERM: 130, as every interrupted command
        args.played = res
        raise KeyboardInterrupt(res["reason"])
    print(f"played {res['samples']} samples: {res['status']}", flush=True)
    return 0


def add_parsers(sub) -> None:
    """Add this module's subcommands to the `pamtwin` parser."""
    r = sub.add_parser("play", help="stream a run log (twin or hardware) to Foxglove over WebSocket",
                       epilog="exit status: 0 the whole log was played; 130 interrupted (Ctrl-C, SIGTERM) or the "
                              "last viewer left; 2 bad input, or no viewer within --wait-timeout")
    r.add_argument("log", metavar="LOG.mcap", help="run log to play")
    r.add_argument("--live", action="store_true", help="serve the log over the Foxglove WebSocket protocol "
                                                       "(subprotocol foxglove.sdk.v1); prints its ws:// address")
    r.add_argument("--host", default=DEFAULT_HOST, help="address to serve on (default loopback only)")
    r.add_argument("--port", type=int, default=DEFAULT_PORT, help="port (default 8765; 0 = any free port, the one "
                                                                  "bound is printed)")
    r.add_argument("--pace", type=float, default=1.0,
                   help="log s per wall s (1.0 = real time, 0 = no wait; else 0.001..1000)")
    r.add_argument("--wait", action="store_true", help="hold the first sample until a viewer has subscribed "
                                                       "(implies --live)")
    r.add_argument("--wait-timeout", type=float, metavar="S",
                   help="--wait: give up after S seconds without a viewer: exit 2 (implies --live --wait; "
                        "default: wait until one comes or Ctrl-C)")
    r.set_defaults(func=_cmd_play)
