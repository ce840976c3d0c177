"""The run log: MCAP files that twin runs and hardware loggers both write.

The contract is documented in ``docs/log-format.md``.  In short: topic
``/pam/sample``, JSON messages (jsonschema schema ``pamtwin.Sample``), one per
control period, ``log_time`` = simulated time in ns since the start; a
metadata record ``pamtwin`` with ``source``, ``scenario``, ``params`` and
``version``; zstd chunks flushed every ``chunk_size`` bytes, so a run that
is killed loses at most one chunk and a run that fails is finalized with a
``pamtwin.status`` metadata record saying why it stopped.
"""
from __future__ import annotations

import dataclasses
import io
import json
import pathlib
from typing import Any, Mapping

import numpy as np
import orjson

from pamtwin.errors import LogError

SAMPLE_TOPIC = "/pam/sample"
SAMPLE_SCHEMA_NAME = "pamtwin.Sample"
METADATA_NAME = "pamtwin"
STATUS_NAME = "pamtwin.status"

#: Required fields of ``/pam/sample``: name -> (unit, description).
SAMPLE_FIELDS: dict[str, tuple[str, str]] = {
    "t_s": ("s", "time since the start of the run"),
    "angle_rad": ("rad", "arm angle, positive lifts the tip; 0 = horizontal"),
    "velocity_rad_s": ("rad/s", "arm angular velocity"),
    "angle_ref_rad": ("rad", "angle reference; equals angle_rad where there is none"),
    "p1_pa": ("Pa", "absolute pressure of muscle 1 (shortens as the angle grows)"),
    "p2_pa": ("Pa", "absolute pressure of muscle 2"),
    "p1_ref_pa": ("Pa", "pressure reference of muscle 1 (equals p1_pa where there is none)"),
    "p2_ref_pa": ("Pa", "pressure reference of muscle 2 (equals p2_pa where there is none)"),
    "u1_v": ("V", "valve 1 command, 0-10 V, 5 V closed"),
    "u2_v": ("V", "valve 2 command"),
    "f1_n": ("N", "tension of muscle 1"),
    "f2_n": ("N", "tension of muscle 2"),
    "payload_kg": ("kg", "payload mass at the arm tip (0 = none)"),
}
#: Optional fields a log may carry; readers treat them as absent when missing.
OPTIONAL_FIELDS: dict[str, tuple[str, str]] = {
    "s1_m": ("m", "length of muscle 1"),
    "s2_m": ("m", "length of muscle 2"),
    "tau_ref_nm": ("N m", "torque reference of the cascade"),
    "tau_ext_nm": ("N m", "external torque applied to the joint"),
    "gap": ("1", "1 where a hardware import filled the sample across a gap or a missing cell (tools leave it out)"),
}


def sample_schema() -> dict:
    props = {k: {"type": "number", "description": f"{d} ({u})"} for k, (u, d) in SAMPLE_FIELDS.items()}
    props.update({k: {"type": "number", "description": f"{d} ({u})"} for k, (u, d) in OPTIONAL_FIELDS.items()})
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": SAMPLE_SCHEMA_NAME,
            "type": "object", "properties": props, "required": list(SAMPLE_FIELDS)}


class RunLogWriter:
    """Stream samples into an MCAP run log.

    Parameters
    ----------
    path : str or Path. Output file (written in place, as a stream).
    scenario, params : mapping. Resolved scenario and parameters (stored as JSON text).
    source : str. ``"twin"`` or ``"hardware"``.
    chunk_size : int. Bytes per chunk; a chunk is written (and flushed) when full.
    """

    def __init__(self, path, scenario: Mapping[str, Any], params: Mapping[str, Any], source: str = "twin",
                 chunk_size: int = 64 * 1024):
        from mcap.writer import CompressionType, Writer

        from pamtwin import __version__
        if source not in ("twin", "hardware"):
            raise LogError(f"source = {source!r}: must be 'twin' or 'hardware'")
        self.path = pathlib.Path(path)
        self._fh = open(self.path, "wb")
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="", library=f"pamtwin {__version__}")
        sid = self._w.register_schema(name=SAMPLE_SCHEMA_NAME, encoding="jsonschema",
                                      data=json.dumps(sample_schema()).encode())
        self._cid = self._w.register_channel(topic=SAMPLE_TOPIC, message_encoding="json", schema_id=sid)
        self._w.add_metadata(METADATA_NAME, {"source": source, "scenario": json.dumps(scenario, sort_keys=True),
                                             "params": json.dumps(params, sort_keys=True), "version": __version__})
        self._extra: dict[str, int] = {}
        self._seq = 0
        self._last_chunk_bytes = 0
        self.closed = False
        self.n_samples = 0

    def write_sample(self, sample: Mapping[str, float]) -> None:
        t_ns = int(round(sample["t_s"] * 1e9))
        self._w.add_message(self._cid, log_time=t_ns, publish_time=t_ns, sequence=self._seq,
                            data=orjson.dumps(sample))
        self._seq += 1
        self.n_samples += 1
        pos = self._fh.tell()
        if pos != self._last_chunk_bytes:  # a chunk was just written: push it to disk
            self._fh.flush()
            self._last_chunk_bytes = pos

    def write(self, topic: str, t_s: float, message: Mapping[str, Any], schema: Mapping[str, Any] | None = None) -> None:
        """Write a message on another topic (JSON, schema given on first use)."""
        if topic not in self._extra:
            sid = self._w.register_schema(name=topic.strip("/").replace("/", "."), encoding="jsonschema",
                                          data=json.dumps(schema or {"type": "object"}).encode())
            self._extra[topic] = self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        t_ns = int(round(t_s * 1e9))
        self._w.add_message(self._extra[topic], log_time=t_ns, publish_time=t_ns,
                            data=json.dumps(message, separators=(",", ":")).encode())

    def close(self, status: str = "complete", reason: str = "", t_end_s: float | None = None) -> None:
        """Finalize the file (summary, index, footer) with a ``pamtwin.status`` record."""
        if self.closed:
            return
        self.closed = True
        try:
            self._w.add_metadata(STATUS_NAME, {"status": status, "reason": reason, "samples": str(self.n_samples),
                                               "t_end_s": "" if t_end_s is None else repr(float(t_end_s))})
            self._w.finish()
        finally:
            self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.close(status="failed", reason=f"{exc_type.__name__}: {exc}")


