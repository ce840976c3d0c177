"""Writers of run logs: :class:`RunLogWriter` streams samples, :func:`write_log` writes arrays.

The file follows ``docs/log-format.md``: zstd chunks flushed every
``chunk_size`` bytes, so a run that is killed loses at most one chunk, and a
run that fails is finalized with a ``pamtwin.status`` metadata record saying
why it stopped.
"""
from __future__ import annotations

import json
import os
import pathlib
import tempfile
from typing import Any, Mapping

import numpy as np
import orjson
from mcap.writer import CompressionType, Writer

from pamtwin import __version__
from pamtwin.errors import LogError
from pamtwin.log.contract import (METADATA_NAME, SAMPLE_SCHEMA_NAME, SAMPLE_TOPIC, STATUS_NAME, contract_order,
                                  fill_references, fill_required, sample_schema)
from pamtwin.outputs import check_log_output, deferred_signals


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class RunLogWriter:
    """Stream samples into an MCAP run log.

    Parameters
    ----------
    path : str or Path. Output file.  A new file is written in place, as a stream (a killed run
        leaves its chunks there, recoverable); an existing one (which must be an MCAP file) is
        written beside it and renamed onto it when finalized, so it is only ever replaced by a
        finalized log.
    scenario, params : mapping. Resolved scenario and parameters (stored as JSON text).
    source : str. ``"twin"`` or ``"hardware"``.
    chunk_size : int. Bytes per chunk; a chunk is written (and flushed) when full.
    """

    def __init__(self, path, scenario: Mapping[str, Any], params: Mapping[str, Any], source: str = "twin",
                 chunk_size: int = 64 * 1024):
        if source not in ("twin", "hardware"):
            raise LogError(f"source = {source!r}: must be 'twin' or 'hardware'")
        self.path = check_log_output(path, flag="run log")
        self._tmp: pathlib.Path | None = None
        if self.path.exists():
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part", dir=self.path.parent)
            self._tmp = pathlib.Path(tmp)
            self._fh = os.fdopen(fd, "wb")
            os.chmod(self._tmp, 0o666 & ~_umask())
        else:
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
        with deferred_signals():   # a second Ctrl-C waits for the log to be finished
            done = False
            try:
                self._w.add_metadata(STATUS_NAME, {"status": status, "reason": reason, "samples": str(self.n_samples),
                                                   "t_end_s": "" if t_end_s is None else repr(float(t_end_s))})
                self._w.finish()
                done = True
            finally:
                self._fh.close()
                if self._tmp is not None:
                    if done:   # finalized, whatever the status: it replaces the old file
                        os.replace(self._tmp, self.path)
                    else:
                        self._tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.close(status="failed", reason=f"{exc_type.__name__}: {exc}")


def write_log(out, signals: Mapping[str, np.ndarray], scenario: Mapping, params: Mapping,
              source: str = "hardware") -> pathlib.Path:
    """Write arrays (one per field, equal length, NaN = absent: JSON null) as a run log.

    Required fields that ``signals`` lacks are filled by the contract's rules (references =
    the measured signal, else NaN); the columns go in the contract's field order."""
    signals = dict(signals)
    fill_references(signals)
    fill_required(signals, len(signals["t_s"]))
    keys = contract_order(signals)
    cols = [np.asarray(signals[k], float) for k in keys]
    n = len(cols[0])
    with RunLogWriter(out, scenario, params, source=source) as w:
        for r in np.column_stack(cols).tolist():
            w.write_sample({k: (v if v == v else None) for k, v in zip(keys, r)})
        w.close(t_end_s=float(signals["t_s"][-1]) if n else 0.0)
    return pathlib.Path(out)
