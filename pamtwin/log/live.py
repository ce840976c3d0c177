"""Live view: a run's topics served over the Foxglove WebSocket protocol, at a chosen pace.

:class:`LiveServer` attaches the Foxglove SDK's WebSocket server to a
:class:`~pamtwin.log.writer.RunStream`'s context, so that every message the
run logs (to its MCAP file too) is sent to the clients subscribed to its
channel.  The SDK's server (``foxglove-sdk`` 0.30) negotiates the
subprotocol ``foxglove.sdk.v1`` (or ``foxglove.sdk.v1.1``) only: a client
that offers only the older ``foxglove.websocket.v1`` (Foxglove releases
before the SDK protocol, Lichtblick before its December 2025 release) is
refused in the handshake (HTTP 400), and the SDK has no option to accept
it; ``docs/live.md`` lists which viewers connect.  Loopback
(``127.0.0.1``) unless another host is asked for; port 0 takes any free
port, and :attr:`LiveServer.url` is the address actually bound, which
``LiveOptions.announce`` is handed as soon as the server listens.  With
``LiveOptions.wait`` the server then waits for a first subscription (up
to ``wait_timeout_s``, else :class:`NoViewer`) before the run starts.
:meth:`LiveServer.check` paces the run (``pace`` 1.0 = real time, 0 = as
fast as possible) and raises :class:`ClientDisconnected` once every client
that had subscribed has left, so the run ends with its log finalized
(status ``interrupted``).
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import foxglove

from pamtwin.errors import LogError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


#: The WebSocket subprotocols the SDK's server accepts (``foxglove.websocket.v1`` is not among them).
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.sdk.v1.1")
#: After the first subscription, how long a waiting server lets a viewer's other subscriptions come in.
SETTLE_S = 0.25


class ClientDisconnected(KeyboardInterrupt):
    """The live view's last client left: the run stops between two control periods, like on Ctrl-C."""


class NoViewer(LogError):
    """``--wait-timeout`` passed and no viewer subscribed: nothing was run."""


def ws_url(host: str, port: int) -> str:
    """``ws://HOST:PORT`` (an IPv6 host in brackets)."""
    return f"ws://[{host}]:{port}" if ":" in host else f"ws://{host}:{port}"


@dataclasses.dataclass(frozen=True)
class LiveOptions:
    """Where and how fast to stream, and whether to wait for a viewer first.

    ``host``, ``port`` (0 = any free port), ``pace`` (1.0 = real time, 0 = no
    wait); ``wait``: once the server listens, wait for a first client's
    subscription before the first sample, up to ``wait_timeout_s`` seconds
    (None: until one comes or Ctrl-C), after which :class:`NoViewer` is
    raised (exit status 2, nothing run); ``announce(url)`` is called with the
    bound address (``ws://127.0.0.1:PORT``) as soon as the server listens.
    """
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    pace: float = 1.0
    wait: bool = False
    wait_timeout_s: float | None = None
    announce: Callable[[str], None] | None = dataclasses.field(default=None, compare=False, repr=False)

    def __post_init__(self):
        problem = pace_problem(self.pace)
        if problem:
            raise LogError(f"--pace = {self.pace}: {problem}")
        if not 0 <= self.port <= 65535:
            raise LogError(f"--port = {self.port}: must be in 0..65535 (0 = any free port)")
        problem = None if self.wait_timeout_s is None else wait_timeout_problem(self.wait_timeout_s)
        if problem:
            raise LogError(f"--wait-timeout = {self.wait_timeout_s}: {problem}")


#: --pace other than 0: simulated (or log) seconds per wall second; beyond these a run takes years or
#: the pacing is no pacing (0 says that)
PACE_RANGE = (1e-3, 1e3)
#: --wait-timeout at most a day, s
MAX_WAIT_TIMEOUT_S = 86400.0


def pace_problem(pace: float) -> str | None:
    """Why ``pace`` is not a pace (None if it is): 0, or a finite number in :data:`PACE_RANGE`."""
    if isinstance(pace, bool) or not isinstance(pace, (int, float)) or not (
            pace == 0.0 or PACE_RANGE[0] <= pace <= PACE_RANGE[1]):
        return (f"must be 0 (as fast as possible) or in [{PACE_RANGE[0]:g}, {PACE_RANGE[1]:g}] "
                f"(simulated s per wall s, 1.0 = real time)")
    return None


