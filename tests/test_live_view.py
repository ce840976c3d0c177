"""A live view people can find: ``run --live`` and ``play --live`` print the address actually bound (``--port 0``
works), ``--wait`` holds the run until a viewer subscribes (``--wait-timeout``: exit 2, nothing run), and ``play``
exits 130 when interrupted or when its viewer leaves, as every other command."""
import asyncio
import json
import os
import pathlib
import queue
import re
import signal
import struct
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pamtwin.log import read_log, write_log

ROOT = pathlib.Path(__file__).resolve().parents[1]
URL = re.compile(r"ws://127\.0\.0\.1:(\d+)")


def _start(*args):
    """``python -m pamtwin ARGS`` in a group of its own (a signal reaches it alone), stdout read line by line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pamtwin", *map(str, args)], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    lines: queue.Queue = queue.Queue()

    def pump():
        for ln in proc.stdout:
            lines.put(ln)
        lines.put(None)
    threading.Thread(target=pump, daemon=True).start()
    return proc, lines


def _address(proc, lines, timeout_s=120.0) -> tuple[int, str]:
    """The port of the first ``ws://`` line the command prints, and that line."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            ln = lines.get(timeout=0.5)
        except queue.Empty:
            continue
        if ln is None:
            break
        m = URL.search(ln)
        if m:
            return int(m.group(1)), ln
    proc.kill()
    raise AssertionError(f"no ws:// address printed: {proc.communicate()}")


def _finish(proc, timeout_s=120.0):
    try:
        proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, proc.stderr.read()


async def _connect(port):
    """A viewer: connect (foxglove.sdk.v1), read the server info and the four advertised channels."""
    import websockets
    ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None,
                                  close_timeout=1)   # the server does not answer the close handshake
    channels = {}
    while len(channels) < 4:
        m = json.loads(await asyncio.wait_for(ws.recv(), 30))
        if m["op"] == "advertise":
            channels.update({c["topic"]: c for c in m["channels"]})
    return ws, channels


async def _subscribe(ws, channels, topic="/pam/sample", sub_id=1):
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": channels[topic]["id"]}]}))


async def _samples(ws, n):
    got = []
    while len(got) < n:
        m = await asyncio.wait_for(ws.recv(), 30)
        if isinstance(m, bytes) and m[0] == 1:
            got.append(json.loads(m[13:]))
    return got


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """A 20 s log (1 kHz): playing it at real time lasts long enough to interrupt it."""
    path = tmp_path_factory.mktemp("live") / "rec.mcap"
    t = np.arange(20_000) * 1e-3
    write_log(path, {"t_s": t, "angle_rad": 0.1 * np.sin(t), "p1_pa": np.full(len(t), 3e5),
                     "p2_pa": np.full(len(t), 2e5)}, {"name": "rec"}, {}, source="hardware")
    return path


def test_run_live_port_0_prints_the_bound_address(cli, tmp_path):
    out = tmp_path / "r.mcap"
    proc = cli("run", "square-4bar", "--live", "--port", "0", "--duration", "1", "--pace", "0", "-o", out)
    assert proc.returncode == 0, proc.stderr
    found = [ln for ln in proc.stdout.splitlines() if "ws://" in ln]
    assert len(found) == 1 and found[0].startswith("live: ws://127.0.0.1:"), proc.stdout
    assert int(URL.search(found[0]).group(1)) > 0
    assert read_log(out).status == "complete"
    # with --json the address goes to stderr, and stdout stays one JSON document
    proc = cli("run", "square-4bar", "--live", "--port", "0", "--duration", "0.2", "--pace", "0", "-o", out, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["samples"] == 200
    assert int(URL.search(proc.stderr).group(1)) > 0


def test_run_wait_holds_the_run_until_a_viewer_subscribes(tmp_path):
    pytest.importorskip("websockets")
    out = tmp_path / "w.mcap"
    proc, lines = _start("run", "square-4bar", "--live", "--port", "0", "--wait", "--duration", "1", "--pace", "0",
                         "--no-progress", "-o", out)
    try:
        port, line = _address(proc, lines)
        assert "waiting for a viewer" in line

        async def view():
            ws, channels = await _connect(port)
            async with ws:
                await asyncio.sleep(2.0)          # connected but not subscribed: the run has not started
                held = proc.poll() is None and not out.exists()
                await _subscribe(ws, channels)
                first = await _samples(ws, 5)
                while proc.poll() is None:        # stay subscribed until the run is done
                    await asyncio.sleep(0.05)
                return held, first
        held, first = asyncio.run(view())
    finally:
        rc, err = _finish(proc)
    assert held, "the run started before a viewer subscribed"
    assert rc == 0, err
    assert first[0]["t_s"] == 0.0                   # the viewer saw the run from its first sample
    log = read_log(out)
    assert log.status == "complete" and len(log) == 1000


def test_run_wait_timeout_without_a_viewer_exits_2_and_runs_nothing(cli, tmp_path):
    out = tmp_path / "t.mcap"
    proc = cli("run", "square-4bar", "--live", "--port", "0", "--wait-timeout", "1", "-o", out, "--duration", "1")
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln]
    assert len(lines) == 1 and "--wait-timeout = 1" in lines[0] and "no viewer subscribed" in lines[0], proc.stderr
    assert "ws://127.0.0.1:" in proc.stdout and not out.exists()
    bad = cli("run", "square-4bar", "--wait-timeout", "-3", "-o", out)
    lines = [ln for ln in bad.stderr.splitlines() if ln]
    assert bad.returncode == 2 and len(lines) == 1 and "--wait-timeout = -3.0" in lines[0], bad.stderr


