"""Writers of run logs: :class:`RunLogWriter` streams samples, :func:`write_log` writes arrays.

The file follows ``docs/log-format.md``: zstd chunks flushed every
``chunk_size`` bytes, so a run that is killed loses at most one chunk (and
the :data:`BURST` samples held for the next call into the SDK), and a
run that fails is finalized with a ``pamtwin.status`` metadata record saying
why it stopped.

Messages go through :class:`RunStream`: the run's channels on one context
of the Foxglove SDK (``foxglove-sdk``, a compiled core), whose sinks are the
MCAP file and, for a live run, a WebSocket server
(:mod:`pamtwin.log.live`): each message is encoded once (``orjson``) and
handed to the SDK in one call, which writes it to the file and streams it
to the clients that subscribed.  The SDK numbers each channel's messages
from 1 (the MCAP ``sequence``).
"""
from __future__ import annotations

import datetime
import errno
import json
import os
import pathlib
from typing import Any, Callable, Mapping

import foxglove
import numpy as np
import orjson
from foxglove.channel import Channel
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from pamtwin import __version__
from pamtwin.errors import LogError
from pamtwin.log.contract import (METADATA_NAME, SAMPLE_SCHEMA_NAME, SAMPLE_TOPIC, STATUS_NAME, contract_order,
                                  fill_references, fill_required, sample_schema)
from pamtwin.log.scene import (ERROR, EVENTS_TOPIC, FOXGLOVE_TOPICS, INFO, SCENE_RATE_HZ, SCENE_TOPIC, TF_RATE_HZ,
                               TF_TOPIC, WARNING, TestbedScene, log_message)
from pamtwin.outputs import FileLock, OutputError, check_log_output, deferred_signals, temporary_beside

#: ``foxglove.Log`` level of the end event of each exit status.
STATUS_LEVEL = {"complete": INFO, "interrupted": WARNING, "diverged": ERROR, "failed": ERROR}


_UNSET = object()


class LogWriteError(OutputError):
    """A log that could not be written (a full disk, an I/O error): removed, said in one line (exit 2)."""


class _LogFile:
    """The file the SDK writes a log into, that keeps the first ``OSError`` instead of handing it on.

    The SDK, given an error from ``write``, logs one line to stderr for that
    message and every later one ("error logging message: McapError(Io(...))",
    thousands for a run on a full disk) and ends with an error of its own.
    Here the first error is kept in :attr:`error` and every later write is
    dropped; the writer checks it after each burst of samples and at its close.
    """

    def __init__(self, path: pathlib.Path):
        self.path = path
        self.raw = open(path, "wb", buffering=0)   # unbuffered: each chunk the SDK writes is on disk at once
        self.error: OSError | None = None
        self._pos = self._end = 0     # after an error, the position and size the SDK counts on

    def _write(self, data) -> int:
        return self.raw.write(data)

    def write(self, data) -> int:
        if self.error is None:
            try:
                return self._write(data)
            except OSError as exc:
                self.error = exc
                self._pos = self._end = self.raw.tell()
        n = len(data)                 # dropped, as if written (the SDK checks its offsets)
        self._pos += n
        self._end = max(self._end, self._pos)
        return n

    def flush(self) -> None:
        if self.error is None:
            try:
                self.raw.flush()
            except OSError as exc:
                self.error = exc
                self._pos = self._end = self.raw.tell()

    def seek(self, offset: int, whence: int = 0) -> int:
        if self.error is None:
            return self.raw.seek(offset, whence)
        self._pos = offset + (0 if whence == os.SEEK_SET else self._pos if whence == os.SEEK_CUR else self._end)
        return self._pos

    def tell(self) -> int:
        return self.raw.tell() if self.error is None else self._pos

    def seekable(self) -> bool:
        return True

    def close(self) -> None:
        try:
            self.raw.close()
        except OSError as exc:
            self.error = self.error or exc


def lock_path(log: pathlib.Path) -> pathlib.Path:
    """The lock file a writer holds beside its log while it writes (``.NAME.lock``, its pid)."""
    return log.with_name(f".{log.name}.lock")


#: Samples held before they go to the SDK together (see :meth:`RunStream.write_sample`).
BURST = 16


def _json_channel(context: foxglove.Context, topic: str, schema_name: str, schema: Mapping[str, Any]) -> Channel:
    return Channel(topic, schema=foxglove.Schema(name=schema_name, encoding="jsonschema",
                                                 data=json.dumps(schema).encode()),
                   message_encoding="json", context=context)


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def scenario_label(scenario: Any) -> str:
    """The name of a resolved scenario mapping ('' where it has none): the label of its start event."""
    return str(scenario.get("name", "")) if isinstance(scenario, Mapping) else ""


