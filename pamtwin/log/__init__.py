"""The run log: its contract, writers, the one reader, signals and CSV (see ``docs/log-format.md``).

``contract``  topic, schema, fields with units, the fill rules
``writer``    :class:`RunLogWriter` (streamed samples), :func:`write_log` (arrays), :class:`RunStream`
``scene``     the Foxglove topics ``/tf``, ``/scene``, ``/events``: :class:`TestbedScene`, their schemas
``live``      the live view over the Foxglove WebSocket protocol: :class:`LiveServer`, ``foxglove_layout()``
``reader``    :func:`read_log` -> :class:`RunLog`, the only MCAP reader of the package
``signals``   :func:`finite_signal`, :func:`resample`, :func:`resample_signals`, :func:`gap_mask`, ...
``csvio``     CSV import and export of hardware recordings
"""
from pamtwin.log.contract import (ALL_FIELDS, HOLD_FIELDS, METADATA_NAME, OPTIONAL_FIELDS, REFERENCE_OF,
                                  SAMPLE_FIELDS, SAMPLE_SCHEMA_NAME, SAMPLE_TOPIC, STATUS_NAME, fill_references,
                                  fill_required, sample_schema)
from pamtwin.log.reader import RunLog, read_log
from pamtwin.log.signals import TIME_TOLERANCE_S, finite_signal, gap_mask, resample, resample_signals, same_times
from pamtwin.log.writer import RunLogWriter, write_log

__all__ = ["ALL_FIELDS", "HOLD_FIELDS", "METADATA_NAME", "OPTIONAL_FIELDS", "REFERENCE_OF", "SAMPLE_FIELDS",
           "SAMPLE_SCHEMA_NAME", "SAMPLE_TOPIC", "STATUS_NAME", "TIME_TOLERANCE_S", "RunLog", "RunLogWriter", "fill_references",
           "fill_required", "finite_signal", "gap_mask", "read_log", "resample", "resample_signals",
           "same_times", "sample_schema", "write_log"]