@dataclasses.dataclass
class RunLog:
    """A run log read back: metadata and one numpy array per sample field."""
    path: pathlib.Path
    metadata: dict[str, dict[str, str]]
    signals: dict[str, np.ndarray]
    recovered: bool = False
    extra: dict[str, list] = dataclasses.field(default_factory=dict)

    @property
    def source(self) -> str:
        return self.metadata.get(METADATA_NAME, {}).get("source", "")

    @property
    def status(self) -> str:
        return self.metadata.get(STATUS_NAME, {}).get("status", "unfinished")

    def json_meta(self, key: str) -> Any:
        text = self.metadata.get(METADATA_NAME, {}).get(key)
        return json.loads(text) if text else None

    def __len__(self) -> int:
        return len(self.signals.get("t_s", ()))


def _records(path: pathlib.Path):
    """Yield (kind, record) with the indexed reader, falling back to a stream read."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message, Metadata

    data = path.read_bytes()
    if len(data) < 8 or data[:8] != b"\x89MCAP0\r\n":
        raise LogError(f"{path}: not an MCAP file (bad magic)")
    try:
        reader = make_reader(io.BytesIO(data))
        summary = reader.get_summary()
        if summary is None:
            raise ValueError("no summary")
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        msgs = [(ch.topic, msg) for _, ch, msg in reader.iter_messages(log_time_order=True)]
        return meta, msgs, False
    except LogError:
        raise
    except Exception:
        pass
    # unfinished file (no footer or summary): read records as a stream, up to the first damage
    meta, msgs, channels = {}, [], {}
    try:
        for rec in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(rec, Channel):
                channels[rec.id] = rec.topic
            elif isinstance(rec, Message):
                msgs.append((channels.get(rec.channel_id, "?"), rec))
            elif isinstance(rec, Metadata):
                meta[rec.name] = dict(rec.metadata)
    except Exception:
        pass  # truncated tail: keep what was read
    return meta, msgs, True


def read_log(path) -> RunLog:
    """Read a run log; an unfinished file is recovered from its chunks (``recovered=True``).

    Raises
    ------
    LogError
        Not MCAP, no ``/pam/sample`` topic, or a required field missing.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise LogError(f"{path}: file not found")
    meta, msgs, recovered = _records(path)
    rows, extra = [], {}
    for topic, msg in msgs:
        if topic == SAMPLE_TOPIC:
            try:
                rows.append(json.loads(msg.data))
            except Exception:
                raise LogError(f"{path}: message at log_time {msg.log_time} on {SAMPLE_TOPIC} is not JSON") from None
        else:
            try:
                extra.setdefault(topic, []).append(json.loads(msg.data))
            except Exception:
                pass
    if not rows:
        raise LogError(f"{path}: no messages on {SAMPLE_TOPIC} (a pamtwin run log has one per control period)")
    missing = [k for k in SAMPLE_FIELDS if k not in rows[0]]
    if missing:
        raise LogError(f"{path}: {SAMPLE_TOPIC} lacks required field(s) {', '.join(missing)}")
    keys = [k for k in rows[0] if isinstance(rows[0][k], (int, float))]
    sig = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k in keys}
    return RunLog(path, meta, sig, recovered, extra)

