"""The one reader of run logs: :func:`read_log` returns a :class:`RunLog`.

The only module of the package that opens MCAP files for reading.

* A finalized file (summary and index) is read in file order, its
  ``/pam/sample`` messages parsed as one JSON array, and its samples put in
  ``log_time`` order (a stable sort, only where the file is out of order).
* A file without a usable summary (a run that was killed, or damage) is
  read as a stream of records up to the first damage, ``recovered=True``.
* Anything that is not a run log is a :class:`~pamtwin.errors.LogError`
  naming the file: not found, not MCAP (bad magic), no ``/pam/sample``
  messages, a message that is not JSON, a required field missing.

Each numeric field of the first sample becomes one float array (JSON
``null`` -> NaN, absent); messages on other topics are kept, parsed, in
``RunLog.extra`` (those that are not JSON are left out).
"""
from __future__ import annotations

import dataclasses
import io
import json
import pathlib
from typing import Any, Collection

import numpy as np
import orjson
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from pamtwin.errors import LogError, key_name
from pamtwin.log.contract import HOLD_FIELDS, METADATA_NAME, SAMPLE_FIELDS, SAMPLE_TOPIC, STATUS_NAME
from pamtwin.log.signals import finite_signal, resample_signals

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclasses.dataclass
class RunLog:
    """A run log read back: metadata and one numpy array per sample field."""
    path: pathlib.Path
    metadata: dict[str, dict[str, str]]
    signals: dict[str, np.ndarray]
    recovered: bool = False
    extra: dict[str, list] = dataclasses.field(default_factory=dict)
    #: sample fields that are not numbers (strings, objects; or null in the first sample): not in ``signals``
    skipped_fields: tuple[str, ...] = ()

    @property
    def source(self) -> str:
        return self.metadata.get(METADATA_NAME, {}).get("source", "")

    @property
    def status(self) -> str:
        return self.metadata.get(STATUS_NAME, {}).get("status", "unfinished")

    def json_meta(self, key: str) -> Any:
        text = self.metadata.get(METADATA_NAME, {}).get(key)
        return json.loads(text) if text else None

    def signal(self, name: str, complete: bool = False) -> np.ndarray | None:
        """A field's array, or None where the log lacks it or it is all NaN (see :func:`finite_signal`)."""
        return finite_signal(self.signals, name, complete)

    def at(self, times: np.ndarray, hold: Collection[str] = HOLD_FIELDS) -> dict[str, np.ndarray]:
        """Every field at ``times`` (see :func:`~pamtwin.log.signals.resample_signals`)."""
        return resample_signals(self.signals, times, hold)

    def __len__(self) -> int:
        return len(self.signals.get("t_s", ()))


@dataclasses.dataclass
class _Records:
    metadata: dict[str, dict[str, str]]
    samples: list[tuple[int, bytes]]         # (log_time, data) on /pam/sample, in file order
    extra: dict[str, list[bytes]]
    recovered: bool


def _indexed(data: bytes) -> _Records:
    reader = make_reader(io.BytesIO(data))
    if reader.get_summary() is None:
        raise ValueError("no summary")
    meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    samples, extra = [], {}
    for _, ch, msg in reader.iter_messages(log_time_order=False):
        if ch.topic == SAMPLE_TOPIC:
            samples.append((msg.log_time, msg.data))
        else:
            extra.setdefault(ch.topic, []).append(msg.data)
    return _Records(meta, samples, extra, False)


def _stream(data: bytes) -> _Records:
    """Records read in order up to the first damage (a file without summary, or a damaged one)."""
    meta, samples, extra, topics = {}, [], {}, {}
    try:
        for rec in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(rec, Channel):
                topics[rec.id] = rec.topic
            elif isinstance(rec, Message):
                topic = topics.get(rec.channel_id, "?")
                if topic == SAMPLE_TOPIC:
                    samples.append((rec.log_time, rec.data))
                else:
                    extra.setdefault(topic, []).append(rec.data)
            elif isinstance(rec, Metadata):
                meta[rec.name] = dict(rec.metadata)
    except Exception:
        pass  # truncated or damaged tail: keep what was read
    return _Records(meta, samples, extra, True)