def test_run_interrupted_while_waiting_writes_no_log_and_says_so(tmp_path):
    out = tmp_path / "i.mcap"
    proc, lines = _start("run", "square-4bar", "--live", "--port", "0", "--wait", "--no-progress", "-o", out)
    try:
        _address(proc, lines)
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGINT)
    finally:
        rc, err = _finish(proc, 60)
    assert rc == 130, err
    assert err.strip().splitlines() == [f"pamtwin: run interrupted by signal 2 (SIGINT); no log was written"], err
    assert not out.exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_play_interrupted_exits_130(long_log, signum):
    pytest.importorskip("websockets")
    proc, lines = _start("play", long_log, "--live", "--port", "0", "--pace", "1")
    try:
        port, line = _address(proc, lines)
        assert line.startswith(f"serving {long_log} on ws://127.0.0.1:{port} ")

        async def view():
            ws, channels = await _connect(port)
            async with ws:
                await _subscribe(ws, channels)
                await _samples(ws, 50)             # it plays
                os.kill(proc.pid, signum)
                while proc.poll() is None:
                    await asyncio.sleep(0.05)
        asyncio.run(view())
    finally:
        rc, err = _finish(proc, 60)
    assert rc == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"pamtwin: play interrupted by signal {int(signum)}"), err
    assert "samples were played" in lines[0]


def test_play_exits_130_when_its_viewer_leaves(long_log):
    pytest.importorskip("websockets")
    proc, lines = _start("play", long_log, "--live", "--port", "0", "--pace", "1")
    try:
        port, _ = _address(proc, lines)

        async def view():
            ws, channels = await _connect(port)
            async with ws:
                await _subscribe(ws, channels)
                await _samples(ws, 20)
        asyncio.run(view())                          # the viewer closes its connection
    finally:
        rc, err = _finish(proc, 60)
    assert rc == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "play interrupted: the live client disconnected" in lines[0], err


def test_play_interrupted_while_waiting_for_a_viewer_exits_130(long_log):
    proc, lines = _start("play", long_log, "--live", "--port", "0", "--wait")
    try:
        _, line = _address(proc, lines)
        assert "waiting for a viewer" in line
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGINT)
    finally:
        rc, err = _finish(proc, 60)
    assert rc == 130, err
    assert err.strip().splitlines() == ["pamtwin: play interrupted by signal 2 (SIGINT); no sample was played"], err


def test_the_server_refuses_the_old_subprotocol_as_the_docs_say():
    """The SDK's server speaks foxglove.sdk.v1 (and v1.1) only: an old viewer's foxglove.websocket.v1 gets HTTP 400."""
    websockets = pytest.importorskip("websockets")
    import foxglove

    from pamtwin.log.live import SUBPROTOCOLS, LiveOptions, LiveServer
    urls = []
    server = LiveServer(foxglove.Context(), LiveOptions(port=0, announce=urls.append))
    try:
        assert server.port > 0 and urls == [f"ws://127.0.0.1:{server.port}"] == [server.url]

        async def hello(protocols):
            try:
                async with websockets.connect(server.url, subprotocols=protocols) as ws:
                    return ws.subprotocol
            except websockets.InvalidStatus as exc:
                return exc.response.status_code
        assert asyncio.run(hello(["foxglove.websocket.v1"])) == 400
        for p in SUBPROTOCOLS:
            assert asyncio.run(hello([p])) == p
        assert asyncio.run(hello(["foxglove.websocket.v1", "foxglove.sdk.v1"])) == "foxglove.sdk.v1"
    finally:
        server.close()
    text = (ROOT / "docs" / "live.md").read_text()
    assert "foxglove.websocket.v1" in text and "Lichtblick" in text and "HTTP 400" in text
