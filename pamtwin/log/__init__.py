"""The run log: the MCAP contract, its writer and its reader (see ``docs/log-format.md``)."""
from pamtwin.log.runlog import (METADATA_NAME, OPTIONAL_FIELDS, SAMPLE_FIELDS, SAMPLE_SCHEMA_NAME, SAMPLE_TOPIC,
                                STATUS_NAME, RunLog, RunLogWriter, read_log, sample_schema)

__all__ = ["METADATA_NAME", "OPTIONAL_FIELDS", "SAMPLE_FIELDS", "SAMPLE_SCHEMA_NAME", "SAMPLE_TOPIC", "STATUS_NAME",
           "RunLog", "RunLogWriter", "read_log", "sample_schema"]