def wait_timeout_problem(seconds: float) -> str | None:
    """Why ``seconds`` is not a --wait-timeout (None if it is): in (0, :data:`MAX_WAIT_TIMEOUT_S`]."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not 0 < seconds <= MAX_WAIT_TIMEOUT_S:
        return (f"must be a number of seconds in (0, {MAX_WAIT_TIMEOUT_S:g}] "
                f"(leave it out to wait until a viewer comes)")
    return None


class _Listener:
    """Counts subscriptions; ``left`` once there were some and none is left (the clients unsubscribed or went)."""

    def __init__(self):
        self.subscriptions: set[tuple[int, int]] = set()
        self.left = False
        self.changed = 0.0        # time.monotonic() of the last subscription

    def on_subscribe(self, client, channel) -> None:
        self.subscriptions.add((client.id, channel.id))
        self.changed = time.monotonic()

    def on_unsubscribe(self, client, channel) -> None:
        self.subscriptions.discard((client.id, channel.id))
        if not self.subscriptions:
            self.left = True


class LiveServer:
    """The Foxglove WebSocket server of one run or playback (on ``context``).

    Listens once made; :attr:`port` and :attr:`url` are the address actually
    bound (``port=0`` picks a free one).  ``options.announce`` is called with
    :attr:`url`, then, with ``options.wait``, the server waits for a viewer
    (:meth:`wait_for_viewer`); an interrupt or a timeout there stops the server.
    """

    def __init__(self, context: foxglove.Context, options: LiveOptions = LiveOptions(), name: str = "pamtwin"):
        self.options = options
        self._listener = _Listener()
        try:
            self.server = foxglove.start_server(name=name, host=options.host, port=options.port, context=context,
                                                server_listener=self._listener)
        except Exception as exc:  # the SDK reports a port in use or a bad address as a RuntimeError
            raise LogError(f"--host {options.host} --port {options.port}: cannot serve there ({exc})") from None
        self.port = int(self.server.port)      # the bound port, also when 0 asked for any
        self.url = ws_url(options.host, self.port)
        self._pace = float(options.pace)
        self._wall0: float | None = None
        self._t0 = 0.0
        try:
            if options.announce is not None:
                options.announce(self.url)
            if options.wait:
                self.wait_for_viewer(options.wait_timeout_s)
        except BaseException:
            self.close()
            raise

    def check(self, t_s: float) -> None:
        """Wait until ``t_s`` of simulated time is due at the pace; raise :class:`ClientDisconnected` when the clients left."""
        if self._listener.left:
            raise ClientDisconnected("the live client disconnected")
        if self._pace > 0.0:
            now = time.perf_counter()
            if self._wall0 is None:
                self._wall0, self._t0 = now, t_s
            ahead = (t_s - self._t0) / self._pace - (now - self._wall0)
            if ahead > 1e-3:
                time.sleep(ahead)

    @property
    def subscribed(self) -> bool:
        """Whether a client is subscribed to a channel now."""
        return bool(self._listener.subscriptions)

    def wait_for_client(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a first subscription; whether one came."""
        deadline = time.monotonic() + timeout_s
        while not self.subscribed and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.subscribed

    def wait_for_viewer(self, timeout_s: float | None = None) -> None:
        """Wait for a first subscription (``None``: as long as it takes), then :data:`SETTLE_S` for the viewer's
        other subscriptions; :class:`NoViewer` (one line, exit status 2) when ``timeout_s`` passes first."""
        if not self.wait_for_client(math.inf if timeout_s is None else timeout_s):
            raise NoViewer(f"--wait-timeout = {timeout_s:g}: no viewer subscribed to {self.url} within "
                           f"{timeout_s:g} s, so nothing was run (connect a viewer sooner, or allow longer)")
        first = time.monotonic()
        while time.monotonic() - self._listener.changed < SETTLE_S and time.monotonic() - first < 4 * SETTLE_S:
            time.sleep(0.02)

    def close(self) -> None:
        try:
            self.server.stop()
        except Exception:  # noqa: BLE001 - stopping a server that already went is not an error of the run
            pass


def foxglove_layout() -> str:
    """The Foxglove layout of ``docs/foxglove-layout.json`` (JSON text, the SDK's layout format, version 1).

    The 3D panel (frame ``world``, the ``/scene`` and ``/tf`` topics) beside
    three plots: angle and reference (deg), both pressures and their
    references (Pa, absolute), both valve voltages (V); the ``/events`` log
    under the 3D panel.
    """
    import foxglove.layouts as fl

    from pamtwin.log.contract import SAMPLE_TOPIC
    from pamtwin.log.scene import EVENTS_TOPIC, SCENE_TOPIC, WORLD_FRAME

    s = SAMPLE_TOPIC

    def series(field: str, label: str, scale: str = "", step: bool = False, **kw):
        return fl.PlotSeries(value=f"{s}.{field}{scale}", label=label, timestamp_method="receiveTime",
                             line_interpolation="step" if step else None, **kw)
    deg = ".@degrees"                                # the message-path modifier: rad -> deg
    bar = ""                                         # the log's unit: Pa, absolute
    angle = fl.PlotPanel(title="angle and reference (deg)", config=fl.PlotConfig(paths=[
        series("angle_rad", "angle", deg), series("angle_ref_rad", "reference", deg, step=True, line_style="dashed")]))
    pressures = fl.PlotPanel(title="pressures and references (Pa, absolute)", config=fl.PlotConfig(paths=[
        series("p1_pa", "p1", bar), series("p1_ref_pa", "p1 ref", bar, step=True, line_style="dashed"),
        series("p2_pa", "p2", bar), series("p2_ref_pa", "p2 ref", bar, step=True, line_style="dashed")]))
    valves = fl.PlotPanel(title="valve voltages (V)", config=fl.PlotConfig(paths=[
        series("u1_v", "u1", step=True), series("u2_v", "u2", step=True)]))
    view = fl.ThreeDeePanel(title="testbed", config=fl.ThreeDeeConfig(
        follow_tf=WORLD_FRAME, fixed_frame=WORLD_FRAME, follow_mode="follow-none",
        topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        layers={"grid": fl.BaseRendererGridLayerSettings(visible=True)}))
    events = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render=EVENTS_TOPIC))
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=3, content=view), fl.SplitItem(proportion=1, content=events)])),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=angle), fl.SplitItem(content=pressures), fl.SplitItem(content=valves)]))]))
    import json
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"