class RunStream:
    """A run's topics on one Foxglove SDK context: ``/pam/sample``, ``/events`` and, with a scene, ``/tf`` and ``/scene``.

    ``write_sample(sample)`` logs the sample (its ``t_s`` gives the time)
    and, at :data:`~pamtwin.log.scene.TF_RATE_HZ` and
    :data:`~pamtwin.log.scene.SCENE_RATE_HZ` of simulated time, the
    transforms and the scene drawn from it; the first sample and each change
    of ``payload_kg`` are events.  :meth:`event` adds one; :meth:`close`
    logs the end event and closes the channels.  Every sink attached to
    :attr:`context` (an MCAP file, a WebSocket server) receives them.
    """

    def __init__(self, scene: TestbedScene | None = None, label: str = ""):
        self.context = foxglove.Context()
        self.scene = scene
        self.label = label
        self._channels: dict[str, Channel] = {}
        self._sample = _json_channel(self.context, SAMPLE_TOPIC, SAMPLE_SCHEMA_NAME, sample_schema())
        self._log_sample = self._sample.base.log
        for topic in (EVENTS_TOPIC,) + ((TF_TOPIC, SCENE_TOPIC) if scene is not None else ()):
            self.channel(topic)   # advertised from the start, so a live client sees every topic at once
        self.n_samples = 0
        self.checks: list[Callable[[], None]] = []   # called after each burst: a sink's failure stops the run
        self._held: list[Mapping[str, float]] = []
        self._companions: list[Callable[[], None]] = []
        self._payload: Any = _UNSET
        self._next_tf_ns = 0
        self._next_scene_ns = 0
        self._tf_period_ns = _ns(1.0 / TF_RATE_HZ)
        self._scene_period_ns = _ns(1.0 / SCENE_RATE_HZ)

    def channel(self, topic: str, schema_name: str | None = None, schema: Mapping[str, Any] | None = None) -> Callable:
        """The ``log(data: bytes, log_time_ns)`` of a JSON channel (created with its schema on first use)."""
        ch = self._channels.get(topic)
        if ch is None:
            if schema_name is None and topic in FOXGLOVE_TOPICS:
                schema_name, schema = FOXGLOVE_TOPICS[topic]
            ch = self._channels[topic] = _json_channel(self.context, topic,
                                                       schema_name or topic.strip("/").replace("/", "."),
                                                       schema or {"type": "object"})
        return ch.base.log

    def add_companion(self, flush: Callable[[], None]) -> None:
        """Have ``flush()`` called whenever the held samples go to the SDK (and at close, before the
        channels close): a sink that writes other topics per sample holds its messages until then too."""
        self._companions.append(flush)

    def event(self, t_s: float, level: int, message: str) -> None:
        """A ``foxglove.Log`` message on ``/events`` at simulated time ``t_s``."""
        t_ns = max(_ns(t_s), 0)
        self.channel(EVENTS_TOPIC)(log_message(t_ns, level, message), t_ns)

    def write_sample(self, sample: Mapping[str, float]) -> None:
        """Log one sample, and the events, transforms and scene that fall due at its time.

        Samples are held (not copied: a sample is never changed after it is built) and
        handed to the SDK in bursts of :data:`BURST` or at the next transform, event
        or close: the encoder and the SDK then run with their code and data in the
        cache, cheaper per message than one call between two steps of the twin
        (about 2-3 us of 7 per sample in a logged run here).  The burst is at most
        ``BURST`` samples (a few KiB) on top of the chunk a killed run loses.
        """
        self._held.append(sample)
        payload = sample.get("payload_kg")
        if payload != self._payload:
            self.flush()
            self._payload_event(sample, payload)
        if len(self._held) >= BURST:
            self.flush()
        if self.scene is not None:
            t_ns = int(round(sample["t_s"] * 1e9))
            if t_ns >= self._next_tf_ns:
                self.flush()
                self._view(sample, t_ns)

    def flush(self) -> None:
        """Hand the held samples to the SDK (to every sink of the context)."""
        held = self._held
        held_any = bool(held)
        if held:
            log, dumps = self._log_sample, orjson.dumps
            for smp in held:
                log(dumps(smp), int(round(smp["t_s"] * 1e9)))
            self.n_samples += len(held)
            held.clear()
        for companion in self._companions:
            companion()
        if held_any:
            for check in self.checks:
                check()

    def _payload_event(self, sample: Mapping[str, float], payload) -> None:
        if self._payload is _UNSET:
            self.event(sample["t_s"], INFO, f"start{': ' + self.label if self.label else ''} (pamtwin {__version__})")
        elif payload == payload or self._payload == self._payload:   # NaN to NaN is no change
            self.event(sample["t_s"], INFO, f"payload {self._payload} kg -> {payload} kg")
        self._payload = payload

    def _view(self, sample: Mapping[str, float], t_ns: int) -> None:
        angle = sample["angle_rad"]
        if angle == angle:   # a hardware sample may lack the angle
            ref = sample.get("angle_ref_rad")
            self.channel(TF_TOPIC)(self.scene.transforms(t_ns, angle, angle if ref is None else ref), t_ns)
        self._next_tf_ns = (t_ns // self._tf_period_ns + 1) * self._tf_period_ns
        if t_ns >= self._next_scene_ns:
            self.channel(SCENE_TOPIC)(self.scene.update(t_ns, sample), t_ns)
            self._next_scene_ns = (t_ns // self._scene_period_ns + 1) * self._scene_period_ns

    def close(self, status: str = "complete", reason: str = "", t_end_s: float | None = None) -> None:
        """The end event (its level by ``status``), then the channels are closed."""
        self.flush()
        text = status + (f": {reason}" if reason else "")
        self.event(t_end_s or 0.0, STATUS_LEVEL.get(status, ERROR), f"end: {text} after {self.n_samples} samples")
        registry = getattr(foxglove.channel, "_channels_by_id", {})
        for ch in [self._sample, *self._channels.values()]:
            ch.close()
            # the SDK keeps every Channel it made in a module-level dict: a sweep of many runs in one
            # process would keep them all (about 3 KB each) without this
            registry.pop(ch.id(), None)


class RunLogWriter:
    """Stream samples into an MCAP run log.

    Parameters
    ----------
    path : str or Path. Output file.  A new file is written in place, as a stream (a killed run
        leaves its chunks there, recoverable); an existing one (which must be an MCAP file) is
        written beside it and renamed onto it when finalized.  Closed without a sample (a run
        that failed or was interrupted before its first control period), it leaves no file (an
        existing one as it was): a log without samples is not one the reader accepts.
    scenario, params : mapping. Resolved scenario and parameters (stored as JSON text).
    source : str. ``"twin"`` or ``"hardware"``.
    chunk_size : int. Bytes per chunk; a chunk is written (and flushed) when full.
    scene : TestbedScene or None. With one, the log also holds ``/tf`` and ``/scene``.
    stream : RunStream or None. The stream to record (one made before, e.g. with a live server
        already on its context); default a new one with ``scene``.
    robot : RobotSpec or None. The robot's description, written to the metadata
        (``robot``, ``robot_hash``: :func:`pamtwin.log.robot.robot_metadata`).
    """

    def __init__(self, path, scenario: Mapping[str, Any], params: Mapping[str, Any], source: str = "twin",
                 chunk_size: int = 64 * 1024, scene: TestbedScene | None = None, stream: RunStream | None = None,
                 robot=None):
        if source not in ("twin", "hardware"):
            raise LogError(f"source = {source!r}: must be 'twin' or 'hardware'")
        self.path = check_log_output(path, flag="run log")
        # One writer at a time per log: a second run to the same output (which would write into the
        # same file, or rename its log over the first one's) is refused while this one writes.
        self._lock = FileLock(lock_path(self.path), f"run log {self.path}: being written by another run; wait "
                                                    f"for it to end or choose another output").acquire()
        try:
            self._open(scenario, params, source, chunk_size, scene, stream, robot)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, scenario, params, source, chunk_size, scene, stream, robot) -> None:
        # A new file is written in place (a killed run leaves its chunks there, recoverable); an
        # existing one is written beside and renamed onto it when finalized, so it is only ever
        # replaced by a finalized log.
        self._tmp: pathlib.Path | None = None
        if self.path.exists():
            self._tmp = temporary_beside(self.path)
            self._fh = _LogFile(self._tmp)
        else:
            self._fh = _LogFile(self.path)
        self.stream = stream or RunStream(scene, label=scenario_label(scenario))
        self.stream.checks.append(self._check_file)
        self.context = self.stream.context
        self._w = foxglove.open_mcap(self._fh, context=self.context, writer_options=MCAPWriteOptions(
            compression=MCAPCompression.Zstd, chunk_size=chunk_size, profile="", compression_threads=0,
            compression_level=1))   # zstd level 1: faster than the default and, on these JSON samples, smaller
        start = datetime.datetime.now(datetime.timezone.utc)
        meta = {"source": source, "scenario": json.dumps(scenario, sort_keys=True),
                "params": json.dumps(params, sort_keys=True), "version": __version__,
                "start_time": start.isoformat(timespec="microseconds")}
        if robot is not None:
            from pamtwin.log.robot import robot_metadata
            meta.update(robot_metadata(robot))
        self._w.write_metadata(METADATA_NAME, meta)
        self.closed = False
        self.removed = False        # set by close: the file was removed (no sample, or it could not be written)
        self.write_sample = self.stream.write_sample   # bound once: no wrapper call per sample
        self.event = self.stream.event

    @property
    def n_samples(self) -> int:
        return self.stream.n_samples

    def _check_file(self) -> None:
        """Raise :class:`LogWriteError` once a write of the file failed (a full disk): the run stops there."""
        if self._fh.error is not None:
            raise LogWriteError(self._write_error())

    def _write_error(self) -> str:
        exc = self._fh.error
        what = exc.strerror or str(exc)
        name = errno.errorcode.get(exc.errno, "") if exc.errno else ""
        kept = (f"; {self.path} was kept as it was" if self._tmp is not None else "")
        return (f"run log {self.path}: cannot be written: {what}{f' ({name})' if name else ''}, after "
                f"{self.n_samples} sample{'' if self.n_samples == 1 else 's'}; the partial log was removed{kept}")

    def write(self, topic: str, t_s: float, message: Mapping[str, Any], schema: Mapping[str, Any] | None = None) -> None:
        """Write a message on another topic (JSON, schema given on first use)."""
        self.stream.channel(topic, schema=schema)(orjson.dumps(message), _ns(t_s))

    def close(self, status: str = "complete", reason: str = "", t_end_s: float | None = None) -> None:
        """Finalize the file (summary, index, footer) with a ``pamtwin.status`` record."""
        if self.closed:
            return
        self.closed = True
        if self._check_file in self.stream.checks:   # the file's state is judged once, after the close
            self.stream.checks.remove(self._check_file)
        with deferred_signals():   # a second Ctrl-C waits for the log to be finished
            done = failed = False
            try:
                self.stream.close(status, reason, t_end_s)
                self._w.write_metadata(STATUS_NAME, {"status": status, "reason": reason,
                                                     "samples": str(self.n_samples),
                                                     "t_end_s": "" if t_end_s is None else repr(float(t_end_s))})
                self._w.close()
                done = True
            finally:
                try:
                    self._fh.close()
                    failed = self._fh.error is not None
                    self.removed = failed or self.n_samples == 0
                    if self.removed:
                        # a full disk: the partial file goes (it fills the device, it is not a log); a log
                        # stopped before its first sample (a fault or an interrupt while the run began)
                        # holds nothing a reader accepts: no file either, an earlier one kept
                        (self._tmp or self.path).unlink(missing_ok=True)
                    elif self._tmp is not None:
                        if done:   # finalized, whatever the status: it replaces the old file
                            os.replace(self._tmp, self.path)
                        else:
                            self._tmp.unlink(missing_ok=True)
                finally:
                    self._lock.release()
            if failed:
                raise LogWriteError(self._write_error())

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.close(status="failed", reason=f"{exc_type.__name__}: {exc}")


#: rows :func:`write_log` turns into Python floats at a time (a 1e6-sample import peaked at 0.9 GB made
#: all at once, 0.19 GB in blocks)
_ROWS_AT_ONCE = 4096


def write_log(out, signals: Mapping[str, np.ndarray], scenario: Mapping, params: Mapping,
              source: str = "hardware", status: str = "complete", reason: str = "") -> pathlib.Path:
    """Write arrays (one per field, equal length, NaN = absent: JSON null) as a run log.

    Required fields that ``signals`` lacks are filled by the contract's rules (references =
    the measured signal, else NaN); the columns go in the contract's field order.  ``status`` and
    ``reason``: its ``pamtwin.status`` record (a replay that diverged: ``diverged``)."""
    signals = dict(signals)
    fill_references(signals)
    fill_required(signals, len(signals["t_s"]))
    keys = contract_order(signals)
    cols = [np.asarray(signals[k], float) for k in keys]
    n = len(cols[0])
    with RunLogWriter(out, scenario, params, source=source) as w:
        for i in range(0, n, _ROWS_AT_ONCE):   # Python floats for a block of rows at a time: memory stays flat
            for r in np.column_stack([c[i:i + _ROWS_AT_ONCE] for c in cols]).tolist():
                w.write_sample({k: (v if v == v else None) for k, v in zip(keys, r)})
        w.close(status=status, reason=reason, t_end_s=float(signals["t_s"][-1]) if n else 0.0)
    return pathlib.Path(out)