def _parse_samples(path: pathlib.Path, samples: list[tuple[int, bytes]]) -> list:
    """The messages as one JSON array (fast); else one by one with ``json``, which also reads the
    ``NaN`` literals that some writers put in JSON, naming the first message that is not JSON."""
    try:
        return orjson.loads(b"[" + b",".join(d for _, d in samples) + b"]")
    except orjson.JSONDecodeError:
        pass
    rows = []
    for log_time, d in samples:
        try:
            rows.append(json.loads(d))
        except ValueError:
            raise LogError(f"{path}: message at log_time {log_time} on {SAMPLE_TOPIC} is not JSON") from None
    return rows


def _parse_extra(extra: dict[str, list[bytes]]) -> dict[str, list]:
    out: dict[str, list] = {}
    for topic, msgs in extra.items():
        for d in msgs:
            try:
                out.setdefault(topic, []).append(json.loads(d))
            except ValueError:
                pass
    return out


def read_log(path) -> RunLog:
    """Read a run log; an unfinished file is recovered from its chunks (``recovered=True``).

    Raises
    ------
    LogError
        File not found, not MCAP, no ``/pam/sample`` topic, a message that is not JSON,
        or a required field missing.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise LogError(f"{path}: file not found")
    data = path.read_bytes()
    if data[:8] != MCAP_MAGIC:
        raise LogError(f"{path}: not an MCAP file (bad magic)")
    try:
        recs = _indexed(data)
    except Exception:  # no footer or summary, or a damaged index: read what the stream holds
        recs = _stream(data)
    if not recs.samples:
        raise LogError(f"{path}: no messages on {SAMPLE_TOPIC} (a pamtwin run log has one per control period)")
    rows = _parse_samples(path, recs.samples)
    if not all(isinstance(r, dict) for r in rows):
        raise LogError(f"{path}: the messages on {SAMPLE_TOPIC} are not JSON objects")
    missing = [k for k in SAMPLE_FIELDS if k not in rows[0]]
    if missing:
        raise LogError(f"{path}: {SAMPLE_TOPIC} lacks required field(s) {', '.join(missing)}")
    first = rows[0]
    keys = [k for k, v in first.items() if isinstance(v, (int, float))]
    skipped = tuple(k for k, v in first.items() if not isinstance(v, (int, float)))   # one pass: linear in the fields
    try:
        sig = {k: np.array([r.get(k) for r in rows], dtype=float) for k in keys}
    except (TypeError, ValueError):
        bad = next(k for k in keys if any(not isinstance(r.get(k), (int, float, type(None))) for r in rows))
        raise LogError(f"{path}: field {key_name(bad, what='field')} on {SAMPLE_TOPIC} is not a number in every "
                       f"message") from None
    log_time = np.fromiter((t for t, _ in recs.samples), dtype=np.int64, count=len(recs.samples))
    if len(log_time) > 1 and np.any(np.diff(log_time) < 0):
        order = np.argsort(log_time, kind="stable")
        sig = {k: v[order] for k, v in sig.items()}
    return RunLog(path, recs.metadata, sig, recs.recovered, _parse_extra(recs.extra), skipped)


def read_metadata(path) -> dict[str, dict]:
    """Only the metadata records of a finalized log (name -> mapping), without its messages; ``{}`` where the file
    is not a finalized MCAP file (its summary is what says what it is)."""
    try:
        with open(path, "rb") as fh:
            return {rec.name: dict(rec.metadata) for rec in make_reader(fh).iter_metadata()}
    except Exception:  # noqa: BLE001 - not MCAP, damaged, unfinished: a caller that needs more reads it with read_log
        return {}

