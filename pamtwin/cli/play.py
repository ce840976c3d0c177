"""``pamtwin play LOG --live``: stream a recorded run log (twin or hardware) to Foxglove.

The log's samples go out on ``/pam/sample`` as recorded (NaN = absent, as
``null``), with ``/tf``, ``/scene`` and ``/events`` drawn from the testbed
model of the log's parameters, over the Foxglove WebSocket protocol, paced
by the samples' times (``--pace`` 1.0 = real time).  It ends at the end of
the log, when the last client leaves, or on Ctrl-C.
"""
from __future__ import annotations

import math
import sys

from pamtwin.log.contract import contract_order, fill_required
from pamtwin.log.live import DEFAULT_HOST, DEFAULT_PORT, LiveOptions, LiveServer


def play(path, options: LiveOptions, on_ready=None, wait_for_client_s: float = 0.0) -> dict:
    """Stream the log at ``path``; returns ``{"samples": n, "status": ..., "port": ...}``.

    ``on_ready(port)`` is called once the server listens; ``wait_for_client_s``
    waits that long for a first subscription before the first sample.
    """
    from pamtwin.log import read_log
    from pamtwin.log.scene import TestbedScene
    from pamtwin.log.writer import RunStream
    from pamtwin.params import load_params, params_from_dict
    from pamtwin.run.loop import catch_signals
    from pamtwin.twin.core import Twin

    log = read_log(path)
    raw = log.json_meta("params")
    p = params_from_dict(raw) if raw else load_params()
    twin = Twin(p)
    try:
        atm = p.gas.atmospheric_pa
        scene = TestbedScene(twin.model, atm, p.valve.supply_pa - atm) if twin.is_testbed else None
    finally:
        twin.close()
    scenario = log.json_meta("scenario") or {}
    stream = RunStream(scene, label=f"play {getattr(log.path, 'name', path)}"
                       + (f" ({scenario['name']})" if isinstance(scenario, dict) and scenario.get("name") else ""))
    server = LiveServer(stream.context, options)
    if on_ready is not None:
        on_ready(server.port)
    signals = dict(log.signals)
    fill_required(signals, len(log))      # a field the log has as null throughout is read as absent
    keys = contract_order(signals)
    cols = [signals[k].tolist() for k in keys]
    n, status, reason, t_end = 0, "complete", "", 0.0
    try:
        server.wait_for_client(wait_for_client_s)
        with catch_signals() as caught:
            for row in zip(*cols):
                if caught.signum:
                    caught.check()
                smp = dict(zip(keys, row))
                if not smp["t_s"] == smp["t_s"]:
                    continue
                stream.write_sample(smp)
                t_end = smp["t_s"]
                n += 1
                server.check(t_end)
    except KeyboardInterrupt as exc:   # Ctrl-C or the client left (ClientDisconnected)
        status, reason = "interrupted", str(exc) or "interrupted"
    finally:
        stream.close(status, reason, t_end)
        server.close()
    return {"samples": n, "status": status, "reason": reason, "port": server.port,
            "t_end_s": t_end if math.isfinite(t_end) else None}


def _cmd_play(args) -> int:
    if not args.live:
        sys.stderr.write("pamtwin: error: play: --live is required (the only output of play is the live view)\n")
        return 2
    opts = LiveOptions(args.host, args.port, args.pace)

    def ready(port):
        print(f"serving {args.log} on ws://{opts.host}:{port} (Foxglove: open connection, Foxglove WebSocket)",
              flush=True)
    res = play(args.log, opts, on_ready=ready)
    print(f"played {res['samples']} samples: {res['status']}{': ' + res['reason'] if res['reason'] else ''}")
    return 0


def add_parsers(sub) -> None:
    """Add this module's subcommands to the `pamtwin` parser."""
    r = sub.add_parser("play", help="stream a run log (twin or hardware) to Foxglove over WebSocket")
    r.add_argument("log", metavar="LOG.mcap", help="run log to play")
    r.add_argument("--live", action="store_true", help="serve the log over the Foxglove WebSocket protocol")
    r.add_argument("--host", default=DEFAULT_HOST, help="address to serve on (default loopback only)")
    r.add_argument("--port", type=int, default=DEFAULT_PORT, help="port (default 8765; 0 = any free port)")
    r.add_argument("--pace", type=float, default=1.0, help="log s per wall s (1.0 = real time, 0 = no wait)")
    r.set_defaults(func=_cmd_play)

